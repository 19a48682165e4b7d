//! Arms from URDF: the URDF UR5 against the DH UR5, the IRB 1100 against its drawing, the
//! chain's Jacobian against differentiated forward kinematics, DLS IK round trips, and one-line
//! errors for URDFs the simulator cannot use.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::path::PathBuf;
use tossnet_sim::config::SimConfig;
use tossnet_sim::rng::Rng;
use tossnet_sim::robot::arm::Arm;
use tossnet_sim::robot::chain::ArmDescription;
use tossnet_sim::robot::tracking::HOME_Q;
use tossnet_sim::robot::ur5::Ur5;

fn robots() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../robots")
}

fn tcp() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.01, -0.02, 0.17),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
    )
}

fn random_q(rng: &mut Rng, arm: &Arm) -> [f64; 6] {
    std::array::from_fn(|i| rng.range(arm.lower_rad[i], arm.upper_rad[i]))
}

fn pose_diff(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    let dp = (a.translation.vector - b.translation.vector).amax();
    dp.max((a.rotation.inverse() * b.rotation).angle())
}

fn ur5_urdf(base: &str) -> ArmDescription {
    ArmDescription::from_urdf_file(&robots().join("ur5.urdf"), Some(base), None, HOME_Q).unwrap()
}

#[test]
fn the_urdf_ur5_is_the_dh_ur5_to_1e_9() {
    let d = ur5_urdf("base");
    assert_eq!(d.flange_link, "tool0");
    assert_eq!(d.joints[0].name, "shoulder_pan_joint");
    let urdf = Arm::from_description(&d, tcp());
    assert!(
        urdf.has_analytic_ik(),
        "the UR5 URDF runs on the analytic IK"
    );
    let dh = Ur5::with_tcp(tcp());
    // The same kinematics evaluated by the general chain (base_link = base turned by π):
    let chain_arm = Arm::from_description(&ur5_urdf("base_link"), tcp());
    assert!(!chain_arm.has_analytic_ik());
    let rz_pi = Isometry3::rotation(Vector3::new(0.0, 0.0, std::f64::consts::PI));
    let mut rng = Rng::new(7);
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let q = random_q(&mut rng, &urdf);
        let via_chain = rz_pi * chain_arm.tcp_pose(&q);
        worst = worst.max(pose_diff(&via_chain, &dh.tcp_pose(&q)));
        let j_chain = rz_pi.rotation.to_rotation_matrix();
        let jc = chain_arm.jacobian(&q);
        let jd = dh.jacobian(&q);
        for c in 0..6 {
            let v = j_chain * jc.fixed_view::<3, 1>(0, c);
            let w = j_chain * jc.fixed_view::<3, 1>(3, c);
            worst = worst.max((v - jd.fixed_view::<3, 1>(0, c)).amax());
            worst = worst.max((w - jd.fixed_view::<3, 1>(3, c)).amax());
        }
    }
    assert!(worst < 1e-9, "URDF vs DH UR5: {worst:.3e}");
}

#[test]
fn chain_ik_agrees_with_the_analytic_ur5_ik() {
    let analytic = Arm::from_description(&ur5_urdf("base"), tcp());
    let chain = Arm::from_description(&ur5_urdf("base_link"), tcp());
    let rz_pi = Isometry3::rotation(Vector3::new(0.0, 0.0, std::f64::consts::PI));
    let mut rng = Rng::new(3);
    for _ in 0..100 {
        let q: [f64; 6] = std::array::from_fn(|i| HOME_Q[i] + rng.range(-0.6, 0.6));
        let target = analytic.tcp_pose(&q);
        // A seed 0.05 rad away on every joint: tracking's IK calls start far closer.
        let seed: [f64; 6] = std::array::from_fn(|i| q[i] + rng.range(-0.05, 0.05));
        let qa = analytic.ik_near(&target, &seed).unwrap();
        let qc = chain.ik_near(&(rz_pi.inverse() * target), &seed).unwrap();
        for k in 0..6 {
            assert!((qa[k] - q[k]).abs() < 1e-8, "analytic {qa:?} vs {q:?}");
            assert!((qc[k] - q[k]).abs() < 1e-8, "chain {qc:?} vs {q:?}");
        }
    }
}

fn irb1100() -> Arm {
    let d = ArmDescription::from_urdf_file(
        &robots().join("abb_irb1100_4_058.urdf"),
        None,
        None,
        [0.0, 0.3, 0.3, 0.0, 0.9, 0.0],
    )
    .unwrap();
    Arm::from_description(&d, Isometry3::identity())
}

#[test]
fn irb1100_flange_at_zero_matches_the_dimension_drawing() {
    let arm = irb1100();
    assert!(!arm.has_analytic_ik());
    // Upper arm up, forearm forward: flange 300 + 63.4 mm in front of axis 1, at 327 + 280 + 10 mm,
    // its z (the flange normal) along +x.
    let f = arm.flange_pose(&[0.0; 6]);
    let p = f.translation.vector;
    assert!((p - Vector3::new(0.3634, 0.0, 0.617)).amax() < 1e-12, "{p}");
    assert!((f.rotation * Vector3::z() - Vector3::x()).amax() < 1e-12);
    // Axis 2 by +90° lays the arm forward: the flange then lies 0.327 + 0.010·... below.
    let f = arm.flange_pose(&[0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
    let p = f.translation.vector;
    assert!(
        (p - Vector3::new(0.280 + 0.010, 0.0, 0.327 - 0.3634)).amax() < 1e-12,
        "{p}"
    );
    // Limits as in the file (degrees of ABB's working ranges).
    assert!((arm.lower_rad[2].to_degrees() + 205.0).abs() < 1e-9);
    assert!((arm.speed_limit_rad_s[5].to_degrees() - 750.0).abs() < 1e-9);
}

#[test]
fn chain_jacobian_is_the_derivative_of_forward_kinematics() {
    let arm = irb1100();
    let mut rng = Rng::new(11);
    let h = 1e-6;
    for _ in 0..50 {
        let q = random_q(&mut rng, &arm);
        let j = arm.jacobian(&q);
        for c in 0..6 {
            let (mut qp, mut qm) = (q, q);
            qp[c] += h;
            qm[c] -= h;
            let (tp, tm) = (arm.tcp_pose(&qp), arm.tcp_pose(&qm));
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
            assert!((v - j.fixed_view::<3, 1>(0, c)).amax() < 1e-8, "v col {c}");
            assert!((w - j.fixed_view::<3, 1>(3, c)).amax() < 1e-8, "w col {c}");
        }
    }
}

#[test]
fn chain_ik_round_trips_on_the_irb1100() {
    let arm = irb1100();
    let mut rng = Rng::new(5);
    let mut n = 0;
    while n < 100 {
        let q: [f64; 6] = std::array::from_fn(|i| arm.home_q_rad[i] + rng.range(-0.5, 0.5));
        if arm.jacobian(&q).svd(false, false).singular_values.min() < 0.02 {
            continue;
        }
        n += 1;
        let target = arm.tcp_pose(&q);
        let seed: [f64; 6] = std::array::from_fn(|i| q[i] + rng.range(-0.03, 0.03));
        let qi = arm.ik_near(&target, &seed).unwrap();
        assert!(pose_diff(&arm.tcp_pose(&qi), &target) < 1e-10);
        for k in 0..6 {
            assert!((qi[k] - q[k]).abs() < 1e-7, "{qi:?} vs {q:?}");
        }
        let qh = arm.ik_from_home(&target).unwrap();
        assert!(pose_diff(&arm.tcp_pose(&qh), &target) < 1e-10);
    }
    // Out of reach: an error, not a wrong answer.
    let far = Isometry3::translation(1.5, 0.0, 0.5);
    assert!(arm.ik_from_home(&far).is_err());
}

#[test]
fn a_config_with_a_urdf_arm_round_trips_and_the_default_has_no_arm_key() {
    let mut cfg = SimConfig::default();
    let json = serde_json::to_string(&cfg).unwrap();
    assert!(!json.contains("\"arm\""), "the default config is unchanged");
    cfg.robot.arm = Some(ur5_urdf("base"));
    let text = toml::to_string(&cfg).unwrap();
    let back: SimConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    cfg.validate().unwrap();
    cfg.robot.arm.as_mut().unwrap().joints[2].velocity_rad_s = -1.0;
    let e = cfg.validate().unwrap_err().to_string();
    assert!(e.contains("robot.arm.joints[2] (elbow_joint)"), "{e}");
}

fn load_err(text: &str) -> String {
    ArmDescription::from_urdf_str(text, "bad.urdf", None, None, HOME_Q)
        .unwrap_err()
        .to_string()
}

#[test]
fn unusable_urdfs_are_one_line_errors_naming_file_and_joint() {
    let ur5 = std::fs::read_to_string(robots().join("ur5.urdf")).unwrap();
    let cases = [
        ("<robot name=\"x\"><link", "bad.urdf: "),
        (
            &ur5.replacen("type=\"revolute\"", "type=\"prismatic\"", 1),
            "joint shoulder_pan_joint: type Prismatic is not supported",
        ),
        (
            &ur5.replacen("type=\"revolute\"", "type=\"fixed\"", 1),
            "5 revolute joints",
        ),
        (
            &ur5.replacen("velocity=\"3.141592653589793\"", "velocity=\"0\"", 1),
            "joint shoulder_pan_joint: limit velocity 0",
        ),
        (
            &ur5.replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>", 1),
            "joint shoulder_pan_joint: axis",
        ),
        (
            &ur5.replace("<link name=\"wrist_2_link\"/>", ""),
            "joint wrist_2_joint: names link \"wrist_2_link\"",
        ),
    ];
    for (text, want) in cases {
        let e = load_err(text);
        assert!(e.contains(want), "{e:?} should contain {want:?}");
        assert!(e.starts_with("bad.urdf: "), "{e}");
        assert!(!e.contains('\n'), "{e}");
    }
    let e = ArmDescription::from_urdf_str(&ur5, "u.urdf", Some("nope"), None, HOME_Q)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "u.urdf: base_link: no link named \"nope\"");
    let e = ArmDescription::from_urdf_str(&ur5, "u.urdf", Some("wrist_1_link"), None, HOME_Q)
        .unwrap_err()
        .to_string();
    assert!(e.contains("moves with joint"), "{e}");
    let e = ArmDescription::from_urdf_file(&robots().join("missing.urdf"), None, None, HOME_Q)
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.urdf: "), "{e}");
}
