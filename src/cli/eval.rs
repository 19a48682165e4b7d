//! `tossnet eval`: score a trained run or a physics baseline on a dataset split (rooted ADE
//! and FDE; a cross-validated run fold by fold, then across folds).

use super::{named, DataSplit};
use anyhow::Result;
use std::path::PathBuf;
use tossnet_model::report::eval::PhysicsBaseline;
use tossnet_model::report::{evaluate, FoldScores, Predictor};

/// Flags of `tossnet eval`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    set: DataSplit,
    /// Trained run directory (from `tossnet train`).
    #[arg(long)]
    run: Option<PathBuf>,
    /// Physics baseline to score when no --run is given (the -latency variants let the object
    /// ride the hand's follow-through until the gripper has opened).
    #[arg(long, default_value = "ballistic", value_parser = named::<PhysicsBaseline>())]
    baseline: PhysicsBaseline,
    /// Also write the per-toss errors and the summary as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Also write the per-toss errors as CSV here.
    #[arg(long)]
    csv: Option<PathBuf>,
}

/// Run `tossnet eval`.
pub fn run(a: Args) -> Result<()> {
    let (split, subset) = (a.set.split.name(), a.set.split.subset());
    let write = |path: &Option<PathBuf>, bytes: &[u8]| -> Result<()> {
        if let Some(p) = path {
            tossnet_data::dataset::write_atomic(p, bytes)?;
        }
        Ok(())
    };
    if let Some(r) = a
        .run
        .as_ref()
        .filter(|r| !tossnet_model::report::fold_dirs(r).is_empty())
    {
        let f = FoldScores::of(r, &a.set.data, subset)?;
        println!(
            "{split} split of {}, {}:",
            a.set.data.display(),
            r.display()
        );
        print!("{}", f.markdown());
        let v = serde_json::json!({ "dataset": a.set.data, "split": split, "run": r,
            "folds": f.per_fold, "across_folds": f.across_folds });
        return write(&a.json, &serde_json::to_vec_pretty(&v)?);
    }
    let predictor = match &a.run {
        Some(r) => Predictor::Run(r.clone()),
        None => Predictor::Baseline(a.baseline),
    };
    let e = evaluate(&a.set.data, &split, subset, &predictor)?;
    if e.unidentified > 0 {
        eprintln!(
            "identified: {} tosses not identified, scored as the ballistic guess",
            e.unidentified
        );
    }
    print!("{}", e.markdown());
    write(&a.json, &serde_json::to_vec_pretty(&e)?)?;
    write(&a.csv, e.csv().as_bytes())
}
