//! The Analytical baseline (Sec. IV-B): its flight from the recorded release state reproduces the
//! simulator's trajectory, and from the nominal grasp it errs by about the in-hand slip.

mod common;

use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::baseline::{
    analytical, evaluate_analytical, evaluate_ballistic, flight_from, true_init, truth,
};
use tossnet_model::metrics::summarize;

#[test]
fn analytical_flight_reproduces_the_simulator_and_errs_by_the_slip() {
    let dir = common::tmp("analytical");
    let mut sim = common::sim3();
    // The instant release: the flight starts from the recorded release state at t = 0. (With
    // the opening gripper it starts at the separation, after the latency, which the Analytical
    // baseline does not know: that is one of the dynamic uncertainties it misses.)
    sim.grasp.release = tossnet_sim::config::Release::Instant;
    let o = GenerateOptions::new(Preset::Ms, 8, dir.clone())
        .with_seed(4)
        .with_shard_size(8)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    let mut worst = (0.0f64, 0.0f64);
    for i in 0..data.len() {
        // From the recorded release state the same Newton–Euler flight and mock frame must come
        // out (to the float32 storage of the dataset).
        let (init, r_tcp) = true_init(&data, i);
        let pred = flight_from(&data, i, &init, &r_tcp);
        let (t, valid) = truth(&data, i);
        for ((p, q), ok) in pred.iter().zip(&t).zip(&valid) {
            if *ok {
                worst.0 = worst.0.max((p.0 - q.0).norm());
                worst.1 = worst.1.max((p.1 - q.1).norm());
            }
        }
        assert_eq!(analytical(&data, i).len(), data.traj_t_s.len());
    }
    eprintln!(
        "flight from the recorded release state vs the dataset: max {:.2e} m, {:.2e} rad",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-6 && worst.1 < 1e-6, "{worst:?}");
    // From the nominal grasp: M_s holds one firm grasp (sub-millimetre slip), so the error is
    // small and far below the ballistic guess, which ignores grasp offset and CoM.
    let a = summarize(&evaluate_analytical(&data));
    let b = summarize(&evaluate_ballistic(&data));
    eprintln!(
        "ADE analytical {:.2e} m / {:.2e} rad, ballistic {:.2e} m / {:.2e} rad",
        a.mean.ade_pos_m, a.mean.ade_rotvec_rad, b.mean.ade_pos_m, b.mean.ade_rotvec_rad
    );
    assert!(a.mean.ade_pos_m < 5e-3 && a.mean.ade_pos_m < 0.2 * b.mean.ade_pos_m);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Per toss of a fresh O_s set simulated with an in-hand step of `dt_s`: the Analytical
/// initial state built from the grasp the object really had at release vs the recorded release
/// state — (position error, orientation error, CoM velocity error) — and the recorded slip.
fn release_grasp_errors(dt_s: f64, seed: u64) -> Vec<[f64; 4]> {
    let dir = std::env::temp_dir().join(format!(
        "tossnet-analytical-rel-{}-{seed}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let mut sim = common::sim3();
    sim.grasp.dt_s = dt_s;
    let o = GenerateOptions::new(Preset::Os, 16, dir.clone())
        .with_seed(seed)
        .with_shard_size(16)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    let out = (0..data.len())
        .map(|i| {
            let at_release = data.object_in_gripper_release().row(i);
            let (init, _) = tossnet_model::baseline::rigid_grasp_init(&data, i, at_release);
            let (rec, _) = true_init(&data, i);
            [
                (init.com_world - rec.com_world).norm(),
                init.orientation_world.angle_to(&rec.orientation_world),
                (init.com_velocity_world - rec.com_velocity_world).norm(),
                data.slip_translation_m().row(i)[0] as f64,
            ]
        })
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

#[test]
fn with_the_grasp_at_release_the_analytical_state_is_the_simulated_one() {
    // The Analytical baseline's one approximation is the grasp, carried rigidly from its
    // nominal pose. Given the pose the object really had in the gripper at release, its release
    // pose must be the recorded one (a check of the TCP ∘ grasp ∘ CoM composition), and its
    // rigid-body velocity v_tcp + ω_tcp × r must differ from the simulated one only by what the
    // in-hand simulation adds: slip. The kinematic gripper's half-step lag (rapier moves it by
    // finite differences, v(t − dt/2) ≈ v − a·dt/2, a median 4.2 mm/s at 1 ms) is corrected by
    // the exact carry, so the defect is well below it and no longer shrinks with the step.
    let coarse = release_grasp_errors(1e-3, 5);
    let fine = release_grasp_errors(2.5e-4, 5);
    for e in coarse.iter().chain(&fine) {
        assert!(e[0] < 1e-6 && e[1] < 1e-6, "release pose differs: {e:?}");
    }
    let (dv_coarse, dv_fine) = (
        median(coarse.iter().map(|e| e[2]).collect()),
        median(fine.iter().map(|e| e[2]).collect()),
    );
    eprintln!(
        "median CoM velocity defect: {dv_coarse:.2e} m/s at dt 1 ms, {dv_fine:.2e} m/s at 0.25 ms \
         (median slip {:.1e} m / {:.1e} m)",
        median(coarse.iter().map(|e| e[3]).collect()),
        median(fine.iter().map(|e| e[3]).collect())
    );
    assert!(
        dv_coarse < 1e-3 && dv_fine < 1e-3,
        "{dv_coarse} / {dv_fine}"
    );
}

/// With the opening gripper the object rides the hand's follow-through for the latency before
/// it flies: the Analytical flight from t = 0 misses that by centimetres (gravity acts 11 ms
/// early: ≈ g·11 ms·0.3 s); the latency-carried one is left with what the opening itself does
/// to the object (the pads leaving change its velocity by ~10 mm/s: a few mm of ADE).
#[test]
fn carrying_through_the_gripper_latency_recovers_the_opening_release() {
    let dir = common::tmp("analytical-open");
    let mut sim = common::sim3();
    sim.grasp.release = tossnet_sim::config::Release::Open;
    let o = GenerateOptions::new(Preset::Ms, 8, dir.clone())
        .with_seed(4)
        .with_shard_size(8)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    assert!((tossnet_model::baseline::nominal_separation_s(&data) - 0.010).abs() < 1e-12);
    let plain = summarize(&evaluate_analytical(&data));
    let carried = summarize(&tossnet_model::baseline::evaluate_analytical_carried(&data));
    let (ident, fell_back) = tossnet_model::baseline::evaluate_identified(&data, true);
    let ident = summarize(&ident);
    eprintln!(
        "ADE from the command {:.2e} m, carried {:.2e} m, identified and carried {:.2e} m ({fell_back} fell back)",
        plain.mean.ade_pos_m, carried.mean.ade_pos_m, ident.mean.ade_pos_m
    );
    assert!(plain.mean.ade_pos_m > 0.01, "{plain:?}");
    assert!(
        carried.mean.ade_pos_m < 0.2 * plain.mean.ade_pos_m,
        "{carried:?}"
    );
    assert!(
        ident.mean.ade_pos_m < 0.2 * plain.mean.ade_pos_m && fell_back == 0,
        "{ident:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Analytical-latency from the sensed release state: with ideal sensors the robot stream is the
/// realised motion sampled exactly, and the 16 ms line fit carries it to t = 0 to within its
/// own truncation (measured: 0.17 mm of ADE on these tosses, 0.36 mm/s median velocity on the
/// 400 unseen tosses), so the flight is the recorded-state one to a fraction of a millimetre;
/// the joint noise of the default sensors adds to that (same tosses: only the readings differ).
#[test]
fn the_sensed_release_state_costs_only_what_the_stream_misses() {
    use tossnet_model::baseline::{analytical_carried, analytical_sensed};
    let ade = |data: &TossData, f: fn(&TossData, usize) -> tossnet_model::baseline::Trajectory| {
        let mut worst = 0.0f64;
        let mut sum = 0.0;
        for i in 0..data.len() {
            let (a, b) = (f(data, i), analytical_carried(data, i));
            let d = a
                .iter()
                .zip(&b)
                .map(|(p, q)| (p.0 - q.0).norm())
                .sum::<f64>()
                / a.len() as f64;
            let r = a
                .iter()
                .zip(&b)
                .map(|(p, q)| (p.1 - q.1).norm())
                .fold(0.0, f64::max);
            worst = worst.max(r);
            sum += d;
        }
        (sum / data.len() as f64, worst)
    };
    let mut gaps = Vec::new();
    for (name, sensor) in [
        ("ideal", tossnet_sim::config::SensorConfig::ideal()),
        ("default", tossnet_sim::config::SensorConfig::default()),
    ] {
        let dir = common::tmp(&format!("analytical-sensed-{name}"));
        let mut sim = common::sim3();
        sim.sensor = sensor;
        let o = GenerateOptions::new(Preset::Ms, 8, dir.clone())
            .with_seed(4)
            .with_shard_size(8)
            .with_sim(sim);
        generate(&o, &|| {}).unwrap();
        let data = TossData::load(&dir, Subset::All).unwrap();
        let (pos, rot) = ade(&data, analytical_sensed);
        eprintln!("{name} sensors: sensed vs recorded release state, mean ADE gap {pos:.2e} m, largest rotation gap {rot:.2e} rad");
        gaps.push(pos);
        let _ = std::fs::remove_dir_all(&dir);
    }
    assert!(gaps[0] < 3e-4, "{gaps:?}");
    assert!(gaps[1] > gaps[0], "{gaps:?}");
}
