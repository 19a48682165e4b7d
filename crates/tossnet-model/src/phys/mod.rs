//! phys-TossNet: a physics-structured decoder (issue 17 §3).
//!
//! TossNet's encoders and fusion read the three proprioceptive streams; instead of an LSTM
//! emitting 60 waypoints, a head emits the object's release state and inertia and the
//! trajectory follows from the exact flight ([`flight`]), inside the training graph ([`op`]).

pub mod data;
pub mod dual;
pub mod flight;
pub mod model;
pub mod op;
pub mod recall;
pub mod train;
