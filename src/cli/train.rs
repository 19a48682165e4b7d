//! `tossnet train`: train a model (a TossNet variant or a baseline of Sec. IV-B) on a dataset;
//! resumes an interrupted run; `--folds K` trains the folds of a cross-validation.

use super::named;
use anyhow::{bail, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use tossnet_model::data::compensation::FtCompensation;
use tossnet_model::train::{EpochLog, ModelKind, Overrides, RunDir, TrainRequest};

/// Flags of `tossnet train`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset directory.
    #[arg(long)]
    data: PathBuf,
    /// A TossNet variant or a baseline.
    #[arg(long, default_value = "tossnet", value_parser = model_kind())]
    model: ModelKind,
    /// The trained TossNet run whose embedding e feeds e-mlp and e-gpr (with --folds: the
    /// directory holding its fold-k runs).
    #[arg(long)]
    embedding_run: Option<PathBuf>,
    /// Run directory (config, normalization, checkpoints, log).
    #[arg(long)]
    out: PathBuf,
    /// Training configuration (JSON as written to RUN/config.json); flags override it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Maximum epochs.
    #[arg(long)]
    epochs: Option<usize>,
    /// Input window before release [s].
    #[arg(long)]
    window: Option<f64>,
    /// Cross-validation fold 0..4 (default: the 70/20/10 split).
    #[arg(long, conflicts_with = "folds")]
    fold: Option<usize>,
    /// TossNet variants' F/T input: `tool` (default: the reading minus the gripper's predicted
    /// wrench) or `none` (the raw reading).
    #[arg(long, value_parser = named::<FtCompensation>())]
    ft_compensation: Option<FtCompensation>,
    /// K-fold cross-validation: train folds 0..K−1 into RUN/fold-k (K ≤ 5); `eval --run RUN`
    /// then reports mean (std) across folds.
    #[arg(long)]
    folds: Option<usize>,
    /// Use burn tensor ops for the LSTMs instead of the fused CPU operations (the same math;
    /// saved in the run's config as `model.fused`).
    #[arg(long)]
    no_fused: bool,
}

/// `--model`'s parser: the names of every variant and baseline.
fn model_kind() -> impl clap::builder::TypedValueParser<Value = ModelKind> {
    use clap::builder::TypedValueParser;
    let names: Vec<&'static str> = ModelKind::all().iter().map(|m| m.name()).collect();
    clap::builder::PossibleValuesParser::new(names)
        .map(|s| ModelKind::parse(&s).expect("a possible value"))
}

/// Run `tossnet train`.
pub fn run(a: Args) -> Result<()> {
    let request = |fold: Option<usize>| TrainRequest {
        model: a.model,
        config: a.config.clone(),
        overrides: Overrides {
            epochs: a.epochs,
            window_s: a.window,
            fold,
            ft_compensation: a.ft_compensation,
            fused: a.no_fused.then_some(false),
            embedding_run: a.embedding_run.clone(),
        },
    };
    match a.folds {
        None => {
            if let Some(f) = a.fold.filter(|&f| f >= tossnet_data::splits::FOLDS) {
                bail!("--fold: {f} is not in 0..{}", tossnet_data::splits::FOLDS);
            }
            train_one(&a.data, &a.out, &request(a.fold))
        }
        Some(k) => {
            if k == 0 || k > tossnet_data::splits::FOLDS {
                bail!("--folds: {k} is not in 1..={}", tossnet_data::splits::FOLDS);
            }
            for f in 0..k {
                println!("fold {f} of {k}:");
                train_one(
                    &a.data,
                    RunDir::new(&a.out).fold(f).dir(),
                    &request(Some(f)),
                )?;
            }
            Ok(())
        }
    }
}

/// One training with a progress bar and a line per epoch.
fn train_one(data: &Path, out: &Path, req: &TrainRequest) -> Result<()> {
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "epoch {prefix} [{bar:30}] {pos}/{len} steps, loss {msg} eta {eta}",
        )?
        .progress_chars("=> "),
    );
    let epoch_no = std::cell::Cell::new(1);
    let mut on_step = |step: usize, steps: usize, loss: f64| {
        bar.set_length(steps as u64);
        bar.set_position(step as u64);
        bar.set_prefix(epoch_no.get().to_string());
        bar.set_message(format!("{loss:.4}"));
    };
    let mut on_epoch = |log: &EpochLog| {
        let line = format!(
            "epoch {:>3}: train {:.5}  val {:.5}  ({:.1} s)",
            log.epoch, log.train_loss, log.val_loss, log.seconds
        );
        // A hidden bar (output not a terminal) drops println; logs still need the line.
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
        epoch_no.set(log.epoch + 1);
    };
    let done = req.run(data, out, &mut on_step, &mut on_epoch);
    bar.finish_and_clear();
    let done = match done {
        // The library names the setting; the flag that sets it is the CLI's to name.
        Err(e) if e.to_string().contains("embedding run") => {
            return Err(anyhow::Error::new(e).context("--embedding-run"))
        }
        d => d?,
    };
    if done.state.epochs_done == 0 {
        println!(
            "{}: nothing to train; run directory {}",
            done.name,
            out.display()
        );
        return Ok(());
    }
    println!(
        "{}: best val loss {:.5} at epoch {} of {} → {}",
        done.name,
        done.state.best_val.unwrap_or(f64::NAN),
        done.state.best_epoch,
        done.state.epochs_done,
        done.weights.display()
    );
    Ok(())
}
