//! Choosing among LS planners without reading the episode: the checked
//! list of LS actions every selector takes, and the paper's context-free
//! baseline ([`ContextFree`]). The selectors that read the episode are the
//! oracles and the belief rollout ([`lookahead`](crate::Oracle)) and, in
//! `ipp-env`, a trained policy.

use rand::RngExt as _;
use rand::rngs::StdRng;

use crate::{Cell, Episode, LocalSearch, PlanError, Planner, VisitOrigin};

/// Checks a list of actions: non-empty, every LS radius R finite and > 0,
/// no radius twice. The one check of an action list (train configs, eval
/// methods, the Python environment and every selector call it).
///
/// ```
/// use ipp_planners::check_actions;
/// assert!(check_actions(&[2.0, 1.0]).is_ok());
/// assert!(check_actions(&[]).is_err());
/// assert_eq!(
///     check_actions(&[2.0, 2.0]).unwrap_err().to_string(),
///     "actions: LS-2 appears twice, expected distinct radii"
/// );
/// ```
pub fn check_actions(actions: &[f64]) -> Result<(), PlanError> {
    if actions.is_empty() || actions.iter().any(|r| !(r.is_finite() && *r > 0.0)) {
        return Err(PlanError::Setting(
            "actions: expected a non-empty list of LS radii R > 0".into(),
        ));
    }
    if let Some(i) = (1..actions.len()).find(|&i| actions[..i].contains(&actions[i])) {
        return Err(PlanError::Setting(format!(
            "actions: LS-{} appears twice, expected distinct radii",
            actions[i]
        )));
    }
    Ok(())
}

/// The context-free selector (the paper's CF baseline): at every sample,
/// LS action `a` with probability `frequencies[a]` (normalised), whatever
/// the episode looks like.
#[derive(Clone, Debug)]
pub struct ContextFree {
    planners: Vec<LocalSearch>,
    /// The cumulative probabilities.
    cumulative: Vec<f64>,
    chosen: Vec<usize>,
}

impl ContextFree {
    /// A selector over LS radii `actions` choosing action `a` with
    /// probability `frequencies[a] / sum(frequencies)`.
    ///
    /// ```
    /// use ipp_planners::ContextFree;
    /// assert!(ContextFree::new(&[2.0, 1.0], &[0.62, 0.38]).is_ok());
    /// assert!(ContextFree::new(&[2.0, 1.0], &[1.0]).is_err());
    /// assert!(ContextFree::new(&[2.0, 1.0], &[0.0, 0.0]).is_err());
    /// ```
    pub fn new(actions: &[f64], frequencies: &[f64]) -> Result<Self, PlanError> {
        check_actions(actions)?;
        let total: f64 = frequencies.iter().sum();
        if frequencies.len() != actions.len()
            || frequencies.iter().any(|f| !(f.is_finite() && *f >= 0.0))
            || !(total.is_finite() && total > 0.0)
        {
            return Err(PlanError::Setting(format!(
                "frequencies: expected {} non-negative numbers with a positive sum",
                actions.len()
            )));
        }
        let mut acc = 0.0;
        let cumulative = frequencies
            .iter()
            .map(|f| {
                acc += f / total;
                acc
            })
            .collect();
        Ok(ContextFree {
            planners: actions.iter().map(|&r| LocalSearch::new(r)).collect(),
            cumulative,
            chosen: Vec::new(),
        })
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.planners.len()
    }
}

impl Planner for ContextFree {
    fn reset(&mut self, _episode: &Episode<'_>, _rng: &mut StdRng) -> Result<(), PlanError> {
        self.chosen.clear();
        Ok(())
    }

    fn next(
        &mut self,
        episode: &Episode<'_>,
        rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        let u = rng.random::<f64>();
        let cum = &self.cumulative;
        let a = cum
            .iter()
            .position(|&c| u < c)
            .unwrap_or(cum.len().saturating_sub(1));
        let planner = self.planners.get_mut(a).ok_or(PlanError::Exhausted)?;
        self.chosen.push(a);
        planner.next(episode, rng)
    }

    fn choices(&self) -> &[usize] {
        &self.chosen
    }
}
