//! `tossnet compare`: two `tossnet eval --json` files of one split, paired toss by toss —
//! the mean difference of every error, its paired standard error and 95 % bootstrap interval,
//! and whether the tosses tell the two predictors apart.

use anyhow::Result;
use std::path::PathBuf;
use tossnet_model::report::compare::{compare, read_evaluation};

/// Flags of `tossnet compare`.
#[derive(clap::Args)]
pub struct Args {
    /// Predictor A's `tossnet eval --json` file.
    a: PathBuf,
    /// Predictor B's, on the same split of the same dataset.
    b: PathBuf,
    /// Also per object (loads the dataset the files name).
    #[arg(long)]
    by_object: bool,
    /// Bootstrap resamples.
    #[arg(long, default_value_t = 10_000)]
    resamples: usize,
    /// Seed of the bootstrap (same seed, same intervals).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also write the comparison as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Run `tossnet compare`.
pub fn run(a: Args) -> Result<()> {
    let ea = read_evaluation(&a.a)?;
    let eb = read_evaluation(&a.b)?;
    let c = compare((&ea, &a.a), (&eb, &a.b), a.by_object, a.resamples, a.seed)?;
    print!("{}", c.markdown());
    if let Some(p) = &a.json {
        tossnet_data::dataset::write_atomic(p, &serde_json::to_vec_pretty(&c)?)?;
    }
    Ok(())
}
