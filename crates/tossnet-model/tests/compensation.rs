//! F/T tool compensation: the gripper model matches the simulator's Newton–Euler reading, and
//! on ideal sensors the compensated window is the held object's own wrench (its weight, and
//! a torque that puts its CoM where the grasp put it).

mod common;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tossnet_data::loader::{Subset, TossData};
use tossnet_data::{generate, GenerateOptions, Preset};
use tossnet_model::data::compensation::ToolModel;
use tossnet_model::data::features::{build, quat_wxyz, InputWindow, FT_DIM};
use tossnet_sim::config::RobotConfig;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::ToolStack;
use tossnet_sim::sensor::ft::{true_reading, BodyMotion};

#[test]
fn gripper_reading_equals_the_simulators_newton_euler_reading() {
    let cfg = RobotConfig::default();
    let tool = ToolModel::from_robot(&cfg);
    let stack = ToolStack::from_config(&cfg);
    let mut rng = Rng::new(7);
    let mut u = |s: f64| s * (2.0 * rng.uniform() - 1.0);
    for _ in 0..20 {
        let p = Vector3::new(u(0.5), u(0.5), 0.3 + u(0.2));
        let q = UnitQuaternion::from_scaled_axis(Vector3::new(u(3.0), u(3.0), u(3.0)));
        let (v, w) = (
            Vector3::new(u(3.0), u(3.0), u(3.0)),
            Vector3::new(u(6.0), u(6.0), u(6.0)),
        );
        let (a, alpha) = (
            Vector3::new(u(30.0), u(30.0), u(30.0)),
            Vector3::new(u(60.0), u(60.0), u(60.0)),
        );
        // The simulator's gripper body, built as in `toss::true_ft_series`.
        let tcp = Isometry3::from_parts(Translation3::from(p), q);
        let r = q * stack.gripper_com_in_tcp_m;
        let rot = q.to_rotation_matrix().into_inner();
        let body = BodyMotion {
            com: p + r,
            acceleration: a + alpha.cross(&r) + w.cross(&w.cross(&r)),
            angular_velocity: w,
            angular_acceleration: alpha,
            inertia_world: rot * stack.gripper_inertia_tcp_kg_m2 * rot.transpose(),
            mass_kg: stack.gripper_mass_kg,
        };
        let want = true_reading(&(tcp * stack.sensor_in_tcp()), &body, None);
        let pose = [
            p.x as f32, p.y as f32, p.z as f32, q.w as f32, q.i as f32, q.j as f32, q.k as f32,
        ];
        let twist = [
            v.x as f32, v.y as f32, v.z as f32, w.x as f32, w.y as f32, w.z as f32,
        ];
        // The model's inputs are f32: agreement to f32 rounding.
        let got = tool.reading(&pose, &twist, &[a.x, a.y, a.z, alpha.x, alpha.y, alpha.z]);
        for k in 0..6 {
            let tol = 1e-4 * want.amax().max(1.0);
            assert!(
                (got[k] - want[k]).abs() < tol,
                "component {k}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }
    // At rest the gripper reads its weight, pointing down in the world.
    let level = [0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0];
    let g = tool.reading(&level, &[0.0; 6], &[0.0; 6]);
    assert!((g[2] + cfg.gripper_mass_kg * 9.81).abs() < 1e-2 && g[0].abs() < 1e-12);
}

#[test]
fn compensated_ft_is_the_held_objects_wrench_on_ideal_sensors() {
    let dir = common::tmp("comp");
    let mut sim = tossnet_sim::SimConfig::default();
    // Ideal readings, the default clocks' jitter kept.
    let d = tossnet_sim::config::SensorConfig::default();
    sim.sensor = tossnet_sim::config::SensorConfig {
        robot_jitter_s: d.robot_jitter_s,
        ft_jitter_s: d.ft_jitter_s,
        ..tossnet_sim::config::SensorConfig::ideal()
    };
    let o = GenerateOptions::new(Preset::Os, 6, dir.clone())
        .with_seed(3)
        .with_shard_size(6)
        .with_sim(sim);
    generate(&o, &|| {}).unwrap();
    let data = TossData::load(&dir, Subset::All).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let robot = data.manifest.sim_config.robot.clone();
    let tool = ToolModel::from_robot(&robot);
    let comp = build(
        &data,
        InputWindow {
            window_s: 1.0,
            ft_tool: Some(tool),
            release: tossnet_model::data::features::ReleaseEstimate::LastSample,
        },
    )
    .unwrap();
    let raw = build(&data, InputWindow::new(1.0)).unwrap();
    let steps = comp.tf;
    let mut errs = Vec::new();
    for i in 0..data.len() {
        // The window's first 0.4 s: the arm moves slowly before the throw.
        let mean = |f: &[f32]| {
            let mut m = [0.0f64; 6];
            for k in 0..40 {
                let r = &f[(i * steps + k) * FT_DIM..];
                for d in 0..6 {
                    m[d] += r[d] as f64 / 40.0;
                }
            }
            (
                Vector3::new(m[0], m[1], m[2]),
                Vector3::new(m[3], m[4], m[5]),
            )
        };
        let (f, tau) = mean(&comp.ft);
        let mass = data.mass_kg().row(i).to_vec()[0] as f64;
        // Weight: the object's alone (the raw reading also carries the 0.9 kg gripper).
        let weight = mass * 9.81;
        assert!(
            (f.norm() - weight).abs() < 0.03 * weight,
            "toss {i}: |f| {} N vs m g {weight} N",
            f.norm()
        );
        let (f_raw, tau_raw) = mean(&raw.ft);
        assert!(f_raw.norm() > weight + 0.8 * robot.gripper_mass_kg * 9.81);
        // First moment: tau = c × f, so the CoM's component across f is f × tau / |f|².
        let q = data.object_in_gripper_release().row(i).to_vec();
        let com_obj = data.com_in_object_m().row(i).to_vec();
        let c_grip = Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64)
            + quat_wxyz(&q[3..7])
                * Vector3::new(com_obj[0] as f64, com_obj[1] as f64, com_obj[2] as f64);
        let c = c_grip + Vector3::new(0.0, 0.0, robot.tcp_in_sensor_m);
        let across = |c: Vector3<f64>, f: Vector3<f64>| c - f * (c.dot(&f) / f.norm_squared());
        let c_perp = f.cross(&tau) / f.norm_squared();
        let err = (c_perp - across(c, f)).norm();
        eprintln!("toss {i}: CoM across the force off by {err:.2e} m");
        assert!(err < 5e-3, "toss {i}: CoM across the force off by {err} m");
        errs.push(err);
        // The uncompensated reading points at the gripper + object CoM instead.
        let c_raw = f_raw.cross(&tau_raw) / f_raw.norm_squared();
        assert!((c_raw - across(c, f_raw)).norm() > 3.0 * err.max(1e-3));
    }
    errs.sort_by(f64::total_cmp);
    assert!(
        errs[errs.len() / 2] < 1e-3,
        "median {} m",
        errs[errs.len() / 2]
    );
}

#[test]
fn configs_saved_before_the_option_read_as_raw_ft() {
    use tossnet_model::data::compensation::FtCompensation;
    use tossnet_model::data::features::ResidualFrame;
    use tossnet_model::nn::model::{TossNetConfig, Variant};
    use tossnet_model::train::TrainConfig;
    let dir = std::env::temp_dir().join(format!("tossnet-comp-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("config.json");
    // A config.json as runs wrote it before residual_frame, weight_decay, ft_compensation,
    // lr_final_fraction and model.dropout.
    let old = r#"{"model": {"variant": "tossnet", "encoder_hidden": 128, "embedding": 128,
        "decoder_hidden": 128, "waypoints": 60}, "window_s": 1.0, "w_p": 1.0, "w_o": 1.0,
        "learning_rate": 0.001, "batch_size": 64, "epochs": 30, "patience": 5, "seed": 0,
        "fold": null}"#;
    std::fs::write(&path, old).unwrap();
    let c = TrainConfig::read(&path).unwrap();
    assert_eq!(c.ft_compensation, FtCompensation::None);
    assert_eq!(c.residual_frame, ResidualFrame::World);
    assert_eq!(c.optimizer.weight_decay, 0.0);
    // phys-TossNet runs saved before the recall prior start from the identification's.
    assert!(!c.model.phys.recall && c.model.phys.recall_dropout == 0.0);
    // ... and, once recalling, keep every recalled median release (no validation).
    assert!(!c.model.phys.recall_validate_release && !c.model.phys.recall_keep_inertia);
    assert_eq!(c.model.phys.recall_refine_iterations, 0);
    assert_eq!(c.optimizer.learning_rate, 0.001);
    assert_eq!(c.optimizer.batch_size, 64);
    assert!(c.model.fused);
    assert_eq!(c.optimizer.lr_final_fraction, 1.0);
    assert_eq!(c.model.dropout, 0.0);
    // New runs compensate, use carried residuals and decay the rate by default, and a written
    // config reads back unchanged.
    let new = TrainConfig::new(TossNetConfig::new(Variant::TossNet));
    assert_eq!(new.ft_compensation, FtCompensation::Tool);
    assert_eq!(new.residual_frame, ResidualFrame::Carried);
    assert_eq!(new.optimizer.lr_final_fraction, 0.05);
    std::fs::write(&path, serde_json::to_string(&new).unwrap()).unwrap();
    let back = TrainConfig::read(&path).unwrap();
    assert_eq!(format!("{back:?}"), format!("{new:?}"));
    // A misspelt value is a one-line error naming the file.
    std::fs::write(
        &path,
        old.replace(
            "\"fold\": null",
            "\"fold\": null, \"ft_compensation\": \"tol\"",
        ),
    )
    .unwrap();
    let e = TrainConfig::read(&path).unwrap_err().to_string();
    assert!(e.contains("config.json") && e.contains("tol"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
