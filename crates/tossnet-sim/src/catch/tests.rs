use super::*;
use crate::config::FlightConfig;
use crate::flight::{Flight, FlightIntegrator};
use crate::grasp::in_hand::Grasp;
use crate::object::ObjectLibrary;

/// A cube flying from a release state, and the grasp across its x faces.
fn flight_of(object: &ObjectSpec) -> Flight {
    let init = FlightInit {
        com_world: Vector3::new(0.3, 0.0, 0.4),
        com_velocity_world: Vector3::new(1.6, 0.2, 1.5),
        orientation_world: UnitQuaternion::from_euler_angles(0.2, -0.3, 0.5),
        angular_velocity_world: Vector3::new(0.5, -1.5, 1.0),
    };
    let cfg = FlightConfig::default();
    FlightIntegrator::new(&object.mass, &cfg).run(
        &init,
        |p| object.min_z_world(p),
        object.bounding_radius_m(),
    )
}

/// The intercept at waypoint `j` of the true flight, the hand's axes those of `grasp` carried by
/// the object, moved by `offset_in_hand_m` in the hand's frame.
fn intercept_at(
    flight: &Flight,
    j: usize,
    grasp: &Grasp,
    offset_in_hand_m: Vector3<f64>,
    cfg: &CatcherConfig,
) -> Intercept {
    let hand_in_object = grasp.object_in_gripper.inverse().rotation;
    let rot = flight.orientation_world[j] * hand_in_object;
    Intercept {
        t_s: flight.t_s[j],
        pose_world: crate::math::iso(flight.com_world[j] + rot * offset_in_hand_m, rot),
        // The grasp across the object's x faces is centred on its CoM (symmetric objects).
        com_in_hand_m: -offset_in_hand_m,
        velocity_world: flight.com_velocity_world[j],
        angular_velocity_world: flight.angular_velocity_world[j],
        gap_m: grasp.width_m + 2.0 * cfg.clearance_m,
    }
}

fn catch_with(object: &ObjectSpec, offset: Vector3<f64>) -> CatchOutcome {
    let grasp_cfg = GraspConfig::default();
    let width = object.width_along_m(&Vector3::x());
    let grasp = Grasp::across_object_x(width);
    let flight = flight_of(object);
    let j = 39; // t = 0.4 s
    let cfg = CatcherConfig {
        reach_center_m: flight.com_world[j].into(),
        // Limits out of the way: this is about the contact physics of the catch.
        max_accel_m_s2: 100.0,
        max_speed_m_s: 5.0,
        ..CatcherConfig::default()
    };
    let ic = intercept_at(&flight, j, &grasp, offset, &cfg);
    let home = Isometry3::from_parts(
        (flight.com_world[j] + Vector3::new(0.25, 0.0, -0.1)).into(),
        UnitQuaternion::from_scaled_axis(-flight.angular_velocity_world[j] * 0.4)
            * ic.pose_world.rotation,
    );
    let motion = CatchMotion::plan(&cfg, &home, ic).expect("reachable");
    // The rapier phase starts at a waypoint before the intercept, from the true state there.
    let k = j - 3;
    let state = FlightInit {
        com_world: flight.com_world[k],
        com_velocity_world: flight.com_velocity_world[k],
        orientation_world: flight.orientation_world[k],
        angular_velocity_world: flight.angular_velocity_world[k],
    };
    simulate_catch(&grasp_cfg, &cfg, object, &motion, &state, flight.t_s[k])
}

#[test]
fn a_catch_at_the_true_state_holds_and_one_5_cm_off_misses() {
    let lib = ObjectLibrary::builtin();
    for name in ["cube_wood", "cylinder_aluminium", "ball_oak"] {
        let object = lib.get(name).unwrap();
        let good = catch_with(object, Vector3::zeros());
        assert!(good.caught, "{name}: {good:?}");
        for off in [Vector3::new(0.05, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.05)] {
            let bad = catch_with(object, off);
            assert!(!bad.caught, "{name} {off:?}: {bad:?}");
        }
    }
}

/// An intercept at 0.4 s, the object moving and spinning.
fn moving_intercept() -> Intercept {
    Intercept {
        t_s: 0.4,
        pose_world: crate::math::iso(
            Vector3::new(1.0, 0.1, 0.2),
            UnitQuaternion::from_euler_angles(0.3, 0.0, 0.2),
        ),
        com_in_hand_m: Vector3::new(0.0, 0.01, 0.03),
        velocity_world: Vector3::new(1.5, 0.0, -1.0),
        angular_velocity_world: Vector3::new(0.0, 2.0, 0.0),
        gap_m: 0.07,
    }
}

#[test]
fn the_catch_motion_meets_its_boundary_conditions_and_limits() {
    let cfg = CatcherConfig::default();
    let home = Isometry3::translation(0.9, 0.0, 0.3);
    let ic = moving_intercept();
    let m = CatchMotion::plan(&cfg, &home, ic).unwrap();
    let s0 = m.state(0.0);
    assert!((s0.pose.translation.vector - home.translation.vector).norm() < 1e-12);
    assert!(s0.velocity.norm() < 1e-12 && s0.angular_velocity.norm() < 1e-12);
    let si = m.state(ic.t_s);
    assert!((si.pose.translation.vector - ic.pose_world.translation.vector).norm() < 1e-12);
    assert!(si.pose.rotation.angle_to(&ic.pose_world.rotation) < 1e-9);
    // The hand point moves with the object: v_com − ω × (R c).
    let arm = ic.pose_world.rotation * ic.com_in_hand_m;
    assert!(
        (si.velocity - (ic.velocity_world - ic.angular_velocity_world.cross(&arm))).norm() < 1e-12
    );
    // Continuous into the follow and brake phases, at rest at the end.
    for t in [m.matched_s, ic.t_s, m.brake_start_s, m.rest_s()] {
        let (a, b) = (m.state(t - 1e-9), m.state(t + 1e-9));
        assert!((a.pose.translation.vector - b.pose.translation.vector).norm() < 1e-8);
        assert!((a.velocity - b.velocity).norm() < 1e-6, "{t}");
    }
    let end = m.state(m.rest_s() + 0.1);
    assert!(end.velocity.norm() < 1e-12 && end.angular_velocity.norm() < 1e-12);
    // Following: the CoM where the hand holds it is on the free flight of the intercept state,
    let s = 0.05;
    let f = m.state(ic.t_s + s);
    let expect = ic.pose_world.translation.vector
        + arm
        + ic.velocity_world * s
        + 0.5 * gravity_world() * s * s;
    let held = f.pose * nalgebra::Point3::from(ic.com_in_hand_m);
    assert!((held.coords - expect).norm() < 1e-12);
    // and the hand's velocity is the derivative of its pose.
    let h = 1e-6;
    let fd = (m.state(ic.t_s + s + h).pose.translation.vector
        - m.state(ic.t_s + s - h).pose.translation.vector)
        / (2.0 * h);
    assert!((fd - f.velocity).norm() < 1e-6);
    // Too far too soon: refused with the limit it breaks.
    let far = Intercept { t_s: 0.1, ..ic };
    let err = CatchMotion::plan(&cfg, &Isometry3::translation(0.3, 0.5, 0.3), far).unwrap_err();
    assert!(
        err.0.contains("above the limit") || err.0.contains("reach"),
        "{err}"
    );
}

#[test]
fn a_replanned_catch_takes_over_smoothly_and_meets_the_new_intercept() {
    // The hand moves on a first plan, then re-plans at 50 ms for an intercept 3 cm away (what
    // the load drop of a disturbed release says): until then it is the first motion, at the
    // take-over its pose and velocity are continuous, and it meets the new intercept exactly.
    let cfg = CatcherConfig::default();
    let home = Isometry3::translation(0.9, 0.0, 0.3);
    let ic = moving_intercept();
    let first = CatchMotion::plan(&cfg, &home, ic).unwrap();
    let moved = Intercept {
        pose_world: crate::math::iso(
            ic.pose_world.translation.vector + Vector3::new(0.0, 0.03, 0.0),
            ic.pose_world.rotation,
        ),
        velocity_world: ic.velocity_world + Vector3::new(0.0, 0.1, 0.0),
        ..ic
    };
    let at = 0.05;
    let second = first.replan(&cfg, moved, at).unwrap();
    for t in [0.0, 0.02, at - 1e-6] {
        let (a, b) = (first.state(t), second.state(t));
        assert_eq!(a.pose, b.pose, "{t}");
    }
    let (a, b) = (second.state(at - 1e-9), second.state(at + 1e-9));
    assert!((a.pose.translation.vector - b.pose.translation.vector).norm() < 1e-8);
    assert!(a.pose.rotation.angle_to(&b.pose.rotation) < 1e-8);
    assert!((a.velocity - b.velocity).norm() < 1e-6);
    assert!((a.angular_velocity - b.angular_velocity).norm() < 1e-6);
    let si = second.state(moved.t_s);
    assert!((si.pose.translation.vector - moved.pose_world.translation.vector).norm() < 1e-12);
    assert!(si.pose.rotation.angle_to(&moved.pose_world.rotation) < 1e-9);
    // A re-plan after the approach has ended is refused.
    assert!(first.replan(&cfg, moved, 0.39).is_err());
}
