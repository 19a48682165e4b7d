//! The arm the simulator drives: the built-in UR5 (DH table, analytic IK) or a six-revolute
//! chain read from a URDF ([`super::chain`]), with per-joint position and speed limits.
//!
//! A URDF whose kinematics equal the UR5's DH table (forward kinematics compared at a fixed
//! set of configurations to 1e-9 m / rad) runs on the UR5's analytic IK — the fast path —
//! with the URDF's limits; any other arm uses damped-least-squares IK seeded from the previous
//! configuration (tracking moves at most a few milliradians between IK calls).

use super::chain::{ArmDescription, SerialChain};
use super::tracking::HOME_Q;
use super::ur5::{solve_joint_velocity, KinematicsError, Ur5};
use nalgebra::{Isometry3, Matrix6, Vector6};
use std::f64::consts::{PI, TAU};

/// Largest flange-pose difference (m, rad) at which a URDF arm counts as the DH UR5.
pub const UR5_MATCH_TOL: f64 = 1e-9;

#[derive(Clone, Debug)]
// Unboxed: an arm is built once per toss and read every millisecond, its size is no cost.
#[allow(clippy::large_enum_variant)]
enum Kinematics {
    Ur5(Ur5),
    Chain(SerialChain),
}

/// A six-joint arm with the tool's TCP.
#[derive(Clone, Debug)]
pub struct Arm {
    kinematics: Kinematics,
    /// Name (the URDF robot's, or "ur5").
    pub name: String,
    /// Tool centre point in the flange frame.
    pub tcp_in_flange: Isometry3<f64>,
    /// Lower position limits [rad].
    pub lower_rad: [f64; 6],
    /// Upper position limits [rad].
    pub upper_rad: [f64; 6],
    /// Speed limits |q̇_i| [rad/s].
    pub speed_limit_rad_s: [f64; 6],
    /// Configuration that picks the IK branch at the start of a toss.
    pub home_q_rad: [f64; 6],
}

impl Arm {
    /// The built-in UR5 (CB3 DH table, ±2π, π rad/s) with the given TCP.
    pub fn ur5(tcp_in_flange: Isometry3<f64>) -> Self {
        let ur5 = Ur5::with_tcp(tcp_in_flange);
        Self {
            name: "ur5".into(),
            lower_rad: [-ur5.joint_limit_rad; 6],
            upper_rad: [ur5.joint_limit_rad; 6],
            speed_limit_rad_s: [ur5.joint_speed_limit_rad_s; 6],
            home_q_rad: HOME_Q,
            tcp_in_flange,
            kinematics: Kinematics::Ur5(ur5),
        }
    }

    /// The arm of a URDF description; the UR5's analytic IK where the kinematics are the UR5's.
    pub fn from_description(d: &ArmDescription, tcp_in_flange: Isometry3<f64>) -> Self {
        let chain = SerialChain::new(d);
        let lower_rad = std::array::from_fn(|i| d.joints[i].lower_rad);
        let upper_rad = std::array::from_fn(|i| d.joints[i].upper_rad);
        let kinematics = if matches_ur5(&chain) {
            let mut ur5 = Ur5::with_tcp(tcp_in_flange);
            // Ur5's IK unwraps each joint within a symmetric range; the per-joint limits are
            // checked on top.
            ur5.joint_limit_rad = lower_rad
                .iter()
                .chain(&upper_rad)
                .fold(0.0_f64, |m, v: &f64| m.max(v.abs()));
            ur5.joint_speed_limit_rad_s = d
                .joints
                .iter()
                .fold(0.0_f64, |m, j| m.max(j.velocity_rad_s));
            Kinematics::Ur5(ur5)
        } else {
            Kinematics::Chain(chain)
        };
        Self {
            kinematics,
            name: d.name.clone(),
            tcp_in_flange,
            lower_rad,
            upper_rad,
            speed_limit_rad_s: std::array::from_fn(|i| d.joints[i].velocity_rad_s),
            home_q_rad: d.home_q_rad,
        }
    }

    /// Whether IK is the UR5's analytic solution.
    pub fn has_analytic_ik(&self) -> bool {
        matches!(self.kinematics, Kinematics::Ur5(_))
    }

    /// Flange pose in the base frame.
    pub fn flange_pose(&self, q: &[f64; 6]) -> Isometry3<f64> {
        match &self.kinematics {
            Kinematics::Ur5(u) => u.flange_pose(q),
            Kinematics::Chain(c) => c.flange_pose(q),
        }
    }

    /// TCP pose in the base frame.
    pub fn tcp_pose(&self, q: &[f64; 6]) -> Isometry3<f64> {
        match &self.kinematics {
            Kinematics::Ur5(u) => u.tcp_pose(q),
            Kinematics::Chain(c) => c.flange_pose(q) * self.tcp_in_flange,
        }
    }

    /// Geometric Jacobian of the TCP, base frame.
    pub fn jacobian(&self, q: &[f64; 6]) -> Matrix6<f64> {
        match &self.kinematics {
            Kinematics::Ur5(u) => u.jacobian(q),
            Kinematics::Chain(c) => c.jacobian(q, &self.tcp_in_flange),
        }
    }

    /// TCP twist [v; ω] (base frame) for joint velocity qd.
    pub fn tcp_twist(&self, q: &[f64; 6], qd: &[f64; 6]) -> Vector6<f64> {
        self.jacobian(q) * Vector6::from_column_slice(qd)
    }

    /// Joint velocity that realises a TCP twist; Err(Singular) if σ_min(J) is below
    /// [`super::ur5::SINGULAR_SIGMA_MIN`].
    pub fn joint_velocity(
        &self,
        q: &[f64; 6],
        twist: &Vector6<f64>,
    ) -> Result<[f64; 6], KinematicsError> {
        solve_joint_velocity(&self.jacobian(q), twist)
    }

    /// IK solution near `seed`, within the limits.
    pub fn ik_near(
        &self,
        target: &Isometry3<f64>,
        seed: &[f64; 6],
    ) -> Result<[f64; 6], KinematicsError> {
        let q = match &self.kinematics {
            Kinematics::Ur5(u) => u.ik_near(target, seed)?,
            Kinematics::Chain(c) => c.ik_near(&self.tcp_in_flange, target, seed)?,
        };
        self.within_position_limits(&q)?;
        Ok(q)
    }

    /// IK solution for the first pose of a motion: the branch nearest [`Self::home_q_rad`].
    ///
    /// UR5: all analytic branches, the nearest to home polished by `ik_near`. Chain: DLS from
    /// home, then from home with each joint in turn shifted by ±π/2 (a different branch of the
    /// shoulder, elbow or wrist), keeping the converged solution nearest home.
    pub fn ik_from_home(&self, target: &Isometry3<f64>) -> Result<[f64; 6], KinematicsError> {
        let home = self.home_q_rad;
        match &self.kinematics {
            Kinematics::Ur5(u) => {
                let sols = u.ik_all(target);
                let best = sols
                    .iter()
                    .min_by(|a, b| joint_dist(a, &home).total_cmp(&joint_dist(b, &home)))
                    .ok_or_else(|| KinematicsError::Unreachable {
                        reason: "start pose unreachable".into(),
                    })?;
                self.ik_near(target, best)
            }
            Kinematics::Chain(c) => {
                let mut best: Option<[f64; 6]> = None;
                let mut last_err = None;
                let mut seeds = vec![home];
                for k in 0..6 {
                    for s in [-PI / 2.0, PI / 2.0] {
                        let mut q = home;
                        q[k] += s;
                        seeds.push(q);
                    }
                }
                for seed in &seeds {
                    match c
                        .ik_near(&self.tcp_in_flange, target, seed)
                        .and_then(|q| self.within_position_limits(&q).map(|_| q))
                    {
                        Ok(q) => {
                            if best.is_none_or(|b| joint_dist(&q, &home) < joint_dist(&b, &home)) {
                                best = Some(q);
                            }
                            if seed == &home {
                                // The home seed's own branch is the one wanted.
                                break;
                            }
                        }
                        Err(e) => last_err = Some(e),
                    }
                }
                best.ok_or_else(|| {
                    last_err.unwrap_or(KinematicsError::Unreachable {
                        reason: "start pose unreachable".into(),
                    })
                })
            }
        }
    }

    /// Err names the first joint (1-based) beyond its position limit.
    pub fn within_position_limits(&self, q: &[f64; 6]) -> Result<(), KinematicsError> {
        for (i, &v) in q.iter().enumerate() {
            if v.is_nan() || v < self.lower_rad[i] || v > self.upper_rad[i] {
                let limit_rad = if v < self.lower_rad[i] {
                    self.lower_rad[i]
                } else {
                    self.upper_rad[i]
                };
                return Err(KinematicsError::JointLimit {
                    joint: i + 1,
                    value_rad: v,
                    limit_rad,
                });
            }
        }
        Ok(())
    }

    /// Check position and speed limits; Err names the joint (1-based), the value and the limit.
    pub fn check_limits(&self, q: &[f64; 6], qd: &[f64; 6]) -> Result<(), KinematicsError> {
        self.within_position_limits(q)?;
        for (i, &v) in qd.iter().enumerate() {
            if v.is_nan() || v.abs() > self.speed_limit_rad_s[i] {
                return Err(KinematicsError::SpeedLimit {
                    joint: i + 1,
                    value_rad_s: v,
                    limit_rad_s: self.speed_limit_rad_s[i],
                });
            }
        }
        Ok(())
    }

    /// The fastest joint's speed limit [rad/s].
    pub fn max_speed_limit_rad_s(&self) -> f64 {
        self.speed_limit_rad_s.iter().fold(0.0, |m, &v| m.max(v))
    }
}

/// Whether a chain's flange pose equals the DH UR5's (base frame to flange frame).
fn matches_ur5(chain: &SerialChain) -> bool {
    let ur5 = Ur5::default();
    // Configurations that move every joint through a different angle, and zero.
    let qs: [[f64; 6]; 4] = [
        [0.0; 6],
        [0.3, -1.1, 1.7, -2.3, 0.9, 2.9],
        [-2.5, 0.4, -0.8, 1.3, -1.9, -0.6],
        [TAU - 0.2, -PI + 0.1, 2.2, 0.7, 3.0, -TAU + 0.4],
    ];
    qs.iter().all(|q| {
        let a = chain.flange_pose(q);
        let b = ur5.flange_pose(q);
        let dp = (a.translation.vector - b.translation.vector).amax();
        let dr = (a.rotation.inverse() * b.rotation).angle();
        dp < UR5_MATCH_TOL && dr < UR5_MATCH_TOL
    })
}

fn joint_dist(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
