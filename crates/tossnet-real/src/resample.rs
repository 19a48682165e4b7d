//! The motion-capture track at the dataset's waypoint times.
//!
//! Between frames the pose is the quadratic (Lagrange) through the three nearest valid
//! frames: exact for the CoM's free-flight parabola, and for the orientation a quadratic in
//! the rotation vector relative to the first of them, R(t) = R_a·Exp(φ(t)). Velocities are the
//! quadratic's derivative, the angular one through the right Jacobian,
//! ω = R(t)·J_r(φ)·φ̇ with J_r(φ) = I − (1 − cos θ)/θ²·[φ]× + (θ − sin θ)/θ³·[φ]×².
//! A time within 1 ns of a frame returns that frame. A time whose neighbouring valid frames
//! are more than `max_gap_s` apart (an occlusion, the object out of the volume) has no
//! sample.

use nalgebra::{Isometry3, Matrix3, UnitQuaternion, Vector3};
use tossnet_sim::math::skew;

/// A valid frame: the object frame in the robot base frame at time `t_s` (robot clock,
/// relative to release).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// Time [s].
    pub t_s: f64,
    /// CoM in the base frame [m].
    pub com_m: Vector3<f64>,
    /// Object frame orientation in the base frame.
    pub orientation: UnitQuaternion<f64>,
}

/// The track's state at one time.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    /// CoM [m].
    pub com_m: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
    /// CoM velocity [m/s].
    pub velocity_m_s: Vector3<f64>,
    /// Angular velocity [rad/s], base frame.
    pub angular_velocity_rad_s: Vector3<f64>,
}

/// Frames of an object frame track (poses of the object frame) turned into CoM frames.
pub fn com_frames(
    t_s: &[f64],
    object_pose: &[Isometry3<f64>],
    com_in_object_m: &Vector3<f64>,
) -> Vec<Frame> {
    t_s.iter()
        .zip(object_pose)
        .map(|(&t, p)| Frame {
            t_s: t,
            com_m: (p * nalgebra::Point3::from(*com_in_object_m)).coords,
            orientation: p.rotation,
        })
        .collect()
}

fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let th = phi.norm();
    let k = skew(phi);
    if th < 1e-6 {
        return Matrix3::identity() - 0.5 * k + k * k / 6.0;
    }
    Matrix3::identity() - (1.0 - th.cos()) / (th * th) * k
        + (th - th.sin()) / (th * th * th) * k * k
}

/// Lagrange weights of the value and the derivative at `t` for nodes `ts`.
#[allow(clippy::needless_range_loop)] // the index pairs (i, j, k) are the formula
fn weights(ts: &[f64], t: f64) -> (Vec<f64>, Vec<f64>) {
    let n = ts.len();
    let mut w = vec![0.0; n];
    let mut dw = vec![0.0; n];
    for i in 0..n {
        let mut l = 1.0;
        let mut denom = 1.0;
        for j in 0..n {
            if j != i {
                l *= t - ts[j];
                denom *= ts[i] - ts[j];
            }
        }
        w[i] = l / denom;
        let mut d = 0.0;
        for k in 0..n {
            if k == i {
                continue;
            }
            let mut p = 1.0;
            for j in 0..n {
                if j != i && j != k {
                    p *= t - ts[j];
                }
            }
            d += p;
        }
        dw[i] = d / denom;
    }
    (w, dw)
}

/// The track at `t` from the frames at or before it only (the last three within
/// `max_gap_s` of each other): the state of the object in the hand at the open command, before
/// the opening fingers act on it.
pub fn sample_before(frames: &[Frame], t: f64, max_gap_s: f64) -> Option<Sample> {
    let k = frames.partition_point(|f| f.t_s <= t + 1e-9);
    if k < 3 || t - frames[k - 1].t_s > max_gap_s {
        return None;
    }
    let nodes = [k - 3, k - 2, k - 1];
    if frames[k - 1].t_s - frames[k - 3].t_s > 2.0 * max_gap_s {
        return None;
    }
    Some(fit(frames, &nodes, t, None))
}

/// The track at `t`, or `None` when no valid frames bracket it within `max_gap_s`.
pub fn sample(frames: &[Frame], t: f64, max_gap_s: f64) -> Option<Sample> {
    const EXACT_S: f64 = 1e-9;
    let n = frames.len();
    let k = frames.partition_point(|f| f.t_s < t - EXACT_S);
    let near = |a: usize, b: usize| frames[b].t_s - frames[a].t_s <= max_gap_s;
    let exact = k < n && (frames[k].t_s - t).abs() <= EXACT_S;
    // The nodes: the bracket (or the exact frame) and the nearest third frame.
    let mut nodes: Vec<usize> = if exact {
        let mut v = vec![k];
        if k > 0 && near(k - 1, k) {
            v.insert(0, k - 1);
        }
        if k + 1 < n && near(k, k + 1) {
            v.push(k + 1);
        }
        v
    } else {
        if k == 0 || k >= n || !near(k - 1, k) {
            return None;
        }
        vec![k - 1, k]
    };
    if nodes.len() == 2 {
        let (a, b) = (nodes[0], nodes[1]);
        let before = (a > 0 && near(a - 1, a)).then(|| a - 1);
        let after = (b + 1 < n && near(b, b + 1)).then_some(b + 1);
        match (before, after) {
            (Some(x), Some(y)) => {
                if t - frames[x].t_s <= frames[y].t_s - t {
                    nodes.insert(0, x)
                } else {
                    nodes.push(y)
                }
            }
            (Some(x), None) => nodes.insert(0, x),
            (None, Some(y)) => nodes.push(y),
            (None, None) => {}
        }
    }
    Some(fit(frames, &nodes, t, exact.then_some(k)))
}

/// The Lagrange fit through `nodes` at `t`; `exact`: the frame returned as the value.
fn fit(frames: &[Frame], nodes: &[usize], t: f64, exact: Option<usize>) -> Sample {
    let ts: Vec<f64> = nodes.iter().map(|&i| frames[i].t_s).collect();
    let q_ref = frames[nodes[0]].orientation;
    let phis: Vec<Vector3<f64>> = nodes
        .iter()
        .map(|&i| (q_ref.inverse() * frames[i].orientation).scaled_axis())
        .collect();
    let (w, dw) = if nodes.len() == 1 {
        (vec![1.0], vec![0.0])
    } else {
        weights(&ts, t)
    };
    let mut c = Vector3::zeros();
    let mut v = Vector3::zeros();
    let mut phi = Vector3::zeros();
    let mut dphi = Vector3::zeros();
    for (m, &i) in nodes.iter().enumerate() {
        c += w[m] * frames[i].com_m;
        v += dw[m] * frames[i].com_m;
        phi += w[m] * phis[m];
        dphi += dw[m] * phis[m];
    }
    let (com_m, orientation) = match exact {
        Some(k) => (frames[k].com_m, frames[k].orientation),
        None => (c, q_ref * UnitQuaternion::from_scaled_axis(phi)),
    };
    let omega_body = right_jacobian(&phi) * dphi;
    Sample {
        com_m,
        orientation,
        velocity_m_s: v,
        angular_velocity_rad_s: orientation * omega_body,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tossnet_sim::math::gravity_world;

    /// A body in free flight: parabolic CoM, constant spin about a fixed axis.
    fn flight(t: f64) -> Frame {
        let p0 = Vector3::new(0.3, -0.2, 0.5);
        let v0 = Vector3::new(1.5, 0.4, 2.0);
        let w = Vector3::new(3.0, -8.0, 5.0);
        Frame {
            t_s: t,
            com_m: p0 + v0 * t + 0.5 * gravity_world() * t * t,
            orientation: UnitQuaternion::from_scaled_axis(w * t)
                * UnitQuaternion::from_euler_angles(0.2, -0.4, 1.0),
        }
    }

    #[test]
    fn parabola_and_spin_are_recovered_between_frames() {
        let rate = 240.0;
        let frames: Vec<Frame> = (0..100).map(|k| flight(k as f64 / rate)).collect();
        for j in 1..30 {
            let t = j as f64 * 0.01;
            let s = sample(&frames, t, 0.025).expect("bracketed");
            let truth = flight(t);
            // A quadratic is exact on a parabola: only rounding is left.
            assert!(
                (s.com_m - truth.com_m).norm() < 1e-12,
                "{}",
                (s.com_m - truth.com_m).norm()
            );
            let v = Vector3::new(1.5, 0.4, 2.0) + gravity_world() * t;
            assert!((s.velocity_m_s - v).norm() < 1e-9);
            // A rotation at constant rate is the exponential of a linear φ in the world
            // frame; the quadratic in the body-side log misses it by O((ω·dt)³).
            assert!(s.orientation.angle_to(&truth.orientation) < 1e-5);
            let w = Vector3::new(3.0, -8.0, 5.0);
            assert!((s.angular_velocity_rad_s - w).norm() < 1e-3 * w.norm());
        }
    }

    #[test]
    fn exact_frames_are_returned_and_gaps_have_no_sample() {
        let mut frames: Vec<Frame> = (0..50).map(|k| flight(k as f64 / 100.0)).collect();
        let s = sample(&frames, 0.2, 0.025).unwrap();
        assert_eq!(s.com_m, frames[20].com_m);
        // Frames 30..40 occluded: a 110 ms gap.
        frames.drain(30..40);
        assert!(sample(&frames, 0.35, 0.025).is_none());
        assert!(sample(&frames, 0.285, 0.025).is_some());
        // Outside the track.
        assert!(sample(&frames, -0.01, 0.025).is_none());
        assert!(sample(&frames, 0.6, 0.025).is_none());
    }
}
