//! Scoring runs and the paper's tables: [`score`] a run (single or cross-validated) on a
//! split, [`evaluate`] a run or a physics baseline toss by toss ([`eval`]), and [`tables`], the
//! paper's Tables I–IX regenerated on our data from trained run directories.
//!
//! Naming convention under `--runs DIR` (what `experiments/ablations.sh` and
//! `experiments/baselines.sh` write): `{M_s,G_s,O_s}-{mlp,e-mlp,e-gpr,conv-s2s,atten-s2s,
//! tossnet,analy-tossnet,phys-tossnet}` for the baselines of Tables I–IV (Analytical needs no
//! run), and `{M_s,G_s,O_s}-{tossnet,syn-tossnet,r-tossnet,ft-tossnet,phys-tossnet}` (ADE:
//! Tables V and VI, FDE: VII
//! and VIII; the paper's real-world columns become the unseen objects, scored with the O_s
//! runs) and `O_s-tossnet-w0.1`, `O_s-tossnet-w0.5` beside the 1.0 s default `O_s-tossnet`
//! (Table IX). A run is either one directory or `fold-k`
//! subdirectories from `train --folds K` (cells are then mean (std) across folds).

pub mod compare;
pub mod eval;

pub use eval::{evaluate, Evaluation, Predictor};

use crate::baseline::run::BaselineKind;
use crate::metrics::{summarize, ErrorSummary, TossErrors};
use crate::nn::model::Variant;
use crate::predict::run::Run;
use crate::train::{ModelKind, RunDir};
use crate::ModelError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::Preset;

type Result<T> = std::result::Result<T, ModelError>;

/// `RUN/fold-k` directories holding a trained run, in fold order.
pub fn fold_dirs(run: &Path) -> Vec<PathBuf> {
    RunDir::new(run)
        .folds()
        .into_iter()
        .map(|f| f.dir().to_path_buf())
        .collect()
}

/// A score: mean (std) over test tosses for one run, or over fold means for K folds.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Score {
    /// Folds averaged (1: a single run, std over tosses).
    pub folds: usize,
    /// Tosses scored per fold.
    pub tosses: usize,
    /// Mean.
    pub mean: TossErrors,
    /// Standard deviation.
    pub std: TossErrors,
    /// Whether training ended (every fold's): otherwise the scores are of the best epoch so far.
    pub finished: bool,
}

/// Whether the training in `dir` ended; a run without `state.json` (the Analytical baseline,
/// which trains nothing) counts as ended.
fn training_finished(dir: &Path) -> bool {
    let state = RunDir::new(dir).state();
    !state.exists()
        || crate::train::checkpoint::read_json::<crate::train::TrainState>(&state)
            .is_ok_and(|s| s.finished)
}

/// Score `run` (single or folds) on `subset` of `data`.
pub fn score(run: &Path, data: &Path, subset: Subset) -> Result<Score> {
    let folds = fold_dirs(run);
    if folds.is_empty() {
        let s = summarize(&Run::load(run)?.evaluate(data, subset)?);
        return Ok(Score {
            folds: 1,
            tosses: s.n,
            mean: s.mean,
            std: s.std,
            finished: training_finished(run),
        });
    }
    let per = fold_summaries(&folds, data, subset)?;
    let across = summarize(&per.iter().map(|s| s.mean).collect::<Vec<_>>());
    Ok(Score {
        folds: per.len(),
        tosses: per[0].n,
        mean: across.mean,
        std: across.std,
        finished: folds.iter().all(|f| training_finished(f)),
    })
}

/// Each fold's summary on `subset` of `data`.
fn fold_summaries(folds: &[PathBuf], data: &Path, subset: Subset) -> Result<Vec<ErrorSummary>> {
    folds
        .iter()
        .map(|f| Ok(summarize(&Run::load(f)?.evaluate(data, subset)?)))
        .collect()
}

/// A cross-validated run's scores on a split: each fold's, then mean (std) across folds.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FoldScores {
    /// The folds' run directories.
    pub folds: Vec<PathBuf>,
    /// Each fold's summary over the split's tosses.
    pub per_fold: Vec<ErrorSummary>,
    /// Mean (std) of the fold means.
    pub across_folds: ErrorSummary,
}

impl FoldScores {
    /// Score every fold of `run` on `subset` of `data`.
    pub fn of(run: &Path, data: &Path, subset: Subset) -> Result<Self> {
        let folds = fold_dirs(run);
        if folds.is_empty() {
            return Err(ModelError::Run(format!(
                "{}: holds no fold-k runs",
                run.display()
            )));
        }
        let per_fold = fold_summaries(&folds, data, subset)?;
        let across_folds = summarize(&per_fold.iter().map(|s| s.mean).collect::<Vec<_>>());
        Ok(Self {
            folds,
            per_fold,
            across_folds,
        })
    }

    /// One line per fold, then the metric table of the mean (std) across folds.
    pub fn markdown(&self) -> String {
        let mut md = String::new();
        for (f, s) in self.folds.iter().zip(&self.per_fold) {
            let _ = writeln!(
                md,
                "{}: position ADE {:.3e} m, FDE {:.3e} m; rotation-vector ADE {:.3e} rad, FDE {:.3e} rad",
                f.display(),
                s.mean.ade_pos_m,
                s.mean.fde_pos_m,
                s.mean.ade_rotvec_rad,
                s.mean.fde_rotvec_rad
            );
        }
        let _ = writeln!(
            md,
            "{} tosses per fold, {} folds: mean (std) across folds",
            self.per_fold[0].n,
            self.per_fold.len()
        );
        md + &metric_table(&self.across_folds.mean, &self.across_folds.std)
    }
}

/// The three-row metric table of `eval`.
pub fn metric_table(m: &TossErrors, s: &TossErrors) -> String {
    format!(
        "| metric | ADE | FDE |\n|---|---|---|\n\
         | position [m] | {:.3e} ({:.3e}) | {:.3e} ({:.3e}) |\n\
         | orientation, rotation-vector L2 [rad] | {:.3e} ({:.3e}) | {:.3e} ({:.3e}) |\n\
         | orientation, geodesic [rad] | {:.3e} ({:.3e}) | {:.3e} ({:.3e}) |\n",
        m.ade_pos_m,
        s.ade_pos_m,
        m.fde_pos_m,
        s.fde_pos_m,
        m.ade_rotvec_rad,
        s.ade_rotvec_rad,
        m.fde_rotvec_rad,
        s.fde_rotvec_rad,
        m.ade_geodesic_rad,
        s.ade_geodesic_rad,
        m.fde_geodesic_rad,
        s.fde_geodesic_rad
    )
}

/// The run directory of `model` trained on `set` under `runs`, by the naming convention of
/// the module docs: `{set}-{model}`, e.g. `O_s-tossnet`.
pub fn run_dir(runs: &Path, set: Preset, model: ModelKind) -> PathBuf {
    runs.join(format!("{}-{}", set.name(), model.name()))
}

/// A run's validation loss per epoch: (epoch, mean, std) across its folds (std 0 for a single
/// run), over the epochs every fold reached.
pub fn learning_curve(run: &Path) -> Result<Vec<(f64, f64, f64)>> {
    let mut dirs = RunDir::new(run).folds();
    if dirs.is_empty() {
        dirs.push(RunDir::new(run));
    }
    let h: Vec<Vec<(f64, f64)>> = dirs
        .iter()
        .map(|d| {
            let s: crate::train::TrainState = crate::train::checkpoint::read_json(&d.state())?;
            Ok(s.log.iter().map(|l| (l.epoch as f64, l.val_loss)).collect())
        })
        .collect::<Result<_>>()?;
    let n = h.iter().map(Vec::len).min().unwrap_or(0);
    Ok((0..n)
        .map(|k| {
            let v: Vec<f64> = h.iter().map(|s| s[k].1).collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
            (h[0][k].0, m, sd)
        })
        .collect())
}

/// The ablations of Tables V–VIII, as (model, row label); runs are `{set}-{model name}`.
pub const VARIANTS: [(ModelKind, &str); 5] = [
    (ModelKind::Net(Variant::RTossNet), "r-TossNet"),
    (ModelKind::Net(Variant::FtTossNet), "ft-TossNet"),
    (ModelKind::Net(Variant::TossNet), "TossNet"),
    (ModelKind::Net(Variant::SynTossNet), "syn-TossNet"),
    (ModelKind::Net(Variant::PhysTossNet), PHYS_LABEL),
];

/// phys-TossNet's row label.
const PHYS_LABEL: &str = "phys-TossNet (ours: identification + exact flight)";

/// Columns of the paper's tables: (column title, training set, evaluated set, subset).
const COLUMNS: [(&str, Preset, Preset, Subset); 4] = [
    ("M_s", Preset::Ms, Preset::Ms, Subset::Test),
    ("G_s", Preset::Gs, Preset::Gs, Subset::Test),
    ("O_s", Preset::Os, Preset::Os, Subset::Test),
    ("unseen objects", Preset::Os, Preset::Unseen, Subset::All),
];

fn cell(m: f64, s: f64) -> String {
    format!("{m:.2e} ({s:.1e})")
}

/// The physics baselines on one dataset split, in the order of [`PHYSICS_ROWS`].
fn physics(data: &Path, subset: Subset) -> Result<Vec<Score>> {
    let d = TossData::load(data, subset)?;
    let score = |e: Vec<TossErrors>| {
        let s = summarize(&e);
        Score {
            folds: 1,
            tosses: s.n,
            mean: s.mean,
            std: s.std,
            finished: true,
        }
    };
    use crate::baseline as b;
    Ok(vec![
        score(b::evaluate_ballistic(&d)),
        score(b::evaluate_analytical(&d)),
        score(b::evaluate_analytical_carried(&d)),
        score(b::evaluate_analytical_sensed(&d)),
        score(b::evaluate_identified(&d, false).0),
        score(b::evaluate_identified(&d, true).0),
    ])
}

/// Row labels of the physics baselines.
const PHYSICS_ROWS: [&str; 6] = [
    "ballistic",
    "Analytical (Sec. IV-B, nominal grasp)",
    "Analytical, carried through the gripper's latency",
    "Analytical, carried, from the sensed release state",
    "Identified-Analytical (sensed object and release state)",
    "Identified-Analytical, carried through the latency",
];

fn has_run(run: &Path) -> bool {
    RunDir::new(run).exists()
}

/// Picks (position mean, std, orientation mean, std) out of a score.
type Pick = fn(&Score) -> [f64; 4];

/// One paper-layout table: rows `rows`, two cells (position, orientation) per column.
fn table(title: &str, cols: &[&str], rows: &[(String, Vec<Option<Score>>)], pick: Pick) -> String {
    let mut md = format!("\n## {title}\n\n| |");
    for c in cols {
        let _ = write!(md, " {c} position [m] | {c} orientation [rad] |");
    }
    md += "\n|---|";
    md += &"---|---|".repeat(cols.len());
    md += "\n";
    let mut unfinished = false;
    for (name, scores) in rows {
        let _ = write!(md, "| {name} |");
        for sc in scores {
            match sc {
                Some(s) => {
                    let v = pick(s);
                    // A run still training (or cut off) must not pass for a result.
                    let mark = if s.finished { "" } else { " *" };
                    unfinished |= !s.finished;
                    let _ = write!(
                        md,
                        " {}{mark} | {}{mark} |",
                        cell(v[0], v[1]),
                        cell(v[2], v[3])
                    );
                }
                None => md += " not run | |",
            }
        }
        md += "\n";
    }
    if unfinished {
        md += "\n\\* training not finished (in progress or interrupted): the best epoch so far.\n";
    }
    md
}

/// The baselines of Tables I–IV, as (run-name suffix, row label), in the paper's row order;
/// Analytical (first row) is computed without a run.
const BASELINES: [(ModelKind, &str); 8] = [
    (ModelKind::Baseline(BaselineKind::Mlp), "MLP"),
    (ModelKind::Baseline(BaselineKind::EMlp), "e-MLP"),
    (ModelKind::Baseline(BaselineKind::EGpr), "e-GPR"),
    (ModelKind::Baseline(BaselineKind::ConvS2S), "ConvS2S"),
    (ModelKind::Baseline(BaselineKind::AttenS2S), "AttenS2S"),
    (ModelKind::Net(Variant::TossNet), "TossNet"),
    (ModelKind::Net(Variant::AnalyTossNet), "Analy-TossNet"),
    (ModelKind::Net(Variant::PhysTossNet), PHYS_LABEL),
];

type Row = (String, Vec<Option<Score>>);

/// Scores of the runs `{train_set}-{suffix}` over the present columns; a run scored once per
/// column however many tables show it.
struct Scorer<'a> {
    runs: &'a Path,
    cols: Vec<(&'static str, Preset, PathBuf, Subset)>,
    cache: std::collections::HashMap<(PathBuf, PathBuf), Score>,
    missing: std::collections::BTreeSet<PathBuf>,
}

impl Scorer<'_> {
    fn rows(&mut self, models: &[(ModelKind, &str)]) -> Result<Vec<Row>> {
        let mut rows = Vec::new();
        for (model, label) in models {
            let mut scores = Vec::new();
            for (_, train_set, data, subset) in &self.cols {
                let run = run_dir(self.runs, *train_set, *model);
                if !has_run(&run) {
                    self.missing.insert(run);
                    scores.push(None);
                    continue;
                }
                let key = (run.clone(), data.clone());
                if !self.cache.contains_key(&key) {
                    let sc = score(&run, data, *subset)?;
                    self.cache.insert(key.clone(), sc);
                }
                scores.push(self.cache.get(&key).cloned());
            }
            let mut name = label.to_string();
            if let Some(s) = scores.iter().flatten().next() {
                if s.folds > 1 {
                    name += &format!(" ({} folds)", s.folds);
                }
            }
            rows.push((name, scores));
        }
        Ok(rows)
    }
}

fn ade(s: &Score) -> [f64; 4] {
    [
        s.mean.ade_pos_m,
        s.std.ade_pos_m,
        s.mean.ade_rotvec_rad,
        s.std.ade_rotvec_rad,
    ]
}

fn fde(s: &Score) -> [f64; 4] {
    [
        s.mean.fde_pos_m,
        s.std.fde_pos_m,
        s.mean.fde_rotvec_rad,
        s.std.fde_rotvec_rad,
    ]
}

/// The paper's Tables I–IX as Markdown, from the run directories named by convention under
/// `runs` (see the module docs) and the datasets M_s, G_s, O_s and unseen under `data_root`.
pub fn tables(runs: &Path, data_root: &Path) -> Result<String> {
    if !runs.is_dir() {
        return Err(ModelError::Run(format!(
            "{}: is not a directory of runs",
            runs.display()
        )));
    }
    let mut md = String::from(
        "# TossNet, its baselines and ablations on tossnet data (analogues of the paper's Tables I–IX)\n\n\
         Cells: mean (std) over the test tosses, or across folds for cross-validated runs (fold\n\
         count after the model name). Orientation is the L2 norm of the rotation-vector\n\
         difference, as in the paper; the last tables give the geodesic angle. Unseen objects are\n\
         scored with the O_s models (our analogue of the paper's real-world unseen column). The\n\
         Analytical row is the paper's physics baseline (Newton–Euler flight with the true mass,\n\
         CoM and inertia from the nominal grasp carried rigidly to release). The\n\
         ballistic row is the constant-velocity guess from the end-effector release state (not in\n\
         the paper). Identified-Analytical flies the object identified from the F/T window (mass,\n\
         CoM; constant spin where the inertia was not observed) from the release state the robot\n\
         senses (docs/identification.md); the \"carried\" rows let the object ride the hand's\n\
         follow-through until the gripper has opened (its latency; no change for an instant\n\
         release).\n",
    );
    let mut sc = Scorer {
        runs,
        cols: Vec::new(),
        cache: Default::default(),
        missing: Default::default(),
    };
    let mut physics_rows: Vec<Row> = PHYSICS_ROWS
        .iter()
        .map(|l| (l.to_string(), Vec::new()))
        .collect();
    for (title, train_set, eval_set, subset) in COLUMNS {
        let data = data_root.join(eval_set.name());
        if !data.join("manifest.json").exists() {
            let _ = writeln!(
                md,
                "\n(dataset {} not found: column {title} left out)",
                data.display()
            );
            continue;
        }
        for (row, score) in physics_rows.iter_mut().zip(physics(&data, subset)?) {
            row.1.push(Some(score));
        }
        sc.cols.push((title, train_set, data, subset));
    }
    let cols: Vec<&str> = sc.cols.iter().map(|c| c.0).collect();
    // Tables I–IV: the baselines of Sec. IV-B.
    let mut base_rows = vec![("Analytical".to_string(), physics_rows[1].1.clone())];
    base_rows.extend(physics_rows[2..].iter().cloned());
    base_rows.extend(sc.rows(&BASELINES)?);
    base_rows.push(physics_rows[0].clone());
    md += "\nTables I–IV of the paper: ADE in I (simulated sets) and II (real-world sets), FDE in \
           III and IV; here all four columns are simulated (the unseen objects stand in for the \
           real-world column).\n";
    md += &table(
        "Tables I and II: baselines, rooted ADE",
        &cols,
        &base_rows,
        ade,
    );
    md += &table(
        "Tables III and IV: baselines, rooted FDE",
        &cols,
        &base_rows,
        fde,
    );
    // Tables V–VIII: the ablations.
    let mut rows = sc.rows(&VARIANTS)?;
    rows.extend(physics_rows);
    let tables: [(&str, Pick); 4] = [
        ("Tables V and VI: rooted ADE", ade),
        ("Tables VII and VIII: rooted FDE", fde),
        ("ADE with geodesic orientation error", |s| {
            [
                s.mean.ade_pos_m,
                s.std.ade_pos_m,
                s.mean.ade_geodesic_rad,
                s.std.ade_geodesic_rad,
            ]
        }),
        ("FDE with geodesic orientation error", |s| {
            [
                s.mean.fde_pos_m,
                s.std.fde_pos_m,
                s.mean.fde_geodesic_rad,
                s.std.fde_geodesic_rad,
            ]
        }),
    ];
    for (title, pick) in tables {
        md += &table(title, &cols, &rows, pick);
    }
    // Table IX: TossNet with 0.1 / 0.5 / 1.0 s windows, on O_s (test) and unseen objects.
    let mut win_rows = Vec::new();
    let mut win_cols = Vec::new();
    for (title, eval_set, subset) in [
        ("O_s", Preset::Os, Subset::Test),
        ("unseen objects", Preset::Unseen, Subset::All),
    ] {
        if data_root
            .join(eval_set.name())
            .join("manifest.json")
            .exists()
        {
            win_cols.push((title, eval_set, subset));
        }
    }
    for (w, suffix) in [("0.1 s", "-w0.1"), ("0.5 s", "-w0.5"), ("1.0 s", "")] {
        let run = runs.join(format!(
            "{}-{}{suffix}",
            Preset::Os.name(),
            Variant::TossNet.name()
        ));
        let mut scores = Vec::new();
        for (_, eval_set, subset) in &win_cols {
            scores.push(if has_run(&run) {
                Some(score(&run, &data_root.join(eval_set.name()), *subset)?)
            } else {
                None
            });
        }
        if !has_run(&run) && !suffix.is_empty() {
            sc.missing.insert(run);
        }
        win_rows.push((w.to_string(), scores));
    }
    let titles: Vec<&str> = win_cols.iter().map(|c| c.0).collect();
    md += &table(
        "Table IX: TossNet ADE by input window",
        &titles,
        &win_rows,
        ade,
    );
    md += &runs_used(runs)?;
    if !sc.missing.is_empty() {
        md +=
            "\nMissing runs (experiments/ablations.sh and experiments/baselines.sh train them):\n";
        for m in &sc.missing {
            let _ = writeln!(md, "- {}", m.display());
        }
    }
    Ok(md)
}

/// Median wall time of the logged epochs [s] (the mean of the middle two for an even count);
/// `None` before the first epoch.
fn median_epoch_s(log: &[crate::train::EpochLog]) -> Option<f64> {
    let mut s: Vec<f64> = log.iter().map(|l| l.seconds).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

/// A table of every run directory under `runs`: epochs done, best epoch, whether training
/// finished, the summed epoch wall time and the median epoch's.
fn runs_used(runs: &Path) -> Result<String> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(runs)
        .map_err(ModelError::io(runs))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    let mut md = String::from(
        "\n## Runs\n\n| run | epochs done | best epoch | finished | training time [s] | median epoch [s] |\n|---|---|---|---|---|---|\n",
    );
    for d in dirs {
        let mut parts = fold_dirs(&d);
        if parts.is_empty() {
            parts.push(d.clone());
        }
        for p in parts {
            let f = RunDir::new(&p).state();
            let Ok(text) = std::fs::read_to_string(&f) else {
                continue;
            };
            let st: crate::train::TrainState =
                serde_json::from_str(&text).map_err(|e| ModelError::file(&f, e))?;
            // `+ 0.0`: an empty sum is −0.0, printed "-0".
            let secs: f64 = st.log.iter().map(|l| l.seconds).sum::<f64>() + 0.0;
            let median = median_epoch_s(&st.log)
                .map(|m| format!("{m:.1}"))
                .unwrap_or_else(|| "–".into());
            let name = p.strip_prefix(runs).unwrap_or(&p).display().to_string();
            let _ = writeln!(
                md,
                "| {name} | {} | {} | {} | {secs:.0} | {median} |",
                st.epochs_done,
                st.best_epoch,
                if st.finished {
                    "yes"
                } else {
                    "no (in progress or interrupted)"
                }
            );
        }
    }
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::{ade, median_epoch_s, table, Score};
    use crate::metrics::TossErrors;
    use crate::train::EpochLog;

    fn score(ade_pos_m: f64, finished: bool) -> Option<Score> {
        Some(Score {
            folds: 1,
            tosses: 10,
            mean: TossErrors {
                ade_pos_m,
                ..Default::default()
            },
            std: TossErrors::default(),
            finished,
        })
    }

    #[test]
    fn a_run_still_training_is_marked_in_the_tables() {
        let rows = vec![
            ("done".to_string(), vec![score(1e-3, true)]),
            ("training".to_string(), vec![score(2e-3, false)]),
        ];
        let md = table("T", &["M_s"], &rows, ade);
        assert!(
            md.contains("| done | 1.00e-3 (0.0e0) | 0.00e0 (0.0e0) |"),
            "{md}"
        );
        assert!(
            md.contains("| training | 2.00e-3 (0.0e0) * | 0.00e0 (0.0e0) * |"),
            "{md}"
        );
        assert!(md.contains("\\* training not finished"), "{md}");
        // Only finished runs: no marks, no footnote.
        let md = table("T", &["M_s"], &rows[..1], ade);
        assert!(!md.contains('*'), "{md}");
    }

    fn log(seconds: &[f64]) -> Vec<EpochLog> {
        seconds
            .iter()
            .map(|&s| EpochLog {
                epoch: 0,
                train_loss: 0.0,
                val_loss: 0.0,
                seconds: s,
            })
            .collect()
    }

    #[test]
    fn median_epoch_is_the_middle_of_the_sorted_times() {
        assert_eq!(median_epoch_s(&log(&[])), None);
        assert_eq!(median_epoch_s(&log(&[30.0, 10.0, 20.0])), Some(20.0));
        // Even count: the mean of the middle two; a slow first epoch does not move it.
        assert_eq!(median_epoch_s(&log(&[90.0, 10.0, 14.0, 12.0])), Some(13.0));
    }
}
