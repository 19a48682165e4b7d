//! `tossnet bench infer`: real-time predictor timing (per-sample update, release) beside burn's
//! batched forward pass and the PyTorch peer in bench/ (when torch is importable).

use crate::cli::median;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tossnet_data::loader::{Subset, TossData};
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::phys::train::PhysRun;
use tossnet_model::predict::batched::TrainedRun;
use tossnet_model::predict::realtime::RealtimePredictor;
use tossnet_model::predict::record::StreamRecord;
use tossnet_model::predict::run::Run;
use tossnet_model::train::TrainConfig;

/// `tossnet bench infer`: real-time predictor per-sample and release times, burn batch-1
/// forward, and the PyTorch peer when it can run.
pub fn run(
    data: &Path,
    run: Option<&Path>,
    window: f64,
    tosses: usize,
    model: Variant,
) -> Result<()> {
    let d = TossData::load(data, Subset::Test)?;
    if d.is_empty() {
        bail!("{}: the test split is empty", data.display());
    }
    // Timing does not depend on the weights' values: without a run, the paper-size model,
    // untrained.
    let untrained = || TrainConfig::new(TossNetConfig::new(model)).with_window_s(window);
    let run = match run {
        Some(r) => Run::load(r)?,
        None if model == Variant::PhysTossNet => {
            Run::Phys(Box::new(PhysRun::untrained(&d, untrained(), 0)?))
        }
        None => Run::TossNet(Box::new(TrainedRun::untrained(&d, untrained(), 0)?)),
    };
    let trained = match run {
        Run::Phys(phys) => return bench_infer_phys(data, &d, &phys, tosses),
        Run::TossNet(t) => *t,
        Run::Baseline(b) => bail!(
            "--run: the {} baseline has no streaming predictor",
            b.config.baseline.name()
        ),
    };
    let cfg = &trained.config;
    println!(
        "{} (encoder {}, embedding {}, decoder {}), window {} s, {} waypoints; {} test tosses of {}",
        cfg.model.variant.name(),
        cfg.model.encoder_hidden,
        cfg.model.embedding,
        cfg.model.decoder_hidden,
        cfg.window_s,
        trained.normalization.waypoints,
        tosses.min(d.len()),
        data.display()
    );
    let mut p = RealtimePredictor::new(&trained)?;
    let n = tosses.min(d.len()).max(1);
    let (mut push_us, mut step_us, mut release_us) = replay(&mut p, &d, n)?;
    let max_push_us = push_us.iter().copied().fold(0.0, f64::max);
    let n_steps = step_us.len();
    let step_med = median(&mut step_us);
    let step_p99 = step_us[(n_steps * 99) / 100];
    let rel = median(&mut release_us);
    let upd = median(&mut push_us);
    // burn batch-1 forward over the whole window (the generic LSTM path).
    let f = tossnet_model::data::features::build(&d, trained.input_window())?;
    let mut model_cfg = cfg.model.clone();
    model_cfg.waypoints = f.tw;
    let prepared = tossnet_model::data::batch::prepare(f, &model_cfg, &trained.normalization);
    let mut burn_ms = Vec::new();
    for i in 0..n.min(30) {
        let (x, _, _) = tossnet_model::data::batch::batch(&prepared, &[i], &trained.device);
        let t0 = Instant::now();
        let y = trained.model.forward(x).into_data();
        std::hint::black_box(y);
        burn_ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let burn = median(&mut burn_ms);
    println!("| path (batch 1, one thread) | median | note |\n|---|---|---|");
    println!(
        "| real-time: per sample update, all samples | {upd:.2} µs | max {max_push_us:.1} µs |"
    );
    println!(
        "| real-time: samples that close a 10 ms bin | {step_med:.2} µs | p99 {step_p99:.2} µs; a robot sample steps the pose and twist encoders |"
    );
    println!(
        "| real-time: release → trajectory | {:.3} ms | fusion + {} decoder steps |",
        rel / 1e3,
        trained.normalization.waypoints
    );
    println!("| burn forward pass, batch 1 (fused LSTM) | {burn:.3} ms | encoders over the window + decoder |");
    if let Some(t) = torch(data, window)? {
        let get = |k: &str| t.get(k).and_then(|v| v.as_f64());
        if let Some(v) = get("infer_ms_b1") {
            println!(
                "| PyTorch batch-1 forward | {v:.3} ms | ratio torch/real-time release {:.1}× |",
                v * 1e3 / rel
            );
        }
        if let (Some(u), Some(r)) = (get("stream_update_us"), get("release_ms")) {
            println!("| PyTorch streaming: update (all three encoders step) / release | {u:.2} µs / {r:.3} ms | ratios {:.1}× (vs a bin-closing sample) / {:.1}× |", u / step_med, r * 1e3 / rel);
        }
    }
    Ok(())
}

/// Per-sample update times, those of samples that closed a bin, and release times [µs] of
/// replaying `n` tosses of `d` (twice; the second pass is timed) through `p`.
fn replay(
    p: &mut RealtimePredictor,
    d: &TossData,
    n: usize,
) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let (mut push_us, mut step_us, mut release_us) = (Vec::new(), Vec::new(), Vec::new());
    for rep in 0..2 {
        for i in 0..n {
            let rec = StreamRecord::of_row(d, i);
            p.reset();
            if let Some(w) = rec.grasp_width_m {
                p.set_grasp_width(w)?;
            }
            // Samples in arrival order across streams, as a robot would deliver them.
            let mut events: Vec<(f32, u8, usize)> = Vec::new();
            events.extend(rec.robot.t_s.iter().enumerate().map(|(k, &t)| (t, 0, k)));
            events.extend(rec.ft.t_s.iter().enumerate().map(|(k, &t)| (t, 1, k)));
            events.sort_by(|a, b| a.0.total_cmp(&b.0));
            for &(t, s, k) in &events {
                let steps = p.encoder_steps();
                let t0 = Instant::now();
                if s == 0 {
                    p.push_pose(t, &rec.robot.pose[k])?;
                    p.push_twist(t, &rec.robot.twist[k])?;
                } else {
                    p.push_ft(t, &rec.ft.wrench[k])?;
                }
                let us = t0.elapsed().as_secs_f64() * 1e6;
                if rep == 1 {
                    push_us.push(us);
                    if p.encoder_steps() > steps {
                        step_us.push(us);
                    }
                }
            }
            let t0 = Instant::now();
            std::hint::black_box(p.release()?);
            if rep == 1 {
                release_us.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    Ok((push_us, step_us, release_us))
}

/// `tossnet bench infer` for a phys-TossNet run: the streaming predictor (identification on
/// every sample, head and exact flight at release) and burn's batch-1 forward pass.
fn bench_infer_phys(data: &Path, d: &TossData, run: &PhysRun, tosses: usize) -> Result<()> {
    let cfg = &run.config;
    let n = tosses.min(d.len()).max(1);
    println!(
        "phys-tossnet (encoder {}, embedding {}, head {}), window {} s, {} waypoints, RK4 step {} ms; {} test tosses of {}",
        cfg.model.encoder_hidden,
        cfg.model.embedding,
        cfg.model.phys.head_hidden,
        cfg.window_s,
        run.normalization.waypoints,
        cfg.model.phys.flight_dt_s * 1e3,
        n,
        data.display()
    );
    let mut p = RealtimePredictor::from_phys(run)?;
    let (mut push_us, mut step_us, mut release_us) = replay(&mut p, d, n)?;
    let max_push = push_us.iter().copied().fold(0.0, f64::max);
    let n_steps = step_us.len();
    let (upd, step_med) = (median(&mut push_us), median(&mut step_us));
    let step_p99 = step_us[(n_steps * 99) / 100];
    let rel = median(&mut release_us);
    let prepared = run.prepare(d)?;
    let mut burn_ms = Vec::new();
    for i in 0..n.min(30) {
        let (x, _, _) = tossnet_model::data::batch::batch(&prepared, &[i], &run.device);
        let t0 = Instant::now();
        std::hint::black_box(run.model.forward(x).into_data());
        burn_ms.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let burn = median(&mut burn_ms);
    println!("| path (batch 1, one thread) | median | note |\n|---|---|---|");
    println!("| real-time: per sample update, all samples | {upd:.2} µs | max {max_push:.1} µs; includes the identification |");
    println!(
        "| real-time: samples that close a 10 ms bin | {step_med:.2} µs | p99 {step_p99:.2} µs |"
    );
    println!(
        "| real-time: release → trajectory | {:.3} ms | identification solve, fusion, head, exact flight of {} waypoints |",
        rel / 1e3,
        run.normalization.waypoints
    );
    println!("| burn forward pass, batch 1 | {burn:.3} ms | encoders over the window + head + flight (identification not included) |");
    Ok(())
}

/// Run `bench/torch_tossnet.py` when a Python with torch is found; its JSON line.
fn torch(data: &Path, window: f64) -> Result<Option<serde_json::Value>> {
    torch_run(data, window, "infer,stream", "tossnet")
}

/// The Python that runs the peers in bench/: its venv when there is one, else python3.
pub fn peer_python() -> PathBuf {
    let venv = PathBuf::from("bench/.venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

pub(crate) fn torch_run(
    data: &Path,
    window: f64,
    which: &str,
    variant: &str,
) -> Result<Option<serde_json::Value>> {
    let script = PathBuf::from("bench/torch_tossnet.py");
    if !script.exists() {
        println!(
            "(PyTorch peer skipped: run from the repository root to find bench/torch_tossnet.py)"
        );
        return Ok(None);
    }
    let python = peer_python();
    let out = std::process::Command::new(&python)
        .arg(&script)
        .args(["--data"])
        .arg(data)
        .args([
            "--threads",
            "1",
            "--which",
            which,
            "--variant",
            variant,
            "--window",
        ])
        .arg(window.to_string())
        .output()
        .with_context(|| format!("running {}", python.display()))?;
    if !out.status.success() {
        println!(
            "(PyTorch peer skipped: {} failed: {})",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
        return Ok(None);
    }
    let text = String::from_utf8_lossy(&out.stdout);
    for line in text.lines() {
        if let Some(j) = line.strip_prefix("JSON: ") {
            println!(
                "PyTorch: {}",
                text.lines()
                    .find(|l| l.contains("torch"))
                    .unwrap_or("")
                    .trim()
            );
            return Ok(serde_json::from_str(j).ok());
        }
    }
    Ok(None)
}
