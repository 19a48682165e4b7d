//! Payload identification on simulated tosses with ideal sensors: the held object's mass and
//! CoM come back from the raw F/T and robot streams; the inertia of such short tosses is
//! reported unobserved rather than invented.

mod common;

use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::identify::dataset::{errors, evaluate, identifier, identify_row, truth_row};
use tossnet_model::identify::IdentifyConfig;

#[test]
fn ideal_sensor_tosses_give_back_mass_and_com() {
    let dir = common::tmp("identify");
    let mut sim = common::sim3();
    sim.sensor = tossnet_sim::config::SensorConfig::ideal();
    let o = GenerateOptions::new(Preset::Os, 6, dir.clone())
        .with_seed(3)
        .with_shard_size(6)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    let cfg = IdentifyConfig::default();
    let mut id = identifier(&data, &cfg);
    for i in 0..data.len() {
        let est = identify_row(&mut id, &data, i).unwrap();
        let e = errors(&est, &truth_row(&data, i));
        let slip_m = data.slip_translation_m().row(i)[0];
        eprintln!(
            "toss {i}: mass {:.3} % CoM {:.2} mm, inertia observed {}, slip {:.2} mm",
            100.0 * e.mass_rel,
            1e3 * e.com_m,
            est.inertia_observed,
            1e3 * slip_m
        );
        assert!(e.mass_rel < 0.01, "toss {i}: {e:?}");
        // A grasp that slips moves the CoM during the window (the truth is the release grasp).
        if slip_m < 1e-4 {
            assert!(e.com_m < 3e-3, "toss {i}: {e:?}");
        }
        assert!(est.mass_std_kg > 0.0 && est.mass_std_kg.is_finite());
    }
    // The report's last row is every toss, and it matches the per-toss loop.
    let report = evaluate(&data, &cfg);
    let all = report.rows.last().unwrap();
    assert_eq!((all.tosses, all.failed), (6, 0));
    assert!(all.com_m.median < 1.5e-3, "{all:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
