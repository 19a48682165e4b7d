//! The vendors' log formats, each read (with errors naming file, line and column) and
//! written (for the test fixtures of `tossnet export-recording`).

pub mod gripper;
pub mod motive;
pub mod netft;
pub mod rtde;
pub mod table;
