//! The error type of this crate.

use ipp_rl::EnvError;

/// Errors of training.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DqnError {
    /// The environment failed.
    #[error("environment: {0}")]
    Env(#[from] EnvError),
    /// Observations disagree with the network's input shape.
    #[error("observation {got:?} does not match the network's input {want:?}")]
    Shape {
        /// What arrived.
        got: [usize; 4],
        /// What the network takes.
        want: [usize; 4],
    },
    /// A tensor could not be read back.
    #[error("tensor read-back: {0}")]
    Data(String),
    /// Settings out of range.
    #[error("dqn settings: {0}")]
    Config(String),
    /// A checkpoint or weights file could not be written or read.
    #[error("{path}: {msg}")]
    File {
        /// The file or folder.
        path: std::path::PathBuf,
        /// What went wrong.
        msg: String,
    },
}
