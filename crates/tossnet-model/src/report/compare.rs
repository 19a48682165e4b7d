//! Paired comparison of two predictors scored on the same tosses (`tossnet compare`).
//!
//! Two `tossnet eval --json` files of one split hold, toss by toss, the errors of two
//! predictors on the same flights. Their means differ by `d̄ = mean_i (a_i − b_i)`; whether
//! that says one predictor is better or only that these tosses happened to favour it is the
//! spread of the per-toss differences: the paired standard error `s_d / √n` (s_d the sample
//! standard deviation of `a_i − b_i`) and a 95 % interval of `d̄` from a paired bootstrap
//! (resampling tosses with replacement, both predictors' errors together; the 2.5 and 97.5 %
//! quantiles of the resampled means). Pairing matters: a toss hard for one predictor is
//! usually hard for the other, so the difference's spread is far below either error's, and
//! comparing the two means with their own standard deviations would call almost nothing
//! distinguishable. The errors are heavy-tailed (one tumbling toss can weigh as much as a
//! hundred others), which is why the interval is bootstrapped rather than ±1.96 SE.
//!
//! The verdict is "A lower" or "B lower" where the interval excludes 0, else "not
//! distinguishable" at this split's size. Per object (the dataset's object of each toss) the
//! same statistics show where a difference comes from.

use super::eval::Evaluation;
use crate::metrics::TossErrors;
use crate::ModelError;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use tossnet_data::loader::{Subset, TossData};

/// One error of a toss: its table name, unit, and value.
pub type Metric = (&'static str, &'static str, fn(&TossErrors) -> f64);

/// The errors compared.
pub const METRICS: [Metric; 6] = [
    ("position ADE", "m", |e| e.ade_pos_m),
    ("position FDE", "m", |e| e.fde_pos_m),
    ("orientation ADE (rotation vector)", "rad", |e| {
        e.ade_rotvec_rad
    }),
    ("orientation FDE (rotation vector)", "rad", |e| {
        e.fde_rotvec_rad
    }),
    ("orientation ADE (geodesic)", "rad", |e| e.ade_geodesic_rad),
    ("orientation FDE (geodesic)", "rad", |e| e.fde_geodesic_rad),
];

/// One paired comparison of per-toss errors `a` and `b`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Paired {
    /// Tosses paired.
    pub n: usize,
    /// Mean of `a`.
    pub mean_a: f64,
    /// Mean of `b`.
    pub mean_b: f64,
    /// Mean of `a − b`.
    pub diff: f64,
    /// Paired standard error of `diff`: the sample standard deviation of `a − b` over √n (0
    /// for a single toss).
    pub se: f64,
    /// 95 % paired-bootstrap interval of `diff` (the 2.5 % and 97.5 % quantiles).
    pub ci95: [f64; 2],
    /// Fraction of the tosses on which `a` is strictly below `b`.
    pub a_lower_on: f64,
}

impl Paired {
    /// "A lower", "B lower", or "not distinguishable" (the interval holds 0).
    pub fn verdict(&self) -> &'static str {
        if self.ci95[1] < 0.0 {
            "A lower"
        } else if self.ci95[0] > 0.0 {
            "B lower"
        } else {
            "not distinguishable"
        }
    }
}

/// The paired statistics of `a` against `b` (same length, at least one toss), the bootstrap
/// from `resamples` resamplings drawn with `seed` (same seed, same interval).
pub fn paired(a: &[f64], b: &[f64], resamples: usize, seed: u64) -> Paired {
    assert_eq!(a.len(), b.len(), "paired samples of one length");
    let n = a.len();
    assert!(n > 0, "at least one toss");
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let diff = mean(&d);
    let se = if n > 1 {
        (d.iter().map(|x| (x - diff).powi(2)).sum::<f64>() / (n - 1) as f64 / n as f64).sqrt()
    } else {
        0.0
    };
    let mut rng = tossnet_sim::rng::Rng::new(seed);
    let mut means: Vec<f64> = (0..resamples.max(1))
        .map(|_| (0..n).map(|_| d[rng.below(n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let q = |p: f64| means[((means.len() - 1) as f64 * p).round() as usize];
    Paired {
        n,
        mean_a: mean(a),
        mean_b: mean(b),
        diff,
        se,
        ci95: [q(0.025), q(0.975)],
        a_lower_on: a.iter().zip(b).filter(|(x, y)| x < y).count() as f64 / n as f64,
    }
}

/// Per object: its name, and the position and orientation ADE compared.
#[derive(Clone, Debug, Serialize)]
pub struct ObjectComparison {
    /// The object.
    pub object: String,
    /// Position ADE.
    pub position: Paired,
    /// Orientation ADE (rotation vector).
    pub orientation: Paired,
}

/// Two evaluations compared toss by toss.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    /// Predictor A.
    pub a: String,
    /// Predictor B.
    pub b: String,
    /// The dataset of A's file.
    pub dataset: std::path::PathBuf,
    /// The split.
    pub split: String,
    /// Per metric of [`METRICS`]: its name and the comparison.
    pub metrics: Vec<(String, Paired)>,
    /// Per object, where asked for.
    pub per_object: Vec<ObjectComparison>,
}

/// Read a `tossnet eval --json` file and check it: one row of finite, non-negative errors per
/// toss.
pub fn read_evaluation(path: &Path) -> Result<Evaluation, ModelError> {
    let bytes = std::fs::read(path).map_err(ModelError::io(path))?;
    let e: Evaluation = serde_json::from_slice(&bytes).map_err(|err| {
        ModelError::file(
            path,
            format!("not a `tossnet eval --json` file (of one run, not folds): {err}"),
        )
    })?;
    if e.per_toss.len() != e.tosses.len() {
        return Err(ModelError::file(
            path,
            format!(
                "'per_toss' has {} rows, 'tosses' {}",
                e.per_toss.len(),
                e.tosses.len()
            ),
        ));
    }
    if e.tosses.is_empty() {
        return Err(ModelError::file(path, "'tosses' is empty"));
    }
    for (row, t) in e.per_toss.iter().enumerate() {
        for (name, _, f) in METRICS {
            let v = f(t);
            if !v.is_finite() || v < 0.0 {
                return Err(ModelError::file(
                    path,
                    format!("'per_toss' row {row} has {name} = {v} (finite and ≥ 0 expected)"),
                ));
            }
        }
    }
    Ok(e)
}

/// The object of every toss of `e`, from its dataset (whose split must hold exactly `e`'s
/// tosses).
fn toss_objects(e: &Evaluation, file: &Path) -> Result<Vec<String>, ModelError> {
    let subset = Subset::named(&e.split).ok_or_else(|| {
        ModelError::file(
            file,
            format!(
                "'split' is '{}': per object needs test, val, train or all",
                e.split
            ),
        )
    })?;
    let data = TossData::load(&e.dataset, subset)?;
    if data.indices != e.tosses {
        return Err(ModelError::file(
            file,
            format!(
                "'tosses' are not the {} split of {} as it is now",
                e.split,
                e.dataset.display()
            ),
        ));
    }
    let names = data.manifest.object_names();
    Ok((0..data.len())
        .map(|i| names[data.object_id().row(i)[0] as usize].clone())
        .collect())
}

/// Compare evaluation `a` (read from `file_a`) with `b` (from `file_b`), paired toss by toss;
/// per object too where `by_object` (which loads the dataset). Errors if the two files did not
/// score the same tosses.
pub fn compare(
    (a, file_a): (&Evaluation, &Path),
    (b, file_b): (&Evaluation, &Path),
    by_object: bool,
    resamples: usize,
    seed: u64,
) -> Result<Comparison, ModelError> {
    if a.split != b.split {
        return Err(ModelError::file(
            file_b,
            format!(
                "scores the {} split, {} the {}",
                b.split,
                file_a.display(),
                a.split
            ),
        ));
    }
    if a.tosses != b.tosses {
        let row = a
            .tosses
            .iter()
            .zip(&b.tosses)
            .position(|(x, y)| x != y)
            .unwrap_or(a.tosses.len().min(b.tosses.len()));
        return Err(ModelError::file(
            file_b,
            format!(
                "'tosses' differ from {}'s ({} against {} tosses, first at row {row})",
                file_a.display(),
                b.tosses.len(),
                a.tosses.len()
            ),
        ));
    }
    let column = |e: &Evaluation, f: fn(&TossErrors) -> f64, rows: &[usize]| -> Vec<f64> {
        rows.iter().map(|&i| f(&e.per_toss[i])).collect()
    };
    let all: Vec<usize> = (0..a.tosses.len()).collect();
    let metrics = METRICS
        .iter()
        .map(|(name, unit, f)| {
            let p = paired(&column(a, *f, &all), &column(b, *f, &all), resamples, seed);
            (format!("{name} [{unit}]"), p)
        })
        .collect();
    let mut per_object = Vec::new();
    if by_object {
        let objects = toss_objects(a, file_a)?;
        let mut names: Vec<&String> = objects.iter().collect();
        names.sort();
        names.dedup();
        for name in names {
            let rows: Vec<usize> = all
                .iter()
                .copied()
                .filter(|&i| &objects[i] == name)
                .collect();
            let pair = |f: fn(&TossErrors) -> f64| {
                paired(&column(a, f, &rows), &column(b, f, &rows), resamples, seed)
            };
            per_object.push(ObjectComparison {
                object: name.clone(),
                position: pair(METRICS[0].2),
                orientation: pair(METRICS[2].2),
            });
        }
    }
    Ok(Comparison {
        a: a.predictor.clone(),
        b: b.predictor.clone(),
        dataset: a.dataset.clone(),
        split: a.split.clone(),
        metrics,
        per_object,
    })
}

impl Comparison {
    /// The comparison as Markdown tables.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let n = self.metrics.first().map_or(0, |m| m.1.n);
        let _ = writeln!(
            s,
            "A: {}; B: {}; {} split of {}, {n} tosses paired\n",
            self.a,
            self.b,
            self.split,
            self.dataset.display()
        );
        let _ = writeln!(
            s,
            "| metric | A | B | A − B [95 % paired bootstrap] | SE | A lower on | verdict |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        for (name, p) in &self.metrics {
            let _ = writeln!(
                s,
                "| {name} | {:.4e} | {:.4e} | {:+.3e} [{:+.3e}, {:+.3e}] | {:.2e} | {:.1} % | {} |",
                p.mean_a,
                p.mean_b,
                p.diff,
                p.ci95[0],
                p.ci95[1],
                p.se,
                100.0 * p.a_lower_on,
                p.verdict()
            );
        }
        if !self.per_object.is_empty() {
            let _ = writeln!(
                s,
                "\n| object | tosses | position ADE A − B [95 %] | verdict | orientation ADE A − B [95 %] | verdict |"
            );
            let _ = writeln!(s, "|---|---|---|---|---|---|");
            for o in &self.per_object {
                let (p, r) = (&o.position, &o.orientation);
                let _ = writeln!(
                    s,
                    "| {} | {} | {:+.2e} [{:+.2e}, {:+.2e}] | {} | {:+.2e} [{:+.2e}, {:+.2e}] | {} |",
                    o.object,
                    p.n,
                    p.diff,
                    p.ci95[0],
                    p.ci95[1],
                    p.verdict(),
                    r.diff,
                    r.ci95[0],
                    r.ci95[1],
                    r.verdict()
                );
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paired_statistics_of_a_known_case() {
        // d = a − b = [1, 0, 2, −1]: mean 0.5, sample variance 5/3, SE √(5/3)/2.
        let p = paired(&[1.0, 2.0, 3.0, 4.0], &[0.0, 2.0, 1.0, 5.0], 2000, 1);
        assert_eq!(p.n, 4);
        assert!((p.mean_a - 2.5).abs() < 1e-12 && (p.mean_b - 2.0).abs() < 1e-12);
        assert!((p.diff - 0.5).abs() < 1e-12);
        assert!(
            (p.se - (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12,
            "{}",
            p.se
        );
        assert!((p.a_lower_on - 0.25).abs() < 1e-12);
        // A resampled mean of four values lies between their extremes.
        assert!(p.ci95[0] >= -1.0 && p.ci95[1] <= 2.0 && p.ci95[0] < p.ci95[1]);
        assert_eq!(p.verdict(), "not distinguishable");
    }

    #[test]
    fn a_constant_difference_is_a_point_interval() {
        let a: Vec<f64> = (0..50).map(|i| 0.01 * i as f64).collect();
        let b: Vec<f64> = a.iter().map(|x| x + 0.003).collect();
        let p = paired(&a, &b, 500, 7);
        assert!((p.diff + 0.003).abs() < 1e-12 && p.se < 1e-12);
        assert!((p.ci95[0] + 0.003).abs() < 1e-12 && (p.ci95[1] + 0.003).abs() < 1e-12);
        assert_eq!(p.a_lower_on, 1.0);
        assert_eq!(p.verdict(), "A lower");
    }

    #[test]
    fn the_bootstrap_interval_is_the_normal_one_on_gaussian_differences() {
        // d ~ N(0.1, 1), n = 4000: the mean's 95 % interval is d̄ ± 1.96 SE.
        let mut rng = tossnet_sim::rng::Rng::new(3);
        let b: Vec<f64> = (0..4000).map(|_| 5.0 + rng.gauss(1.0)).collect();
        let a: Vec<f64> = b.iter().map(|x| x + 0.1 + rng.gauss(1.0)).collect();
        let p = paired(&a, &b, 4000, 11);
        assert!((p.se - 1.0 / 4000f64.sqrt()).abs() < 0.05 / 4000f64.sqrt() * 10.0);
        let (lo, hi) = (p.diff - 1.96 * p.se, p.diff + 1.96 * p.se);
        let width = hi - lo;
        assert!(
            (p.ci95[0] - lo).abs() < 0.1 * width && (p.ci95[1] - hi).abs() < 0.1 * width,
            "bootstrap {:?} against normal [{lo}, {hi}]",
            p.ci95
        );
        assert_eq!(p.verdict(), "B lower");
        // Same seed, same interval; another seed, nearly the same.
        assert_eq!(paired(&a, &b, 4000, 11).ci95, p.ci95);
        let q = paired(&a, &b, 4000, 12);
        assert!((q.ci95[0] - p.ci95[0]).abs() < 0.1 * width);
    }

    fn evaluation(tosses: Vec<usize>, errors: &[f64]) -> Evaluation {
        let per_toss: Vec<TossErrors> = errors
            .iter()
            .map(|&e| TossErrors {
                ade_pos_m: e,
                fde_pos_m: 2.0 * e,
                ade_rotvec_rad: 10.0 * e,
                fde_rotvec_rad: 20.0 * e,
                ade_geodesic_rad: 5.0 * e,
                fde_geodesic_rad: 10.0 * e,
            })
            .collect();
        Evaluation {
            dataset: "data/O_s".into(),
            split: "test".into(),
            predictor: "p".into(),
            summary: crate::metrics::summarize(&per_toss),
            tosses,
            per_toss,
            unidentified: 0,
        }
    }

    #[test]
    fn evaluations_of_other_tosses_are_refused_with_the_file() {
        let (fa, fb) = (Path::new("a.json"), Path::new("b.json"));
        let a = evaluation(vec![1, 5, 9], &[0.1, 0.2, 0.3]);
        let b = evaluation(vec![1, 6, 9], &[0.1, 0.2, 0.3]);
        let err = compare((&a, fa), (&b, fb), false, 10, 0)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("b.json: 'tosses' differ from a.json's") && err.contains("row 1"),
            "{err}"
        );
        let mut c = evaluation(vec![1, 5, 9], &[0.1, 0.2, 0.3]);
        c.split = "val".into();
        let err = compare((&a, fa), (&c, fb), false, 10, 0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("scores the val split"), "{err}");
        // The same tosses compare: every metric, A − B of each.
        let d = evaluation(vec![1, 5, 9], &[0.2, 0.2, 0.5]);
        let r = compare((&a, fa), (&d, fb), false, 10, 0).unwrap();
        assert_eq!(r.metrics.len(), METRICS.len());
        // a − d = [−0.1, 0, −0.2] in position ADE, ten times that in orientation ADE.
        assert!((r.metrics[0].1.diff + 0.1).abs() < 1e-12);
        assert!((r.metrics[2].1.diff + 1.0).abs() < 1e-12);
        assert!(r.markdown().contains("| position ADE [m] |"));
    }

    #[test]
    fn a_malformed_evaluation_file_names_itself_and_the_field() {
        let dir = std::env::temp_dir().join(format!("tossnet-compare-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = evaluation(vec![1, 2], &[0.1, 0.2]);
        let mut v = serde_json::to_value(&good).unwrap();
        v["per_toss"][1]["ade_pos_m"] = serde_json::json!(-1.0);
        let bad = dir.join("bad.json");
        std::fs::write(&bad, serde_json::to_vec(&v).unwrap()).unwrap();
        let err = read_evaluation(&bad).unwrap_err().to_string();
        assert!(
            err.contains("bad.json") && err.contains("row 1 has position ADE"),
            "{err}"
        );
        let cut = dir.join("cut.json");
        std::fs::write(&cut, b"{\"dataset\": \"x\", \"split\"").unwrap();
        let err = read_evaluation(&cut).unwrap_err().to_string();
        assert!(err.starts_with(&format!("{}:", cut.display())), "{err}");
        let ok = dir.join("ok.json");
        std::fs::write(&ok, serde_json::to_vec(&good).unwrap()).unwrap();
        assert_eq!(read_evaluation(&ok).unwrap().tosses, vec![1, 2]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
