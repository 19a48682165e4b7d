//! `tossnet simulate`: generate a dataset (paper Sec. IV-A).

use super::{generate_with_progress, sim_config_with_robot, Ctx, RobotArgs};
use anyhow::Result;
use std::path::PathBuf;
use tossnet_data::{GenerateOptions, Preset};

/// Flags of `tossnet simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// Preset.
    #[arg(long, value_parser = super::simulated_preset())]
    preset: Preset,
    /// Tosses (default: the paper's count for the preset).
    #[arg(long)]
    n: Option<usize>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output directory (re-running the same command resumes an interrupted run).
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Simulator configuration (TOML; missing fields take defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    #[command(flatten)]
    robot: RobotArgs,
    /// Tosses per shard file.
    #[arg(long, default_value_t = 500)]
    shard_size: usize,
    /// Only shards A..B (A included, B not), for one task of a job array; the files are the
    /// same bytes as in a full run. Join the parts with `tossnet merge`.
    #[arg(long, value_parser = shard_range)]
    shards: Option<std::ops::Range<usize>>,
}

/// "A..B" → A..B.
fn shard_range(s: &str) -> Result<std::ops::Range<usize>, String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("'{s}': expected A..B, e.g. 0..4"))?;
    let num = |x: &str| {
        x.trim()
            .parse::<usize>()
            .map_err(|_| format!("'{s}': '{x}' is not a shard index"))
    };
    Ok(num(a)?..num(b)?)
}

/// Run `tossnet simulate`.
pub fn run(ctx: &Ctx, a: Args) -> Result<()> {
    let opts = GenerateOptions::new(a.preset, a.n.unwrap_or(a.preset.default_count()), &a.out)
        .with_seed(a.seed)
        .with_shard_size(a.shard_size)
        .with_sim(sim_config_with_robot(&a.config, &a.robot)?)
        .with_library(ctx.library()?)
        .with_shards(a.shards);
    let secs = generate_with_progress(&opts, a.threads, false)?;
    println!(
        "{}: {} tosses in {secs:.1} s ({:.1} tosses/s) → {}",
        a.preset.name(),
        opts.tosses_to_make(),
        opts.tosses_to_make() as f64 / secs,
        a.out.display()
    );
    Ok(())
}
