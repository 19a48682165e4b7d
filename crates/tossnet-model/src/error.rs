//! The crate's one error type.

/// Errors of training, inference and evaluation; each displays as one line naming the file or
/// the field. The streaming paths keep their own small errors — the real-time predictor's
/// [`PredictError`](crate::predict::realtime::PredictError) is `Copy`, so that a rejected
/// sample allocates nothing, and [`IdentifyError`](crate::identify::IdentifyError) — which
/// convert into this one with `?`.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A dataset problem.
    #[error(transparent)]
    Data(#[from] tossnet_data::DataError),
    /// The streaming predictor refused a sample or the release.
    #[error(transparent)]
    Predict(#[from] crate::predict::realtime::PredictError),
    /// The payload identification refused a sample or found nothing observable.
    #[error(transparent)]
    Identify(#[from] crate::identify::IdentifyError),
    /// A file could not be read or written.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        /// (Not the error's `source()`: it is in the message already, and a chain would
        /// print it twice.)
        cause: std::io::Error,
    },
    /// A file's content is malformed (JSON, a checkpoint, a record).
    #[error("{}: {msg}", path.display())]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A run directory, configuration or model that cannot serve the request.
    #[error("{0}")]
    Run(String),
    /// Input data the model cannot use (wrong shape, a stream too short, a NaN).
    #[error("{0}")]
    Input(String),
}

impl ModelError {
    /// A malformed file.
    pub fn file(path: &std::path::Path, msg: impl std::fmt::Display) -> Self {
        Self::File {
            path: path.to_path_buf(),
            msg: msg.to_string(),
        }
    }
    /// An I/O failure on `path`.
    pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self::Io {
            path: path.to_path_buf(),
            cause: source,
        }
    }
}
