//! `tossnet bench …`: benchmarks printing medians, each beside its peer in bench/ measured in
//! the same run.

pub mod infer;
pub mod live;
pub mod sim;
pub mod train;

use super::{named, Ctx};
use anyhow::Result;
use std::path::PathBuf;
use tossnet_model::nn::model::Variant;

/// Subcommands of `tossnet bench`.
#[derive(clap::Subcommand)]
pub enum Cmd {
    /// Toss simulation throughput on O_s (tosses per second).
    Sim {
        /// Tosses per repetition.
        #[arg(long, default_value_t = 200)]
        n: usize,
        /// Repetitions (the median is reported).
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Simulator configuration (TOML, as `simulate --config`) instead of the defaults.
        #[arg(long)]
        config: Option<std::path::PathBuf>,
    },
    /// Real-time predictor timing (per-sample update, release) beside burn's batched forward
    /// pass and the PyTorch peer in bench/ (when torch is importable).
    Infer {
        /// Dataset directory (its test split is replayed).
        #[arg(long)]
        data: PathBuf,
        /// Trained run (default: the paper-size model of --model with random weights).
        #[arg(long)]
        run: Option<PathBuf>,
        /// Input window [s] of the untrained default model.
        #[arg(long, default_value_t = 1.0)]
        window: f64,
        /// Tosses to replay.
        #[arg(long, default_value_t = 40)]
        tosses: usize,
        /// The untrained default model when no --run is given.
        #[arg(long, default_value = "tossnet", value_parser = named::<Variant>())]
        model: Variant,
    },
    /// The live path's latency (last package → predicted trajectory) over loopback RTDE and
    /// RDT peers replaying test tosses, beside the offline replay of the same tosses.
    Live {
        /// Dataset directory (its test split is replayed).
        #[arg(long)]
        data: PathBuf,
        /// Trained run.
        #[arg(long)]
        run: PathBuf,
        /// Tosses to replay.
        #[arg(long, default_value_t = 20)]
        tosses: usize,
    },
    /// Training step time (batch 64, paper-size TossNet) beside the PyTorch peer in bench/.
    Train {
        /// Dataset directory (its test split supplies the batches).
        #[arg(long)]
        data: PathBuf,
        /// Timed steps (the median is reported).
        #[arg(long, default_value_t = 10)]
        steps: usize,
        /// Input window [s].
        #[arg(long, default_value_t = 1.0)]
        window: f64,
        /// Model variant.
        #[arg(long, default_value = "tossnet", value_parser = named::<Variant>())]
        model: Variant,
    },
}

/// Run `tossnet bench …`.
pub fn run(ctx: &Ctx, cmd: Cmd) -> Result<()> {
    match cmd {
        Cmd::Sim {
            n,
            reps,
            threads,
            config,
        } => sim::run(ctx, n, reps, threads, &config),
        Cmd::Infer {
            data,
            run,
            window,
            tosses,
            model,
        } => infer::run(&data, run.as_deref(), window, tosses, model),
        Cmd::Live { data, run, tosses } => live::run(&data, &run, tosses),
        Cmd::Train {
            data,
            steps,
            window,
            model,
        } => train::run(&data, steps, window, model),
    }
}
