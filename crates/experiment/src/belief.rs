//! The belief of an evaluation or a training run: the config's `belief`
//! table (or the older `prior` key, which stays accepted and means
//! `belief = { kind = "drift", components = P }`), built from the split's
//! training fields only, and the note written beside the results
//! (`belief.json`; `prior.json` for a drift, as before).

use ipp_planners::{BeliefConfig, BeliefModel};

use crate::eval::PriorConfig;

/// The belief a config asks for: `belief`, or `prior` as a drift belief
/// (`None` when neither is given: ordinary kriging, nothing to write).
/// Both at once is an error.
pub fn resolve(
    belief: Option<&BeliefConfig>,
    prior: Option<PriorConfig>,
) -> Result<Option<BeliefConfig>, String> {
    match (belief, prior) {
        (Some(_), Some(_)) => Err(
            "prior and belief: give one (prior = { components = P } is belief = { kind = \"drift\", components = P })"
                .into(),
        ),
        (Some(b), None) => Ok(Some(b.clone())),
        (None, Some(p)) => Ok(Some(BeliefConfig::Drift {
            components: p.components,
        })),
        (None, None) => Ok(None),
    }
}

/// A built belief and the notes to write beside the results.
pub struct Built {
    /// The belief.
    pub model: BeliefModel,
    /// `prior.json` (a drift belief).
    pub prior_note: Option<serde_json::Value>,
    /// `belief.json` (given a `belief` key).
    pub belief_note: Option<serde_json::Value>,
}

/// What `config` builds from the training fields `ids` of `ds` (`split`
/// names the split in the notes) for episodes from `seeds`; its settings'
/// choice draws from `seed`.
/// `from_belief_key`: whether the config gave `belief` (then
/// `belief.json` is written; a `prior` key writes only `prior.json`, as
/// before, so its results stay byte-identical).
pub fn build(
    config: &BeliefConfig,
    from_belief_key: bool,
    ds: &ipp_fields::Dataset,
    ids: &[usize],
    split: &str,
    seeds: &[ipp_planners::Cell],
    seed: u64,
) -> Result<Built, String> {
    let fields: Vec<&[f64]> = ids.iter().filter_map(|&k| ds.field(k)).collect();
    let built = config
        .build(&fields, ds.nx(), ds.ny(), seeds, seed)
        .map_err(|e| e.to_string())?;
    let prior_note = match &built.model {
        BeliefModel::Drift(prior) => {
            let bytes: Vec<u8> = prior
                .maps(prior.len())
                .flat_map(|m| m.iter().flat_map(|v| v.to_le_bytes()))
                .collect();
            Some(serde_json::json!({
                "what": "external drift of every episode's kriging: the mean map and the first principal components of the split's training fields",
                "components": prior.components.len(),
                "split": split,
                "training_fields": fields.len(),
                "training_ids": ids,
                "explained_variance": prior.explained,
                "maps_sha256": ipp_fields::dataset::sha256_hex(&bytes),
            }))
        }
        _ => None,
    };
    let belief_note = from_belief_key.then(|| {
        let mut note = serde_json::json!({
            "kind": built.model.name(),
            "config": config,
            "split": split,
            "training_fields": fields.len(),
            "training_ids": ids,
        });
        if let BeliefModel::Learned(gp) = &built.model {
            let o = gp.options();
            note["what"] = "a Gaussian process on the cells: the training fields' mean and sample covariance + a spherical part + a nugget, one maximum-likelihood scale per episode".into();
            note["settings"] = serde_json::json!({
                "psill": o.psill, "range": o.range, "nugget": o.nugget, "shrinkage": o.shrinkage,
            });
            note["storage"] = serde_json::to_value(gp.storage()).unwrap_or_default();
            if let Some(c) = &built.choice {
                let best = c.scores.iter().copied().fold(f64::INFINITY, f64::min);
                note["selection"] = serde_json::json!({
                    "criterion": format!("{}: the mean over held-back training fields and random designs (ipp_geostat::LearnedGp::select)", c.selection.criterion.name()),
                    "held_back_fields": c.selection.held_back,
                    "held_back_ids": &ids[ids.len().saturating_sub(c.selection.held_back)..],
                    "readings": c.selection.readings,
                    "designs": c.selection.designs,
                    "candidates": c.candidates.len(),
                    "best_score": best,
                    "scores": c.scores,
                });
            }
        }
        note
    });
    Ok(Built {
        model: built.model,
        prior_note,
        belief_note,
    })
}
