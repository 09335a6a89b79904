//! Selectors that look ahead instead of learning: truth oracles (bounds on
//! what choosing among LS planners can gain) and the belief rollout (the
//! same lookahead on fields drawn from the kriging model, so it reads no
//! ground truth).
//!
//! At every decision each LS action proposes its cell under the step's one
//! shared noise field (as the environment does), so no candidate can pick
//! its noise. A candidate is scored by the final RMSE of the episode it
//! leads to plus `lambda` times its distance travelled:
//! * [`Lookahead::Myopic`]: after that one sample, against the truth;
//! * [`Lookahead::Rollout`]: after that sample and then the `base` LS
//!   planner to the end of the budget, against the truth; every
//!   candidate's rollout draws the same noise (common random numbers).
//!
//! [`BeliefRollout`] scores each candidate by the mean, over `K`
//! conditional simulations of the field given the samples so far (under
//! the episode's fitted variogram), of the rollout's final RMSE against
//! the simulation, plus `lambda` times its distance.

use crate::{Cell, Episode, LocalSearch, PlanError, Planner, VisitOrigin, check_actions, noisy_kv};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// How far an [`Oracle`] looks.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum Lookahead {
    /// The next sample only (the sign of the paper's reward).
    Myopic,
    /// The next sample, then `base` to the end of the budget.
    Rollout,
}

/// The candidates of a step: each action's cell under one noise field.
fn candidates(
    planners: &[LocalSearch],
    ep: &Episode<'_>,
    rng: &mut StdRng,
    kv: &mut Vec<f64>,
) -> Result<Vec<Cell>, PlanError> {
    noisy_kv(ep, rng, kv);
    planners
        .iter()
        .map(|p| p.choose(ep, kv).ok_or(PlanError::Exhausted))
        .collect()
}

/// Runs `base` from `ep` to the end of its budget, its noise from `rng`.
fn finish(
    ep: &mut Episode<'_>,
    base: &LocalSearch,
    rng: &mut StdRng,
    kv: &mut Vec<f64>,
) -> Result<(), PlanError> {
    while !ep.done() {
        noisy_kv(ep, rng, kv);
        let c = base.choose(ep, kv).ok_or(PlanError::Exhausted)?;
        ep.sample(c, VisitOrigin::Planned)?;
    }
    Ok(())
}

/// Final RMSE plus `lambda` times distance of an episode.
fn score(ep: &Episode<'_>, lambda: f64) -> f64 {
    ep.records()
        .last()
        .map_or(f64::INFINITY, |r| r.rmse + lambda * r.distance)
}

/// The index of the lowest score (ties to the lowest index).
fn best(scores: &[f64]) -> usize {
    let mut b = 0;
    for (i, s) in scores.iter().enumerate() {
        if *s < scores[b] {
            b = i;
        }
    }
    b
}

fn check(actions: &[f64], base: f64, lambda: f64) -> Result<(), PlanError> {
    check_actions(actions)?;
    if !(base.is_finite() && base > 0.0) {
        return Err(PlanError::Setting(
            "base: expected an LS radius R > 0".into(),
        ));
    }
    if !(lambda.is_finite() && lambda >= 0.0) {
        return Err(PlanError::Setting(
            "lambda: expected a finite number >= 0".into(),
        ));
    }
    Ok(())
}

/// A truth oracle over LS actions: reads the ground truth, so it is a
/// bound, not a method a robot could run.
#[derive(Clone, Debug)]
pub struct Oracle {
    planners: Vec<LocalSearch>,
    base: LocalSearch,
    lookahead: Lookahead,
    lambda: f64,
    chosen: Vec<usize>,
    kv: Vec<f64>,
    kv2: Vec<f64>,
}

impl Oracle {
    /// An oracle over LS radii `actions`; `base` (an LS radius) finishes
    /// rollouts; `lambda >= 0` weighs distance against RMSE.
    ///
    /// ```
    /// use ipp_planners::{Lookahead, Oracle};
    /// assert!(Oracle::new(&[2.0, 1.0], Lookahead::Rollout, 2.0, 0.0).is_ok());
    /// assert!(Oracle::new(&[2.0, 1.0], Lookahead::Myopic, 2.0, -1.0).is_err());
    /// ```
    pub fn new(
        actions: &[f64],
        lookahead: Lookahead,
        base: f64,
        lambda: f64,
    ) -> Result<Self, PlanError> {
        check(actions, base, lambda)?;
        Ok(Oracle {
            planners: actions.iter().map(|&r| LocalSearch::new(r)).collect(),
            base: LocalSearch::new(base),
            lookahead,
            lambda,
            chosen: Vec::new(),
            kv: Vec::new(),
            kv2: Vec::new(),
        })
    }
}

impl Planner for Oracle {
    fn reset(&mut self, _episode: &Episode<'_>, _rng: &mut StdRng) -> Result<(), PlanError> {
        self.chosen.clear();
        Ok(())
    }

    fn next(
        &mut self,
        ep: &Episode<'_>,
        rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        let cells = candidates(&self.planners, ep, rng, &mut self.kv)?;
        let rollout_seed: u64 = rng.random();
        let mut scores: Vec<f64> = Vec::with_capacity(cells.len());
        for (a, &cell) in cells.iter().enumerate() {
            if let Some(prev) = cells[..a].iter().position(|&c| c == cell) {
                scores.push(scores[prev]);
                continue;
            }
            let mut e = ep.clone();
            e.sample(cell, VisitOrigin::Planned)?;
            if self.lookahead == Lookahead::Rollout {
                let mut r = StdRng::seed_from_u64(rollout_seed);
                finish(&mut e, &self.base, &mut r, &mut self.kv2)?;
            }
            scores.push(score(&e, self.lambda));
        }
        let a = best(&scores);
        self.chosen.push(a);
        Ok((cells[a], VisitOrigin::Planned))
    }

    fn choices(&self) -> &[usize] {
        &self.chosen
    }
}

/// The most conditional simulations a [`BeliefRollout`] draws per decision
/// (each is a field over the grid, kept in memory at once).
pub const MAX_ROLLOUT_SAMPLES: usize = 1024;

/// The belief rollout: the rollout oracle's lookahead on `samples`
/// conditional simulations of the field instead of the truth. It reads
/// no ground truth (only the samples taken), so it competes fairly with
/// RL and CF.
#[derive(Clone, Debug)]
pub struct BeliefRollout {
    planners: Vec<LocalSearch>,
    base: LocalSearch,
    samples: usize,
    lambda: f64,
    chosen: Vec<usize>,
    kv: Vec<f64>,
    kv2: Vec<f64>,
}

impl BeliefRollout {
    /// A belief rollout over LS radii `actions` with `samples` (K >= 1)
    /// simulated fields per decision, finishing with LS-`base`; `lambda`
    /// weighs distance.
    ///
    /// ```
    /// use ipp_planners::BeliefRollout;
    /// assert!(BeliefRollout::new(&[2.0, 1.0], 16, 2.0, 0.0).is_ok());
    /// assert!(BeliefRollout::new(&[2.0, 1.0], 0, 2.0, 0.0).is_err());
    /// assert!(BeliefRollout::new(&[2.0, 1.0], usize::MAX, 2.0, 0.0).is_err());
    /// ```
    pub fn new(actions: &[f64], samples: usize, base: f64, lambda: f64) -> Result<Self, PlanError> {
        check(actions, base, lambda)?;
        if !(1..=MAX_ROLLOUT_SAMPLES).contains(&samples) {
            return Err(PlanError::Setting(format!(
                "samples = {samples}, expected 1 to {MAX_ROLLOUT_SAMPLES}"
            )));
        }
        Ok(BeliefRollout {
            planners: actions.iter().map(|&r| LocalSearch::new(r)).collect(),
            base: LocalSearch::new(base),
            samples,
            lambda,
            chosen: Vec::new(),
            kv: Vec::new(),
            kv2: Vec::new(),
        })
    }
}

impl Planner for BeliefRollout {
    fn reset(&mut self, _episode: &Episode<'_>, _rng: &mut StdRng) -> Result<(), PlanError> {
        self.chosen.clear();
        Ok(())
    }

    fn next(
        &mut self,
        ep: &Episode<'_>,
        rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        let cells = candidates(&self.planners, ep, rng, &mut self.kv)?;
        let rollout_seed: u64 = rng.random();
        let distinct = cells.iter().skip(1).any(|&c| c != cells[0]);
        let a = if distinct {
            let fields = ep.simulate(self.samples, rng)?;
            let mut scores = vec![0.0; cells.len()];
            for (a, &cell) in cells.iter().enumerate() {
                if let Some(prev) = cells[..a].iter().position(|&c| c == cell) {
                    scores[a] = scores[prev];
                    continue;
                }
                for (k, field) in fields.iter().enumerate() {
                    let mut e = ep.with_truth(field)?;
                    e.sample(cell, VisitOrigin::Planned)?;
                    let mut r = StdRng::seed_from_u64(rollout_seed ^ (k as u64 + 1));
                    finish(&mut e, &self.base, &mut r, &mut self.kv2)?;
                    scores[a] += score(&e, self.lambda) / self.samples as f64;
                }
            }
            best(&scores)
        } else {
            0
        };
        self.chosen.push(a);
        Ok((cells[a], VisitOrigin::Planned))
    }

    fn choices(&self) -> &[usize] {
        &self.chosen
    }
}
