//! What the integration tests share: fresh temporary directories and tiny datasets.

#![allow(dead_code)]

use std::path::PathBuf;
use tossnet_data::{generate, GenerateOptions};
use tossnet_sim::SimConfig;

/// A fresh path for `name` under the temporary directory (removed if it exists), unique per
/// test binary and process.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "tossnet-{}-{}-{name}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The default simulator with three verified grasps per object (tiny datasets build fast).
pub fn sim3() -> SimConfig {
    let mut sim = SimConfig::default();
    sim.grasp.grasps_per_object = 3;
    sim
}

/// Generate `o`; its directory.
pub fn generated(o: GenerateOptions) -> PathBuf {
    generate(&o, &|| {}).unwrap();
    o.out
}
