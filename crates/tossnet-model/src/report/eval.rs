//! Scoring one predictor toss by toss on a split: a trained run or a physics baseline, with the
//! summary, the per-toss errors as JSON and CSV.

use super::metric_table;
use crate::metrics::{summarize, ErrorSummary, TossErrors};
use crate::predict::run::Run;
use crate::ModelError;
use std::path::{Path, PathBuf};
use tossnet_data::loader::{Subset, TossData};

tossnet_sim::named! {
    /// A physics baseline: what every learned model must beat.
    pub enum PhysicsBaseline as "baseline" {
        /// The end-effector state extrapolated to release, flying ballistically.
        Ballistic = "ballistic",
        /// Newton–Euler flight from the nominal grasp with the true mass properties (Sec. IV-B).
        Analytical = "analytical",
        /// Analytical, the object carried through the gripper's opening latency first.
        AnalyticalLatency = "analytical-latency",
        /// Analytical-latency from the release state the robot senses (its stream's TCP pose
        /// and twist, as every sensed predictor), not the recorded one.
        AnalyticalSensed = "analytical-sensed",
        /// The flight of the object identified from the F/T window, from the sensed release
        /// state.
        Identified = "identified",
        /// Identified, carried through the gripper's opening latency first.
        IdentifiedLatency = "identified-latency",
    }
}

/// What is scored.
#[derive(Clone, Debug)]
pub enum Predictor {
    /// A trained run directory (any model).
    Run(PathBuf),
    /// A physics baseline.
    Baseline(PhysicsBaseline),
}

/// One predictor's errors on a split.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    /// The dataset directory.
    pub dataset: PathBuf,
    /// The split's name.
    pub split: String,
    /// Who predicted, e.g. "tossnet (runs/O_s-tossnet)" or "ballistic baseline".
    pub predictor: String,
    /// Mean and standard deviation over the tosses.
    pub summary: ErrorSummary,
    /// Global toss indices, in the rows' order (ascending).
    pub tosses: Vec<usize>,
    /// Errors per toss.
    pub per_toss: Vec<TossErrors>,
    /// Tosses the identification could not identify, scored as the ballistic guess
    /// (Identified-Analytical baselines only).
    pub unidentified: usize,
}

/// Score `predictor` on `subset` (named `split`) of the dataset in `data`.
pub fn evaluate(
    data: &Path,
    split: &str,
    subset: Subset,
    predictor: &Predictor,
) -> Result<Evaluation, ModelError> {
    use crate::baseline as b;
    let (per_toss, name, unidentified) = match predictor {
        Predictor::Run(r) => {
            let run = Run::load(r)?;
            let name = format!("{} ({})", run.name(), r.display());
            (run.evaluate(data, subset)?, name, 0)
        }
        Predictor::Baseline(kind) => {
            let d = TossData::load(data, subset)?;
            let (errors, fell_back) = match kind {
                PhysicsBaseline::Ballistic => (b::evaluate_ballistic(&d), 0),
                PhysicsBaseline::Analytical => (b::evaluate_analytical(&d), 0),
                PhysicsBaseline::AnalyticalLatency => (b::evaluate_analytical_carried(&d), 0),
                PhysicsBaseline::AnalyticalSensed => (b::evaluate_analytical_sensed(&d), 0),
                PhysicsBaseline::Identified => b::evaluate_identified(&d, false),
                PhysicsBaseline::IdentifiedLatency => b::evaluate_identified(&d, true),
            };
            (errors, format!("{} baseline", kind.name()), fell_back)
        }
    };
    // Rows are the split's tosses in ascending global index (the loader's order).
    let m = tossnet_data::Manifest::load(data)?;
    let mut tosses = subset.indices(m.n_tosses, m.seed);
    tosses.sort_unstable();
    Ok(Evaluation {
        dataset: data.to_path_buf(),
        split: split.to_string(),
        predictor: name,
        summary: summarize(&per_toss),
        tosses,
        per_toss,
        unidentified,
    })
}

impl Evaluation {
    /// A heading line and the metric table.
    pub fn markdown(&self) -> String {
        format!(
            "{} split of {} ({} tosses), {}\n{}",
            self.split,
            self.dataset.display(),
            self.summary.n,
            self.predictor,
            metric_table(&self.summary.mean, &self.summary.std)
        )
    }

    /// The per-toss errors as CSV, one row per toss with its global index.
    pub fn csv(&self) -> String {
        let mut text = String::from(
            "toss,ade_pos_m,fde_pos_m,ade_rotvec_rad,fde_rotvec_rad,ade_geodesic_rad,fde_geodesic_rad\n",
        );
        for (i, e) in self.tosses.iter().zip(&self.per_toss) {
            text += &format!(
                "{i},{},{},{},{},{},{}\n",
                e.ade_pos_m,
                e.fde_pos_m,
                e.ade_rotvec_rad,
                e.fde_rotvec_rad,
                e.ade_geodesic_rad,
                e.fde_geodesic_rad
            );
        }
        text
    }
}
