//! From dataset rows to model inputs: [`features`] (binning, release references, targets),
//! [`compensation`] (the F/T reading minus the gripper's own wrench), [`normalization`] and
//! [`batch`] (normalized arrays and their tensors).

pub mod batch;
pub mod compensation;
pub mod features;
pub mod normalization;
