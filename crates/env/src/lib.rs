//! `ipp-env`: the paper's RL task as an [`ipp_rl::Env`].
//!
//! This crate's one job is the planner-selection environment. It sits above
//! `ipp-planners` (it drives their [`Episode`]) and implements the
//! `ipp-rl` trait, so a learner sees observations, actions and rewards and
//! nothing of kriging.
//!
//! * **Episode.** `reset(seed)` draws a field uniformly from the fields it
//!   was given (the train split, or a validation subset of it; never test)
//!   and samples the seeds. A decision is taken at every planned sample
//!   t = seeds+1 .. T (4..15 with the defaults); the episode terminates
//!   after sample T.
//! * **Actions.** A list of LS-R planners, e.g. RL-21 = {LS-2, LS-1}.
//! * **Observation.** Three 32 x 32 planes and one scalar:
//!   the kriged mean M standardised over the map (`(M - mean(M)) /
//!   max(std(M), 1e-6)`), the kriging variance V scaled to its maximum
//!   (`V / max(V)`, so 0 at samples and 1 at the most uncertain cell), the
//!   robot's position one-hot, and `t' = t / T` with t the samples so far.
//! * **Reward** (the paper's hallucination reward). After the chosen action
//!   a, every other action b is tried on a copy of the episode, all with
//!   the same step's KV noise field, and
//!   `Delta = min_b RMSE_b - RMSE_a`,
//!   `r = t' / (C - rho_a)^beta * sgn(Delta)`, `sgn(0) = 1`, with
//!   `beta = 4e` (our reading of the paper's "4e") and `rho` the RMSE,
//!   divided by the RMSE after the seeds when `normalise` is on. A reward
//!   that would be NaN or infinite, or a non-positive `C - rho`, is an
//!   error, never a silent value.
//!
//! **Other rewards** ([`RewardKind`], `[reward] kind` in a train config;
//! the paper's configs keep `hallucination`). The paper's reward is myopic:
//! its optimum is the one-step oracle. `improvement` pays each step what
//! the map gained, minus the travel at a price:
//! `r_t = (RMSE_{t-1} - RMSE_t) / RMSE_seeds - lambda * d_t / D`, with
//! `d_t` the step's travel and `D` the grid's diagonal (`hypot(nx - 1,
//! ny - 1)` cells), so the undiscounted return is the normalised error
//! reduction of the whole episode minus `lambda` times the distance
//! travelled after the seeds in grid diagonals: `lambda` is the RMSE
//! reduction (as a fraction of the RMSE after the seeds) that one grid
//! diagonal of travel is worth. `final` pays that same total at the last
//! step and 0 before. Neither needs the other actions' what-if samples, so
//! a step costs one refit instead of one per action. `scale` multiplies
//! every kind; `c`, `beta` and `normalise` are the hallucination reward's.
//! With [`IppEnvConfig::extra_scalars`] the observation gains the distance
//! travelled so far (in grid diagonals, over the budget), which `final`
//! needs to be Markov; off for the paper's configs, whose networks take
//! one scalar.
//!
//! **Choice of C** (`ipp bench reward-ablation`: random LS-3/LS-2/LS-1
//! actions, 120 train fields x 2 runs, 2880 decisions). The paper's C = 1 on
//! raw RMSE is undefined on 830 of them (RMSE after the seeds averages 1.7
//! C); raw RMSE reaches 5.6 C, so no small C fixes it. RMSE divided by the
//! RMSE after the seeds has median 0.60, 99th percentile 1.20 and maximum
//! 1.90: C = 1.5 (the Python port's) is still undefined on 3 steps and its
//! rewards span 3e-2..2e27; C = 2 on none seen but spans 8e-4..2e10;
//! C = 3 on none, with rewards 7e-6..0.12. The default is therefore
//! normalised RMSE with C = 3.

use std::sync::Arc;

use ipp_planners::{
    Cell, CheckedEpisode, Episode, LocalSearch, PlanError, Planner, VisitOrigin, noisy_kv,
};
use ipp_rl::{Env, EnvError, Observation, Policy, Step};
use rand::rngs::StdRng as Rng;
use rand::{RngExt, SeedableRng, rngs::StdRng};

/// Which reward (see the crate docs).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum RewardKind {
    /// The paper's: the sign of a one-step comparison with the other
    /// actions, weighted by the map's error.
    #[default]
    Hallucination,
    /// The normalised error reduction of each step minus its priced travel.
    Improvement,
    /// The same total, paid at the last step.
    Final,
}

impl RewardKind {
    /// The name in configs and model cards.
    pub fn name(self) -> &'static str {
        match self {
            RewardKind::Hallucination => "hallucination",
            RewardKind::Improvement => "improvement",
            RewardKind::Final => "final",
        }
    }
}

/// Reward settings. With the `serde` feature they deserialise from a
/// table in which every field is optional (missing ones take
/// [`RewardConfig::default`]) and unknown ones are errors.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct RewardConfig {
    /// C in `t' / (C - rho)^beta`.
    pub c: f64,
    /// beta.
    pub beta: f64,
    /// Divide RMSE by the RMSE after the seeds (per field).
    pub normalise: bool,
    /// A constant factor on every reward (1: the paper's reward). It does
    /// not change which policy is optimal, only the size of the Q-values
    /// the network has to fit (with C = 3 a step's reward is about 1e-4).
    pub scale: f64,
    /// Which reward (default: the paper's hallucination reward).
    pub kind: RewardKind,
    /// The price of travel of `improvement` and `final`: the normalised
    /// RMSE reduction one grid diagonal of travel is worth (default 0).
    pub lambda: f64,
}

impl Default for RewardConfig {
    /// `C = 3`, `beta = 4e`, normalised RMSE (see the crate docs for the
    /// ablation behind C).
    fn default() -> Self {
        RewardConfig {
            c: 3.0,
            beta: 4.0 * std::f64::consts::E,
            normalise: true,
            scale: 1.0,
            kind: RewardKind::Hallucination,
            lambda: 0.0,
        }
    }
}

/// The largest reward scale, travel price and first-decision reward a
/// [`RewardConfig`] may give (1e6; the paper's first reward is about 5e-4).
pub const MAX_REWARD: f64 = 1e6;

impl RewardConfig {
    /// Checks the settings: C finite, beta in (0, 1000], scale in (0,
    /// [`MAX_REWARD`]], lambda in [0, [`MAX_REWARD`]]; and, for the
    /// normalised hallucination reward, C above 1 (the normalised RMSE at
    /// the first decision is 1, where `C - rho` must be positive) and the
    /// reward at the first decision (`scale / (C - 1)^beta` at most)
    /// finite and at most [`MAX_REWARD`]: a reward the network (in f32)
    /// can fit, refused before training instead of losses of NaN after it.
    /// The one check of a reward: train configs and the Python environment
    /// call it, and [`IppEnvConfig`] holds only its result.
    ///
    /// ```
    /// use ipp_env::RewardConfig;
    /// assert!(RewardConfig::default().check().is_ok());
    /// let huge = RewardConfig { scale: 1e308, ..RewardConfig::default() };
    /// assert!(huge.check().is_err());
    /// let steep = RewardConfig { c: 1.2, beta: 1e308, ..RewardConfig::default() };
    /// assert!(steep.check().is_err());
    /// ```
    pub fn check(self) -> Result<CheckedReward, EnvError> {
        if !(self.lambda.is_finite() && (0.0..=MAX_REWARD).contains(&self.lambda)) {
            return Err(EnvError::Failed(format!(
                "reward: lambda = {}, expected a finite price in 0..={MAX_REWARD:e}",
                self.lambda
            )));
        }
        let ok = self.c.is_finite()
            && self.beta.is_finite()
            && self.beta > 0.0
            && self.beta <= 1000.0
            && self.scale.is_finite()
            && self.scale > 0.0
            && self.scale <= MAX_REWARD;
        if !ok {
            return Err(EnvError::Failed(format!(
                "reward: c = {}, beta = {}, scale = {}: expected a finite c, beta in (0, 1000] and scale in (0, {MAX_REWARD:e}]",
                self.c, self.beta, self.scale
            )));
        }
        if self.kind == RewardKind::Hallucination && self.normalise {
            if self.c <= 1.0 {
                return Err(EnvError::Failed(format!(
                    "reward.c = {}: with normalise, C must exceed 1 (the normalised RMSE after the seeds), or the reward is undefined",
                    self.c
                )));
            }
            let first = self.scale / (self.c - 1.0).powf(self.beta);
            if !(first.is_finite() && first <= MAX_REWARD) {
                return Err(EnvError::Failed(format!(
                    "reward: c = {}, beta = {}, scale = {} give {first:e} at the first decision (scale / (c - 1)^beta), expected at most {MAX_REWARD:e}",
                    self.c, self.beta, self.scale
                )));
            }
        }
        Ok(CheckedReward(self))
    }
}

/// A [`RewardConfig`] checked by [`RewardConfig::check`]: the only reward
/// an [`IppEnvConfig`] holds. Read its settings through `Deref`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct CheckedReward(RewardConfig);

impl std::ops::Deref for CheckedReward {
    type Target = RewardConfig;
    fn deref(&self) -> &RewardConfig {
        &self.0
    }
}

/// [`ipp_planners::check_actions`] as an environment's error.
fn check_actions(actions: &[f64]) -> Result<(), EnvError> {
    ipp_planners::check_actions(actions).map_err(|e| EnvError::Failed(e.to_string()))
}

/// The reward for RMSE `taken` against the alternatives' RMSEs `others`
/// (already normalised if the config says so), at progress `t_frac`.
///
/// ```
/// use ipp_env::{RewardConfig, reward};
/// let cfg = RewardConfig { c: 1.5, beta: 2.0, ..RewardConfig::default() };
/// // Better than the alternative: positive; worse: negative; a tie: positive.
/// assert!((reward(0.5, 0.5, &[0.6], &cfg).unwrap() - 0.5).abs() < 1e-12);
/// assert!(reward(0.5, 0.5, &[0.4], &cfg).unwrap() < 0.0);
/// assert!(reward(0.5, 0.5, &[0.5], &cfg).unwrap() > 0.0);
/// assert!(reward(0.5, 1.6, &[0.4], &cfg).is_err());
/// ```
pub fn reward(
    t_frac: f64,
    taken: f64,
    others: &[f64],
    cfg: &RewardConfig,
) -> Result<f64, EnvError> {
    let delta = others.iter().copied().fold(f64::INFINITY, f64::min) - taken;
    let delta = if delta.is_finite() { delta } else { 0.0 };
    let sign = if delta >= 0.0 { 1.0 } else { -1.0 };
    let gap = cfg.c - taken;
    if gap.is_nan() || gap <= 0.0 {
        return Err(EnvError::Failed(format!(
            "reward undefined: C - RMSE = {} - {taken} = {gap} is not positive",
            cfg.c
        )));
    }
    let r = cfg.scale * t_frac / gap.powf(cfg.beta) * sign;
    if !r.is_finite() {
        return Err(EnvError::Failed(format!(
            "reward is {r} (t' = {t_frac}, RMSE = {taken})"
        )));
    }
    Ok(r)
}

/// The environment's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct IppEnvConfig {
    /// Budget, seeds and the grid, checked
    /// ([`ipp_planners::EpisodeConfig::check`]).
    pub episode: CheckedEpisode,
    /// The actions, as LS radii R (radius 10 R cells).
    pub actions: Vec<f64>,
    /// Reward settings, checked ([`RewardConfig::check`]).
    pub reward: CheckedReward,
    /// Add the distance travelled so far to the observation's scalars
    /// (see the crate docs); networks then take 2 scalars. Default off.
    pub extra_scalars: bool,
}

/// What happened at the last step, for logs and figures.
#[derive(Clone, Debug, PartialEq)]
pub struct StepInfo {
    /// RMSE after each action's sample (the taken one included).
    pub rmse: Vec<f64>,
    /// The taken action's RMSE, normalised if configured.
    pub rho: f64,
    /// Delta.
    pub delta: f64,
    /// Field index (into the fields given).
    pub field: usize,
    /// The action taken.
    pub action: usize,
    /// The robot's travelled distance after the step (cells).
    pub distance: f64,
}

/// The episode an [`IppEnv`] is running.
struct Running<'a> {
    /// The episode.
    episode: Episode<'a>,
    /// RMSE after the seeds (the normaliser).
    rmse0: f64,
    /// Index of its field among the environment's.
    field: usize,
}

/// The planner-selection environment over a set of fields.
pub struct IppEnv<'a> {
    fields: Vec<&'a [f64]>,
    cfg: IppEnvConfig,
    planners: Vec<LocalSearch>,
    state: Option<Running<'a>>,
    rng: StdRng,
    kv: Vec<f64>,
    last: Option<StepInfo>,
    /// Distance after the seeds of the running episode.
    d_seeds: f64,
}

impl<'a> IppEnv<'a> {
    /// An environment over `fields` (row-major, each of the cells of the
    /// grid the episode config was checked against).
    pub fn new(fields: Vec<&'a [f64]>, cfg: IppEnvConfig) -> Result<Self, EnvError> {
        if fields.is_empty() {
            return Err(EnvError::Failed("no fields".into()));
        }
        let (nx, ny) = (cfg.episode.nx(), cfg.episode.ny());
        if let Some(k) = fields.iter().position(|f| f.len() != nx * ny) {
            return Err(EnvError::Failed(format!(
                "field {k} has {} values, the grid {nx} x {ny}",
                fields[k].len()
            )));
        }
        check_actions(&cfg.actions)?;
        Ok(IppEnv {
            planners: cfg.actions.iter().map(|&r| LocalSearch::new(r)).collect(),
            fields,
            cfg,
            state: None,
            rng: StdRng::seed_from_u64(0),
            kv: Vec::new(),
            last: None,
            d_seeds: 0.0,
        })
    }

    /// The running episode, if any.
    pub fn episode(&self) -> Option<&Episode<'a>> {
        self.state.as_ref().map(|s| &s.episode)
    }

    /// Details of the last step.
    pub fn last_step(&self) -> Option<&StepInfo> {
        self.last.as_ref()
    }

    fn observe(&self, ep: &Episode<'_>) -> Observation {
        observe_with(ep, self.cfg.episode.budget, self.cfg.extra_scalars)
    }
}

/// The scalars an observation has: 1, or 2 with the extra scalars.
pub fn scalar_count(extra_scalars: bool) -> usize {
    1 + usize::from(extra_scalars)
}

/// The observation of an episode (see the crate docs): standardised mean,
/// variance over its maximum, one-hot robot, and `t' = samples / budget`.
pub fn observe(ep: &Episode<'_>, budget: usize) -> Observation {
    observe_with(ep, budget, false)
}

/// [`observe`], with `extra` the distance travelled so far as a second
/// scalar: in grid diagonals, over the budget.
pub fn observe_with(ep: &Episode<'_>, budget: usize, extra: bool) -> Observation {
    let (nx, ny) = ep.size();
    let cells = nx * ny;
    let mut planes = vec![0.0f32; 3 * cells];
    let m = ep.mean();
    let mean = m.iter().sum::<f64>() / cells as f64;
    let sd = (m.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / cells as f64)
        .sqrt()
        .max(1e-6);
    let vmax = ep.variance().iter().copied().fold(0.0, f64::max).max(1e-12);
    for k in 0..cells {
        planes[k] = ((m[k] - mean) / sd) as f32;
        planes[cells + k] = (ep.variance()[k].max(0.0) / vmax) as f32;
    }
    let (x, y) = ep.robot();
    planes[2 * cells + y * nx + x] = 1.0;
    Observation {
        channels: 3,
        height: ny,
        width: nx,
        planes,
        scalars: {
            let t = (ep.samples() as f64 / budget.max(1) as f64) as f32;
            if extra {
                let d = ep.records().last().map_or(0.0, |r| r.distance);
                let diag = grid_diagonal(nx, ny);
                vec![t, (d / diag / budget.max(1) as f64) as f32]
            } else {
                vec![t]
            }
        },
    }
}

/// The grid's diagonal in cells, `hypot(nx - 1, ny - 1)` (1 at least).
pub fn grid_diagonal(nx: usize, ny: usize) -> f64 {
    ((nx.saturating_sub(1) as f64).hypot(ny.saturating_sub(1) as f64)).max(1.0)
}

impl<'a> IppEnv<'a> {
    /// Each action of `tried` on a copy of `ep` under the step's one noise
    /// field: `(action, cell, its episode)` (no copy where an earlier action
    /// chose the same cell, whose RMSE it shares) and every action's RMSE
    /// (NaN where not tried).
    #[allow(clippy::type_complexity)]
    fn try_actions(
        &self,
        ep: &Episode<'a>,
        tried: &[usize],
    ) -> Result<(Vec<(usize, Cell, Option<Episode<'a>>)>, Vec<f64>), EnvError> {
        let n = self.planners.len();
        let mut outcomes: Vec<(usize, Cell, Option<Episode<'a>>)> = Vec::with_capacity(n);
        let mut rmse = vec![f64::NAN; n];
        for &b in tried {
            let cell = self.planners[b]
                .choose(ep, &self.kv)
                .ok_or_else(|| EnvError::Failed("no unvisited cell left".into()))?;
            if let Some(prev) = outcomes.iter().position(|(_, c, _)| *c == cell) {
                rmse[b] = rmse[outcomes[prev].0];
                outcomes.push((b, cell, None));
                continue;
            }
            let mut next = ep.clone();
            next.sample(cell, VisitOrigin::Planned)
                .map_err(|e| EnvError::Failed(e.to_string()))?;
            rmse[b] = next.records().last().map_or(f64::NAN, |r| r.rmse);
            outcomes.push((b, cell, Some(next)));
        }
        Ok((outcomes, rmse))
    }

    /// What RMSEs are divided by: the RMSE after the seeds `rmse0` where the
    /// reward normalises (`improvement` and `final` always do), else 1.
    fn rmse_scale(&self, rmse0: f64) -> f64 {
        if self.cfg.reward.normalise || self.cfg.reward.kind != RewardKind::Hallucination {
            rmse0.max(1e-12)
        } else {
            1.0
        }
    }

    /// The reward of the step to `next` from RMSE and distance `before` to
    /// `after`, `rmse0` the RMSE after the seeds, `(rho, others)` the taken
    /// action's normalised RMSE and the other actions' (see the crate docs).
    fn step_reward(
        &self,
        next: &Episode<'_>,
        (rmse_before, d_before): (f64, f64),
        (rmse_after, d_after): (f64, f64),
        rmse0: f64,
        (rho, others): (f64, &[f64]),
        field: usize,
    ) -> Result<f64, EnvError> {
        let kind = self.cfg.reward.kind;
        let scale = self.rmse_scale(rmse0);
        let diag = grid_diagonal(self.cfg.episode.nx(), self.cfg.episode.ny());
        let lambda = self.cfg.reward.lambda;
        Ok(match kind {
            RewardKind::Hallucination => {
                let t_frac = next.samples() as f64 / self.cfg.episode.budget as f64;
                reward(t_frac, rho, others, &self.cfg.reward).map_err(|e| {
                    EnvError::Failed(format!("field {field}, sample {}: {e}", next.samples()))
                })?
            }
            RewardKind::Improvement => {
                self.cfg.reward.scale
                    * ((rmse_before - rmse_after) / scale - lambda * (d_after - d_before) / diag)
            }
            RewardKind::Final if next.done() => {
                self.cfg.reward.scale
                    * ((rmse0 - rmse_after) / scale - lambda * (d_after - self.d_seeds) / diag)
            }
            RewardKind::Final => 0.0,
        })
    }
}

/// The taken action's episode among [`IppEnv::try_actions`]' outcomes: its
/// own copy, or the copy of the first action that chose the same cell.
fn taken<'a>(
    mut outcomes: Vec<(usize, Cell, Option<Episode<'a>>)>,
    action: usize,
) -> Result<Episode<'a>, EnvError> {
    // The taken action's episode: its own copy, or the copy of the first
    // action that chose the same cell.
    let mine = outcomes
        .iter()
        .position(|(b, _, _)| *b == action)
        .ok_or_else(|| EnvError::Failed("internal: the action was not tried".into()))?;
    let cell = outcomes[mine].1;
    let owner = outcomes
        .iter()
        .position(|(_, c, e)| *c == cell && e.is_some())
        .unwrap_or(mine);
    outcomes
        .swap_remove(owner)
        .2
        .ok_or_else(|| EnvError::Failed("internal: missing episode copy".into()))
}

impl Env for IppEnv<'_> {
    fn n_actions(&self) -> usize {
        self.planners.len()
    }

    fn reset(&mut self, seed: u64) -> Result<Observation, EnvError> {
        self.rng = StdRng::seed_from_u64(seed);
        let field = self.rng.random_range(0..self.fields.len());
        let ep = Episode::new(self.fields[field], &self.cfg.episode)
            .map_err(|e| EnvError::Failed(e.to_string()))?;
        let rmse0 = ep.records().last().map_or(1.0, |r| r.rmse);
        self.d_seeds = ep.records().last().map_or(0.0, |r| r.distance);
        let obs = self.observe(&ep);
        self.state = Some(Running {
            episode: ep,
            rmse0,
            field,
        });
        self.last = None;
        Ok(obs)
    }

    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        let n = self.planners.len();
        if action >= n {
            return Err(EnvError::BadAction { action, n });
        }
        let Some(Running {
            episode: ep,
            rmse0,
            field,
        }) = self.state.take()
        else {
            return Err(EnvError::NotRunning);
        };
        // One noise field per step, shared by every hypothetical action.
        noisy_kv(&ep, &mut self.rng, &mut self.kv);
        let kind = self.cfg.reward.kind;
        let scale = self.rmse_scale(rmse0);
        // The hallucination reward compares the action with every other;
        // the others need only the action taken.
        let tried: Vec<usize> = if kind == RewardKind::Hallucination {
            (0..n).collect()
        } else {
            vec![action]
        };
        let (outcomes, rmse) = self.try_actions(&ep, &tried)?;
        let rho: Vec<f64> = rmse.iter().map(|r| r / scale).collect();
        let others: Vec<f64> = (0..n)
            .filter(|&b| b != action && !rho[b].is_nan())
            .map(|b| rho[b])
            .collect();
        let next = taken(outcomes, action)?;
        let at = |e: &Episode<'_>| {
            e.records()
                .last()
                .map_or((f64::NAN, 0.0), |r| (r.rmse, r.distance))
        };
        let ((rmse_before, d_before), (rmse_after, d_after)) = (at(&ep), at(&next));
        let r = self.step_reward(
            &next,
            (rmse_before, d_before),
            (rmse_after, d_after),
            rmse0,
            (rho[action], &others),
            field,
        )?;
        if !r.is_finite() {
            return Err(EnvError::Failed(format!(
                "field {field}, sample {}: the {} reward is {r}",
                next.samples(),
                kind.name()
            )));
        }
        let delta = others.iter().copied().fold(f64::INFINITY, f64::min) - rho[action];
        self.last = Some(StepInfo {
            rmse,
            rho: rho[action],
            delta: if delta.is_finite() { delta } else { 0.0 },
            field,
            action,
            distance: d_after,
        });
        let obs = self.observe(&next);
        let terminated = next.done();
        if !terminated {
            self.state = Some(Running {
                episode: next,
                rmse0,
                field,
            });
        }
        Ok(Step {
            observation: obs,
            reward: r,
            terminated,
            truncated: false,
        })
    }
}

/// A planner that lets a [`Policy`] pick, at every sample, which of its LS
/// planners chooses the next cell (a trained RL-21 acting greedily, or with
/// probability `epsilon` uniformly at random). It sees the observation the
/// environment would give, so a policy trained on [`IppEnv`] runs as one
/// of the baselines. (The selectors that need no observation, the
/// context-free baseline, the oracles and the belief rollout, are
/// `ipp-planners`'.)
#[derive(Clone)]
pub struct Selector {
    planners: Vec<LocalSearch>,
    budget: usize,
    /// The observation's extra scalars (as the policy was trained).
    extra_scalars: bool,
    policy: Arc<dyn Policy>,
    epsilon: f64,
    chosen: Vec<usize>,
}

impl Selector {
    /// A selector over LS radii `actions` (the policy's action order) for
    /// episodes of `budget` samples; `epsilon` in `[0, 1]`.
    pub fn new(
        actions: &[f64],
        budget: usize,
        policy: Arc<dyn Policy>,
        epsilon: f64,
    ) -> Result<Self, EnvError> {
        if actions.len() != policy.n_actions() {
            return Err(EnvError::Failed(format!(
                "the policy chooses among {} actions, the selector has {}",
                policy.n_actions(),
                actions.len()
            )));
        }
        check_actions(actions)?;
        if !(0.0..=1.0).contains(&epsilon) {
            return Err(EnvError::Failed(
                "epsilon: expected a number in [0, 1]".into(),
            ));
        }
        Ok(Selector {
            planners: actions.iter().map(|&r| LocalSearch::new(r)).collect(),
            budget,
            policy,
            epsilon,
            chosen: Vec::new(),
            extra_scalars: false,
        })
    }

    /// This selector observing with the extra scalars (for a policy trained
    /// with [`IppEnvConfig::extra_scalars`]).
    pub fn with_extra_scalars(mut self, extra: bool) -> Self {
        self.extra_scalars = extra;
        self
    }

    /// The actions chosen so far, in order.
    pub fn chosen(&self) -> &[usize] {
        &self.chosen
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.planners.len()
    }
}

impl Planner for Selector {
    fn reset(&mut self, _episode: &Episode<'_>, _rng: &mut Rng) -> Result<(), PlanError> {
        self.chosen.clear();
        Ok(())
    }

    fn next(
        &mut self,
        episode: &Episode<'_>,
        rng: &mut Rng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        use rand::RngExt as _;
        let a = if self.epsilon > 0.0 && rng.random::<f64>() < self.epsilon {
            rng.random_range(0..self.planners.len())
        } else {
            let obs = observe_with(episode, self.budget, self.extra_scalars);
            self.policy
                .action(&obs)
                .map_err(|e| PlanError::Config(format!("policy: {e}")))?
        };
        let n = self.planners.len();
        let planner = self
            .planners
            .get_mut(a)
            .ok_or_else(|| PlanError::Config(format!("policy chose action {a} of {}", n)))?;
        self.chosen.push(a);
        planner.next(episode, rng)
    }

    fn choices(&self) -> &[usize] {
        &self.chosen
    }
}
