//! The crate's one error type.

use std::path::{Path, PathBuf};

/// Everything that can go wrong in `deformnet`. File errors always name the file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The operating system refused a read or write.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its content is malformed (truncated, corrupt, wrong counts).
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong with its content.
        message: String,
    },
    /// A geometry violates its invariants (non-finite coordinate, index out of range, empty).
    #[error("invalid geometry: {0}")]
    Geometry(String),
    /// Tensors or arrays passed to an op have the wrong shapes, lengths or values.
    #[error("{op}: {message}")]
    Shape {
        /// The op that refused its inputs.
        op: &'static str,
        /// What it expected and what it got.
        message: String,
    },
    /// A caller-supplied parameter is out of its domain.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A backend could not be initialised (for example no wgpu adapter).
    #[error("backend {backend}: {message}")]
    Backend {
        /// The backend's name.
        backend: String,
        /// Why it could not start.
        message: String,
    },
    /// A training run stopped because its loss stayed non-finite; its last good checkpoint is kept.
    #[error(
        "training diverged: {bad_steps} steps in a row with a non-finite loss (up to step {step}); the last good \
         checkpoint is kept in {checkpoints} (try a lower learning rate)"
    )]
    Diverged {
        /// The step the run stopped at.
        step: u64,
        /// Consecutive steps with a non-finite loss.
        bad_steps: usize,
        /// The folder that keeps the last good checkpoint.
        checkpoints: PathBuf,
    },
    /// A fresh run was asked for in a folder that already holds one (or a bundle in a non-empty folder).
    #[error("{dir} already holds {what}; resume it or choose another folder")]
    AlreadyExists {
        /// The folder.
        dir: PathBuf,
        /// What it holds, with its article ("a training run").
        what: &'static str,
    },
    /// A run folder, checkpoint or bundle cannot be used: none there, torn, or made with another config.
    #[error("{path}: {problem}")]
    Checkpoint {
        /// The run folder, checkpoint folder or file.
        path: PathBuf,
        /// Why it cannot be used.
        problem: CheckpointProblem,
    },
    /// A value could not be turned into JSON (a bug or a non-finite float where JSON has none).
    #[error("cannot serialize {what}: {source}")]
    Serialization {
        /// What was being serialized.
        what: &'static str,
        /// What serde_json said.
        #[source]
        source: serde_json::Error,
    },
    /// A job over many items finished, but some of them failed (each was reported as it failed).
    #[error("{failed} of {total} {what} failed; first: {first}")]
    ItemsFailed {
        /// What the items are ("images").
        what: &'static str,
        /// How many failed.
        failed: usize,
        /// How many there were.
        total: usize,
        /// The first failure's message.
        first: String,
    },
    /// No model bundle at any place looked at; the message lists them and how to fix it.
    #[error("{0}")]
    ModelNotFound(Box<crate::reconstruct::ModelNotFound>),
}

/// Why a run folder, checkpoint or bundle cannot be used ([`Error::Checkpoint`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CheckpointProblem {
    /// The folder holds no checkpoint (or none that loads).
    #[error("no checkpoint to resume from or load")]
    Missing,
    /// Its recorded config differs from the one asked for; the fields that differ.
    #[error("made with another configuration (recorded vs requested): {0}")]
    Foreign(String),
    /// A file of it is torn or unreadable.
    #[error("damaged: {0}")]
    Damaged(String),
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().to_path_buf(), source }
    }

    /// Malformed content in `path`.
    pub fn format(path: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Format { path: path.as_ref().to_path_buf(), message: message.into() }
    }

    /// A shape or length mismatch in the op named `op`.
    pub fn shape(op: &'static str, message: impl Into<String>) -> Self {
        Error::Shape { op, message: message.into() }
    }

    /// A serialization failure of `what` ("the run configuration").
    pub fn serialization(what: &'static str, source: serde_json::Error) -> Self {
        Error::Serialization { what, source }
    }

    /// Attach a file to an error that came from validating that file's content.
    pub fn in_file(self, path: impl AsRef<Path>) -> Self {
        match self {
            Error::Geometry(m) | Error::InvalidArgument(m) => Error::format(path, m),
            Error::Shape { op, message } => Error::format(path, format!("{op}: {message}")),
            other => other,
        }
    }
}
