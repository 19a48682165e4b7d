//! `tossnet juggle`: blind juggling in simulation (paper Fig. 15), scored by rapier catches.

use super::apps::{fresh_out, line_chart, objects, write_all, Predictors, Trials};
use super::Ctx;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use tossnet_apps::juggle::{juggle, JuggleConfig};
use tossnet_apps::scene::Scene;
use tossnet_data::Preset;
use tossnet_sim::catch::CatcherConfig;

/// Flags of `tossnet juggle`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    predictors: Predictors,
    /// Object to toss; repeat for several (trials cycle through them). Default: bottle (the
    /// paper's).
    #[arg(long = "object", id = "object")]
    object_names: Vec<String>,
    /// Tosses.
    #[arg(long, default_value_t = 200)]
    trials: usize,
    /// Intercept times after release [s], comma-separated (waypoint times, 0.01 s apart).
    #[arg(long, value_delimiter = ',', default_value = "0.3,0.4,0.5,0.6")]
    intercept_s: Vec<f64>,
    /// Also catch with the load-drop policy: the catcher waits for the F/T stream after the
    /// open command (50 ms) and, where the release measurably disturbed the object (its
    /// measured velocity more than this off a clean release's) [m/s], plans on the measured
    /// flight.
    #[arg(long)]
    load_drop_m_s: Option<f64>,
    #[command(flatten)]
    trials_of: Trials,
    /// The catching hand and arm (TOML, the fields of `CatcherConfig`; missing fields take
    /// defaults: docs/applications.md).
    #[arg(long)]
    catcher: Option<PathBuf>,
    /// Output directory (must not exist or be empty): report.json, catches.csv, summary.md,
    /// success.png/svg, miss.png/svg.
    #[arg(long)]
    out: PathBuf,
}

/// Run `tossnet juggle`.
pub fn run(ctx: &Ctx, a: Args) -> Result<()> {
    fresh_out(&a.out)?;
    let (_, objects) = objects(ctx, &a.object_names, &["bottle"])?;
    let catcher: CatcherConfig = match &a.catcher {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
            toml::from_str(&text)
                .map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.message()))?
        }
        None => CatcherConfig::default(),
    };
    catcher.validate().map_err(anyhow::Error::msg)?;
    for t in &a.intercept_s {
        if !(t.is_finite() && *t > 0.0) {
            anyhow::bail!("--intercept-s: {t} is not a time after release");
        }
    }
    if let Some(v) = a.load_drop_m_s {
        if !(v.is_finite() && v > 0.0) {
            anyhow::bail!("--load-drop-m-s: {v} is not a positive speed");
        }
    }
    let predictors = a.predictors.load()?;
    let scene = a.trials_of.grasps(Scene::new(
        super::sim_config_with_robot(&a.trials_of.config, &a.trials_of.robot)?,
        objects,
        Preset::Os,
        a.trials_of.seed,
    )?)?;
    let cfg = JuggleConfig {
        trials: a.trials,
        intercept_s: a.intercept_s.clone(),
        seed: a.trials_of.seed,
        catcher,
        load_drop_m_s: a.load_drop_m_s,
        ..JuggleConfig::default()
    };
    let bar = ProgressBar::new(a.trials as u64);
    bar.set_style(ProgressStyle::with_template(
        "juggling [{bar:40}] {pos}/{len} trials eta {eta}",
    )?);
    let report = super::pool(a.trials_of.threads)?
        .install(|| juggle(&scene, &predictors, &cfg, &|| bar.inc(1)))?;
    bar.finish_and_clear();
    let table = report.markdown();
    print!("{table}");
    println!(
        "median wall time per trial: {:.2} s (one thread)",
        report.wall_s_per_trial
    );
    let mut csv = String::from(
        "trial,object,predictor,policy,intercept_s,sigma_m,miss_m,miss_rad,reachable,caught,reason\n",
    );
    for c in &report.catches {
        csv += &format!(
            "{},{},{},{},{},{},{:.6e},{:.6e},{},{},\"{}\"\n",
            c.trial,
            c.object,
            c.predictor,
            c.policy,
            c.intercept_s,
            c.sigma_m.map(|s| format!("{s:.6e}")).unwrap_or_default(),
            c.miss_m,
            c.miss_rad,
            c.reachable,
            c.caught,
            c.reason.replace('"', "'")
        );
    }
    // Plots into a scratch directory first; everything moves into --out at the end.
    let scratch = super::apps::scratch_dir()?;
    super::figures::register_font()?;
    let names: Vec<String> = predictors.iter().map(|p| p.name()).collect();
    let success: Vec<(String, Vec<(f64, f64)>)> = names
        .iter()
        .flat_map(|n| {
            // One line per predictor, and one more with the load-drop re-plan when it ran.
            [
                ("fixed", n.clone()),
                ("load-drop", format!("{n} (load drop)")),
            ]
            .into_iter()
            .map(|(policy, label)| {
                let pts: Vec<(f64, f64)> = report
                    .rates
                    .iter()
                    .filter(|r| &r.predictor == n && r.policy == policy)
                    .map(|r| (r.intercept_s, 100.0 * r.success))
                    .collect();
                (label, pts)
            })
            .filter(|(_, pts)| !pts.is_empty())
            .collect::<Vec<_>>()
        })
        .collect();
    line_chart(
        &scratch.join("success"),
        "Blind juggling: catches held 0.3 s after the hand stopped",
        "intercept time after release [s]",
        "success [%]",
        &success,
        Some((0.0, 100.0)),
    )?;
    let miss: Vec<(String, Vec<(f64, f64)>)> = names
        .iter()
        .map(|n| {
            let mut m: Vec<f64> = report
                .catches
                .iter()
                .filter(|c| &c.predictor == n && c.policy == "fixed")
                .map(|c| c.miss_m * 1e3)
                .collect();
            m.sort_by(f64::total_cmp);
            let k = m.len().max(1) as f64;
            (
                n.clone(),
                m.iter()
                    .enumerate()
                    .map(|(i, &v)| (v.max(1e-3).log10(), 100.0 * (i + 1) as f64 / k))
                    .collect(),
            )
        })
        .collect();
    line_chart(
        &scratch.join("miss"),
        "Miss distance at the intercept (all intercept times)",
        "log10 miss distance [mm]",
        "cumulative share [%]",
        &miss,
        Some((0.0, 100.0)),
    )?;
    let mut files: Vec<(&str, Vec<u8>)> = vec![
        ("report.json", serde_json::to_vec_pretty(&report)?),
        ("catches.csv", csv.into_bytes()),
        ("summary.md", table.into_bytes()),
    ];
    let plots = ["success.png", "success.svg", "miss.png", "miss.svg"];
    for p in plots {
        files.push((p, std::fs::read(scratch.join(p))?));
    }
    std::fs::remove_dir_all(&scratch).ok();
    write_all(&a.out, &files)?;
    println!("wrote {}", a.out.display());
    Ok(())
}
