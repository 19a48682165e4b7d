//! The in-hand phase in rapier3d: a gripper holds the object with two rubber pads.
//!
//! One pad is fixed to the gripper body; the other rides a finger that slides along the closing
//! axis and is pushed toward the object by exactly the grip force, so the normal force is the
//! configured grip force. Friction is Coulomb with per-part coefficients; contact recycling is
//! off (it froze contact normals and inflated the grip force).
//!
//! **Hand frame** (`grasp.frame = "hand"`, physics revision 5). rapier integrates in the TCP
//! frame: the gripper stands still at the origin and the finger's slide is the y axis (its
//! other degrees of freedom locked on the body). The object feels gravity and the inertial
//! forces of the moving frame, from the hand's exact twist at the step's midpoint
//! ([`hand_frame_loads`]), and its state is read back carried by the hand's exact pose and
//! twist. A held object is then at rest under a slowly changing load, which the solve meets in
//! a few sub-steps: a rigidly held cube or ball leaves within ~0.005 mm/s and 0.2 mrad/s of the
//! hand's carry at 6 sub-steps, where the world frame needed 12 for 0.2 mm/s and 4 mrad/s.
//!
//! **Stick fast path** (`grasp.stick_margin`, physics revision 6). A held object at rest in
//! the hand frame stays at rest there for as long as the pads' friction carries its load: the
//! rigid carry is then the exact solution of the contact problem, and stepping rapier only
//! adds its solver's residual (microns, µrad/s). So once rapier has left the object at rest
//! for three steps (CoM under 0.1 mm/s and under 1 mrad/s relative to the hand), each step
//! checks the load of the object at rest in the hand (gravity and the inertial forces,
//! [`hand_frame_loads`]) against a sufficient condition for stick ([`StickLimits::holds`]):
//! split over the two contacts, each contact's tangential force and torsion inside
//! `stick_margin` of Coulomb's bound, the fixed pad still pressed. Where it holds, rapier is
//! not stepped and the object's (and finger's) velocity in the hand is zero: the object is
//! carried by the hand's exact pose and twist. Where it does not, rapier solves the step as
//! before, from the frozen contact state. The torsion levers come from the contact points
//! rapier used before the object came to rest (at least the modelled patch's (2/3)·a). The
//! opening hand always runs in rapier. Grasp verification never uses the fast path.
//!
//! **World frame** (`"world"`, revisions 2–4). The gripper is a kinematic body moved between
//! the ticks' poses; the finger is on a free prismatic joint, its applied force the grip force
//! plus the feed-forward m_finger·a_gripper that cancels its own inertia in the accelerating
//! hand. rapier moves a kinematic body by finite differences, at the mean velocity of the step,
//! so an object held rigidly would leave with v(t − dt/2): the state read back after
//! [`InHandSim::step_with_twist`] adds the difference between the hand's exact twist at the
//! tick and the step's mean twist, as a rigid velocity field of the hand.
//!
//! **Release.** [`InHandSim::release`] disables the pad colliders (the instant release);
//! [`InHandSim::open`] opens the gripper as a 2F-85 does: the grip force is withdrawn and both
//! fingers move away from the object at the opening speed (the moving finger at a set
//! velocity, the fixed pad's collider stepped outward on the hand), so the contact ends
//! when the geometry says so, and a pad can still drag or touch the object while they part.
//!
//! **Contact settings, from convergence studies** (docs/simulator.md §3,
//! `experiments/contact_study.sh`):
//! - Contacts are stiff springs (`grasp.contact_frequency_hz`): rapier's default soft contacts
//!   (30 Hz, stiffness ∝ effective mass) let a light finger sink through the object, while
//!   near-rigid ones (10 kHz) make the held object rattle between the pads at the 1 kHz step,
//!   the F/T "chatter" of earlier datasets. World frame: 2 kHz; hand frame: 1 kHz (2 kHz made
//!   the hammer rattle at 4–6 sub-steps).
//! - Sub-steps per 1 ms step: in the world frame the in-hand velocity error of a rigidly held
//!   object is first order in the sub-step (4 → 8 → 16 halve it each time), down to a floor
//!   that 12 reach; in the hand frame 6 leave it two orders of magnitude below that floor
//!   with O_s chatter under 1 %.
//! - Rounded pad edges (`grasp.pad_edge_radius_m`, 0.2 mm): with sharp cuboid pads parry's
//!   contact manifold against curved or compound parts came back empty for one step now and
//!   then, the object fell 0.1 mm into the far pad and was struck back (a 30–100 N impulse);
//!   a rounded pad keeps the shapes' cores apart, where the closest-point query is robust. A
//!   large radius (1–2 mm) makes a polyhedron's face alternate between one and four contact
//!   points instead: O_s chatter is least at 0.1–0.3 mm.
//! - Joint impulses are warm-started from step to step (the world frame's finger joint holds
//!   its load).

use crate::config::{GraspConfig, InHandFrame};
use crate::object::{to_rapier_pose, ObjectSpec};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};
use rapier3d::prelude::*;

/// A parallel-jaw grasp: where the object sits in the gripper (TCP) frame.
///
/// Gripper frame convention: z = approach (out of the palm), y = closing axis; the pads' inner
/// faces lie in the planes y = ±width/2 and are centred on the TCP.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Grasp {
    /// Object frame pose in the gripper (TCP) frame.
    pub object_in_gripper: Isometry3<f64>,
    /// Distance between the two contact planes [m].
    pub width_m: f64,
}

impl Grasp {
    /// A grasp across the object's x faces, `width_m` apart, centred on the object frame's
    /// origin, approaching along the object's z: gripper x = −object y, y (closing) = object x.
    pub fn across_object_x(width_m: f64) -> Self {
        let r = nalgebra::Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            -Vector3::y(),
            Vector3::x(),
            Vector3::z(),
        ]));
        let gripper_in_object = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_rotation_matrix(&r),
        );
        Self {
            object_in_gripper: gripper_in_object.inverse(),
            width_m,
        }
    }
}

/// Object state read back from rapier (f32 there, f64 here).
#[derive(Clone, Copy, Debug)]
pub struct BodyState {
    /// Object frame pose in the world.
    pub pose_world: Isometry3<f64>,
    /// CoM position in the world.
    pub com_world: Vector3<f64>,
    /// CoM velocity in the world.
    pub com_velocity_world: Vector3<f64>,
    /// Angular velocity in the world.
    pub angular_velocity_world: Vector3<f64>,
}

/// The hand's exact twist minus the mean twist rapier moved it with over the last step, as a
/// velocity field: δv(x) = dv + dω × (x − origin).
#[derive(Clone, Copy, Debug)]
struct CarryCorrection {
    origin: Vector3<f64>,
    dv: Vector3<f64>,
    dw: Vector3<f64>,
}

/// The rapier world of one grasp.
pub struct InHandSim {
    world: PhysicsWorld,
    gripper: RigidBodyHandle,
    object: RigidBodyHandle,
    pads: [ColliderHandle; 2],
    finger: RigidBodyHandle,
    grip_force_n: f32,
    finger_mass_kg: f32,
    /// Where the finger's joint holds it, in the gripper frame.
    finger_anchor_in_gripper: Vector,
    /// That point's last two world positions (its acceleration by finite differences: the
    /// feed-forward cancels the finger's inertia at the finger, rotation of the hand included).
    history: [Vector; 2],
    dt_s: f32,
    /// Largest torsional friction torque the pads exert about the closing axis [N·m].
    spin_torque_max_nm: f64,
    /// Object inertia about its CoM in object axes.
    inertia_com_object_kg_m2: Matrix3<f64>,
    /// Set by [`Self::step_with_twist`], cleared by [`Self::step`].
    carry: Option<CarryCorrection>,
    /// The finger's prismatic joint in the world frame (its velocity motor opens it); in the
    /// hand frame the finger body itself slides along y only.
    finger_joint: Option<ImpulseJointHandle>,
    /// The fixed pad's centre along the gripper's y when closed [m].
    pad_a_closed_y_m: f32,
    /// Once opening: (finger speed [m/s], distance each finger has moved away so far [m]).
    opening: Option<(f32, f32)>,
    /// Pad thickness along the closing axis [m].
    pad_thickness_m: f32,
    /// Which frame rapier integrates in.
    frame: InHandFrame,
    /// In the hand frame: the hand's pose at the current tick (world), exact.
    hand_pose_world: Isometry3<f64>,
    /// In the hand frame: the hand's twist [v; ω] at the current tick (world; v of the TCP).
    hand_twist_world: Vector6<f64>,
    /// Object mass [kg].
    mass_kg: f64,
    /// The stick fast path (hand frame): its margin, 0 = off ([`GraspConfig::stick_margin`]).
    stick: StickLimits,
    /// rapier steps in a row after which the object has been at rest in the hand.
    rest_steps: u32,
    /// Steps taken by rapier and by the stick fast path.
    steps: StepCounts,
}

/// What the pads' friction can carry, for the stick fast path (module docs, "Stick fast
/// path").
#[derive(Clone, Copy, Debug)]
struct StickLimits {
    margin: f64,
    /// Coulomb coefficient pad × the object's least slippery part.
    mu: f64,
    /// Half the grasp width: the contacts lie at (0, ±w/2, 0) in the hand frame [m].
    half_width_m: f64,
    /// Torsion lever of each contact [fixed pad, finger's pad] [m]: the torque about the
    /// closing axis that friction resists per newton of normal force and per unit μ.
    lever_m: [f64; 2],
    /// The modelled patch's lever, (2/3)·a: the least `lever_m` (a point contact).
    patch_lever_m: f64,
    /// Normal force of the finger's pad [N].
    grip_force_n: f64,
}

/// Steps of one in-hand run: solved by rapier or carried rigidly by the stick fast path.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepCounts {
    /// Steps rapier solved.
    pub rapier: u64,
    /// Steps the object was carried rigidly (the stick fast path).
    pub stuck: u64,
}

/// rapier steps at rest in a row before the stick fast path may carry the object.
const STICK_REST_STEPS: u32 = 3;
/// At rest in the hand: CoM speed [m/s] and angular speed [rad/s] relative to the hand below
/// these (a creep of 0.1 mm/s is 0.1 mm of slip over a toss).
const STICK_REST_M_S: f64 = 1.0e-4;
const STICK_REST_RAD_S: f64 = 1.0e-3;

impl StickLimits {
    /// Whether the pads carry the load by friction within the margin: force `f` at the CoM
    /// `com` and torque `t` about it (hand frame), the object at rest in the hand.
    ///
    /// The contacts lie on the closing axis at (0, ±w/2, 0) (the sampler centres the TCP
    /// between them). The finger's pad (+y) presses with the grip force N_b, the fixed pad
    /// (−y) with N_a = N_b − f_y. With τ the load's moment about the TCP (t + com × f), the
    /// pads' tangential forces T_a + T_b = −f_xz and (w/2)·ŷ × (T_b − T_a) = −τ_xz give
    /// T_b − T_a = (2/w)·ŷ × τ_xz; the torsion τ_y is shared in proportion to the contacts'
    /// capacities μ·N_i·r_i. Each contact's force and torsion must lie inside the diamond
    /// |T_i|/(μ N_i) + |τ_i|/(μ N_i r_i) ≤ margin, which is inside Coulomb's limit surface of
    /// the contact (convex, through those two corners). Sufficient for stick, with
    /// N_a ≥ (1 − margin)·N_b; the pressure's shift across a pad face, which also carries
    /// τ_xz, is left out.
    fn holds(&self, com: &Vector3<f64>, f: &Vector3<f64>, t: &Vector3<f64>) -> bool {
        let k = self.margin;
        let n = [self.grip_force_n - f.y, self.grip_force_n];
        if k <= 0.0 || n[0] < (1.0 - k) * n[1] {
            return false;
        }
        let tau = t + com.cross(f);
        let tau_xz = Vector3::new(tau.x, 0.0, tau.z);
        let f_xz = Vector3::new(f.x, 0.0, f.z);
        let d = Vector3::y().cross(&tau_xz) / self.half_width_m;
        let tangential = [0.5 * (-f_xz - d), 0.5 * (-f_xz + d)];
        let capacity = self.mu * (n[0] * self.lever_m[0] + n[1] * self.lever_m[1]);
        let torsion_use = tau.y.abs() / capacity;
        (0..2).all(|i| tangential[i].norm() / (self.mu * n[i]) + torsion_use <= k)
    }
}

pub(crate) fn from_pose(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let q = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
            q.w as f64, q.x as f64, q.y as f64, q.z as f64,
        )),
    )
}

fn v3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

const PADS: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;

impl InHandSim {
    /// Build the world with the gripper at `gripper_pose_world` holding `object` per `grasp`,
    /// hand and object at rest (as a realised motion starts, in its static hold).
    pub fn new(
        object: &ObjectSpec,
        grasp: &Grasp,
        grip_force_n: f64,
        cfg: &GraspConfig,
        gripper_pose_world: &Isometry3<f64>,
    ) -> Self {
        let mut world = contact_world(cfg);
        // In the hand frame the gripper stands at the origin and gravity is one of the
        // inertial forces applied to the object (module docs, "Hand frame").
        let hand = cfg.frame == InHandFrame::Hand;
        // The gripper's pose in rapier's frame.
        let gripper_in_sim = if hand {
            world.gravity = Vector::ZERO;
            Isometry3::identity()
        } else {
            *gripper_pose_world
        };

        let half_w = 0.5 * grasp.width_m as f32;
        let pt = 0.5 * cfg.pad_thickness_m as f32;
        let gripper = world.insert_body(
            RigidBodyBuilder::kinematic_position_based()
                .pose(to_rapier_pose(&gripper_in_sim))
                .can_sleep(false),
        );
        let groups = |g: Group, f: Group| InteractionGroups::new(g, f, InteractionTestMode::And);
        let edge = pad_edge_radius_m(cfg, object);
        let pad = || pad_collider(cfg, edge).collision_groups(groups(PADS, OBJECT));
        let pad_a = world.insert_collider(
            pad().translation(Vector::new(0.0, -half_w - pt, 0.0)),
            Some(gripper),
        );
        // Motor-driven finger: starts touching the object; its motor pushes along −y with exactly
        // the grip force (a velocity motor saturated at its force limit).
        let finger_anchor = Vector::new(0.0, half_w + pt, 0.0);
        let finger_pose = gripper_in_sim * Translation3::new(0.0, (half_w + pt) as f64, 0.0);
        let fm = cfg.finger_mass_kg as f32;
        let finger_body = finger_body(RigidBodyBuilder::dynamic(), &finger_pose, cfg);
        let (finger, finger_joint) = if hand {
            // In the hand frame the finger's slide is the world's y axis: its other degrees of
            // freedom are locked on the body itself, with no joint for the solver.
            let finger = world.insert_body(
                finger_body
                    .enabled_translations(false, true, false)
                    .lock_rotations(),
            );
            (finger, None)
        } else {
            let finger = world.insert_body(finger_body);
            let joint = PrismaticJointBuilder::new(Vector::Y)
                .local_anchor1(Vector::new(0.0, half_w + pt, 0.0))
                .local_anchor2(Vector::ZERO)
                .limits([-2.0 * half_w - 0.005, cfg.stroke_m as f32]);
            (
                finger,
                Some(world.insert_impulse_joint(gripper, finger, joint)),
            )
        };
        let pad_b = world.insert_collider(pad(), Some(finger));

        let object_pose = gripper_in_sim * grasp.object_in_gripper;
        let obj = insert_object(
            &mut world,
            object,
            RigidBodyBuilder::dynamic().pose(to_rapier_pose(&object_pose)),
            groups(OBJECT, PADS),
        );
        let spin_torque_max_nm = patch_torque_max_nm(object, grip_force_n, cfg.pad_patch_radius_m);
        Self {
            world,
            gripper,
            object: obj,
            pads: [pad_a, pad_b],
            finger,
            grip_force_n: grip_force_n as f32,
            finger_mass_kg: fm,
            finger_anchor_in_gripper: finger_anchor,
            history: [to_rapier_pose(&finger_pose).translation; 2],
            dt_s: cfg.dt_s as f32,
            spin_torque_max_nm,
            inertia_com_object_kg_m2: object.mass.inertia_com_object_kg_m2,
            carry: None,
            finger_joint,
            pad_thickness_m: cfg.pad_thickness_m as f32,
            pad_a_closed_y_m: -half_w - pt,
            opening: None,
            frame: cfg.frame,
            hand_pose_world: *gripper_pose_world,
            hand_twist_world: Vector6::zeros(),
            mass_kg: object.mass.mass_kg,
            stick: StickLimits {
                margin: if hand { cfg.stick_margin } else { 0.0 },
                mu: least_friction(object),
                half_width_m: 0.5 * grasp.width_m,
                lever_m: [0.0; 2],
                patch_lever_m: (2.0 / 3.0) * cfg.pad_patch_radius_m,
                grip_force_n,
            },
            rest_steps: 0,
            steps: StepCounts::default(),
        }
    }

    /// Steps so far solved by rapier and carried by the stick fast path.
    pub fn step_counts(&self) -> StepCounts {
        self.steps
    }

    /// Advance one physics step with the gripper moving to `next_gripper_pose_world`; the
    /// object's state reads as rapier left it (carried by the hand's mean twist over the step).
    pub fn step(&mut self, next_gripper_pose_world: &Isometry3<f64>) {
        self.carry = None;
        if self.frame == InHandFrame::Hand {
            // The mean twist over the step stands for the hand's twist at the next tick.
            let twist = mean_twist(
                &self.hand_pose_world,
                next_gripper_pose_world,
                self.dt_s as f64,
            );
            self.advance_in_hand_frame(next_gripper_pose_world, &twist);
            return;
        }
        self.advance(next_gripper_pose_world);
    }

    /// Advance one physics step with the gripper moving to `next_gripper_pose_world`, where its
    /// exact twist [v; ω] (world frame, v of the gripper origin) is `gripper_twist_world`; the
    /// object's state then reads as carried by that twist (module docs, "Exact carry").
    pub fn step_with_twist(
        &mut self,
        next_gripper_pose_world: &Isometry3<f64>,
        gripper_twist_world: &Vector6<f64>,
    ) {
        if self.frame == InHandFrame::Hand {
            self.advance_in_hand_frame(next_gripper_pose_world, gripper_twist_world);
            return;
        }
        // The poses rapier moves between, in its own f32.
        let now = from_pose(self.world.bodies[self.gripper].position());
        let next = from_pose(&to_rapier_pose(next_gripper_pose_world));
        let dv = gripper_twist_world - mean_twist(&now, &next, self.dt_s as f64);
        self.carry = Some(CarryCorrection {
            origin: next.translation.vector,
            dv: dv.fixed_rows::<3>(0).into_owned(),
            dw: dv.fixed_rows::<3>(3).into_owned(),
        });
        self.advance(next_gripper_pose_world);
    }

    fn advance(&mut self, next_gripper_pose_world: &Isometry3<f64>) {
        let next = to_rapier_pose(next_gripper_pose_world);
        self.world.bodies[self.gripper].set_next_kinematic_position(next);
        let closing = next.rotation * Vector::Y;
        let [p0, p1] = self.history;
        let p2 = next * self.finger_anchor_in_gripper;
        let accel = (p2 - 2.0 * p1 + p0) / (self.dt_s * self.dt_s);
        self.history = [p1, p2];
        let feed_forward = closing * closing.dot(accel) * self.finger_mass_kg;
        self.drive_finger(-closing * self.grip_force_n + feed_forward);
        if self.patches_press() {
            self.torsional_friction(next_gripper_pose_world);
        }
        self.world.step();
        self.steps.rapier += 1;
    }

    /// One step in the hand frame, the hand moving from its current tick's pose and twist to
    /// `next_pose_world` with exact twist `next_twist_world`. The frame's inertial forces are
    /// those of the step's midpoint (the hand's accelerations its twist's changes over the
    /// step), applied to the object as a force at its CoM and a torque (module docs).
    fn advance_in_hand_frame(
        &mut self,
        next_pose_world: &Isometry3<f64>,
        next_twist_world: &Vector6<f64>,
    ) {
        let dt = self.dt_s as f64;
        let (t0, t1) = (self.hand_twist_world, *next_twist_world);
        let r_mid = self
            .hand_pose_world
            .rotation
            .slerp(&next_pose_world.rotation, 0.5);
        let to_hand = r_mid.inverse();
        let accel = to_hand * ((t1.fixed_rows::<3>(0) - t0.fixed_rows::<3>(0)) / dt);
        let omega = to_hand * (0.5 * (t0.fixed_rows::<3>(3) + t1.fixed_rows::<3>(3)));
        let alpha = to_hand * ((t1.fixed_rows::<3>(3) - t0.fixed_rows::<3>(3)) / dt);
        let gravity = to_hand * crate::math::gravity_world();
        let b = &self.world.bodies[self.object];
        let r = from_pose(b.position()).rotation.to_rotation_matrix();
        let inertia = r.matrix() * self.inertia_com_object_kg_m2 * r.matrix().transpose();
        let (com, v, w) = (v3(b.center_of_mass()), v3(b.linvel()), v3(b.angvel()));
        if self.rest_steps >= STICK_REST_STEPS && self.patches_press() {
            // Stick fast path (module docs): the load of the object at rest in the hand.
            let zero = Vector3::zeros();
            let (f, t) = hand_frame_loads(
                self.mass_kg,
                &inertia,
                &com,
                &zero,
                &zero,
                &gravity,
                &accel,
                &omega,
                &alpha,
            );
            if self.stick.holds(&com, &f, &t) {
                for h in [self.object, self.finger] {
                    let b = &mut self.world.bodies[h];
                    b.set_linvel(Vector::ZERO, false);
                    b.set_angvel(Vector::ZERO, false);
                }
                self.steps.stuck += 1;
                self.hand_pose_world = *next_pose_world;
                self.hand_twist_world = t1;
                return;
            }
        }
        let (force, torque) = hand_frame_loads(
            self.mass_kg,
            &inertia,
            &com,
            &v,
            &w,
            &gravity,
            &accel,
            &omega,
            &alpha,
        );
        let b = &mut self.world.bodies[self.object];
        // Forces and torques both stay applied until cleared.
        b.reset_forces(false);
        b.reset_torques(false);
        b.add_force(
            Vector::new(force.x as f32, force.y as f32, force.z as f32),
            true,
        );
        b.add_torque(
            Vector::new(torque.x as f32, torque.y as f32, torque.z as f32),
            true,
        );
        // The finger: the grip force alone (its own inertial force along the slide is what the
        // world frame's feed-forward cancels; across the slide the hand takes it).
        self.drive_finger(-Vector::Y * self.grip_force_n);
        if self.patches_press() {
            let still = Isometry3::identity();
            patch_torsion(
                &mut self.world,
                self.object,
                &self.inertia_com_object_kg_m2,
                &still,
                &still,
                dt,
                self.spin_torque_max_nm,
                &torque,
            );
        }
        self.world.step();
        self.steps.rapier += 1;
        let b = &self.world.bodies[self.object];
        let at_rest =
            v3(b.linvel()).norm() < STICK_REST_M_S && v3(b.angvel()).norm() < STICK_REST_RAD_S;
        self.rest_steps = if at_rest { self.rest_steps + 1 } else { 0 };
        if self.rest_steps >= STICK_REST_STEPS && self.stick.margin > 0.0 {
            // The contacts the fast path freezes: their torsion levers.
            self.stick.lever_m = self
                .pads
                .map(|h| torsion_lever_m(&self.world, h).max(self.stick.patch_lever_m));
        }
        self.hand_pose_world = *next_pose_world;
        self.hand_twist_world = t1;
    }

    /// Whether the pads' patches resist spin over the coming step: not once the pad colliders
    /// are disabled (an instant release) or the hand opens (it presses no more), nor with no
    /// patches.
    fn patches_press(&self) -> bool {
        self.world.colliders[self.pads[0]].is_enabled()
            && self.opening.is_none()
            && self.spin_torque_max_nm > 0.0
    }

    /// The finger over the coming step: pushed with `push` while the hand grips; once opening
    /// it follows its set speed and the fixed pad steps outward on the hand.
    fn drive_finger(&mut self, push: Vector) {
        let f = &mut self.world.bodies[self.finger];
        f.reset_forces(false);
        if let Some((speed, opened)) = &mut self.opening {
            *opened += *speed * self.dt_s;
            let y = self.pad_a_closed_y_m - *opened;
            self.world.colliders[self.pads[0]]
                .set_position_wrt_parent(Pose::from_translation(Vector::new(0.0, y, 0.0)));
        } else {
            f.add_force(push, true);
        }
    }

    /// Torsional friction of the pads' contact patches: a torque impulse about the closing axis
    /// that makes the object spin with the gripper over the coming step, limited by Coulomb's
    /// bound (sliding beyond it). rapier's point contacts resist no spin about their normal.
    fn torsional_friction(&mut self, next_gripper_pose_world: &Isometry3<f64>) {
        let now = from_pose(self.world.bodies[self.gripper].position());
        patch_torsion(
            &mut self.world,
            self.object,
            &self.inertia_com_object_kg_m2,
            &now,
            next_gripper_pose_world,
            self.dt_s as f64,
            self.spin_torque_max_nm,
            &Vector3::zeros(),
        );
    }

    /// Current object state (carried by the hand's exact twist after [`Self::step_with_twist`]).
    pub fn object_state(&self) -> BodyState {
        let b = &self.world.bodies[self.object];
        if self.frame == InHandFrame::Hand {
            // The hand-frame state carried by the hand's exact pose and twist.
            let h = &self.hand_pose_world;
            let (v_hand, w_hand) = (
                self.hand_twist_world.fixed_rows::<3>(0).into_owned(),
                self.hand_twist_world.fixed_rows::<3>(3).into_owned(),
            );
            let lever = h.rotation * v3(b.center_of_mass());
            return BodyState {
                pose_world: h * from_pose(b.position()),
                com_world: h.translation.vector + lever,
                com_velocity_world: v_hand + w_hand.cross(&lever) + h.rotation * v3(b.linvel()),
                angular_velocity_world: w_hand + h.rotation * v3(b.angvel()),
            };
        }
        let com_world = v3(b.center_of_mass());
        let (mut v, mut w) = (v3(b.linvel()), v3(b.angvel()));
        if let Some(c) = &self.carry {
            v += c.dv + c.dw.cross(&(com_world - c.origin));
            w += c.dw;
        }
        BodyState {
            pose_world: from_pose(b.position()),
            com_world,
            com_velocity_world: v,
            angular_velocity_world: w,
        }
    }

    /// Pose of the motor-driven finger in the gripper frame (diagnostics and tests).
    pub fn finger_in_gripper(&self) -> Isometry3<f64> {
        let g = from_pose(self.world.bodies[self.gripper].position());
        g.inverse() * from_pose(self.world.bodies[self.finger].position())
    }

    /// Force [N] each pad presses with along the closing axis, from the last step's normal
    /// contact impulses (diagnostics). Only the points the solver used count: rapier keeps the
    /// impulse of a manifold point that dropped out of the solve, and `total_impulse` adds it.
    pub fn pad_normal_forces_n(&self) -> [f64; 2] {
        let dt = self.world.integration_parameters.dt as f64;
        let closing = v3(self.world.bodies[self.gripper].position().rotation * Vector::Y);
        self.pads.map(|h| {
            let impulse: Vector3<f64> = solver_points(&self.world, h)
                .map(|(_, normal, p)| v3(normal * p.data.impulse))
                .sum();
            impulse.dot(&closing).abs() / dt
        })
    }

    /// Contact points the solver used on each pad in the last step (diagnostics).
    pub fn pad_contact_points(&self) -> [usize; 2] {
        self.pads.map(|h| {
            self.world
                .narrow_phase
                .contact_pairs_with(h)
                .flat_map(|p| p.solver_manifolds().iter())
                .map(|m| m.data.solver_contacts.len())
                .sum()
        })
    }

    /// Start opening: the grip force is withdrawn and each finger moves away from the object at
    /// `speed_m_s` (relative to the hand) from the next step on.
    pub fn open(&mut self, speed_m_s: f64) {
        let speed = speed_m_s as f32;
        self.opening = Some((speed, 0.0));
        let Some(joint) = self.finger_joint else {
            // The hand frame: the finger moves at the set speed whatever pushes on it.
            let f = &mut self.world.bodies[self.finger];
            f.set_body_type(RigidBodyType::KinematicVelocityBased, true);
            f.set_linvel(Vector::Y * speed, true);
            return;
        };
        if let Some(j) = self.world.impulse_joints.get_mut(joint, true) {
            // Velocity control, stiff enough that the finger moves at the set speed.
            j.data
                .set_motor_velocity(JointAxis::LinX, speed, 1.0e4)
                .set_motor_max_force(JointAxis::LinX, f32::MAX);
        }
    }

    /// The distance between the two pads' inner faces along the closing axis [m]: what the
    /// gripper's finger position encodes (the object's width across the grasp while held).
    pub fn finger_gap_m(&self) -> f64 {
        let hand = from_pose(self.world.bodies[self.gripper].position()).inverse();
        let y = |c: ColliderHandle| {
            let p = from_pose(self.world.colliders[c].position());
            (hand * p).translation.y
        };
        let half_thickness = 0.5 * self.pad_thickness_m as f64;
        (y(self.pads[1]) - half_thickness) - (y(self.pads[0]) + half_thickness)
    }

    /// Distance each finger has moved away since [`Self::open`] [m]; 0 before.
    pub fn opened_m(&self) -> f64 {
        self.opening.map_or(0.0, |(_, d)| d as f64)
    }

    /// Whether either pad pushed on the object in the last step: a solver contact with a
    /// normal impulse (rapier also keeps speculative contacts across gaps up to ~1 mm).
    pub fn in_contact(&self) -> bool {
        self.pads.iter().any(|&h| pushes(&self.world, h))
    }

    /// Release: remove the finger contacts.
    pub fn release(&mut self) {
        for h in self.pads {
            self.world.colliders[h].set_enabled(false);
        }
    }
}

/// A rapier world with the contact settings of the in-hand phase (module docs): Coulomb
/// friction, no contact recycling, warm-started joints, stiff critically damped contacts, and
/// tolerances scaled to centimetre objects. The catching hand and the cup use it with their
/// own sub-steps and contact frequency ([`impact_world`]).
pub(crate) fn contact_world(cfg: &GraspConfig) -> PhysicsWorld {
    world_with(cfg, cfg.solver_iterations, cfg.contact_frequency_hz)
}

/// The world of the impacts in the world frame (the catching hand, the cup): the in-hand
/// phase's settings but its own sub-steps and contact frequency
/// (`grasp.impact_solver_iterations`, `impact_contact_frequency_hz`).
pub(crate) fn impact_world(cfg: &GraspConfig) -> PhysicsWorld {
    world_with(
        cfg,
        cfg.impact_solver_iterations
            .unwrap_or(cfg.solver_iterations),
        cfg.impact_contact_frequency_hz
            .unwrap_or(cfg.contact_frequency_hz),
    )
}

fn world_with(
    cfg: &GraspConfig,
    solver_iterations: usize,
    contact_frequency_hz: f64,
) -> PhysicsWorld {
    let mut world = PhysicsWorld {
        gravity: Vector::new(0.0, 0.0, -crate::math::G_M_S2 as f32),
        ..Default::default()
    };
    let ip = &mut world.integration_parameters;
    ip.dt = cfg.dt_s as f32;
    ip.num_solver_iterations = solver_iterations;
    ip.friction_model = FrictionModel::Coulomb;
    ip.contact_recycling = false;
    ip.warmstart_joints = true;
    // Objects are centimetres in size: scale tolerances (allowed penetration etc.) to them.
    ip.length_unit = 0.05;
    // Rapier's contacts are springs whose stiffness scales with the effective mass (k = m ω²):
    // at the default 30 Hz a 20 g finger pressing with 40 N sinks ~5 cm into the object.
    // A stiff (2 kHz), critically damped contact keeps penetration to ~0.1 mm.
    ip.contact_softness = SpringCoefficients::new(contact_frequency_hz as f32, 1.0);
    ip.static_contact_softness = ip.contact_softness;
    world
}

/// The pads' edge radius against `object`: `polyhedron_pad_edge_radius_m` when every part is
/// a box or a hull (where set), else `pad_edge_radius_m`.
pub fn pad_edge_radius_m(cfg: &GraspConfig, object: &ObjectSpec) -> f64 {
    let polyhedral = object.parts.iter().all(|p| {
        matches!(
            p.shape,
            crate::object::Shape::Box { .. } | crate::object::Shape::Hull { .. }
        )
    });
    match cfg.polyhedron_pad_edge_radius_m {
        Some(r) if polyhedral => r,
        _ => cfg.pad_edge_radius_m,
    }
}

/// A 2F-85 finger body of `builder`'s type at `pose`: `grasp.finger_mass_kg`, the inertia of
/// a pad-sized plate, no gravity (its weight is the hand's), never asleep.
pub(crate) fn finger_body(
    builder: RigidBodyBuilder,
    pose: &Isometry3<f64>,
    cfg: &GraspConfig,
) -> RigidBodyBuilder {
    let fm = cfg.finger_mass_kg as f32;
    let (px, pz) = (0.5 * cfg.pad_width_m as f32, 0.5 * cfg.pad_length_m as f32);
    builder
        .pose(to_rapier_pose(pose))
        .gravity_scale(0.0)
        .can_sleep(false)
        .additional_mass_properties(MassProperties::new(
            Vector::ZERO,
            fm,
            Vector::splat(fm / 12.0 * (4.0 * (px * px + pz * pz))),
        ))
}

/// One 2F-85 pad: a massless rubber cuboid (friction 1.0, combined by product), its edges
/// rounded by `edge_radius_m` ([`pad_edge_radius_m`]) while the faces stay where a sharp
/// cuboid's would be.
pub(crate) fn pad_collider(cfg: &GraspConfig, edge_radius_m: f64) -> ColliderBuilder {
    let (px, pz, pt) = (
        0.5 * cfg.pad_width_m as f32,
        0.5 * cfg.pad_length_m as f32,
        0.5 * cfg.pad_thickness_m as f32,
    );
    let edge = (edge_radius_m as f32).min(px.min(pt).min(pz));
    let shape = if edge > 0.0 {
        ColliderBuilder::round_cuboid(px - edge, pt - edge, pz - edge, edge)
    } else {
        ColliderBuilder::cuboid(px, pt, pz)
    };
    shape
        .friction(1.0)
        .friction_combine_rule(CoefficientCombineRule::Multiply)
        .density(0.0)
}

/// Insert `object` as the dynamic body `body` (pose and velocities set by the caller): one
/// collider per part with its own friction, mass properties from ours (exact, f64) rather
/// than rapier's, so simulation and ground truth agree.
pub(crate) fn insert_object(
    world: &mut PhysicsWorld,
    object: &ObjectSpec,
    body: RigidBodyBuilder,
    groups: InteractionGroups,
) -> RigidBodyHandle {
    let mp = &object.mass;
    let eig = mp.principal_axes_in_object;
    let rot = UnitQuaternion::from_matrix(&eig);
    let q = rot.quaternion();
    let com = mp.com_in_object_m;
    let mprops = MassProperties::with_principal_inertia_frame(
        Vector::new(com.x as f32, com.y as f32, com.z as f32),
        mp.mass_kg as f32,
        Vector::new(
            mp.principal_moments_kg_m2.x as f32,
            mp.principal_moments_kg_m2.y as f32,
            mp.principal_moments_kg_m2.z as f32,
        ),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    );
    let obj = world.insert_body(
        body.can_sleep(false)
            .gyroscopic_forces_enabled(true)
            .additional_mass_properties(mprops),
    );
    for (pose, shape, friction) in object.part_shapes() {
        world.insert_collider(
            ColliderBuilder::new(shape)
                .position(pose)
                .density(0.0)
                .friction(friction as f32)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .collision_groups(groups),
            Some(obj),
        );
    }
    obj
}

/// The torsion lever of pad `h`'s contact in the last step [m]: half the mean distance of its
/// solver contact points from their centroid, across the closing axis (the pad's y). A
/// uniformly pressed patch resists spin with μ·N times its area's mean distance from the
/// centre; the manifold's points are the contact polygon's corners, and half their mean
/// distance is below the area's (a square: 0.35 against 0.38 of its side). 0 for a point.
fn torsion_lever_m(world: &PhysicsWorld, h: ColliderHandle) -> f64 {
    let pad = world.colliders[h].position();
    let mut points = [Vector3::zeros(); 16];
    let mut n = 0;
    for (first, _, p) in solver_points(world, h).take(points.len()) {
        // Contact point on the pad, in the pad's frame, then the hand's.
        let local = if first { p.local_p1 } else { p.local_p2 };
        points[n] = v3(pad.rotation * local + pad.translation);
        n += 1;
    }
    if n < 2 {
        return 0.0;
    }
    let pts = &points[..n];
    let centroid = pts.iter().sum::<Vector3<f64>>() / n as f64;
    let across = |p: &Vector3<f64>| {
        let d = p - centroid;
        (d.x * d.x + d.z * d.z).sqrt()
    };
    0.5 * pts.iter().map(across).sum::<f64>() / n as f64
}

/// Whether collider `h` pushed on anything in the last step: a solver contact with a normal
/// impulse (rapier also keeps speculative contacts across gaps up to ~1 mm).
pub(crate) fn pushes(world: &PhysicsWorld, h: ColliderHandle) -> bool {
    solver_points(world, h).any(|(_, _, p)| p.data.impulse > 0.0)
}

/// The manifold points the solver used on collider `h` in the last step, each with whether `h`
/// is its pair's first collider and its manifold's normal. Only these count: rapier keeps the
/// impulse of a manifold point that dropped out of the solve.
fn solver_points(
    world: &PhysicsWorld,
    h: ColliderHandle,
) -> impl Iterator<Item = (bool, Vector, &Contact)> {
    world
        .narrow_phase
        .contact_pairs_with(h)
        .flat_map(move |pair| {
            let first = pair.collider1 == h;
            pair.solver_manifolds().iter().flat_map(move |m| {
                m.data.solver_contacts.iter().map(move |c| {
                    (
                        first,
                        m.data.normal,
                        &m.points[(c.contact_id[0] & !NEW_CONTACT_BIT) as usize],
                    )
                })
            })
        })
}

/// Torsional friction of two pads' contact patches on `object`: a torque impulse about the
/// closing axis (the hand's y) that makes the object spin with the hand, moving from `now` to
/// `next` in `dt_s`, over the coming step, limited by Coulomb's bound `max_nm` (sliding beyond
/// it). rapier's point contacts resist no spin about their normal. `applied_torque` is what
/// else turns the object over the step (the hand frame's inertial torque; zero in the world).
#[allow(clippy::too_many_arguments)]
pub(crate) fn patch_torsion(
    world: &mut PhysicsWorld,
    object: RigidBodyHandle,
    inertia_com_object_kg_m2: &Matrix3<f64>,
    now: &Isometry3<f64>,
    next: &Isometry3<f64>,
    dt_s: f64,
    max_nm: f64,
    applied_torque: &Vector3<f64>,
) {
    let omega_hand = (next.rotation * now.rotation.inverse()).scaled_axis() / dt_s;
    let axis = next.rotation * Vector3::y();
    let b = &mut world.bodies[object];
    let r = from_pose(b.position()).rotation.to_rotation_matrix();
    let inertia = r.matrix() * inertia_com_object_kg_m2 * r.matrix().transpose();
    let Some(inv) = inertia.try_inverse() else {
        return;
    };
    let spin = (v3(b.angvel()) + inv * applied_torque * dt_s - omega_hand).dot(&axis);
    // Impulse j about the axis changes the spin by (aᵀ I⁻¹ a)·j.
    let j_stick = -spin / axis.dot(&(inv * axis));
    let j_max = max_nm * dt_s;
    let j = (axis * j_stick.clamp(-j_max, j_max)).cast::<f32>();
    b.apply_torque_impulse(Vector::new(j.x, j.y, j.z), true);
}

/// The bound of [`patch_torsion`] for `object` pressed by `grip_force_n`: two disc patches of
/// radius a, pressed with uniform pressure, each resist spin with at most (2/3)·μ·F·a; μ = pad
/// (1.0) × the least slippery part's.
pub(crate) fn patch_torque_max_nm(
    object: &ObjectSpec,
    grip_force_n: f64,
    patch_radius_m: f64,
) -> f64 {
    let mu = least_friction(object);
    if mu.is_finite() {
        2.0 * (2.0 / 3.0) * mu * grip_force_n * patch_radius_m
    } else {
        0.0
    }
}

/// The Coulomb coefficient of the pads (1.0) on `object`'s least slippery part (∞ with no parts).
fn least_friction(object: &ObjectSpec) -> f64 {
    object
        .parts
        .iter()
        .map(|p| p.friction)
        .fold(f64::INFINITY, f64::min)
}

/// The mean twist [v; ω] (world; v of the origin) that moves a body from `now` to `next` in
/// `dt_s`.
fn mean_twist(now: &Isometry3<f64>, next: &Isometry3<f64>, dt_s: f64) -> Vector6<f64> {
    let v = (next.translation.vector - now.translation.vector) / dt_s;
    let w = (next.rotation * now.rotation.inverse()).scaled_axis() / dt_s;
    Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// The inertial loads on a body in a frame whose origin accelerates at `accel` and which turns
/// at `omega` with angular acceleration `alpha` (all in the frame's axes; `gravity` too): the
/// force at the CoM and the torque about it that make rapier's integration in the frame,
/// I·ẇ + w × I·w = τ_contact + τ (its gyroscopic term included), the inertial Newton–Euler
/// equations. Body CoM `com`, velocity `v` and angular velocity `w` relative to the frame.
///
/// Force: m·(g − a − α × c − Ω × (Ω × c) − 2 Ω × v). Torque, from d/dt (I (Ω + w)) taken in
/// the inertial frame, with İ = [w]× I − I [w]× in the frame:
/// −(w × I Ω − I (w × Ω) + I α + Ω × I Ω + Ω × I w).
#[allow(clippy::too_many_arguments)]
pub fn hand_frame_loads(
    mass_kg: f64,
    inertia: &Matrix3<f64>,
    com: &Vector3<f64>,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
    gravity: &Vector3<f64>,
    accel: &Vector3<f64>,
    omega: &Vector3<f64>,
    alpha: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let force = mass_kg
        * (gravity
            - accel
            - alpha.cross(com)
            - omega.cross(&omega.cross(com))
            - 2.0 * omega.cross(v));
    let i_omega = inertia * omega;
    let torque = -(w.cross(&i_omega) - inertia * w.cross(omega)
        + inertia * alpha
        + omega.cross(&i_omega)
        + omega.cross(&(inertia * w)));
    (force, torque)
}

/// Object inertia about its CoM in world axes, for orientation `r_object_world`.
pub fn inertia_world(object: &ObjectSpec, r_object_world: &UnitQuaternion<f64>) -> Matrix3<f64> {
    let r = r_object_world.to_rotation_matrix();
    r.matrix() * object.mass.inertia_com_object_kg_m2 * r.matrix().transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> StickLimits {
        StickLimits {
            margin: 0.5,
            mu: 0.8,
            half_width_m: 0.02,
            lever_m: [0.004, 0.006],
            patch_lever_m: 0.002,
            grip_force_n: 40.0,
        }
    }

    /// Whether `holds` flips between 0.99 and 1.01 of a load `at` times `unit`.
    fn bound_is(l: &StickLimits, unit: &Vector3<f64>, torque: bool, at: f64) -> bool {
        let load = |s: f64| {
            let (f, t) = if torque {
                (Vector3::zeros(), unit * s)
            } else {
                (unit * s, Vector3::zeros())
            };
            l.holds(&Vector3::zeros(), &f, &t)
        };
        load(0.99 * at) && !load(1.01 * at)
    }

    #[test]
    fn the_stick_bound_is_coulombs_on_each_pad_scaled_by_the_margin() {
        let l = limits();
        let (k, mu, n, w) = (0.5, 0.8, 40.0, 0.04);
        // A force across the closing axis: half on each pad, |T| ≤ k·μ·N each.
        assert!(bound_is(&l, &Vector3::x(), false, 2.0 * k * mu * n));
        assert!(bound_is(&l, &Vector3::z(), false, 2.0 * k * mu * n));
        // Toward the finger the fixed pad unloads: N − f_y ≥ (1 − k)·N.
        assert!(bound_is(&l, &Vector3::y(), false, k * n));
        // Toward the fixed pad it presses harder, and that alone never slips.
        assert!(l.holds(
            &Vector3::zeros(),
            &(-Vector3::y() * 10.0 * n),
            &Vector3::zeros()
        ));
        // Torsion about the closing axis: k·μ·N·(r_a + r_b).
        assert!(bound_is(
            &l,
            &Vector3::y(),
            true,
            k * mu * n * (0.004 + 0.006)
        ));
        // A moment across it is a couple of opposite friction forces w apart: τ/w ≤ k·μ·N.
        assert!(bound_is(&l, &Vector3::x(), true, k * mu * n * w));
        // A force at a lever arm is that force and its moment about the TCP.
        let com = Vector3::new(0.0, 0.0, 0.05);
        let f = Vector3::x() * 5.0; // moment about y: 0.25 N·m, far above torsion's 0.16
        assert!(!l.holds(&com, &f, &Vector3::zeros()));
        assert!(l.holds(&Vector3::zeros(), &f, &Vector3::zeros()));
        // Margin 0 is off.
        let off = StickLimits { margin: 0.0, ..l };
        assert!(!off.holds(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros()));
    }

    #[test]
    fn a_load_the_stick_bound_accepts_has_contact_forces_inside_coulombs_cones() {
        // Statics of the accepted loads: the split `holds` assumes balances the load and each
        // contact's force and torsion lie within Coulomb's limits (margin 1: the cones).
        let l = limits();
        let mut rng = crate::rng::Rng::new(3);
        let mut accepted = 0;
        for _ in 0..2000 {
            let v = |rng: &mut crate::rng::Rng, s: f64| {
                Vector3::new(rng.range(-s, s), rng.range(-s, s), rng.range(-s, s))
            };
            let (com, f, t) = (v(&mut rng, 0.01), v(&mut rng, 20.0), v(&mut rng, 0.1));
            if !l.holds(&com, &f, &t) {
                continue;
            }
            accepted += 1;
            let (w2, n_b) = (l.half_width_m, l.grip_force_n);
            let n_a = n_b - f.y;
            let tau = t + com.cross(&f);
            let d = Vector3::y().cross(&Vector3::new(tau.x, 0.0, tau.z)) / w2;
            let f_xz = Vector3::new(f.x, 0.0, f.z);
            let (t_a, t_b) = (0.5 * (-f_xz - d), 0.5 * (-f_xz + d));
            let cap = [n_a * l.lever_m[0], n_b * l.lever_m[1]];
            let spin = [
                -tau.y * cap[0] / (cap[0] + cap[1]),
                -tau.y * cap[1] / (cap[0] + cap[1]),
            ];
            // Contact forces on the object at (0, ∓w/2, 0) and their moments about the TCP.
            let (r_a, r_b) = (-Vector3::y() * w2, Vector3::y() * w2);
            let (p_a, p_b) = (Vector3::y() * n_a + t_a, -Vector3::y() * n_b + t_b);
            let force = p_a + p_b + f;
            let moment =
                r_a.cross(&p_a) + r_b.cross(&p_b) + Vector3::y() * (spin[0] + spin[1]) + tau;
            assert!(
                force.norm() < 1e-9 && moment.norm() < 1e-9,
                "{force} {moment}"
            );
            for (i, (tt, n)) in [(t_a, n_a), (t_b, n_b)].into_iter().enumerate() {
                assert!(n > 0.0);
                let use_ = tt.norm() / (l.mu * n) + spin[i].abs() / (l.mu * n * l.lever_m[i]);
                assert!(use_ <= l.margin + 1e-12, "pad {i}: friction use {use_}");
            }
        }
        assert!(accepted > 100, "only {accepted} of 2000 loads accepted");
    }
}
