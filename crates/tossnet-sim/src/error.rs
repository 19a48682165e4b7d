//! The crate's error type for fallible public calls.

/// Why a simulator call failed; displays as one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The UR5 cannot reach or follow a pose.
    #[error(transparent)]
    Kinematics(#[from] crate::robot::ur5::KinematicsError),
    /// An object library file or object definition is invalid.
    #[error(transparent)]
    Object(#[from] crate::object::ObjectError),
    /// No feasible toss, or the grasp keeps dropping the object.
    #[error(transparent)]
    Toss(#[from] crate::toss::TossError),
    /// A simulator configuration parameter is invalid (names the parameter).
    #[error("{0}")]
    Config(String),
    /// A shape has no mass properties (degenerate or non-positive).
    #[error("{0}")]
    Geometry(String),
    /// Too few verified grasps for an object.
    #[error("{0}")]
    Grasp(String),
}
