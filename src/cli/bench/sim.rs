//! `tossnet bench sim`: dataset generation throughput, and the in-hand phase of one toss beside
//! the PyBullet peer in bench/ (`bench/pybullet_toss.py`, when pybullet is importable).

use crate::cli::{median, pool, Ctx};
use anyhow::{Context, Result};
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_sim::grasp::Grasp;
use tossnet_sim::object::{ObjectSpec, Shape};
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::toss_plan::TossPlan;
use tossnet_sim::robot::tracking::{realize, RealizedMotion};
use tossnet_sim::toss::run_in_hand;
use tossnet_sim::SimConfig;

/// Generation throughput: `reps` O_s datasets of `n` tosses, then the peer comparison.
pub fn run(
    ctx: &Ctx,
    n: usize,
    reps: usize,
    threads: Option<usize>,
    config: &Option<PathBuf>,
) -> Result<()> {
    let lib = ctx.library()?;
    let sim = crate::cli::sim_config(config)?;
    let pool = pool(threads)?;
    let threads = pool.current_num_threads();
    let dir = std::env::temp_dir().join(format!("tossnet-bench-{}", std::process::id()));
    let objs = Preset::Os.objects(&lib)?;
    let (mut totals, mut grasps) = (Vec::new(), Vec::new());
    for r in 0..reps.max(1) {
        // Grasp sampling is a once-per-dataset cost; time it alone, then the whole generation.
        let t0 = Instant::now();
        pool.install(|| tossnet_data::dataset::grasp_sets(&objs, &sim, r as u64))?;
        let g = t0.elapsed().as_secs_f64();
        let out = dir.join(format!("rep{r}"));
        let opts = GenerateOptions::new(Preset::Os, n, &out)
            .with_seed(r as u64)
            .with_sim(sim.clone())
            .with_library(lib.clone());
        let t0 = Instant::now();
        pool.install(|| generate(&opts, &|| {}))?;
        let total = t0.elapsed().as_secs_f64();
        println!(
            "rep {r}: {n} O_s tosses in {total:.2} s incl. {g:.2} s grasp sampling → {:.1} tosses/s",
            n as f64 / (total - g)
        );
        totals.push(total);
        grasps.push(g);
        let _ = std::fs::remove_dir_all(&out);
    }
    let (t, g) = (median(&mut totals), median(&mut grasps));
    let rate = n as f64 / (t - g);
    println!(
        "median on {threads} threads: {rate:.1} tosses/s (simulation + files), grasp sampling {g:.2} s; 20,000 O_s tosses ≈ {:.1} min",
        (20_000.0 / rate + g) / 60.0
    );
    // Like for like: the peer has no opening fingers, so neither does this toss.
    let mut instant = sim.clone();
    instant.grasp.release = tossnet_sim::config::Release::Instant;
    let result = in_hand_beside_pybullet(&lib.get("cuboid")?.clone(), &instant, reps.max(3), &dir);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn pose7(p: &Isometry3<f64>) -> [f64; 7] {
    let (t, q) = (p.translation.vector, p.rotation.quaternion());
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

/// One toss's in-hand phase timed here (single thread) and in PyBullet on the same trajectory.
fn in_hand_beside_pybullet(
    obj: &ObjectSpec,
    sim: &SimConfig,
    reps: usize,
    dir: &Path,
) -> Result<()> {
    let Some(Shape::Box { half_extents_m }) = obj.parts.first().map(|p| &p.shape) else {
        anyhow::bail!("bench sim: the library's 'cuboid' is not a single box");
    };
    let arm = Arm::from_config(&sim.robot);
    let mut rng = Rng::new(7);
    let motion: RealizedMotion = loop {
        let plan = TossPlan::sample(&sim.toss, &arm, &mut rng);
        if let Ok(m) = realize(&plan, &arm, &sim.robot, sim.grasp.dt_s, sim.grasp.settle_s) {
            break m;
        }
    };
    // The M_s cuboid held across its 40 mm faces, centred on its CoM, at M_s's grip force.
    let grasp = Grasp::across_object_x(0.04);
    let grip = 0.5 * (sim.grasp.grip_force_n.lo + sim.grasp.grip_force_n.hi);
    // The peer solves every step: so does rapier here (no stick fast path); the configured
    // run, with the fast path where it is on, is timed beside it.
    let every_step = SimConfig {
        grasp: tossnet_sim::config::GraspConfig {
            stick_margin: 0.0,
            ..sim.grasp.clone()
        },
        ..sim.clone()
    };
    let time = |cfg: &SimConfig| {
        let mut t = Vec::with_capacity(reps);
        let mut steps = Default::default();
        for _ in 0..reps {
            let t0 = Instant::now();
            let run = run_in_hand(cfg, obj, &grasp, grip, motion.clone());
            t.push(t0.elapsed().as_secs_f64());
            steps = run.steps;
            std::hint::black_box(run);
        }
        (median(&mut t), steps)
    };
    let (ours, _) = time(&every_step);
    let (fast, counts): (f64, tossnet_sim::grasp::StepCounts) = time(sim);
    let steps = motion.len() - 1;
    println!(
        "in-hand phase of one M_s toss ({steps} steps of {:.1} ms, {} sub-steps, {:?} frame), rapier every step: {:.1} ms (median of {reps}, one thread)",
        sim.grasp.dt_s * 1e3,
        sim.grasp.solver_iterations,
        sim.grasp.frame,
        ours * 1e3
    );
    println!(
        "the same with the configured stick margin {}: {:.2} ms, {} of {} steps carried by the stick fast path",
        sim.grasp.stick_margin,
        fast * 1e3,
        counts.stuck,
        counts.stuck + counts.rapier
    );
    let g = &sim.grasp;
    let toss = serde_json::json!({
        "dt_s": motion.dt_s,
        "tcp_pose": motion.tcp_pose.iter().map(pose7).collect::<Vec<_>>(),
        "box_half_extents_m": [half_extents_m.x, half_extents_m.y, half_extents_m.z],
        "mass_kg": obj.mass.mass_kg,
        "friction": obj.parts[0].friction,
        "grasp_object_in_gripper": pose7(&grasp.object_in_gripper),
        "grasp_width_m": grasp.width_m,
        "grip_force_n": grip,
        "pad_half_extents_m": [0.5 * g.pad_width_m, 0.5 * g.pad_thickness_m, 0.5 * g.pad_length_m],
        "finger_mass_kg": g.finger_mass_kg,
    });
    std::fs::create_dir_all(dir)?;
    let file = dir.join("toss.json");
    std::fs::write(&file, serde_json::to_vec(&toss)?)?;
    let script = PathBuf::from("bench/pybullet_toss.py");
    if !script.exists() {
        println!(
            "(PyBullet peer skipped: run from the repository root to find {})",
            script.display()
        );
        return Ok(());
    }
    let python = super::infer::peer_python();
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&file)
        .args(["--reps", &reps.to_string()])
        .output()
        .with_context(|| format!("running {}", python.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        println!(
            "(PyBullet peer skipped: {})",
            err.lines().last().unwrap_or("failed")
        );
        return Ok(());
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let peer = text
        .lines()
        .find_map(|l| l.strip_prefix("JSON: "))
        .and_then(|j| serde_json::from_str::<serde_json::Value>(j).ok())
        .and_then(|j| j["seconds_per_toss"].as_f64());
    if let Some(line) = text.lines().find(|l| l.starts_with("PyBullet")) {
        println!("{line}");
    }
    match peer {
        Some(s) => println!(
            "in-hand phase: PyBullet {:.1} ms / tossnet {:.1} ms = {:.2}× (same trajectory, one thread each)",
            s * 1e3,
            ours * 1e3,
            s / ours
        ),
        None => println!("(PyBullet peer skipped: no JSON line in its output)"),
    }
    Ok(())
}
