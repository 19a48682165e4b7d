//! Proprioceptive sensors: the wrist F/T sensor and the robot state stream.

pub mod ft;
pub mod streams;
