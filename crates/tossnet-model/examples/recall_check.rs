//! How well the recall prior (phys/recall.rs) works before any network: the training split's
//! labels inverted into a memory, every test toss recalled from it, scored three ways — the
//! inversion's own fit on the training tosses, whether a test toss recalled the object and
//! grasp it really had, and the ADE of the recalled prior's flight (an untrained phys-TossNet
//! with the memory: "Recalled-Analytical") beside the identification's prior.
//!
//! cargo run --release -p tossnet-model --example recall_check -- DATA [OTHER_DATA]
//! (OTHER_DATA, e.g. the unseen objects, is recalled from DATA's memory, all of its tosses.)
//! RECALL_NEIGHBOURS, RECALL_ITERATIONS override those settings; RECALL_MEMORY=FILE keeps the
//! memory between runs. RECALL_ORACLE=inertia replaces every stored toss's fitted inertia and
//! axes by its true ones (what a perfect inversion would store: the rest of the gap to the
//! truth is the release correction, not the inertia); RECALL_ZERO=dw (or dv) stores no
//! angular (linear) release correction, the rigid grasp's. RECALL_VALIDATE=1 (the whole
//! recall) or =parts (position and orientation apart) recomputes the memory's validation gains
//! (RECALL_REFIT_OUT=FILE keeps the result); the check then prints, per part, the test tosses
//! it was lent to and their ADE with and without it.

use std::path::Path;
use tossnet_data::loader::{Subset, TossData};
use tossnet_model::metrics::summarize;
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::phys::recall::{key_of, Memory};
use tossnet_model::phys::train::{memory_of, PhysRun};
use tossnet_model::train::TrainConfig;

fn quantiles(mut v: Vec<f64>) -> String {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        return "-".into();
    }
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "median {:.3e}, p90 {:.3e}, max {:.3e}",
        q(0.5),
        q(0.9),
        q(1.0)
    )
}

fn score(
    name: &str,
    run: &PhysRun,
    data: &TossData,
) -> Result<Vec<tossnet_model::metrics::TossErrors>, Box<dyn std::error::Error>> {
    let e = tossnet_model::baseline::score(data, &run.predict(data)?);
    let s = summarize(&e);
    println!(
        "{name}: ADE {:.3e} m / {:.4} rad, FDE {:.3e} m / {:.4} rad ({} tosses)",
        s.mean.ade_pos_m,
        s.mean.ade_rotvec_rad,
        s.mean.fde_pos_m,
        s.mean.fde_rotvec_rad,
        e.len()
    );
    Ok(e)
}

/// Per toss: whether its nearest match was its own object and grasp, that match's d², and
/// whether the position and the orientation were recalled (None: no match).
type Recall = Option<(bool, f32, [bool; 2])>;

/// Fraction of `data`'s tosses whose nearest memory entry is a training toss of the same object
/// and grasp, and how many matched at all.
fn recall_accuracy(
    memory: &Memory,
    train: &TossData,
    data: &TossData,
    run: &PhysRun,
) -> (usize, usize, usize, Vec<Recall>) {
    let mut per = vec![None; data.len()];
    let statics = tossnet_model::phys::data::identification(data, &run.setup);
    let dim = tossnet_model::phys::data::STATIC_DIM;
    let (mut matched, mut right) = (0, 0);
    // RECALL_DUMP=FILE: per toss, its row, whether the nearest match and the one that lent
    // its inertia are its own grasp, d², matches, how many of them its grasp, the lender's
    // transfer rms.
    let mut dump = std::env::var("RECALL_DUMP")
        .ok()
        .map(|_| Vec::<String>::new());
    for i in 0..data.len() {
        let Some((k, v)) = key_of(&statics[i * dim..], memory.settings.width_std_m) else {
            continue;
        };
        let Some(r) = memory.recall(&k, &v, None) else {
            continue;
        };
        matched += 1;
        let j = memory.row[r.nearest] as usize;
        let same_object = train.object_id().row(j)[0] == data.object_id().row(i)[0];
        let same_grasp = train
            .grasp_object_in_gripper()
            .row(j)
            .iter()
            .zip(data.grasp_object_in_gripper().row(i))
            .all(|(a, b)| (a - b).abs() < 1e-4);
        right += (same_object && same_grasp) as usize;
        per[i] = Some((same_object && same_grasp, r.d2, [r.position, r.orientation]));
        if let Some(out) = dump.as_mut() {
            // Which match lent its inertia, and how many of the matches are this grasp.
            let same = |j: usize| {
                train.object_id().row(j)[0] == data.object_id().row(i)[0]
                    && train
                        .grasp_object_in_gripper()
                        .row(j)
                        .iter()
                        .zip(data.grasp_object_in_gripper().row(i))
                        .all(|(a, b)| (a - b).abs() < 1e-4)
            };
            let (best, found) = memory.matches(&k, &v, None);
            let shape = r.lender;
            let n_same = best[..found]
                .iter()
                .filter(|(_, e)| same(memory.row[*e] as usize))
                .count();
            out.push(format!(
                "{i} {} {} {} {found} {n_same} {:.3e}",
                same_object && same_grasp,
                same(memory.row[shape] as usize),
                r.d2,
                memory.transfer_rms[shape]
            ));
        }
    }
    if let (Some(lines), Ok(path)) = (dump, std::env::var("RECALL_DUMP")) {
        let _ = std::fs::write(path, lines.join("\n") + "\n");
    }
    (data.len(), matched, right, per)
}

/// Each stored toss's inertia and axes replaced by its object's true inertia about the CoM in
/// the gripper frame at release.
fn oracle_inertia(memory: &mut Memory, train: &TossData) {
    use nalgebra::{Matrix3, Vector3};
    use tossnet_model::data::features::quat_wxyz;
    use tossnet_model::phys::flight::{params_of, AXES, LOG_S};
    for k in 0..memory.len() {
        let j = memory.row[k] as usize;
        let r0 = quat_wxyz(&train.release_tcp_pose().row(j)[3..7]).inverse();
        let q_obj = quat_wxyz(train.release_object_quat_world().row(j));
        let m = tossnet_model::baseline::mass_properties(train, j);
        let rot = (r0 * q_obj).to_rotation_matrix();
        let i_g: Matrix3<f64> =
            rot.matrix() * m.inertia_com_object_kg_m2 * rot.matrix().transpose();
        let p = params_of(&Vector3::zeros(), &i_g);
        for (dst, src) in memory.theta[k][LOG_S..AXES + 4]
            .iter_mut()
            .zip(&p.as_slice()[LOG_S..AXES + 4])
        {
            *dst = *src as f32;
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 2 {
        return Err("usage: recall_check DATA [OTHER_DATA]".into());
    }
    let dir = Path::new(&args[1]);
    let mut cfg = TrainConfig::new(TossNetConfig::new(Variant::PhysTossNet));
    // RECALL_NEIGHBOURS=K overrides the matches a recall takes.
    if let Some(k) = std::env::var("RECALL_NEIGHBOURS")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        cfg.model.phys.recall_neighbours = k;
    }
    // RECALL_GATE=D2 fixes the gate (0: calibrated on the memory).
    if let Some(g) = std::env::var("RECALL_GATE")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        cfg.model.phys.recall_gate = g;
    }
    // RECALL_ITERATIONS=N overrides the Levenberg–Marquardt iterations per start.
    if let Some(n) = std::env::var("RECALL_ITERATIONS")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        cfg.model.phys.recall_iterations = n;
    }
    let train = TossData::load(dir, Subset::Train(None))?;
    let t0 = std::time::Instant::now();
    // RECALL_MEMORY=FILE keeps the memory between runs of this check.
    let cache = std::env::var_os("RECALL_MEMORY").map(std::path::PathBuf::from);
    let memory = match &cache {
        Some(p) if p.exists() => serde_json::from_slice(&std::fs::read(p)?)?,
        _ => {
            let m = memory_of(&train, &cfg)?;
            if let Some(p) = &cache {
                std::fs::write(p, serde_json::to_vec(&m)?)?;
            }
            m
        }
    };
    let mut memory: Memory = memory;
    // RECALL_REFIT=N refits a cached memory's representatives' inertias (N iterations);
    // RECALL_VALIDATE=1 (then) validates its release corrections and the whole recall,
    // RECALL_VALIDATE=parts its position and orientation apart.
    let refit: Option<usize> = std::env::var("RECALL_REFIT")
        .ok()
        .and_then(|v| v.parse().ok());
    let validate_env = std::env::var("RECALL_VALIDATE").ok();
    let validate = validate_env.is_some();
    if let Some(v) = &validate_env {
        memory.settings.validate_parts = match v.as_str() {
            "1" => false,
            "parts" => true,
            other => {
                return Err(format!("RECALL_VALIDATE: '{other}' is neither 1 nor parts").into())
            }
        };
    }
    if refit.is_some() || validate {
        let t = std::time::Instant::now();
        let before = memory.transfer_rms.clone();
        tossnet_model::phys::train::refit_memory(&train, &cfg, &mut memory, refit, validate)?;
        let changed = before
            .iter()
            .zip(&memory.transfer_rms)
            .filter(|(a, b)| a != b)
            .count();
        let dropped = |part: usize| memory.release_gain.iter().filter(|g| g[part] < 0.0).count();
        println!(
            "memory: {changed} representatives refitted ({refit:?} iterations); release medians worse than none for {} (δv) and {} (δω) of {} entries; {:.1} s",
            dropped(0),
            dropped(1),
            memory.len(),
            t.elapsed().as_secs_f64()
        );
        if let Ok(p) = std::env::var("RECALL_REFIT_OUT") {
            std::fs::write(p, serde_json::to_vec(&memory)?)?;
        }
    }
    if std::env::var("RECALL_ORACLE").as_deref() == Ok("inertia") {
        oracle_inertia(&mut memory, &train);
        println!("memory: inertias replaced by the true ones (RECALL_ORACLE=inertia)");
    }
    if let Ok(z) = std::env::var("RECALL_ZERO") {
        use tossnet_model::phys::flight::{DV, DW};
        for part in z.split(',') {
            let at = match part {
                "dw" => DW,
                "dv" => DV,
                other => return Err(format!("RECALL_ZERO: unknown part '{other}'").into()),
            };
            for t in &mut memory.theta {
                t[at..at + 3].fill(0.0);
            }
            println!("memory: {part} set to 0 (RECALL_ZERO)");
        }
    }
    println!(
        "memory: the toss's own CoM better than the median for {} of {} entries (com_gain < 0)",
        memory.com_gain.iter().filter(|g| **g < 0.0).count(),
        memory.com_gain.len()
    );
    println!(
        "memory: the identified prior better than the recall for {} of {} entries (recall_gain < 0)",
        memory.recall_gain.iter().filter(|g| **g < 0.0).count(),
        memory.recall_gain.len()
    );
    let part = |k: usize| memory.part_gain.iter().filter(|g| g[k] < 0.0).count();
    println!(
        "memory: the identified position better than the recall's for {} and orientation for {} of {} entries (part_gain < 0)",
        part(0),
        part(1),
        memory.part_gain.len()
    );
    println!(
        "memory: {} of {} training tosses inverted in {:.1} s; fit rms (σ units) {}",
        memory.len(),
        train.len(),
        t0.elapsed().as_secs_f64(),
        quantiles(memory.rms.iter().map(|&r| r as f64).collect())
    );
    let mut run = PhysRun::untrained(&train, cfg, 0)?;
    let mut sets = vec![("test", TossData::load(dir, Subset::Test)?)];
    if let Some(o) = args.get(2) {
        sets.push(("other, all", TossData::load(Path::new(o), Subset::All)?));
    }
    for (name, data) in &sets {
        run.memory = None;
        let e_id = score(&format!("{name}: identified prior"), &run, data)?;
        let (n, matched, right, per) = recall_accuracy(&memory, &train, data, &run);
        println!("{name}: {matched} of {n} recalled, {right} of them the same object and grasp");
        let d2 = |want: bool| {
            quantiles(
                per.iter()
                    .flatten()
                    .filter(|(r, _, _)| *r == want)
                    .map(|(_, d, _)| *d as f64)
                    .collect(),
            )
        };
        println!(
            "{name}: nearest d², right: {}; wrong: {}",
            d2(true),
            d2(false)
        );
        run.memory = Some(memory.clone());
        let e_rc = score(&format!("{name}: recalled prior"), &run, data)?;
        // Where each part was recalled: its ADE there, recalled and identified.
        for (part, pname) in ["position", "orientation"].into_iter().enumerate() {
            let idx: Vec<usize> = (0..data.len())
                .filter(|&i| matches!(per[i], Some((_, _, p)) if p[part]))
                .collect();
            let f = |e: &tossnet_model::metrics::TossErrors| {
                if part == 0 {
                    e.ade_pos_m
                } else {
                    e.ade_rotvec_rad
                }
            };
            let mean = |e: &[tossnet_model::metrics::TossErrors]| {
                idx.iter().map(|&i| f(&e[i])).sum::<f64>() / idx.len().max(1) as f64
            };
            println!(
                "{name}: {pname} recalled for {} tosses: ADE there {:.3e} recalled, {:.3e} identified; gain {}",
                idx.len(),
                mean(&e_rc),
                mean(&e_id),
                quantiles(idx.iter().map(|&i| f(&e_id[i]) - f(&e_rc[i])).collect())
            );
            if !memory.part_gain.is_empty() {
                let g: Vec<f64> = memory.part_gain.iter().map(|g| g[part] as f64).collect();
                println!(
                    "memory: {pname} gains {}, mean {:.3e}",
                    quantiles(g.clone()),
                    g.iter().sum::<f64>() / g.len() as f64
                );
            }
        }
        let names = data.manifest.object_names();
        println!("object | n | recalled right | identified pos / rot | recalled pos / rot | recalled-right pos / rot median | memory fit rms median");
        for (o, oname) in names.iter().enumerate() {
            let idx: Vec<usize> = (0..data.len())
                .filter(|&i| data.object_id().row(i)[0] as usize == o)
                .collect();
            if idx.is_empty() {
                continue;
            }
            let mean = |e: &[tossnet_model::metrics::TossErrors],
                        f: fn(&tossnet_model::metrics::TossErrors) -> f64| {
                idx.iter().map(|&i| f(&e[i])).sum::<f64>() / idx.len() as f64
            };
            let rightn = idx
                .iter()
                .filter(|&&i| matches!(per[i], Some((true, _, _))))
                .count();
            let right_of = |f: fn(&tossnet_model::metrics::TossErrors) -> f64| {
                let mut v: Vec<f64> = idx
                    .iter()
                    .filter(|&&i| matches!(per[i], Some((true, _, _))))
                    .map(|&i| f(&e_rc[i]))
                    .collect();
                v.sort_by(|a, b| a.total_cmp(b));
                v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
            };
            let mut fit: Vec<f64> = (0..memory.len())
                .filter(|&k| train.object_id().row(memory.row[k] as usize)[0] as usize == o)
                .map(|k| memory.rms[k] as f64)
                .collect();
            fit.sort_by(|a, b| a.total_cmp(b));
            println!(
                "{oname} | {} | {rightn} | {:.2e} / {:.3} | {:.2e} / {:.3} | {:.2e} / {:.3} | {:.2e}",
                idx.len(),
                mean(&e_id, |e| e.ade_pos_m),
                mean(&e_id, |e| e.ade_rotvec_rad),
                mean(&e_rc, |e| e.ade_pos_m),
                mean(&e_rc, |e| e.ade_rotvec_rad),
                right_of(|e| e.ade_pos_m),
                right_of(|e| e.ade_rotvec_rad),
                fit.get(fit.len() / 2).copied().unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}
