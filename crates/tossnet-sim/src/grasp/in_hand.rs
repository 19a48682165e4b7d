//! The in-hand phase in rapier3d: a kinematic gripper holds the object with two rubber pads.
//!
//! One pad is fixed to the kinematic gripper body; the other rides a free prismatic joint and is
//! pushed toward the object by exactly the grip force (an applied force, plus the feed-forward
//! m_finger·a_gripper that cancels the finger's own inertia in the accelerating hand), so the
//! normal force is the configured grip force. Contacts are made near-rigid: rapier's default
//! soft contacts (30 Hz, stiffness ∝ effective mass) let a light finger sink through the object. Friction is Coulomb with per-part coefficients; contact recycling is off
//! (it froze contact normals and inflated the grip force). Release disables the pad colliders
//! rather than opening the fingers, which could strike the object again.

use crate::config::GraspConfig;
use crate::object::{to_rapier_pose, ObjectSpec};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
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

/// The rapier world of one grasp.
pub struct InHandSim {
    world: PhysicsWorld,
    gripper: RigidBodyHandle,
    object: RigidBodyHandle,
    pads: [ColliderHandle; 2],
    finger: RigidBodyHandle,
    grip_force_n: f32,
    finger_mass_kg: f32,
    /// The gripper's last two positions (for its acceleration by finite differences).
    history: [Vector; 2],
    dt_s: f32,
    /// Largest torsional friction torque the pads exert about the closing axis [N·m].
    spin_torque_max_nm: f64,
    /// Object inertia about its CoM in object axes.
    inertia_com_object_kg_m2: Matrix3<f64>,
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
    /// Build the world with the gripper at `gripper_pose_world` holding `object` per `grasp`.
    pub fn new(
        object: &ObjectSpec,
        grasp: &Grasp,
        grip_force_n: f64,
        cfg: &GraspConfig,
        gripper_pose_world: &Isometry3<f64>,
    ) -> Self {
        let mut world = PhysicsWorld {
            gravity: Vector::new(0.0, 0.0, -crate::math::G_M_S2 as f32),
            ..Default::default()
        };
        let ip = &mut world.integration_parameters;
        ip.dt = cfg.dt_s as f32;
        ip.num_solver_iterations = cfg.solver_iterations;
        ip.friction_model = FrictionModel::Coulomb;
        ip.contact_recycling = false;
        // Objects are centimetres in size: scale tolerances (allowed penetration etc.) to them.
        ip.length_unit = 0.05;
        // Rapier's contacts are springs whose stiffness scales with the effective mass (k = m ω²):
        // at the default 30 Hz a 20 g finger pressing with 40 N sinks ~5 cm into the object.
        // A stiff, near-critically damped contact keeps penetration to ~0.1 mm.
        ip.contact_softness = SpringCoefficients::new(cfg.contact_frequency_hz as f32, 1.0);
        ip.static_contact_softness = ip.contact_softness;

        let half_w = 0.5 * grasp.width_m as f32;
        let (px, pz, pt) = (
            0.5 * cfg.pad_width_m as f32,
            0.5 * cfg.pad_length_m as f32,
            0.5 * cfg.pad_thickness_m as f32,
        );
        let gripper = world.insert_body(
            RigidBodyBuilder::kinematic_position_based()
                .pose(to_rapier_pose(gripper_pose_world))
                .can_sleep(false),
        );
        let groups = |g: Group, f: Group| InteractionGroups::new(g, f, InteractionTestMode::And);
        let pad_a = world.insert_collider(
            ColliderBuilder::cuboid(px, pt, pz)
                .translation(Vector::new(0.0, -half_w - pt, 0.0))
                .friction(1.0)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .density(0.0)
                .collision_groups(groups(PADS, OBJECT)),
            Some(gripper),
        );
        // Motor-driven finger: starts touching the object; its motor pushes along −y with exactly
        // the grip force (a velocity motor saturated at its force limit).
        let finger_pose = gripper_pose_world * Translation3::new(0.0, (half_w + pt) as f64, 0.0);
        let fm = cfg.finger_mass_kg as f32;
        let finger_inertia = fm / 12.0 * (4.0 * (px * px + pz * pz));
        let finger = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(to_rapier_pose(&finger_pose))
                .gravity_scale(0.0)
                .can_sleep(false)
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    fm,
                    Vector::splat(finger_inertia),
                )),
        );
        let pad_b = world.insert_collider(
            ColliderBuilder::cuboid(px, pt, pz)
                .friction(1.0)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .density(0.0)
                .collision_groups(groups(PADS, OBJECT)),
            Some(finger),
        );
        let joint = PrismaticJointBuilder::new(Vector::Y)
            .local_anchor1(Vector::new(0.0, half_w + pt, 0.0))
            .local_anchor2(Vector::ZERO)
            .limits([-2.0 * half_w - 0.005, cfg.stroke_m as f32]);
        world.insert_impulse_joint(gripper, finger, joint);

        // The object: one collider per part with its own friction, mass properties from ours
        // (exact, f64) rather than rapier's, so simulation and ground truth agree.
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
        let object_pose = gripper_pose_world * grasp.object_in_gripper;
        let obj = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(to_rapier_pose(&object_pose))
                .can_sleep(false)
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
                    .collision_groups(groups(OBJECT, PADS)),
                Some(obj),
            );
        }
        // Two disc patches of radius a, pressed by the grip force F with uniform pressure, each
        // resist spin with at most (2/3)·μ·F·a; μ = pad (1.0) × the least slippery-part bound.
        let mu = object
            .parts
            .iter()
            .map(|p| p.friction)
            .fold(f64::INFINITY, f64::min);
        let spin_torque_max_nm = if mu.is_finite() {
            2.0 * (2.0 / 3.0) * mu * grip_force_n * cfg.pad_patch_radius_m
        } else {
            0.0
        };
        Self {
            world,
            gripper,
            object: obj,
            pads: [pad_a, pad_b],
            finger,
            grip_force_n: grip_force_n as f32,
            finger_mass_kg: fm,
            history: [to_rapier_pose(gripper_pose_world).translation; 2],
            dt_s: cfg.dt_s as f32,
            spin_torque_max_nm,
            inertia_com_object_kg_m2: object.mass.inertia_com_object_kg_m2,
        }
    }

    /// Advance one physics step with the gripper moving to `next_gripper_pose_world`.
    pub fn step(&mut self, next_gripper_pose_world: &Isometry3<f64>) {
        let next = to_rapier_pose(next_gripper_pose_world);
        self.world.bodies[self.gripper].set_next_kinematic_position(next);
        let closing = next.rotation * Vector::Y;
        let [p0, p1] = self.history;
        let accel = (next.translation - 2.0 * p1 + p0) / (self.dt_s * self.dt_s);
        self.history = [p1, next.translation];
        let feed_forward = closing * closing.dot(accel) * self.finger_mass_kg;
        let f = &mut self.world.bodies[self.finger];
        f.reset_forces(false);
        f.add_force(-closing * self.grip_force_n + feed_forward, true);
        // The pads' colliders are disabled at release: no patch friction after it.
        let held = self.world.colliders[self.pads[0]].is_enabled();
        if held && self.spin_torque_max_nm > 0.0 {
            self.torsional_friction(next_gripper_pose_world);
        }
        self.world.step();
    }

    /// Torsional friction of the pads' contact patches: a torque impulse about the closing axis
    /// that makes the object spin with the gripper over the coming step, limited by Coulomb's
    /// bound (sliding beyond it). rapier's point contacts resist no spin about their normal.
    fn torsional_friction(&mut self, next_gripper_pose_world: &Isometry3<f64>) {
        let dt = self.dt_s as f64;
        let now = from_pose(self.world.bodies[self.gripper].position());
        let omega_gripper =
            (next_gripper_pose_world.rotation * now.rotation.inverse()).scaled_axis() / dt;
        let axis = next_gripper_pose_world.rotation * Vector3::y();
        let b = &mut self.world.bodies[self.object];
        let r = from_pose(b.position()).rotation.to_rotation_matrix();
        let inertia = r.matrix() * self.inertia_com_object_kg_m2 * r.matrix().transpose();
        let Some(inv) = inertia.try_inverse() else {
            return;
        };
        let spin = (v3(b.angvel()) - omega_gripper).dot(&axis);
        // Impulse j about the axis changes the spin by (aᵀ I⁻¹ a)·j.
        let j_stick = -spin / axis.dot(&(inv * axis));
        let j_max = self.spin_torque_max_nm * dt;
        let j = (axis * j_stick.clamp(-j_max, j_max)).cast::<f32>();
        b.apply_torque_impulse(Vector::new(j.x, j.y, j.z), true);
    }

    /// Current object state.
    pub fn object_state(&self) -> BodyState {
        let b = &self.world.bodies[self.object];
        BodyState {
            pose_world: from_pose(b.position()),
            com_world: v3(b.center_of_mass()),
            com_velocity_world: v3(b.linvel()),
            angular_velocity_world: v3(b.angvel()),
        }
    }

    /// Pose of the motor-driven finger in the gripper frame (diagnostics and tests).
    pub fn finger_in_gripper(&self) -> Isometry3<f64> {
        let g = from_pose(self.world.bodies[self.gripper].position());
        g.inverse() * from_pose(self.world.bodies[self.finger].position())
    }

    /// Total normal force [N] on each pad from the last step's contact impulses (diagnostics).
    pub fn pad_normal_forces_n(&self) -> [f64; 2] {
        let dt = self.world.integration_parameters.dt as f64;
        self.pads.map(|h| {
            self.world
                .narrow_phase
                .contact_pairs_with(h)
                .map(|p| p.total_impulse_magnitude() as f64 / dt)
                .sum()
        })
    }

    /// Release: remove the finger contacts.
    pub fn release(&mut self) {
        for h in self.pads {
            self.world.colliders[h].set_enabled(false);
        }
    }
}

/// Object inertia about its CoM in world axes, for orientation `r_object_world`.
pub fn inertia_world(object: &ObjectSpec, r_object_world: &UnitQuaternion<f64>) -> Matrix3<f64> {
    let r = r_object_world.to_rotation_matrix();
    r.matrix() * object.mass.inertia_com_object_kg_m2 * r.matrix().transpose()
}
