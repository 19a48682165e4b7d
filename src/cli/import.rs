//! `tossnet import` and `tossnet export-recording`: real recording sessions in, simulated
//! tosses out in the vendors' formats.

use super::Ctx;
use anyhow::Result;
use std::path::PathBuf;
use tossnet_real::config::ImportConfig;
use tossnet_real::export::{export_recording, ExportOptions};
use tossnet_real::formats::rtde::RtdeDialect;
use tossnet_real::import::{import, SessionFiles};

/// Flags of `tossnet import`.
#[derive(clap::Args)]
pub struct Args {
    /// UR RTDE recording (record.py or ur_rtde CSV).
    #[arg(long)]
    robot: PathBuf,
    /// ATI Net F/T log (demo-program CSV).
    #[arg(long)]
    ft: PathBuf,
    /// OptiTrack Motive CSV export.
    #[arg(long)]
    mocap: PathBuf,
    /// Robotiq 2F-85 status log (the release events).
    #[arg(long)]
    gripper: PathBuf,
    /// Import configuration (TOML: robot description, clocks, motion-capture calibration;
    /// docs/real-robots.md).
    #[arg(long)]
    config: PathBuf,
    /// Output dataset directory (must not exist).
    #[arg(long)]
    out: PathBuf,
}

/// Run `tossnet import`.
pub fn run(ctx: &Ctx, a: Args) -> Result<()> {
    let t0 = std::time::Instant::now();
    let cfg = ImportConfig::load(&a.config)?;
    let files = SessionFiles {
        robot: a.robot,
        ft: a.ft,
        mocap: a.mocap,
        gripper: a.gripper,
    };
    let r = import(&files, &cfg, &a.config, &ctx.library()?, &a.out)?;
    let s = t0.elapsed().as_secs_f64();
    println!(
        "{} release events, {} tosses written to {} ({:.1} s, {:.1} tosses/s)",
        r.events,
        r.written,
        a.out.display(),
        s,
        r.written as f64 / s.max(1e-9)
    );
    for q in r.tosses.iter().filter(|q| q.rejected.is_some()) {
        println!(
            "rejected: event {} (t = {:.3} s, gripper line {}): {}",
            q.event,
            q.release_t_s,
            q.gripper_line,
            q.rejected.as_deref().unwrap_or("")
        );
    }
    for (name, c) in [("F/T", &r.clocks.ft), ("motion capture", &r.clocks.mocap)] {
        println!(
            "{name} clock: offset {:.6} s ({}; prior {:+.3} ms off), drift {:.2} ppm ({}){}",
            c.used.offset_s,
            c.offset_from,
            1e3 * (c.prior.offset_s - c.used.offset_s),
            1e6 * c.used.drift,
            c.drift_from,
            c.residual_rms_s
                .map(|x| format!(
                    "; tosses' own offsets {:.3} ms RMS about it ({} tosses, {} further than the limit)",
                    1e3 * x,
                    c.tosses_fitted,
                    c.tosses_off
                ))
                .unwrap_or_default()
        );
    }
    let drops = r.tosses.iter().filter(|q| q.load_drop.is_some()).count();
    if let Some(d) = r.load_drop_delay_median_s {
        println!(
            "F/T load drop in {drops} of {} tosses, {:.2} ms after the open command (median)",
            r.events,
            1e3 * d
        );
    }
    let filled: usize = r.tosses.iter().map(|q| q.ft_filled).sum();
    let invalid: usize = r.tosses.iter().map(|q| q.waypoints_invalid).sum();
    println!(
        "robot rows repeated and dropped: {}; F/T records filled: {filled}; waypoints without motion capture: {invalid}; per toss: {}",
        r.robot_duplicates_removed,
        a.out.join("quality.json").display()
    );
    Ok(())
}

/// Flags of `tossnet export-recording`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// Simulated dataset directory.
    #[arg(long)]
    data: PathBuf,
    /// Output session directory (must not exist).
    #[arg(long)]
    out: PathBuf,
    /// The RTDE dialect: ur_rtde (comma-separated, repeated rows) or record.py (spaces).
    #[arg(long, default_value = "ur_rtde", value_parser = ["ur_rtde", "record.py"])]
    robot_format: String,
    /// Motive's export frame rate [Hz].
    #[arg(long, default_value_t = 240.0)]
    mocap_rate: f64,
    /// Motive's length unit.
    #[arg(long, default_value = "Millimeters", value_parser = ["Millimeters", "Meters"])]
    mocap_units: String,
    /// Fraction of F/T records dropped (UDP losses).
    #[arg(long, default_value_t = 0.002)]
    ft_drop_rate: f64,
    /// Fraction of motion-capture frames occluded in flight (above 0, every fifth flight also
    /// loses 60 ms).
    #[arg(long, default_value_t = 0.01)]
    occlusion_rate: f64,
    /// Seed of the drops, repeats and occlusions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Run `tossnet export-recording`.
pub fn run_export(ctx: &Ctx, a: ExportArgs) -> Result<()> {
    for (flag, v) in [
        ("--ft-drop-rate", a.ft_drop_rate),
        ("--occlusion-rate", a.occlusion_rate),
    ] {
        if !(0.0..=0.5).contains(&v) {
            anyhow::bail!("{flag}: {v} is not a fraction in 0..=0.5");
        }
    }
    if !(a.mocap_rate.is_finite() && a.mocap_rate >= 30.0) {
        anyhow::bail!(
            "--mocap-rate: {} Hz is not a rate of at least 30 Hz",
            a.mocap_rate
        );
    }
    let o = ExportOptions {
        seed: a.seed,
        robot_dialect: match a.robot_format.as_str() {
            "record.py" => RtdeDialect::RecordPy,
            _ => RtdeDialect::UrRtde,
        },
        mocap_rate_hz: a.mocap_rate,
        mocap_units: a.mocap_units,
        ft_drop_rate: a.ft_drop_rate,
        mocap_occlusion_rate: a.occlusion_rate,
        mocap_occlusion_bursts: a.occlusion_rate > 0.0,
        ..ExportOptions::default()
    };
    let e = export_recording(&a.data, &a.out, &ctx.library()?, &o)?;
    println!(
        "{} tosses → {} ({} F/T records dropped, {} robot rows repeated, {} of {} motion-capture frames occluded)",
        e.tosses,
        a.out.display(),
        e.ft_dropped,
        e.robot_repeated,
        e.mocap_occluded,
        e.mocap_frames
    );
    println!(
        "import it: tossnet import --robot {0}/robot.csv --ft {0}/ft.csv --mocap {0}/mocap.csv --gripper {0}/gripper.csv --config {0}/import.toml --out DIR",
        a.out.display()
    );
    Ok(())
}
