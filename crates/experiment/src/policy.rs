//! Trained policies: the model card that joins training to evaluation, and
//! a policy loaded as a planner.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ipp_dqn::QNetConfig;
use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result, as_input};

/// `model.json` beside a weights file: what `ipp eval` needs to run it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelCard {
    /// The network's shape.
    pub net: QNetConfig,
    /// LS radii, in the network's action order.
    pub actions: Vec<f64>,
    /// Episode budget of the observation's t' = t / budget.
    pub budget: usize,
    /// Environment steps trained.
    pub timesteps: u64,
    /// Gradient steps taken.
    pub gradient_steps: u64,
}

impl ModelCard {
    /// The card of a weights file: the same path with extension `.json`.
    pub fn path_of(weights: &Path) -> PathBuf {
        weights.with_extension("json")
    }

    /// Reads `path` (JSON), naming the file in errors.
    pub fn read(path: &Path) -> Result<ModelCard> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            ExperimentError::input(
                path,
                format!(
                    "cannot read the model card ({e}); `ipp train` writes it beside model.bpk (see scripts/reproduce.sh)"
                ),
            )
        })?;
        serde_json::from_str(&text).map_err(|e| ExperimentError::input(path, e))
    }

    /// Writes the card to `path` (pretty JSON, atomically).
    pub fn write(&self, path: &Path) -> Result<()> {
        let bytes = serde_json::to_vec_pretty(self)
            .map_err(|e| ExperimentError::io(path, std::io::Error::other(e)))?;
        ipp_atomic::write(path, &bytes)?;
        Ok(())
    }
}

/// A trained policy as a planner: the weights at `weights` with their
/// card, greedy (or `epsilon`-greedy) among the card's LS actions, for
/// episodes of `budget` samples.
#[derive(Clone)]
pub struct TrainedPolicy {
    /// The model card.
    pub card: ModelCard,
    /// The planner (clone it per episode).
    pub selector: ipp_env::Selector,
}

impl TrainedPolicy {
    /// Loads `weights` and its card; errors (a missing card, a budget that
    /// differs from the card's, weights of another network) are input
    /// errors naming the file.
    pub fn load(weights: &Path, budget: usize, epsilon: f64) -> Result<Self> {
        let card_path = ModelCard::path_of(weights);
        let card = ModelCard::read(&card_path)?;
        let n = &card.net;
        if (n.channels, n.scalars, n.actions) != (3, 1, card.actions.len()) {
            return Err(ExperimentError::input(
                &card_path,
                format!(
                    "net: {} channels, {} scalars and {} actions; a policy of the IPP environment has 3, 1 and one per entry of `actions` ({})",
                    n.channels,
                    n.scalars,
                    n.actions,
                    card.actions.len()
                ),
            ));
        }
        n.check_shape()
            .map_err(|e| ExperimentError::input(&card_path, format!("net: {e}")))?;
        if card.budget != budget {
            return Err(ExperimentError::Input(format!(
                "the policy was trained with budget {}, the evaluation uses {budget}",
                card.budget
            )));
        }
        let device = ipp_dqn::Backend::Flex.device().map_err(as_input)?;
        let policy =
            ipp_dqn::GreedyPolicy::load(card.net.clone(), weights, device).map_err(as_input)?;
        let selector = ipp_env::Selector::new(&card.actions, budget, Arc::new(policy), epsilon)
            .map_err(as_input)?;
        Ok(TrainedPolicy { card, selector })
    }
}

/// One planner per episode, cloned from a prototype.
pub(crate) struct Prototype<P>(pub P);

impl<P: ipp_planners::Planner + Clone + Sync + 'static> ipp_eval::PlannerFactory for Prototype<P> {
    fn planner(&self) -> Box<dyn ipp_planners::Planner> {
        Box::new(self.0.clone())
    }
}

/// The choice labels of LS actions: `LS-2`, `LS-1`, ...
pub fn ls_labels(radii: &[f64]) -> Vec<String> {
    radii.iter().map(|r| format!("LS-{r}")).collect()
}
