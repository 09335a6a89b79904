//! The planners.

use rand::{RngExt, rngs::StdRng};
use rand_distr::{Distribution, Normal};

use crate::episode::{Cell, Episode, VisitOrigin, dist};
use crate::error::PlanError;

/// Chooses the next cell of an episode.
pub trait Planner: Send {
    /// Called once, after the seeds.
    fn reset(&mut self, _episode: &Episode<'_>, _rng: &mut StdRng) -> Result<(), PlanError> {
        Ok(())
    }

    /// The next cell to sample and where the choice came from.
    fn next(
        &mut self,
        episode: &Episode<'_>,
        rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError>;

    /// For planners that choose among sub-planners (an RL selector): the
    /// index chosen at each `next` of the episode so far; empty otherwise.
    fn choices(&self) -> &[usize] {
        &[]
    }
}

/// Standard deviation of the KV tie-breaking noise (variance 1e-12).
pub const KV_NOISE_SD: f64 = 1e-6;

/// Noise is drawn only for candidates whose KV is within this many noise
/// standard deviations of the best candidate's.
pub const NOISE_BAND_SD: f64 = 20.0;

/// The kriging variance plus fresh `N(0, 1e-12)` noise for every cell,
/// into `out` (for callers that want the whole noisy field; the planners
/// use [`noisy_argmax`]).
pub fn noisy_kv(episode: &Episode<'_>, rng: &mut StdRng, out: &mut Vec<f64>) {
    out.clear();
    // Normal::new cannot fail for a positive, finite sd.
    let noise = Normal::new(0.0, KV_NOISE_SD).unwrap_or_else(|_| unreachable!());
    out.extend(episode.variance().iter().map(|v| v + noise.sample(rng)));
}

/// The unvisited cell passing `keep` with the largest KV + `b`, `b ~ N(0,
/// 1e-12)` per cell and step.
///
/// The noise only decides among near-ties, so it is drawn (in cell order)
/// for the candidates within [`NOISE_BAND_SD`] noise standard deviations
/// of the largest KV; a candidate further below would need noise above 20
/// sd to win (probability below 1e-88), so the choice has the distribution
/// of drawing noise for every cell, at a fraction of the draws.
pub fn noisy_argmax(
    episode: &Episode<'_>,
    rng: &mut StdRng,
    keep: impl Fn(Cell) -> bool,
) -> Option<Cell> {
    let (nx, _) = episode.size();
    let var = episode.variance();
    let visited = episode.visited();
    // Candidates: unvisited cells passing `keep`, by row-major index.
    let mut top = f64::NEG_INFINITY;
    for (k, (&v, &seen)) in var.iter().zip(visited).enumerate() {
        if !seen && v > top && keep((k % nx, k / nx)) {
            top = v;
        }
    }
    if !top.is_finite() {
        return None;
    }
    let noise = Normal::new(0.0, KV_NOISE_SD).unwrap_or_else(|_| unreachable!());
    let floor = top - NOISE_BAND_SD * KV_NOISE_SD;
    let mut best: Option<(usize, f64)> = None;
    for (k, (&v, &seen)) in var.iter().zip(visited).enumerate() {
        if seen || v < floor || !keep((k % nx, k / nx)) {
            continue;
        }
        let s = v + noise.sample(rng);
        if best.is_none_or(|(_, b)| s > b) {
            best = Some((k, s));
        }
    }
    best.map(|(k, _)| (k % nx, k / nx))
}

/// The unvisited cell passing `keep` with the largest `scores` (row-major;
/// e.g. KV plus a noise field shared by several planners); lowest index on
/// exact ties.
pub fn argmax_scores(
    episode: &Episode<'_>,
    scores: &[f64],
    keep: impl Fn(Cell) -> bool,
) -> Option<Cell> {
    let (nx, _) = episode.size();
    let mut best: Option<(usize, f64)> = None;
    for (k, (&s, &seen)) in scores.iter().zip(episode.visited()).enumerate() {
        if seen || !keep((k % nx, k / nx)) {
            continue;
        }
        if best.is_none_or(|(_, b)| s > b) {
            best = Some((k, s));
        }
    }
    best.map(|(k, _)| (k % nx, k / nx))
}

/// Rand: a uniformly random unvisited cell.
#[derive(Clone, Debug, Default)]
pub struct Rand;

impl Planner for Rand {
    fn next(
        &mut self,
        episode: &Episode<'_>,
        rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        let (nx, ny) = episode.size();
        let free = nx * ny - episode.samples();
        if free == 0 {
            return Err(PlanError::Exhausted);
        }
        let mut pick = rng.random_range(0..free);
        for k in 0..nx * ny {
            let c = (k % nx, k / nx);
            if !episode.is_visited(c) {
                if pick == 0 {
                    return Ok((c, VisitOrigin::Planned));
                }
                pick -= 1;
            }
        }
        Err(PlanError::Exhausted)
    }
}

/// GS: the unvisited cell of largest noisy KV.
#[derive(Clone, Debug, Default)]
pub struct GlobalSearch;

impl Planner for GlobalSearch {
    fn next(
        &mut self,
        episode: &Episode<'_>,
        rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        noisy_argmax(episode, rng, |_| true)
            .map(|c| (c, VisitOrigin::Planned))
            .ok_or(PlanError::Exhausted)
    }
}

/// LS-R: GS restricted to cells within Euclidean distance `10 R` of the
/// robot (inclusive). When every such cell is visited, it falls back to GS.
#[derive(Clone, Debug)]
pub struct LocalSearch {
    radius: f64,
}

impl LocalSearch {
    /// LS-R with radius `10 r` cells.
    pub fn new(r: f64) -> Self {
        LocalSearch { radius: 10.0 * r }
    }

    /// The radius in cells.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// LS-R's choice given noisy scores for every cell (see
    /// [`crate::argmax_scores`]), with the same fallback to the whole field when
    /// nothing unvisited is within the radius.
    pub fn choose(&self, episode: &Episode<'_>, scores: &[f64]) -> Option<Cell> {
        let robot = episode.robot();
        let r = self.radius;
        argmax_scores(episode, scores, |c| dist(robot, c) <= r)
            .or_else(|| argmax_scores(episode, scores, |_| true))
    }
}

impl Planner for LocalSearch {
    fn next(
        &mut self,
        episode: &Episode<'_>,
        rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        let robot = episode.robot();
        let r = self.radius;
        let (nx, ny) = episode.size();
        let within = (0..nx * ny)
            .map(|k| (k % nx, k / nx))
            .any(|c| !episode.is_visited(c) && dist(robot, c) <= r);
        if within {
            noisy_argmax(episode, rng, |c| dist(robot, c) <= r)
        } else {
            noisy_argmax(episode, rng, |_| true)
        }
        .map(|c| (c, VisitOrigin::Planned))
        .ok_or(PlanError::Exhausted)
    }
}

/// What GS-TSP does when its queue is longer than the samples left. With
/// the `serde` feature it deserialises from `"grow"` or `"trim"`.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum QueuePolicy {
    /// Keep every queued cell (python-tsp-era GS-TSP).
    #[default]
    Grow,
    /// Drop the oldest queued cells beyond the remaining budget.
    Trim,
}

#[derive(Copy, Clone, Debug, PartialEq)]
enum Queued {
    Random,
    MaxKv,
}

/// GS-TSP: random cells and each step's max-KV cell in a queue, visited in
/// the order of an open TSP path from the robot.
#[derive(Clone, Debug)]
pub struct GsTsp {
    initial: usize,
    policy: QueuePolicy,
    solver: ipp_tsp::Solver,
    queue: Vec<(Cell, Queued)>,
    dist: Vec<f64>,
}

impl GsTsp {
    /// `initial` random cells to start the queue (the default 4 gave 3.99
    /// visits of 12 from the random set on the Python reference, the
    /// paper's 3.8), a queue policy and a TSP solver.
    pub fn new(initial: usize, policy: QueuePolicy, solver: ipp_tsp::Solver) -> Self {
        GsTsp {
            initial,
            policy,
            solver,
            queue: Vec::new(),
            dist: Vec::new(),
        }
    }
}

impl Planner for GsTsp {
    fn reset(&mut self, episode: &Episode<'_>, rng: &mut StdRng) -> Result<(), PlanError> {
        self.queue.clear();
        let (nx, ny) = episode.size();
        let mut free: Vec<Cell> = (0..nx * ny)
            .map(|k| (k % nx, k / nx))
            .filter(|c| !episode.is_visited(*c))
            .collect();
        let k = self.initial.min(free.len());
        for i in 0..k {
            let j = rng.random_range(i..free.len());
            free.swap(i, j);
            self.queue.push((free[i], Queued::Random));
        }
        Ok(())
    }

    fn next(
        &mut self,
        episode: &Episode<'_>,
        rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        if let Some(c) = noisy_argmax(episode, rng, |_| true)
            && !self.queue.iter().any(|(q, _)| *q == c)
        {
            self.queue.push((c, Queued::MaxKv));
        }
        if self.policy == QueuePolicy::Trim {
            let keep = episode.remaining();
            if self.queue.len() > keep {
                self.queue.drain(..self.queue.len() - keep);
            }
        }
        if self.queue.is_empty() {
            return Err(PlanError::Exhausted);
        }
        let n = self.queue.len() + 1;
        let nodes: Vec<Cell> = std::iter::once(episode.robot())
            .chain(self.queue.iter().map(|q| q.0))
            .collect();
        self.dist.clear();
        for a in &nodes {
            for b in &nodes {
                self.dist.push(dist(*a, *b));
            }
        }
        let problem = ipp_tsp::Problem::new(&self.dist, n, 0, None)
            .map_err(|e| PlanError::Config(format!("TSP: {e}")))?;
        let path = self.solver.solve(&problem, rng);
        let (cell, kind) = self.queue.remove(path[1] - 1);
        let origin = match kind {
            Queued::Random => VisitOrigin::InitialRandom,
            Queued::MaxKv => {
                // Rank of this cell's current KV among the unvisited cells.
                let var = episode.variance();
                let (nx, _) = episode.size();
                let me = var[cell.1 * nx + cell.0];
                let mut unvisited = 0usize;
                let mut above = 0usize;
                for (&v, &seen) in var.iter().zip(episode.visited()) {
                    if !seen {
                        unvisited += 1;
                        if v > me {
                            above += 1;
                        }
                    }
                }
                VisitOrigin::MaxKv {
                    rank_percentile: 100.0 * (above + 1) as f64 / unvisited as f64,
                }
            }
        };
        Ok((cell, origin))
    }
}
