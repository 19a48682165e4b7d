//! Landing in a cup (precise pitching, paper Sec. IV-D, Fig. 16).
//!
//! The cup is an upright thin-walled cylinder (a ring of cuboid wall segments on a plate),
//! fixed in the world. The object flies on the exact flight ([`crate::flight`]) until shortly
//! before its CoM comes down through the rim plane; from that state on rapier takes over, with
//! the in-hand phase's contact settings, against the cup's walls and bottom. Success: the object
//! comes to rest with its CoM inside the cup (within the inner radius of the axis, between the
//! bottom and the rim). Contacts are inelastic (rapier's default restitution 0): a real cup
//! lets a hard object bounce, which this model does not.

use crate::config::GraspConfig;
use crate::flight::{Flight, FlightInit};
use crate::grasp::in_hand::{impact_world, insert_object};
use crate::object::{to_rapier_pose, ObjectSpec};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

/// The cup and how a landing is judged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CupConfig {
    /// Inner diameter [m] (the paper's container: 7.0 cm).
    pub inner_diameter_m: f64,
    /// Height of the rim above the base [m].
    pub height_m: f64,
    /// Wall and bottom thickness [m].
    pub wall_m: f64,
    /// Wall segments around the circumference.
    pub segments: usize,
    /// Friction coefficient of the cup (combined with the object's by product).
    pub friction: f64,
    /// Longest the landing is simulated [s].
    pub settle_s: f64,
    /// Speed below which the object counts as at rest [m/s].
    pub rest_speed_m_s: f64,
    /// rapier takes over this long before the CoM crosses the rim plane [s].
    pub lead_s: f64,
}

impl Default for CupConfig {
    fn default() -> Self {
        Self {
            inner_diameter_m: 0.07,
            height_m: 0.08,
            wall_m: 0.004,
            segments: 32,
            friction: 0.6,
            settle_s: 1.5,
            rest_speed_m_s: 0.01,
            lead_s: 0.06,
        }
    }
}

impl CupConfig {
    /// Range checks, one message per bad field.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("inner_diameter_m", self.inner_diameter_m),
            ("height_m", self.height_m),
            ("wall_m", self.wall_m),
            ("friction", self.friction),
            ("settle_s", self.settle_s),
            ("rest_speed_m_s", self.rest_speed_m_s),
            ("lead_s", self.lead_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("cup.{name}: must be positive and finite, got {v}"));
            }
        }
        if self.segments < 8 {
            return Err(format!("cup.segments: at least 8, got {}", self.segments));
        }
        Ok(())
    }

    /// Inner radius [m].
    pub fn inner_radius_m(&self) -> f64 {
        0.5 * self.inner_diameter_m
    }
}

/// A cup standing upright with its base centre at `base_world`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Cup {
    /// Centre of the cup's base (outer bottom), robot base frame [m].
    pub base_world: Vector3<f64>,
}

impl Cup {
    /// Centre of the rim plane.
    pub fn rim_center(&self, cfg: &CupConfig) -> Vector3<f64> {
        self.base_world + Vector3::z() * cfg.height_m
    }

    /// Whether a CoM at `p` is inside the cup (inside the inner radius, above the bottom's
    /// inner face, below the rim).
    pub fn holds(&self, cfg: &CupConfig, p: &Vector3<f64>) -> bool {
        let d = p - self.base_world;
        d.xy().norm() < cfg.inner_radius_m() && d.z > cfg.wall_m && d.z < cfg.height_m
    }

    /// How far the object at `object_pose_world` stays inside the cup's opening [m]: the
    /// inner radius minus the largest horizontal distance of a point of the object from the
    /// cup's axis (negative: the object's outline, seen from above, leaves the opening). That
    /// distance is max over horizontal unit d of (h(d) − a·d), h the object's support function
    /// and a the axis, sampled every 2.5° (exact where the outline's farthest point lies on a
    /// sampled direction, at most r·(1 − cos 1.25°) ≈ 2.4e-4·r short of it elsewhere). The
    /// pitching search reads it at the moment the CoM passes the rim plane: an object comes
    /// into a cup it barely fits only with its narrow side down.
    pub fn opening_clearance_m(
        &self,
        cfg: &CupConfig,
        object: &ObjectSpec,
        object_pose_world: &Isometry3<f64>,
    ) -> f64 {
        let farthest = outline_radius_m(object, object_pose_world, &self.base_world);
        cfg.inner_radius_m() - farthest
    }
}

/// Horizontal directions the opening's clearance is measured along (every 2.5°).
const CLEARANCE_DIRECTIONS: usize = 144;

/// The radius of the object's outline seen from above about the vertical line through
/// `centre` [m]: max over horizontal unit d of (h(d) − centre·d), h the object's support
/// function at `object_pose_world`, sampled every 2.5°.
pub fn outline_radius_m(
    object: &ObjectSpec,
    object_pose_world: &Isometry3<f64>,
    centre: &Vector3<f64>,
) -> f64 {
    (0..CLEARANCE_DIRECTIONS)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / CLEARANCE_DIRECTIONS as f64;
            let d = Vector3::new(a.cos(), a.sin(), 0.0);
            object.support_world_m(object_pose_world, &d) - centre.dot(&d)
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Where a trajectory comes down through the rim plane: the first waypoint interval whose CoM
/// height falls through it, linearly interpolated. Returns (t [s], CoM there).
pub fn rim_crossing(
    t_s: &[f64],
    com_world: &[Vector3<f64>],
    rim_z_m: f64,
) -> Option<(f64, Vector3<f64>)> {
    for k in 1..t_s.len().min(com_world.len()) {
        let (a, b) = (com_world[k - 1], com_world[k]);
        if a.z >= rim_z_m && b.z < rim_z_m {
            let f = (a.z - rim_z_m) / (a.z - b.z);
            return Some((t_s[k - 1] + f * (t_s[k] - t_s[k - 1]), a + (b - a) * f));
        }
    }
    None
}

/// How a landing ended.
#[derive(Clone, Debug, Serialize)]
pub struct LandingOutcome {
    /// At rest inside the cup.
    pub inside: bool,
    /// What happened (empty when inside).
    pub reason: String,
    /// CoM distance from the cup axis where the true flight crossed the rim plane [m].
    pub entry_offset_m: Option<f64>,
    /// CoM at the end, relative to the cup's base centre [m].
    pub final_com_in_cup_m: [f64; 3],
    /// Time simulated in rapier [s].
    pub simulated_s: f64,
}

/// Simulate the landing of the flight `flight` of `object` (states at its waypoints) in `cup`.
pub fn simulate_landing(
    grasp: &GraspConfig,
    cfg: &CupConfig,
    cup: &Cup,
    object: &ObjectSpec,
    flight: &Flight,
) -> LandingOutcome {
    let rim = cup.rim_center(cfg);
    let crossing = rim_crossing(&flight.t_s, &flight.com_world, rim.z);
    let entry_offset_m = crossing.map(|(_, p)| (p - rim).xy().norm());
    let fail = |reason: String| LandingOutcome {
        inside: false,
        reason,
        entry_offset_m,
        final_com_in_cup_m: [f64::NAN; 3],
        simulated_s: 0.0,
    };
    let Some((t_cross, _)) = crossing else {
        return fail(
            "the flight does not come down through the rim plane within the horizon".into(),
        );
    };
    // Start from the last waypoint at least `lead_s` before the crossing (the first if none).
    let k = flight
        .t_s
        .iter()
        .rposition(|&t| t <= t_cross - cfg.lead_s)
        .unwrap_or(0);
    let start = FlightInit {
        com_world: flight.com_world[k],
        com_velocity_world: flight.com_velocity_world[k],
        orientation_world: flight.orientation_world[k],
        angular_velocity_world: flight.angular_velocity_world[k],
    };
    let mut out = land(grasp, cfg, cup, object, &start);
    out.entry_offset_m = entry_offset_m;
    out
}

/// Simulate from the object's free state `start` until it rests or [`CupConfig::settle_s`].
pub fn land(
    grasp: &GraspConfig,
    cfg: &CupConfig,
    cup: &Cup,
    object: &ObjectSpec,
    start: &FlightInit,
) -> LandingOutcome {
    let mut world = impact_world(grasp);
    let body = world.insert_body(RigidBodyBuilder::fixed().pose(to_rapier_pose(
        &Isometry3::translation(cup.base_world.x, cup.base_world.y, cup.base_world.z),
    )));
    let r_in = cfg.inner_radius_m();
    let w = cfg.wall_m;
    let n = cfg.segments;
    // Segments overlap slightly at the inner face so no gap opens between them.
    let half_tangent = (r_in + w) * (std::f64::consts::PI / n as f64).tan() + 0.2 * w;
    let cup_collider = |b: ColliderBuilder| b.friction(cfg.friction as f32).density(0.0);
    for s in 0..n {
        let a = 2.0 * std::f64::consts::PI * s as f64 / n as f64;
        let center = Vector3::new(a.cos(), a.sin(), 0.0) * (r_in + 0.5 * w)
            + Vector3::z() * (0.5 * cfg.height_m);
        let pose = Isometry3::from_parts(
            center.into(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a),
        );
        world.insert_collider(
            cup_collider(ColliderBuilder::cuboid(
                0.5 * w as f32,
                half_tangent as f32,
                0.5 * cfg.height_m as f32,
            ))
            .position(to_rapier_pose(&pose)),
            Some(body),
        );
    }
    // The bottom: a square plate under the ring (parry's cylinder–cylinder contacts against
    // a disc came back with contacts several centimetres away).
    world.insert_collider(
        cup_collider(ColliderBuilder::cuboid(
            (r_in + w) as f32,
            (r_in + w) as f32,
            0.5 * w as f32,
        ))
        .translation(Vector::new(0.0, 0.0, 0.5 * w as f32)),
        Some(body),
    );
    let rot = start.orientation_world;
    let origin = start.com_world - rot * object.mass.com_in_object_m;
    let (v, om) = (
        start.com_velocity_world.cast::<f32>(),
        start.angular_velocity_world.cast::<f32>(),
    );
    let all = InteractionGroups::all();
    let obj = insert_object(
        &mut world,
        object,
        RigidBodyBuilder::dynamic()
            .pose(to_rapier_pose(&crate::math::iso(origin, rot)))
            .linvel(Vector::new(v.x, v.y, v.z))
            .angvel(Vector::new(om.x, om.y, om.z))
            // Metres per second against millimetre walls: no tunnelling.
            .ccd_enabled(true),
        all,
    );
    let dt = grasp.dt_s;
    let steps = (cfg.settle_s / dt).ceil() as usize;
    let mut at_rest_ticks = 0usize;
    let rest_needed = (0.2 / dt).round() as usize;
    let com = |world: &PhysicsWorld| {
        let c = world.bodies[obj].center_of_mass();
        Vector3::new(c.x as f64, c.y as f64, c.z as f64)
    };
    let mut k = 0;
    let mut reason = String::new();
    while k < steps {
        world.step();
        k += 1;
        let b = &world.bodies[obj];
        let speed = {
            let v = b.linvel();
            (v.x * v.x + v.y * v.y + v.z * v.z).sqrt() as f64
        };
        let p = com(&world);
        if p.z < cup.base_world.z - 0.1 {
            reason = "missed the cup (fell past its base)".into();
            break;
        }
        at_rest_ticks = if speed < cfg.rest_speed_m_s {
            at_rest_ticks + 1
        } else {
            0
        };
        if at_rest_ticks >= rest_needed {
            break;
        }
    }
    let p = com(&world);
    let rel = p - cup.base_world;
    let inside = reason.is_empty() && cup.holds(cfg, &p);
    if !inside && reason.is_empty() {
        reason = if at_rest_ticks < rest_needed {
            format!("not at rest after {:.1} s", cfg.settle_s)
        } else if rel.z >= cfg.height_m {
            "came to rest on or above the rim".into()
        } else {
            format!(
                "came to rest outside the cup, {:.1} mm from its axis",
                rel.xy().norm() * 1e3
            )
        };
    }
    LandingOutcome {
        inside,
        reason,
        entry_offset_m: None,
        final_com_in_cup_m: rel.into(),
        simulated_s: k as f64 * dt,
    }
}

#[cfg(test)]
mod tests;
