use super::*;
use crate::config::{FlightConfig, GraspConfig};
use crate::flight::FlightIntegrator;
use crate::object::ObjectLibrary;

/// A flight from `p0` whose CoM comes down through the centre of the rim plane of `cup` after
/// `t_s`, its launch velocity scaled by `scale`. Steep (81° below the horizontal at the rim):
/// at 63° a 30 × 40 mm block's corners sweep outside a 70 mm circle while it passes the rim.
fn pitched(object: &ObjectSpec, cup: &Cup, cfg: &CupConfig, t_s: f64, scale: f64) -> Flight {
    let p0 = Vector3::new(0.45, 0.05, 0.75);
    let target = cup.rim_center(cfg);
    let g = crate::math::gravity_world();
    let v = (target - p0 - 0.5 * g * t_s * t_s) / t_s;
    let init = FlightInit {
        com_world: p0,
        com_velocity_world: v * scale,
        // Long axis (object z for these) vertical, not tumbling: the object fits the opening.
        orientation_world: UnitQuaternion::identity(),
        angular_velocity_world: Vector3::zeros(),
    };
    let flight_cfg = FlightConfig::default();
    FlightIntegrator::new(&object.mass, &flight_cfg).run(
        &init,
        |p| object.min_z_world(p),
        object.bounding_radius_m(),
    )
}

#[test]
fn a_pitch_through_the_rim_centre_lands_inside_and_a_short_one_does_not() {
    let lib = ObjectLibrary::builtin();
    let (grasp, cfg) = (GraspConfig::default(), CupConfig::default());
    let cup = Cup {
        base_world: Vector3::new(0.7, 0.1, 0.1),
    };
    for name in ["ball_oak", "cuboid_aluminium", "capsule_aluminium"] {
        let object = lib.get(name).unwrap();
        let good = simulate_landing(
            &grasp,
            &cfg,
            &cup,
            object,
            &pitched(object, &cup, &cfg, 0.45, 1.0),
        );
        assert!(good.inside, "{name}: {good:?}");
        assert!(good.entry_offset_m.unwrap() < 1e-3, "{name}: {good:?}");
        let short = simulate_landing(
            &grasp,
            &cfg,
            &cup,
            object,
            &pitched(object, &cup, &cfg, 0.45, 0.8),
        );
        assert!(!short.inside, "{name}: {short:?}");
    }
}

#[test]
fn a_dropped_object_comes_to_rest_on_the_bottom() {
    let lib = ObjectLibrary::builtin();
    let (grasp, cfg) = (GraspConfig::default(), CupConfig::default());
    let cup = Cup {
        base_world: Vector3::new(0.3, -0.2, 0.0),
    };
    let ball = lib.get("ball_oak").unwrap();
    let r = ball.bounding_radius_m();
    let start = FlightInit {
        com_world: cup.rim_center(&cfg) + Vector3::z() * (r + 0.01),
        com_velocity_world: Vector3::zeros(),
        orientation_world: UnitQuaternion::identity(),
        angular_velocity_world: Vector3::zeros(),
    };
    let out = land(&grasp, &cfg, &cup, ball, &start);
    assert!(out.inside, "{out:?}");
    // At rest on the bottom's inner face: the CoM one radius above it, on the axis.
    let [x, y, z] = out.final_com_in_cup_m;
    assert!((z - (cfg.wall_m + r)).abs() < 1e-3, "{out:?}");
    assert!(x.hypot(y) < 1e-3, "{out:?}");
}

#[test]
fn the_rim_crossing_interpolates_the_descending_pass() {
    let t = [0.0, 0.1, 0.2, 0.3];
    let p = [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.1, 0.0, 0.3),
        Vector3::new(0.2, 0.0, 0.2),
        Vector3::new(0.3, 0.0, 0.0),
    ];
    // The rising pass through 0.1 does not count; the descending one between 0.2 and 0.3 does.
    let (tc, pc) = rim_crossing(&t, &p, 0.1).unwrap();
    assert!((tc - 0.25).abs() < 1e-12 && (pc.x - 0.25).abs() < 1e-12);
    assert!(rim_crossing(&t, &p, 0.5).is_none());
}
