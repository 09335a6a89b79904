//! The experiment layer's error type.

use std::path::{Path, PathBuf};

/// Errors of an experiment. [`ExperimentError::Input`] is the user's to
/// fix (a config, a data file, a checkpoint, a command-line value): its
/// message names the file and the field; the runner exits with status 2
/// on it and 1 on anything else.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// Bad input, one line naming the file (and line or field); control
    /// characters the user's text brought in (a path or key with a
    /// newline) are shown escaped.
    #[error("{}", printable(.0))]
    Input(String),
    /// An evaluation failed.
    #[error(transparent)]
    Eval(#[from] ipp_eval::EvalError),
    /// An episode or planner failed.
    #[error(transparent)]
    Plan(#[from] ipp_planners::PlanError),
    /// The RL environment failed.
    #[error(transparent)]
    Env(#[from] ipp_rl::EnvError),
    /// Training failed.
    #[error(transparent)]
    Dqn(#[from] ipp_dqn::DqnError),
    /// A dataset could not be built, read or written.
    #[error(transparent)]
    Fields(#[from] ipp_fields::FieldsError),
    /// Kriging failed.
    #[error(transparent)]
    Geostat(#[from] ipp_geostat::GeostatError),
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] ipp_atomic::AtomicError),
    /// A file could not be read or a folder made.
    #[error("{}: {source}", printable(&path.display().to_string()))]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// `s` with control characters escaped (`\n` as `\\n`), so that a message
/// stays one line whatever the user's paths and keys hold.
///
/// ```
/// assert_eq!(ipp_experiment::printable("a\nb\tc"), "a\\nb\\tc");
/// ```
pub fn printable(s: &str) -> String {
    if !s.chars().any(char::is_control) {
        return s.to_string();
    }
    s.chars()
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect()
}

impl ExperimentError {
    /// True for [`ExperimentError::Input`].
    pub fn is_input(&self) -> bool {
        matches!(self, ExperimentError::Input(_))
    }

    /// An [`ExperimentError::Input`] naming `path`: `"<path>: <msg>"`.
    pub fn input(path: &Path, msg: impl std::fmt::Display) -> Self {
        ExperimentError::Input(format!("{}: {msg}", path.display()))
    }

    /// An [`ExperimentError::Io`].
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        ExperimentError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Any error as [`ExperimentError::Input`] (its message unchanged): for
/// library errors that come from what the user handed in.
pub(crate) fn as_input(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Input(e.to_string())
}

/// Result of this crate.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;
