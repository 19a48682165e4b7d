//! `tossnet export-lerobot`: a dataset in a LeRobot-style layout (parquet + meta/*.json).

use anyhow::Result;
use std::path::PathBuf;

/// Flags of `tossnet export-lerobot`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset directory.
    #[arg(long)]
    data: PathBuf,
    /// Output directory (must not exist).
    #[arg(long)]
    out: PathBuf,
}

/// Run `tossnet export-lerobot`.
pub fn run(a: Args) -> Result<()> {
    let t0 = std::time::Instant::now();
    let e = tossnet_data::lerobot::export(&a.data, &a.out)?;
    println!(
        "{} episodes, {} frames at {} fps → {} ({:.1} s)",
        e.episodes,
        e.frames,
        e.fps,
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
