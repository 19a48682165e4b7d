//! Every training hyperparameter in one config type, the optimizer's nested in it (and in the
//! baselines' [`crate::baseline::run::BaselineConfig`]), and the migration of configurations
//! saved by older runs.

use super::loss::LossKind;
use crate::data::compensation::{FtCompensation, ToolModel};
use crate::data::features::{ReleaseEstimate, ResidualFrame};
use crate::nn::model::TossNetConfig;
use crate::ModelError;
use burn::optim::AdamConfig;
use burn::prelude::*;
use std::path::Path;

/// Every training hyperparameter.
#[derive(Config, Debug, PartialEq)]
pub struct TrainConfig {
    /// The network.
    pub model: TossNetConfig,
    /// Input window before release [s] (Table IX: 0.1, 0.5, 1.0).
    #[config(default = 1.0)]
    pub window_s: f64,
    /// The optimizer, the loss and the epoch loop.
    #[config(default = "OptimizerConfig::new()")]
    pub optimizer: OptimizerConfig,
    /// Cross-validation fold (None: the default 70/20/10 split).
    #[config(default = "None")]
    pub fold: Option<usize>,
    /// Frame of the target residuals over the ballistic guess (Analy-TossNet: always world).
    #[config(default = "ResidualFrame::Carried")]
    pub residual_frame: ResidualFrame,
    /// F/T input: the raw reading or tool-compensated (the gripper's own wrench subtracted).
    #[config(default = "FtCompensation::Tool")]
    pub ft_compensation: FtCompensation,
    /// How the release reference the targets are residuals over is estimated from the robot
    /// stream (runs saved before the choice: the last sample).
    #[config(default = "ReleaseEstimate::LineFit")]
    pub release_estimate: ReleaseEstimate,
}

/// The optimizer (Adam), the loss weights and the epoch loop: one type, nested in every
/// gradient-trained model's configuration.
#[derive(Config, Debug, PartialEq)]
pub struct OptimizerConfig {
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
    /// L2 weight decay added to the gradients by Adam (0: none).
    #[config(default = 0.0)]
    pub weight_decay: f64,
    /// The training loss (None: the model's own — Eq. (4) for the TossNet variants and the
    /// baselines, the Euclidean form for phys-TossNet).
    #[config(default = "None")]
    pub loss: Option<LossKind>,
}

impl OptimizerConfig {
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
    pub fn adam(&self) -> AdamConfig {
        let decay = (self.weight_decay > 0.0)
            .then(|| burn::optim::decay::WeightDecayConfig::new(self.weight_decay as f32));
        AdamConfig::new().with_weight_decay(decay)
    }
}

/// Fields added to `config.json` after runs were first saved, with the value that reproduces
/// those older runs (they are filled in when missing).
const LATER_FIELDS: [(&str, &str); 3] = [
    ("residual_frame", "\"world\""),
    ("ft_compensation", "\"none\""),
    ("release_estimate", "\"last-sample\""),
];

/// Fields of [`OptimizerConfig`] added later, as [`LATER_FIELDS`].
const LATER_OPTIMIZER_FIELDS: [(&str, &str); 3] = [
    ("weight_decay", "0.0"),
    ("lr_final_fraction", "1.0"),
    ("loss", "null"),
];

/// The fields that moved from the top level of a configuration into its `optimizer` (runs
/// saved before 2026-12-17 hold them at the top).
const OPTIMIZER_FIELDS: [&str; 10] = [
    "w_p",
    "w_o",
    "learning_rate",
    "lr_final_fraction",
    "batch_size",
    "epochs",
    "patience",
    "seed",
    "weight_decay",
    "loss",
];

/// Bring a saved configuration object (TossNet's or a baseline's) to the current layout: the
/// optimizer's fields nested, later fields filled with the values that reproduce old runs.
pub(crate) fn migrate(obj: &mut serde_json::Map<String, serde_json::Value>) {
    if !obj.contains_key("optimizer") {
        let mut opt = serde_json::Map::new();
        for k in OPTIMIZER_FIELDS {
            if let Some(v) = obj.remove(k) {
                opt.insert(k.to_string(), v);
            }
        }
        obj.insert("optimizer".into(), serde_json::Value::Object(opt));
    }
    if let Some(opt) = obj.get_mut("optimizer").and_then(|o| o.as_object_mut()) {
        fill_later(opt, &LATER_OPTIMIZER_FIELDS);
    }
}

/// Fields added to the `model` object of `config.json` later, as [`LATER_FIELDS`].
const LATER_MODEL_FIELDS: [(&str, &str); 3] = [
    ("dropout", "0.0"),
    ("fused", "true"),
    (
        "phys",
        r#"{"head_hidden": 128, "flight_dt_s": 0.0025, "com_scale_m": 0.01,
            "velocity_scale_m_s": 0.05, "angular_velocity_scale_rad_s": 0.5}"#,
    ),
];

/// Fields added to `model.phys` later, as [`LATER_FIELDS`]: runs saved before the recall prior
/// (2026-12-23) start from the identification's prior; runs saved before the kept inertia and
/// its refit (later that day) let the head move a recalled inertia and do not refit it; runs
/// saved before the release validation (later still) keep every recalled median release, and
/// those before the parts' validation validate the whole recall.
const LATER_PHYS_FIELDS: [(&str, &str); 14] = [
    ("recall", "false"),
    ("recall_neighbours", "32"),
    ("recall_gate", "0.0"),
    ("recall_width_std_m", "0.0005"),
    ("recall_iterations", "15"),
    ("recall_inertia_prior", "30.0"),
    ("recall_velocity_prior_m_s", "0.5"),
    ("recall_angular_velocity_prior_rad_s", "5.0"),
    ("recall_dropout", "0.0"),
    ("recall_keep_inertia", "false"),
    ("recall_refine_iterations", "0"),
    ("recall_validate_release", "false"),
    ("recall_validate_parts", "false"),
    ("waypoint_residual", "false"),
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
        let text = std::fs::read_to_string(path).map_err(ModelError::io(path))?;
        let mut v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ModelError::file(path, e))?;
        if let Some(obj) = v.as_object_mut() {
            migrate(obj);
            fill_later(obj, &LATER_FIELDS);
            if let Some(model) = obj.get_mut("model").and_then(|m| m.as_object_mut()) {
                fill_later(model, &LATER_MODEL_FIELDS);
                if let Some(phys) = model.get_mut("phys").and_then(|m| m.as_object_mut()) {
                    fill_later(phys, &LATER_PHYS_FIELDS);
                }
            }
        }
        serde_json::from_value(v).map_err(|e| ModelError::file(path, e))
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
    /// The epoch loop's settings: the optimizer, the model's loss, whether it draws random
    /// numbers (dropout).
    pub fn loop_config(&self) -> LoopConfig {
        let own = if self.model.variant == crate::nn::model::Variant::PhysTossNet {
            LossKind::Euclidean
        } else {
            LossKind::Squared
        };
        LoopConfig {
            optimizer: self.optimizer.clone(),
            loss: self.optimizer.loss.unwrap_or(own),
            stochastic: self.model.dropout > 0.0,
        }
    }
}

/// What the epoch loop ([`super::fit()`]) runs with: the optimizer, and the loss and
/// randomness the model calls for.
#[derive(Clone, Debug)]
pub struct LoopConfig {
    /// The optimizer and the loop's limits.
    pub optimizer: OptimizerConfig,
    /// The loss.
    pub loss: LossKind,
    /// Training draws random numbers (dropout): reseed the device every epoch.
    pub stochastic: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_schedule_runs_from_the_rate_to_its_final_fraction() {
        let mut c = OptimizerConfig::new()
            .with_epochs(11)
            .with_lr_final_fraction(0.1);
        let lr: Vec<f64> = (1..=11).map(|e| c.learning_rate_at(e)).collect();
        assert!((lr[0] - 1e-3).abs() < 1e-15 && (lr[10] - 1e-4).abs() < 1e-15);
        // Half way, the cosine is at the mean of the two rates.
        assert!((lr[5] - 0.5 * (1e-3 + 1e-4)).abs() < 1e-15);
        assert!(lr.windows(2).all(|w| w[1] < w[0]));
        c.lr_final_fraction = 1.0;
        assert!((1..=11).all(|e| c.learning_rate_at(e) == 1e-3));
    }
}
