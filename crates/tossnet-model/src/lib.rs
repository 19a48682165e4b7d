//! tossnet-model: TossNet and its variants (Sec. III-C), training (Sec. III-D), inference,
//! and the paper's metrics (Sec. IV-A).
//!
//! `features` turns dataset rows into network inputs and targets (`compensation`: the F/T
//! reading minus the gripper's own wrench), `model` is the network,
//! `training` the loss, optimizer and run directory, `inference` loads a run and predicts,
//! `realtime` is the streaming, allocation-free predictor of Algorithm 1, `identify` estimates
//! the held object's mass, CoM and inertia from the raw F/T and robot streams, `metrics` computes
//! rooted ADE/FDE, `baseline` holds the physics guesses every learned model must beat and the
//! learned baselines of Sec. IV-B, and `runs` loads any run directory. The backend (burn's
//! `flex` CPU backend, or a GPU with the `cuda` / `wgpu` cargo features) is chosen in `backend`.

#![warn(missing_docs)]

pub mod backend;
pub mod baseline;
pub mod compensation;
pub mod fastmath;
pub mod features;
pub mod identify;
pub mod inference;
pub mod lstm;
pub mod lstm_fused;
pub mod metrics;
pub mod model;
pub mod phys;
pub mod realtime;
pub mod record;
pub mod runs;
pub mod training;
