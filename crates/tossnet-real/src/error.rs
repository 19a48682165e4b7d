//! The crate's one error type: every variant names the file (and, for a cell of a log, the
//! line and column) it is about.

use std::path::PathBuf;

/// Errors of reading, importing and exporting recordings.
#[derive(Debug, thiserror::Error)]
pub enum RealError {
    /// A cell or header line of a vendor log that cannot be read.
    #[error("{file}:{line}: column {column}: {msg}")]
    Cell {
        /// The log.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// 1-based column number and its header name, e.g. `3 (actual_TCP_pose_1)`.
        column: String,
        /// What is wrong.
        msg: String,
    },
    /// A line of a vendor log that cannot be read as a whole.
    #[error("{file}:{line}: {msg}")]
    Line {
        /// The log.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A file that is wrong as a whole (missing header, no rows, an unknown name).
    #[error("{file}: {msg}")]
    File {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// I/O on a path.
    #[error("{path}: {cause}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        /// (Not the error's `source()`: it is in the message already, and a chain would
        /// print it twice.)
        cause: std::io::Error,
    },
    /// Writing the dataset.
    #[error(transparent)]
    Data(#[from] tossnet_data::DataError),
    /// The simulator's objects or configuration.
    #[error(transparent)]
    Sim(#[from] tossnet_sim::SimError),
    /// A live peer (robot controller, F/T box) that failed, went silent or hung up.
    #[error("{0}")]
    Peer(String),
    /// An invalid request.
    #[error("{0}")]
    Invalid(String),
}

impl RealError {
    /// A [`RealError::File`] for `file`.
    pub fn file(file: &std::path::Path, msg: impl Into<String>) -> Self {
        Self::File {
            file: file.to_path_buf(),
            msg: msg.into(),
        }
    }
}

/// An I/O error mapper for `path`.
pub fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> RealError + '_ {
    move |source| RealError::Io {
        path: path.to_path_buf(),
        cause: source,
    }
}
