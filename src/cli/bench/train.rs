//! `tossnet bench train`: the training step (batch 64, paper-size TossNet) with the fused LSTM
//! operations and with burn's tensor ops, beside the PyTorch peer in bench/.

use super::infer::torch_run;
use crate::cli::median;
use anyhow::{bail, Result};
use std::path::Path;
use tossnet_data::loader::{Subset, TossData};
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::train::TrainConfig;

/// `tossnet bench train`: median training step of the paper-size model at batch 64.
pub fn run(data: &Path, steps: usize, window: f64, variant: Variant) -> Result<()> {
    let d = TossData::load(data, Subset::Test)?;
    if d.is_empty() {
        bail!("{}: the test split is empty", data.display());
    }
    let mut cfg = TrainConfig::new(TossNetConfig::new(variant)).with_window_s(window);
    let mut t = tossnet_model::train::time_steps(&d, &cfg, steps.max(1))?;
    let ms = median(&mut t);
    // The same steps with the fused LSTM operations switched off (burn tensor ops only).
    cfg.model.fused = false;
    let mut generic = tossnet_model::train::time_steps(&d, &cfg, steps.max(1))?;
    let generic_ms = median(&mut generic);
    println!(
        "{} (hidden 128), batch {}, window {window} s ({} steps per stream), {} timed steps",
        variant.name(),
        cfg.optimizer.batch_size,
        tossnet_model::data::features::steps_for(window),
        t.len()
    );
    println!("| training step (forward + backward + Adam), one thread | median |\n|---|---|");
    println!("| tossnet, fused LSTM operations (burn 0.22, flex) | {ms:.1} ms |");
    println!("| tossnet, burn tensor ops only (packed gates) | {generic_ms:.1} ms |");
    let key = format!("train_ms_b64_w{window:.1}");
    if let Some(j) = torch_run(data, window, "train", variant.name())? {
        if let Some(v) = j.get(&key).and_then(|v| v.as_f64()) {
            println!("| PyTorch | {v:.1} ms |");
            println!("ratio tossnet / PyTorch: {:.2}", ms / v);
        }
    }
    Ok(())
}
