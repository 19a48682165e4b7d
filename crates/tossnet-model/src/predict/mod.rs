//! Prediction: [`batched`] (a trained run over a dataset), [`realtime`] (the streaming,
//! allocation-free predictor of Algorithm 1), [`run`] (any run directory, whatever its
//! model), [`record`] (a recorded toss as JSON).

pub mod batched;
pub mod realtime;
pub mod record;
pub mod run;
