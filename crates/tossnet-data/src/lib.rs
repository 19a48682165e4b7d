//! tossnet-data: the paper's simulated datasets (M_s, G_s, O_s, unseen) as npz shards that
//! numpy opens directly, with a JSON manifest, deterministic splits and summaries.

#![warn(missing_docs)]

pub mod dataset;
pub mod lerobot;
pub mod loader;
pub mod npz;
pub mod recording;
pub mod schema;
pub mod shard;
pub mod splits;
pub mod summary;

pub use dataset::{generate, merge, DataError, GenerateOptions, Manifest, Preset};
