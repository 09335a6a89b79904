//! `ipp train` configs (`configs/rl/*.toml`) and their checked form.

use std::path::{Path, PathBuf};

use ipp_dqn::{Backend, CheckedDqnConfig, DqnConfig, NetWidths, QNetConfig};
use ipp_env::{CheckedReward, RewardConfig};
use ipp_planners::{Cell, EpisodeConfig};
use serde::Deserialize;

use crate::error::{ExperimentError, Result};

/// A training run: the dataset, the actions, the episode, validation and
/// checkpoint cadence, and the library settings (reward, network, DQN),
/// each with the defaults its own crate writes.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Dataset folder; training uses the train fields of `split`.
    pub dataset: PathBuf,
    /// `"random"` or `"blocked"` (default: the dataset's default split).
    pub split: Option<ipp_fields::split::SplitKind>,
    /// The actions, as LS radii (RL-21: `[2, 1]`).
    pub actions: Vec<f64>,
    /// Samples per episode, seeds included (default: [`EpisodeConfig`]'s).
    #[serde(default = "crate::default_budget")]
    pub budget: usize,
    /// Seed cells (default: [`EpisodeConfig`]'s).
    #[serde(
        default = "crate::default_seeds",
        deserialize_with = "ipp_planners::deserialize_cells"
    )]
    pub seeds: Vec<Cell>,
    /// Train fields held out for validation (drawn with the DQN seed;
    /// default 12, a tenth of the shipped train split).
    #[serde(default = "default_validation")]
    pub validation_fields: usize,
    /// Greedy episodes per validation field, each with its own noise seed
    /// (default 3; the validation's mean is over fields and runs).
    #[serde(default = "default_validation_runs")]
    pub validation_runs: usize,
    /// Environment steps between validations (default 5000).
    #[serde(default = "default_every")]
    pub validate_every: u64,
    /// Environment steps between checkpoints (default 5000).
    #[serde(default = "default_every")]
    pub checkpoint_every: u64,
    /// Save the replay buffer in checkpoints, for a bit-identical resume
    /// (default true; about 12 KB per stored observation).
    #[serde(default = "default_true")]
    pub save_replay: bool,
    /// The reward (`[reward]`, [`RewardConfig`]'s defaults: the paper's
    /// hallucination reward; `kind = "improvement"` or `"final"` with a
    /// travel price `lambda`, see `ipp_env`).
    #[serde(default)]
    pub reward: RewardConfig,
    /// The distance travelled so far as a second observation scalar (see
    /// `ipp_env::IppEnvConfig::extra_scalars`; default false, the paper's
    /// one scalar). Recorded in the model card.
    #[serde(default)]
    pub extra_scalars: bool,
    /// Train with a prior (`{ components = P }`): every episode krigs with
    /// the training fields' mean map and first P principal components as
    /// drift (the validation fields are not among those it learns from).
    /// Recorded in the model card. Default: ordinary kriging.
    pub prior: Option<crate::eval::PriorConfig>,
    /// Train with a belief (`{ kind = "ordinary" | "drift" | "learned" }`,
    /// as in eval configs; not with `prior`): every episode, and the
    /// observation, map with it, learned from the training fields (the
    /// validation fields are not among them). Recorded in the model card.
    pub belief: Option<ipp_planners::BeliefConfig>,
    /// The network's widths (`[network]`, the paper's by default).
    #[serde(default)]
    pub network: NetWidths,
    /// DQN settings (`[dqn]`, stable-baselines3's defaults).
    #[serde(default)]
    pub dqn: DqnConfig,
    /// The burn backend that trains: `flex` (default), `ndarray` or
    /// `libtorch` (the last two only in builds with their cargo features).
    /// A resume continues bit-identically on the run's own backend.
    #[serde(default)]
    pub backend: Backend,
}

fn default_validation() -> usize {
    12
}
fn default_validation_runs() -> usize {
    3
}
fn default_every() -> u64 {
    5000
}
fn default_true() -> bool {
    true
}

/// A checked [`TrainConfig`]: every setting in range, the backend compiled
/// in, the network and DQN settings in the forms their constructors take.
#[derive(Clone, Debug)]
pub struct TrainPlan {
    /// The config as read.
    pub config: TrainConfig,
    /// The file it was read from.
    pub path: PathBuf,
    /// The network.
    pub net: QNetConfig,
    /// The DQN settings, checked.
    pub dqn: CheckedDqnConfig,
    /// The reward, checked.
    pub reward: CheckedReward,
    /// The backend's device.
    pub device: ipp_dqn::Device,
}

impl TrainConfig {
    /// Checks the config read from `path` (named in every error).
    pub fn check(self, path: &Path) -> Result<TrainPlan> {
        let bad = |msg: String| ExperimentError::input(path, msg);
        ipp_planners::check_actions(&self.actions).map_err(|e| bad(e.to_string()))?;
        let device = self
            .backend
            .device()
            .map_err(|e| bad(e.to_string().trim_start_matches("dqn settings: ").into()))?;
        if self.validation_fields == 0 {
            return Err(bad("validation_fields: expected at least 1".into()));
        }
        if self.validation_runs == 0 {
            return Err(bad("validation_runs: expected at least 1".into()));
        }
        if self.validate_every == 0 || self.checkpoint_every == 0 {
            return Err(bad(
                "validate_every / checkpoint_every: expected at least 1".into(),
            ));
        }
        self.network
            .check(32, 32)
            .map_err(|e| bad(format!("network.{}", trim(&e))))?;
        let reward = self.reward.check().map_err(|e| bad(e.to_string()))?;
        let dqn = self
            .dqn
            .clone()
            .check()
            .map_err(|e| bad(format!("[dqn] {}", trim(&e))))?;
        let net = QNetConfig::with_widths(
            3,
            32,
            32,
            ipp_env::scalar_count(self.extra_scalars),
            self.actions.len(),
            &self.network,
        );
        // What the network costs in memory, and the actions a card and a
        // checkpoint can hold, before anything is built.
        net.check_shape().map_err(|e| bad(trim(&e).to_string()))?;
        Ok(TrainPlan {
            config: self,
            path: path.to_path_buf(),
            net,
            dqn,
            reward,
            device,
        })
    }

    /// The episode settings.
    pub fn episode(&self) -> EpisodeConfig {
        EpisodeConfig {
            budget: self.budget,
            seeds: self.seeds.clone(),
            ..EpisodeConfig::default()
        }
    }
}

fn trim(e: &ipp_dqn::DqnError) -> String {
    e.to_string()
        .trim_start_matches("dqn settings: ")
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_libraries_own() {
        let c: TrainConfig = toml::from_str("dataset = \"d\"\nactions = [2, 1]\n").unwrap();
        assert_eq!(c.episode(), EpisodeConfig::default());
        assert_eq!(c.reward, RewardConfig::default());
        assert_eq!(c.network, NetWidths::default());
        assert_eq!(c.dqn, DqnConfig::default());
        assert_eq!(c.backend, Backend::Flex);
        let c: TrainConfig =
            toml::from_str("dataset = \"d\"\nactions = [2, 1]\n[reward]\nscale = 1000.0\n")
                .unwrap();
        assert_eq!(c.reward.scale, 1000.0);
        assert_eq!(c.reward.c, RewardConfig::default().c);
        let e = toml::from_str::<TrainConfig>("dataset = \"d\"\nactions = [2]\n[reward]\nC = 1\n")
            .unwrap_err();
        assert!(e.to_string().contains("unknown field `C`"), "{e}");
    }

    #[test]
    fn check_refuses_out_of_range_settings_naming_them() {
        let p = Path::new("cfg.toml");
        for (extra, want) in [
            ("validation_fields = 0\n", "validation_fields"),
            ("validation_runs = 0\n", "validation_runs"),
            ("[network]\nconv = [1, 1, 1, 1, 1, 1]\n", "network.conv"),
            ("[dqn]\ntotal_timesteps = 0\n", "[dqn] total_timesteps"),
            ("[reward]\nbeta = -1.0\n", "reward"),
        ] {
            let c: TrainConfig =
                toml::from_str(&format!("dataset = \"d\"\nactions = [2, 1]\n{extra}")).unwrap();
            let e = c.check(p).unwrap_err().to_string();
            assert!(
                e.starts_with("cfg.toml: ") && e.contains(want),
                "{extra}: {e}"
            );
        }
    }
}
