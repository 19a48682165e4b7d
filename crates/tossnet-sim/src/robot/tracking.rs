//! Joint-space realisation of a toss plan under UR velocity control.
//!
//! The plan is converted to joint positions by IK at the physics rate; the realised motion comes
//! from a velocity-controlled joint model (feed-forward planned velocity plus position feedback,
//! followed by a first-order velocity lag), so the arm lags the plan like a real UR5 does.

use super::arm::Arm;
use super::toss_plan::TossPlan;
use crate::config::RobotConfig;
use nalgebra::{Isometry3, Vector3, Vector6};

/// Why a toss action was rejected.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejection {
    /// One-line reason, e.g. "joint 2 speed 3.30 rad/s exceeds 2.98 rad/s at t = -0.12 s".
    pub reason: String,
}

/// The realised arm motion sampled at the physics rate.
#[derive(Clone, Debug)]
pub struct RealizedMotion {
    /// Physics step [s].
    pub dt_s: f64,
    /// Time of sample k relative to release: t_k = t0_s + k·dt_s; the last sample is at 0.
    pub t0_s: f64,
    /// Realised joint positions [rad].
    pub q: Vec<[f64; 6]>,
    /// Realised joint velocities [rad/s].
    pub qd: Vec<[f64; 6]>,
    /// Realised TCP pose, robot base frame.
    pub tcp_pose: Vec<Isometry3<f64>>,
    /// Realised TCP twist [v; ω], world frame.
    pub tcp_twist: Vec<Vector6<f64>>,
    /// Realised TCP linear acceleration over the step ending at sample k, world frame.
    pub tcp_acceleration: Vec<Vector3<f64>>,
    /// Realised angular acceleration, world frame.
    pub tcp_angular_acceleration: Vec<Vector3<f64>>,
}

impl RealizedMotion {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.q.len()
    }
    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }
    /// Time of sample k.
    pub fn time(&self, k: usize) -> f64 {
        self.t0_s + k as f64 * self.dt_s
    }
    /// Joint state at an arbitrary time by cubic Hermite interpolation of (q, q̇).
    pub fn joint_state_at(&self, t_s: f64) -> ([f64; 6], [f64; 6]) {
        let x = ((t_s - self.t0_s) / self.dt_s).clamp(0.0, (self.len() - 1) as f64);
        let k = (x.floor() as usize).min(self.len() - 2);
        let s = x - k as f64;
        let (mut q, mut qd) = ([0.0; 6], [0.0; 6]);
        for j in 0..6 {
            (q[j], qd[j]) = hermite(
                self.q[k][j],
                self.q[k + 1][j],
                self.qd[k][j],
                self.qd[k + 1][j],
                self.dt_s,
                s,
            );
        }
        (q, qd)
    }
}

/// The UR5's nominal elbow-up, gripper-down configuration facing +x (with the UR5's DH table the
/// arm points along −x at q1 = 0), used to pick the IK branch at the start of a toss (a URDF arm
/// carries its own, [`Arm::home_q_rad`]).
pub const HOME_Q: [f64; 6] = [
    std::f64::consts::PI,
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    0.0,
];

/// Plan joint motion for `plan`, check the arm's limits, and simulate velocity-control tracking.
///
/// The arm rests at the start pose for `settle_s` before the motion (the grasp settles then).
pub fn realize(
    plan: &TossPlan,
    arm: &Arm,
    cfg: &RobotConfig,
    dt_s: f64,
    settle_s: f64,
) -> Result<RealizedMotion, Rejection> {
    let n = ((plan.duration_s + settle_s) / dt_s).round() as usize + 1;
    let t0 = -((n - 1) as f64) * dt_s;
    let speed_limit = arm.max_speed_limit_rad_s() * cfg.joint_speed_margin;
    let reject = |reason: String| Rejection { reason };

    // 1. Planned joint trajectory by IK at knots every PLAN_STRIDE ticks (branch chosen nearest
    // the home configuration); between knots the plan is a cubic Hermite in (q, q̇), whose
    // error over 5 ms is negligible next to the tracking lag, at a fifth of the IK cost.
    let knots: Vec<usize> = (0..n)
        .step_by(PLAN_STRIDE)
        .chain((!(n - 1).is_multiple_of(PLAN_STRIDE)).then_some(n - 1))
        .collect();
    let mut q_plan = Vec::with_capacity(knots.len());
    let mut qd_plan = Vec::with_capacity(knots.len());
    let mut seed = arm.home_q_rad;
    for (i, &k) in knots.iter().enumerate() {
        let t = t0 + k as f64 * dt_s;
        let s = plan.state(t);
        let p = s.pose.translation.vector;
        if p.z < cfg.min_tcp_height_m {
            return Err(reject(format!(
                "TCP height {:.3} m below {:.3} m at t = {t:.3} s",
                p.z, cfg.min_tcp_height_m
            )));
        }
        if p.xy().norm() < cfg.min_tcp_radius_m {
            return Err(reject(format!(
                "TCP {:.3} m from the base axis (< {:.3} m) at t = {t:.3} s",
                p.xy().norm(),
                cfg.min_tcp_radius_m
            )));
        }
        let q = if i == 0 {
            arm.ik_from_home(&s.pose)
                .map_err(|e| reject(format!("start pose: {e}")))?
        } else {
            arm.ik_near(&s.pose, &seed)
                .map_err(|e| reject(format!("t = {t:.3} s: {e}")))?
        };
        if i > 0 {
            let jump = joint_dist(&q, &seed);
            if jump > 2.0 * speed_limit * (k - knots[i - 1]) as f64 * dt_s {
                return Err(reject(format!(
                    "IK branch switch ({jump:.3} rad in one step) at t = {t:.3} s"
                )));
            }
        }
        let twist = Vector6::new(
            s.velocity.x,
            s.velocity.y,
            s.velocity.z,
            s.angular_velocity.x,
            s.angular_velocity.y,
            s.angular_velocity.z,
        );
        let qd = arm
            .joint_velocity(&q, &twist)
            .map_err(|e| reject(format!("t = {t:.3} s: {e}")))?;
        check_joint_limits(arm, &q, &qd, cfg.joint_speed_margin, t).map_err(reject)?;
        q_plan.push(q);
        qd_plan.push(qd);
        seed = q;
    }

    // 2. Velocity-controlled tracking, integrated with 10 sub-steps per physics step: the
    // velocity by explicit Euler on its first-order lag, the position by the trapezoid of the
    // sub-step's velocities, so that q is the integral of q̇ (revision 7). The symplectic form
    // q += h·q̇_new put every pose h/2 = 50 µs ahead of the twist: a robot stream whose pose and
    // twist disagree by 50 µs, which the identification read as 37 µs more F/T latency
    // (docs/results/2026-12-24-mass-bound.md).
    let sub = 10;
    let h = dt_s / sub as f64;
    let mut q = q_plan[0];
    let mut qd = [0.0; 6];
    let mut q_real = Vec::with_capacity(n);
    let mut qd_real = Vec::with_capacity(n);
    q_real.push(q);
    qd_real.push(qd);
    let mut seg = 0;
    for k in 0..n - 1 {
        for i in 0..sub {
            let tick = k as f64 + (i as f64 + 0.5) / sub as f64;
            while tick > knots[seg + 1] as f64 {
                seg += 1;
            }
            let span = (knots[seg + 1] - knots[seg]) as f64;
            let u = (tick - knots[seg] as f64) / span;
            for j in 0..6 {
                let (qp, qdp) = hermite(
                    q_plan[seg][j],
                    q_plan[seg + 1][j],
                    qd_plan[seg][j],
                    qd_plan[seg + 1][j],
                    span * dt_s,
                    u,
                );
                let cmd = qdp + cfg.position_gain_per_s * (qp - q[j]);
                let qdd = (cmd - qd[j]) / cfg.velocity_lag_s;
                let qd_before = qd[j];
                qd[j] += h * qdd;
                q[j] += h * 0.5 * (qd_before + qd[j]);
            }
        }
        let t = t0 + (k + 1) as f64 * dt_s;
        check_joint_limits(arm, &q, &qd, 1.0, t).map_err(|r| reject(format!("tracking: {r}")))?;
        q_real.push(q);
        qd_real.push(qd);
    }

    // 3. Realised TCP kinematics. Accelerations are backward differences of the twist: the mean
    // acceleration over the step ending at sample k, the same convention as the object's
    // Newton–Euler wrench from rapier's velocity updates, so the two are directly comparable.
    let tcp_pose: Vec<_> = q_real.iter().map(|q| arm.tcp_pose(q)).collect();
    let tcp_twist: Vec<_> = q_real
        .iter()
        .zip(&qd_real)
        .map(|(q, qd)| arm.tcp_twist(q, qd))
        .collect();
    let mut acc = vec![Vector3::zeros(); n];
    let mut alpha = vec![Vector3::zeros(); n];
    for k in 1..n {
        let d = (tcp_twist[k] - tcp_twist[k - 1]) / dt_s;
        acc[k] = d.fixed_rows::<3>(0).into_owned();
        alpha[k] = d.fixed_rows::<3>(3).into_owned();
    }
    Ok(RealizedMotion {
        dt_s,
        t0_s: t0,
        q: q_real,
        qd: qd_real,
        tcp_pose,
        tcp_twist,
        tcp_acceleration: acc,
        tcp_angular_acceleration: alpha,
    })
}

/// Physics ticks between IK knots of the planned joint trajectory.
pub const PLAN_STRIDE: usize = 5;

/// Cubic Hermite value and derivative at u ∈ [0, 1] of a span of `h` seconds.
fn hermite(p0: f64, p1: f64, v0: f64, v1: f64, h: f64, u: f64) -> (f64, f64) {
    let (m0, m1) = (v0 * h, v1 * h);
    let (u2, u3) = (u * u, u * u * u);
    let p = (2.0 * u3 - 3.0 * u2 + 1.0) * p0
        + (u3 - 2.0 * u2 + u) * m0
        + (-2.0 * u3 + 3.0 * u2) * p1
        + (u3 - u2) * m1;
    let d = ((6.0 * u2 - 6.0 * u) * p0
        + (3.0 * u2 - 4.0 * u + 1.0) * m0
        + (-6.0 * u2 + 6.0 * u) * p1
        + (3.0 * u2 - 2.0 * u) * m1)
        / h;
    (p, d)
}

fn joint_dist(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Position limits, and speed limits times `speed_margin`.
fn check_joint_limits(
    arm: &Arm,
    q: &[f64; 6],
    qd: &[f64; 6],
    speed_margin: f64,
    t: f64,
) -> Result<(), String> {
    for j in 0..6 {
        let (lo, hi) = (arm.lower_rad[j], arm.upper_rad[j]);
        if q[j] < lo || q[j] > hi || q[j].is_nan() {
            let range = if lo == -hi {
                format!("±{hi:.3} rad")
            } else {
                format!("[{lo:.3}, {hi:.3}] rad")
            };
            return Err(format!(
                "joint {} position {:.3} rad beyond {range} at t = {t:.3} s",
                j + 1,
                q[j]
            ));
        }
        let speed_limit = arm.speed_limit_rad_s[j] * speed_margin;
        if qd[j].abs() > speed_limit {
            return Err(format!(
                "joint {} speed {:.3} rad/s exceeds {:.3} rad/s at t = {t:.3} s",
                j + 1,
                qd[j].abs(),
                speed_limit
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SimConfig;
    use crate::rng::Rng;

    /// The realised positions are the integral of the realised velocities, with no time offset
    /// between them: over each physics step, the mean velocity Δq/dt is the velocity at the
    /// step's midpoint, q̇(t + ½dt + δ) ≈ q̄̇ + δ·q̈ with δ fitted by least squares over a toss. The
    /// symplectic sub-steps of revision 6 gave δ = h/2 = 50 µs.
    #[test]
    fn the_realised_pose_is_the_integral_of_the_realised_velocity() {
        let cfg = SimConfig::default();
        let arm = Arm::from_config(&cfg.robot);
        let mut rng = Rng::new(11);
        let mut fitted = Vec::new();
        for _ in 0..40 {
            let plan = TossPlan::sample(&cfg.toss, &arm, &mut rng);
            let Ok(m) = realize(&plan, &arm, &cfg.robot, cfg.grasp.dt_s, cfg.grasp.settle_s) else {
                continue;
            };
            let dt = m.dt_s;
            let (mut num, mut den) = (0.0, 0.0);
            for k in 1..m.len() - 1 {
                for j in 0..6 {
                    let mean = (m.q[k + 1][j] - m.q[k][j]) / dt;
                    let mid = 0.5 * (m.qd[k + 1][j] + m.qd[k][j]);
                    let acc = (m.qd[k + 1][j] - m.qd[k][j]) / dt;
                    num += (mean - mid) * acc;
                    den += acc * acc;
                }
            }
            fitted.push(num / den);
        }
        assert!(fitted.len() >= 10, "{} tosses realised", fitted.len());
        for d in &fitted {
            assert!(d.abs() < 2e-6, "pose ahead of the twist by {d} s");
        }
    }
}
