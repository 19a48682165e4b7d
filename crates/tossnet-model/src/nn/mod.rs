//! The networks' building blocks: [`model`] (TossNet, its variants' configuration), [`lstm`]
//! (the packed LSTM), [`lstm_fused`] (the fused CPU operations, one cell kernel shared by the
//! sequence and decoder ops), [`fastmath`] (the kernels' activations).

pub mod fastmath;
pub mod lstm;
pub mod lstm_fused;
pub mod model;
