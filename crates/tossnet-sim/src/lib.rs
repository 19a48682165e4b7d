//! tossnet-sim: a simulator of a UR5 + Robotiq 2F-85 + ATI Mini45 robot tossing rigid objects.
//!
//! Pipeline of one toss ([`toss::simulate_toss`]): a toss action ([`robot::toss_plan`]) is
//! realised by the velocity-controlled arm ([`robot::tracking`]); the object rides in the
//! gripper in rapier3d ([`grasp::in_hand`]), where it may slip; the wrist F/T and robot state
//! streams are measured ([`sensor`]); at release the exact free flight ([`flight`]) gives the
//! ground truth, parameterized in the paper's mock body frame ([`trajectory`]).

#![warn(missing_docs)]

pub mod catch;
pub mod config;
pub mod cup;
mod error;
pub mod flight;
pub mod grasp;
pub mod math;
pub mod names;
pub mod object;
pub mod rng;
pub mod robot;
pub mod sensor;
pub mod toss;
pub mod trajectory;

pub use config::SimConfig;
pub use error::SimError;

/// Revision of the simulator's physics, written into every dataset manifest (`generator`):
/// a change that makes the same configuration give other tosses bumps it, so datasets and the
/// results measured on them can be told apart.
/// - 1: until 2026-12-15.
/// - 2 (2026-12-16): the held object is carried by the hand's exact twist (no half-step lag);
///   the contact defaults from the convergence study (2 kHz contacts, 12 sub-steps, 0.1 kg
///   finger, rounded pad edges, warm-started joints).
/// - 3 (2026-12-20): sharp pad edges against objects made of boxes and hulls only
///   (`grasp.polyhedron_pad_edge_radius_m`); tosses of objects with a curved part are as in 2.
/// - 4 (2026-12-24): the true F/T reading of a physics step is the wrench at the step's
///   midpoint throughout (`toss::true_ft_series`); until 3 it rotated the held object's
///   step-mean force, half a step old, into the sensor frame of the step's end, which no latency
///   of a rigid-payload model fits. The tosses, grasps and flights are those of revision 3;
///   only the F/T streams differ.
/// - 5 (2026-12-24): the in-hand phase is integrated in the hand's own frame
///   (`grasp.frame = "hand"`: the gripper stands still, the object feels gravity and the
///   frame's inertial forces from the hand's exact motion), at 4 sub-steps and 1 kHz contacts:
///   a rigidly held object's release defect is ~100× smaller and the in-hand phase 2.8× as
///   fast. The catching hand and the cup keep revision 4's contact settings.
/// - 6 (2026-12-24): the stick fast path (`grasp.stick_margin`, 0.5): while the held object
///   is at rest in the hand and its load is inside half of what the pads' friction can carry,
///   rapier is not stepped and the object is carried rigidly (87 % of O_s's in-hand steps).
///   The same tosses as revision 5 (same grasps, motions and noise); a toss's flight differs by
///   a median 0.6 µm / 19 µrad, the tosses that slip or rock by more (rapier's solve is
///   chaotic there); 20 000 O_s tosses take 96 s instead of 242 s.
/// - 7 (2026-12-24): the arm's velocity loop integrates the joint positions by the trapezoid
///   of its sub-steps' velocities (`robot::tracking::realize`); until 6 the symplectic form put
///   every realised pose 50 µs ahead of the realised twist, so the robot stream's pose and
///   twist disagreed by 50 µs and the F/T reading looked 37 µs later than its filter makes it.
///   The same plans, grasps and noise; the realised motions move by up to v·50 µs.
pub const PHYSICS_REVISION: u32 = 7;
