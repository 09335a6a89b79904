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
    /// The reward trained on, when not the paper's hallucination reward
    /// (`"improvement"` or `"final"`; absent: hallucination).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward: Option<String>,
    /// That reward's travel price `lambda` (with `reward`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// Whether the observation has the extra scalar (the distance so far);
    /// absent: false, the paper's one scalar.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub extra_scalars: bool,
    /// The prior's principal components the policy was trained with (its
    /// episodes kriged with a drift; absent: ordinary kriging).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_components: Option<usize>,
    /// The belief the policy was trained with, when the train config gave
    /// `belief` (absent: ordinary kriging, or `prior_components`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub belief: Option<ipp_planners::BeliefConfig>,
    /// What the policy was trained on (the dataset, its checksum, the
    /// split and attribute); absent in cards written before ipp recorded
    /// it (they stay readable, their checksums unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trained_on: Option<TrainedOn>,
    /// SHA-256 (hex) of the weights file the card describes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_sha256: Option<String>,
    /// SHA-256 (hex) of the card itself without this field (compact JSON
    /// in field order): an edited card (swapped actions) is detected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub card_sha256: Option<String>,
}

/// A model card's provenance: the training data, as results folders record
/// their prior (`prior.json`). The reward and the prior are the card's own
/// fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainedOn {
    /// The dataset folder, as the train config gave it.
    pub dataset: String,
    /// SHA-256 (hex) of its `meta.json`, which holds the checksum of every
    /// array: it pins the data.
    pub meta_sha256: String,
    /// The split whose training fields it learned from (the config's, or
    /// the dataset's default).
    pub split: ipp_fields::split::SplitKind,
    /// The attribute of its fields.
    pub attribute: ipp_fields::Attribute,
    /// The training fields (the split's, less the validation fields).
    pub train_fields: usize,
    /// The validation fields.
    pub validation_fields: usize,
}

impl ModelCard {
    /// The card of a weights file: the same path with extension `.json`.
    pub fn path_of(weights: &Path) -> PathBuf {
        weights.with_extension("json")
    }

    /// Reads `path` (JSON), naming the file in errors.
    pub fn read(path: &Path) -> Result<ModelCard> {
        let text = ipp_atomic::read_text(path, ipp_atomic::MAX_SMALL_FILE).map_err(|e| {
            ExperimentError::input(
                path,
                format!(
                    "cannot read the model card ({e}); `ipp train` writes it beside model.bpk (see scripts/reproduce.sh)"
                ),
            )
        })?;
        serde_json::from_str(&text).map_err(|e| ExperimentError::input(path, e))
    }

    /// Writes the card to `path` (pretty JSON, atomically) as it is.
    pub fn write(&self, path: &Path) -> Result<()> {
        let bytes = serde_json::to_vec_pretty(self)
            .map_err(|e| ExperimentError::io(path, std::io::Error::other(e)))?;
        ipp_atomic::write(path, &bytes)?;
        Ok(())
    }

    /// Fills both checksums for the weights file `weights` and writes the
    /// card beside it ([`ModelCard::path_of`]).
    pub fn write_sealed(&mut self, weights: &Path) -> Result<()> {
        self.weights_sha256 =
            Some(ipp_dqn::sha256_file(weights).map_err(|e| ExperimentError::io(weights, e))?);
        self.card_sha256 = Some(self.content_sha256());
        self.write(&Self::path_of(weights))
    }

    /// SHA-256 of the card without `card_sha256`.
    fn content_sha256(&self) -> String {
        let mut c = self.clone();
        c.card_sha256 = None;
        let bytes = serde_json::to_vec(&c).unwrap_or_default();
        ipp_fields::dataset::sha256_hex(&bytes)
    }

    /// Checks the card (read from `card_path`) against its own checksum and
    /// the weights file `weights` against the card's: an edited card or
    /// damaged weights are input errors saying which file and what to do.
    pub fn verify(&self, card_path: &Path, weights: &Path) -> Result<()> {
        let reseal = "cards written before ipp kept checksums get them with `cargo run --release -p ipp-experiment --example seal_card -- WEIGHTS.bpk`";
        let (Some(card_sum), Some(weights_sum)) = (&self.card_sha256, &self.weights_sha256) else {
            return Err(ExperimentError::input(
                card_path,
                format!("no card_sha256 / weights_sha256: the card cannot be checked; {reseal}"),
            ));
        };
        if *card_sum != self.content_sha256() {
            return Err(ExperimentError::input(
                card_path,
                "card_sha256 does not match the card: it was edited after training (e.g. its actions); restore it from the run folder (model.json, best_model.json)",
            ));
        }
        let got = ipp_dqn::sha256_file(weights).map_err(|e| {
            ExperimentError::input(weights, format!("cannot read the weights ({e})"))
        })?;
        if got != *weights_sum {
            return Err(ExperimentError::input(
                weights,
                format!(
                    "SHA-256 {got} does not match the card's weights_sha256 {weights_sum}: the weights are damaged or belong to another card; restore them from the run folder"
                ),
            ));
        }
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
        let scalars = ipp_env::scalar_count(card.extra_scalars);
        if (n.channels, n.scalars, n.actions) != (3, scalars, card.actions.len()) {
            return Err(ExperimentError::input(
                &card_path,
                format!(
                    "net: {} channels, {} scalars and {} actions; a policy of the IPP environment has 3, {scalars} (extra_scalars {}) and one per entry of `actions` ({})",
                    n.channels,
                    n.scalars,
                    n.actions,
                    card.extra_scalars,
                    card.actions.len()
                ),
            ));
        }
        n.check_shape()
            .map_err(|e| ExperimentError::input(&card_path, format!("net: {e}")))?;
        card.verify(&card_path, weights)?;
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
            .map_err(as_input)?
            .with_extra_scalars(card.extra_scalars);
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
