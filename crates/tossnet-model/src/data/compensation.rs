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

use nalgebra::{Isometry3, Matrix3, Translation3, Vector3};
use serde::{Deserialize, Serialize};
use tossnet_sim::config::RobotConfig;
use tossnet_sim::robot::ToolStack;
use tossnet_sim::sensor::ft::true_reading;

tossnet_sim::named! {
    /// How the wrist F/T stream is presented to the network.
    #[derive(Default)]
    pub enum FtCompensation as "F/T compensation" {
        /// The sensor reading as recorded (gripper + object), as in runs saved before this
        /// option.
        #[default]
        None = "none",
        /// The reading minus the known gripper's predicted wrench: the object's wrench.
        Tool = "tool",
    }
}

/// The gripper's mass properties as the robot controller knows them (its tool data).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ToolModel {
    /// Gripper mass on the tool side of the sensor [kg].
    pub mass_kg: f64,
    /// Gripper CoM in the TCP frame [m].
    pub com_in_tcp_m: [f64; 3],
    /// Diagonal of the inertia about the CoM, TCP axes [kg·m²].
    pub inertia_diag_kg_m2: [f64; 3],
    /// Its products of inertia (xy, xz, yz) [kg·m²]: zero for the nominal cylinder, set for an
    /// identified gripper (`tossnet calibrate-tool`).
    #[serde(default)]
    pub inertia_offdiag_kg_m2: [f64; 3],
    /// F/T sensor origin in the TCP frame [m] (the sensor axes are the TCP axes).
    pub sensor_in_tcp_m: [f64; 3],
}

impl ToolModel {
    /// The tool of a dataset's robot, as the simulator describes it ([`ToolStack`]).
    pub fn from_robot(cfg: &RobotConfig) -> Self {
        let t = ToolStack::from_config(cfg);
        let v = |x: &Vector3<f64>| [x.x, x.y, x.z];
        Self {
            mass_kg: t.gripper_mass_kg,
            com_in_tcp_m: v(&t.gripper_com_in_tcp_m),
            inertia_diag_kg_m2: v(&t.gripper_inertia_tcp_kg_m2.diagonal()),
            inertia_offdiag_kg_m2: {
                let i = &t.gripper_inertia_tcp_kg_m2;
                [i[(0, 1)], i[(0, 2)], i[(1, 2)]]
            },
            sensor_in_tcp_m: v(&t.sensor_in_tcp().translation.vector),
        }
    }

    /// The inertia about the CoM, TCP axes [kg·m²].
    pub fn inertia_com(&self) -> Matrix3<f64> {
        let (d, o) = (self.inertia_diag_kg_m2, self.inertia_offdiag_kg_m2);
        Matrix3::new(d[0], o[0], o[1], o[0], d[1], o[2], o[1], o[2], d[2])
    }

    /// This tool as a simulator tool stack (the flange side is not needed and left at zero).
    fn stack(&self) -> ToolStack {
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        ToolStack {
            sensor_in_flange: Isometry3::identity(),
            tcp_in_sensor: Translation3::from(-v3(self.sensor_in_tcp_m)).into(),
            gripper_mass_kg: self.mass_kg,
            gripper_com_in_tcp_m: v3(self.com_in_tcp_m),
            gripper_inertia_tcp_kg_m2: self.inertia_com(),
        }
    }

    /// The reading [Fx Fy Fz Tx Ty Tz] (sensor frame, torque about the sensor origin) the
    /// gripper alone produces at TCP pose `pose` (x y z qw qx qy qz), twist `twist` (v, ω, world)
    /// and acceleration `accel` (TCP linear, angular; world): the simulator's Newton–Euler
    /// reading ([`true_reading`]) of the gripper's motion.
    pub fn reading(&self, pose: &[f32], twist: &[f32], accel: &[f64; 6]) -> [f64; 6] {
        let tool = self.stack();
        let p = Vector3::new(pose[0] as f64, pose[1] as f64, pose[2] as f64);
        let tcp = Isometry3::from_parts(p.into(), crate::data::features::quat_wxyz(&pose[3..7]));
        let w = Vector3::new(twist[3] as f64, twist[4] as f64, twist[5] as f64);
        let a = Vector3::new(accel[0], accel[1], accel[2]);
        let alpha = Vector3::new(accel[3], accel[4], accel[5]);
        let body = tool.gripper_motion(&tcp, &w, &a, &alpha);
        true_reading(&(tcp * tool.sensor_in_tcp()), &body, None).into()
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
