//! `tossnet figures`: the paper's Fig. 14 (learning curves of the four variants) and Fig. 13
//! (predicted vs true trajectory of one toss: 3-D path and per-axis plots), as PNG and SVG.

use anyhow::{anyhow, bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::Preset;
use tossnet_model::baseline::{ballistic, truth, Trajectory};
use tossnet_model::nn::model::Variant;
use tossnet_model::predict::realtime::Waypoint;
use tossnet_model::predict::run::Run;
use tossnet_model::report;
use tossnet_model::train::{ModelKind, RunDir};

/// The bundled font (DejaVu Sans Mono, license in assets/fonts), so PNG text needs no system
/// fonts.
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSansMono.ttf");

pub(crate) fn register_font() -> Result<()> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| anyhow!("assets/fonts/DejaVuSansMono.ttf: not a usable font"))
}

pub(crate) const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),  // r-TossNet: blue, as in the paper
    RGBColor(255, 127, 14),  // ft-TossNet: orange
    RGBColor(227, 119, 194), // TossNet: pink
    RGBColor(44, 160, 44),   // syn-TossNet: green
];

/// Draw with `draw` into `stem.png` and `stem.svg` (each written to a temporary file, then
/// renamed, so a failure leaves no partial figure).
pub(crate) fn both(
    stem: &Path,
    size: (u32, u32),
    draw: &dyn Fn(DrawingArea<BitMapBackend, Shift>) -> Result<()>,
    draw_svg: &dyn Fn(DrawingArea<SVGBackend, Shift>) -> Result<()>,
) -> Result<Vec<PathBuf>> {
    let png = stem.with_extension("png");
    let tmp = stem.with_extension("partial.png");
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        draw(root)?;
    }
    std::fs::rename(&tmp, &png).map_err(|e| anyhow!("{}: {e}", png.display()))?;
    let svg = stem.with_extension("svg");
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        draw_svg(root)?;
    }
    tossnet_data::dataset::write_atomic(&svg, text.as_bytes())?;
    Ok(vec![png, svg])
}

pub(crate) fn e<E: std::fmt::Debug>(err: E) -> anyhow::Error {
    anyhow!("drawing failed: {err:?}")
}

/// A learning curve: variant name, colour index, (epoch, mean, std) points.
type Curve = (String, usize, Vec<(f64, f64, f64)>);

fn curves<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    set: &str,
    series: &[Curve],
) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let max_epoch = series
        .iter()
        .flat_map(|s| s.2.iter().map(|p| p.0))
        .fold(1.0, f64::max);
    let lo = series
        .iter()
        .flat_map(|s| s.2.iter().map(|p| p.1 - p.2))
        .fold(f64::INFINITY, f64::min)
        .max(0.0);
    let hi = series
        .iter()
        .flat_map(|s| s.2.iter().map(|p| p.1 + p.2))
        .fold(0.0, f64::max);
    let pad = (hi - lo).max(1e-9) * 0.05;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Learning curves on {set} (validation loss, Eq. 4)"),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(1.0..max_epoch.max(2.0), (lo - pad).max(0.0)..hi + pad)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("validation loss (normalized)")
        .draw()
        .map_err(e)?;
    for (name, k, pts) in series {
        let c = COLORS[*k];
        if pts.iter().any(|p| p.2 > 0.0) {
            // Shaded ±1 std across folds, like the paper's Fig. 14.
            let mut band: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1 + p.2)).collect();
            band.extend(pts.iter().rev().map(|p| (p.0, (p.1 - p.2).max(lo))));
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(0.2).filled())))
                .map_err(e)?;
        }
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.0, p.1)),
                c.stroke_width(2),
            ))
            .map_err(e)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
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

/// Fig. 13 panels: 3-D path, then x, y, z and the rotation vector's components against time.
fn trajectory<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    t_s: &[f32],
    lines: &[(&str, RGBColor, &Trajectory)],
    valid: &[bool],
) -> Result<()> {
    root.fill(&WHITE).map_err(e)?;
    let (top, body) = root.split_vertically(36);
    top.titled(title, ("sans-serif", 18)).map_err(e)?;
    let areas = body.split_evenly((2, 4));
    let n = valid.iter().take_while(|v| **v).count().max(2);
    let range = |f: &dyn Fn(&Waypoint) -> f64| {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, _, tr) in lines {
            for w in tr.iter().take(n) {
                lo = lo.min(f(w));
                hi = hi.max(f(w));
            }
        }
        let pad = ((hi - lo) * 0.08).max(1e-3);
        (lo - pad)..(hi + pad)
    };
    // 3-D path (vertical axis: world z), equal spans so the shape is true.
    {
        let r3 = [range(&|w| w.0.x), range(&|w| w.0.y), range(&|w| w.0.z)];
        let half = r3.iter().map(|r| r.end - r.start).fold(0.0, f64::max) / 2.0;
        let eq = |k: usize| {
            let mid = (r3[k].start + r3[k].end) / 2.0;
            mid - half..mid + half
        };
        let mut chart = ChartBuilder::on(&areas[0])
            .caption("CoM path (world, equal axes) [m]", ("sans-serif", 14))
            .margin(6)
            .build_cartesian_3d(eq(0), eq(2), eq(1))
            .map_err(e)?;
        chart
            .configure_axes()
            .x_labels(3)
            .y_labels(3)
            .z_labels(3)
            .draw()
            .map_err(e)?;
        for (name, c, tr) in lines {
            chart
                .draw_series(LineSeries::new(
                    tr.iter().take(n).map(|w| (w.0.x, w.0.z, w.0.y)),
                    c.stroke_width(2),
                ))
                .map_err(e)?
                .label(*name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .draw()
            .map_err(e)?;
    }
    type Get = fn(&Waypoint) -> f64;
    let panels: [(usize, &str, Get); 6] = [
        (1, "x [m]", |w| w.0.x),
        (2, "y [m]", |w| w.0.y),
        (3, "z [m]", |w| w.0.z),
        (5, "rotvec x [rad]", |w| w.1.x),
        (6, "rotvec y [rad]", |w| w.1.y),
        (7, "rotvec z [rad]", |w| w.1.z),
    ];
    let t_hi = t_s[n - 1] as f64;
    for (a, label, get) in panels {
        let mut chart = ChartBuilder::on(&areas[a])
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(52)
            .build_cartesian_2d(0.0..t_hi, range(&|w| get(w)))
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc(label)
            .x_labels(4)
            .y_labels(5)
            .draw()
            .map_err(e)?;
        for (_, c, tr) in lines {
            chart
                .draw_series(LineSeries::new(
                    t_s.iter()
                        .zip(tr.iter())
                        .take(n)
                        .map(|(t, w)| (*t as f64, get(w))),
                    c.stroke_width(2),
                ))
                .map_err(e)?;
        }
    }
    let font = ("sans-serif", 13).into_font().color(&BLACK);
    for (k, line) in [
        "black: the simulated flight (truth)",
        "colours: trained models; brown:",
        "  Analytical (nominal grasp)",
        "grey: ballistic guess from the",
        "      end-effector release state",
        "3-D plot: vertical axis is world z",
    ]
    .iter()
    .enumerate()
    {
        areas[4]
            .draw_text(line, &font, (10, 20 + 20 * k as i32))
            .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

/// Flags of `tossnet figures`.
#[derive(clap::Args)]
pub struct Args {
    /// Directory of run directories (as for `report`).
    #[arg(long)]
    runs: PathBuf,
    /// The dataset the runs were trained on.
    #[arg(long)]
    data: PathBuf,
    /// Dataset name in the run names ({set}-tossnet, …).
    #[arg(long, default_value = "O_s", value_parser = crate::cli::simulated_preset())]
    set: Preset,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    /// Test-split toss (row) for Fig. 13.
    #[arg(long, default_value_t = 0)]
    toss: usize,
}

/// Run `tossnet figures`: Fig. 14 (learning curves of the variants) and Fig. 13 (predicted vs
/// true trajectory of one test toss) as PNG and SVG.
pub fn run(a: Args) -> Result<()> {
    let (runs, data, out, toss) = (&a.runs, &a.data, &a.out, a.toss);
    let set = a.set.name();
    register_font()?;
    std::fs::create_dir_all(out).map_err(|e| anyhow!("{}: {e}", out.display()))?;
    let mut written = Vec::new();
    // Fig. 14: learning curves of whichever variants ran.
    let mut series = Vec::new();
    // The four variants of Fig. 14 (phys-TossNet, the last ablation row, is not in the paper).
    for (k, (model, name)) in report::VARIANTS[..4].iter().enumerate() {
        let run = report::run_dir(runs, a.set, *model);
        if RunDir::new(&run).state().exists() || !report::fold_dirs(&run).is_empty() {
            series.push((name.to_string(), k, report::learning_curve(&run)?));
        }
    }
    if series.is_empty() {
        bail!(
            "--runs: no {set}-<variant> runs with a state.json under {}",
            runs.display()
        );
    }
    let stem = out.join("fig14_learning_curves");
    written.extend(both(
        &stem,
        (900, 600),
        &|r| curves(r, set, &series),
        &|r| curves(r, set, &series),
    )?);
    // Fig. 13: one toss of the test split, TossNet (and syn-TossNet if trained) vs truth and
    // the ballistic guess from the end-effector release state.
    let d = TossData::load(data, Subset::Test)?;
    if toss >= d.len() {
        bail!(
            "--toss: {toss} is not below the {} test tosses of {}",
            d.len(),
            data.display()
        );
    }
    let (true_traj, valid) = truth(&d, toss);
    let ball = ballistic(
        d.robot_t_s().row(toss),
        d.robot_pose().row(toss),
        d.robot_twist().row(toss),
        &d.traj_t_s,
    );
    let mut preds = Vec::new();
    for (variant, name, c) in [
        (Variant::TossNet, "TossNet", COLORS[2]),
        (Variant::SynTossNet, "syn-TossNet", COLORS[3]),
    ] {
        let mut run = report::run_dir(runs, a.set, ModelKind::Net(variant));
        if let Some(f) = report::fold_dirs(&run).first() {
            run = f.clone();
        }
        if RunDir::new(&run).config().exists() {
            let p = Run::load(&run)?.predict(&d)?;
            preds.push((
                name,
                c,
                p.into_iter().nth(toss).expect("toss index checked"),
            ));
        }
    }
    let mut lines: Vec<(&str, RGBColor, &Trajectory)> = vec![("truth", BLACK, &true_traj)];
    lines.extend(preds.iter().map(|(n, c, p)| (*n, *c, p)));
    let analytical = tossnet_model::baseline::analytical(&d, toss);
    lines.push(("Analytical", RGBColor(140, 86, 75), &analytical));
    lines.push(("ballistic", RGBColor(150, 150, 150), &ball));
    let object = d.object_id().row(toss)[0];
    let title = format!(
        "{set} test toss {} (object id {object}): predicted vs true trajectory",
        d.indices[toss]
    );
    let stem = out.join("fig13_trajectory");
    written.extend(both(
        &stem,
        (1400, 720),
        &|r| trajectory(r, &title, &d.traj_t_s, &lines, &valid),
        &|r| trajectory(r, &title, &d.traj_t_s, &lines, &valid),
    )?);
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(())
}
