//! `tossnet demo`: simulate a small dataset, train a small TossNet on it and score it against
//! the ballistic baseline (the main job on defaults).

use super::{generate_with_progress, Ctx};
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::summary::summarize;
use tossnet_data::{GenerateOptions, Preset};
use tossnet_model::metrics::summarize as score;
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::train::{OptimizerConfig, TrainConfig};

/// Flags of `tossnet demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Tosses.
    #[arg(long, default_value_t = 300)]
    n: usize,
    /// Preset to simulate (M_s: one cuboid, one grasp: learnable from a few hundred tosses).
    #[arg(long, default_value = "M_s", value_parser = super::simulated_preset())]
    preset: Preset,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

/// Run `tossnet demo`.
pub fn run(ctx: &Ctx, a: Args) -> Result<()> {
    let opts = GenerateOptions::new(a.preset, a.n, &a.out)
        .with_shard_size(100)
        .with_library(ctx.library()?);
    println!(
        "tossnet demo: simulating {} {} tosses into {}",
        a.n,
        a.preset.name(),
        a.out.display()
    );
    let secs = generate_with_progress(&opts, a.threads, false)?;
    println!(
        "simulated {} tosses in {secs:.1} s ({:.1} tosses/s)\n",
        a.n,
        a.n as f64 / secs
    );
    print!("{}", summarize(&a.out)?.report());
    println!("\nload a shard in Python: see docs/dataset.md\n");
    train_small(&a.out)
}

/// The demo's training step: a small TossNet on the demo dataset, scored on its test split.
fn train_small(data: &Path) -> Result<()> {
    let run = data.join("run-tossnet");
    let _ = std::fs::remove_dir_all(&run);
    let cfg = TrainConfig::new(
        TossNetConfig::new(Variant::TossNet)
            .with_encoder_hidden(32)
            .with_embedding(32)
            .with_decoder_hidden(32),
    )
    .with_window_s(0.5)
    .with_optimizer(
        OptimizerConfig::new()
            .with_batch_size(16)
            .with_epochs(20)
            .with_patience(5)
            .with_learning_rate(3e-3),
    );
    println!(
        "training a small TossNet (hidden 32, 0.5 s window) → {}",
        run.display()
    );
    let t0 = Instant::now();
    let state = tossnet_model::train::train(data, &run, &cfg, &mut |_, _, _| {}, &mut |log| {
        println!(
            "  epoch {:>2}: train {:.4}  val {:.4}",
            log.epoch, log.train_loss, log.val_loss
        )
    })?;
    println!(
        "trained {} epochs in {:.1} s (best val {:.4} at epoch {})",
        state.epochs_done,
        t0.elapsed().as_secs_f64(),
        state.best_val.unwrap_or(f64::NAN),
        state.best_epoch
    );
    let trained = tossnet_model::predict::batched::TrainedRun::load(&run)?;
    let model = score(&trained.evaluate(data, Subset::Test)?);
    let ball = score(&tossnet_model::baseline::evaluate_ballistic(
        &TossData::load(data, Subset::Test)?,
    ));
    println!("\ntest split ({} tosses), mean rooted ADE / FDE:", model.n);
    println!("| predictor | position ADE [m] | position FDE [m] | orientation ADE [rad] | orientation FDE [rad] |");
    println!("|---|---|---|---|---|");
    for (name, s) in [
        ("small TossNet", model),
        ("ballistic (end-effector release state)", ball),
    ] {
        println!(
            "| {name} | {:.4} | {:.4} | {:.4} | {:.4} |",
            s.mean.ade_pos_m, s.mean.fde_pos_m, s.mean.ade_rotvec_rad, s.mean.fde_rotvec_rad
        );
    }
    println!("\ntrain the full model: tossnet train --data DIR --model tossnet --out RUN (docs/model.md)");
    Ok(())
}
