//! Any run directory — a TossNet variant (`training::TrainConfig` in `config.json`) or a
//! baseline (`baseline::run::BaselineConfig`, told apart by its `baseline` field) — behind one
//! load / predict / evaluate interface for `tossnet eval`, `report` and `figures`.

use crate::baseline::run::BaselineRun;
use crate::baseline::Trajectory;
use crate::metrics::TossErrors;
use crate::nn::model::Variant;
use crate::phys::train::PhysRun;
use crate::predict::batched::TrainedRun;
use crate::train::RunDir;
use crate::ModelError;
use std::path::Path;
use tossnet_data::loader::{Subset, TossData};

/// A loaded run of any model.
pub enum Run {
    /// TossNet, syn-/r-/ft-TossNet or Analy-TossNet.
    TossNet(Box<TrainedRun>),
    /// A baseline of Sec. IV-B.
    Baseline(Box<BaselineRun>),
    /// phys-TossNet.
    Phys(Box<PhysRun>),
}

impl Run {
    /// Load `run_dir`, whichever model it holds.
    pub fn load(run_dir: &Path) -> Result<Self, ModelError> {
        let config = RunDir::new(run_dir).config();
        let is_baseline = std::fs::read_to_string(&config)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v.get("baseline").is_some());
        Ok(if is_baseline {
            Run::Baseline(Box::new(BaselineRun::load(run_dir)?))
        } else if is_phys(&config) {
            Run::Phys(Box::new(PhysRun::load(run_dir)?))
        } else {
            Run::TossNet(Box::new(TrainedRun::load(run_dir)?))
        })
    }

    /// The model's CLI name.
    pub fn name(&self) -> &'static str {
        match self {
            Run::TossNet(r) => r.config.model.variant.name(),
            Run::Baseline(r) => r.config.baseline.name(),
            Run::Phys(r) => r.config.model.variant.name(),
        }
    }

    /// Predicted (p_j, o_j) trajectories for every toss of `data`.
    pub fn predict(&self, data: &TossData) -> Result<Vec<Trajectory>, ModelError> {
        match self {
            Run::TossNet(r) => r.predict(data),
            Run::Baseline(r) => r.predict(data),
            Run::Phys(r) => r.predict(data),
        }
    }

    /// Per-toss errors on `subset` of the dataset in `data_dir`.
    pub fn evaluate(&self, data_dir: &Path, subset: Subset) -> Result<Vec<TossErrors>, ModelError> {
        match self {
            Run::TossNet(r) => r.evaluate(data_dir, subset),
            Run::Baseline(r) => r.evaluate(data_dir, subset),
            Run::Phys(r) => r.evaluate(data_dir, subset),
        }
    }
}

/// Whether the run configuration at `config` is a phys-TossNet's.
pub fn is_phys(config: &Path) -> bool {
    std::fs::read_to_string(config)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["model"]["variant"] == Variant::PhysTossNet.name())
}
