//! Training (paper Sec. III-D), one file per concern: [`config`] (every hyperparameter, the
//! optimizer's nested), [`loss`] (Eq. 4), [`fit`] (the epoch loop, resumable, and TossNet's
//! [`train`]), [`checkpoint`] (weights, Adam's state, JSON), [`run_dir`] (the files of a run),
//! [`request`] (any model trained by name, as `tossnet train` asks).

pub mod checkpoint;
pub mod config;
pub mod fit;
pub mod loss;
pub mod request;
pub mod run_dir;

pub use config::{OptimizerConfig, TrainConfig};
pub use fit::{fit, time_steps, train, EpochLog, TrainState, TrajectoryNet};
pub use loss::LossKind;
pub use request::{ModelKind, Overrides, TrainRequest, Trained};
pub use run_dir::RunDir;
