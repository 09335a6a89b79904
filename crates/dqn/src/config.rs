//! DQN settings.

use serde::{Deserialize, Serialize};

use crate::error::DqnError;

/// DQN settings; the defaults are stable-baselines3's (2.3 and later).
///
/// Deserialises from a TOML/JSON table in which every field is optional
/// (missing ones take these defaults) and unknown ones are errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// Environment steps of the run (SB3's `learn(total_timesteps)`): the
    /// horizon of the epsilon schedule and where [`Dqn::learn`] stops
    /// (after the episode that reaches it).
    pub total_timesteps: u64,
    /// Adam's learning rate (SB3: 1e-4).
    pub learning_rate: f64,
    /// Replay capacity in transitions (SB3: 1e6; storage grows as needed).
    pub buffer_size: usize,
    /// Steps of pure exploration before learning (SB3 >= 2.3: 100; before
    /// 2.3, the paper's time: 50 000).
    pub learning_starts: u64,
    /// Minibatch size (SB3: 32).
    pub batch_size: usize,
    /// Discount (SB3: 0.99).
    pub gamma: f64,
    /// Environment steps between gradient updates (SB3: 4).
    pub train_freq: u64,
    /// Gradient steps per update (SB3: 1).
    pub gradient_steps: usize,
    /// Steps between hard target-network updates (SB3: 10 000).
    pub target_update_interval: u64,
    /// Fraction of the run over which epsilon decays linearly (SB3: 0.1).
    pub exploration_fraction: f64,
    /// Epsilon at the start (SB3: 1.0).
    pub exploration_initial_eps: f64,
    /// Epsilon after the decay (SB3: 0.05).
    pub exploration_final_eps: f64,
    /// Gradient-norm clipping (SB3: 10).
    pub max_grad_norm: f64,
    /// Double DQN targets (not in SB3's DQN; off by default).
    pub double_dqn: bool,
    /// Seed of burn's RNG and of every random choice.
    pub seed: u64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            total_timesteps: 100_000,
            learning_rate: 1e-4,
            buffer_size: 1_000_000,
            learning_starts: 100,
            batch_size: 32,
            gamma: 0.99,
            train_freq: 4,
            gradient_steps: 1,
            target_update_interval: 10_000,
            exploration_fraction: 0.1,
            exploration_initial_eps: 1.0,
            exploration_final_eps: 0.05,
            max_grad_norm: 10.0,
            double_dqn: false,
            seed: 0,
        }
    }
}

impl DqnConfig {
    /// Checks the settings; the message names the offending field.
    pub fn validate(&self) -> Result<(), DqnError> {
        if self.total_timesteps == 0 {
            return Err(DqnError::Config(
                "total_timesteps: expected at least 1".into(),
            ));
        }
        let bad =
            |field: &str, want: &str| Err(DqnError::Config(format!("{field}: expected {want}")));
        if !(self.learning_rate.is_finite()
            && self.learning_rate > 0.0
            && self.learning_rate <= 1.0)
        {
            return bad("learning_rate", "a number in (0, 1]");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "at least 1");
        }
        if self.buffer_size < self.batch_size {
            return bad("buffer_size", "at least batch_size");
        }
        if self.gradient_steps == 0 {
            return bad("gradient_steps", "at least 1");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", "a number in [0, 1]");
        }
        if self.train_freq == 0 || self.target_update_interval == 0 {
            return bad("train_freq / target_update_interval", "at least 1");
        }
        if !(self.exploration_fraction > 0.0 && self.exploration_fraction <= 1.0) {
            return bad("exploration_fraction", "a number in (0, 1]");
        }
        for (f, v) in [
            ("exploration_initial_eps", self.exploration_initial_eps),
            ("exploration_final_eps", self.exploration_final_eps),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(f, "a number in [0, 1]");
            }
        }
        if !(self.max_grad_norm.is_finite() && self.max_grad_norm > 0.0) {
            return bad("max_grad_norm", "a positive number");
        }
        Ok(())
    }
}

/// A [`DqnConfig`] whose settings are in range ([`DqnConfig::check`]):
/// what [`crate::Dqn::new`] takes, so the agent needs no guards of its own.
///
/// ```
/// use ipp_dqn::DqnConfig;
/// let ok = DqnConfig::default().check().unwrap();
/// assert_eq!(ok.batch_size, 32);
/// let bad = DqnConfig { gamma: 2.0, ..DqnConfig::default() };
/// assert!(bad.check().unwrap_err().to_string().contains("gamma"));
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedDqnConfig(DqnConfig);

impl DqnConfig {
    /// The settings, checked ([`DqnConfig::validate`]).
    pub fn check(self) -> Result<CheckedDqnConfig, DqnError> {
        self.validate()?;
        Ok(CheckedDqnConfig(self))
    }
}

impl std::ops::Deref for CheckedDqnConfig {
    type Target = DqnConfig;
    fn deref(&self) -> &DqnConfig {
        &self.0
    }
}

impl CheckedDqnConfig {
    /// The settings.
    pub fn into_inner(self) -> DqnConfig {
        self.0
    }
}
