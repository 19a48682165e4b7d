//! Antipodal parallel-jaw grasp sampling, standing in for the paper's GraspIt grasp set.
//!
//! A candidate closes the jaws along a random line through the object: the two outermost surface
//! hits along the line are the contacts. It is kept if the width fits the stroke, both surface
//! normals lie inside the friction cone, neither pad nor the palm penetrates the object, and a
//! rapier simulation shows the object held still under gravity in two gripper orientations.

use super::in_hand::{Grasp, InHandSim};
use crate::config::GraspConfig;
use crate::object::to_rapier_pose;
use crate::object::ObjectSpec;
use crate::rng::Rng;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rapier3d::parry::query::{intersection_test, Ray};
use rapier3d::prelude::{SharedShape, Vector};

/// Grasps of one object that passed all checks.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct GraspSet {
    /// Object name.
    pub object: String,
    /// Verified grasps.
    pub grasps: Vec<Grasp>,
    /// Candidates tried.
    pub candidates: usize,
}

fn vec_f(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// Sample up to `cfg.grasps_per_object` verified grasps; Err if fewer than
/// `cfg.min_grasps_per_object` exist within the candidate budget.
pub fn sample_grasps(
    object: &ObjectSpec,
    cfg: &GraspConfig,
    rng: &mut Rng,
) -> Result<GraspSet, crate::SimError> {
    sample(object, cfg, rng).map_err(crate::SimError::Grasp)
}

fn sample(object: &ObjectSpec, cfg: &GraspConfig, rng: &mut Rng) -> Result<GraspSet, String> {
    let shape = object.shared_shape();
    let mu = object
        .parts
        .iter()
        .map(|p| p.friction)
        .fold(f64::INFINITY, f64::min);
    let cone_cos = (0.7 * mu.atan()).cos();
    let reach = 2.0 * object.bounding_radius_m() + 0.1;
    let aabb = shape.compute_local_aabb();
    let (lo, hi) = (aabb.mins, aabb.maxs);
    let mut grasps = Vec::new();
    let budget = 2000 * cfg.grasps_per_object.max(16);
    let mut candidates = 0;
    while grasps.len() < cfg.grasps_per_object && candidates < budget {
        candidates += 1;
        // A surface point hit from a random outside direction; the jaws close along its normal
        // (a flat pad seats flush on a face only when aligned with it), and the opposite contact
        // is the outermost surface on the far side of that line.
        let c = Vector3::new(
            rng.range(lo.x as f64, hi.x as f64),
            rng.range(lo.y as f64, hi.y as f64),
            rng.range(lo.z as f64, hi.z as f64),
        );
        let u = rng.unit_vector();
        let Some((p_plus, d)) = cast(&shape, &(c + u * reach), &(-u), 2.0 * reach) else {
            continue;
        };
        let Some((p_minus, n_minus)) = cast(&shape, &(p_plus - d * (2.0 * reach)), &d, 2.0 * reach)
        else {
            continue;
        };
        let n_plus = d;
        let width = (p_plus - p_minus).dot(&d);
        if width < 0.01 || width > cfg.stroke_m - 0.005 {
            continue;
        }
        if !antipodal(&shape, &p_plus, &n_plus, &d, cone_cos)
            || !antipodal(&shape, &p_minus, &n_minus, &(-d), cone_cos)
        {
            continue;
        }
        // Gripper frame in the object frame: y = closing axis d, z = random approach ⟂ d.
        let mid = p_plus - d * (0.5 * (p_plus - p_minus).dot(&d));
        let mut z = rng.unit_vector();
        z -= d * z.dot(&d);
        if z.norm() < 1e-3 {
            continue;
        }
        z.normalize_mut();
        let x = d.cross(&z);
        let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, d, z]));
        let gripper_in_object = Isometry3::from_parts(
            Translation3::from(mid),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        if collides(&shape, &gripper_in_object, width, cfg) {
            continue;
        }
        let grasp = Grasp {
            object_in_gripper: gripper_in_object.inverse(),
            width_m: width,
        };
        if holds_statically(object, &grasp, cfg) {
            grasps.push(grasp);
        }
    }
    // Objects with few stable parallel-jaw grasps keep the ones found, down to a minimum.
    if grasps.len() < cfg.min_grasps_per_object.min(cfg.grasps_per_object) {
        return Err(format!(
            "object '{}': found only {} stable grasps (need {}) in {} candidates (too wide, too heavy or too slippery for the 2F-85?)",
            object.name,
            grasps.len(),
            cfg.min_grasps_per_object,
            candidates
        ));
    }
    Ok(GraspSet {
        object: object.name.clone(),
        grasps,
        candidates,
    })
}

fn cast(
    shape: &SharedShape,
    origin: &Vector3<f64>,
    dir: &Vector3<f64>,
    max: f64,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let ray = Ray::new(vec_f(origin), vec_f(dir));
    let hit = shape.cast_local_ray_and_get_normal(&ray, max as f32, true)?;
    let p = origin + dir * hit.time_of_impact as f64;
    let n = Vector3::new(
        hit.normal.x as f64,
        hit.normal.y as f64,
        hit.normal.z as f64,
    );
    Some((p, n))
}

/// Is pushing along −`d` at `p` (surface normal `n` there) inside the contact's friction cone?
///
/// At a face the normal must lie within the cone. At an edge or vertex of a polyhedron (flat pads
/// grasp a tetrahedron across opposite edges) the normal is the cone spanned by the adjacent
/// faces' normals, probed by casting rays 0.5 mm around the contact: `d` must lie between two of
/// them, or within the friction cone of one.
fn antipodal(
    shape: &SharedShape,
    p: &Vector3<f64>,
    n: &Vector3<f64>,
    d: &Vector3<f64>,
    cone_cos: f64,
) -> bool {
    if n.dot(d) >= cone_cos {
        return true;
    }
    let e1 = if d.x.abs() < 0.9 {
        d.cross(&Vector3::x())
    } else {
        d.cross(&Vector3::y())
    }
    .normalize();
    let e2 = d.cross(&e1);
    let mut normals = vec![*n];
    for off in [e1, -e1, e2, -e2] {
        let o = p + off * 5e-4 + d * 0.01;
        if let Some((_, m)) = cast(shape, &o, &(-d), 0.02) {
            normals.push(m);
        }
    }
    let angle = |a: &Vector3<f64>, b: &Vector3<f64>| a.dot(b).clamp(-1.0, 1.0).acos();
    normals.iter().any(|m| m.dot(d) >= cone_cos)
        || normals.iter().enumerate().any(|(i, a)| {
            normals[i + 1..]
                .iter()
                .any(|b| angle(a, d) + angle(d, b) <= angle(a, b) + 0.02)
        })
}

/// Pads (1 mm outside the contact planes) or the palm intersect the object?
fn collides(
    shape: &SharedShape,
    gripper_in_object: &Isometry3<f64>,
    width: f64,
    cfg: &GraspConfig,
) -> bool {
    let (px, pz, pt) = (
        0.5 * cfg.pad_width_m,
        0.5 * cfg.pad_length_m,
        0.5 * cfg.pad_thickness_m,
    );
    let pad = SharedShape::cuboid(px as f32, pt as f32, pz as f32);
    let palm_depth = 0.02;
    let palm = SharedShape::cuboid(
        0.03,
        (0.5 * cfg.stroke_m + 2.0 * pt) as f32,
        palm_depth as f32,
    );
    let boxes = [
        (
            pad.clone(),
            Vector3::new(0.0, -(0.5 * width + pt + 0.001), 0.0),
        ),
        (pad, Vector3::new(0.0, 0.5 * width + pt + 0.001, 0.0)),
        (
            palm,
            Vector3::new(0.0, 0.0, -(cfg.palm_offset_m + palm_depth)),
        ),
    ];
    let obj_pose = to_rapier_pose(&Isometry3::identity());
    boxes.iter().any(|(b, off)| {
        let pose = to_rapier_pose(&(gripper_in_object * Translation3::from(*off)));
        intersection_test(&obj_pose, shape.as_ref(), &pose, b.as_ref())
            .map(|r| r.intersecting)
            .unwrap_or(true)
    })
}

/// Hold the object at rest with the weakest configured grip, gravity pulling it out along the
/// approach axis and sideways along the pads; the grasp must not slip.
pub fn holds_statically(object: &ObjectSpec, grasp: &Grasp, cfg: &GraspConfig) -> bool {
    let down = -Vector3::z();
    let orientations = [
        // Approach axis pointing down: the object hangs from the pads.
        crate::math::rotation_between(&Vector3::z(), &down),
        // Pad width axis (x) pointing down.
        crate::math::rotation_between(&Vector3::x(), &down),
    ];
    let steps = (cfg.verify_hold_s / cfg.dt_s).round() as usize;
    // rapier decides every step: the stick fast path's bound is sufficient, not necessary.
    let cfg = &GraspConfig {
        stick_margin: 0.0,
        ..cfg.clone()
    };
    orientations.iter().all(|r| {
        let gripper = Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.0), *r);
        let mut sim = InHandSim::new(object, grasp, cfg.grip_force_n.lo, cfg, &gripper);
        for _ in 0..steps {
            sim.step(&gripper);
        }
        let rel = gripper.inverse() * sim.object_state().pose_world;
        let dt = (rel.translation.vector - grasp.object_in_gripper.translation.vector).norm();
        let dr = rel.rotation.angle_to(&grasp.object_in_gripper.rotation);
        dt <= cfg.verify_max_slip_m && dr <= cfg.verify_max_slip_rad
    })
}
