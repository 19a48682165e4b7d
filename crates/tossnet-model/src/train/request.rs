//! What `tossnet train` asks for, as a library call: any model by name (a TossNet variant or a
//! baseline of Sec. IV-B), its configuration from a file or the defaults, a few overrides, and
//! cross-validation folds.

use super::{train, OptimizerConfig, RunDir, TrainConfig, TrainState};
use crate::baseline::run::{train_baseline, BaselineConfig, BaselineKind};
use crate::data::compensation::FtCompensation;
use crate::nn::model::{TossNetConfig, Variant};
use crate::ModelError;
use std::path::{Path, PathBuf};
use tossnet_sim::names::Named;

/// A trainable model, by the name `tossnet train --model` takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelKind {
    /// A TossNet variant.
    Net(Variant),
    /// A baseline of Sec. IV-B.
    Baseline(BaselineKind),
}

impl ModelKind {
    /// Every model, variants first.
    pub fn all() -> Vec<ModelKind> {
        Variant::ALL
            .iter()
            .map(|&v| ModelKind::Net(v))
            .chain(BaselineKind::ALL.iter().map(|&b| ModelKind::Baseline(b)))
            .collect()
    }
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Net(v) => v.name(),
            ModelKind::Baseline(b) => b.name(),
        }
    }
    /// The model called `s`.
    pub fn parse(s: &str) -> Result<Self, ModelError> {
        Self::all()
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Self::all().iter().map(|m| m.name()).collect();
                ModelError::Run(format!(
                    "unknown model '{s}': expected one of {}",
                    names.join(", ")
                ))
            })
    }
}

/// Settings that override the configuration (file or defaults) of a training request.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// Maximum epochs.
    pub epochs: Option<usize>,
    /// Input window before release [s].
    pub window_s: Option<f64>,
    /// Cross-validation fold.
    pub fold: Option<usize>,
    /// The TossNet variants' F/T input.
    pub ft_compensation: Option<FtCompensation>,
    /// The fused CPU LSTM operations (false: burn's tensor ops).
    pub fused: Option<bool>,
    /// e-MLP's and e-GPR's embedding run.
    pub embedding_run: Option<PathBuf>,
}

/// A training request: the model, its configuration file (None: the defaults), overrides.
#[derive(Clone, Debug)]
pub struct TrainRequest {
    /// Which model.
    pub model: ModelKind,
    /// A configuration as written to `RUN/config.json` (None: the model's defaults).
    pub config: Option<PathBuf>,
    /// Overrides of the configuration.
    pub overrides: Overrides,
}

/// What a finished (or already finished) training produced.
#[derive(Clone, Debug)]
pub struct Trained {
    /// The model's name.
    pub name: &'static str,
    /// The training state (`epochs_done` 0: nothing to train, e.g. Analytical).
    pub state: TrainState,
    /// The file holding the trained model.
    pub weights: PathBuf,
}

fn apply(o: &mut OptimizerConfig, window_s: &mut f64, fold: &mut Option<usize>, v: &Overrides) {
    if let Some(e) = v.epochs {
        o.epochs = e;
    }
    if let Some(w) = v.window_s {
        *window_s = w;
    }
    if v.fold.is_some() {
        *fold = v.fold;
    }
}

impl TrainRequest {
    /// Train (or resume) the request's model on `data` into `out`.
    pub fn run(
        &self,
        data: &Path,
        out: &Path,
        on_step: &mut dyn FnMut(usize, usize, f64),
        on_epoch: &mut dyn FnMut(&super::EpochLog),
    ) -> Result<Trained, ModelError> {
        let v = &self.overrides;
        if let Some(f) = v.fold {
            if f >= tossnet_data::splits::FOLDS {
                return Err(ModelError::Run(format!(
                    "fold {f} is not in 0..{}",
                    tossnet_data::splits::FOLDS
                )));
            }
        }
        let dir = RunDir::new(out);
        match self.model {
            ModelKind::Baseline(kind) if v.embedding_run.is_some() && !kind.needs_embedding() => {
                Err(ModelError::Run(
                    "only e-mlp and e-gpr take an embedding run".into(),
                ))
            }
            ModelKind::Baseline(kind) => {
                let mut cfg = match &self.config {
                    Some(p) => BaselineConfig::read(p)?,
                    None => BaselineConfig::new(kind),
                };
                if v.ft_compensation.is_some() {
                    return Err(ModelError::Run(
                        "F/T compensation: only the TossNet variants take it (baselines see raw \
                         F/T)"
                            .into(),
                    ));
                }
                cfg.baseline = kind;
                apply(&mut cfg.optimizer, &mut cfg.window_s, &mut cfg.fold, v);
                if let Some(r) = &v.embedding_run {
                    // Absolute, so the run loads from any working directory.
                    let abs = std::fs::canonicalize(r).map_err(ModelError::io(r))?;
                    cfg.embedding_run = Some(abs.display().to_string());
                } else if kind.needs_embedding() && cfg.embedding_run.is_none() {
                    return Err(ModelError::Run(format!(
                        "{} needs a trained TossNet run's embedding (an embedding run)",
                        kind.name()
                    )));
                }
                let state = train_baseline(data, out, &cfg, on_step, on_epoch)?;
                let weights = match kind {
                    BaselineKind::Analytical => dir.config(),
                    BaselineKind::EGpr => dir.gp(),
                    _ => dir.best(),
                };
                Ok(Trained {
                    name: kind.name(),
                    state,
                    weights,
                })
            }
            ModelKind::Net(variant) => {
                if v.embedding_run.is_some() {
                    return Err(ModelError::Run(
                        "only e-mlp and e-gpr take an embedding run".into(),
                    ));
                }
                let mut cfg = match &self.config {
                    Some(p) => TrainConfig::read(p)?,
                    None => TrainConfig::new(TossNetConfig::new(variant)),
                };
                cfg.model.variant = variant;
                apply(&mut cfg.optimizer, &mut cfg.window_s, &mut cfg.fold, v);
                if let Some(c) = v.ft_compensation {
                    cfg.ft_compensation = c;
                }
                if let Some(f) = v.fused {
                    cfg.model.fused = f;
                }
                let state = train(data, out, &cfg, on_step, on_epoch)?;
                Ok(Trained {
                    name: variant.name(),
                    state,
                    weights: dir.best(),
                })
            }
        }
    }
}
