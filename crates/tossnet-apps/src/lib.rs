//! tossnet-apps: what the predictor is for (paper Sec. IV-D), in simulation and scored by
//! physics, never by the predictor's own opinion.
//!
//! - [`juggle`]: blind juggling (Fig. 15). The tossing arm throws; at release the predictor
//!   gives the whole flight; a catching hand ([`tossnet_sim::catch`]) plans a direct catch at
//!   the predicted pose at the intercept time within its limits, and rapier simulates the catch
//!   of the real flying object.
//! - [`pitch`]: precise pitching into a 7 cm cup (Fig. 16). A search over the release (speed
//!   and heading) scores *mocked* throws (the in-hand phase simulated, not released) by the
//!   predictor; the chosen throw is executed with the opening gripper, flies exactly, and lands
//!   in rapier against the cup ([`tossnet_sim::cup`]). The closed loop re-predicts during the
//!   executed throw and picks the release instant.
//!
//! Data flows one way: the simulator makes tosses, [`scene::Scene`] turns each into the
//! dataset's arrays in memory, a [`predictor::Predictor`] (a trained run or a physics
//! baseline) predicts, and the applications act on the prediction.

#![warn(missing_docs)]

pub mod juggle;
pub mod pitch;
pub mod predictor;
pub mod scene;
pub mod uncertainty;

/// Errors of the applications.
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// A model or run failed.
    #[error(transparent)]
    Model(#[from] tossnet_model::ModelError),
    /// Dataset arrays could not be made.
    #[error(transparent)]
    Data(#[from] tossnet_data::DataError),
    /// The simulator refused.
    #[error(transparent)]
    Sim(#[from] tossnet_sim::SimError),
    /// A configuration value is out of range.
    #[error("{0}")]
    Config(String),
    /// No toss could be made for a trial.
    #[error("trial {trial}: {reason}")]
    NoToss {
        /// The trial.
        trial: usize,
        /// The last reason.
        reason: String,
    },
}
