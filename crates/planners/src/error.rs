//! The error type of episodes, planners and priors: its own module so that
//! `episode` and `prior` both depend on it, not on each other.

/// Errors of an episode or a planner.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// The field's length is not `nx * ny`, or a value is not finite.
    #[error("ground truth: {0}")]
    Truth(String),
    /// A cell outside the grid or already visited.
    #[error("cell ({x}, {y}): {why}")]
    Cell {
        /// x.
        x: usize,
        /// y.
        y: usize,
        /// Why it cannot be sampled.
        why: &'static str,
    },
    /// An episode's setting refused by
    /// [`EpisodeConfig::check`](crate::EpisodeConfig::check); the message
    /// names the key.
    #[error("{0}")]
    Setting(String),
    /// A planner or episode cannot go on as configured.
    #[error("episode: {0}")]
    Config(String),
    /// Kriging failed.
    #[error("kriging after {samples} samples: {source}")]
    Kriging {
        /// Samples so far.
        samples: usize,
        /// The cause.
        source: ipp_geostat::GeostatError,
    },
    /// No unvisited cell is left to choose.
    #[error("no unvisited cell left")]
    Exhausted,
}
