//! From dataset rows to network inputs and targets (and back), with normalization.
//!
//! Inputs per modality (paper Fig. 4): end-effector pose x (position + the first two columns of
//! the rotation matrix — a continuous 6-D rotation representation without the sign ambiguity of
//! quaternions or the ±π wrap of rotation vectors — plus the sample's time stamp), velocity ẋ
//! (twist + time stamp) and F/T f (wrench + time stamp). Time stamps are inputs because the
//! streams are asynchronous. The synchronized stream c concatenates pose, twist and wrench on the
//! common clock. Streams are reduced to ~100 Hz: every 5th robot sample; F/T block means of 10.
//!
//! Targets, per waypoint, are residuals over the ballistic guess from the end-effector release
//! state (the last robot sample extrapolated to t = 0; `baseline::ballistic`), which the network
//! can compute from its own inputs: the CoM position minus the ballistic position, and the
//! rotation vector of R^r_b'(t_j)·R_ball(t_j)ᵀ. A zero output is the ballistic guess, so the
//! network learns only what proprioception adds (grasp offset, CoM, slip, tumbling). Outputs are
//! re-expressed as the paper's absolute p_j and o_j for scoring.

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
    /// Release reference per toss: the end-effector state extrapolated to t = 0.
    pub reference: Vec<Reference>,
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

/// End-effector state at release estimated from the last robot sample (constant twist).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference {
    /// Position at t = 0.
    pub position: Vector3<f64>,
    /// Orientation at t = 0.
    pub orientation: UnitQuaternion<f64>,
    /// Linear velocity.
    pub velocity: Vector3<f64>,
    /// Angular velocity.
    pub angular_velocity: Vector3<f64>,
}

impl Reference {
    /// Ballistic guess at time t after release: position and rotation of the mock frame.
    pub fn ballistic(&self, t: f64) -> (Vector3<f64>, UnitQuaternion<f64>) {
        (
            self.position + self.velocity * t + tossnet_sim::math::gravity_world() * (0.5 * t * t),
            UnitQuaternion::from_scaled_axis(self.angular_velocity * t) * self.orientation,
        )
    }
}

/// Release reference from the last robot sample, extrapolated to t = 0 at constant twist.
pub fn release_reference(robot_t: &[f32], robot_pose: &[f32], robot_twist: &[f32]) -> Reference {
    let k = robot_t.len() - 1;
    let p = &robot_pose[7 * k..7 * k + 7];
    let tw = &robot_twist[6 * k..6 * k + 6];
    let dt = -(robot_t[k] as f64);
    let v = Vector3::new(tw[0] as f64, tw[1] as f64, tw[2] as f64);
    let w = Vector3::new(tw[3] as f64, tw[4] as f64, tw[5] as f64);
    Reference {
        position: Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) + v * dt,
        orientation: UnitQuaternion::from_scaled_axis(w * dt) * quat(p),
        velocity: v,
        angular_velocity: w,
    }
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
        let r = release_reference(t, pose, twist);
        f.reference.push(r);
        let tp = data.column("traj_pos").row(i);
        let to = data.column("traj_rotvec").row(i);
        for j in 0..tw {
            let (pb, qb) = r.ballistic(data.traj_t_s[j] as f64);
            let v =
                |a: &[f32]| Vector3::new(a[3 * j] as f64, a[3 * j + 1] as f64, a[3 * j + 2] as f64);
            let dp = v(tp) - pb;
            let dq = (UnitQuaternion::from_scaled_axis(v(to)) * qb.inverse()).scaled_axis();
            f.target
                .extend(dp.iter().chain(dq.iter()).map(|&x| x as f32));
        }
        f.valid
            .extend(data.column("traj_valid").row(i).iter().map(|&v| v > 0.5));
    }
    Ok(f)
}

/// Turn a predicted output row `[tw, OUT_DIM]` at times `t_s` into the paper's (p_j, o_j).
pub fn to_trajectory(out: &[f32], t_s: &[f32], r: &Reference) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let mut prev = r.orientation.scaled_axis();
    out.chunks_exact(OUT_DIM)
        .zip(t_s)
        .map(|(o, &t)| {
            let (pb, qb) = r.ballistic(t as f64);
            let pos = pb + Vector3::new(o[0] as f64, o[1] as f64, o[2] as f64);
            let res = Vector3::new(o[3] as f64, o[4] as f64, o[5] as f64);
            prev = rotvec_continuous(&(UnitQuaternion::from_scaled_axis(res) * qb), &prev);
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
    fn zero_residual_is_the_ballistic_guess() {
        let r0 = UnitQuaternion::from_euler_angles(2.5, -0.4, 1.0);
        let r = Reference {
            position: Vector3::new(0.4, 0.0, 0.3),
            orientation: r0,
            velocity: Vector3::new(1.0, 0.0, 2.0),
            angular_velocity: Vector3::new(0.0, 8.0, 3.0),
        };
        let t: Vec<f32> = (1..=60).map(|j| 0.01 * j as f32).collect();
        let traj = to_trajectory(&vec![0.0; 60 * OUT_DIM], &t, &r);
        let mut prev = r0.scaled_axis();
        for (j, (p, o)) in traj.iter().enumerate() {
            let s = t[j] as f64;
            let expect = Vector3::new(0.4 + s, 0.0, 0.3 + 2.0 * s - 0.5 * 9.80665 * s * s);
            assert!((p - expect).norm() < 1e-6);
            prev = rotvec_continuous(
                &(UnitQuaternion::from_scaled_axis(r.angular_velocity * s) * r0),
                &prev,
            );
            assert!(
                (o - prev).norm() < 1e-9,
                "continuous through π at waypoint {j}"
            );
        }
    }
}
