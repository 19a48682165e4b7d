//! Real-time prediction (paper Algorithm 1): each encoder is advanced when a sample of its
//! modality arrives, at that stream's own rate; the fusion and the decoder run at release.
//!
//! The predictor copies a trained run's weights into plain f32 matrices and allocates every
//! buffer at construction, so `push_*` and `release` never touch the heap. Matrix–vector
//! products are a four-column axpy loop compiled for AVX2+FMA when available (the `gemm`
//! crate's matrix–vector path measured slower on these shapes, docs/performance.md).
//!
//! Input rules (the same code builds the batched training features, so results are equal):
//! - time stamps are seconds relative to the (planned) release, t ≤ 0;
//! - a sample with a NaN/Inf value, a time after release, a time not later than the previous
//!   sample of its stream (out of order or duplicate), the wrong length, or a non-unit
//!   quaternion is rejected with an error and leaves the predictor unchanged;
//! - samples older than the model's window are ignored;
//! - each stream is reduced to 10 ms bins (last robot sample, mean F/T); an empty bin (a gap)
//!   repeats the previous step;
//! - `release` fails if a stream started later than the window start (a window shorter than
//!   trained) or has no sample, and never returns a non-finite trajectory;
//! - with tool-compensated F/T (`compensation`), an F/T step waits until the robot step of the
//!   same bin has closed (the two streams are asynchronous); its LSTM step then runs on the
//!   reading minus the gripper's predicted wrench, as in the batched features.

use crate::data::compensation::{Compensator, ToolModel};
use crate::data::features::{
    compensate_sync, line_fit_start, pose_features, sync_features, timed_features,
    to_trajectory_into, validate, validate_quat, BinMode, Binner, Normalizer, Reference,
    ReleaseEstimate, ResidualFrame, SampleError, LINE_FIT_MAX, OUT_DIM,
};
use crate::nn::fastmath::{sigmoid_in_place, tanh_in_place};
use crate::nn::lstm::PackedLstm;
use crate::nn::model::Modality;
use crate::phys::flight::{residuals, Grid, TossContext, OUT as PHYS_OUT, PARAMS};
use crate::phys::train::PhysRun;
use crate::predict::batched::TrainedRun;
use burn::nn::Linear;
use burn::prelude::*;
use nalgebra::Vector3;

/// One predicted waypoint: CoM position [m] and mock-frame rotation vector [rad], world frame.
pub type Waypoint = (Vector3<f64>, Vector3<f64>);

/// Why a prediction could not be made.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum PredictError {
    /// A sample was rejected (the predictor is unchanged).
    #[error("{modality:?} sample at t = {t_s} s rejected: {error}")]
    Sample {
        /// Stream.
        modality: Modality,
        /// Its time stamp.
        t_s: f32,
        /// Reason.
        error: SampleError,
    },
    /// A stream the model needs had too few steps at release.
    #[error(
        "{modality:?} stream covers {steps} of the {expected} 10 ms steps of the model's window"
    )]
    ShortWindow {
        /// Stream.
        modality: Modality,
        /// Steps seen.
        steps: usize,
        /// Steps the model was trained on.
        expected: usize,
    },
    /// No pose or no velocity sample arrived (the release reference needs both).
    #[error("no end-effector {0:?} sample before release")]
    NoRobotSample(Modality),
    /// The network produced a non-finite value (never returned as a trajectory).
    #[error("the network produced a non-finite output")]
    NonFinite,
    /// A grasp width that is negative or not finite.
    #[error("grasp width {0} m rejected: not a finger opening")]
    BadGraspWidth(f32),
    /// `release` was called twice without `reset`.
    #[error("release already happened; call reset() before the next toss")]
    Released,
}

/// y = W x + b with W column-major `[n_out, n_in]` (burn's `[in, out]` row-major weight).
#[derive(Clone, Debug)]
struct Dense {
    w: Vec<f32>,
    b: Vec<f32>,
    n_in: usize,
}

impl Dense {
    fn from_linear(l: &Linear) -> Self {
        let [n_in, n_out] = l.weight.val().dims();
        Self {
            w: tensor_vec(l.weight.val()),
            b: l.bias
                .as_ref()
                .map_or(vec![0.0; n_out], |b| tensor_vec(b.val())),
            n_in,
        }
    }
    fn apply(&self, x: &[f32], y: &mut [f32]) {
        y.copy_from_slice(&self.b);
        gemv_acc(&self.w, self.b.len(), self.n_in, x, y);
    }
}

fn tensor_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("f32 tensor data converts to Vec<f32>")
}

/// y += W x, W column-major `[rows, cols]`: axpy over four columns at a time, so y is read and
/// written once per four columns and the loop vectorizes (AVX2+FMA when the CPU has it).
/// Measured against the `gemm` crate's matrix–vector path on the decoder's 512 × 128 product
/// (`tossnet bench infer`): gemm took ~45 % of the release time; see docs/performance.md.
#[inline(always)]
fn gemv_acc_impl(w: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32]) {
    let y = &mut y[..rows];
    let mut j = 0;
    while j + 4 <= cols {
        let (a, b, c, d) = (
            &w[j * rows..(j + 1) * rows],
            &w[(j + 1) * rows..(j + 2) * rows],
            &w[(j + 2) * rows..(j + 3) * rows],
            &w[(j + 3) * rows..(j + 4) * rows],
        );
        let (xa, xb, xc, xd) = (x[j], x[j + 1], x[j + 2], x[j + 3]);
        for i in 0..rows {
            y[i] += a[i] * xa + b[i] * xb + c[i] * xc + d[i] * xd;
        }
        j += 4;
    }
    while j < cols {
        let a = &w[j * rows..(j + 1) * rows];
        for i in 0..rows {
            y[i] += a[i] * x[j];
        }
        j += 1;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gemv_acc_avx2(w: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32]) {
    gemv_acc_impl(w, rows, cols, x, y)
}

/// y += W x, W column-major `[rows, cols]`.
fn gemv_acc(w: &[f32], rows: usize, cols: usize, x: &[f32], y: &mut [f32]) {
    assert!(w.len() == rows * cols && x.len() == cols && y.len() == rows);
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
        return unsafe { gemv_acc_avx2(w, rows, cols, x, y) };
    }
    gemv_acc_impl(w, rows, cols, x, y)
}

/// LSTM weights as one column-major `[4H, F + H]` matrix (gate blocks i, f, g, o) and a bias.
#[derive(Clone, Debug)]
struct LstmCell {
    w: Vec<f32>,
    b: Vec<f32>,
    n_in: usize,
    hidden: usize,
}

impl LstmCell {
    fn from_packed(l: &PackedLstm) -> Self {
        let d = Dense::from_linear(&l.gates);
        Self {
            w: d.w,
            b: d.b,
            n_in: l.d_input,
            hidden: l.d_hidden,
        }
    }

    /// Gate pre-activations z = W [x; h] + b (with `z` preset to a constant term when
    /// `z_preset`), then the state update c ← f⊙c + i⊙g, h ← o⊙tanh(c).
    fn step(&self, xh: &[f32], z: &mut [f32], h: &mut [f32], c: &mut [f32], z_preset: bool) {
        assert!(self.w.len() == 4 * self.hidden * xh.len() && z.len() == 4 * self.hidden);
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports AVX2 and FMA (checked at run time).
            return unsafe { self.step_avx2(xh, z, h, c, z_preset) };
        }
        self.step_impl(xh, z, h, c, z_preset)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn step_avx2(&self, xh: &[f32], z: &mut [f32], h: &mut [f32], c: &mut [f32], p: bool) {
        self.step_impl(xh, z, h, c, p)
    }

    #[inline(always)]
    fn step_impl(&self, xh: &[f32], z: &mut [f32], h: &mut [f32], c: &mut [f32], z_preset: bool) {
        if !z_preset {
            z.copy_from_slice(&self.b);
        }
        gemv_acc_impl(&self.w, 4 * self.hidden, xh.len(), xh, z);
        let n = self.hidden;
        sigmoid_in_place(&mut z[..2 * n]);
        tanh_in_place(&mut z[2 * n..3 * n]);
        sigmoid_in_place(&mut z[3 * n..]);
        let (i, rest) = z.split_at(n);
        let (f, rest) = rest.split_at(n);
        let (g, o) = rest.split_at(n);
        for k in 0..n {
            c[k] = f[k] * c[k] + i[k] * g[k];
            h[k] = c[k];
        }
        tanh_in_place(h);
        for k in 0..n {
            h[k] *= o[k];
        }
    }
}

/// One modality's encoder with its binner, normalizer and state.
#[derive(Clone, Debug)]
struct Encoder {
    modality: Modality,
    binner: Binner,
    norm: Normalizer,
    cell: LstmCell,
    h: Vec<f32>,
    c: Vec<f32>,
    xh: Vec<f32>,
    z: Vec<f32>,
    /// Tool model when the wrench is compensated (F/T and synchronized encoders).
    tool: Option<ToolModel>,
    comp: Compensator,
    /// Compensated F/T: closed bins (wrench 6 + time) waiting for their robot step.
    pending: Vec<[f32; 7]>,
    /// Compensated F/T: pending bins already stepped.
    stepped: usize,
}

impl Encoder {
    /// Compensated F/T steps wait for the robot stream; every other encoder steps at once.
    fn deferred(&self) -> bool {
        self.modality == Modality::Ft && self.tool.is_some()
    }

    /// Add a raw sample; every completed 10 ms step advances the LSTM (or, when deferred,
    /// waits in `pending`).
    fn push(&mut self, t_s: f32, raw: &[f32]) -> Result<(), SampleError> {
        if self.deferred() {
            let pending = &mut self.pending;
            return self.binner.push(t_s, raw, &mut |v: &[f32], t: f32| {
                pending.push(stamped(v, t))
            });
        }
        let (binner, mut rest) = self.split();
        binner.push(t_s, raw, &mut |v: &[f32], t: f32| rest.step(v, t))
    }

    /// At release: the last bin (and held empty bins) advance the LSTM (or wait, deferred).
    fn finish(&mut self) {
        if self.deferred() {
            let pending = &mut self.pending;
            return self
                .binner
                .finish(&mut |v: &[f32], t: f32| pending.push(stamped(v, t)));
        }
        let (binner, mut rest) = self.split();
        binner.finish(&mut |v: &[f32], t: f32| rest.step(v, t));
    }

    /// Step the pending F/T bins whose robot step has closed, compensated.
    fn drain(&mut self, robot: &RobotSteps) {
        let Some(tool) = self.tool.filter(|_| self.deferred()) else {
            return;
        };
        let ready = robot
            .pose
            .len()
            .min(robot.twist.len())
            .min(self.pending.len());
        while self.stepped < ready {
            let k = self.stepped;
            let mut w = self.pending[k];
            let tw = robot.twist[k];
            self.comp
                .compensate(&tool, tw[6], &robot.pose[k], &tw[..6], &mut w[..6]);
            let (_, mut rest) = self.split();
            rest.step(&w[..6], w[6]);
            self.stepped += 1;
        }
    }

    /// LSTM steps taken in this toss.
    fn steps(&self) -> usize {
        if self.deferred() {
            self.stepped
        } else {
            self.binner.steps()
        }
    }

    fn split(&mut self) -> (&mut Binner, EncoderStep<'_>) {
        (
            &mut self.binner,
            EncoderStep {
                modality: self.modality,
                norm: &self.norm,
                cell: &self.cell,
                h: &mut self.h,
                c: &mut self.c,
                xh: &mut self.xh,
                z: &mut self.z,
                tool: self.tool.as_ref(),
                comp: &mut self.comp,
            },
        )
    }

    fn reset(&mut self) {
        self.binner.reset();
        self.h.fill(0.0);
        self.c.fill(0.0);
        self.comp.reset();
        self.pending.clear();
        self.stepped = 0;
    }
}

/// The encoder minus its binner: what one step needs.
struct EncoderStep<'a> {
    modality: Modality,
    norm: &'a Normalizer,
    cell: &'a LstmCell,
    h: &'a mut [f32],
    c: &'a mut [f32],
    xh: &'a mut [f32],
    z: &'a mut [f32],
    /// Compensate a synchronized row's wrench with this tool.
    tool: Option<&'a ToolModel>,
    comp: &'a mut Compensator,
}

impl EncoderStep<'_> {
    /// Features of one binned sample, normalized, then h, c ← LSTM(x, h, c).
    fn step(&mut self, v: &[f32], t: f32) {
        let n_in = self.cell.n_in;
        let x = &mut self.xh[..n_in];
        match self.modality {
            Modality::Pose => pose_features(v, t, x),
            Modality::Twist | Modality::Ft => timed_features(v, t, x),
            Modality::Sync => match self.tool {
                Some(tool) => {
                    let mut row = [0.0f32; 19];
                    row.copy_from_slice(v);
                    compensate_sync(self.comp, tool, t, &mut row);
                    sync_features(&row, x)
                }
                None => sync_features(v, x),
            },
            Modality::Static => unreachable!("refused by RealtimePredictor::new"),
        }
        self.norm.apply(x);
        self.xh[n_in..].copy_from_slice(self.h);
        self.cell.step(self.xh, self.z, self.h, self.c, false);
    }
}

/// Six binned values followed by their time stamp (a twist or F/T step).
fn stamped(v: &[f32], t: f32) -> [f32; 7] {
    [v[0], v[1], v[2], v[3], v[4], v[5], t]
}

/// A binned pose (x y z qw qx qy qz).
fn pose7(v: &[f32]) -> [f32; 7] {
    [v[0], v[1], v[2], v[3], v[4], v[5], v[6]]
}

/// The robot stream's closed 10 ms steps (raw pose; twist + time), kept for the F/T
/// compensation (allocated once, `steps` long).
#[derive(Clone, Debug)]
struct RobotSteps {
    pose_binner: Binner,
    twist_binner: Binner,
    pose: Vec<[f32; 7]>,
    twist: Vec<[f32; 7]>,
}

impl RobotSteps {
    fn new(window_s: f64, steps: usize) -> Self {
        Self {
            pose_binner: Binner::new(BinMode::Last, 7, window_s),
            twist_binner: Binner::new(BinMode::Last, 6, window_s),
            pose: Vec::with_capacity(steps),
            twist: Vec::with_capacity(steps),
        }
    }
    fn push_pose(&mut self, t_s: f32, p: &[f32]) -> Result<(), SampleError> {
        let out = &mut self.pose;
        self.pose_binner
            .push(t_s, p, &mut |v: &[f32], _| out.push(pose7(v)))
    }
    fn push_twist(&mut self, t_s: f32, tw: &[f32]) -> Result<(), SampleError> {
        let out = &mut self.twist;
        self.twist_binner
            .push(t_s, tw, &mut |v: &[f32], t| out.push(stamped(v, t)))
    }
    fn finish(&mut self) {
        let out = &mut self.pose;
        self.pose_binner
            .finish(&mut |v: &[f32], _| out.push(pose7(v)));
        let out = &mut self.twist;
        self.twist_binner
            .finish(&mut |v: &[f32], t| out.push(stamped(v, t)));
    }
    fn reset(&mut self) {
        self.pose_binner.reset();
        self.twist_binner.reset();
        self.pose.clear();
        self.twist.clear();
    }
}

/// Streaming TossNet: push samples during the toss, call `release` at the release instant.
#[derive(Clone, Debug)]
pub struct RealtimePredictor {
    encoders: Vec<Encoder>,
    steps: usize,
    fusion: Dense,
    /// What turns the toss embedding e into the residuals.
    decoder: Decoder,
    target: Normalizer,
    frame: ResidualFrame,
    /// Robot steps for the compensated F/T encoder (None: raw F/T or no F/T encoder).
    robot: Option<RobotSteps>,
    traj_t_s: Vec<f32>,
    last_pose: Option<(f32, [f32; 7])>,
    last_twist: Option<(f32, [f32; 6])>,
    /// How the release reference is estimated, and the last twist samples it fits.
    release_estimate: ReleaseEstimate,
    twist_t: [f32; LINE_FIT_MAX],
    twist_hist: [[f32; 6]; LINE_FIT_MAX],
    twist_len: usize,
    released: bool,
    finals: Vec<f32>,
    e: Vec<f32>,
    y: Vec<f32>,
    traj: Vec<Waypoint>,
}

/// TossNet's autoregressive decoder and its buffers.
#[derive(Clone, Debug)]
struct LstmDecoder {
    /// Decoder columns acting on e (with the whole bias): constant over a toss.
    decoder_e: Dense,
    /// Decoder columns acting on [ŷ_{j−1}; h_{j−1}].
    decoder: LstmCell,
    head: Dense,
    z_e: Vec<f32>,
    z: Vec<f32>,
    xh: Vec<f32>,
    h: Vec<f32>,
    c: Vec<f32>,
}

/// phys-TossNet's streaming identification, head and exact flight, and their buffers.
#[derive(Clone, Debug)]
struct PhysDecoder {
    identifier: crate::identify::PayloadIdentifier,
    /// The pose sample waiting for its twist (the identifier takes both at once).
    pose: Option<(f32, [f32; 7])>,
    /// The finger opening the gripper reported for this toss.
    grasp_width_m: Option<f32>,
    /// The training tosses the prior is recalled from.
    memory: Option<crate::phys::recall::Memory>,
    statics: Normalizer,
    hidden: Dense,
    out: Dense,
    /// The per-waypoint residual layer and its output `[n·6]` (normalized), with the targets'
    /// σ that scales it to physical units.
    residual: Option<(Dense, Vec<f32>, [f32; PHYS_OUT])>,
    scale: [f32; PARAMS],
    /// 1 where the head leaves a recalled prior's parameter as it is (the inertia).
    frozen: [f32; PARAMS],
    grid: Grid,
    separation_s: f64,
    /// [e, s] and the head's hidden layer.
    z: Vec<f32>,
    hid: Vec<f32>,
    u: [f32; PARAMS],
    res: Vec<[f64; PHYS_OUT]>,
}

#[derive(Clone, Debug)]
enum Decoder {
    Lstm(Box<LstmDecoder>),
    Phys(Box<PhysDecoder>),
}

impl RealtimePredictor {
    /// A predictor for any run directory's model: a TossNet variant or phys-TossNet (the
    /// baselines of Sec. IV-B have no streaming form; score them with `report::evaluate`).
    pub fn for_run(run: &crate::predict::run::Run) -> Result<Self, crate::ModelError> {
        use crate::predict::run::Run;
        match run {
            Run::TossNet(r) => Self::new(r),
            Run::Phys(r) => Self::from_phys(r),
            Run::Baseline(b) => Err(crate::ModelError::Run(format!(
                "the {} baseline has no streaming predictor; the streaming predictor runs \
                 TossNet variants",
                b.config.baseline.name()
            ))),
        }
    }

    /// Copy a trained run into a predictor (allocates every buffer once).
    pub fn new(run: &TrainedRun) -> Result<Self, crate::ModelError> {
        Self::of_tossnet(run).map_err(crate::ModelError::Run)
    }

    fn of_tossnet(run: &TrainedRun) -> Result<Self, String> {
        let m = &run.model;
        if run.config.model.variant.over_analytical() {
            return Err(format!(
                "{}: predicts residuals over the Analytical flight, which needs the object's \
                 mass properties; the real-time predictor takes proprioception only",
                run.config.model.variant.name()
            ));
        }
        // The decoder's context term (e → gates, with the bias) is constant over a toss.
        let decoder_e = Dense::from_linear(&m.decoder_context);
        let decoder = LstmCell::from_packed(&m.decoder);
        let hd = decoder.hidden;
        let emb = decoder_e.n_in;
        let lstm = LstmDecoder {
            decoder_e,
            head: Dense::from_linear(&m.head),
            z_e: vec![0.0; 4 * hd],
            z: vec![0.0; 4 * hd],
            xh: vec![0.0; OUT_DIM + hd],
            h: vec![0.0; hd],
            c: vec![0.0; hd],
            decoder,
        };
        Self::build(
            &run.config,
            &run.normalization,
            &m.encoders,
            &m.fusion,
            emb,
            Decoder::Lstm(Box::new(lstm)),
        )
    }

    /// Copy a trained phys-TossNet run into a predictor: the payload identification runs on
    /// every robot and F/T sample (push both streams interleaved in time, as they arrive);
    /// at release the head and the exact flight (allocates every buffer once).
    pub fn from_phys(run: &PhysRun) -> Result<Self, crate::ModelError> {
        Self::of_phys(run).map_err(crate::ModelError::Run)
    }

    fn of_phys(run: &PhysRun) -> Result<Self, String> {
        let m = &run.model;
        let norm = &run.normalization;
        let statics = norm
            .inputs
            .last()
            .filter(|n| n.mean.len() == crate::phys::data::STATIC_DIM)
            .ok_or("normalization.json: no identification inputs")?
            .clone();
        let hidden = Dense::from_linear(&m.hidden);
        let out = Dense::from_linear(&m.out);
        let emb = m.fusion.weight.val().dims()[1];
        if hidden.n_in != emb + statics.mean.len() || out.b.len() != PARAMS {
            return Err("model.safetensors: fusion and head sizes disagree".into());
        }
        let n = m.grid.t_s.len();
        let residual = match &m.residual {
            Some(l) => {
                let d = Dense::from_linear(l);
                if d.n_in != hidden.b.len() || d.b.len() != n * PHYS_OUT {
                    return Err("model.safetensors: the waypoint residual's sizes disagree".into());
                }
                Some((d, vec![0.0; n * PHYS_OUT], m.target_std))
            }
            None => None,
        };
        let phys = PhysDecoder {
            identifier: run.setup.identifier(),
            pose: None,
            grasp_width_m: None,
            memory: run.memory.clone(),
            statics,
            z: vec![0.0; hidden.n_in],
            hid: vec![0.0; hidden.b.len()],
            hidden,
            out,
            residual,
            u: [0.0; PARAMS],
            scale: m.scale,
            frozen: m.frozen_when_recalled,
            res: vec![[0.0; PHYS_OUT]; m.grid.t_s.len()],
            grid: m.grid.clone(),
            separation_s: norm.separation_s,
        };
        Self::build(
            &run.config,
            norm,
            &m.encoders,
            &m.fusion,
            emb,
            Decoder::Phys(Box::new(phys)),
        )
    }

    fn build(
        config: &crate::train::TrainConfig,
        norm: &crate::data::normalization::Normalization,
        lstms: &[PackedLstm],
        fusion: &Linear,
        emb: usize,
        decoder: Decoder,
    ) -> Result<Self, String> {
        let tw = norm.waypoints;
        if norm.traj_t_s.len() != tw {
            return Err(
                "normalization.json: traj_t_s is missing or does not match waypoints \
                        (a run from an older tossnet; retrain it)"
                    .into(),
            );
        }
        let window_s = config.window_s;
        let steps = crate::data::features::steps_for(window_s);
        let encoded = config
            .model
            .variant
            .modalities()
            .iter()
            .filter(|m| **m != Modality::Static);
        let encoders: Vec<Encoder> = encoded
            .zip(lstms)
            .zip(&norm.inputs)
            .map(|((&modality, l), n)| {
                let cell = LstmCell::from_packed(l);
                let (mode, raw) = match modality {
                    Modality::Pose => (BinMode::Last, 7),
                    Modality::Twist => (BinMode::Last, 6),
                    Modality::Ft => (BinMode::Mean, 6),
                    Modality::Sync => (BinMode::Last, 19),
                    Modality::Static => unreachable!("filtered out above"),
                };
                let tool = match modality {
                    Modality::Ft | Modality::Sync => norm.ft_tool,
                    Modality::Pose | Modality::Twist | Modality::Static => None,
                };
                Encoder {
                    modality,
                    binner: Binner::new(mode, raw, window_s),
                    norm: n.clone(),
                    h: vec![0.0; cell.hidden],
                    c: vec![0.0; cell.hidden],
                    xh: vec![0.0; cell.n_in + cell.hidden],
                    z: vec![0.0; 4 * cell.hidden],
                    cell,
                    tool,
                    comp: Compensator::default(),
                    pending: Vec::with_capacity(steps),
                    stepped: 0,
                }
            })
            .collect();
        let robot = encoders
            .iter()
            .any(Encoder::deferred)
            .then(|| RobotSteps::new(window_s, steps));
        let fusion = Dense::from_linear(fusion);
        let n_finals: usize = encoders.iter().map(|e| e.cell.hidden).sum();
        if n_finals != fusion.n_in || fusion.b.len() != emb {
            return Err("model.safetensors: encoder, fusion and decoder sizes disagree".into());
        }
        Ok(Self {
            steps,
            fusion,
            target: norm.target.clone(),
            frame: norm.residual_frame,
            robot,
            traj_t_s: norm.traj_t_s.clone(),
            last_pose: None,
            last_twist: None,
            release_estimate: norm.release,
            twist_t: [0.0; LINE_FIT_MAX],
            twist_hist: [[0.0; 6]; LINE_FIT_MAX],
            twist_len: 0,
            released: false,
            finals: vec![0.0; n_finals],
            e: vec![0.0; emb],
            y: vec![0.0; tw * OUT_DIM],
            traj: vec![(Vector3::zeros(), Vector3::zeros()); tw],
            encoders,
            decoder,
        })
    }

    /// LSTM steps the encoders have taken in this toss (for benchmarks).
    pub fn encoder_steps(&self) -> usize {
        self.encoders.iter().map(Encoder::steps).sum()
    }

    /// Waypoint times after release [s].
    pub fn waypoint_times(&self) -> &[f32] {
        &self.traj_t_s
    }

    /// Start a new toss.
    pub fn reset(&mut self) {
        self.encoders.iter_mut().for_each(Encoder::reset);
        if let Some(r) = &mut self.robot {
            r.reset();
        }
        self.last_pose = None;
        self.last_twist = None;
        self.twist_len = 0;
        self.released = false;
        if let Decoder::Phys(p) = &mut self.decoder {
            p.identifier.reset();
            p.pose = None;
            p.grasp_width_m = None;
        }
    }

    fn feed(&mut self, modality: Modality, t_s: f32, raw: &[f32]) -> Result<(), PredictError> {
        let err = |error| PredictError::Sample {
            modality,
            t_s,
            error,
        };
        if self.released {
            return Err(PredictError::Released);
        }
        if let Some(enc) = self.encoders.iter_mut().find(|e| e.modality == modality) {
            enc.push(t_s, raw).map_err(err)?;
        }
        // The robot copy validates like the encoders: it accepts exactly what they accepted.
        if let Some(r) = &mut self.robot {
            match modality {
                Modality::Pose => r.push_pose(t_s, raw).map_err(err)?,
                Modality::Twist => r.push_twist(t_s, raw).map_err(err)?,
                Modality::Ft | Modality::Sync | Modality::Static => {}
            }
        }
        self.drain();
        Ok(())
    }

    /// Advance the compensated F/T encoder over the bins whose robot step has closed.
    fn drain(&mut self) {
        if let Some(r) = &self.robot {
            for enc in &mut self.encoders {
                enc.drain(r);
            }
        }
    }

    /// End-effector pose sample (x y z [m], quaternion w x y z, world frame) at `t_s`.
    pub fn push_pose(&mut self, t_s: f32, pose: &[f32; 7]) -> Result<(), PredictError> {
        let err = |error| PredictError::Sample {
            modality: Modality::Pose,
            t_s,
            error,
        };
        let last = self.last_pose.map_or(f32::NEG_INFINITY, |p| p.0);
        validate(t_s, pose, 7, last).map_err(err)?;
        validate_quat(&pose[3..]).map_err(err)?;
        self.feed(Modality::Pose, t_s, pose)?;
        self.last_pose = Some((t_s, *pose));
        if let Decoder::Phys(p) = &mut self.decoder {
            p.pose = Some((t_s, *pose));
        }
        Ok(())
    }

    /// End-effector twist sample (v [m/s], ω [rad/s], world frame) at `t_s`.
    pub fn push_twist(&mut self, t_s: f32, twist: &[f32; 6]) -> Result<(), PredictError> {
        let last = self.last_twist.map_or(f32::NEG_INFINITY, |p| p.0);
        validate(t_s, twist, 6, last).map_err(|error| PredictError::Sample {
            modality: Modality::Twist,
            t_s,
            error,
        })?;
        self.feed(Modality::Twist, t_s, twist)?;
        self.last_twist = Some((t_s, *twist));
        if let Decoder::Phys(p) = &mut self.decoder {
            // A robot sample is a pose and a twist with one time stamp; both were validated,
            // so the identifier accepts them.
            if let Some((tp, pose)) = p.pose.take().filter(|(tp, _)| *tp == t_s) {
                let pose = std::array::from_fn(|k| pose[k] as f64);
                let tw = std::array::from_fn(|k| twist[k] as f64);
                let _ = p.identifier.push_robot(tp as f64, &pose, &tw);
            }
        }
        if self.twist_len == LINE_FIT_MAX {
            self.twist_t.copy_within(1.., 0);
            self.twist_hist.copy_within(1.., 0);
            self.twist_len -= 1;
        }
        self.twist_t[self.twist_len] = t_s;
        self.twist_hist[self.twist_len] = *twist;
        self.twist_len += 1;
        Ok(())
    }

    /// Wrist F/T sample (force [N], torque [N·m], sensor frame) at `t_s`.
    pub fn push_ft(&mut self, t_s: f32, wrench: &[f32; 6]) -> Result<(), PredictError> {
        self.feed(Modality::Ft, t_s, wrench)?;
        if let Decoder::Phys(p) = &mut self.decoder {
            let w = std::array::from_fn(|k| wrench[k] as f64);
            // Accepted by the encoder's validation, so by the identifier (a reading at the
            // sensor's range is counted as saturated there and not used).
            let _ = p.identifier.push_ft(t_s as f64, &w);
        }
        Ok(())
    }

    /// The finger opening [m] the gripper reports for this toss (the 2F-85's position
    /// register; used by phys-TossNet, which was trained with it when its dataset had it:
    /// `gripper_width_m`). Ignored by the other models.
    pub fn set_grasp_width(&mut self, width_m: f32) -> Result<(), PredictError> {
        if !width_m.is_finite() || width_m < 0.0 {
            return Err(PredictError::BadGraspWidth(width_m));
        }
        if let Decoder::Phys(p) = &mut self.decoder {
            p.grasp_width_m = Some(width_m);
        }
        Ok(())
    }

    /// Synchronized sample (pose 7, twist 6, wrench 6) at `t_s` (used by syn-TossNet only).
    pub fn push_sync(&mut self, t_s: f32, row: &[f32; 19]) -> Result<(), PredictError> {
        validate_quat(&row[3..7]).map_err(|error| PredictError::Sample {
            modality: Modality::Sync,
            t_s,
            error,
        })?;
        self.feed(Modality::Sync, t_s, row)
    }

    /// At release: close the encoders, fuse, decode the n waypoints.
    pub fn release(&mut self) -> Result<&[Waypoint], PredictError> {
        if self.released {
            return Err(PredictError::Released);
        }
        let (Some((tp, pose)), Some((_, twist))) = (self.last_pose, self.last_twist) else {
            let m = if self.last_pose.is_none() {
                Modality::Pose
            } else {
                Modality::Twist
            };
            return Err(PredictError::NoRobotSample(m));
        };
        self.released = true;
        for enc in &mut self.encoders {
            enc.finish();
        }
        if let Some(r) = &mut self.robot {
            r.finish();
            let robot_steps = r.pose.len().min(r.twist.len());
            if robot_steps != self.steps {
                return Err(PredictError::ShortWindow {
                    modality: Modality::Pose,
                    steps: robot_steps,
                    expected: self.steps,
                });
            }
        }
        self.drain();
        let mut off = 0;
        for enc in &self.encoders {
            if enc.steps() != self.steps {
                return Err(PredictError::ShortWindow {
                    modality: enc.modality,
                    steps: enc.steps(),
                    expected: self.steps,
                });
            }
            self.finals[off..off + enc.h.len()].copy_from_slice(&enc.h);
            off += enc.h.len();
        }
        // e = tanh(W_fuse [e_x, e_ẋ, e_f(, e_c)] + b)
        self.fusion.apply(&self.finals, &mut self.e);
        self.e.iter_mut().for_each(|v| *v = v.tanh());
        // The same estimate, on the same samples, as the batched features.
        let r = match self.release_estimate {
            ReleaseEstimate::LastSample => Reference::extrapolate(tp, &pose, &twist),
            ReleaseEstimate::LineFit => {
                let n = self.twist_len;
                let first = line_fit_start(&self.twist_t[..n]);
                Reference::line_fit(
                    tp,
                    &pose,
                    (first..n).map(|j| (self.twist_t[j], &self.twist_hist[j][..])),
                )
            }
        };
        match &mut self.decoder {
            Decoder::Lstm(d) => {
                d.decode(&self.e, &mut self.y);
                self.target.invert(&mut self.y);
            }
            Decoder::Phys(p) => p.decode(&self.e, &r, &mut self.y),
        }
        if self.y.iter().any(|v| !v.is_finite()) {
            return Err(PredictError::NonFinite);
        }
        to_trajectory_into(&self.y, &self.traj_t_s, &r, self.frame, &mut self.traj);
        Ok(&self.traj)
    }
}

impl LstmDecoder {
    /// The n normalized waypoint residuals `y` `[n·6]` from e (Eq. 2).
    fn decode(&mut self, e: &[f32], y: &mut [f32]) {
        // The decoder's e term is the same at every waypoint: compute it once.
        self.decoder_e.apply(e, &mut self.z_e);
        self.h.fill(0.0);
        self.c.fill(0.0);
        self.xh.fill(0.0);
        for y in y.chunks_exact_mut(OUT_DIM) {
            // xh = [ŷ_{j−1}; h_{j−1}]
            self.xh[OUT_DIM..].copy_from_slice(&self.h);
            self.z.copy_from_slice(&self.z_e);
            self.decoder
                .step(&self.xh, &mut self.z, &mut self.h, &mut self.c, true);
            self.head.apply(&self.h, y);
            self.xh[..OUT_DIM].copy_from_slice(y);
        }
    }
}

impl PhysDecoder {
    /// The residuals `y` `[n·6]` (physical units) from e and the release reference `r`:
    /// θ = θ₀ + σ ⊙ W₂ tanh(W₁ [e, s] + b₁) + b₂, then the exact flight.
    fn decode(&mut self, e: &[f32], r: &Reference, y: &mut [f32]) {
        let mut s = crate::phys::data::static_row(self.identifier.finish(), self.grasp_width_m);
        let prior = crate::phys::recall::prior_of(self.memory.as_ref(), &mut s, None);
        let (ze, zs) = self.z.split_at_mut(e.len());
        ze.copy_from_slice(e);
        zs.copy_from_slice(&s);
        self.statics.apply(zs);
        self.hidden.apply(&self.z, &mut self.hid);
        self.hid.iter_mut().for_each(|v| *v = v.tanh());
        self.out.apply(&self.hid, &mut self.u);
        // The context goes through f32 as in the batched inputs.
        let recalled = crate::phys::data::recalled(&s);
        let row = crate::phys::data::context_row(r, self.separation_s, &prior, recalled);
        // A recalled inertia is the head's to keep, as in the batched forward pass.
        let theta: [f64; PARAMS] = std::array::from_fn(|k| {
            let free = if recalled { 1.0 - self.frozen[k] } else { 1.0 };
            (prior[k] + self.scale[k] * self.u[k] * free) as f64
        });
        residuals(
            &theta,
            &TossContext::unpack(&row),
            &self.grid,
            &mut self.res,
        );
        for (y, r) in y.chunks_exact_mut(PHYS_OUT).zip(&self.res) {
            for (a, b) in y.iter_mut().zip(r) {
                *a = *b as f32;
            }
        }
        // The learned per-waypoint residual, from the normalized space to physical units.
        if let Some((layer, out, std)) = self.residual.as_mut() {
            layer.apply(&self.hid, out);
            for (y, o) in y.chunks_exact_mut(PHYS_OUT).zip(out.chunks_exact(PHYS_OUT)) {
                for ((a, b), s) in y.iter_mut().zip(o).zip(std.iter()) {
                    *a += b * s;
                }
            }
        }
    }
}
