use super::*;
use crate::object::MassProperties;
use nalgebra::{Matrix3, Unit};

fn body(moments: Vector3<f64>, axes: UnitQuaternion<f64>, com: Vector3<f64>) -> MassProperties {
    let r = axes.to_rotation_matrix().into_inner();
    MassProperties {
        mass_kg: 0.3,
        com_in_object_m: com,
        inertia_com_object_kg_m2: r * Matrix3::from_diagonal(&moments) * r.transpose(),
        principal_moments_kg_m2: moments,
        principal_axes_in_object: r,
    }
}

/// An asymmetric body with an off-centre CoM, thrown up and tumbling.
fn tumbling_toss() -> (MassProperties, FlightInit) {
    let m = body(
        Vector3::new(1e-4, 2e-4, 3e-4),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
        Vector3::new(0.01, -0.02, 0.03),
    );
    let init = FlightInit {
        com_world: Vector3::new(0.5, -0.1, 0.4),
        com_velocity_world: Vector3::new(1.2, 0.4, 2.1),
        orientation_world: UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        angular_velocity_world: Vector3::new(3.0, -5.0, 2.0),
    };
    (m, init)
}

fn no_landing(cfg: &mut FlightConfig) {
    cfg.landing_plane_z_m = -1e6;
}

#[test]
fn translation_matches_closed_form_ballistics() {
    let mut cfg = FlightConfig::default();
    no_landing(&mut cfg);
    let (m, init) = tumbling_toss();
    let f = FlightIntegrator::new(&m, &cfg).run(&init, |_| 0.0, 0.2);
    assert_eq!(f.t_s.len(), 60);
    assert!((f.t_s[59] - 0.6).abs() < 1e-12);
    for (&t, p) in f.t_s.iter().zip(&f.com_world) {
        let expect: Vector3<f64> = init.com_world
            + init.com_velocity_world * t
            + Vector3::new(0.0, 0.0, -9.80665) * (0.5 * t * t);
        assert!(
            (p - expect).norm() <= 1e-9,
            "t={t}: {}",
            (p - expect).norm()
        );
    }
    assert!(f.valid.iter().all(|v| *v) && f.landing.is_none());
}

#[test]
fn quadratic_drag_matches_closed_form_fall() {
    // Vertical fall from rest with a = −g + k v²: v = −v_t tanh(g t / v_t),
    // z = z0 − (v_t²/g) ln cosh(g t / v_t), with terminal speed v_t = sqrt(g/k).
    let mut cfg = FlightConfig::default();
    no_landing(&mut cfg);
    cfg.drag_per_m = 0.5;
    let m = body(
        Vector3::new(1e-4, 1e-4, 1e-4),
        UnitQuaternion::identity(),
        Vector3::zeros(),
    );
    let init = FlightInit {
        com_world: Vector3::new(0.0, 0.0, 1.0),
        com_velocity_world: Vector3::zeros(),
        orientation_world: UnitQuaternion::identity(),
        angular_velocity_world: Vector3::zeros(),
    };
    let f = FlightIntegrator::new(&m, &cfg).run(&init, |_| 0.0, 0.1);
    let g = 9.80665_f64;
    let vt = (g / cfg.drag_per_m).sqrt();
    for (j, t) in f.t_s.iter().enumerate() {
        let z = 1.0 - vt * vt / g * (g * t / vt).cosh().ln();
        let v = -vt * (g * t / vt).tanh();
        assert!((f.com_world[j].z - z).abs() <= 1e-9, "t={t}");
        assert!((f.com_velocity_world[j].z - v).abs() <= 1e-9);
        assert!(f.com_world[j].xy().norm() == 0.0);
    }
    // Drag must matter here: the drag-free fall is far away.
    let last = f.com_world.last().unwrap().z;
    assert!((last - (1.0 - 0.5 * g * 0.36)).abs() > 0.1);
}

#[test]
fn tumbling_conserves_angular_momentum_and_energy() {
    // Asymmetric body spun near its unstable intermediate axis: it flips, a hard case.
    let mut cfg = FlightConfig::default();
    no_landing(&mut cfg);
    let axes = UnitQuaternion::from_euler_angles(0.4, -0.7, 0.2);
    let m = body(
        Vector3::new(2e-4, 5e-4, 6e-4),
        axes,
        Vector3::new(0.02, 0.0, -0.01),
    );
    let w_body = Vector3::new(0.2, 25.0, 0.3);
    let q0 = UnitQuaternion::from_euler_angles(1.0, 0.5, -0.3);
    let init = FlightInit {
        com_world: Vector3::zeros(),
        com_velocity_world: Vector3::new(1.0, 0.0, 2.0),
        orientation_world: q0,
        angular_velocity_world: q0 * axes * w_body,
    };
    let (l0, e0) = rotational_invariants(&m, &init.orientation_world, &init.angular_velocity_world);
    let f = FlightIntegrator::new(&m, &cfg).run(&init, |_| 0.0, 0.1);
    let mut max_angle_change: f64 = 0.0;
    for j in 0..f.t_s.len() {
        let (l, e) =
            rotational_invariants(&m, &f.orientation_world[j], &f.angular_velocity_world[j]);
        assert!((l - l0).norm() / l0.norm() <= 1e-9, "L drift at {j}");
        assert!((e - e0).abs() / e0 <= 1e-9, "E drift at {j}");
        max_angle_change = max_angle_change.max(f.orientation_world[j].angle_to(&q0));
    }
    assert!(max_angle_change > 2.0, "the body should tumble");
}

#[test]
fn symmetric_top_precesses_at_closed_form_rate() {
    // I1 = I2: body angular velocity rotates about body z at Ω = (I3 − I1)/I1 · ω3.
    let mut cfg = FlightConfig::default();
    no_landing(&mut cfg);
    let (i1, i3) = (3e-4, 1e-4);
    let m = body(
        Vector3::new(i1, i1, i3),
        UnitQuaternion::identity(),
        Vector3::zeros(),
    );
    let (wp, w3) = (4.0, 30.0);
    let init = FlightInit {
        com_world: Vector3::zeros(),
        com_velocity_world: Vector3::zeros(),
        orientation_world: UnitQuaternion::identity(),
        angular_velocity_world: Vector3::new(wp, 0.0, w3),
    };
    let f = FlightIntegrator::new(&m, &cfg).run(&init, |_| 0.0, 0.1);
    let omega = (i3 - i1) / i1 * w3;
    for j in 0..f.t_s.len() {
        let t = f.t_s[j];
        let w_body = f.orientation_world[j].inverse() * f.angular_velocity_world[j];
        let expect = Vector3::new(wp * (omega * t).cos(), wp * (omega * t).sin(), w3);
        assert!(
            (w_body - expect).norm() < 1e-8,
            "t={t}: {}",
            (w_body - expect).norm()
        );
    }
}

#[test]
fn landing_time_of_a_dropped_sphere() {
    let cfg = FlightConfig {
        landing_plane_z_m: 0.0,
        ..Default::default()
    };
    let r = 0.03;
    let m = body(
        Vector3::new(1e-4, 1e-4, 1e-4),
        UnitQuaternion::identity(),
        Vector3::zeros(),
    );
    let init = FlightInit {
        com_world: Vector3::new(0.1, 0.2, 0.5),
        com_velocity_world: Vector3::zeros(),
        orientation_world: UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vector3::x()), 0.3),
        angular_velocity_world: Vector3::zeros(),
    };
    let f = FlightIntegrator::new(&m, &cfg).run(&init, |p| p.translation.vector.z - r, r);
    let land = f.landing.expect("must land");
    let t_expect = (2.0 * (0.5 - r) / 9.80665_f64).sqrt();
    assert!(
        (land.t_s - t_expect).abs() < 1e-9,
        "{} vs {}",
        land.t_s,
        t_expect
    );
    assert!((land.com_world.z - r).abs() < 1e-9);
    let first_invalid = f.valid.iter().position(|v| !v).unwrap();
    assert!((f.t_s[first_invalid] - t_expect).abs() <= 0.01 + 1e-12);
    assert!(f.t_s[first_invalid] >= t_expect);
}

#[test]
fn a_flight_starting_after_release_is_ballistic_from_its_start_and_held_before() {
    // The object leaves the opening hand at t0 = 13 ms: waypoints at 10 ms and before come
    // from the hand, the later ones follow p0 + v (t − t0) + g (t − t0)² / 2, and its spin is
    // the same motion as a flight started at t0 (checked against run() shifted by t0).
    let mut cfg = FlightConfig::default();
    no_landing(&mut cfg);
    let (m, init) = tumbling_toss();
    let t0 = 0.013;
    let held = |t: f64| FlightInit {
        com_world: Vector3::new(t, 0.0, 0.0),
        ..init
    };
    let f = FlightIntegrator::new(&m, &cfg).run_from(&init, t0, held, |_| 0.0, 0.2);
    assert_eq!(f.t_s.len(), 60);
    assert_eq!(
        f.com_world[0],
        Vector3::new(0.01, 0.0, 0.0),
        "the held waypoint"
    );
    for (&t, p) in f.t_s.iter().zip(&f.com_world).skip(1) {
        let tau = t - t0;
        let expect: Vector3<f64> = init.com_world
            + init.com_velocity_world * tau
            + Vector3::new(0.0, 0.0, -9.80665) * (0.5 * tau * tau);
        assert!(
            (p - expect).norm() <= 1e-9,
            "t={t}: {}",
            (p - expect).norm()
        );
    }
    // Orientation: a flight from t0 sampled at the waypoints equals one from 0 sampled 13 ms
    // earlier, to the integrator's accuracy (RK4 at ≤ 0.1 ms).
    let mut fine = cfg.clone();
    fine.waypoint_rate_hz = 1000.0;
    let from0 = FlightIntegrator::new(&m, &fine).run(&init, |_| 0.0, 0.2);
    for (j, q) in f.orientation_world.iter().enumerate().skip(1) {
        let k = ((f.t_s[j] - t0) * 1000.0).round() as usize; // from0 sample at t − t0
        let err = q.angle_to(&from0.orientation_world[k - 1]);
        assert!(err < 1e-9, "waypoint {j}: {err} rad");
    }
}
