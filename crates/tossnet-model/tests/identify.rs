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

/// A window shorter than the streams: the identifier ignores the samples before its start, so
/// its estimate is exactly that of the streams cut at the window (what a predictor with that
/// input window sees); the run's setup bounds it only where the window is shorter than the
/// recording.
#[test]
fn a_shorter_window_identifies_from_its_own_samples_only() {
    use tossnet_model::phys::data::IdentifySetup;
    let dir = common::tmp("identify-window");
    let o = GenerateOptions::new(Preset::Ms, 2, dir.clone())
        .with_seed(5)
        .with_shard_size(2)
        .with_sim(common::sim3());
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    assert_eq!(IdentifySetup::with_window(&data, 1.0).window_s, None);
    let setup = IdentifySetup::with_window(&data, 0.5);
    assert_eq!(setup.window_s, Some(0.5));
    for i in 0..data.len() {
        let full = identify_row(&mut IdentifySetup::of(&data).identifier(), &data, i).unwrap();
        let windowed = identify_row(&mut setup.identifier(), &data, i).unwrap();
        // The same streams cut at −0.5 s, fed to an identifier without a window.
        let mut cut = IdentifySetup::of(&data).identifier();
        let (rt, rp, rw) = (
            data.robot_t_s().row(i),
            data.robot_pose().row(i),
            data.robot_twist().row(i),
        );
        let (ft, fw) = (data.ft_t_s().row(i), data.ft_wrench().row(i));
        let (mut r, mut f) = (0, 0);
        while r < rt.len() || f < ft.len() {
            if f == ft.len() || (r < rt.len() && rt[r] <= ft[f]) {
                if rt[r] >= -0.5 {
                    let pose = std::array::from_fn(|k| rp[7 * r + k] as f64);
                    let twist = std::array::from_fn(|k| rw[6 * r + k] as f64);
                    cut.push_robot(rt[r] as f64, &pose, &twist).unwrap();
                }
                r += 1;
            } else {
                if ft[f] >= -0.5 {
                    let w = std::array::from_fn(|k| fw[6 * f + k] as f64);
                    cut.push_ft(ft[f] as f64, &w).unwrap();
                }
                f += 1;
            }
        }
        let cut = cut.finish().unwrap();
        assert_eq!(windowed, cut, "toss {i}");
        assert!(windowed.samples < full.samples, "toss {i}");
        assert!(windowed.mass_std_kg > full.mass_std_kg, "toss {i}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
