//! `tossnet predict`: one recorded toss through the real-time predictor (Algorithm 1).

use anyhow::{bail, Result};
use std::path::PathBuf;
use std::time::Instant;
use tossnet_model::predict::realtime::RealtimePredictor;
use tossnet_model::predict::record::{PredictedFlight, StreamRecord};

/// Flags of `tossnet predict`.
#[derive(clap::Args)]
pub struct Args {
    /// Trained run directory.
    #[arg(long)]
    run: PathBuf,
    /// A dataset shard (.npz, with --entry) or a toss record (.json, format in
    /// crates/tossnet-model/src/predict/record.rs).
    #[arg(long)]
    input: PathBuf,
    /// Row of the shard to predict.
    #[arg(long, default_value_t = 0)]
    entry: usize,
    /// Write the trajectory here (.json or .csv).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write the input streams as a JSON toss record here (an example of the format).
    #[arg(long)]
    save_input: Option<PathBuf>,
}

/// Run `tossnet predict`.
pub fn run(a: Args) -> Result<()> {
    let (run, input, entry) = (a.run.as_path(), a.input.as_path(), a.entry);
    let (out, save_input) = (a.out.as_deref(), a.save_input.as_deref());
    let loaded = tossnet_model::predict::run::Run::load(run)?;
    let name = loaded.name();
    let mut p = RealtimePredictor::for_run(&loaded)
        .map_err(|e| anyhow::anyhow!("--run: {}: {e}", run.display()))?;
    let rec = match input.extension().and_then(|e| e.to_str()) {
        Some("npz") => StreamRecord::from_shard(input, entry),
        Some("json") => StreamRecord::from_json(input),
        _ => bail!(
            "--input: {}: expected a dataset shard (.npz) or a toss record (.json)",
            input.display()
        ),
    }?;
    if let Some(path) = save_input {
        let mut r = rec.clone();
        r.truth_pos = None;
        tossnet_data::dataset::write_atomic(path, &serde_json::to_vec(&r)?)?;
    }
    let rejected = rec.replay(&mut p);
    if let Some(first) = rejected.first() {
        eprintln!(
            "warning: {}: skipped {} samples (first: {first})",
            input.display(),
            rejected.len()
        );
    }
    let t0 = Instant::now();
    let traj = p
        .release()
        .map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?
        .to_vec();
    let release_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t_s = p.waypoint_times();
    println!(
        "{} ({}), {} waypoints predicted in {release_ms:.3} ms at release",
        name,
        run.display(),
        traj.len()
    );
    println!("| t [s] | x [m] | y [m] | z [m] | rx [rad] | ry [rad] | rz [rad] |");
    println!("|---|---|---|---|---|---|---|");
    for (j, (pos, o)) in traj.iter().enumerate() {
        if j % 10 == 9 || j == 0 {
            println!(
                "| {:.2} | {:.4} | {:.4} | {:.4} | {:.3} | {:.3} | {:.3} |",
                t_s[j], pos.x, pos.y, pos.z, o.x, o.y, o.z
            );
        }
    }
    let flight = PredictedFlight {
        t_s,
        waypoints: &traj,
    };
    if let Some(truth) = &rec.truth_pos {
        let (mean, last) = flight.position_error_m(truth);
        println!("vs the recorded flight: mean position error {mean:.4} m, final {last:.4} m");
    }
    if let Some(path) = out {
        let bytes = match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => flight.csv().into_bytes(),
            Some("json") => serde_json::to_vec_pretty(&flight.json(run))?,
            _ => bail!("--out: {}: expected a .json or .csv file", path.display()),
        };
        tossnet_data::dataset::write_atomic(path, &bytes)?;
    }
    Ok(())
}
