//! F/T tool compensation: subtract the gripper's own gravity and inertial wrench, predicted from
//! the measured end-effector motion, from the wrist reading.
//!
//! The Mini45 carries the 0.9 kg gripper as well as the object. The gripper's wrench (weight
//! and inertia at ~6 cm from the sensor) is 5–10× the object's and changes with the pose and the
//! toss's acceleration, so in the raw reading the object's weight and first moment — what tells
//! the grasp — are a small part of each feature's spread. The robot knows its tool (the payload
//! data every arm controller asks for), so, as F/T users routinely do, the model can be given
//! the reading minus the tool's predicted wrench: the held object's wrench alone.
//!
//! The prediction uses only what the model sees: each 10 ms step's robot sample (pose, twist)
//! and the acceleration from the twist difference to the previous step (held through repeated
//! steps; zero before the second step). The same [`Compensator`] runs in the batched features
//! and in the streaming predictor, so both give identical inputs.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use tossnet_sim::config::RobotConfig;

/// How the wrist F/T stream is presented to the network.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FtCompensation {
    /// The sensor reading as recorded (gripper + object), as in runs saved before this option.
    #[default]
    None,
    /// The reading minus the known gripper's predicted wrench: the object's wrench.
    Tool,
}

/// The gripper's mass properties as the robot controller knows them (its tool data).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ToolModel {
    /// Gripper mass on the tool side of the sensor [kg].
    pub mass_kg: f64,
    /// Gripper CoM in the TCP frame [m].
    pub com_in_tcp_m: [f64; 3],
    /// Principal moments of inertia about the CoM, TCP axes [kg·m²].
    pub inertia_diag_kg_m2: [f64; 3],
    /// F/T sensor origin in the TCP frame [m] (the sensor axes are the TCP axes).
    pub sensor_in_tcp_m: [f64; 3],
    /// Gravity in the robot base frame [m/s²].
    pub gravity_world_m_s2: [f64; 3],
}

impl ToolModel {
    /// The tool of a dataset's robot (gripper modelled as a solid cylinder along z, as in the
    /// simulator's description of the 2F-85).
    pub fn from_robot(cfg: &RobotConfig) -> Self {
        let m = cfg.gripper_mass_kg;
        let (r, l) = (cfg.gripper_radius_m, cfg.gripper_length_m);
        let ixx = m * (3.0 * r * r + l * l) / 12.0;
        let g = tossnet_sim::math::gravity_world();
        Self {
            mass_kg: m,
            com_in_tcp_m: [0.0, 0.0, cfg.gripper_com_in_sensor_m - cfg.tcp_in_sensor_m],
            inertia_diag_kg_m2: [ixx, ixx, 0.5 * m * r * r],
            sensor_in_tcp_m: [0.0, 0.0, -cfg.tcp_in_sensor_m],
            gravity_world_m_s2: [g.x, g.y, g.z],
        }
    }

    /// The reading [Fx Fy Fz Tx Ty Tz] (sensor frame, torque about the sensor origin) the
    /// gripper alone produces at TCP pose `pose` (x y z qw qx qy qz), twist `twist` (v, ω, world)
    /// and acceleration `accel` (TCP linear, angular; world): the reaction to its Newton–Euler
    /// wrench m(a_c − g), I α + ω × I ω.
    pub fn reading(&self, pose: &[f32], twist: &[f32], accel: &[f64; 6]) -> [f64; 6] {
        let q = crate::features::quat_wxyz(&pose[3..7]);
        let rot = q.to_rotation_matrix().into_inner();
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let r = rot * v3(self.com_in_tcp_m);
        let s = rot * v3(self.sensor_in_tcp_m);
        let w = Vector3::new(twist[3] as f64, twist[4] as f64, twist[5] as f64);
        let a_tcp = Vector3::new(accel[0], accel[1], accel[2]);
        let alpha = Vector3::new(accel[3], accel[4], accel[5]);
        let a_com = a_tcp + alpha.cross(&r) + w.cross(&w.cross(&r));
        let f = self.mass_kg * (a_com - v3(self.gravity_world_m_s2));
        let inertia = rot * Matrix3::from_diagonal(&v3(self.inertia_diag_kg_m2)) * rot.transpose();
        let tau = inertia * alpha + w.cross(&(inertia * w)) + (r - s).cross(&f);
        let (fs, ts) = (rot.transpose() * -f, rot.transpose() * -tau);
        [fs.x, fs.y, fs.z, ts.x, ts.y, ts.z]
    }
}

/// Per-stream state of the compensation: the previous robot step and the acceleration.
#[derive(Clone, Copy, Debug, Default)]
pub struct Compensator {
    prev: Option<(f32, [f32; 6])>,
    accel: [f64; 6],
}

impl Compensator {
    /// Forget the previous step (a new toss).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Subtract the gripper's predicted reading from `wrench` (in place), for the robot step
    /// (time `t_s`, `pose`, `twist`) of the same 10 ms bin. Call once per step, in order.
    pub fn compensate(
        &mut self,
        tool: &ToolModel,
        t_s: f32,
        pose: &[f32],
        twist: &[f32],
        wrench: &mut [f32],
    ) {
        if let Some((t0, tw0)) = self.prev {
            let dt = (t_s - t0) as f64;
            // A held (repeated) robot step carries no new motion: keep the last acceleration.
            if dt > 1e-4 {
                for k in 0..6 {
                    self.accel[k] = (twist[k] - tw0[k]) as f64 / dt;
                }
            }
        }
        let mut tw = [0.0f32; 6];
        tw.copy_from_slice(&twist[..6]);
        self.prev = Some((t_s, tw));
        let g = tool.reading(pose, twist, &self.accel);
        for (x, gk) in wrench.iter_mut().zip(g) {
            *x = (*x as f64 - gk) as f32;
        }
    }
}
