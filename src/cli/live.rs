//! `tossnet live`: predict from a live robot (RTDE) and a live Net F/T box (RDT) at each
//! open command.

use anyhow::Result;
use std::path::PathBuf;
use tossnet_model::predict::realtime::RealtimePredictor;
use tossnet_real::live::{predict_next_toss, LiveConfig};

/// Flags of `tossnet live`.
#[derive(clap::Args)]
pub struct Args {
    /// Trained run directory.
    #[arg(long)]
    run: PathBuf,
    /// The robot controller: host or host:port (RTDE, port 30004).
    #[arg(long)]
    robot: String,
    /// The Net F/T box: host or host:port (RDT over UDP, port 49152).
    #[arg(long)]
    ft: String,
    /// Live settings (TOML: robot description, release output bit, counts per unit, F/T
    /// stamping, timeouts; docs/real-robots.md).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Tosses to predict before exiting.
    #[arg(long, default_value_t = 1)]
    tosses: usize,
    /// Write every prediction here (JSON lines).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Run `tossnet live`.
pub fn run(a: Args) -> Result<()> {
    let cfg = match &a.config {
        Some(p) => LiveConfig::load(p)?,
        None => LiveConfig::default(),
    };
    let sim = cfg.sim()?;
    let loaded = tossnet_model::predict::run::Run::load(&a.run)?;
    let mut p = RealtimePredictor::for_run(&loaded)
        .map_err(|e| anyhow::anyhow!("--run: {}: {e}", a.run.display()))?;
    let mut lines = String::new();
    for _ in 0..a.tosses {
        let l = predict_next_toss(&a.robot, &a.ft, &cfg, &sim, &mut p)?;
        println!(
            "release at t = {:.4} s (controller clock): {} waypoints, {:.2} ms after the last package ({} robot states, {} F/T records, {} filled, {} late)",
            l.release_t_s,
            l.waypoints.len(),
            l.latency_s * 1e3,
            l.robot_states,
            l.ft_records,
            l.ft_filled,
            l.ft_late
        );
        println!("| t [s] | x [m] | y [m] | z [m] | rx [rad] | ry [rad] | rz [rad] |");
        println!("|---|---|---|---|---|---|---|");
        for (j, (pos, o)) in l.waypoints.iter().enumerate() {
            if j % 10 == 9 || j == 0 {
                println!(
                    "| {:.2} | {:.4} | {:.4} | {:.4} | {:.3} | {:.3} | {:.3} |",
                    l.t_s[j], pos.x, pos.y, pos.z, o.x, o.y, o.z
                );
            }
        }
        lines += &serde_json::to_string(&l)?;
        lines.push('\n');
    }
    if let Some(path) = &a.json {
        tossnet_data::dataset::write_atomic(path, lines.as_bytes())?;
    }
    Ok(())
}
