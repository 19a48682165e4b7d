//! Training (paper Sec. III-D): the weighted L2 loss of Eq. (4), Adam, early stopping on the
//! validation split, best checkpoint kept, resumable runs.

use crate::compensation::{FtCompensation, ToolModel};
use crate::features::{
    build, rebase, targets_to_frame, Features, InputWindow, Normalizer, ReleaseEstimate,
    ResidualFrame, OUT_DIM,
};
use crate::model::{Modality, TossNet, TossNetConfig};
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tossnet_data::loader::{Subset, TossData};
use tossnet_sim::rng::Rng;

/// Every training hyperparameter.
#[derive(Config, Debug)]
pub struct TrainConfig {
    /// The network.
    pub model: TossNetConfig,
    /// Input window before release [s] (Table IX: 0.1, 0.5, 1.0).
    #[config(default = 1.0)]
    pub window_s: f64,
    /// Position loss weight w_p (Eq. 4).
    #[config(default = 1.0)]
    pub w_p: f64,
    /// Orientation loss weight w_o (Eq. 4).
    #[config(default = 1.0)]
    pub w_o: f64,
    /// Adam learning rate (of the first epoch).
    #[config(default = 1e-3)]
    pub learning_rate: f64,
    /// Learning rate of the last epoch as a fraction of `learning_rate`, reached by a cosine
    /// decay over `epochs` (1: constant, as in runs saved before this option).
    #[config(default = 0.05)]
    pub lr_final_fraction: f64,
    /// Mini-batch size.
    #[config(default = 64)]
    pub batch_size: usize,
    /// Maximum epochs.
    #[config(default = 30)]
    pub epochs: usize,
    /// Epochs without validation improvement before stopping.
    #[config(default = 5)]
    pub patience: usize,
    /// Seed of initialization and batch order.
    #[config(default = 0)]
    pub seed: u64,
    /// Cross-validation fold (None: the default 70/20/10 split).
    #[config(default = "None")]
    pub fold: Option<usize>,
    /// Frame of the target residuals over the ballistic guess (Analy-TossNet: always world).
    #[config(default = "ResidualFrame::Carried")]
    pub residual_frame: ResidualFrame,
    /// L2 weight decay added to the gradients by Adam (0: none).
    #[config(default = 0.0)]
    pub weight_decay: f64,
    /// F/T input: the raw reading or tool-compensated (the gripper's own wrench subtracted).
    #[config(default = "FtCompensation::Tool")]
    pub ft_compensation: FtCompensation,
    /// How the release reference the targets are residuals over is estimated from the robot
    /// stream (runs saved before the choice: the last sample).
    #[config(default = "ReleaseEstimate::LineFit")]
    pub release_estimate: ReleaseEstimate,
    /// The training loss (None: the model's own — Eq. (4) for the TossNet variants, the
    /// Euclidean form for phys-TossNet).
    #[config(default = "None")]
    pub loss: Option<LossKind>,
}

/// How the per-waypoint errors of Eq. (4) are summed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LossKind {
    /// Eq. (4): squared L2 of the normalized position and orientation residuals.
    #[default]
    Squared,
    /// The L2 norms themselves (√(‖·‖² + ε)), what the rooted ADE averages: an outlier toss
    /// (a slip, a chattering grasp) weighs in proportion to its error, not its square.
    Euclidean,
}

/// Fields added to `config.json` after runs were first saved, with the value that reproduces
/// those older runs (they are filled in when missing).
const LATER_FIELDS: [(&str, &str); 6] = [
    ("residual_frame", "\"world\""),
    ("weight_decay", "0.0"),
    ("ft_compensation", "\"none\""),
    ("lr_final_fraction", "1.0"),
    ("release_estimate", "\"last-sample\""),
    ("loss", "null"),
];

/// Fields added to the `model` object of `config.json` later, as [`LATER_FIELDS`].
const LATER_MODEL_FIELDS: [(&str, &str); 2] = [
    ("dropout", "0.0"),
    (
        "phys",
        r#"{"head_hidden": 128, "flight_dt_s": 0.0025, "com_scale_m": 0.01,
            "velocity_scale_m_s": 0.05, "angular_velocity_scale_rad_s": 0.5}"#,
    ),
];

/// Fill the fields in `later` that `obj` lacks with their old-run values.
fn fill_later(obj: &mut serde_json::Map<String, serde_json::Value>, later: &[(&str, &str)]) {
    for (k, default) in later {
        if !obj.contains_key(*k) {
            let d = serde_json::from_str(default).expect("valid JSON literal");
            obj.insert(k.to_string(), d);
        }
    }
}

impl TrainConfig {
    /// Read a configuration written by a previous run (`RUN/config.json`) or by hand.
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        let at = |e: &dyn std::fmt::Display| msg(format!("{}: {e}", path.display()));
        let text = std::fs::read_to_string(path).map_err(|e| at(&e))?;
        let mut v: serde_json::Value = serde_json::from_str(&text).map_err(|e| at(&e))?;
        if let Some(obj) = v.as_object_mut() {
            fill_later(obj, &LATER_FIELDS);
            if let Some(model) = obj.get_mut("model").and_then(|m| m.as_object_mut()) {
                fill_later(model, &LATER_MODEL_FIELDS);
            }
        }
        serde_json::from_value(v).map_err(|e| at(&e))
    }
    /// The tool model the F/T inputs are compensated with, for data recorded by `robot`.
    pub fn ft_tool(&self, robot: &tossnet_sim::config::RobotConfig) -> Option<ToolModel> {
        (self.ft_compensation == FtCompensation::Tool).then(|| ToolModel::from_robot(robot))
    }
    /// The frame the targets are expressed in (Analy-TossNet's residuals over the Analytical
    /// flight stay in the robot frame).
    pub fn target_frame(&self) -> ResidualFrame {
        if self.model.variant.over_analytical() {
            ResidualFrame::World
        } else {
            self.residual_frame
        }
    }
    /// The optimization settings.
    pub fn loop_config(&self) -> LoopConfig {
        LoopConfig {
            w_p: self.w_p,
            w_o: self.w_o,
            learning_rate: self.learning_rate,
            lr_final_fraction: self.lr_final_fraction,
            batch_size: self.batch_size,
            epochs: self.epochs,
            patience: self.patience,
            seed: self.seed,
            weight_decay: self.weight_decay,
            stochastic: self.model.dropout > 0.0,
            loss: self.loss.unwrap_or(
                if self.model.variant == crate::model::Variant::PhysTossNet {
                    LossKind::Euclidean
                } else {
                    LossKind::Squared
                },
            ),
        }
    }
}

/// Optimization settings shared by every gradient-trained model (TossNet and the baselines).
#[derive(Clone, Copy, Debug)]
pub struct LoopConfig {
    /// Position loss weight w_p (Eq. 4).
    pub w_p: f64,
    /// Orientation loss weight w_o (Eq. 4).
    pub w_o: f64,
    /// Adam learning rate (of the first epoch).
    pub learning_rate: f64,
    /// Last epoch's learning rate over the first's (cosine decay; 1: constant).
    pub lr_final_fraction: f64,
    /// Mini-batch size.
    pub batch_size: usize,
    /// Maximum epochs.
    pub epochs: usize,
    /// Epochs without validation improvement before stopping.
    pub patience: usize,
    /// Seed of the batch order.
    pub seed: u64,
    /// L2 weight decay (0: none).
    pub weight_decay: f64,
    /// Training draws random numbers (dropout): reseed the device every epoch.
    pub stochastic: bool,
    /// The loss.
    pub loss: LossKind,
}

impl LoopConfig {
    /// The learning rate of `epoch` (1-based): cosine from `learning_rate` at the first epoch
    /// to `learning_rate · lr_final_fraction` at epoch `epochs`. A function of the epoch alone,
    /// so a resumed run continues the same schedule.
    pub fn learning_rate_at(&self, epoch: usize) -> f64 {
        let span = self.epochs.saturating_sub(1).max(1) as f64;
        let x = ((epoch.max(1) - 1) as f64 / span).min(1.0);
        let f = self.lr_final_fraction
            + (1.0 - self.lr_final_fraction) * 0.5 * (1.0 + (std::f64::consts::PI * x).cos());
        self.learning_rate * f
    }
    /// Adam with this configuration's weight decay.
    fn adam(&self) -> AdamConfig {
        let decay = (self.weight_decay > 0.0)
            .then(|| burn::optim::decay::WeightDecayConfig::new(self.weight_decay as f32));
        AdamConfig::new().with_weight_decay(decay)
    }
}

/// A network trained by [`fit`]: one `[B, T_k, F_k]` input per stream to `[B, n, 6]` normalized
/// outputs, scored by Eq. (4).
pub trait TrajectoryNet: Module {
    /// Batched forward pass.
    fn predict_batch(&self, inputs: Vec<Tensor<3>>) -> Tensor<3>;
}

impl TrajectoryNet for TossNet {
    fn predict_batch(&self, inputs: Vec<Tensor<3>>) -> Tensor<3> {
        self.forward(inputs)
    }
}

/// Input and target normalization, fitted on the training split and saved with the model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// One normalizer per encoded modality, in the variant's order.
    pub inputs: Vec<Normalizer>,
    /// Targets, one mean/std per output (3 position + 3 rotation residuals), shared by all
    /// waypoints so the loss keeps Eq. (4)'s weighting along the trajectory.
    pub target: Normalizer,
    /// Waypoints the model predicts.
    pub waypoints: usize,
    /// Waypoint times after release [s].
    #[serde(default)]
    pub traj_t_s: Vec<f32>,
    /// Frame of the target residuals (absent in runs saved before it existed: world).
    #[serde(default)]
    pub residual_frame: ResidualFrame,
    /// The gripper model the F/T inputs were compensated with (absent: raw F/T).
    #[serde(default)]
    pub ft_tool: Option<ToolModel>,
    /// How the release reference was estimated (absent: the last sample).
    #[serde(default)]
    pub release: ReleaseEstimate,
    /// When the object leaves the opening hand after the release command [s] (phys-TossNet's
    /// decoder; `baseline::nominal_separation_s` of the training data; absent: 0).
    #[serde(default)]
    pub separation_s: f64,
}

/// Per-epoch record.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpochLog {
    /// Epoch (1-based).
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss.
    pub val_loss: f64,
    /// Wall time of the epoch [s].
    pub seconds: f64,
}

/// Resumable training state (`state.json`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct TrainState {
    /// Epochs completed.
    pub epochs_done: usize,
    /// Best validation loss so far.
    pub best_val: Option<f64>,
    /// Epoch of the best checkpoint.
    pub best_epoch: usize,
    /// Epochs since the last improvement.
    pub stale: usize,
    /// History.
    pub log: Vec<EpochLog>,
    /// Set once early stopping or the epoch limit ended training.
    pub finished: bool,
}

/// Errors of training and inference, naming the file or field.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// Data problem.
    #[error(transparent)]
    Data(#[from] tossnet_data::DataError),
    /// Anything else, already one line.
    #[error("{0}")]
    Msg(String),
}

fn msg(e: impl std::fmt::Display) -> ModelError {
    ModelError::Msg(e.to_string())
}

/// The modality slices of features, by modality.
pub fn modality_data(f: &Features, m: Modality) -> (&[f32], usize) {
    match m {
        Modality::Pose => (&f.pose, f.tx),
        Modality::Twist => (&f.twist, f.tx),
        Modality::Ft => (&f.ft, f.tf),
        Modality::Sync => (&f.sync, f.tc),
        Modality::Static => (&f.statics, 1),
    }
}

impl Normalization {
    /// Fit on training features.
    pub fn fit(f: &Features, traj_t_s: &[f32], cfg: &TossNetConfig) -> Self {
        Self::fit_inputs(&modality_inputs(f, cfg), f, traj_t_s)
    }
    /// Fit on raw training inputs (`(values, steps, dim)` per stream) and `f`'s targets.
    pub fn fit_inputs(inputs: &[RawInput], f: &Features, traj_t_s: &[f32]) -> Self {
        Self {
            inputs: inputs
                .iter()
                .map(|(d, _, dim)| Normalizer::fit(d, *dim))
                .collect(),
            target: Normalizer::fit(&f.target, OUT_DIM),
            waypoints: f.tw,
            traj_t_s: traj_t_s.to_vec(),
            residual_frame: ResidualFrame::World,
            ft_tool: None,
            release: ReleaseEstimate::LastSample,
            separation_s: 0.0,
        }
    }
}

/// One input stream of a split: values `[n, steps, dim]`, steps, dim.
pub type RawInput = (Vec<f32>, usize, usize);

/// The variant's modality streams of `f`, unnormalized.
pub fn modality_inputs(f: &Features, cfg: &TossNetConfig) -> Vec<RawInput> {
    cfg.variant
        .modalities()
        .iter()
        .map(|m| {
            let (d, t) = modality_data(f, *m);
            (d.to_vec(), t, m.dim())
        })
        .collect()
}

/// Analy-TossNet's targets: residuals over the Analytical flight of every toss of `data`.
pub fn rebase_on_analytical(f: &mut Features, data: &TossData) {
    let truth: Vec<_> = (0..data.len())
        .map(|i| crate::baseline::truth(data, i).0)
        .collect();
    let bases: Vec<_> = (0..data.len())
        .map(|i| crate::baseline::analytical(data, i))
        .collect();
    rebase(f, &truth, &bases);
}

/// Normalized, model-ready arrays of a split.
pub struct Prepared {
    /// Raw features (with the release references).
    pub features: Features,
    /// Normalized inputs, one per modality.
    pub inputs: Vec<(Vec<f32>, usize, usize)>,
    /// Normalized targets `[n, tw, 6]`.
    pub target: Vec<f32>,
}

/// Normalize `f` for `cfg`'s modalities.
pub fn prepare(f: Features, cfg: &TossNetConfig, norm: &Normalization) -> Prepared {
    let raw = modality_inputs(&f, cfg);
    prepare_inputs(f, raw, norm)
}

/// Normalize raw input streams and `f`'s targets.
pub fn prepare_inputs(f: Features, raw: Vec<RawInput>, norm: &Normalization) -> Prepared {
    let inputs = raw
        .into_iter()
        .zip(&norm.inputs)
        .map(|((mut d, t, dim), n)| {
            n.apply(&mut d);
            (d, t, dim)
        })
        .collect();
    let mut target = f.target.clone();
    norm.target.apply(&mut target);
    Prepared {
        features: f,
        inputs,
        target,
    }
}

/// Tensors of the rows `rows` of `p` on `device`: inputs, targets, valid mask `[B, n, 1]`.
pub fn batch(
    p: &Prepared,
    rows: &[usize],
    device: &Device,
) -> (Vec<Tensor<3>>, Tensor<3>, Tensor<3>) {
    let b = rows.len();
    let inputs = p
        .inputs
        .iter()
        .map(|(d, t, dim)| {
            let l = t * dim;
            let mut v = Vec::with_capacity(b * l);
            for &r in rows {
                v.extend_from_slice(&d[r * l..(r + 1) * l]);
            }
            Tensor::<3>::from_data(TensorData::new(v, [b, *t, *dim]), device)
        })
        .collect();
    let tw = p.features.tw;
    let l = tw * OUT_DIM;
    let mut y = Vec::with_capacity(b * l);
    let mut mask = Vec::with_capacity(b * tw);
    for &r in rows {
        y.extend_from_slice(&p.target[r * l..(r + 1) * l]);
        mask.extend(
            p.features.valid[r * tw..(r + 1) * tw]
                .iter()
                .map(|&v| v as u8 as f32),
        );
    }
    (
        inputs,
        Tensor::<3>::from_data(TensorData::new(y, [b, tw, OUT_DIM]), device),
        Tensor::<3>::from_data(TensorData::new(mask, [b, tw, 1]), device),
    )
}

/// Eq. (4) on normalized targets over valid waypoints:
/// w_p Σ_j ‖p_j − p̂_j‖² / n + w_o Σ_j ‖o_j − ô_j‖² / n, averaged over the batch.
pub fn loss(pred: Tensor<3>, y: Tensor<3>, mask: Tensor<3>, w_p: f64, w_o: f64) -> Tensor<1> {
    loss_of(LossKind::Squared, pred, y, mask, w_p, w_o)
}

/// The loss `kind` on normalized targets over valid waypoints (see [`LossKind`]).
pub fn loss_of(
    kind: LossKind,
    pred: Tensor<3>,
    y: Tensor<3>,
    mask: Tensor<3>,
    w_p: f64,
    w_o: f64,
) -> Tensor<1> {
    let n = mask.clone().sum();
    let se = (pred - y).powi_scalar(2);
    let part = |r: std::ops::Range<usize>| -> Tensor<1> {
        let e = se.clone().slice(s![.., .., r]);
        let e = match kind {
            LossKind::Squared => e,
            // ε keeps the gradient finite at an exact prediction (1e-6 of a normalized unit).
            LossKind::Euclidean => e.sum_dim(2).add_scalar(1e-12).sqrt(),
        };
        (e * mask.clone()).sum() / n.clone()
    };
    part(0..3).mul_scalar(w_p) + part(3..6).mul_scalar(w_o)
}

/// Files of a run directory.
pub struct RunFiles {
    /// Directory.
    pub dir: PathBuf,
}

impl RunFiles {
    /// `RUN/config.json`.
    pub fn config(&self) -> PathBuf {
        self.dir.join("config.json")
    }
    /// `RUN/normalization.json`.
    pub fn normalization(&self) -> PathBuf {
        self.dir.join("normalization.json")
    }
    /// `RUN/model.safetensors`: the best checkpoint.
    pub fn best(&self) -> PathBuf {
        self.dir.join("model.safetensors")
    }
    /// `RUN/last.safetensors`: the latest epoch (for resuming).
    pub fn last(&self) -> PathBuf {
        self.dir.join("last.safetensors")
    }
    /// `RUN/state.json`.
    pub fn state(&self) -> PathBuf {
        self.dir.join("state.json")
    }
    /// `RUN/last.optim.bpk`: Adam's moments and step counts at the latest epoch (burnpack).
    pub fn optimizer(&self) -> PathBuf {
        self.dir.join("last.optim.bpk")
    }
    /// `RUN/last.optim.json`: which epoch the optimizer file holds and the parameter ids it
    /// is keyed by, in the model's visiting order.
    pub fn optimizer_ids(&self) -> PathBuf {
        self.dir.join("last.optim.json")
    }
}

/// What `last.optim.json` holds.
#[derive(Serialize, Deserialize)]
struct OptimizerIds {
    epoch: usize,
    param_ids: Vec<u64>,
}

/// The model's float-parameter ids in visiting order.
fn param_ids<M: Module>(model: &M) -> Vec<u64> {
    struct Ids(Vec<u64>);
    impl burn::module::ModuleVisitor for Ids {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            self.0.push(param.id.val());
        }
    }
    let mut v = Ids(Vec::new());
    model.visit(&mut v);
    v.0
}

/// `model` with its float parameters' ids replaced, in visiting order, by `ids` (parameter ids
/// are random per process, and the optimizer state is keyed by them).
fn with_param_ids<M: Module>(model: M, ids: &[u64]) -> Option<M> {
    struct Remap<'a>(&'a [u64], usize);
    impl burn::module::ModuleMapper for Remap<'_> {
        fn map_float<const D: usize>(
            &mut self,
            param: burn::module::Param<Tensor<D>>,
        ) -> burn::module::Param<Tensor<D>> {
            let (id, value, mapper) = param.consume();
            let new = self
                .0
                .get(self.1)
                .map_or(id, |&v| burn::module::ParamId::from(v));
            self.1 += 1;
            burn::module::Param::from_mapped_value(new, value, mapper)
        }
    }
    if param_ids(&model).len() != ids.len() {
        return None;
    }
    let mut m = Remap(ids, 0);
    Some(model.map(&mut m))
}

/// Save the optimizer's state for `epoch` beside the last checkpoint, atomically.
fn save_optimizer<M: Module>(
    files: &RunFiles,
    model: &M,
    optim: &burn::optim::ModuleOptimizer,
    epoch: usize,
) -> Result<(), ModelError> {
    let path = files.optimizer();
    let bytes = optim
        .to_record()
        .into_bytes()
        .map_err(|e| msg(format!("{}: {e:?}", path.display())))?;
    tossnet_data::dataset::write_atomic(&path, &bytes)?;
    write_json(
        &files.optimizer_ids(),
        &OptimizerIds {
            epoch,
            param_ids: param_ids(model),
        },
    )
}

/// The optimizer state saved for `epoch`, and the model re-keyed to it; None if the run has
/// none for that epoch (saved before optimizer checkpoints existed, or killed between the
/// writes): Adam then restarts.
fn load_optimizer<M: Module>(
    files: &RunFiles,
    model: M,
    optim: burn::optim::ModuleOptimizer,
    epoch: usize,
) -> Result<(M, burn::optim::ModuleOptimizer, bool), ModelError> {
    let (ids_path, path) = (files.optimizer_ids(), files.optimizer());
    if !ids_path.exists() || !path.exists() {
        return Ok((model, optim, false));
    }
    let ids: OptimizerIds = read_json(&ids_path)?;
    if ids.epoch != epoch {
        return Ok((model, optim, false));
    }
    let Some(model) = with_param_ids(model, &ids.param_ids) else {
        return Err(msg(format!(
            "{}: holds {} parameters, the model has others",
            ids_path.display(),
            ids.param_ids.len()
        )));
    };
    let bytes = std::fs::read(&path).map_err(|e| msg(format!("{}: {e}", path.display())))?;
    let record =
        burn::optim::OptimizerRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes))
            .map_err(|e| {
                msg(format!(
                    "{}: corrupt optimizer state: {e:?}",
                    path.display()
                ))
            })?;
    Ok((model, optim.load_record(record), true))
}

/// Write `v` as pretty JSON, atomically.
pub fn write_json(path: &Path, v: &impl Serialize) -> Result<(), ModelError> {
    Ok(tossnet_data::dataset::write_atomic(
        path,
        &serde_json::to_vec_pretty(v).map_err(msg)?,
    )?)
}

/// Read JSON written by [`write_json`]; errors name the file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ModelError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| msg(format!("{}: {e}", path.display())))?;
    serde_json::from_str(&text).map_err(|e| msg(format!("{}: {e}", path.display())))
}

/// Save a module's weights as safetensors, atomically.
pub fn save_weights<M: Module>(model: &M, path: &Path) -> Result<(), ModelError> {
    let tmp = path.with_extension("safetensors.tmp");
    let mut store = SafetensorsStore::from_file(&tmp).overwrite(true);
    model
        .save_into(&mut store)
        .map_err(|e| msg(format!("{}: cannot save weights: {e}", tmp.display())))?;
    canonicalize_header(&tmp)?;
    std::fs::rename(&tmp, path).map_err(|e| msg(format!("{}: {e}", path.display())))
}

/// Rewrite a safetensors header with its JSON keys sorted: burn writes the `__metadata__`
/// entries from a hash map, in an order that changes from run to run, and the same weights
/// must give the same bytes.
fn canonicalize_header(path: &Path) -> Result<(), ModelError> {
    fn sorted(v: serde_json::Value) -> serde_json::Value {
        match v {
            serde_json::Value::Object(m) => {
                let mut entries: Vec<_> = m.into_iter().collect();
                entries.sort_by(|a, b| a.0.cmp(&b.0));
                serde_json::Value::Object(
                    entries.into_iter().map(|(k, v)| (k, sorted(v))).collect(),
                )
            }
            other => other,
        }
    }
    let at = |e: &dyn std::fmt::Display| msg(format!("{}: header: {e}", path.display()));
    let mut bytes = std::fs::read(path).map_err(|e| at(&e))?;
    let n = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize)
        .filter(|&n| bytes.len() >= 8 + n)
        .ok_or_else(|| at(&"truncated"))?;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).map_err(|e| at(&e))?;
    let text = serde_json::to_string(&sorted(header)).map_err(|e| at(&e))?;
    // Same entries, so at most the same length; pad with spaces as the format allows.
    if text.len() > n {
        return Err(at(&"sorted header is longer than the original"));
    }
    bytes[8..8 + n].fill(b' ');
    bytes[8..8 + text.len()].copy_from_slice(text.as_bytes());
    std::fs::write(path, bytes).map_err(|e| at(&e))
}

/// Load weights into `model`; every tensor must be present and match.
pub fn load_weights<M: Module>(model: &mut M, path: &Path) -> Result<(), ModelError> {
    if !path.exists() {
        return Err(msg(format!("{}: no such checkpoint", path.display())));
    }
    let r = model
        .load_from(&mut SafetensorsStore::from_file(path))
        .map_err(|e| {
            msg(format!(
                "{}: corrupt or incompatible checkpoint: {e}",
                path.display()
            ))
        })?;
    if !r.missing.is_empty() || !r.errors.is_empty() {
        return Err(msg(format!(
            "{}: checkpoint does not match the config ({} tensors missing, {} mismatched{})",
            path.display(),
            r.missing.len(),
            r.errors.len(),
            r.errors
                .first()
                .map(|e| format!(": {e:?}"))
                .unwrap_or_default()
        )));
    }
    Ok(())
}

/// Mean loss of `model` (inference mode) over `p`.
pub fn evaluate_loss<M: TrajectoryNet>(
    model: &M,
    p: &Prepared,
    cfg: &LoopConfig,
    device: &Device,
) -> f64 {
    let rows: Vec<usize> = (0..p.features.n).collect();
    let (mut total, mut count) = (0.0, 0.0);
    for chunk in rows.chunks(cfg.batch_size.max(1)) {
        let (x, y, m) = batch(p, chunk, device);
        let l = loss_of(cfg.loss, model.predict_batch(x), y, m, cfg.w_p, cfg.w_o)
            .into_scalar::<f32>() as f64;
        total += l * chunk.len() as f64;
        count += chunk.len() as f64;
    }
    total / count.max(1.0)
}

/// Open a run directory: refuse one started with another configuration (`same` compares the
/// saved `config.json` with the requested one), and return the saved training state.
pub fn open_run(
    files: &RunFiles,
    same: impl FnOnce(&Path) -> Result<bool, ModelError>,
) -> Result<TrainState, ModelError> {
    std::fs::create_dir_all(&files.dir)
        .map_err(|e| msg(format!("{}: {e}", files.dir.display())))?;
    let mut state = TrainState::default();
    if files.config().exists() {
        if !same(&files.config())? {
            return Err(msg(format!(
                "{}: run was started with another configuration; choose a new --out",
                files.config().display()
            )));
        }
        if files.state().exists() {
            let text = std::fs::read_to_string(files.state()).map_err(msg)?;
            state = serde_json::from_str(&text)
                .map_err(|e| msg(format!("{}: {e}", files.state().display())))?;
        }
    }
    Ok(state)
}

/// Train (or resume) a run in `run_dir` on the dataset in `data_dir`.
pub fn train(
    data_dir: &Path,
    run_dir: &Path,
    cfg: &TrainConfig,
    on_step: &mut dyn FnMut(usize, usize, f64),
    on_epoch: &mut dyn FnMut(&EpochLog),
) -> Result<TrainState, ModelError> {
    if cfg.model.variant == crate::model::Variant::PhysTossNet {
        return crate::phys::train::train(data_dir, run_dir, cfg, on_step, on_epoch);
    }
    let files = RunFiles {
        dir: run_dir.to_path_buf(),
    };
    let state = open_run(&files, |p| {
        let old = TrainConfig::read(p)?;
        Ok(format!("{old:?}") == format!("{cfg:?}"))
    })?;
    if state.finished {
        return Ok(state);
    }
    let train_data = TossData::load(data_dir, Subset::Train(cfg.fold))?;
    let val_data = TossData::load(data_dir, Subset::Val(cfg.fold))?;
    let win = InputWindow {
        window_s: cfg.window_s,
        ft_tool: cfg.ft_tool(&train_data.manifest.sim_config.robot),
        release: cfg.release_estimate,
    };
    let mut model_cfg = cfg.model.clone();
    model_cfg.waypoints = train_data.traj_t_s.len();
    let mut ftr = build(&train_data, win).map_err(msg)?;
    let mut fva = build(&val_data, win).map_err(msg)?;
    let traj_t_s = train_data.traj_t_s.clone();
    if model_cfg.variant.over_analytical() {
        rebase_on_analytical(&mut ftr, &train_data);
        rebase_on_analytical(&mut fva, &val_data);
    }
    let frame = cfg.target_frame();
    targets_to_frame(&mut ftr, &traj_t_s, frame);
    targets_to_frame(&mut fva, &traj_t_s, frame);
    drop((train_data, val_data));
    let mut norm = Normalization::fit(&ftr, &traj_t_s, &model_cfg);
    norm.residual_frame = frame;
    norm.ft_tool = win.ft_tool;
    norm.release = win.release;
    let train_p = prepare(ftr, &model_cfg, &norm);
    let val_p = prepare(fva, &model_cfg, &norm);
    cfg.save(files.config())
        .map_err(|e| msg(format!("{}: {e}", files.config().display())))?;
    write_json(&files.normalization(), &norm)?;

    let device = crate::backend::device().autodiff();
    device.seed(cfg.seed);
    let model = model_cfg.init(&device);
    fit(
        model,
        &train_p,
        &val_p,
        &cfg.loop_config(),
        &files,
        state,
        on_step,
        on_epoch,
    )
}

/// The epoch loop shared by every gradient-trained model: Adam on Eq. (4) over shuffled
/// mini-batches, validation loss after each epoch, the best and the last checkpoint, the state
/// saved every epoch (a run resumes from `last.safetensors`), early stopping. `model` lives on
/// an autodiff device and is replaced by the last checkpoint when resuming.
#[allow(clippy::too_many_arguments)]
pub fn fit<M: TrajectoryNet>(
    mut model: M,
    train_p: &Prepared,
    val_p: &Prepared,
    cfg: &LoopConfig,
    files: &RunFiles,
    mut state: TrainState,
    on_step: &mut dyn FnMut(usize, usize, f64),
    on_epoch: &mut dyn FnMut(&EpochLog),
) -> Result<TrainState, ModelError> {
    let plain = crate::backend::device();
    let device = plain.clone().autodiff();
    let mut optim = cfg.adam().init();
    if state.epochs_done > 0 {
        load_weights(&mut model, &files.last())?;
        // Adam's moments come back with the weights, so a resumed run ends where an
        // uninterrupted one does (runs saved before this restart them).
        (model, optim, _) = load_optimizer(files, model, optim, state.epochs_done)?;
    }
    let n = train_p.features.n;
    let steps = n.div_ceil(cfg.batch_size.max(1));
    for epoch in state.epochs_done + 1..=cfg.epochs {
        let t0 = std::time::Instant::now();
        if cfg.stochastic {
            // Dropout masks from the epoch alone, so a resumed run draws what an uninterrupted
            // one would. Only then: burn initializes weights lazily, and reseeding here would
            // change the initial weights of deterministic runs too.
            device.seed(Rng::derive(cfg.seed, epoch as u64 | 1 << 32).next_u64());
        }
        let mut order: Vec<usize> = (0..n).collect();
        let mut rng = Rng::derive(cfg.seed, epoch as u64);
        for i in (1..n).rev() {
            order.swap(i, rng.below(i + 1));
        }
        let mut sum = 0.0;
        let lr = cfg.learning_rate_at(epoch);
        for (s, rows) in order.chunks(cfg.batch_size.max(1)).enumerate() {
            let (x, y, m) = batch(train_p, rows, &device);
            let l = loss_of(cfg.loss, model.predict_batch(x), y, m, cfg.w_p, cfg.w_o);
            let lv = l.clone().into_scalar::<f32>() as f64;
            let grads = GradientsParams::from_grads(l.backward(), &model);
            model = optim.step(lr, model, grads);
            sum += lv * rows.len() as f64;
            on_step(s + 1, steps, lv);
        }
        let val = evaluate_loss(&model.valid(), val_p, cfg, &plain);
        let log = EpochLog {
            epoch,
            train_loss: sum / n as f64,
            val_loss: val,
            seconds: t0.elapsed().as_secs_f64(),
        };
        on_epoch(&log);
        state.log.push(log);
        state.epochs_done = epoch;
        let improved = state.best_val.is_none_or(|b| val < b);
        if improved {
            state.best_val = Some(val);
            state.best_epoch = epoch;
            state.stale = 0;
            save_weights(&model.valid(), &files.best())?;
        } else {
            state.stale += 1;
        }
        save_weights(&model.valid(), &files.last())?;
        save_optimizer(files, &model, &optim, epoch)?;
        state.finished = state.stale >= cfg.patience || epoch == cfg.epochs;
        write_json(&files.state(), &state)?;
        if state.finished {
            break;
        }
    }
    state.finished = true;
    write_json(&files.state(), &state)?;
    Ok(state)
}

/// Wall time [ms] of `steps` training steps (forward, Eq. 4 loss, backward, Adam) on batches
/// of `data`, after two warm-up steps: what `tossnet bench train` reports.
pub fn time_steps(
    data: &TossData,
    cfg: &TrainConfig,
    steps: usize,
) -> Result<Vec<f64>, ModelError> {
    let mut model_cfg = cfg.model.clone();
    model_cfg.waypoints = data.traj_t_s.len();
    let f = build(
        data,
        InputWindow {
            window_s: cfg.window_s,
            ft_tool: cfg.ft_tool(&data.manifest.sim_config.robot),
            release: cfg.release_estimate,
        },
    )
    .map_err(msg)?;
    let norm = Normalization::fit(&f, &data.traj_t_s, &model_cfg);
    let p = prepare(f, &model_cfg, &norm);
    let device = crate::backend::device().autodiff();
    device.seed(cfg.seed);
    let mut model = model_cfg.init(&device);
    let mut optim = cfg.loop_config().adam().init();
    let n = p.features.n;
    let mut rng = Rng::derive(cfg.seed, 1);
    let mut times = Vec::with_capacity(steps);
    for s in 0..steps + 2 {
        let rows: Vec<usize> = (0..cfg.batch_size).map(|_| rng.below(n)).collect();
        let t0 = std::time::Instant::now();
        let (x, y, m) = batch(&p, &rows, &device);
        let l = loss(model.forward(x), y, m, cfg.w_p, cfg.w_o);
        let grads = GradientsParams::from_grads(l.backward(), &model);
        model = optim.step(cfg.learning_rate, model, grads);
        if s >= 2 {
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(times)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn losses_on_a_known_residual() {
        let d = Device::flex();
        // Two waypoints: position error (3, 4, 0) and orientation error (0, 0, 2) on the first,
        // a masked-out second one with a huge error.
        let pred = Tensor::<3>::from_data(
            TensorData::new(
                vec![
                    3.0f32, 4.0, 0.0, 0.0, 0.0, 2.0, 9e3, 0.0, 0.0, 0.0, 0.0, 0.0,
                ],
                [1, 2, 6],
            ),
            &d,
        );
        let y = Tensor::<3>::zeros([1, 2, 6], &d);
        let mask = Tensor::<3>::from_data(TensorData::new(vec![1.0f32, 0.0], [1, 2, 1]), &d);
        let l = |k: LossKind, w_p: f64, w_o: f64| {
            loss_of(k, pred.clone(), y.clone(), mask.clone(), w_p, w_o).into_scalar::<f32>()
        };
        assert_eq!(l(LossKind::Squared, 1.0, 1.0), 25.0 + 4.0);
        assert!((l(LossKind::Euclidean, 1.0, 1.0) - 7.0).abs() < 1e-5);
        assert!((l(LossKind::Euclidean, 2.0, 0.5) - 11.0).abs() < 1e-5);
    }

    #[test]
    fn cosine_schedule_runs_from_the_rate_to_its_final_fraction() {
        let mut c = TrainConfig::new(crate::model::TossNetConfig::new(
            crate::model::Variant::TossNet,
        ))
        .with_epochs(11)
        .with_lr_final_fraction(0.1)
        .loop_config();
        let lr: Vec<f64> = (1..=11).map(|e| c.learning_rate_at(e)).collect();
        assert!((lr[0] - 1e-3).abs() < 1e-15 && (lr[10] - 1e-4).abs() < 1e-15);
        // Half way, the cosine is at the mean of the two rates.
        assert!((lr[5] - 0.5 * (1e-3 + 1e-4)).abs() < 1e-15);
        assert!(lr.windows(2).all(|w| w[1] < w[0]));
        c.lr_final_fraction = 1.0;
        assert!((1..=11).all(|e| c.learning_rate_at(e) == 1e-3));
    }
}
