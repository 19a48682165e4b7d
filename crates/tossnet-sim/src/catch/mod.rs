//! Catching the flying object with a second hand (blind juggling, paper Sec. IV-D, Fig. 15).
//!
//! **The catcher** is a parallel-jaw hand with the 2F-85's pads and finger speed, on an arm
//! described by its Cartesian limits (speed, acceleration, angular speed and acceleration, a
//! reach sphere) rather than by a second UR5's joints: what juggling tests is the predictor,
//! and a limit-bounded Cartesian hand makes "the catch the arm cannot reach in time" a
//! failure without tying the result to one arm's inverse kinematics (docs/applications.md).
//!
//! **Direct catching** as the paper's: at the release the catcher knows only the predicted
//! flight. It plans to be at the predicted pose of the object at the intercept time t_i, moving
//! with it — its axes the predicted mock body frame b′
//! (Sec. III-B: the tossing gripper's axes carried by the object), so it closes along the axis
//! the tossing gripper held the object across, pre-opened to the width the tossing gripper
//! reported plus a clearance per side. Its TCP is where the tossing hand held the object: the
//! predicted CoM less the CoM's offset in the tossing hand ([`Intercept::com_in_hand_m`]),
//! where the object is as wide as the reported width (at its CoM a bottle held by its base is
//! wider). The motion has four phases:
//! - approach, t ∈ [0, t_i − lead]: a cubic from rest at the home pose to the predicted pose
//!   with the predicted velocity and spin (p(τ) = p₀ + c₂τ² + c₃τ³; the rotation vector
//!   likewise), ending [`CatcherConfig::lead_s`] before the intercept so that the open
//!   fingers already move with the object around it (an approach that swept a pad through the
//!   object would strike it; the approach path itself is not checked for collisions);
//! - follow, t ∈ [t_i − lead, t_b]: the predicted state extrapolated as free flight (CoM
//!   c = cᵢ + vᵢ s + ½ g s², R = exp(ωᵢ s) Rᵢ, the TCP at c − R·c_hand) while the fingers
//!   close at the command t_i;
//! - brake: constant deceleration to rest within the limits;
//! - hold: at rest.
//!
//! **The catch** is simulated in rapier with the object's true state from the exact flight a
//! little before t_i, the hand kinematic, carrying the fingers open (kinematic too) until the
//! close command; from then on each finger is on a prismatic joint whose velocity motor
//! closes it at the finger speed and saturates at the grip force (as the 2F-85's force
//! setting); once both pads press, the +y finger stops where it is (the 2F-85's fingers are
//! linked, so the gripped object cannot float along the closing axis) while the other keeps
//! pressing with the grip force, and the patches' torsional friction acts as in the in-hand
//! phase. Success: [`CatcherConfig::hold_s`] after the hand came to rest the object is still
//! between both pads and still (speed and spin below the thresholds), its CoM within
//! [`CatcherConfig::held_distance_m`] of the TCP. The fingers' links and the palm have no
//! colliders.

use crate::config::GraspConfig;
use crate::flight::FlightInit;
use crate::grasp::in_hand::{
    finger_body, from_pose, impact_world, insert_object, pad_collider, pad_edge_radius_m,
    patch_torque_max_nm, patch_torsion, pushes,
};
use crate::math::gravity_world;
use crate::object::{to_rapier_pose, ObjectSpec};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

/// The catching hand and the arm carrying it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CatcherConfig {
    /// The hand's TCP at rest before the toss, robot (tossing arm) base frame [m].
    pub home_position_m: [f64; 3],
    /// Centre of the sphere the catching arm reaches [m] (its shoulder).
    pub reach_center_m: [f64; 3],
    /// Radius of that sphere [m] (a UR5 reaches 0.85 m).
    pub reach_radius_m: f64,
    /// Highest TCP speed [m/s].
    pub max_speed_m_s: f64,
    /// Highest TCP acceleration [m/s²].
    pub max_accel_m_s2: f64,
    /// Highest angular speed [rad/s].
    pub max_angular_speed_rad_s: f64,
    /// Highest angular acceleration [rad/s²].
    pub max_angular_accel_rad_s2: f64,
    /// Grip force the finger motors saturate at [N].
    pub grip_force_n: f64,
    /// Finger closing speed [m/s] (the 2F-85's maximum: 0.15).
    pub close_speed_m_s: f64,
    /// Opening beyond the reported grasp width, per side, when the hand arrives [m].
    pub clearance_m: f64,
    /// Widest opening [m] (the 2F-85's stroke).
    pub max_gap_m: f64,
    /// The approach ends, and the rapier phase starts, this long before the intercept [s].
    pub lead_s: f64,
    /// The hand keeps following the prediction this long after the fingers should have
    /// closed [s].
    pub follow_s: f64,
    /// Time at rest after which the catch is judged [s].
    pub hold_s: f64,
    /// Largest object speed relative to the resting hand for "held still" [m/s].
    pub still_speed_m_s: f64,
    /// Largest object spin for "held still" [rad/s].
    pub still_spin_rad_s: f64,
    /// Largest CoM distance from the TCP for "in the hand" [m] (a long object gripped off its
    /// CoM may swing about the closing axis while the hand brakes, and is held all the same).
    pub held_distance_m: f64,
}

impl Default for CatcherConfig {
    fn default() -> Self {
        Self {
            home_position_m: [0.75, 0.0, 0.35],
            reach_center_m: [1.15, 0.0, 0.0],
            reach_radius_m: 0.85,
            max_speed_m_s: 5.0,
            max_accel_m_s2: 50.0,
            max_angular_speed_rad_s: 10.0,
            max_angular_accel_rad_s2: 150.0,
            grip_force_n: 40.0,
            close_speed_m_s: 0.15,
            clearance_m: 0.012,
            max_gap_m: 0.085,
            lead_s: 0.03,
            follow_s: 0.03,
            hold_s: 0.3,
            still_speed_m_s: 0.02,
            still_spin_rad_s: 0.3,
            held_distance_m: 0.15,
        }
    }
}

impl CatcherConfig {
    /// Range checks, one message per bad field.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("reach_radius_m", self.reach_radius_m),
            ("max_speed_m_s", self.max_speed_m_s),
            ("max_accel_m_s2", self.max_accel_m_s2),
            ("max_angular_speed_rad_s", self.max_angular_speed_rad_s),
            ("max_angular_accel_rad_s2", self.max_angular_accel_rad_s2),
            ("grip_force_n", self.grip_force_n),
            ("close_speed_m_s", self.close_speed_m_s),
            ("clearance_m", self.clearance_m),
            ("max_gap_m", self.max_gap_m),
            ("lead_s", self.lead_s),
            ("hold_s", self.hold_s),
            ("still_speed_m_s", self.still_speed_m_s),
            ("still_spin_rad_s", self.still_spin_rad_s),
            ("held_distance_m", self.held_distance_m),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "catcher.{name}: must be positive and finite, got {v}"
                ));
            }
        }
        if !(self.follow_s.is_finite() && self.follow_s >= 0.0) {
            return Err("catcher.follow_s: must be ≥ 0".into());
        }
        let all = self.home_position_m.iter().chain(&self.reach_center_m);
        if !all.clone().all(|v| v.is_finite()) {
            return Err("catcher.home_position_m / reach_center_m: must be finite".into());
        }
        Ok(())
    }
}

/// Where the hand is to meet the object: the predicted state at the intercept.
#[derive(Clone, Copy, Debug)]
pub struct Intercept {
    /// Intercept time after the release command [s].
    pub t_s: f64,
    /// Hand pose there (axes the predicted b′, the TCP where the tossing hand held the
    /// object: the predicted CoM less the CoM's offset in the hand).
    pub pose_world: Isometry3<f64>,
    /// The object's CoM in the hand frame [m] (where it sat in the tossing hand).
    pub com_in_hand_m: Vector3<f64>,
    /// Predicted CoM velocity [m/s].
    pub velocity_world: Vector3<f64>,
    /// Predicted angular velocity [rad/s].
    pub angular_velocity_world: Vector3<f64>,
    /// Pad gap when the hand arrives [m].
    pub gap_m: f64,
}

/// The catching hand's planned motion (module docs), t relative to the release command.
#[derive(Clone, Debug)]
pub struct CatchMotion {
    home: Isometry3<f64>,
    /// The approach starts then [s] (0: with the release command): from rest at the home, or
    /// from the state of `before` there.
    pub start_s: f64,
    /// Where the approach starts: position, velocity, rotation vector from the home's
    /// orientation and its rate (at rest at the home for a first plan).
    start: [Vector3<f64>; 4],
    /// The motion this one took over from at `start_s` (a re-plan), if any.
    before: Option<Box<CatchMotion>>,
    /// The intercept it was planned for.
    pub intercept: Intercept,
    /// Approach rotation vector (world) from the home to the intercept orientation.
    phi_end: Vector3<f64>,
    /// End of following (brake start) [s].
    pub brake_start_s: f64,
    /// Brake duration [s].
    pub brake_s: f64,
    /// End of the approach: from here on the hand moves with the predicted object [s].
    pub matched_s: f64,
}

/// A point of the hand's motion.
#[derive(Clone, Copy, Debug)]
pub struct HandState {
    /// Pose.
    pub pose: Isometry3<f64>,
    /// TCP velocity [m/s].
    pub velocity: Vector3<f64>,
    /// Angular velocity (of the approach's rotation vector in the approach) [rad/s].
    pub angular_velocity: Vector3<f64>,
    /// Acceleration [m/s²].
    pub acceleration: Vector3<f64>,
    /// Angular acceleration [rad/s²].
    pub angular_acceleration: Vector3<f64>,
}

/// Why a catch could not be planned.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Unreachable(pub String);

/// Cubic from (x0, rate 0) at 0 to (x1, rate r1) at `d`: value, rate and acceleration at τ.
fn cubic(
    x0: Vector3<f64>,
    x1: Vector3<f64>,
    r1: Vector3<f64>,
    d: f64,
    tau: f64,
) -> [Vector3<f64>; 3] {
    let dx = x1 - x0;
    let c2 = (3.0 * dx - r1 * d) / (d * d);
    let c3 = (r1 * d - 2.0 * dx) / (d * d * d);
    [
        x0 + c2 * tau * tau + c3 * tau * tau * tau,
        2.0 * c2 * tau + 3.0 * c3 * tau * tau,
        2.0 * c2 + 6.0 * c3 * tau,
    ]
}

/// The cubic from `x0` with rate `r0` to `x1` with rate `r1` over `d`, at `tau`: value, rate,
/// second derivative.
fn hermite(
    x0: Vector3<f64>,
    r0: Vector3<f64>,
    x1: Vector3<f64>,
    r1: Vector3<f64>,
    d: f64,
    tau: f64,
) -> [Vector3<f64>; 3] {
    let [x, r, a] = cubic(x0, x1 - r0 * d, r1 - r0, d, tau);
    [x + r0 * tau, r + r0, a]
}

impl CatchMotion {
    /// Plan the catch of `intercept` from rest at `home`, checked against the limits of `cfg`
    /// every millisecond.
    pub fn plan(
        cfg: &CatcherConfig,
        home: &Isometry3<f64>,
        intercept: Intercept,
    ) -> Result<Self, Unreachable> {
        let t_i = intercept.t_s;
        if !(t_i > 0.0 && t_i.is_finite()) {
            return Err(Unreachable(format!(
                "intercept time {t_i} s is not after release"
            )));
        }
        // The fingers meet an object as wide as the reported width after the clearance.
        let closing_s = (0.5 * intercept.gap_m).min(cfg.clearance_m) / cfg.close_speed_m_s;
        let brake_start_s = t_i + closing_s + cfg.follow_s;
        let phi_end = (intercept.pose_world.rotation * home.rotation.inverse()).scaled_axis();
        let zero = Vector3::zeros();
        let mut motion = Self {
            home: *home,
            start_s: 0.0,
            start: [home.translation.vector, zero, zero, zero],
            before: None,
            intercept,
            phi_end,
            brake_start_s,
            brake_s: 1.0,
            matched_s: (t_i - cfg.lead_s).max(0.5 * t_i),
        };
        motion.phi_end = (motion.follow(motion.matched_s - t_i).pose.rotation
            * home.rotation.inverse())
        .scaled_axis();
        let b = motion.follow(brake_start_s - t_i);
        motion.brake_s = (b.velocity.norm() / cfg.max_accel_m_s2)
            .max(b.angular_velocity.norm() / cfg.max_angular_accel_rad_s2)
            .max(1e-3);
        motion.check(cfg)?;
        Ok(motion)
    }

    /// Re-plan at `start_s` for a new `intercept`: the hand moves as `self` until then and
    /// from its state there (pose, velocity, approach rate) on to the new intercept, checked
    /// against the limits from `start_s` on (`self` was checked before).
    pub fn replan(
        &self,
        cfg: &CatcherConfig,
        intercept: Intercept,
        start_s: f64,
    ) -> Result<Self, Unreachable> {
        let mut next = Self::plan(cfg, &self.home, intercept)?;
        if !(start_s >= 0.0 && start_s < next.matched_s.min(self.matched_s)) {
            return Err(Unreachable(format!(
                "a re-plan at {start_s:.3} s comes after the approach"
            )));
        }
        let h = self.state(start_s);
        next.start_s = start_s;
        next.start = [
            h.pose.translation.vector,
            h.velocity,
            (h.pose.rotation * self.home.rotation.inverse()).scaled_axis(),
            h.angular_velocity,
        ];
        next.before = Some(Box::new(self.clone()));
        next.check(cfg)?;
        Ok(next)
    }

    fn check(&self, cfg: &CatcherConfig) -> Result<(), Unreachable> {
        let center = Vector3::from(cfg.reach_center_m);
        let end = self.brake_start_s + self.brake_s;
        let steps = (end / 1e-3).ceil() as usize;
        // A re-plan is checked from where it takes over.
        let first = if self.before.is_some() {
            (self.start_s / 1e-3).floor() as usize
        } else {
            0
        };
        for k in first..=steps {
            let t = (k as f64 * 1e-3).min(end);
            let h = self.state(t);
            let p = h.pose.translation.vector;
            let bad = |what: &str, v: f64, lim: f64| {
                Unreachable(format!(
                    "{what} {v:.2} above the limit {lim:.2} at t = {t:.3} s"
                ))
            };
            if (p - center).norm() > cfg.reach_radius_m {
                return Err(Unreachable(format!(
                    "the hand would leave the reach sphere at t = {t:.3} s ({:.3} m from its centre)",
                    (p - center).norm()
                )));
            }
            if h.velocity.norm() > cfg.max_speed_m_s {
                return Err(bad("speed [m/s]", h.velocity.norm(), cfg.max_speed_m_s));
            }
            if h.acceleration.norm() > cfg.max_accel_m_s2 + 1e-9 {
                return Err(bad(
                    "acceleration [m/s²]",
                    h.acceleration.norm(),
                    cfg.max_accel_m_s2,
                ));
            }
            if h.angular_velocity.norm() > cfg.max_angular_speed_rad_s {
                return Err(bad(
                    "angular speed [rad/s]",
                    h.angular_velocity.norm(),
                    cfg.max_angular_speed_rad_s,
                ));
            }
            if h.angular_acceleration.norm() > cfg.max_angular_accel_rad_s2 + 1e-9 {
                return Err(bad(
                    "angular acceleration [rad/s²]",
                    h.angular_acceleration.norm(),
                    cfg.max_angular_accel_rad_s2,
                ));
            }
        }
        Ok(())
    }

    /// The hand at `t_s` after the release command.
    pub fn state(&self, t_s: f64) -> HandState {
        let ic = &self.intercept;
        let t_i = ic.t_s;
        if let Some(before) = self.before.as_ref().filter(|_| t_s < self.start_s) {
            return before.state(t_s);
        }
        if t_s <= self.matched_s {
            // The approach, from rest at the home (or the take-over state) at `start_s`, ends
            // moving with the predicted object, fingers open around it.
            let tau = (t_s - self.start_s).max(0.0);
            let d = self.matched_s - self.start_s;
            let m = self.follow(self.matched_s - t_i);
            let [p0, v0, phi0, w0] = self.start;
            let [p, v, a] = hermite(p0, v0, m.pose.translation.vector, m.velocity, d, tau);
            let [phi, w, al] = hermite(phi0, w0, self.phi_end, ic.angular_velocity_world, d, tau);
            return HandState {
                pose: crate::math::iso(
                    p,
                    UnitQuaternion::from_scaled_axis(phi) * self.home.rotation,
                ),
                velocity: v,
                angular_velocity: w,
                acceleration: a,
                angular_acceleration: al,
            };
        }
        let follow = |s: f64| self.follow(s);
        if t_s <= self.brake_start_s {
            return follow(t_s - t_i);
        }
        let b = follow(self.brake_start_s - t_i);
        let s = (t_s - self.brake_start_s).min(self.brake_s);
        let d = self.brake_s;
        let moving = t_s - self.brake_start_s < d;
        // Constant deceleration to rest over d: x = v s − ½ (v/d) s².
        let frac = s - 0.5 * s * s / d;
        HandState {
            pose: crate::math::iso(
                b.pose.translation.vector + b.velocity * frac,
                UnitQuaternion::from_scaled_axis(b.angular_velocity * frac) * b.pose.rotation,
            ),
            velocity: b.velocity * (1.0 - s / d),
            angular_velocity: b.angular_velocity * (1.0 - s / d),
            acceleration: if moving {
                -b.velocity / d
            } else {
                Vector3::zeros()
            },
            angular_acceleration: if moving {
                -b.angular_velocity / d
            } else {
                Vector3::zeros()
            },
        }
    }

    /// Following, `s` after the intercept: the CoM on its free flight, the hand turning with
    /// the predicted spin and holding the CoM where it sat in the tossing hand.
    fn follow(&self, s: f64) -> HandState {
        let ic = &self.intercept;
        let g = gravity_world();
        let w = ic.angular_velocity_world;
        let rot = UnitQuaternion::from_scaled_axis(w * s) * ic.pose_world.rotation;
        let com0 = ic.pose_world * nalgebra::Point3::from(ic.com_in_hand_m);
        let com = com0.coords + ic.velocity_world * s + 0.5 * g * s * s;
        let arm = rot * ic.com_in_hand_m;
        HandState {
            pose: crate::math::iso(com - arm, rot),
            velocity: ic.velocity_world + g * s - w.cross(&arm),
            angular_velocity: w,
            acceleration: g - w.cross(&w.cross(&arm)),
            angular_acceleration: Vector3::zeros(),
        }
    }

    /// When the hand comes to rest [s].
    pub fn rest_s(&self) -> f64 {
        self.brake_start_s + self.brake_s
    }
}

/// How a simulated catch ended.
#[derive(Clone, Debug, Serialize)]
pub struct CatchOutcome {
    /// Held still in the hand at the check.
    pub caught: bool,
    /// Why not (empty when caught).
    pub reason: String,
    /// Time of the check (or of an early miss) after the release command [s].
    pub t_s: f64,
    /// Object CoM's distance from the TCP then [m].
    pub com_from_tcp_m: f64,
    /// Object speed relative to the hand then [m/s].
    pub speed_m_s: f64,
    /// Object spin then [rad/s].
    pub spin_rad_s: f64,
    /// Whether each pad touched the object then.
    pub pads_touching: [bool; 2],
}

const PADS: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;

/// Simulate the catch: the object starts at `object_state` (its true state from the exact
/// flight) at `t_start_s`, the hand follows `motion`; contact settings from `grasp`.
pub fn simulate_catch(
    grasp: &GraspConfig,
    cfg: &CatcherConfig,
    object: &ObjectSpec,
    motion: &CatchMotion,
    object_state: &FlightInit,
    t_start_s: f64,
) -> CatchOutcome {
    let dt = grasp.dt_s;
    let mut world = impact_world(grasp);
    let groups = |g: Group, f: Group| InteractionGroups::new(g, f, InteractionTestMode::And);
    let hand0 = motion.state(t_start_s).pose;
    let palm = world.insert_body(
        RigidBodyBuilder::kinematic_position_based()
            .pose(to_rapier_pose(&hand0))
            .can_sleep(false),
    );
    let pt = 0.5 * grasp.pad_thickness_m;
    let half_gap = 0.5 * motion.intercept.gap_m;
    let mut pads = Vec::new();
    let mut joints = Vec::new();
    for side in [1.0_f64, -1.0] {
        let y = side * (half_gap + pt);
        let pose = hand0 * Translation3::new(0.0, y, 0.0);
        // Carried open by the hand (kinematic) until the close command makes it a finger on
        // its motor-driven joint (a locked joint let a light finger drift under the hand's
        // accelerations).
        let finger = world.insert_body(finger_body(
            RigidBodyBuilder::kinematic_position_based(),
            &pose,
            grasp,
        ));
        pads.push(
            world.insert_collider(
                pad_collider(grasp, pad_edge_radius_m(grasp, object))
                    .collision_groups(groups(PADS, OBJECT)),
                Some(finger),
            ),
        );
        let joint = PrismaticJointBuilder::new(Vector::Y)
            .local_anchor1(Vector::new(0.0, y as f32, 0.0))
            .local_anchor2(Vector::ZERO)
            .limits([-1.0e-4, 1.0e-4]);
        joints.push((
            side,
            world.insert_impulse_joint(palm, finger, joint),
            finger,
            y,
        ));
    }
    let obj_rot = object_state.orientation_world;
    let obj_origin = object_state.com_world - obj_rot * object.mass.com_in_object_m;
    let v = object_state.com_velocity_world.cast::<f32>();
    let w = object_state.angular_velocity_world.cast::<f32>();
    let obj = insert_object(
        &mut world,
        object,
        RigidBodyBuilder::dynamic()
            .pose(to_rapier_pose(&crate::math::iso(obj_origin, obj_rot)))
            .linvel(Vector::new(v.x, v.y, v.z))
            .angvel(Vector::new(w.x, w.y, w.z)),
        groups(OBJECT, PADS),
    );
    let spin_max_nm = patch_torque_max_nm(object, cfg.grip_force_n, grasp.pad_patch_radius_m);
    let t_check = motion.rest_s() + cfg.hold_s;
    let steps = ((t_check - t_start_s) / dt).ceil().max(1.0) as usize;
    let mut closing = false;
    let mut locked = false;
    let read = |world: &PhysicsWorld, t: f64, reason: String| -> CatchOutcome {
        let hand = motion.state(t);
        let b = &world.bodies[obj];
        let com = v3(b.center_of_mass());
        let rel_v = v3(b.linvel()) - hand.velocity;
        let touching = [0, 1].map(|i| pushes(world, pads[i]));
        let d = (com - hand.pose.translation.vector).norm();
        let spin = (v3(b.angvel()) - hand.angular_velocity).norm();
        CatchOutcome {
            caught: false,
            reason,
            t_s: t,
            com_from_tcp_m: d,
            speed_m_s: rel_v.norm(),
            spin_rad_s: spin,
            pads_touching: touching,
        }
    };
    for k in 1..=steps {
        let t = t_start_s + k as f64 * dt;
        if !closing && t > motion.intercept.t_s {
            closing = true;
            let travel = (half_gap + 0.002) as f32;
            let hs = motion.state(t - dt);
            for (_, _, f, _) in &joints {
                let b = &mut world.bodies[*f];
                let r = from_pose(b.position()).translation.vector - hs.pose.translation.vector;
                let v = (hs.velocity + hs.angular_velocity.cross(&r)).cast::<f32>();
                let w = hs.angular_velocity.cast::<f32>();
                b.set_body_type(RigidBodyType::Dynamic, true);
                b.set_linvel(Vector::new(v.x, v.y, v.z), true);
                b.set_angvel(Vector::new(w.x, w.y, w.z), true);
            }
            for (side, h, _, _) in &joints {
                if let Some(j) = world.impulse_joints.get_mut(*h, true) {
                    // The finger at +y moves toward −y, the one at −y toward +y.
                    let (lo, hi, vel) = if *side > 0.0 {
                        (-travel, 0.0, -(cfg.close_speed_m_s as f32))
                    } else {
                        (0.0, travel, cfg.close_speed_m_s as f32)
                    };
                    j.data
                        .set_limits(JointAxis::LinX, [lo, hi])
                        .set_motor_velocity(JointAxis::LinX, vel, 1.0e4)
                        .set_motor_max_force(JointAxis::LinX, cfg.grip_force_n as f32);
                }
            }
        }
        let next = motion.state(t).pose;
        world.bodies[palm].set_next_kinematic_position(to_rapier_pose(&next));
        if !closing {
            for (_, _, f, y) in &joints {
                let at = next * Translation3::new(0.0, *y, 0.0);
                world.bodies[*f].set_next_kinematic_position(to_rapier_pose(&at));
            }
        }
        // Once both pads press, their patches resist spin about the closing axis.
        let gripping = closing && pads.iter().all(|&h| pushes(&world, h));
        if gripping && !locked {
            // The 2F-85's fingers are linked: it does not let the gripped object float along
            // the closing axis between two force-limited fingers. The +y finger stops where
            // it is; the other keeps pressing with the grip force.
            locked = true;
            let (_, h, finger, y0) = joints[0];
            let palm_pose = from_pose(world.bodies[palm].position());
            let d = ((palm_pose.inverse() * from_pose(world.bodies[finger].position()))
                .translation
                .y
                - y0) as f32;
            if let Some(j) = world.impulse_joints.get_mut(h, true) {
                j.data
                    .set_limits(JointAxis::LinX, [d, d])
                    .set_motor_max_force(JointAxis::LinX, 0.0);
            }
        }
        if gripping {
            let now = motion.state(t - dt).pose;
            patch_torsion(
                &mut world,
                obj,
                &object.mass.inertia_com_object_kg_m2,
                &now,
                &next,
                dt,
                spin_max_nm,
                &Vector3::zeros(),
            );
        }
        world.step();
        // An object far from the hand is a miss already.
        let com = v3(world.bodies[obj].center_of_mass());
        if (com - next.translation.vector).norm() > 0.2 + motion.intercept.com_in_hand_m.norm() {
            return read(&world, t, "the object passed the hand".into());
        }
    }
    let mut out = read(&world, t_check, String::new());
    let mut why = Vec::new();
    if out.com_from_tcp_m > cfg.held_distance_m {
        why.push(format!(
            "CoM {:.1} mm from the TCP",
            out.com_from_tcp_m * 1e3
        ));
    }
    if !out.pads_touching.iter().all(|&b| b) {
        why.push("not between both pads".to_string());
    }
    if out.speed_m_s > cfg.still_speed_m_s {
        why.push(format!("still moving at {:.3} m/s", out.speed_m_s));
    }
    if out.spin_rad_s > cfg.still_spin_rad_s {
        why.push(format!("still spinning at {:.2} rad/s", out.spin_rad_s));
    }
    out.caught = why.is_empty();
    out.reason = why.join("; ");
    out
}

fn v3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

#[cfg(test)]
mod tests;
