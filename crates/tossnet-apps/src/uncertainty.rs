//! Predictive uncertainty by a deep ensemble (Lakshminarayanan et al., 2017): K models of one
//! kind trained from different seeds; the prediction is their mean flight, its uncertainty
//! their spread, scaled by one factor fitted on the validation split.
//!
//! Why an ensemble and not a Gaussian negative-log-likelihood head: the ensemble needs no
//! change to any model (every run `tossnet train` makes can be a member, phys-TossNet
//! included, whose decoder is the exact flight and has no per-waypoint output to put a
//! variance on), it captures the model's own error (what differs between members is what the
//! data did not pin down), and one scale fitted on held-out tosses calibrates it. Its cost is
//! K trainings and K forward passes.
//!
//! **The σ.** Per waypoint j, σ_j = s · √(⅓ · mean_k |p_kj − p̄_j|²): an isotropic per-axis
//! standard deviation of the CoM. **Calibration**: the coverage of the kσ ball, the share of
//! waypoints with |p̄_j − p_j| ≤ k σ_j, against an isotropic 3-D Gaussian's P(χ₃ ≤ k) (0.199
//! for k = 1, 0.739 for k = 2); s is set by bisection so that the 2σ coverage on the validation
//! split is 0.739, and the test split's coverage is reported.

use crate::predictor::Predicted;
use crate::AppError;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tossnet_data::loader::TossData;
use tossnet_model::baseline;
use tossnet_model::predict::run::Run;

/// P(χ₃ ≤ 1): the mass of an isotropic 3-D Gaussian inside its 1σ ball.
pub const NOMINAL_1SIGMA: f64 = 0.198_748;
/// P(χ₃ ≤ 2).
pub const NOMINAL_2SIGMA: f64 = 0.738_536;

/// The members and the scale of an ensemble (`ensemble.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EnsembleFile {
    /// Member run directories.
    pub members: Vec<PathBuf>,
    /// The σ scale fitted on the validation split.
    pub scale: f64,
    /// The calibration measured when it was fitted.
    pub calibration: Calibration,
}

/// Coverage of the 1σ and 2σ balls.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Coverage {
    /// Share of waypoints inside 1σ.
    pub one_sigma: f64,
    /// Share inside 2σ.
    pub two_sigma: f64,
    /// Median σ [m].
    pub median_sigma_m: f64,
    /// Waypoints counted.
    pub waypoints: usize,
}

/// The calibration of an ensemble.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Calibration {
    /// Dataset.
    pub data: PathBuf,
    /// Raw coverage on the validation split (scale 1).
    pub validation_raw: Coverage,
    /// Validation coverage with the fitted scale.
    pub validation: Coverage,
    /// Test coverage with the fitted scale.
    pub test: Coverage,
    /// The Gaussian's [1σ, 2σ] masses.
    pub nominal: [f64; 2],
}

/// A loaded ensemble.
pub struct Ensemble {
    members: Vec<Run>,
    dirs: Vec<PathBuf>,
    /// σ scale.
    pub scale: f64,
}

impl Ensemble {
    /// Load member runs (at least two, all of one model).
    pub fn load(dirs: &[PathBuf], scale: f64) -> Result<Self, AppError> {
        if dirs.len() < 2 {
            return Err(AppError::Config(
                "an ensemble needs at least two member runs".into(),
            ));
        }
        let members = dirs
            .iter()
            .map(|d| Run::load(d))
            .collect::<Result<Vec<_>, _>>()?;
        let name = members[0].name();
        if let Some((d, m)) = dirs.iter().zip(&members).find(|(_, m)| m.name() != name) {
            return Err(AppError::Config(format!(
                "{}: a {} run in an ensemble of {name} runs",
                d.display(),
                m.name()
            )));
        }
        if !(scale.is_finite() && scale > 0.0) {
            return Err(AppError::Config(format!(
                "ensemble scale {scale}: must be positive"
            )));
        }
        Ok(Self {
            members,
            dirs: dirs.to_vec(),
            scale,
        })
    }

    /// Load `ensemble.json`.
    pub fn from_file(path: &Path) -> Result<Self, AppError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| AppError::Config(format!("{}: {e}", path.display())))?;
        let f: EnsembleFile = serde_json::from_str(&text)
            .map_err(|e| AppError::Config(format!("{}: {e}", path.display())))?;
        Self::load(&f.members, f.scale)
    }

    /// The members' model name.
    pub fn name(&self) -> String {
        self.members[0].name().to_string()
    }

    /// Long label.
    pub fn label(&self) -> String {
        format!(
            "ensemble of {} {} runs (σ scale {:.3})",
            self.members.len(),
            self.name(),
            self.scale
        )
    }

    /// Mean flight and σ for every toss of `data`.
    pub fn predict(&self, data: &TossData) -> Result<Vec<Predicted>, AppError> {
        let per_member = self
            .members
            .iter()
            .map(|m| m.predict(data))
            .collect::<Result<Vec<_>, _>>()?;
        let k = per_member.len() as f64;
        Ok((0..data.len())
            .map(|i| {
                let n = per_member[0][i].len();
                let mean: Vec<(Vector3<f64>, Vector3<f64>)> = (0..n)
                    .map(|j| {
                        let p = per_member.iter().map(|m| m[i][j].0).sum::<Vector3<f64>>() / k;
                        // Rotation vectors averaged: the members agree to a fraction of a
                        // radian, where this is close to the rotation mean.
                        let o = per_member.iter().map(|m| m[i][j].1).sum::<Vector3<f64>>() / k;
                        (p, o)
                    })
                    .collect();
                let sigma = (0..n)
                    .map(|j| {
                        let v = per_member
                            .iter()
                            .map(|m| (m[i][j].0 - mean[j].0).norm_squared())
                            .sum::<f64>()
                            / k;
                        self.scale * (v / 3.0).sqrt()
                    })
                    .collect();
                let mut p = Predicted::new(&data.traj_t_s, &mean);
                p.sigma_m = Some(sigma);
                p
            })
            .collect())
    }
}

/// Per waypoint of a split: the ensemble mean's error and its σ [m] (valid waypoints only).
struct Residuals(Vec<(f64, f64)>);

impl Residuals {
    fn of(e: &Ensemble, data: &TossData) -> Result<Self, AppError> {
        let pred = e.predict(data)?;
        let mut out = Vec::new();
        for (i, p) in pred.iter().enumerate() {
            let (truth, valid) = baseline::truth(data, i);
            let s = p.sigma_m.as_ref().expect("ensembles have σ");
            for j in 0..truth.len() {
                if valid[j] {
                    out.push(((p.com_world[j] - truth[j].0).norm(), s[j]));
                }
            }
        }
        Ok(Self(out))
    }

    /// Coverage with the σ scaled by `scale`.
    fn coverage(&self, scale: f64) -> Coverage {
        let n = self.0.len().max(1) as f64;
        let inside = |k: f64| self.0.iter().filter(|(e, s)| *e <= k * scale * s).count() as f64 / n;
        let mut sig: Vec<f64> = self.0.iter().map(|(_, s)| s * scale).collect();
        sig.sort_by(f64::total_cmp);
        Coverage {
            one_sigma: inside(1.0),
            two_sigma: inside(2.0),
            median_sigma_m: sig.get(sig.len() / 2).copied().unwrap_or(f64::NAN),
            waypoints: self.0.len(),
        }
    }
}

/// Fit the σ scale of the ensemble of `members` on the validation split of `data` and measure
/// its coverage on the test split.
pub fn calibrate(members: &[PathBuf], data: &Path) -> Result<EnsembleFile, AppError> {
    use tossnet_data::loader::Subset;
    let val = TossData::load(data, Subset::Val(None))?;
    let test = TossData::load(data, Subset::Test)?;
    let mut e = Ensemble::load(members, 1.0)?;
    // Each split is predicted once; the scale only multiplies the σ.
    let (val, test) = (Residuals::of(&e, &val)?, Residuals::of(&e, &test)?);
    let raw = val.coverage(1.0);
    // The 2σ coverage grows with the scale: bisection in log scale.
    let (mut lo, mut hi) = (1e-2_f64.ln(), 1e3_f64.ln());
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if val.coverage(mid.exp()).two_sigma < NOMINAL_2SIGMA {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    e.scale = (0.5 * (lo + hi)).exp();
    let calibration = Calibration {
        data: data.to_path_buf(),
        validation_raw: raw,
        validation: val.coverage(e.scale),
        test: test.coverage(e.scale),
        nominal: [NOMINAL_1SIGMA, NOMINAL_2SIGMA],
    };
    Ok(EnsembleFile {
        members: e.dirs.clone(),
        scale: e.scale,
        calibration,
    })
}
