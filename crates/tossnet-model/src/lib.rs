//! tossnet-model: trajectory predictors and the paper's metrics (Sec. IV-A).
//!
//! `metrics` implements rooted ADE and FDE for positions and orientations; `baseline` holds the
//! physics guesses every learned model must beat.

pub mod baseline;
pub mod features;
pub mod metrics;
