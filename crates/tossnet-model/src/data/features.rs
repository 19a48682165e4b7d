//! From dataset rows to network inputs and targets (and back), with normalization.
//!
//! Inputs per modality (paper Fig. 4): end-effector pose x (position + the first two columns of
//! the rotation matrix — a continuous 6-D rotation representation without the sign ambiguity of
//! quaternions or the ±π wrap of rotation vectors — plus the sample's time stamp), velocity ẋ
//! (twist + time stamp) and F/T f (wrench + time stamp). Time stamps are inputs because the
//! streams are asynchronous. The synchronized stream c concatenates pose, twist and wrench on the
//! common clock. Every stream is reduced to one step per 10 ms bin on a grid anchored at the
//! release (bin b holds time stamps t with round(−t / 10 ms) = b, b = 0 … round(window / 10 ms)):
//! the last robot (or synchronized) sample of each bin, the mean of each bin's F/T samples (an
//! anti-aliasing box filter). An empty bin repeats the previous step (zero-order hold). The rule
//! depends only on time stamps, so the streaming predictor (`realtime`) applies it sample by
//! sample and reproduces these batched features exactly.
//!
//! Targets, per waypoint, are residuals over the ballistic guess from the end-effector release
//! state (the robot stream carried to t = 0: by a straight-line fit of its last 16 ms of twist,
//! [`ReleaseEstimate::LineFit`], or, in older runs, the last sample; `baseline::ballistic`),
//! which the network
//! can compute from its own inputs: the CoM position minus the ballistic position, and the
//! rotation vector of R^r_b'(t_j)·R_ball(t_j)ᵀ. A zero output is the ballistic guess, so the
//! network learns only what proprioception adds (grasp offset, CoM, slip, tumbling). The
//! residuals can instead be expressed in the gripper frame at release ([`ResidualFrame`]), where
//! they depend on the grasp and the object only. Outputs are re-expressed as the
//! paper's absolute p_j and o_j for scoring.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use tossnet_data::loader::TossData;
use tossnet_sim::math::rotvec_continuous;

use crate::data::compensation::{Compensator, ToolModel};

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
/// Width of one input step (the 100 Hz grid), seconds.
pub const BIN_S: f64 = 0.01;
/// Largest raw sample handled by a [`Binner`] (the synchronized row has 19 values).
pub const MAX_RAW: usize = 19;

/// The bin of a time stamp relative to release (≥ 0 before release).
pub fn bin_of(t_s: f32) -> i64 {
    (-(t_s as f64) / BIN_S).round() as i64
}

/// Steps per stream for an input window: bins round(window / 10 ms) … 0.
pub fn steps_for(window_s: f64) -> usize {
    (window_s / BIN_S).round() as usize + 1
}

/// Why a raw sample was not accepted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SampleError {
    /// A value or the time stamp is NaN or infinite.
    #[error("NaN or infinite value")]
    NonFinite,
    /// The time stamp is after the release (t > 0).
    #[error("time stamp after release (t > 0)")]
    AfterRelease,
    /// The time stamp is not later than the previous accepted one (out of order or duplicate).
    #[error("time stamp not later than the previous sample")]
    NotIncreasing,
    /// Wrong number of values for the stream.
    #[error("wrong number of values")]
    WrongLength,
    /// The orientation quaternion is far from unit length (|q| outside [0.9, 1.1]).
    #[error("orientation quaternion is not unit length")]
    BadQuaternion,
}

/// Check a raw sample: `dim` finite values, a finite time stamp t ≤ 0 later than `last_t`.
pub fn validate(t_s: f32, values: &[f32], dim: usize, last_t: f32) -> Result<(), SampleError> {
    if values.len() != dim {
        return Err(SampleError::WrongLength);
    }
    if !t_s.is_finite() || values.iter().any(|v| !v.is_finite()) {
        return Err(SampleError::NonFinite);
    }
    if t_s > 0.0 {
        return Err(SampleError::AfterRelease);
    }
    if t_s <= last_t {
        return Err(SampleError::NotIncreasing);
    }
    Ok(())
}

/// Check the quaternion (w x y z) of a pose: near unit length, so normalizing it is harmless.
pub fn validate_quat(q: &[f32]) -> Result<(), SampleError> {
    let n2: f32 = q.iter().map(|x| x * x).sum();
    if (0.81..=1.21).contains(&n2) {
        Ok(())
    } else {
        Err(SampleError::BadQuaternion)
    }
}

/// How a bin summarizes its samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinMode {
    /// The last sample of the bin (robot and synchronized streams).
    Last,
    /// The mean of the bin's samples and time stamps (F/T).
    Mean,
}

/// Reduces one raw stream to one step per 10 ms bin, sample by sample, without allocating.
#[derive(Clone, Debug)]
pub struct Binner {
    mode: BinMode,
    dim: usize,
    oldest_bin: i64,
    current: Option<i64>,
    acc: [f32; MAX_RAW],
    t_acc: f32,
    count: u32,
    held: [f32; MAX_RAW],
    held_t: f32,
    last_t: f32,
    steps: usize,
}

impl Binner {
    /// A binner for samples of `dim` values over the last `window_s` seconds.
    pub fn new(mode: BinMode, dim: usize, window_s: f64) -> Self {
        assert!(dim <= MAX_RAW);
        Self {
            mode,
            dim,
            oldest_bin: steps_for(window_s) as i64 - 1,
            current: None,
            acc: [0.0; MAX_RAW],
            t_acc: 0.0,
            count: 0,
            held: [0.0; MAX_RAW],
            held_t: 0.0,
            last_t: f32::NEG_INFINITY,
            steps: 0,
        }
    }

    /// Forget all samples (start a new toss).
    pub fn reset(&mut self) {
        self.current = None;
        self.last_t = f32::NEG_INFINITY;
        self.steps = 0;
    }

    /// Steps emitted so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Close the current bin: emit its summary, then hold it through empty bins down to `to`.
    fn close(&mut self, to: i64, emit: &mut impl FnMut(&[f32], f32)) {
        let Some(b) = self.current else { return };
        if self.mode == BinMode::Mean {
            let n = self.count as f32;
            for d in 0..self.dim {
                self.held[d] = self.acc[d] / n;
            }
            self.held_t = self.t_acc / n;
        }
        for _ in to..b {
            emit(&self.held[..self.dim], self.held_t);
            self.steps += 1;
        }
        self.current = None;
    }

    /// Add a sample; `emit(values, t)` receives every completed step.
    pub fn push(
        &mut self,
        t_s: f32,
        values: &[f32],
        emit: &mut impl FnMut(&[f32], f32),
    ) -> Result<(), SampleError> {
        validate(t_s, values, self.dim, self.last_t)?;
        self.last_t = t_s;
        let b = bin_of(t_s);
        if b > self.oldest_bin {
            return Ok(());
        }
        if self.current.is_some_and(|c| c != b) {
            self.close(b, emit);
        }
        if self.current.is_none() {
            self.current = Some(b);
            self.acc = [0.0; MAX_RAW];
            self.t_acc = 0.0;
            self.count = 0;
        }
        match self.mode {
            BinMode::Last => {
                self.held[..self.dim].copy_from_slice(values);
                self.held_t = t_s;
            }
            BinMode::Mean => {
                for (a, v) in self.acc.iter_mut().zip(values) {
                    *a += v;
                }
                self.t_acc += t_s;
                self.count += 1;
            }
        }
        Ok(())
    }

    /// At release: emit the last bin and hold it down to bin 0.
    pub fn finish(&mut self, emit: &mut impl FnMut(&[f32], f32)) {
        // Bin −1 is the first after release, so the hold fills bins … 0.
        self.close(-1, emit);
    }
}

/// Bin a whole recorded stream (`values` holds `dim` per time stamp): the steps emitted, or the
/// index and reason of the first rejected sample.
pub fn bin_stream(
    mode: BinMode,
    dim: usize,
    window_s: f64,
    times: &[f32],
    values: &[f32],
    emit: &mut impl FnMut(&[f32], f32),
) -> Result<usize, (usize, SampleError)> {
    let mut b = Binner::new(mode, dim, window_s);
    for (k, (&t, v)) in times.iter().zip(values.chunks_exact(dim)).enumerate() {
        b.push(t, v, emit).map_err(|e| (k, e))?;
    }
    b.finish(emit);
    Ok(b.steps())
}

/// Pose features of a raw pose sample (x y z qw qx qy qz) at time t.
pub fn pose_features(p: &[f32], t: f32, out: &mut [f32]) {
    out[..3].copy_from_slice(&p[..3]);
    for (o, r) in out[3..9].iter_mut().zip(rot6(&quat(p))) {
        *o = r as f32;
    }
    out[9] = t;
}

/// Synchronized features of a raw sync row (pose 7, twist 6, wrench 6).
pub fn sync_features(s: &[f32], out: &mut [f32]) {
    out[..3].copy_from_slice(&s[..3]);
    for (o, r) in out[3..9].iter_mut().zip(rot6(&quat(&s[..7]))) {
        *o = r as f32;
    }
    out[9..21].copy_from_slice(&s[7..19]);
}

/// Tool-compensate the wrench of a synchronized row (pose 7, twist 6, wrench 6) at time `t_s`
/// in place, with the stream's own previous row for the acceleration.
pub fn compensate_sync(comp: &mut Compensator, tool: &ToolModel, t_s: f32, row: &mut [f32; 19]) {
    let (robot, wrench) = row.split_at_mut(13);
    comp.compensate(tool, t_s, &robot[..7], &robot[7..13], wrench);
}

/// Value-and-time features (twist, F/T): the values followed by t.
pub fn timed_features(v: &[f32], t: f32, out: &mut [f32]) {
    out[..v.len()].copy_from_slice(v);
    out[v.len()] = t;
}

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
    /// Payload identification features `[n, phys::data::STATIC_DIM]` (phys-TossNet only;
    /// empty unless set by `phys::data::identification`).
    pub statics: Vec<f32>,
}

/// The first two columns of the rotation matrix (the 6-D rotation representation).
pub fn rot6(q: &UnitQuaternion<f64>) -> [f64; 6] {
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

/// A unit quaternion from four f32 values (w, x, y, z), normalized.
pub fn quat_wxyz(q: &[f32]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        q[0] as f64,
        q[1] as f64,
        q[2] as f64,
        q[3] as f64,
    ))
}

/// The orientation of a pose (x y z qw qx qy qz).
fn quat(p: &[f32]) -> UnitQuaternion<f64> {
    quat_wxyz(&p[3..7])
}

/// End-effector state at release estimated from the robot stream ([`ReleaseEstimate`]).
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
    release_reference_with(
        ReleaseEstimate::LastSample,
        robot_t,
        robot_pose,
        robot_twist,
    )
}

/// How the end-effector's state at release (t = 0) is estimated from the robot stream.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReleaseEstimate {
    /// The last sample's twist held constant to t = 0 (runs saved before the choice existed).
    #[default]
    LastSample,
    /// The twist fitted by a straight line over the last [`LINE_FIT_S`] of samples and
    /// evaluated at t = 0: the last sample, 0–2 ms old at 500 Hz, misses the TCP's
    /// acceleration (8.4 mm/s median on O_s).
    LineFit,
}

/// How far back the straight-line twist fit reaches [s].
pub const LINE_FIT_S: f32 = 0.016;

/// Most twist samples the fit takes (more than 16 ms holds at 2 kHz and below).
pub const LINE_FIT_MAX: usize = 32;

/// The first index of the samples `t` (ascending) the line fit uses: those within
/// [`LINE_FIT_S`] of the last, at least two, at most [`LINE_FIT_MAX`].
pub fn line_fit_start(t: &[f32]) -> usize {
    let n = t.len();
    let last = t[n - 1];
    let first = t.partition_point(|&x| x < last - LINE_FIT_S);
    first
        .min(n.saturating_sub(2))
        .max(n.saturating_sub(LINE_FIT_MAX))
}

/// Release reference of a robot stream (times, poses x y z qw qx qy qz, twists v ω).
pub fn release_reference_with(
    kind: ReleaseEstimate,
    robot_t: &[f32],
    robot_pose: &[f32],
    robot_twist: &[f32],
) -> Reference {
    let k = robot_t.len() - 1;
    let pose = &robot_pose[7 * k..7 * k + 7];
    match kind {
        ReleaseEstimate::LastSample => {
            Reference::extrapolate(robot_t[k], pose, &robot_twist[6 * k..6 * k + 6])
        }
        ReleaseEstimate::LineFit => {
            let first = line_fit_start(robot_t);
            Reference::line_fit(
                robot_t[k],
                pose,
                (first..=k).map(|j| (robot_t[j], &robot_twist[6 * j..6 * j + 6])),
            )
        }
    }
}

impl Reference {
    /// The pose (x y z qw qx qy qz) sampled at `t_pose`, carried to t = 0 by a straight-line
    /// fit of the twist samples `twists` (time, v ω), which gives the twist at t = 0; the pose
    /// moves with the fitted twist at the midpoint of its interval. One sample: held constant.
    pub fn line_fit<'a>(
        t_pose: f32,
        pose: &[f32],
        twists: impl Iterator<Item = (f32, &'a [f32])> + Clone,
    ) -> Self {
        let (mut st, mut stt, mut k) = (0.0f64, 0.0f64, 0.0f64);
        let (mut sx, mut stx) = ([0.0f64; 6], [0.0f64; 6]);
        let mut last = [0.0f64; 6];
        for (t, tw) in twists {
            let t = t as f64;
            (st, stt, k) = (st + t, stt + t * t, k + 1.0);
            for c in 0..6 {
                let x = tw[c] as f64;
                sx[c] += x;
                stx[c] += t * x;
                last[c] = x;
            }
        }
        let det = k * stt - st * st;
        let at = |c: usize, t: f64| -> f64 {
            if k < 2.0 || det.abs() < 1e-18 {
                return last[c];
            }
            let x1 = (k * stx[c] - st * sx[c]) / det;
            x1 * t + (sx[c] - x1 * st) / k
        };
        let v3 = |t: f64, o: usize| Vector3::new(at(o, t), at(o + 1, t), at(o + 2, t));
        let mid = 0.5 * t_pose as f64;
        let dt = -(t_pose as f64);
        Reference {
            position: Vector3::new(pose[0] as f64, pose[1] as f64, pose[2] as f64)
                + v3(mid, 0) * dt,
            orientation: UnitQuaternion::from_scaled_axis(v3(mid, 3) * dt) * quat(pose),
            velocity: v3(0.0, 0),
            angular_velocity: v3(0.0, 3),
        }
    }

    /// The last pose (x y z qw qx qy qz) and twist, sampled at `t_s`, carried to t = 0.
    pub fn extrapolate(t_s: f32, p: &[f32], tw: &[f32]) -> Self {
        let dt = -(t_s as f64);
        let v = Vector3::new(tw[0] as f64, tw[1] as f64, tw[2] as f64);
        let w = Vector3::new(tw[3] as f64, tw[4] as f64, tw[5] as f64);
        Reference {
            position: Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) + v * dt,
            orientation: UnitQuaternion::from_scaled_axis(w * dt) * quat(p),
            velocity: v,
            angular_velocity: w,
        }
    }
}

/// Which part of the recorded window the model sees, and how.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputWindow {
    /// Seconds before release (≤ the recorded window).
    pub window_s: f64,
    /// When set, the F/T steps (and the synchronized stream's wrench) are tool-compensated
    /// with this gripper model ([`crate::data::compensation`]).
    pub ft_tool: Option<ToolModel>,
    /// How the release reference (the ballistic guess the targets are residuals over) is
    /// estimated.
    pub release: ReleaseEstimate,
}

impl InputWindow {
    /// The last `window_s` seconds, raw F/T, the last-sample release reference.
    pub fn new(window_s: f64) -> Self {
        Self {
            window_s,
            ft_tool: None,
            release: ReleaseEstimate::LastSample,
        }
    }
}

/// Build features (and targets, if the dataset has them) for every toss of `data`.
pub fn build(data: &TossData, win: InputWindow) -> Result<Features, crate::ModelError> {
    features(data, win).map_err(crate::ModelError::Input)
}

fn features(data: &TossData, win: InputWindow) -> Result<Features, String> {
    let rec = data.manifest.sim_config.sensor.window_s;
    if !(win.window_s > 0.0 && win.window_s <= rec + 1e-9) {
        return Err(format!(
            "input window {} s is outside (0, {rec}] s, the window recorded in {}",
            win.window_s,
            data.dir.display()
        ));
    }
    let rt = data.robot_t_s();
    let steps = steps_for(win.window_s);
    let (tx, tf, tc) = (steps, steps, steps);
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
    let mut buf = [0.0f32; SYNC_DIM];
    let mut robot_pose_bins: Vec<f32> = Vec::with_capacity(7 * steps);
    for i in 0..n {
        let (t, pose, twist) = (
            rt.row(i),
            data.robot_pose().row(i),
            data.robot_twist().row(i),
        );
        let bad = |what: &str, k: usize, e: SampleError| {
            format!(
                "{}: toss {}: {what} sample {k}: {e}",
                data.dir.display(),
                data.indices[i]
            )
        };
        let short = |what: &str, got: usize| {
            format!(
                "{}: toss {}: {what} stream covers {got} of the {steps} 10 ms steps of a {} s window",
                data.dir.display(),
                data.indices[i],
                win.window_s
            )
        };
        let check = |what: &str, r: Result<usize, (usize, SampleError)>| match r {
            Err((k, e)) => Err(bad(what, k, e)),
            Ok(n) if n != steps => Err(short(what, n)),
            Ok(_) => Ok(()),
        };
        // Pose and twist share the robot clock; each is binned on its own, like the predictor.
        let w = win.window_s;
        robot_pose_bins.clear();
        check(
            "robot",
            bin_stream(BinMode::Last, 7, w, t, pose, &mut |v, t| {
                pose_features(v, t, &mut buf[..POSE_DIM]);
                f.pose.extend_from_slice(&buf[..POSE_DIM]);
                robot_pose_bins.extend_from_slice(v);
            }),
        )?;
        check(
            "robot",
            bin_stream(BinMode::Last, 6, w, t, twist, &mut |v, t| {
                f.twist.extend(v.iter().copied().chain([t]))
            }),
        )?;
        // This toss's robot steps (twist 6 + time), for the F/T compensation.
        let robot_twist_bins = &f.twist[f.twist.len() - steps * TWIST_DIM..];
        let (ft_t, ft) = (data.ft_t_s().row(i), data.ft_wrench().row(i));
        let mut comp = Compensator::default();
        let mut k = 0;
        let mut wrench = [0.0f32; 6];
        check(
            "F/T",
            bin_stream(BinMode::Mean, 6, w, ft_t, ft, &mut |v, t| {
                wrench.copy_from_slice(v);
                if let Some(tool) = &win.ft_tool {
                    let tw = &robot_twist_bins[k * TWIST_DIM..(k + 1) * TWIST_DIM];
                    let p = &robot_pose_bins[7 * k..7 * k + 7];
                    comp.compensate(tool, tw[6], p, &tw[..6], &mut wrench);
                }
                k += 1;
                f.ft.extend(wrench.iter().copied().chain([t]))
            }),
        )?;
        let sync = data.sync().row(i);
        let mut comp = Compensator::default();
        let mut row = [0.0f32; 19];
        check(
            "synchronized",
            bin_stream(BinMode::Last, 19, w, &data.sync_t_s, sync, &mut |v, t| {
                row.copy_from_slice(v);
                if let Some(tool) = &win.ft_tool {
                    compensate_sync(&mut comp, tool, t, &mut row);
                }
                sync_features(&row, &mut buf);
                f.sync.extend_from_slice(&buf);
            }),
        )?;
        let r = release_reference_with(win.release, t, pose, twist);
        f.reference.push(r);
        let tp = data.traj_pos().row(i);
        let to = data.traj_rotvec().row(i);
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
            .extend(data.traj_valid().row(i).iter().map(|&v| v > 0.5));
    }
    Ok(f)
}

/// A trajectory: (CoM position, mock-frame rotation vector) per waypoint.
pub type Trajectory = Vec<(Vector3<f64>, Vector3<f64>)>;

/// Re-express the targets of `f` as residuals over per-toss base trajectories instead of the
/// ballistic guess (Analy-TossNet: residuals over the Analytical flight), with the same
/// convention: position difference and the rotation vector of R_true · R_baseᵀ.
pub fn rebase(f: &mut Features, truth: &[Trajectory], bases: &[Trajectory]) {
    assert_eq!(truth.len(), f.n);
    assert_eq!(bases.len(), f.n);
    f.target.clear();
    for (t, b) in truth.iter().zip(bases) {
        for ((pt, ot), (pb, ob)) in t.iter().zip(b) {
            let dp = pt - pb;
            let dq = (UnitQuaternion::from_scaled_axis(*ot)
                * UnitQuaternion::from_scaled_axis(*ob).inverse())
            .scaled_axis();
            f.target
                .extend(dp.iter().chain(dq.iter()).map(|&x| x as f32));
        }
    }
}

/// The inverse of [`rebase`]: a predicted residual row `[tw, OUT_DIM]` over `base` as the
/// paper's (p_j, o_j), the rotation vector kept continuous along the trajectory.
pub fn on_base(out: &[f32], base: &Trajectory) -> Trajectory {
    let mut prev = base.first().map(|w| w.1).unwrap_or_default();
    out.chunks_exact(OUT_DIM)
        .zip(base)
        .map(|(o, (pb, ob))| {
            let pos = pb + Vector3::new(o[0] as f64, o[1] as f64, o[2] as f64);
            let res = Vector3::new(o[3] as f64, o[4] as f64, o[5] as f64);
            let q = UnitQuaternion::from_scaled_axis(res) * UnitQuaternion::from_scaled_axis(*ob);
            prev = rotvec_continuous(&q, &prev);
            (pos, prev)
        })
        .collect()
}

/// The frame in which the residuals over the ballistic guess are expressed.
///
/// `World`: robot-frame differences (position p − p_ball, rotation vector of R·R_ballᵀ).
/// `Gripper`: the position difference in the end-effector frame at release (R₀ᵀ(p − p_ball):
/// the CoM offset in the gripper, c, plus t·(ω × c) for a rigid release) and the rotation vector
/// of R_ballᵀ·R, the rotation error in the mock frame itself. Both are functions of the object's
/// mass properties and grasp in the gripper frame, the same for every toss of one grasp, which is
/// what the F/T encoder can infer; the world-frame residual mixes them with the release pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ResidualFrame {
    /// Robot frame (that of runs saved before the frame was configurable, hence the serde
    /// default; new runs default to `Carried`, `TrainConfig::residual_frame`).
    #[default]
    World,
    /// End-effector frame at release / mock frame.
    Gripper,
    /// The gripper-frame position residual with the rigid carry undone:
    /// (I + t·[ω_g]×)⁻¹ R₀ᵀ(p − p_ball), ω_g = R₀ᵀω the release angular velocity in the
    /// gripper. A CoM that leaves the hand rigidly flies p = p_ball + R₀c + t·ω × R₀c, so this
    /// residual is the constant c at every waypoint: the network no longer has to form the
    /// product of the F/T-borne offset and the twist-borne ω. Rotation as `Gripper`.
    Carried,
}

/// I + t·[w]×: the rigid carry of an offset over t seconds at angular velocity w, to first order
/// (exact for the CoM's ballistic flight from a rigid release).
fn carry(w: &Vector3<f64>, t: f64) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::identity() + (w * t).cross_matrix()
}

/// Re-express world-frame residual rows `[tw, OUT_DIM]` (at times `t_s`) in `frame`.
pub fn residual_to_frame(row: &mut [f32], t_s: &[f32], r: &Reference, frame: ResidualFrame) {
    if frame == ResidualFrame::World {
        return;
    }
    let r0 = r.orientation.inverse();
    let w_g = r0 * r.angular_velocity;
    for (o, &t) in row.chunks_exact_mut(OUT_DIM).zip(t_s) {
        let qb = r.ballistic(t as f64).1.inverse();
        let mut p = r0 * Vector3::new(o[0] as f64, o[1] as f64, o[2] as f64);
        if frame == ResidualFrame::Carried {
            // det(I + [a]×) = 1 + |a|² > 0: always invertible.
            p = carry(&w_g, t as f64).lu().solve(&p).unwrap_or(p);
        }
        let q = qb * Vector3::new(o[3] as f64, o[4] as f64, o[5] as f64);
        for (d, v) in o.iter_mut().zip(p.iter().chain(q.iter())) {
            *d = *v as f32;
        }
    }
}

/// Express every target of `f` (world-frame residuals from [`build`]) in `frame`.
pub fn targets_to_frame(f: &mut Features, t_s: &[f32], frame: ResidualFrame) {
    let l = f.tw * OUT_DIM;
    for (row, r) in f.target.chunks_exact_mut(l).zip(&f.reference) {
        residual_to_frame(row, t_s, r, frame);
    }
}

/// Turn a predicted output row `[tw, OUT_DIM]` at times `t_s` into the paper's (p_j, o_j).
pub fn to_trajectory(out: &[f32], t_s: &[f32], r: &Reference) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    to_trajectory_in(out, t_s, r, ResidualFrame::World)
}

/// [`to_trajectory`] for residuals expressed in `frame`.
pub fn to_trajectory_in(
    out: &[f32],
    t_s: &[f32],
    r: &Reference,
    frame: ResidualFrame,
) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let mut traj = vec![(Vector3::zeros(), Vector3::zeros()); t_s.len()];
    to_trajectory_into(out, t_s, r, frame, &mut traj);
    traj
}

/// [`to_trajectory_in`] into a caller-owned buffer of `t_s.len()` waypoints (no allocation).
pub fn to_trajectory_into(
    out: &[f32],
    t_s: &[f32],
    r: &Reference,
    frame: ResidualFrame,
    traj: &mut [(Vector3<f64>, Vector3<f64>)],
) {
    let mut prev = r.orientation.scaled_axis();
    // Release angular velocity in the gripper (used by `Carried`), once per trajectory.
    let w_g = r.orientation.inverse() * r.angular_velocity;
    for ((o, &t), w) in out.chunks_exact(OUT_DIM).zip(t_s).zip(traj.iter_mut()) {
        let (pb, qb) = r.ballistic(t as f64);
        let dp = Vector3::new(o[0] as f64, o[1] as f64, o[2] as f64);
        let res =
            UnitQuaternion::from_scaled_axis(Vector3::new(o[3] as f64, o[4] as f64, o[5] as f64));
        let (pos, q) = match frame {
            ResidualFrame::World => (pb + dp, res * qb),
            ResidualFrame::Gripper => (pb + r.orientation * dp, qb * res),
            ResidualFrame::Carried => (pb + r.orientation * (carry(&w_g, t as f64) * dp), qb * res),
        };
        prev = rotvec_continuous(&q, &prev);
        *w = (pos, prev);
    }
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
    fn binner_keeps_the_last_or_mean_per_10ms_bin_and_holds_gaps() {
        // Window 0.04 s: bins 4 … 0. −46 ms is bin 5 (ignored), −38 ms bin 4, −32 and −31 ms
        // bin 3, then a gap over bins 2 and 1, then −4 ms in bin 0.
        let times = [-0.046f32, -0.038, -0.032, -0.031, -0.004];
        for (mode, want) in [
            (
                BinMode::Last,
                [
                    [2.0, -0.038],
                    [4.0, -0.031],
                    [4.0, -0.031],
                    [4.0, -0.031],
                    [5.0, -0.004],
                ],
            ),
            (
                BinMode::Mean,
                [
                    [2.0, -0.038],
                    [3.5, -0.0315],
                    [3.5, -0.0315],
                    [3.5, -0.0315],
                    [5.0, -0.004],
                ],
            ),
        ] {
            let mut b = Binner::new(mode, 1, 0.04);
            let mut got = Vec::new();
            let mut emit = |v: &[f32], t: f32| got.push([v[0], t]);
            for (k, &t) in times.iter().enumerate() {
                b.push(t, &[k as f32 + 1.0], &mut emit).unwrap();
            }
            assert_eq!(
                b.push(-0.004, &[0.0], &mut emit),
                Err(SampleError::NotIncreasing)
            );
            b.finish(&mut emit);
            assert_eq!(got.len(), 5, "{mode:?}");
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g[0] - w[0]).abs() < 1e-6 && (g[1] - w[1]).abs() < 1e-7,
                    "{mode:?}: {got:?}"
                );
            }
        }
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
