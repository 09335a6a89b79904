//! `ipp-experiment`: what an ipp experiment is.
//!
//! This crate's one job is the experiment layer between the `ipp` command
//! line and the library crates: the typed configs (each method kind, the
//! training settings, the dataset builds), checked before anything runs;
//! the evaluation plan ([`eval`]: methods x fields x runs, the two-phase
//! build of context-free baselines, the figures' episodes, the RL-vs-CF
//! comparison); the training run folder ([`train`]: typed CSV logs,
//! validation with its reference baselines, the best model kept in the
//! checkpoint state, resume and `--until`); the model card and the
//! loading of a trained policy as a planner ([`policy`]); dataset builds
//! from configs ([`dataset`]); the `ipp krige` JSON format ([`krige`]);
//! and the measurements behind `ipp bench` ([`bench`](mod@bench)).
//!
//! It knows nothing of the command line, progress bars or exit codes:
//! callers pass a progress callback or observer and get typed results and
//! [`ExperimentError`]s ([`ExperimentError::Input`] for what the user must
//! fix, naming the file and the field).

pub mod belief;
pub mod bench;
pub mod compare;
pub mod dataset;
mod error;
pub mod eval;
pub mod frontiers;
pub mod json;
pub mod krige;
pub mod policy;
pub mod sweep;
mod toml_config;
pub mod train;

pub use error::{ExperimentError, Result, printable};
pub use policy::{ModelCard, TrainedOn, TrainedPolicy};
pub use toml_config::{parse_toml, read_toml};

/// The default budget of a config: [`ipp_planners::EpisodeConfig`]'s.
pub(crate) fn default_budget() -> usize {
    ipp_planners::EpisodeConfig::default().budget
}

/// The dataset at `dir` with `attribute` as its field, and the train and
/// test instances of `split` (`None`: the dataset's default split). Errors
/// are input errors naming `config`.
pub(crate) fn load_dataset(
    dir: &std::path::Path,
    attribute: ipp_fields::Attribute,
    split: Option<ipp_fields::split::SplitKind>,
    config: &std::path::Path,
) -> Result<(ipp_fields::Dataset, Vec<usize>, Vec<usize>)> {
    let (ds, train, test, _) = load_dataset_with_holdout(dir, attribute, split, config)?;
    Ok((ds, train, test))
}

/// [`load_dataset`] with the dataset's held-out sensors (their ids and
/// positions; their readings of `attribute` in the dataset).
#[allow(clippy::type_complexity)]
pub(crate) fn load_dataset_with_holdout(
    dir: &std::path::Path,
    attribute: ipp_fields::Attribute,
    split: Option<ipp_fields::split::SplitKind>,
    config: &std::path::Path,
) -> Result<(
    ipp_fields::Dataset,
    Vec<usize>,
    Vec<usize>,
    Option<ipp_fields::dataset::Holdout>,
)> {
    let (ds, meta) = ipp_fields::Dataset::load(dir).map_err(error::as_input)?;
    let ds = ds
        .select(attribute)
        .map_err(|e| ExperimentError::input(config, e))?;
    let (train, test) = meta.split_ids(split);
    Ok((ds, train.to_vec(), test.to_vec(), meta.holdout.clone()))
}

/// The default seed cells of a config: [`ipp_planners::EpisodeConfig`]'s.
pub(crate) fn default_seeds() -> Vec<ipp_planners::Cell> {
    ipp_planners::EpisodeConfig::default().seeds
}
