//! Asynchronous sensor streams (each on its own clock, with jitter) and the synchronized stream.

use crate::math::{pose7, quat_continuous};
use crate::rng::Rng;
use crate::robot::arm::Arm;
use crate::robot::tracking::RealizedMotion;
use nalgebra::{Quaternion, UnitQuaternion};

/// Sample times of a stream at `rate_hz` covering the last `window_s` before release.
///
/// The stream's clock has a random phase relative to release (the robot does not release on a
/// sample tick) and each stamp jitters uniformly by ±`jitter_s`; stamps stay ≤ 0 and increasing.
pub fn sample_times(window_s: f64, rate_hz: f64, jitter_s: f64, rng: &mut Rng) -> Vec<f64> {
    let n = (window_s * rate_hz).round() as usize + 1;
    let period = 1.0 / rate_hz;
    let phase = rng.range(0.0, period);
    let mut t: Vec<f64> = (0..n)
        .map(|k| -phase - (n - 1 - k) as f64 * period + rng.range(-jitter_s, jitter_s))
        .collect();
    if let Some(last) = t.last_mut() {
        *last = last.min(0.0);
    }
    t
}

/// Robot state samples: TCP pose (x, y, z, qw, qx, qy, qz) and twist (v, ω), world frame.
#[derive(Clone, Debug, Default)]
pub struct RobotStream {
    /// Time stamps relative to release [s].
    pub t_s: Vec<f64>,
    /// Measured TCP poses.
    pub pose: Vec<[f64; 7]>,
    /// Measured TCP twists.
    pub twist: Vec<[f64; 6]>,
}

/// Measure the robot state at `times`: realised joints + encoder noise, then forward kinematics.
pub fn robot_stream(
    motion: &RealizedMotion,
    arm: &Arm,
    times: &[f64],
    q_noise_rad: f64,
    qd_noise_rad_s: f64,
    rng: &mut Rng,
) -> RobotStream {
    let mut out = RobotStream::default();
    let mut prev_q = UnitQuaternion::identity();
    for (i, &t) in times.iter().enumerate() {
        let (mut q, mut qd) = motion.joint_state_at(t);
        for j in 0..6 {
            q[j] += rng.gauss(q_noise_rad);
            qd[j] += rng.gauss(qd_noise_rad_s);
        }
        let mut pose = arm.tcp_pose(&q);
        // Keep quaternion signs continuous along the stream (q and −q are one rotation).
        if i > 0 {
            pose.rotation = quat_continuous(&pose.rotation, &prev_q);
        } else if pose.rotation.w < 0.0 {
            pose.rotation = UnitQuaternion::new_unchecked(-pose.rotation.into_inner());
        }
        prev_q = pose.rotation;
        let tw = arm.tcp_twist(&q, &qd);
        out.t_s.push(t);
        out.pose.push(pose7(&pose));
        out.twist.push([tw[0], tw[1], tw[2], tw[3], tw[4], tw[5]]);
    }
    out
}

/// Times of the synchronized stream: a common clock ending exactly at release.
pub fn sync_times(window_s: f64, rate_hz: f64) -> Vec<f64> {
    let n = (window_s * rate_hz).round() as usize + 1;
    (0..n).map(|k| -((n - 1 - k) as f64) / rate_hz).collect()
}

/// Linear interpolation of a stream of `D`-vectors at time `t`; outside the sampled span the
/// nearest sample is held (no look-ahead past the last measurement).
pub fn interp<const D: usize>(t_s: &[f64], x: &[[f64; D]], t: f64) -> [f64; D] {
    if t <= t_s[0] {
        return x[0];
    }
    let last = t_s.len() - 1;
    if t >= t_s[last] {
        return x[last];
    }
    let k = t_s.partition_point(|&s| s <= t) - 1;
    let s = (t - t_s[k]) / (t_s[k + 1] - t_s[k]);
    let mut out = [0.0; D];
    for i in 0..D {
        out[i] = x[k][i] + s * (x[k + 1][i] - x[k][i]);
    }
    out
}

/// Synchronized multimodal sample: pose (7) + twist (6) + wrench (6) resampled on `times`.
pub fn synchronize(
    robot: &RobotStream,
    ft_t_s: &[f64],
    ft: &[[f64; 6]],
    times: &[f64],
) -> Vec<[f64; 19]> {
    times
        .iter()
        .map(|&t| {
            let mut pose = interp(&robot.t_s, &robot.pose, t);
            // Normalised lerp of neighbouring (sign-continuous) quaternions.
            let q = Quaternion::new(pose[3], pose[4], pose[5], pose[6]).normalize();
            pose[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
            let tw = interp(&robot.t_s, &robot.twist, t);
            let w = interp(ft_t_s, ft, t);
            let mut out = [0.0; 19];
            out[..7].copy_from_slice(&pose);
            out[7..13].copy_from_slice(&tw);
            out[13..].copy_from_slice(&w);
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_times_are_ordered_in_window_and_async() {
        let mut rng = Rng::new(5);
        let a = sample_times(1.0, 500.0, 0.0002, &mut rng);
        let b = sample_times(1.0, 500.0, 0.0002, &mut rng);
        assert_eq!(a.len(), 501);
        assert!(a.windows(2).all(|w| w[1] > w[0]));
        assert!(*a.last().unwrap() <= 0.0 && *a.last().unwrap() > -0.0025);
        assert!(a[0] < -0.999 && a[0] > -1.0025);
        assert!(
            (a[10] - b[10]).abs() > 1e-9,
            "streams have independent phases"
        );
    }

    #[test]
    fn interp_is_exact_on_linear_signals_and_holds_outside() {
        let t: Vec<f64> = (0..10)
            .map(|k| -1.0 + 0.1 * k as f64 + 0.01 * (k % 3) as f64)
            .collect();
        let x: Vec<[f64; 2]> = t.iter().map(|&s| [2.0 * s + 1.0, -s]).collect();
        for &q in &[-0.95, -0.5, -0.33] {
            let v = interp(&t, &x, q);
            assert!((v[0] - (2.0 * q + 1.0)).abs() < 1e-12 && (v[1] + q).abs() < 1e-12);
        }
        assert_eq!(interp(&t, &x, 5.0), x[9]);
        assert_eq!(interp(&t, &x, -5.0), x[0]);
    }
}
