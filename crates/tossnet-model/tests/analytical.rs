//! The Analytical baseline (Sec. IV-B): its flight from the recorded release state reproduces the
//! simulator's trajectory, and from the nominal grasp it errs by about the in-hand slip.

use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::baseline::{
    analytical, evaluate_analytical, evaluate_ballistic, flight_from, true_init, truth,
};
use tossnet_model::metrics::summarize;

#[test]
fn analytical_flight_reproduces_the_simulator_and_errs_by_the_slip() {
    let dir = std::env::temp_dir().join(format!("tossnet-analytical-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut sim = tossnet_sim::SimConfig::default();
    sim.grasp.grasps_per_object = 3;
    let o = GenerateOptions {
        preset: Preset::Ms,
        n: 8,
        seed: 4,
        out: dir.clone(),
        shard_size: 8,
        sim,
        library: tossnet_sim::object::ObjectLibrary::builtin(),
    };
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
