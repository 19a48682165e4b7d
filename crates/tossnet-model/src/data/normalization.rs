//! Input and target normalization, fitted on the training split and saved with the model.

use crate::data::compensation::ToolModel;
use crate::data::features::{Features, Normalizer, ReleaseEstimate, ResidualFrame, OUT_DIM};
use crate::nn::model::{Modality, TossNetConfig};
use serde::{Deserialize, Serialize};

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
