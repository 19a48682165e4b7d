//! `calibrate-tool` on a simulated excitation of a gripper that differs from the defaults:
//! the identified mass, CoM, inertia and zero offset against the simulated ones.

use tossnet_real::calibrate::excitation::{Excitation, SessionOptions};
use tossnet_real::calibrate::{calibrate_tool, export_excitation, ExcitationFiles, FILES};
use tossnet_real::config::ImportConfig;
use tossnet_sim::config::IdentifiedTool;
use tossnet_sim::robot::ToolStack;
use tossnet_sim::SimConfig;

/// A heavier gripper with its CoM off the axis and a tilted inertia (what a gripper with a
/// camera on one side is like).
fn odd_gripper() -> SimConfig {
    let mut sim = SimConfig::default();
    let nominal = ToolStack::from_config(&sim.robot);
    let z = sim.robot.gripper_com_in_sensor_m;
    sim.robot.gripper_identified = Some(IdentifiedTool {
        mass_kg: nominal.gripper_mass_kg + 0.237,
        com_in_sensor_m: [0.0031, -0.0022, z + 0.007],
        inertia_com_kg_m2: [1.9e-3, 1.6e-3, 1.1e-3, 1.5e-4, -1.0e-4, 0.8e-4],
    });
    sim
}

#[test]
fn calibrate_tool_recovers_a_non_default_gripper_to_a_gram_and_a_tenth_of_a_millimetre() {
    let truth = odd_gripper();
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    let exc = Excitation {
        duration_s: 30.0,
        ..Default::default()
    };
    let s = export_excitation(&truth, &exc, &SessionOptions::default(), &session).unwrap();
    assert!(s.ft_dropped > 0, "the session drops records");
    assert!(
        s.bias.fixed_rows::<3>(0).norm() > 0.5,
        "a zero offset of newtons: {}",
        s.bias
    );
    // The user's starting description has no identified gripper.
    let cfg = ImportConfig::load(&session.join("import.toml")).unwrap();
    assert!(cfg.sim().unwrap().robot.gripper_identified.is_none());
    let out = dir.path().join("cal");
    let files = ExcitationFiles {
        robot: session.join("robot.csv"),
        ft: session.join("ft.csv"),
    };
    let c = calibrate_tool(&files, &cfg, &out).unwrap();
    let t = truth.robot.gripper_identified.unwrap();
    let dm = (c.tool.mass_kg - t.mass_kg).abs();
    assert!(dm < 1e-3, "mass {} vs {} kg", c.tool.mass_kg, t.mass_kg);
    for k in 0..3 {
        let d = (c.tool.com_in_sensor_m[k] - t.com_in_sensor_m[k]).abs();
        assert!(
            d < 1e-4,
            "CoM[{k}] {:?} vs {:?}",
            c.tool.com_in_sensor_m,
            t.com_in_sensor_m
        );
    }
    for k in 0..6 {
        let d = (c.tool.inertia_com_kg_m2[k] - t.inertia_com_kg_m2[k]).abs();
        assert!(
            d < 1e-4,
            "inertia[{k}] {:?} vs {:?}",
            c.tool.inertia_com_kg_m2,
            t.inertia_com_kg_m2
        );
    }
    assert!(c.physically_consistent);
    for k in 0..6 {
        let tol = if k < 3 { 0.02 } else { 5e-4 };
        assert!(
            (c.bias[k] - s.bias[k]).abs() < tol,
            "bias {:?} vs {}",
            c.bias,
            s.bias
        );
    }
    // The reported errors are no larger than what the test demands, and the residual is the
    // sensor's smoothed noise, not a model error (force noise 0.06 N, 1/16 N steps).
    assert!(c.mass_std_kg < 1e-3 && c.com_std_m.iter().all(|&x| x < 1e-4));
    assert!(
        c.residual_rms[..3].iter().all(|&x| x < 0.05),
        "{:?}",
        c.residual_rms
    );
    // What was written: the description with the gripper, an import.toml pointing at it with
    // the offset.
    for f in FILES {
        assert!(out.join(f).is_file(), "{f}");
    }
    let cal = ImportConfig::load(&out.join("import.toml")).unwrap();
    assert_eq!(cal.ft.bias, c.bias);
    assert_eq!(cal.sim().unwrap().robot.gripper_identified, Some(c.tool));
    assert_eq!(cal.ft.clock, cfg.ft.clock);
    // An existing output directory is an error and nothing is overwritten.
    let again = calibrate_tool(&files, &cfg, &out).unwrap_err().to_string();
    assert!(again.contains("already exists"), "{again}");
}

/// A motion about the base axis alone leaves gravity fixed in the sensor frame: only the small
/// centripetal accelerations tell the weight from the zero offset, the errors are grams and
/// millimetres, and the fit refuses, naming the cause, and writes nothing.
#[test]
fn a_motion_about_the_base_axis_alone_is_refused() {
    let truth = odd_gripper();
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("session");
    let exc = Excitation {
        duration_s: 12.0,
        sines: Excitation::default()
            .sines
            .into_iter()
            .filter(|s| s.joint == 0)
            .collect(),
        ..Default::default()
    };
    export_excitation(&truth, &exc, &SessionOptions::default(), &session).unwrap();
    let cfg = ImportConfig::load(&session.join("import.toml")).unwrap();
    let out = dir.path().join("cal");
    let files = ExcitationFiles {
        robot: session.join("robot.csv"),
        ft: session.join("ft.csv"),
    };
    let e = calibrate_tool(&files, &cfg, &out).unwrap_err().to_string();
    assert!(e.contains("does not identify the tool"), "{e}");
    assert!(!out.exists());
}
