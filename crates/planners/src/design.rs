//! Planners that minimise the expected map error on the episode's belief.
//!
//! Under a Gaussian belief the expected squared error after sampling is the
//! posterior variance, which does not depend on the values read
//! ([`Episode::variance_reduction`]). So:
//!
//! * [`Design`] plans every sample before the first is read: greedy total
//!   variance reduction from the seeds (less an optional travel `price` per
//!   cell of path), visited along a short open path from the last seed
//!   (ipp-tsp), optionally within a `distance`; then, with `local_search`,
//!   improves the set and its order by swaps of a chosen cell for an
//!   unchosen one, the path re-solved for each. On the learned belief the
//!   plan depends only on the seeds and the model, so one plan serves every
//!   field (each planner keeps the plans it made).
//! * [`ExpectedError`] is its adaptive counterpart: each step the cell with
//!   the most variance removed per cell of travel (or less `price` times
//!   the travel), on the belief refitted after every sample.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use ipp_geostat::Belief;
use rand::rngs::StdRng;

use crate::episode::{Cell, Episode, VisitOrigin, dist};
use crate::error::PlanError;
use crate::planners::Planner;

/// The most swaps [`Design`]'s local search tries per chosen cell: the
/// unchosen cells of largest variance reduction in its place.
pub const SWAP_CANDIDATES: usize = 12;

/// The most improving passes of [`Design`]'s local search.
pub const MAX_PASSES: usize = 20;

fn check_price(price: f64) -> Result<(), PlanError> {
    if price.is_finite() && price >= 0.0 {
        Ok(())
    } else {
        Err(PlanError::Setting(format!(
            "price = {price}, expected a finite number >= 0"
        )))
    }
}

/// The plans a [`Design`] has made, by what they depend on (shared by the
/// planners of one method, so a plan is made once for all fields).
type PlanCache = Arc<Mutex<HashMap<Vec<u64>, Vec<Cell>>>>;

/// The design planner (see the [module docs](self)).
#[derive(Clone, Debug)]
pub struct Design {
    price: f64,
    distance: Option<f64>,
    local_search: bool,
    plan: Vec<Cell>,
    next: usize,
    cache: PlanCache,
}

impl Design {
    /// A design with travel `price` (total variance per cell of path, >=
    /// 0), an optional `distance` budget (cells of path, > 0) and the local
    /// search on or off.
    ///
    /// ```
    /// use ipp_planners::Design;
    /// assert!(Design::new(0.0, None, true).is_ok());
    /// assert!(Design::new(-1.0, None, true).is_err());
    /// assert!(Design::new(0.0, Some(0.0), false).is_err());
    /// ```
    pub fn new(price: f64, distance: Option<f64>, local_search: bool) -> Result<Self, PlanError> {
        check_price(price)?;
        if let Some(d) = distance
            && !(d.is_finite() && d > 0.0)
        {
            return Err(PlanError::Setting(format!(
                "distance = {d}, expected a finite number > 0 (cells)"
            )));
        }
        Ok(Design {
            price,
            distance,
            local_search,
            plan: Vec::new(),
            next: 0,
            cache: PlanCache::default(),
        })
    }

    /// The cells planned after the seeds, in visiting order (after
    /// [`Planner::reset`]).
    pub fn plan(&self) -> &[Cell] {
        &self.plan
    }

    /// What a plan from `ep` depends on: the samples' cells, and for a
    /// kriging belief its variogram (the learned belief's plan depends on
    /// its model alone, the same for every field).
    fn key(ep: &Episode<'_>) -> Vec<u64> {
        let s = ep.sampled();
        let mut key: Vec<u64> = s.xs.iter().chain(s.ys).map(|v| v.to_bits()).collect();
        if ep.learned().is_none()
            && let Some(v) = ep.variogram()
        {
            let (p, k) = v.params();
            key.push(v.kind() as u64);
            key.extend(p[..k].iter().map(|x| x.to_bits()));
        }
        key
    }

    /// Plans the rest of `ep`'s budget.
    fn make(&self, ep: &Episode<'_>) -> Result<Vec<Cell>, PlanError> {
        let base = ep.gaussian()?;
        let mut plan = self.greedy(ep, &base)?;
        if self.local_search {
            plan = self.improve(ep, &base, plan)?;
        }
        Ok(plan)
    }

    /// Greedy: each step the cell whose variance reduction less `price`
    /// times its cheapest insertion into the path is largest, within the
    /// distance; then the path re-solved.
    fn greedy(&self, ep: &Episode<'_>, base: &Belief) -> Result<Vec<Cell>, PlanError> {
        let (nx, ny) = ep.size();
        let mut b = base.clone();
        let mut chosen: Vec<Cell> = Vec::with_capacity(ep.remaining());
        let mut taken = ep.visited().to_vec();
        while chosen.len() < ep.remaining() {
            let red = b.unscaled_variance_reduction();
            let length = path_length(ep.robot(), &chosen);
            let mut best: Option<(f64, Cell)> = None;
            for k in 0..nx * ny {
                if taken[k] {
                    continue;
                }
                let c = (k % nx, k / nx);
                let extra = insertion(ep.robot(), &chosen, c).0;
                if let Some(d) = self.distance
                    && length + extra > d
                {
                    continue;
                }
                let s = red[k] - self.price * extra;
                if best.is_none_or(|(bs, _)| s > bs) {
                    best = Some((s, c));
                }
            }
            let Some((_, c)) = best else {
                return Err(self.short(chosen.len(), ep.remaining()));
            };
            let at = insertion(ep.robot(), &chosen, c).1;
            chosen.insert(at, c);
            taken[c.1 * nx + c.0] = true;
            b.sample(c.1 * nx + c.0, 0.0)
                .map_err(|source| PlanError::Kriging {
                    samples: ep.samples() + chosen.len(),
                    source,
                })?;
        }
        Ok(shortest(ep.robot(), chosen))
    }

    fn short(&self, got: usize, want: usize) -> PlanError {
        PlanError::Setting(format!(
            "distance = {}: the design reaches only {got} of the {want} cells it must plan",
            self.distance.unwrap_or(f64::INFINITY)
        ))
    }

    /// The objective of a plan: total variance left plus `price` times its
    /// path; `None` past the distance.
    fn objective(&self, ep: &Episode<'_>, total: f64, path: &[Cell]) -> Option<f64> {
        let len = path_length(ep.robot(), path);
        if self.distance.is_some_and(|d| len > d + 1e-9) {
            return None;
        }
        Some(total + self.price * len)
    }

    /// The local search: for each chosen cell, the belief without it gives
    /// every other cell's reduction in its place; the best few are tried
    /// with the path re-solved, and the first that lowers the objective is
    /// kept. Passes until none does.
    fn improve(
        &self,
        ep: &Episode<'_>,
        base: &Belief,
        mut plan: Vec<Cell>,
    ) -> Result<Vec<Cell>, PlanError> {
        let (nx, _) = ep.size();
        let kriging = |source| PlanError::Kriging {
            samples: ep.samples(),
            source,
        };
        let condition = |cells: &[Cell]| -> Result<Belief, PlanError> {
            let mut b = base.clone();
            for c in cells {
                b.sample(c.1 * nx + c.0, 0.0).map_err(kriging)?;
            }
            Ok(b)
        };
        let mut current = {
            let total = condition(&plan)?.unscaled_total_variance();
            self.objective(ep, total, &plan).unwrap_or(f64::INFINITY)
        };
        for _ in 0..MAX_PASSES {
            let mut better = false;
            for i in 0..plan.len() {
                let mut rest = plan.clone();
                let out = rest.remove(i);
                let b = condition(&rest)?;
                let total = b.unscaled_total_variance();
                let red = b.unscaled_variance_reduction();
                let mut order: Vec<usize> = (0..red.len())
                    .filter(|&k| {
                        let c = (k % nx, k / nx);
                        !ep.visited()[k] && c != out && !rest.contains(&c) && red[k] > 0.0
                    })
                    .collect();
                order.sort_by(|&a, &b| red[b].total_cmp(&red[a]).then(a.cmp(&b)));
                for &k in order.iter().take(SWAP_CANDIDATES) {
                    let mut cand = rest.clone();
                    cand.push((k % nx, k / nx));
                    let cand = shortest(ep.robot(), cand);
                    if let Some(j) = self.objective(ep, total - red[k], &cand)
                        && j < current - 1e-12 * current.abs().max(1.0)
                    {
                        plan = cand;
                        current = j;
                        better = true;
                        break;
                    }
                }
            }
            if !better {
                break;
            }
        }
        Ok(plan)
    }
}

/// Length of the open path from `start` through `cells` in order.
fn path_length(start: Cell, cells: &[Cell]) -> f64 {
    let mut at = start;
    let mut len = 0.0;
    for &c in cells {
        len += dist(at, c);
        at = c;
    }
    len
}

/// The cheapest insertion of `c` into the open path from `start` through
/// `cells`: its extra length and the index it goes in at.
fn insertion(start: Cell, cells: &[Cell], c: Cell) -> (f64, usize) {
    let mut best = (f64::INFINITY, cells.len());
    let mut prev = start;
    for (i, &next) in cells.iter().enumerate() {
        let extra = dist(prev, c) + dist(c, next) - dist(prev, next);
        if extra < best.0 {
            best = (extra, i);
        }
        prev = next;
    }
    let end = dist(prev, c);
    if end < best.0 {
        best = (end, cells.len());
    }
    best
}

/// `cells` in the order of a short open path from `start` (2-opt from the
/// nearest neighbour, then Or-opt; the given order when that is shorter).
fn shortest(start: Cell, cells: Vec<Cell>) -> Vec<Cell> {
    if cells.len() < 2 {
        return cells;
    }
    let nodes: Vec<Cell> = std::iter::once(start)
        .chain(cells.iter().copied())
        .collect();
    let n = nodes.len();
    let d: Vec<f64> = (0..n * n)
        .map(|k| dist(nodes[k / n], nodes[k % n]))
        .collect();
    let Ok(p) = ipp_tsp::Problem::new(&d, n, 0, None) else {
        return cells;
    };
    let path = ipp_tsp::or_opt(&p, ipp_tsp::two_opt(&p, ipp_tsp::nearest_neighbor(&p)));
    let solved: Vec<Cell> = path[1..].iter().map(|&i| nodes[i]).collect();
    if path_length(start, &solved) < path_length(start, &cells) {
        solved
    } else {
        cells
    }
}

impl Planner for Design {
    fn reset(&mut self, episode: &Episode<'_>, _rng: &mut StdRng) -> Result<(), PlanError> {
        let key = Design::key(episode);
        let cached = self.cache.lock().ok().and_then(|c| c.get(&key).cloned());
        self.plan = match cached {
            Some(p) => p,
            None => {
                let p = self.make(episode)?;
                if let Ok(mut c) = self.cache.lock() {
                    c.insert(key, p.clone());
                }
                p
            }
        };
        self.next = 0;
        Ok(())
    }

    fn next(
        &mut self,
        _episode: &Episode<'_>,
        _rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        let c = *self.plan.get(self.next).ok_or(PlanError::Exhausted)?;
        self.next += 1;
        Ok((c, VisitOrigin::Planned))
    }
}

/// The adaptive expected-error planner (see the [module docs](self)).
#[derive(Clone, Debug)]
pub struct ExpectedError {
    price: Option<f64>,
}

impl ExpectedError {
    /// Scores a cell by its variance reduction per cell of travel (`price`
    /// `None`) or less `price` times the travel.
    ///
    /// ```
    /// use ipp_planners::ExpectedError;
    /// assert!(ExpectedError::new(None).is_ok());
    /// assert!(ExpectedError::new(Some(f64::NAN)).is_err());
    /// ```
    pub fn new(price: Option<f64>) -> Result<Self, PlanError> {
        if let Some(p) = price {
            check_price(p)?;
        }
        Ok(ExpectedError { price })
    }
}

impl Planner for ExpectedError {
    fn next(
        &mut self,
        episode: &Episode<'_>,
        _rng: &mut StdRng,
    ) -> Result<(Cell, VisitOrigin), PlanError> {
        let (nx, _) = episode.size();
        let red = episode.variance_reduction()?;
        let robot = episode.robot();
        let mut best: Option<(f64, Cell)> = None;
        for (k, (&r, &seen)) in red.iter().zip(episode.visited()).enumerate() {
            if seen {
                continue;
            }
            let c = (k % nx, k / nx);
            let d = dist(robot, c);
            let s = match self.price {
                Some(p) => r - p * d,
                None => r / d.max(1.0),
            };
            if best.is_none_or(|(b, _)| s > b) {
                best = Some((s, c));
            }
        }
        best.map(|(_, c)| (c, VisitOrigin::Planned))
            .ok_or(PlanError::Exhausted)
    }
}
