//! `ipp-rl`: the environment interface between learners and tasks.
//!
//! This crate's one job is the contract a learner (the DQN trainer) and an
//! environment (the IPP planner-selection task, or a toy) share, and
//! nothing else: it depends on no other ipp crate, so a learner written
//! against [`Env`] knows nothing of kriging.
//!
//! * [`Env`]: `reset(seed)` starts an episode and returns the first
//!   observation; `step(action)` returns the next observation, the reward
//!   and whether the episode `terminated` (reached its end) or was
//!   `truncated` (cut short, e.g. by a time limit).
//! * [`Observation`]: a flat `f32` tensor plus a few scalar features, the
//!   shape a convolutional Q-network reads.
//! * [`Policy`]: anything that maps an observation to an action (a trained
//!   network acting greedily), so that evaluators can run a learner's
//!   result without knowing the learner.
//! * [`toy::Corridor`]: a tiny task with a known optimal policy, for tests.

pub mod toy;

/// An observation: `channels x height x width` values, row-major per
/// channel, plus scalar features.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observation {
    /// Number of planes.
    pub channels: usize,
    /// Plane height.
    pub height: usize,
    /// Plane width.
    pub width: usize,
    /// `channels * height * width` values.
    pub planes: Vec<f32>,
    /// Scalar features (e.g. the episode's progress).
    pub scalars: Vec<f32>,
}

impl Observation {
    /// Plane `c` as a slice.
    pub fn plane(&self, c: usize) -> &[f32] {
        let n = self.height * self.width;
        &self.planes[c * n..(c + 1) * n]
    }
}

/// The outcome of one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The observation after the action.
    pub observation: Observation,
    /// The reward for the action.
    pub reward: f64,
    /// The episode reached its end.
    pub terminated: bool,
    /// The episode was cut short.
    pub truncated: bool,
}

/// Errors an environment can report.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// An action index outside `0..n_actions()`.
    #[error("action {action} out of range (the environment has {n} actions)")]
    BadAction {
        /// The action.
        action: usize,
        /// Number of actions.
        n: usize,
    },
    /// `step` after the episode ended, or before `reset`.
    #[error("step called with no episode running; call reset first")]
    NotRunning,
    /// The environment failed (its message says why).
    #[error("{0}")]
    Failed(String),
}

/// A discrete-action environment.
pub trait Env {
    /// Number of discrete actions.
    fn n_actions(&self) -> usize;

    /// Starts an episode; all of its randomness derives from `seed`.
    fn reset(&mut self, seed: u64) -> Result<Observation, EnvError>;

    /// Applies `action`.
    fn step(&mut self, action: usize) -> Result<Step, EnvError>;
}

/// A decision rule: an action for an observation.
pub trait Policy: Send + Sync {
    /// Number of actions it chooses among.
    fn n_actions(&self) -> usize;

    /// The action for `observation`.
    fn action(&self, observation: &Observation) -> Result<usize, EnvError>;
}
