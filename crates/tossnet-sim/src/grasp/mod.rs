//! Grasping: antipodal grasp sampling and the rapier in-hand contact phase.

pub mod in_hand;
pub mod quality;
pub mod sampler;

pub use in_hand::{Grasp, InHandSim, StepCounts};
pub use sampler::{sample_grasps, GraspSet};
