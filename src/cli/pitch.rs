//! `tossnet pitch`: precise pitching into a 7 cm cup in simulation (paper Fig. 16), open and
//! closed loop, scored by rapier landings.

use super::apps::{
    bar_chart, fresh_out, objects, scratch_dir, side_views, write_all, Predictors, SideView, Trials,
};
use super::{named, Ctx};
use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use tossnet_apps::pitch::{pitch, PitchConfig, Search};
use tossnet_apps::scene::Scene;
use tossnet_data::Preset;

/// The unseen objects closest to Fig. 16's five: (a) a mechanical assembly, (b) a bottle,
/// (c) a spray bottle, (d) a 7 cm ball, (e) a toy brick. (The flask, 60 × 40 mm across, has a
/// 72 mm diagonal: it cannot pass a 70 mm rim at all.)
pub const FIG16_OBJECTS: [&str; 5] = [
    "u_bracket_aluminium",
    "capsule_aluminium",
    "cylinder_rubber",
    "ball_oak",
    "cuboid_aluminium",
];

/// Flags of `tossnet pitch`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    predictors: Predictors,
    /// Object to pitch; repeat for several. Default: the unseen objects standing in for
    /// Fig. 16's five (u_bracket_aluminium, capsule_aluminium, cylinder_rubber, ball_oak,
    /// cuboid_aluminium).
    #[arg(long = "object", id = "object")]
    object_names: Vec<String>,
    /// Trials per object.
    #[arg(long, default_value_t = 20)]
    trials: usize,
    /// Search; repeat for several (each executes its own result). Default: all four
    /// (bisection, nelder-mead, fit, land).
    #[arg(long = "search", value_parser = named::<Search>())]
    searches: Vec<Search>,
    /// Most mocked throws per search (per Nelder–Mead for `fit` and `land`).
    #[arg(long, default_value_t = 30)]
    max_mocked: usize,
    /// `fit`: hand rolls screened, evenly spaced over the full turn.
    #[arg(long, default_value_t = 8)]
    fit_rolls: usize,
    /// `fit`: how many of the narrowest rolls get a Nelder–Mead.
    #[arg(long, default_value_t = 3)]
    fit_tries: usize,
    /// `fit`: also screen every roll with the hand tilted by ± this about its own x axis
    /// [rad]; 0: rolls only.
    #[arg(long, default_value_t = 0.3)]
    fit_tilt_rad: f64,
    /// `land`: the arm's speed errors each candidate's landing is simulated at, in units of
    /// --exec-speed-sigma (comma-separated).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_values_t = [0.0, -1.0, 1.0])]
    land_sigmas: Vec<f64>,
    /// `land`: how many of the narrowest orientations get a Nelder–Mead.
    #[arg(long, default_value_t = 6)]
    land_tries: usize,
    /// `land`: candidates predicted within this of the cup's axis get their landing
    /// simulated [m].
    #[arg(long, default_value_t = 0.01)]
    land_check_m: f64,
    /// Closed loop: release instants within ± this of the planned one [s]; 0 turns it off.
    #[arg(long, default_value_t = 0.03)]
    window_s: f64,
    /// Closed loop: the period at which the release can be commanded [s] (the robot
    /// stream's, 500 Hz).
    #[arg(long, default_value_t = 0.002)]
    closed_step_s: f64,
    /// Relative standard deviation of the executed release speed (the arm's tracking error).
    #[arg(long, default_value_t = 0.01)]
    exec_speed_sigma: f64,
    /// Inner diameter of the cup [m].
    #[arg(long, default_value_t = 0.07)]
    cup_diameter_m: f64,
    /// Height of the cup [m].
    #[arg(long, default_value_t = 0.08)]
    cup_height_m: f64,
    /// Reject candidates whose predicted 2σ disc at the rim leaves the cup (ensembles only);
    /// a trial with none left is declined.
    #[arg(long)]
    sigma_reject: bool,
    #[command(flatten)]
    trials_of: Trials,
    /// Output directory (must not exist or be empty): report.json, pitches.csv, summary.md,
    /// success.png/svg, trajectories.png/svg.
    #[arg(long)]
    out: PathBuf,
}

/// Run `tossnet pitch`.
pub fn run(ctx: &Ctx, a: Args) -> Result<()> {
    fresh_out(&a.out)?;
    let (names, objects) = objects(ctx, &a.object_names, &FIG16_OBJECTS)?;
    let mut cfg = PitchConfig {
        trials_per_object: a.trials,
        seed: a.trials_of.seed,
        max_mocked: a.max_mocked,
        window_s: a.window_s,
        closed_step_s: a.closed_step_s,
        exec_speed_sigma: a.exec_speed_sigma,
        sigma_reject: a.sigma_reject,
        fit_rolls_rad: (0..a.fit_rolls)
            .map(|k| std::f64::consts::TAU * k as f64 / a.fit_rolls as f64)
            .collect(),
        fit_tries: a.fit_tries,
        land_sigmas: a.land_sigmas.clone(),
        land_check_m: a.land_check_m,
        land_tries: a.land_tries,
        fit_tilts_rad: if a.fit_tilt_rad == 0.0 {
            vec![0.0]
        } else {
            vec![0.0, a.fit_tilt_rad, -a.fit_tilt_rad]
        },
        ..PitchConfig::default()
    };
    if !(a.fit_tilt_rad.is_finite() && a.fit_tilt_rad.abs() < 1.0) {
        anyhow::bail!("--fit-tilt-rad: {} is not in (-1, 1)", a.fit_tilt_rad);
    }
    if a.fit_rolls == 0 || a.fit_tries == 0 || a.land_tries == 0 {
        anyhow::bail!("--fit-rolls, --fit-tries and --land-tries: at least 1");
    }
    if !a.searches.is_empty() {
        cfg.searches = a.searches.clone();
    }
    cfg.cup.inner_diameter_m = a.cup_diameter_m;
    cfg.cup.height_m = a.cup_height_m;
    cfg.cup.validate().map_err(anyhow::Error::msg)?;
    if a.land_sigmas.is_empty()
        || a.land_sigmas
            .iter()
            .any(|k| !(k.is_finite() && k.abs() <= 5.0))
    {
        anyhow::bail!(
            "--land-sigmas: {:?}: one to several numbers within ±5",
            a.land_sigmas
        );
    }
    if !(a.land_check_m.is_finite() && a.land_check_m > 0.0) {
        anyhow::bail!("--land-check-m: {} is not positive", a.land_check_m);
    }
    for (name, v) in [
        ("--window-s", a.window_s),
        ("--exec-speed-sigma", a.exec_speed_sigma),
    ] {
        if !(v.is_finite() && (0.0..0.5).contains(&v)) {
            anyhow::bail!("{name}: {v} is not in [0, 0.5)");
        }
    }
    if !(a.closed_step_s.is_finite() && a.closed_step_s > 0.0 && a.closed_step_s <= 0.05) {
        anyhow::bail!("--closed-step-s: {} is not in (0, 0.05]", a.closed_step_s);
    }
    let predictors = a.predictors.load()?;
    let scene = a.trials_of.grasps(Scene::new(
        super::sim_config_with_robot(&a.trials_of.config, &a.trials_of.robot)?,
        objects,
        Preset::Unseen,
        a.trials_of.seed,
    )?)?;
    let bar = ProgressBar::new((a.trials * names.len()) as u64);
    bar.set_style(ProgressStyle::with_template(
        "pitching [{bar:40}] {pos}/{len} trials eta {eta}",
    )?);
    let report = super::pool(a.trials_of.threads)?
        .install(|| pitch(&scene, &predictors, &cfg, &|| bar.inc(1)))?;
    bar.finish_and_clear();
    let table = report.markdown();
    print!("{table}");
    let mut walls: Vec<f64> = report.pitches.iter().map(|p| p.wall_s).collect();
    walls.sort_by(f64::total_cmp);
    println!(
        "median wall time per search and its executions: {:.2} s (one thread)",
        walls.get(walls.len() / 2).copied().unwrap_or(f64::NAN)
    );
    let mut csv = String::from(
        "object,trial,predictor,search,mocked_throws,converged,exec_speed_error,open_predicted_miss_m,open_predicted_clearance_m,open_predicted_landings_inside,open_inside,open_entry_offset_m,closed_release_s,closed_inside,closed_entry_offset_m,open_reason\n",
    );
    let f = |v: Option<f64>| v.map(|x| format!("{x:.6e}")).unwrap_or_default();
    for p in &report.pitches {
        csv += &format!(
            "{},{},{},{},{},{},{:.5},{:.6e},{},{},{},{},{},{},{},\"{}\"\n",
            p.object,
            p.trial,
            p.predictor,
            p.search,
            p.mocked_throws,
            p.converged,
            p.exec_speed_error,
            p.open.predicted_miss_m,
            f(p.open.predicted_clearance_m),
            p.open
                .predicted_landings
                .map(|[i, n]| format!("{i}/{n}"))
                .unwrap_or_default(),
            p.open.inside,
            f(p.open.entry_offset_m),
            p.closed
                .as_ref()
                .map(|c| format!("{:.3}", c.release_s))
                .unwrap_or_default(),
            p.closed
                .as_ref()
                .map(|c| c.inside.to_string())
                .unwrap_or_default(),
            f(p.closed.as_ref().and_then(|c| c.entry_offset_m)),
            p.open.reason.replace('"', "'"),
        );
    }
    let scratch = scratch_dir()?;
    super::figures::register_font()?;
    // Success by object: the last search (the better one by default), open loop.
    let search = cfg.searches.last().expect("at least one").name();
    let series: Vec<(String, Vec<f64>)> = predictors
        .iter()
        .map(|p| {
            let v = names
                .iter()
                .map(|o| {
                    report
                        .rates
                        .iter()
                        .find(|r| r.predictor == p.name() && r.search == search && &r.object == o)
                        .map(|r| 100.0 * r.open_inside as f64 / r.trials.max(1) as f64)
                        .unwrap_or(0.0)
                })
                .collect();
            (p.name(), v)
        })
        .collect();
    bar_chart(
        &scratch.join("success"),
        &format!(
            "Pitching into a {:.1} cm cup, open loop ({search})",
            100.0 * a.cup_diameter_m
        ),
        &names,
        &series,
    )?;
    let views: Vec<SideView> = report
        .pitches
        .iter()
        .filter_map(|p| {
            let t = p.trace.as_ref()?;
            Some((
                format!(
                    "{} #{} {} {}: {}",
                    p.object,
                    p.trial,
                    p.predictor,
                    p.search,
                    if p.open.inside { "in" } else { "out" }
                ),
                t.cup_base,
                t.predicted.clone(),
                t.executed.clone(),
            ))
        })
        .take(4)
        .collect();
    side_views(
        &scratch.join("trajectories"),
        &views,
        cfg.cup.inner_radius_m(),
        cfg.cup.height_m,
    )?;
    let mut files: Vec<(&str, Vec<u8>)> = vec![
        ("report.json", serde_json::to_vec_pretty(&report)?),
        ("pitches.csv", csv.into_bytes()),
        ("summary.md", table.into_bytes()),
    ];
    for p in [
        "success.png",
        "success.svg",
        "trajectories.png",
        "trajectories.svg",
    ] {
        files.push((p, std::fs::read(scratch.join(p))?));
    }
    std::fs::remove_dir_all(&scratch).ok();
    write_all(&a.out, &files)?;
    println!("wrote {}", a.out.display());
    Ok(())
}
