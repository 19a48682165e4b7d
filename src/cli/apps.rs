//! What `tossnet juggle` and `tossnet pitch` share: the predictors named on the command line,
//! the objects, the output directory (written whole at the end, so a failure leaves none) and
//! their plots.

use super::figures::{both, e};
use anyhow::{bail, Result};
use clap::builder::PossibleValuesParser;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use tossnet_apps::predictor::Predictor;
use tossnet_model::report::eval::PhysicsBaseline;
use tossnet_sim::names::Named;

/// Series colours (tab10).
const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Who predicts (`--run` and `--predictor`, any number of each).
#[derive(clap::Args)]
pub struct Predictors {
    /// A trained run directory (any model); repeat for several.
    #[arg(long = "run")]
    pub runs: Vec<PathBuf>,
    /// A physics baseline, or `truth` (the recorded flight: checks the application's own
    /// physics); repeat for several.
    #[arg(long = "predictor", value_parser = predictor_names())]
    pub predictors: Vec<String>,
    /// A calibrated deep ensemble (the ensemble.json `tossnet ensemble` writes): its mean
    /// flight, with its σ; repeat for several.
    #[arg(long = "ensemble")]
    pub ensembles: Vec<PathBuf>,
}

fn predictor_names() -> PossibleValuesParser {
    let mut names: Vec<&'static str> = PhysicsBaseline::ALL.iter().map(|b| b.name()).collect();
    names.push("truth");
    PossibleValuesParser::new(names)
}

impl Predictors {
    /// Load them (runs first, in order).
    pub fn load(&self) -> Result<Vec<Predictor>> {
        let mut out = Vec::new();
        for r in &self.runs {
            out.push(Predictor::run(r)?);
        }
        for p in &self.predictors {
            out.push(match p.as_str() {
                "truth" => Predictor::Truth,
                name => Predictor::Baseline(
                    PhysicsBaseline::parse(name).expect("a possible value of the parser"),
                ),
            });
        }
        for f in &self.ensembles {
            out.push(Predictor::Ensemble(
                tossnet_apps::uncertainty::Ensemble::from_file(f)?,
            ));
        }
        if out.is_empty() {
            bail!("--run / --predictor / --ensemble: name at least one predictor");
        }
        Ok(out)
    }
}

/// The trials' seed, the simulator and the worker pool (`juggle` and `pitch`).
#[derive(clap::Args)]
pub struct Trials {
    /// Seed of the tosses and grasps.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulator configuration (TOML; missing fields take defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The tossing arm.
    #[command(flatten)]
    pub robot: super::RobotArgs,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Take each object's verified grasps from this dataset (matched by name) instead of
    /// sampling them: the grasps a run was trained on, which its recall prior recognizes.
    #[arg(long, value_name = "DATA")]
    pub grasps_from: Option<PathBuf>,
}

impl Trials {
    /// `scene` with the grasps of `--grasps-from`, if given.
    pub fn grasps(&self, scene: tossnet_apps::scene::Scene) -> Result<tossnet_apps::scene::Scene> {
        let Some(dir) = &self.grasps_from else {
            return Ok(scene);
        };
        let m = tossnet_data::Manifest::load(dir)?;
        let source = dir.join("manifest.json");
        Ok(scene.with_grasps_of(&m.grasp_sets, &source.display().to_string())?)
    }
}

/// The objects named by `--object` (or `default` when none is), from the library: their names
/// and specs.
pub fn objects(
    ctx: &super::Ctx,
    names: &[String],
    default: &[&str],
) -> Result<(Vec<String>, Vec<tossnet_sim::object::ObjectSpec>)> {
    let names: Vec<String> = if names.is_empty() {
        default.iter().map(|s| s.to_string()).collect()
    } else {
        names.to_vec()
    };
    let lib = ctx.library()?;
    let specs = names
        .iter()
        .map(|n| lib.get(n).cloned())
        .collect::<Result<Vec<_>, _>>()?;
    Ok((names, specs))
}

/// The output directory: refused if it holds files already (a run is written whole).
pub fn fresh_out(out: &Path) -> Result<()> {
    if out.exists() && std::fs::read_dir(out)?.next().is_some() {
        bail!(
            "{}: exists and is not empty; choose another --out",
            out.display()
        );
    }
    Ok(())
}

/// Write `files` (name, bytes) into `out`, created now.
pub fn write_all(out: &Path, files: &[(&str, Vec<u8>)]) -> Result<()> {
    std::fs::create_dir_all(out)?;
    for (name, bytes) in files {
        tossnet_data::dataset::write_atomic(&out.join(name), bytes)?;
    }
    Ok(())
}

/// Lines (x, y) per named series, in one chart, as PNG and SVG at `stem`.
pub fn line_chart(
    stem: &Path,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(String, Vec<(f64, f64)>)],
    y_range: Option<(f64, f64)>,
) -> Result<Vec<PathBuf>> {
    both(
        stem,
        (800, 500),
        &|r| draw_lines(r, title, x_desc, y_desc, series, y_range),
        &|r| draw_lines(r, title, x_desc, y_desc, series, y_range),
    )
}

fn draw_lines<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    series: &[(String, Vec<(f64, f64)>)],
    y_range: Option<(f64, f64)>,
) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let pts = series.iter().flat_map(|s| s.1.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if let Some((a, b)) = y_range {
        (y0, y1) = (a, b);
    }
    let (xp, yp) = ((x1 - x0).max(1e-9) * 0.03, (y1 - y0).max(1e-9) * 0.05);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0 - xp..x1 + xp, y0 - yp..y1 + yp)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(e)?;
    for (k, (name, pts)) in series.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(e)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// A new scratch directory for plots (they move into `--out` when everything is done).
pub fn scratch_dir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!(
        "tossnet-plots-{}-{}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0)
    ));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

/// Grouped bars: one group per category, one bar per series (values in %), PNG and SVG.
pub fn bar_chart(
    stem: &Path,
    title: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<Vec<PathBuf>> {
    both(
        stem,
        (900, 500),
        &|r| draw_bars(r, title, categories, series),
        &|r| draw_bars(r, title, categories, series),
    )
}

fn draw_bars<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let n = categories.len().max(1) as f64;
    let k = series.len().max(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..n, 0.0..105.0)
        .map_err(e)?;
    let cats = categories.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(categories.len() * 2 + 1)
        .x_label_formatter(&move |x| {
            let i = x.floor() as usize;
            if (x - i as f64 - 0.5).abs() < 0.26 {
                cats.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc("success [%]")
        .draw()
        .map_err(e)?;
    for (s, (name, values)) in series.iter().enumerate() {
        let c = COLORS[s % COLORS.len()];
        let w = 0.8 / k;
        chart
            .draw_series(values.iter().enumerate().map(|(i, &v)| {
                let x0 = i as f64 + 0.1 + s as f64 * w;
                Rectangle::new([(x0, 0.0), (x0 + w * 0.9, v)], c.filled())
            }))
            .map_err(e)?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Side views of pitches: (label, cup base, predicted path, executed path), distance from the
/// base axis against height [m], the cup drawn at its place.
pub type SideView = (String, [f64; 3], Vec<[f64; 3]>, Vec<[f64; 3]>);

/// Draw `views` (up to four) in a 2 × 2 grid, PNG and SVG.
pub fn side_views(
    stem: &Path,
    views: &[SideView],
    cup_radius_m: f64,
    cup_height_m: f64,
) -> Result<Vec<PathBuf>> {
    both(
        stem,
        (1000, 800),
        &|r| draw_side_views(r, views, cup_radius_m, cup_height_m),
        &|r| draw_side_views(r, views, cup_radius_m, cup_height_m),
    )
}

fn draw_side_views<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    views: &[SideView],
    r_cup: f64,
    h_cup: f64,
) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let panels = root.split_evenly((2, 2));
    for (panel, (label, cup, pred, exec)) in panels.iter().zip(views) {
        // Horizontal coordinate: distance along the cup's azimuth.
        let az = cup[1].atan2(cup[0]);
        let (ca, sa) = (az.cos(), az.sin());
        let h = |p: &[f64; 3]| p[0] * ca + p[1] * sa;
        let all = pred.iter().chain(exec.iter());
        let (mut x0, mut x1, mut z0, mut z1) =
            (h(cup) - 0.1, h(cup) + 0.1, cup[2] - 0.02, cup[2] + 0.2);
        for p in all {
            x0 = x0.min(h(p));
            x1 = x1.max(h(p));
            z0 = z0.min(p[2]);
            z1 = z1.max(p[2]);
        }
        let mut chart = ChartBuilder::on(panel)
            .caption(label, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(x0 - 0.02..x1 + 0.02, z0 - 0.02..z1 + 0.02)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("distance along the cup's azimuth [m]")
            .y_desc("height [m]")
            .draw()
            .map_err(e)?;
        let (c0, c1) = (COLORS[0], COLORS[1]);
        chart
            .draw_series(LineSeries::new(
                exec.iter().map(|p| (h(p), p[2])),
                c0.stroke_width(2),
            ))
            .map_err(e)?
            .label("executed (true)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c0.stroke_width(2)));
        chart
            .draw_series(
                pred.iter()
                    .map(|p| Circle::new((h(p), p[2]), 2, c1.filled())),
            )
            .map_err(e)?
            .label("predicted (mocked throw)")
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, c1.filled()));
        let (cx, cz) = (h(cup), cup[2]);
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![
                    (cx - r_cup, cz + h_cup),
                    (cx - r_cup, cz),
                    (cx + r_cup, cz),
                    (cx + r_cup, cz + h_cup),
                ],
                BLACK.stroke_width(2),
            )))
            .map_err(e)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}
