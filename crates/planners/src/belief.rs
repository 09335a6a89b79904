//! The belief: what an episode holds the field to be after its samples, the
//! mean and variance every planner, oracle, rollout and RL observation
//! reads. One swappable part of an episode ([`EpisodeConfig::belief`]):
//!
//! * [`BeliefModel::Ordinary`] (the paper's): ordinary kriging, a spherical
//!   variogram fitted after every sample;
//! * [`BeliefModel::Drift`]: universal kriging with a [`Prior`]'s maps as
//!   external drift ([`crate::prior`]);
//! * [`BeliefModel::Learned`]: a Gaussian process learned from past fields
//!   ([`ipp_geostat::LearnedGp`]), conditioned by an update of its
//!   factorisation after every sample, with one maximum-likelihood scale
//!   per episode.
//!
//! [`BeliefConfig`] is the config of one (`belief = { kind = "learned" }`
//! in TOML, a dict in Python); [`BeliefConfig::build`] learns it from a
//! split's training fields, and is the one check of its keys.
//!
//! [`EpisodeConfig::belief`]: crate::EpisodeConfig::belief

use ipp_geostat::{Choice, LearnedGp, LearnedOptions, Storage};
use rand::SeedableRng as _;

use crate::error::PlanError;
use crate::prior::{Prior, SharedPrior};

/// What an episode's map comes from (see the [module docs](self)).
#[derive(Clone, Debug, Default, PartialEq)]
pub enum BeliefModel {
    /// Ordinary kriging (the default, the paper's).
    #[default]
    Ordinary,
    /// Universal kriging with the prior's maps as external drift.
    Drift(SharedPrior),
    /// A Gaussian process on the grid's cells, learned from past fields;
    /// its locations are the cells `(x, y)` in row-major order.
    Learned(LearnedGp),
}

impl BeliefModel {
    /// Its kind's name: `ordinary`, `drift` or `learned`.
    pub fn name(&self) -> &'static str {
        match self {
            BeliefModel::Ordinary => "ordinary",
            BeliefModel::Drift(_) => "drift",
            BeliefModel::Learned(_) => "learned",
        }
    }
}

/// `belief = { kind = ... }`: which belief an episode maps with. With the
/// `serde` feature it deserialises from a table tagged by `kind`; unknown
/// keys are errors.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)
)]
pub enum BeliefConfig {
    /// Ordinary kriging (the default).
    #[default]
    Ordinary,
    /// The training fields' mean map and first `components` principal
    /// components as external drift (what the `prior` key gives).
    Drift {
        /// Principal components beside the mean map (0: the mean alone).
        components: usize,
    },
    /// The learned Gaussian process: settings chosen by
    /// [`LearnedGp::learn`] on the training fields alone; a key given here
    /// replaces the chosen value.
    Learned(LearnedConfig),
}

/// The overrides of `belief = { kind = "learned", ... }`: each key absent
/// keeps the value [`LearnedGp::learn`] chooses.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct LearnedConfig {
    /// The stationary part's partial sill (field units squared).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub psill: Option<f64>,
    /// Its spherical range (cells).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub range: Option<f64>,
    /// The nugget.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub nugget: Option<f64>,
    /// Shrinkage of the sample covariance towards its diagonal, in [0, 1].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub shrinkage: Option<f64>,
    /// How the model holds its covariance (`"dense"` or `"low-rank"`;
    /// absent: dense up to [`ipp_geostat::DENSE_LIMIT`] cells): the same
    /// model to rounding, another cost.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub storage: Option<Storage>,
}

impl LearnedConfig {
    /// Whether every setting is given (no choice to make).
    fn complete(&self) -> bool {
        self.psill.is_some() && self.range.is_some() && self.nugget.is_some()
    }

    /// Whether no setting is given (the choice kept as it is).
    fn overrides_nothing(&self) -> bool {
        self.psill.is_none()
            && self.range.is_none()
            && self.nugget.is_none()
            && self.shrinkage.is_none()
    }

    /// The storage of a model of `n` locations.
    pub fn storage_for(&self, n: usize) -> Storage {
        self.storage.unwrap_or(Storage::for_locations(n))
    }

    /// `chosen` with the keys given here in its place.
    fn apply(&self, chosen: LearnedOptions) -> LearnedOptions {
        LearnedOptions {
            psill: self.psill.unwrap_or(chosen.psill),
            range: self.range.unwrap_or(chosen.range),
            nugget: self.nugget.unwrap_or(chosen.nugget),
            shrinkage: self.shrinkage.unwrap_or(chosen.shrinkage),
        }
    }
}

/// A belief built from training fields, and what it was built from (for
/// the `belief.json` beside results).
#[derive(Clone, Debug)]
pub struct BuiltBelief {
    /// The belief.
    pub model: BeliefModel,
    /// How a learned belief's settings were chosen (`None` when every
    /// setting was given, or for the kriging beliefs).
    pub choice: Option<Choice>,
}

impl BeliefConfig {
    /// The belief of this config on an `nx` x `ny` grid, learned from
    /// `fields` (a split's training fields, each a map of the grid's
    /// cells; the kriging belief needs none), its settings' selection
    /// scoring designs that begin at the episode's `seeds`, its random
    /// designs drawn from a stream of `seed` (the config's seed; the same
    /// seed, the same belief). The one check of a belief's keys: the message
    /// names `belief` (or the key).
    ///
    /// ```
    /// use ipp_planners::{BeliefConfig, BeliefModel, LearnedConfig};
    /// let fields: Vec<Vec<f64>> = (0..20)
    ///     .map(|k| (0..16).map(|c| (c % 4) as f64 * (1.0 + 0.1 * k as f64)).collect())
    ///     .collect();
    /// let refs: Vec<&[f64]> = fields.iter().map(Vec::as_slice).collect();
    /// let b = BeliefConfig::Learned(LearnedConfig::default()).build(&refs, 4, 4, &[(1, 1)], 0)?;
    /// assert_eq!(b.model.name(), "learned");
    /// assert!(b.choice.is_some());
    /// # Ok::<(), ipp_planners::PlanError>(())
    /// ```
    pub fn build(
        &self,
        fields: &[&[f64]],
        nx: usize,
        ny: usize,
        seeds: &[crate::Cell],
        seed: u64,
    ) -> Result<BuiltBelief, PlanError> {
        let rng = &mut rand::rngs::StdRng::seed_from_u64(crate::stream_seed(
            seed,
            "learned belief",
            0,
            0,
        ));
        let bad = |m: String| PlanError::Setting(format!("belief: {m}"));
        let model = match self {
            BeliefConfig::Ordinary => BeliefModel::Ordinary,
            BeliefConfig::Drift { components } => {
                BeliefModel::Drift(std::sync::Arc::new(learn_prior(fields, *components)?))
            }
            BeliefConfig::Learned(c) => {
                let locations = grid_locations(nx, ny);
                let storage = c.storage_for(locations.len());
                let learned = |o: &LearnedOptions| {
                    LearnedGp::new_in(fields, &locations, o, storage)
                        .map_err(|e| bad(e.to_string()))
                };
                // The keys given are checked before any choice is made.
                c.apply(LearnedOptions::default())
                    .check()
                    .map_err(|e| bad(e.to_string()))?;
                if c.complete() {
                    let gp = learned(&c.apply(LearnedOptions::default()))?;
                    return Ok(BuiltBelief {
                        model: BeliefModel::Learned(gp),
                        choice: None,
                    });
                }
                let start: Vec<usize> = seeds
                    .iter()
                    .filter(|&&(x, y)| x < nx && y < ny)
                    .map(|&(x, y)| y * nx + x)
                    .collect();
                let (gp, choice) = LearnedGp::learn_in(fields, &locations, &start, storage, rng)
                    .map_err(|e| bad(e.to_string()))?;
                let gp = if c.overrides_nothing() {
                    gp
                } else {
                    learned(&c.apply(*gp.options()))?
                };
                return Ok(BuiltBelief {
                    model: BeliefModel::Learned(gp),
                    choice: Some(choice),
                });
            }
        };
        Ok(BuiltBelief {
            model,
            choice: None,
        })
    }
}

/// The cells of an `nx` x `ny` grid as locations, row-major.
pub fn grid_locations(nx: usize, ny: usize) -> Vec<(f64, f64)> {
    (0..nx * ny)
        .map(|k| ((k % nx) as f64, (k / nx) as f64))
        .collect()
}

/// The drift prior of `fields` with `components` principal components; a
/// message naming `prior` when the fields cannot give them.
pub fn learn_prior(fields: &[&[f64]], components: usize) -> Result<Prior, PlanError> {
    let m = fields.len();
    // Refused before anything is computed: n fields span at most n.
    if components > m {
        return Err(PlanError::Setting(format!(
            "prior: components = {components}, but the {m} training fields span at most {m}"
        )));
    }
    let prior = Prior::from_fields(fields, components).map_err(|e| match e {
        // Its message names the prior already ("prior: ...").
        PlanError::Config(msg) => PlanError::Setting(msg),
        other => PlanError::Setting(format!("prior: {other}")),
    })?;
    if prior.components.len() < components {
        return Err(PlanError::Setting(format!(
            "prior: components = {components}, but the {m} training fields span only {}",
            prior.components.len()
        )));
    }
    Ok(prior)
}
