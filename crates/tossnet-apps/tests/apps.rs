//! The applications end to end on tiny data, and the physics that scores them: a catch
//! planned on the true flight holds and one 5 cm off does not; the throw a search finds on the
//! true flight lands in the cup and the same throw 20 % slower does not; juggling and pitching
//! run with a tiny trained TossNet.

use nalgebra::Vector3;
use std::path::PathBuf;
use tossnet_apps::juggle::{catch_at, draw_toss, juggle, JuggleConfig};
use tossnet_apps::pitch::{closed_release, draw, execute_plan, pitch, search, PitchConfig, Search};
use tossnet_apps::predictor::Predictor;
use tossnet_apps::scene::Scene;
use tossnet_apps::uncertainty::{calibrate, Ensemble, NOMINAL_2SIGMA};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::nn::model::{TossNetConfig, Variant};
use tossnet_model::report::eval::PhysicsBaseline;
use tossnet_model::train::{train, OptimizerConfig, TrainConfig};
use tossnet_sim::object::ObjectLibrary;
use tossnet_sim::SimConfig;

fn sim3() -> SimConfig {
    let mut sim = SimConfig::default();
    sim.grasp.grasps_per_object = 3;
    sim
}

fn scene(names: &[&str], preset: Preset) -> Scene {
    let lib = ObjectLibrary::builtin();
    let objects = names.iter().map(|n| lib.get(n).unwrap().clone()).collect();
    Scene::new(sim3(), objects, preset, 1).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tossnet-apps-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The sampler is seeded per object position, so an application listing one object samples
/// other grasps than a dataset holding it second; `with_grasps_of` gives it the dataset's, by
/// name, and names an object the dataset lacks.
#[test]
fn grasps_taken_from_a_dataset_are_its_grasps_of_the_object() {
    let grasps = |s: &Scene, k: usize| format!("{:?}", s.grasps[k].grasps);
    let dataset = scene(&["cube_wood", "ball_oak"], Preset::Os);
    let app = scene(&["ball_oak"], Preset::Os);
    assert_ne!(grasps(&app, 0), grasps(&dataset, 1));
    let app = app.with_grasps_of(&dataset.grasps, "data").unwrap();
    assert_eq!(grasps(&app, 0), grasps(&dataset, 1));
    // The tosses a trial makes hold the object as the dataset's grasp does.
    let cfg = JuggleConfig::default();
    let toss = draw_toss(&app, &cfg, 0).unwrap();
    let data = app
        .toss_data(toss.object_id, toss.grasp_id, &toss.record)
        .unwrap();
    let want = dataset.grasps[1].grasps[toss.grasp_id]
        .object_in_gripper
        .translation
        .vector;
    let got = data.grasp_object_in_gripper().row(0);
    for k in 0..3 {
        assert!(
            (got[k] as f64 - want[k]).abs() < 1e-6,
            "{got:?} vs {want:?}"
        );
    }
    let e = scene(&["cube_rubber"], Preset::Os)
        .with_grasps_of(&dataset.grasps, "data/manifest.json")
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("data/manifest.json") && e.contains("cube_rubber"),
        "{e}"
    );
}

#[test]
fn a_catch_on_the_true_flight_holds_and_one_5_cm_off_misses() {
    // Compact objects: a long bottle grabbed 5 cm from its CoM along its length is caught
    // all the same (and should be).
    let scene = scene(&["cube_wood", "ball_oak"], Preset::Os);
    let cfg = JuggleConfig::default();
    let mut held = 0;
    for trial in 0..4 {
        let toss = draw_toss(&scene, &cfg, trial).unwrap();
        let data = scene
            .toss_data(toss.object_id, toss.grasp_id, &toss.record)
            .unwrap();
        let truth = Predictor::Truth.predict(&data).unwrap().remove(0);
        let (miss, _, outcome) = catch_at(&scene, &cfg.catcher, &toss, &truth, 0.4).unwrap();
        assert!(miss < 1e-6, "the truth is the recorded flight: {miss}");
        let Ok(o) = outcome else { continue };
        assert!(o.caught, "trial {trial}: {o:?}");
        held += 1;
        // The same catch 5 cm off along the closing axis (the hand's y): a pad strikes the
        // object instead of closing on it. (Along the pads' faces a grasp off the object's
        // centre can still land on a 6 cm cube. The first waypoint, from which the catcher
        // reads where the tossing hand held the object, stays.)
        let mut off = truth.clone();
        for (p, r) in off.com_world.iter_mut().zip(&off.frame_world).skip(1) {
            *p += r * Vector3::new(0.0, 0.05, 0.0);
        }
        let (miss, _, outcome) = catch_at(&scene, &cfg.catcher, &toss, &off, 0.4).unwrap();
        assert!((miss - 0.05).abs() < 1e-6);
        if let Ok(o) = outcome {
            assert!(!o.caught, "trial {trial}: caught 5 cm off: {o:?}");
        }
    }
    assert!(held >= 2, "only {held} of 4 true catches were reachable");
}

#[test]
fn the_true_solution_lands_in_the_cup_and_20_percent_slower_does_not() {
    let scene = scene(&["ball_oak"], Preset::Unseen);
    let cfg = PitchConfig {
        exec_speed_sigma: 0.0,
        max_mocked: 25,
        ..PitchConfig::default()
    };
    let mut checked = 0;
    for trial in 0..4 {
        let setup = draw(&scene, &cfg, 0, trial).unwrap();
        let (found, mocked) = search(
            &scene,
            &Predictor::Truth,
            &cfg,
            &setup,
            Search::NelderMead,
            5,
        )
        .unwrap();
        assert!(mocked <= cfg.max_mocked + 2);
        let Some(found) = found.filter(|f| f.converged) else {
            continue;
        };
        let good = execute_plan(&scene, &setup, &cfg, &found.plan, 9).unwrap();
        // The truth of a mocked throw is the executed throw's flight: same entry point.
        assert!(
            good.entry_offset_m.unwrap() < cfg.tolerance_m + 1e-6,
            "{good:?}"
        );
        assert!(good.inside, "trial {trial}: {good:?}");
        let slow = execute_plan(&scene, &setup, &cfg, &found.plan.aimed(0.0, 0.8), 9).unwrap();
        assert!(
            !slow.inside,
            "trial {trial}: 20 % slower still went in: {slow:?}"
        );
        checked += 1;
    }
    assert!(
        checked >= 2,
        "the search converged on only {checked} of 4 trials"
    );
}

#[test]
fn the_fit_search_predicts_the_opening_clearance_its_throw_then_has() {
    // A 30 × 40 × 70 mm block only passes a 70 mm rim nearly upright. With the recorded flight
    // as predictor the clearance the fit search predicts for its throw is the throw's own:
    // the mock frame b′ times the grasp's rotation is the block, the shape's centroid its CoM.
    let scene = scene(&["cuboid_aluminium"], Preset::Unseen);
    let cfg = PitchConfig {
        exec_speed_sigma: 0.0,
        fit_tries: 1,
        max_mocked: 15,
        ..PitchConfig::default()
    };
    let object = &scene.objects[0];
    let mut checked = 0;
    for trial in 0..4 {
        let setup = draw(&scene, &cfg, 0, trial).unwrap();
        let (found, mocked) =
            search(&scene, &Predictor::Truth, &cfg, &setup, Search::Fit, 5).unwrap();
        assert!(
            mocked
                <= cfg.fit_rolls_rad.len() * cfg.fit_tilts_rad.len()
                    + cfg.fit_tries * (cfg.max_mocked + 3),
            "{mocked}"
        );
        let Some(found) = found else { continue };
        let predicted = found.clearance_m.unwrap();
        assert_eq!(
            found.converged,
            predicted >= cfg.fit_margin_m && found.miss_m < cfg.tolerance_m
        );
        let rec = tossnet_sim::toss::simulate_planned_toss(
            &scene.sim,
            object,
            &scene.grasps[0].grasps[setup.grasp_id],
            setup.force_n,
            found.plan.clone(),
            &mut tossnet_sim::rng::Rng::new(3),
        )
        .unwrap();
        let f = &rec.flight;
        let rim = setup.cup.rim_center(&cfg.cup);
        let (t, com) = tossnet_sim::cup::rim_crossing(&f.t_s, &f.com_world, rim.z).unwrap();
        let j = f.t_s.partition_point(|&tj| tj < t);
        let u = (t - f.t_s[j - 1]) / (f.t_s[j] - f.t_s[j - 1]);
        let q = f.orientation_world[j - 1].slerp(&f.orientation_world[j], u);
        let pose = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::from(com - q * object.mass.com_in_object_m),
            q,
        );
        let actual = setup.cup.opening_clearance_m(&cfg.cup, object, &pose);
        assert!(
            (actual - predicted).abs() < 1e-3,
            "trial {trial}: predicted clearance {predicted}, the throw's {actual}"
        );
        checked += 1;
    }
    assert!(
        checked >= 3,
        "the fit search found a throw on {checked} of 4"
    );
}

#[test]
fn the_land_search_predicts_the_landing_its_throw_then_has() {
    // With the recorded flight as predictor and no speed error, the landing the land search
    // simulates for its throw (from the predicted state, with the object's shape model: a
    // homogeneous object's own mass properties) is the executed throw's landing.
    let scene = scene(&["capsule_aluminium", "cuboid_aluminium"], Preset::Unseen);
    let cfg = PitchConfig {
        exec_speed_sigma: 0.0,
        fit_tries: 1,
        max_mocked: 15,
        ..PitchConfig::default()
    };
    let mut checked = 0;
    for (object, trial) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
        let setup = draw(&scene, &cfg, object, trial).unwrap();
        let (found, _) = search(&scene, &Predictor::Truth, &cfg, &setup, Search::Land, 5).unwrap();
        let Some(found) = found else { continue };
        let Some([inside, ran]) = found.landings else {
            continue;
        };
        // No speed error: one landing, at the planned speed.
        assert_eq!(ran, 1);
        assert_eq!(found.converged, inside == 1);
        let executed = execute_plan(&scene, &setup, &cfg, &found.plan, 9).unwrap();
        assert_eq!(
            executed.inside,
            inside == 1,
            "object {object} trial {trial}: predicted {inside}/{ran} inside, executed {executed:?}"
        );
        checked += 1;
    }
    assert!(
        checked >= 3,
        "only {checked} of 4 searches simulated a landing"
    );
}

#[test]
fn the_closed_loop_releases_a_fast_throw_earlier_and_lands_closer() {
    // With the true flight as predictor, a throw executed 1.5 % too fast lands long when
    // released as planned; the closed loop, seeing the executed streams, opens earlier and
    // the throw comes down where the planned one would.
    let scene = scene(&["ball_oak"], Preset::Unseen);
    let cfg = PitchConfig {
        exec_speed_sigma: 0.0,
        max_mocked: 25,
        ..PitchConfig::default()
    };
    let mut checked = 0;
    for trial in 0..5 {
        let setup = draw(&scene, &cfg, 0, trial).unwrap();
        let (found, _) = search(
            &scene,
            &Predictor::Truth,
            &cfg,
            &setup,
            Search::NelderMead,
            5,
        )
        .unwrap();
        let Some(found) = found.filter(|f| f.converged) else {
            continue;
        };
        // None: the arm cannot make the throw that fast.
        let offset = |plan: &tossnet_sim::robot::toss_plan::TossPlan| {
            execute_plan(&scene, &setup, &cfg, plan, 11)
                .ok()
                .map(|o| o.entry_offset_m.unwrap())
        };
        let release = |executed| {
            closed_release(
                &scene,
                &setup,
                &cfg,
                &Predictor::Truth,
                &found,
                executed,
                11,
            )
            .unwrap()
            .expect("a release instant")
            .0
        };
        // 1.5 % fast: released earlier.
        let fast = found.plan.aimed(0.0, 1.015);
        let Some(open) = offset(&fast) else { continue };
        let t_r = release(&fast);
        assert!(t_r < 0.0, "trial {trial}: a fast throw released at {t_r} s");
        let closed = offset(&fast.released_at(t_r)).unwrap();
        // Where the planned throw comes down (the search's miss), within about half of the
        // shift one 2 ms period makes; released as planned it lands long.
        assert!(
            closed < found.miss_m + 0.003 && (open < found.miss_m + 0.006 || closed < open),
            "trial {trial}, fast: {closed} m from the axis closed loop, {open} m open, planned {}",
            found.miss_m
        );
        // 1.5 % slow: not earlier, and no farther (past the planned release the arm may run
        // into its joint speed limits: then it opens at the last instant it can make).
        let slow = found.plan.aimed(0.0, 0.985);
        let t_r = release(&slow);
        assert!(
            t_r >= 0.0,
            "trial {trial}: a slow throw released at {t_r} s"
        );
        let (open, closed) = (
            offset(&slow).unwrap(),
            offset(&slow.released_at(t_r)).unwrap(),
        );
        assert!(
            closed <= open + 1e-9,
            "trial {trial}, slow: {closed} m from the axis closed loop, {open} m open"
        );
        checked += 1;
    }
    assert!(checked >= 2, "only {checked} of 5 trials checked");
}

fn tiny_data() -> PathBuf {
    let data = tmp("os");
    let o = GenerateOptions::new(Preset::Os, 120, data.clone())
        .with_seed(4)
        .with_shard_size(60)
        .with_sim(sim3());
    generate(&o, &|| {}).unwrap();
    data
}

fn tiny_run(data: &std::path::Path, seed: u64) -> PathBuf {
    let run = tmp(&format!("run{seed}"));
    let cfg = TrainConfig::new(
        TossNetConfig::new(Variant::TossNet)
            .with_encoder_hidden(16)
            .with_embedding(16)
            .with_decoder_hidden(16),
    )
    .with_window_s(0.2)
    .with_optimizer(
        OptimizerConfig::new()
            .with_batch_size(16)
            .with_epochs(3)
            .with_patience(3)
            .with_learning_rate(5e-3)
            .with_seed(seed),
    );
    train(data, &run, &cfg, &mut |_, _, _| {}, &mut |_| {}).unwrap();
    run
}

#[test]
fn juggling_and_pitching_run_end_to_end_with_a_trained_tossnet_and_an_ensemble() {
    let data = tiny_data();
    let runs = [tiny_run(&data, 0), tiny_run(&data, 1)];
    // The ensemble's scale brings the validation split's 2σ coverage to the Gaussian's.
    let file = calibrate(&runs, &data).unwrap();
    let c = &file.calibration;
    assert!(file.scale > 0.0 && file.scale.is_finite());
    assert!(
        (c.validation.two_sigma - NOMINAL_2SIGMA).abs() < 0.02,
        "{c:?}"
    );
    assert!(c.validation.one_sigma < c.validation.two_sigma);
    for v in [&c.test, &c.validation_raw] {
        assert!((0.0..=1.0).contains(&v.one_sigma) && v.one_sigma <= v.two_sigma);
    }
    let predictors = vec![
        Predictor::run(&runs[0]).unwrap(),
        Predictor::Baseline(PhysicsBaseline::Ballistic),
        Predictor::Truth,
        Predictor::Ensemble(Ensemble::load(&file.members, file.scale).unwrap()),
    ];
    let j = juggle(
        &scene(&["bottle"], Preset::Os),
        &predictors,
        &JuggleConfig {
            trials: 3,
            intercept_s: vec![0.3, 0.4],
            load_drop_m_s: Some(0.05),
            ..JuggleConfig::default()
        },
        &|| {},
    )
    .unwrap();
    // Every predictor at both times, with and without the load-drop re-plan; the ensemble
    // also at the time of its least σ.
    assert_eq!(j.catches.len(), 2 * 3 * 2 * 4 + 3);
    assert_eq!(j.rates.len(), 2 * 4 * 2 + 1);
    for c in j.catches.iter().filter(|c| c.policy == "min-sigma") {
        let sigmas: Vec<f64> = j
            .catches
            .iter()
            .filter(|d| d.trial == c.trial && d.policy == "fixed" && d.predictor == c.predictor)
            .filter(|d| d.reachable)
            .map(|d| d.sigma_m.unwrap())
            .collect();
        assert!(
            sigmas.iter().all(|&s| c.sigma_m.unwrap() <= s),
            "{c:?} {sigmas:?}"
        );
    }
    // The reference catches every reachable toss; its misses are the recorded flight's.
    for c in j
        .catches
        .iter()
        .filter(|c| c.predictor == "truth" && c.policy == "fixed")
    {
        assert!(c.miss_m < 1e-6);
        assert!(c.caught || !c.reachable, "{c:?}");
    }
    let tiny_pitch = || {
        pitch(
            &scene(&["ball_oak"], Preset::Unseen),
            &predictors[..2],
            &PitchConfig {
                trials_per_object: 1,
                max_mocked: 6,
                window_s: 0.01,
                fit_rolls_rad: vec![0.0, std::f64::consts::PI],
                fit_tilts_rad: vec![0.0],
                fit_tries: 1,
                land_tries: 1,
                ..PitchConfig::default()
            },
            &|| {},
        )
        .unwrap()
    };
    let p = tiny_pitch();
    // Two predictors, the four default searches.
    assert_eq!(p.pitches.len(), 2 * 4);
    for r in &p.pitches {
        // The fit and land searches screen their two rolls before their Nelder–Mead.
        let screens = r.search == "fit" || r.search == "land";
        let most = if screens { 2 + 6 + 3 } else { 8 };
        assert!(r.mocked_throws >= 1 && r.mocked_throws <= most, "{r:?}");
        assert!(r.closed.is_some());
        // Only the fit and land searches predict the opening's clearance, whenever they
        // found a throw; only land simulates landings (of a throw within its check radius,
        // at the planned speed and ± 1σ).
        let found = r.open.predicted_miss_m.is_finite();
        assert_eq!(
            r.open.predicted_clearance_m.is_some(),
            screens && found,
            "{r:?}"
        );
        if let Some([_, ran]) = r.open.predicted_landings {
            assert_eq!((r.search.as_str(), ran), ("land", 3), "{r:?}");
        }
    }
    // The ensemble with the uncertainty rule: every pitch either converged on a safe
    // candidate, or was thrown anyway with its best safe one, or was declined.
    let safe = pitch(
        &scene(&["ball_oak"], Preset::Unseen),
        &predictors[3..],
        &PitchConfig {
            trials_per_object: 1,
            max_mocked: 6,
            window_s: 0.0,
            sigma_reject: true,
            searches: vec![Search::Bisection, Search::NelderMead],
            ..PitchConfig::default()
        },
        &|| {},
    )
    .unwrap();
    assert_eq!(safe.pitches.len(), 2);
    // Same seed, same results.
    let again = tiny_pitch();
    assert_eq!(
        serde_json::to_string(
            &p.pitches
                .iter()
                .map(|r| (&r.open.reason, r.mocked_throws))
                .collect::<Vec<_>>()
        )
        .unwrap(),
        serde_json::to_string(
            &again
                .pitches
                .iter()
                .map(|r| (&r.open.reason, r.mocked_throws))
                .collect::<Vec<_>>()
        )
        .unwrap()
    );
}
