//! `tossnet ensemble`: a deep ensemble of trained runs, its σ scale fitted on the validation
//! split and its coverage measured on the test split; writes the ensemble.json that `juggle`
//! and `pitch` take with `--ensemble`.

use anyhow::Result;
use std::path::PathBuf;
use tossnet_apps::uncertainty::calibrate;

/// Flags of `tossnet ensemble`.
#[derive(clap::Args)]
pub struct Args {
    /// A member run (at least two, one model, different seeds); repeat.
    #[arg(long = "run", required = true)]
    runs: Vec<PathBuf>,
    /// The dataset they were trained on (its validation split fits the scale).
    #[arg(long)]
    data: PathBuf,
    /// Where to write ensemble.json.
    #[arg(long)]
    out: PathBuf,
}

/// Run `tossnet ensemble`.
pub fn run(a: Args) -> Result<()> {
    let f = calibrate(&a.runs, &a.data)?;
    let c = &f.calibration;
    println!(
        "σ scale (validation 2σ coverage = {:.3}): {:.4}",
        c.nominal[1], f.scale
    );
    println!(
        "| split | 1σ coverage | 2σ coverage | median σ [m] | waypoints |\n|---|---|---|---|---|"
    );
    for (name, v) in [
        ("validation, unscaled", &c.validation_raw),
        ("validation", &c.validation),
        ("test", &c.test),
    ] {
        println!(
            "| {name} | {:.3} | {:.3} | {:.2e} | {} |",
            v.one_sigma, v.two_sigma, v.median_sigma_m, v.waypoints
        );
    }
    println!(
        "| isotropic Gaussian | {:.3} | {:.3} | | |",
        c.nominal[0], c.nominal[1]
    );
    tossnet_data::dataset::write_atomic(&a.out, &serde_json::to_vec_pretty(&f)?)?;
    println!("wrote {}", a.out.display());
    Ok(())
}
