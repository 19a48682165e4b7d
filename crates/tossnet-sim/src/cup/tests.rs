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

#[test]
fn the_openings_clearance_is_the_inner_radius_minus_the_outlines_farthest_reach() {
    let lib = ObjectLibrary::builtin();
    let cfg = CupConfig::default();
    let cup = Cup {
        base_world: Vector3::new(0.6, -0.2, 0.3),
    };
    let axis = cup.rim_center(&cfg);
    let r = cfg.inner_radius_m();
    // A 60 mm ball whose centre is 2 mm off the axis: r − 30 mm − 2 mm.
    let ball = lib.get("ball_oak").unwrap();
    let rho = ball.bounding_radius_m();
    let centre = axis + Vector3::new(-0.002, 0.0, 0.01) - ball.mass.com_in_object_m;
    let pose = Isometry3::translation(centre.x, centre.y, centre.z);
    let c = cup.opening_clearance_m(&cfg, ball, &pose);
    assert!((c - (r - rho - 0.002)).abs() < 1e-9, "{c}");
    // A 30 × 40 × 70 mm block on the axis: with its long side vertical the outline is a
    // 30 × 40 rectangle (half-diagonal 25 mm); lying with its 40 mm side vertical, 30 × 70
    // (38.1 mm, it does not fit); turned about the vertical, the same outline.
    let block = lib.get("cuboid_aluminium").unwrap();
    let com = block.mass.com_in_object_m;
    let at = |q: UnitQuaternion<f64>| {
        Isometry3::from_parts(nalgebra::Translation3::from(axis - q * com), q)
    };
    let upright = cup.opening_clearance_m(&cfg, block, &at(UnitQuaternion::identity()));
    assert!((upright - (r - 0.025)).abs() < 1e-5, "{upright}");
    let lying = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
    let flat = cup.opening_clearance_m(&cfg, block, &at(lying));
    let half_diag = (0.035_f64.powi(2) + 0.015_f64.powi(2)).sqrt();
    assert!((flat - (r - half_diag)).abs() < 1e-5, "{flat}");
    assert!(
        flat < 0.0,
        "a block lying flat does not fit a 70 mm opening"
    );
    let turned = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.7) * lying;
    let c = cup.opening_clearance_m(&cfg, block, &at(turned));
    assert!((c - flat).abs() < 1e-5, "{c} vs {flat}");
    // The volume's centre of a one-material object is its centre of mass.
    assert!((block.shape_centroid_in_object_m() - com).norm() < 1e-12);
}
