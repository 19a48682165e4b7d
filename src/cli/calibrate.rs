//! `tossnet calibrate-tool` and `tossnet export-excitation`: the gripper's inertial parameters
//! and the F/T zero offset from an excitation motion, and a simulated excitation session.

use anyhow::Result;
use std::path::PathBuf;
use tossnet_real::calibrate::excitation::{Excitation, SessionOptions};
use tossnet_real::calibrate::{calibrate_tool, export_excitation, ExcitationFiles};
use tossnet_real::config::ImportConfig;

/// Flags of `tossnet calibrate-tool`.
#[derive(clap::Args)]
pub struct Args {
    /// UR RTDE recording of the excitation (record.py or ur_rtde CSV), no object held.
    #[arg(long)]
    robot: PathBuf,
    /// ATI Net F/T log of the same session.
    #[arg(long)]
    ft: PathBuf,
    /// Import configuration (robot description, the F/T clock and counts).
    #[arg(long)]
    config: PathBuf,
    /// Output directory (must not exist): robot.toml, import.toml, calibration.json.
    #[arg(long)]
    out: PathBuf,
}

/// Run `tossnet calibrate-tool`.
pub fn run(a: Args) -> Result<()> {
    let cfg = ImportConfig::load(&a.config)?;
    let files = ExcitationFiles {
        robot: a.robot,
        ft: a.ft,
    };
    let c = calibrate_tool(&files, &cfg, &a.out)?;
    let t = &c.tool;
    let mm = |x: [f64; 3]| x.map(|v| format!("{:.3}", 1e3 * v)).join(", ");
    println!(
        "gripper mass {:.2} ± {:.2} g; CoM in the sensor frame [{}] ± [{}] mm",
        1e3 * t.mass_kg,
        1e3 * c.mass_std_kg,
        mm(t.com_in_sensor_m),
        mm(c.com_std_m)
    );
    println!(
        "inertia about the CoM (xx yy zz xy xz yz) [{}] ± [{}] kg·m²{}",
        t.inertia_com_kg_m2.map(|v| format!("{v:.3e}")).join(" "),
        c.inertia_std_kg_m2.map(|v| format!("{v:.1e}")).join(" "),
        if c.physically_consistent {
            ""
        } else {
            " (not physically consistent: excite the wrist faster)"
        }
    );
    println!(
        "F/T zero offset [{}] N, [{}] N·m; residual RMS [{}]; condition {:.1}; {} windows over {:.1} s ({} skipped at gaps), {} F/T records dropped, {} flagged",
        c.bias[..3].iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "),
        c.bias[3..].iter().map(|v| format!("{v:.5}")).collect::<Vec<_>>().join(", "),
        c.residual_rms.map(|v| format!("{v:.4}")).join(" "),
        c.condition,
        c.centres,
        c.duration_s,
        c.centres_skipped,
        c.ft_dropped,
        c.ft_flagged
    );
    println!(
        "wrote {} (use its import.toml with `tossnet import`; its robot.toml is the robot description)",
        a.out.display()
    );
    Ok(())
}

/// Flags of `tossnet export-excitation`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// Robot description (simulator TOML) whose gripper — `robot.gripper_identified` if set —
    /// the simulated sensor feels. Default: the built-in UR5 set-up.
    #[arg(long)]
    robot_description: Option<PathBuf>,
    /// Output session directory (must not exist).
    #[arg(long)]
    out: PathBuf,
    /// Length of the motion [s].
    #[arg(long, default_value_t = 40.0)]
    duration: f64,
    /// Seed of noise, jitter, drops and the sensor's zero offset.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Run `tossnet export-excitation`.
pub fn run_export(a: ExportArgs) -> Result<()> {
    let sim = super::sim_config(&a.robot_description)?;
    let exc = Excitation {
        duration_s: a.duration,
        ..Default::default()
    };
    if !(a.duration.is_finite() && a.duration >= 4.0 * exc.ramp_s) {
        anyhow::bail!(
            "--duration: {} s is shorter than {} s (four ramps)",
            a.duration,
            4.0 * exc.ramp_s
        );
    }
    let o = SessionOptions {
        seed: a.seed,
        ..Default::default()
    };
    let s = export_excitation(&sim, &exc, &o, &a.out)?;
    println!(
        "{} robot states, {} F/T records ({} dropped) written to {}; the sensor's zero offset was [{}]",
        s.robot.len(),
        s.ft.len(),
        s.ft_dropped,
        a.out.display(),
        s.bias.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}
