//! The robot: the arm (built-in UR5 or a URDF chain), the flange → F/T sensor → gripper tool
//! stack, toss planning and velocity-control tracking.

pub mod arm;
pub mod chain;
pub mod toss_plan;
pub mod tracking;
pub mod ur5;

use crate::config::RobotConfig;
use crate::sensor::ft::BodyMotion;
use nalgebra::{Isometry3, Matrix3, Translation3, Vector3};

/// Frames and inertia of the tool mounted on the flange: Mini45 sensor, then the 2F-85 gripper.
///
/// Gripper frame g = TCP frame: z along the approach direction, y the closing axis.
#[derive(Clone, Debug)]
pub struct ToolStack {
    /// F/T sensor frame in the flange frame.
    pub sensor_in_flange: Isometry3<f64>,
    /// TCP (gripper frame) in the sensor frame.
    pub tcp_in_sensor: Isometry3<f64>,
    /// Gripper mass on the tool side of the sensor [kg].
    pub gripper_mass_kg: f64,
    /// Gripper CoM in the TCP frame.
    pub gripper_com_in_tcp_m: Vector3<f64>,
    /// Gripper inertia about its CoM in TCP axes [kg·m²].
    pub gripper_inertia_tcp_kg_m2: Matrix3<f64>,
}

impl ToolStack {
    /// Tool stack from the robot configuration: the identified gripper
    /// (`gripper_identified`) if given, else a solid cylinder along z of the nominal mass.
    pub fn from_config(cfg: &RobotConfig) -> Self {
        let sensor_in_flange = Translation3::new(0.0, 0.0, cfg.sensor_offset_m).into();
        let tcp_in_sensor = Translation3::new(0.0, 0.0, cfg.tcp_in_sensor_m).into();
        // The sensor's axes are the TCP's: a point's TCP coordinates are its sensor ones
        // minus the TCP's offset along z.
        let tcp_z = Vector3::new(0.0, 0.0, cfg.tcp_in_sensor_m);
        if let Some(t) = &cfg.gripper_identified {
            let c = t.com_in_sensor_m;
            return Self {
                sensor_in_flange,
                tcp_in_sensor,
                gripper_mass_kg: t.mass_kg,
                gripper_com_in_tcp_m: Vector3::new(c[0], c[1], c[2]) - tcp_z,
                gripper_inertia_tcp_kg_m2: t.inertia(),
            };
        }
        let m = cfg.gripper_mass_kg;
        let (r, l) = (cfg.gripper_radius_m, cfg.gripper_length_m);
        let ixx = m * (3.0 * r * r + l * l) / 12.0;
        let izz = 0.5 * m * r * r;
        Self {
            sensor_in_flange,
            tcp_in_sensor,
            gripper_mass_kg: m,
            gripper_com_in_tcp_m: Vector3::new(0.0, 0.0, cfg.gripper_com_in_sensor_m) - tcp_z,
            gripper_inertia_tcp_kg_m2: Matrix3::from_diagonal(&Vector3::new(ixx, ixx, izz)),
        }
    }

    /// The gripper's motion (world frame) when the TCP has pose `tcp`, angular velocity `w`,
    /// linear acceleration `a` and angular acceleration `alpha`.
    pub fn gripper_motion(
        &self,
        tcp: &Isometry3<f64>,
        w: &Vector3<f64>,
        a: &Vector3<f64>,
        alpha: &Vector3<f64>,
    ) -> BodyMotion {
        let r = tcp.rotation * self.gripper_com_in_tcp_m;
        let rot = tcp.rotation.to_rotation_matrix().into_inner();
        BodyMotion {
            com: tcp.translation.vector + r,
            acceleration: a + alpha.cross(&r) + w.cross(&w.cross(&r)),
            angular_velocity: *w,
            angular_acceleration: *alpha,
            inertia_world: rot * self.gripper_inertia_tcp_kg_m2 * rot.transpose(),
            mass_kg: self.gripper_mass_kg,
        }
    }

    /// TCP in the flange frame.
    pub fn tcp_in_flange(&self) -> Isometry3<f64> {
        self.sensor_in_flange * self.tcp_in_sensor
    }

    /// Sensor frame in the TCP frame.
    pub fn sensor_in_tcp(&self) -> Isometry3<f64> {
        self.tcp_in_sensor.inverse()
    }
}

impl arm::Arm {
    /// The configured arm (`robot.arm`, else the UR5) with the configured tool's TCP.
    pub fn from_config(cfg: &RobotConfig) -> Self {
        let tcp = ToolStack::from_config(cfg).tcp_in_flange();
        match &cfg.arm {
            None => Self::ur5(tcp),
            Some(d) => Self::from_description(d, tcp),
        }
    }
}
