//! From dataset rows to network inputs and targets (and back), with normalization.
//!
//! Inputs per modality (paper Fig. 4): end-effector pose x (position + the first two columns of
//! the rotation matrix — a continuous 6-D rotation representation without the sign ambiguity of
//! quaternions or the ±π wrap of rotation vectors — plus the sample's time stamp), velocity ẋ
//! (twist + time stamp) and F/T f (wrench + time stamp). Time stamps are inputs because the
//! streams are asynchronous. The synchronized stream c concatenates pose, twist and wrench on the
//! common clock. Streams are reduced to ~100 Hz: every 5th robot sample; F/T block means of 10.
//!
//! Targets, per waypoint: the CoM displacement from the end-effector position at release (the
//! last robot sample extrapolated to t = 0) and the rotation vector of the mock frame's rotation
//! since release. Both are re-expressed as the paper's absolute p_j and o_j for scoring.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use tossnet_data::loader::TossData;
use tossnet_sim::math::rotvec_continuous;

/// Features per pose sample: position 3 + rotation 6 + time 1.
pub const POSE_DIM: usize = 10;
/// Features per twist sample: twist 6 + time 1.
pub const TWIST_DIM: usize = 7;
/// Features per F/T sample: wrench 6 + time 1.
pub const FT_DIM: usize = 7;
/// Features per synchronized sample: position 3 + rotation 6 + twist 6 + wrench 6.
pub const SYNC_DIM: usize = 21;
/// Outputs per waypoint: displacement 3 + rotation vector 3.
pub const OUT_DIM: usize = 6;
/// Robot samples are kept every this many (500 Hz → 100 Hz).
pub const ROBOT_STRIDE: usize = 5;
/// F/T samples are averaged in blocks of this many (1 kHz → 100 Hz).
pub const FT_BLOCK: usize = 10;

/// Network-ready arrays for a set of tosses (row-major, f32).
#[derive(Clone, Debug, Default)]
pub struct Features {
    /// Tosses.
    pub n: usize,
    /// Pose steps per toss.
    pub tx: usize,
    /// F/T steps per toss.
    pub tf: usize,
    /// Synchronized steps per toss.
    pub tc: usize,
    /// Waypoints per toss.
    pub tw: usize,
    /// Pose inputs `[n, tx, POSE_DIM]`.
    pub pose: Vec<f32>,
    /// Twist inputs `[n, tx, TWIST_DIM]`.
    pub twist: Vec<f32>,
    /// F/T inputs `[n, tf, FT_DIM]`.
    pub ft: Vec<f32>,
    /// Synchronized inputs `[n, tc, SYNC_DIM]`.
    pub sync: Vec<f32>,
    /// Targets `[n, tw, OUT_DIM]` (empty when unknown).
    pub target: Vec<f32>,
    /// Valid waypoints `[n, tw]`.
    pub valid: Vec<bool>,
    /// Release reference per toss: end-effector position at t = 0 and orientation (w, x, y, z).
    pub reference: Vec<([f64; 3], [f64; 4])>,
}

fn rot6(q: &UnitQuaternion<f64>) -> [f64; 6] {
    let m = q.to_rotation_matrix();
    let m = m.matrix();
    [
        m[(0, 0)],
        m[(1, 0)],
        m[(2, 0)],
        m[(0, 1)],
        m[(1, 1)],
        m[(2, 1)],
    ]
}

fn quat(p: &[f32]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        p[3] as f64,
        p[4] as f64,
        p[5] as f64,
        p[6] as f64,
    ))
}

/// Release reference from the last robot sample, extrapolated to t = 0 at constant twist.
pub fn release_reference(
    robot_t: &[f32],
    robot_pose: &[f32],
    robot_twist: &[f32],
) -> ([f64; 3], [f64; 4]) {
    let k = robot_t.len() - 1;
    let p = &robot_pose[7 * k..7 * k + 7];
    let tw = &robot_twist[6 * k..6 * k + 6];
    let dt = -(robot_t[k] as f64);
    let pos = [0, 1, 2].map(|i| p[i] as f64 + tw[i] as f64 * dt);
    let w = Vector3::new(tw[3] as f64, tw[4] as f64, tw[5] as f64);
    let q = UnitQuaternion::from_scaled_axis(w * dt) * quat(p);
    (pos, [q.w, q.i, q.j, q.k])
}

/// Which part of the recorded window the model sees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputWindow {
    /// Seconds before release (≤ the recorded window).
    pub window_s: f64,
}

/// Build features (and targets, if the dataset has them) for every toss of `data`.
pub fn build(data: &TossData, win: InputWindow) -> Result<Features, String> {
    let rec = data.manifest.sim_config.sensor.window_s;
    if !(win.window_s > 0.0 && win.window_s <= rec + 1e-9) {
        return Err(format!(
            "--window: {} s is outside (0, {rec}] s, the window recorded in {}",
            win.window_s,
            data.dir.display()
        ));
    }
    let rt = data.column("robot_t_s");
    let m1 = rt.row_shape[0];
    let m3 = data.column("ft_t_s").row_shape[0];
    let mc = data.sync_t_s.len();
    let rate = data.manifest.sim_config.sensor.robot_rate_hz / ROBOT_STRIDE as f64;
    let tx = ((win.window_s * rate).round() as usize + 1).min(m1.div_ceil(ROBOT_STRIDE));
    let tf = ((win.window_s * data.manifest.sim_config.sensor.ft_rate_hz / FT_BLOCK as f64).round()
        as usize)
        .min(m3 / FT_BLOCK);
    let tc = ((win.window_s * data.manifest.sim_config.sensor.sync_rate_hz).round() as usize + 1)
        .min(mc);
    let tw = data.traj_t_s.len();
    let n = data.len();
    let mut f = Features {
        n,
        tx,
        tf,
        tc,
        tw,
        ..Default::default()
    };
    for i in 0..n {
        let (t, pose, twist) = (
            rt.row(i),
            data.column("robot_pose").row(i),
            data.column("robot_twist").row(i),
        );
        // Robot stream: every ROBOT_STRIDE-th sample, ending at the last one.
        for s in (0..tx).rev() {
            let k = m1 - 1 - s * ROBOT_STRIDE;
            let p = &pose[7 * k..7 * k + 7];
            f.pose.extend(p[..3].iter().copied());
            f.pose.extend(rot6(&quat(p)).iter().map(|&x| x as f32));
            f.pose.push(t[k]);
            f.twist.extend_from_slice(&twist[6 * k..6 * k + 6]);
            f.twist.push(t[k]);
        }
        // F/T: block means ending at the last sample (an anti-aliasing box filter).
        let (ft_t, ft) = (
            data.column("ft_t_s").row(i),
            data.column("ft_wrench").row(i),
        );
        for b in (0..tf).rev() {
            let end = m3 - b * FT_BLOCK;
            let mut acc = [0.0f32; 7];
            for k in end - FT_BLOCK..end {
                for d in 0..6 {
                    acc[d] += ft[6 * k + d];
                }
                acc[6] += ft_t[k];
            }
            f.ft.extend(acc.iter().map(|x| x / FT_BLOCK as f32));
        }
        // Synchronized stream: pose 7 → position 3 + rotation 6, then twist and wrench.
        let sync = data.column("sync").row(i);
        for k in mc - tc..mc {
            let s = &sync[19 * k..19 * k + 19];
            f.sync.extend_from_slice(&s[..3]);
            f.sync
                .extend(rot6(&quat(&s[..7])).iter().map(|&x| x as f32));
            f.sync.extend_from_slice(&s[7..19]);
        }
        let (p_ref, q_ref) = release_reference(t, pose, twist);
        f.reference.push((p_ref, q_ref));
        let tp = data.column("traj_pos").row(i);
        let td = data.column("traj_delta_rotvec").row(i);
        for j in 0..tw {
            for d in 0..3 {
                f.target.push((tp[3 * j + d] as f64 - p_ref[d]) as f32);
            }
            f.target.extend_from_slice(&td[3 * j..3 * j + 3]);
        }
        f.valid
            .extend(data.column("traj_valid").row(i).iter().map(|&v| v > 0.5));
    }
    Ok(f)
}

/// Turn a predicted output row `[tw, OUT_DIM]` into the paper's (p_j, o_j) in the robot frame.
pub fn to_trajectory(
    out: &[f32],
    reference: &([f64; 3], [f64; 4]),
) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let (p, q) = reference;
    let r0 = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    let mut prev = r0.scaled_axis();
    out.chunks_exact(OUT_DIM)
        .map(|o| {
            let pos = Vector3::new(p[0] + o[0] as f64, p[1] + o[1] as f64, p[2] + o[2] as f64);
            let delta = Vector3::new(o[3] as f64, o[4] as f64, o[5] as f64);
            prev = rotvec_continuous(&(UnitQuaternion::from_scaled_axis(delta) * r0), &prev);
            (pos, prev)
        })
        .collect()
}

/// Per-feature affine normalization: (x − mean) / std.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Means.
    pub mean: Vec<f32>,
    /// Standard deviations (floored so constant features stay finite).
    pub std: Vec<f32>,
}

impl Normalizer {
    /// Statistics of `data` viewed as rows of `dim` features.
    pub fn fit(data: &[f32], dim: usize) -> Self {
        let rows = (data.len() / dim).max(1) as f64;
        let mut mean = vec![0.0f64; dim];
        let mut var = vec![0.0f64; dim];
        for r in data.chunks_exact(dim) {
            for d in 0..dim {
                mean[d] += r[d] as f64;
            }
        }
        mean.iter_mut().for_each(|m| *m /= rows);
        for r in data.chunks_exact(dim) {
            for d in 0..dim {
                var[d] += (r[d] as f64 - mean[d]).powi(2);
            }
        }
        Self {
            mean: mean.iter().map(|&m| m as f32).collect(),
            std: var
                .iter()
                .map(|&v| ((v / rows).sqrt().max(1e-6)) as f32)
                .collect(),
        }
    }
    /// Normalize in place.
    pub fn apply(&self, data: &mut [f32]) {
        let dim = self.mean.len();
        for r in data.chunks_exact_mut(dim) {
            for ((x, m), s) in r.iter_mut().zip(&self.mean).zip(&self.std) {
                *x = (*x - m) / s;
            }
        }
    }
    /// Undo [`Normalizer::apply`] in place.
    pub fn invert(&self, data: &mut [f32]) {
        let dim = self.mean.len();
        for r in data.chunks_exact_mut(dim) {
            for ((x, m), s) in r.iter_mut().zip(&self.mean).zip(&self.std) {
                *x = *x * s + m;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalizer_round_trip_and_moments() {
        let data: Vec<f32> = (0..300)
            .map(|i| (i % 3) as f32 * 10.0 + (i / 3) as f32 * 0.01)
            .collect();
        let n = Normalizer::fit(&data, 3);
        let mut x = data.clone();
        n.apply(&mut x);
        for d in 0..3 {
            let col: Vec<f32> = x.iter().skip(d).step_by(3).copied().collect();
            let m = col.iter().sum::<f32>() / col.len() as f32;
            let v = col.iter().map(|c| (c - m) * (c - m)).sum::<f32>() / col.len() as f32;
            assert!(m.abs() < 1e-4 && (v - 1.0).abs() < 1e-3);
        }
        n.invert(&mut x);
        assert!(x.iter().zip(&data).all(|(a, b)| (a - b).abs() < 1e-4));
    }

    #[test]
    fn trajectory_reconstruction_inverts_the_targets() {
        // A target row built from a known trajectory maps back to it.
        let r0 = UnitQuaternion::from_euler_angles(2.5, -0.4, 1.0);
        let reference = ([0.4, 0.0, 0.3], [r0.w, r0.i, r0.j, r0.k]);
        let w = Vector3::new(0.0, 8.0, 3.0);
        let mut out = Vec::new();
        let mut truth = Vec::new();
        let mut prev = r0.scaled_axis();
        for j in 1..=60 {
            let t = 0.01 * j as f64;
            let p = Vector3::new(0.4 + t, 0.0, 0.3 - 4.9 * t * t);
            out.extend([(p.x - 0.4) as f32, p.y as f32, (p.z - 0.3) as f32]);
            out.extend((w * t).iter().map(|&x| x as f32));
            prev = rotvec_continuous(&(UnitQuaternion::from_scaled_axis(w * t) * r0), &prev);
            truth.push((p, prev));
        }
        let traj = to_trajectory(&out, &reference);
        for (a, b) in traj.iter().zip(&truth) {
            assert!((a.0 - b.0).norm() < 1e-6 && (a.1 - b.1).norm() < 1e-5);
        }
    }
}
