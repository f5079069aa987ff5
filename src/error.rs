//! The crate's one error type.

use std::path::{Path, PathBuf};

/// Everything that can go wrong in `deformnet`. File errors always name the file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The operating system refused a read or write.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file was read but its content is malformed (truncated, corrupt, wrong counts).
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    /// A geometry violates its invariants (non-finite coordinate, index out of range, empty).
    #[error("invalid geometry: {0}")]
    Geometry(String),
    /// Tensors or arrays passed to an op have the wrong shapes, lengths or values.
    #[error("{op}: {message}")]
    Shape { op: &'static str, message: String },
    /// A caller-supplied parameter is out of its domain.
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// A backend could not be initialised (for example no wgpu adapter).
    #[error("backend {backend}: {message}")]
    Backend { backend: String, message: String },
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

    /// Attach a file to an error that came from validating that file's content.
    pub fn in_file(self, path: impl AsRef<Path>) -> Self {
        match self {
            Error::Geometry(m) | Error::InvalidArgument(m) => Error::format(path, m),
            Error::Shape { op, message } => Error::format(path, format!("{op}: {message}")),
            other => other,
        }
    }
}
