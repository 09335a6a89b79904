//! `ipp-planners`: the sampling episode and the planners that drive it.
//!
//! This crate's one job is the informative-path-planning loop of the paper:
//! an [`Episode`] holds a ground-truth field, the robot's position, the
//! visited cells and the observations; after every sample it refits
//! Ordinary Kriging (spherical, fitted as PyKrige fits it) on all
//! observations and records the RMSE of the kriged mean over every cell and
//! the cumulative Euclidean distance travelled. Episodes start with the
//! seeds (1,1), (2,2), (3,3) (their hops count as distance) and end after
//! the budget (15 samples, seeds included).
//!
//! A [`Planner`] chooses the next cell from the episode's current mean and
//! kriging variance (KV):
//!
//! * [`Rand`]: a uniform random unvisited cell;
//! * [`GlobalSearch`] (GS): the unvisited cell of largest KV plus noise
//!   `b ~ N(0, 1e-12)` (variance 1e-12, sd 1e-6) drawn per cell and step, which
//!   decides the frequent ties (drawn for the near-tied cells only; see
//!   [`noisy_argmax`]);
//! * [`LocalSearch`] (LS-R): the same among cells within Euclidean distance
//!   `10 R` of the robot (inclusive, in cells);
//! * [`GsTsp`]: a queue of targets, first random cells, then each step's
//!   max-KV cell; an open TSP path from the robot through the queue is
//!   solved and its first cell visited.
//!
//! Beyond the four, planners that choose which LS planner samples next:
//! [`ContextFree`] (the paper's CF baseline: fixed probabilities), and the
//! lookahead selectors [`Oracle`] (on the ground truth: a bound, not a
//! method) and [`BeliefRollout`] (on conditional simulations of the
//! field). A trained policy's selector reads the RL observation and lives
//! in `ipp-env`.
//!
//! An episode's settings are checked once, against the grid, by
//! [`EpisodeConfig::check`]; [`Episode::new`] takes only the
//! [`CheckedEpisode`] it gives.
//!
//! A planner does not know who called it (a script, the evaluation runner
//! or an RL agent). Every random choice draws from the RNG passed in; use
//! [`stream_seed`] to key streams by (method, field, run).

pub mod belief;
mod design;
mod episode;
mod error;
mod lookahead;
mod planners;
pub mod prior;
mod select;

pub use belief::{
    BeliefConfig, BeliefModel, BuiltBelief, LearnedConfig, grid_locations, learn_prior,
};
pub use design::{Design, ExpectedError, MAX_PASSES, SWAP_CANDIDATES};
#[cfg(feature = "serde")]
pub use episode::deserialize_cells;
pub use episode::{
    Cell, CheckedEpisode, Episode, EpisodeConfig, MAX_BUDGET, MAX_SENSOR_NOISE, PlanError, Samples,
    StepRecord, VisitOrigin, dist,
};
pub use lookahead::{BeliefRollout, Lookahead, MAX_ROLLOUT_SAMPLES, Oracle};
pub use planners::{
    GlobalSearch, GsTsp, KV_NOISE_SD, LocalSearch, NOISE_BAND_SD, Planner, QueuePolicy, Rand,
    argmax_scores, noisy_argmax, noisy_kv,
};
pub use prior::{Prior, SharedPrior};
pub use select::{ContextFree, check_actions};

/// A seed for the random stream of (method, field, run), independent of
/// which other methods run: FNV-1a over the method's name, mixed with the
/// field, the run and a base seed by SplitMix64.
///
/// ```
/// use ipp_planners::stream_seed;
/// assert_eq!(stream_seed(0, "GS", 3, 1), stream_seed(0, "GS", 3, 1));
/// assert_ne!(stream_seed(0, "GS", 3, 1), stream_seed(0, "LS-1", 3, 1));
/// ```
pub fn stream_seed(base: u64, method: &str, field: usize, run: usize) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in method.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    let mut x = h ^ base.rotate_left(17);
    for v in [field as u64, run as u64] {
        x = splitmix(x ^ v.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    }
    x
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Runs one episode of `planner` on `truth` and returns its records.
pub fn run_episode(
    truth: &[f64],
    config: &CheckedEpisode,
    planner: &mut dyn Planner,
    rng: &mut rand::rngs::StdRng,
) -> Result<Vec<StepRecord>, PlanError> {
    run_episode_observed(truth, config, planner, rng, &mut |_| {})
}

/// [`run_episode`], with `observe` seeing the episode after the seeds and
/// after every sample (figures draw from it; the last call has
/// [`Episode::done`]). The one episode loop: evaluation, figures and
/// benchmarks all run it.
///
/// ```
/// use ipp_planners::{EpisodeConfig, GlobalSearch, run_episode_observed};
/// use rand::SeedableRng;
/// let truth: Vec<f64> = (0..64).map(|i| (i % 8) as f64 + 0.1 * (i / 8) as f64).collect();
/// let mut rng = rand::rngs::StdRng::seed_from_u64(0);
/// let cfg = EpisodeConfig { budget: 5, ..EpisodeConfig::default() }.check(8, 8).unwrap();
/// let mut seen = Vec::new();
/// let recs = run_episode_observed(&truth, &cfg, &mut GlobalSearch, &mut rng, &mut |ep| {
///     seen.push(ep.samples())
/// })
/// .unwrap();
/// assert_eq!(recs.len(), 5);
/// assert_eq!(seen, [3, 4, 5]);
/// ```
pub fn run_episode_observed(
    truth: &[f64],
    config: &CheckedEpisode,
    planner: &mut dyn Planner,
    rng: &mut rand::rngs::StdRng,
    observe: &mut dyn FnMut(&Episode<'_>),
) -> Result<Vec<StepRecord>, PlanError> {
    let mut ep = Episode::new(truth, config)?;
    planner.reset(&ep, rng)?;
    observe(&ep);
    while !ep.done() {
        let (cell, origin) = planner.next(&ep, rng)?;
        ep.sample(cell, origin)?;
        observe(&ep);
    }
    Ok(ep.into_records())
}
