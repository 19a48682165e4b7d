//! phys-TossNet's extra inputs: the payload identification's estimate per toss (a normalized
//! input of the head) and the context the decoder needs (the sensed release reference in G₀,
//! the separation time, the identified CoM), which is not normalized.

use super::flight::{TossContext, CONTEXT, PARAMS};
use crate::data::compensation::ToolModel;
use crate::data::features::Features;
use crate::identify::dataset::{identify_row, sim_ft_delay_s};
use crate::identify::{IdentifyConfig, IdentifyError, PayloadEstimate, PayloadIdentifier};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tossnet_data::loader::TossData;
use tossnet_sim::config::SensorConfig;

/// What the identification needs to know of the robot, saved with a run
/// (`RUN/identification.json`) so that a predictor built from the run alone identifies as
/// training did: the gripper's model, the sensor's rates, noise, range and bias spread, and
/// the F/T reading's delay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdentifySetup {
    /// The gripper whose wrench is subtracted.
    pub tool: ToolModel,
    /// The F/T sensor and robot stream.
    pub sensor: SensorConfig,
    /// The F/T reading's delay behind the robot stream [s].
    pub ft_delay_s: f64,
    /// The run's input window where it is shorter than the recorded streams [s]: the
    /// identification then uses only the samples within it, as the encoders do (None: every
    /// sample; runs before 2026-12-24).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window_s: Option<f64>,
    /// The identification's [`IdentifyConfig::bias_prior_weight`] (None: runs made before it
    /// existed, which identified with 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias_prior_weight: Option<f64>,
}

impl IdentifySetup {
    /// The setup of a dataset's robot and sensor.
    pub fn of(data: &TossData) -> Self {
        let sim = &data.manifest.sim_config;
        Self {
            tool: ToolModel::from_robot(&sim.robot),
            sensor: sim.sensor.clone(),
            ft_delay_s: sim_ft_delay_s(data),
            window_s: None,
            bias_prior_weight: Some(IdentifyConfig::default().bias_prior_weight),
        }
    }

    /// The setup of a dataset's robot and sensor for a run whose input window is `window_s`:
    /// a window shorter than the recorded streams also bounds the identification.
    pub fn with_window(data: &TossData, window_s: f64) -> Self {
        let mut s = Self::of(data);
        if window_s < s.sensor.window_s - 1e-9 {
            s.window_s = Some(window_s);
        }
        s
    }
    /// The identification's settings: the defaults, with the run's window and prior weight.
    pub fn identify_config(&self) -> IdentifyConfig {
        IdentifyConfig {
            from_s: self.window_s.map(|w| -w),
            bias_prior_weight: self.bias_prior_weight.unwrap_or(1.0),
            ..IdentifyConfig::default()
        }
    }

    /// A streaming identifier with [`Self::identify_config`].
    pub fn identifier(&self) -> PayloadIdentifier {
        PayloadIdentifier::new(
            self.identify_config(),
            &self.tool,
            &self.sensor,
            self.ft_delay_s,
            0.0,
        )
    }
}

/// The static features of one toss: its identification estimate (zeros and a 0 flag if none)
/// and the grasp width the gripper reported, if it did.
pub fn static_row(
    est: Result<PayloadEstimate, IdentifyError>,
    grasp_width_m: Option<f32>,
) -> [f32; STATIC_DIM] {
    let mut row = [0.0f32; STATIC_DIM];
    // row[ID_DIM..] (the recall) is set by `recall::priors`.
    if let Ok(e) = est {
        let ln = |s: f64| s.max(1e-12).ln() as f32;
        let (c, s) = (e.com_in_tcp_m, e.com_std_m);
        row[..9].copy_from_slice(&[
            e.mass_kg as f32,
            c[0] as f32,
            c[1] as f32,
            c[2] as f32,
            ln(e.mass_std_kg),
            ln(s[0]),
            ln(s[1]),
            ln(s[2]),
            1.0,
        ]);
    }
    if let Some(w) = grasp_width_m {
        row[9..ID_DIM].copy_from_slice(&[w, 1.0]);
    }
    row
}

/// Identification features per toss: mass [kg], CoM in the TCP frame (3) [m], ln σ of the mass
/// and of the CoM (3), and 1 if identified (0 and zeros elsewhere if not); then the finger
/// opening the gripper reports [m] and 1 if it reported one (datasets of schema 3; 0, 0 if not).
pub const ID_DIM: usize = 11;

/// The head's static inputs per toss: the [`ID_DIM`] identification features, then 1 if the
/// prior was recalled from the training tosses ([`super::recall`]) and the match's d² over the
/// gate (0, 0 if not); with the recall's parts validated
/// (`recall::RecallSettings::validate_parts`), 1 if the orientation was recalled and 1 if the
/// position was.
pub const STATIC_DIM: usize = ID_DIM + 2;

/// Context values per toss: [`TossContext::pack`], the prior θ₀ ([`PARAMS`]), and 1 if θ₀ was
/// recalled from the training tosses (0 if it is the identification's).
pub const CONTEXT_DIM: usize = CONTEXT + PARAMS + 1;

/// The identification features `[n, STATIC_DIM]` of every toss of `data` (default
/// identification settings, the streams within `setup.window_s` or whole, the robot of
/// `setup`), computed in parallel; the result does not depend on the thread count.
pub fn identification(data: &TossData, setup: &IdentifySetup) -> Vec<f32> {
    let width = data.gripper_width_m();
    let rows: Vec<[f32; STATIC_DIM]> = (0..data.len())
        .into_par_iter()
        .map_init(
            || setup.identifier(),
            |id, i| static_row(identify_row(id, data, i), width.map(|w| w.row(i)[0])),
        )
        .collect();
    rows.into_iter().flatten().collect()
}

/// The context rows `[n, CONTEXT_DIM]` of features `f` with priors `priors` (one per toss;
/// whether each was recalled is read from `f.statics`, set by `recall::priors`), the object
/// leaving the hand `t_sep_s` after the release command.
pub fn contexts(f: &Features, t_sep_s: f64, priors: &[[f32; PARAMS]]) -> Vec<f32> {
    assert_eq!(priors.len(), f.n, "one prior per toss");
    f.reference
        .iter()
        .zip(priors)
        .zip(f.statics.chunks_exact(STATIC_DIM))
        .flat_map(|((r, p), s)| context_row(r, t_sep_s, p, recalled(s)))
        .collect()
}

/// Whether the statics row `s` (`recall::priors` applied) holds a recalled prior, whole or in
/// part (with the parts validated: its orientation or its position). The head keeps the
/// prior's inertia then: where the orientation was withdrawn, the matches did as well with the
/// identification's sphere (2026-12-23: a head free to move it on those tosses — the cubes',
/// the balls' — learned from the unrecalled ones and made their orientation 4× worse).
pub fn recalled(s: &[f32]) -> bool {
    s[ID_DIM] > 0.5 || s[ID_DIM + 1] > 0.5
}

/// One toss's context row: its release reference (through f32, as in the batched inputs),
/// prior, and whether the prior was recalled.
pub fn context_row(
    r: &crate::data::features::Reference,
    t_sep_s: f64,
    prior: &[f32; PARAMS],
    recalled: bool,
) -> [f32; CONTEXT_DIM] {
    let mut row = [0.0f32; CONTEXT_DIM];
    row[..CONTEXT].copy_from_slice(&TossContext::new(r, t_sep_s).pack());
    row[CONTEXT..CONTEXT + PARAMS].copy_from_slice(prior);
    row[CONTEXT + PARAMS] = recalled as u8 as f32;
    row
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run saved before the bias prior had a weight identifies as it did then (weight 1);
    /// a new run keeps the weight it was trained with.
    #[test]
    fn a_runs_identification_keeps_the_prior_weight_it_was_trained_with() {
        let mut setup = IdentifySetup {
            tool: ToolModel::from_robot(&tossnet_sim::config::RobotConfig::default()),
            sensor: SensorConfig::default(),
            ft_delay_s: 4e-4,
            window_s: None,
            bias_prior_weight: None,
        };
        let old = serde_json::to_string(&setup).unwrap();
        assert!(!old.contains("bias_prior_weight"), "{old}");
        let back: IdentifySetup = serde_json::from_str(&old).unwrap();
        assert_eq!(back.identify_config().bias_prior_weight, 1.0);
        setup.bias_prior_weight = Some(0.35);
        let new: IdentifySetup =
            serde_json::from_str(&serde_json::to_string(&setup).unwrap()).unwrap();
        assert_eq!(new.identify_config().bias_prior_weight, 0.35);
        assert_eq!(
            IdentifyConfig::default().bias_prior_weight,
            0.35,
            "docs/identification.md gives the default"
        );
    }
}
