//! tossnet-model: TossNet and its variants (Sec. III-C), training (Sec. III-D), prediction, the
//! baselines of Sec. IV-B and the paper's metrics (Sec. IV-A), one folder per stage:
//!
//! - [`data`]: dataset rows → network inputs and targets (features, F/T compensation,
//!   normalization, batches);
//! - [`nn`]: the networks (TossNet, the packed and fused LSTMs);
//! - [`train`]: configuration, loss, the epoch loop, checkpoints, run directories;
//! - [`predict`]: batched and real-time prediction, run loading, toss records;
//! - [`baseline`]: the physics guesses every learned model must beat and the learned
//!   baselines; [`identify`]: payload identification; [`phys`]: phys-TossNet;
//! - [`metrics`]: rooted ADE/FDE; [`report`]: scoring runs and the paper's tables.
//!
//! The backend (burn's `flex` CPU backend, or a GPU with the `cuda` / `wgpu` cargo features)
//! is chosen in [`backend`]; the one error type is [`ModelError`].

#![warn(missing_docs)]

pub mod backend;
pub mod baseline;
pub mod data;
mod error;
pub mod identify;
pub mod metrics;
pub mod nn;
pub mod phys;
pub mod predict;
pub mod report;
pub mod train;

pub use error::ModelError;
