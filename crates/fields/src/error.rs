//! The crate's error type: every variant names the file (and line) at fault.

use std::path::PathBuf;

/// Errors of `ipp-fields`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FieldsError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A line of an input file is malformed.
    #[error("{path}:{line}: {msg}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong, and what was expected.
        msg: String,
    },
    /// A file is well-formed line by line but inconsistent as a whole (wrong
    /// number of rows, shapes that disagree, ...).
    #[error("{path}: {msg}")]
    Invalid {
        /// The file (or dataset folder).
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A setting out of range (no file involved).
    #[error("{0}")]
    Setting(String),
    /// Kriging failed on one instance.
    #[error("instance {instance} ({attribute}): {source}")]
    Kriging {
        /// Instance index.
        instance: usize,
        /// `temperature` or `humidity`.
        attribute: &'static str,
        /// The cause.
        source: ipp_geostat::GeostatError,
    },
}

impl FieldsError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        FieldsError::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn parse(path: impl Into<PathBuf>, line: usize, msg: impl Into<String>) -> Self {
        FieldsError::Parse {
            path: path.into(),
            line,
            msg: msg.into(),
        }
    }

    pub(crate) fn invalid(path: impl Into<PathBuf>, msg: impl Into<String>) -> Self {
        FieldsError::Invalid {
            path: path.into(),
            msg: msg.into(),
        }
    }
}
