//! `ipp-tsp`: open-path travelling salesman solvers.
//!
//! This crate's one job is ordering a handful of waypoints: given a
//! distance matrix, a fixed start node and optionally a fixed end node, find
//! a short path that visits every node once (no return to the start). The
//! planners use it for GS-TSP, where the robot is the start and the queue of
//! targets the other nodes.
//!
//! * [`held_karp`]: exact dynamic programming, `O(2^n n^2)`, up to
//!   [`HELD_KARP_MAX`] nodes;
//! * [`nearest_neighbor`]: greedy construction;
//! * [`two_opt`] and [`or_opt`]: local search to a local optimum;
//! * [`simulated_annealing`]: 2-opt moves under a cooling schedule;
//! * [`Solver`]: one of them by configuration, for callers that choose at
//!   run time. The default, 2-opt from a random start, is python-tsp's
//!   `solve_tsp_local_search` default.
//!
//! Every random choice draws from an RNG the caller passes in.
//!
//! ```
//! use ipp_tsp::{Problem, held_karp, two_opt, path_cost};
//! // Four points on a line: 0 - 1 - 2 - 3, start at 0.
//! let xs = [0.0f64, 1.0, 2.0, 3.0];
//! let d: Vec<f64> = (0..16).map(|k| (xs[k / 4] - xs[k % 4]).abs()).collect();
//! let p = Problem::new(&d, 4, 0, None).unwrap();
//! assert_eq!(held_karp(&p).unwrap(), vec![0, 1, 2, 3]);
//! let local = two_opt(&p, vec![0, 2, 1, 3]);
//! assert_eq!(path_cost(&p, &local), 3.0);
//! ```

use rand::{Rng, RngExt, seq::SliceRandom};

/// Largest problem [`held_karp`] accepts (its table has `2^(n-1) n` entries).
pub const HELD_KARP_MAX: usize = 16;

/// Errors of `ipp-tsp`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TspError {
    /// The matrix is not `n x n`.
    #[error("distance matrix has {got} entries, expected {n} x {n}")]
    Shape {
        /// Nodes.
        n: usize,
        /// Entries given.
        got: usize,
    },
    /// A distance is negative or not finite.
    #[error("distance ({i}, {j}) is {value}, expected a finite number >= 0")]
    BadDistance {
        /// Row.
        i: usize,
        /// Column.
        j: usize,
        /// The value.
        value: f64,
    },
    /// Start or end out of range, or equal.
    #[error("start {start} / end {end:?} invalid for {n} nodes")]
    Endpoints {
        /// Start.
        start: usize,
        /// End.
        end: Option<usize>,
        /// Nodes.
        n: usize,
    },
    /// Too many nodes for the exact solver.
    #[error("{n} nodes: Held-Karp takes at most {HELD_KARP_MAX}")]
    TooLarge {
        /// Nodes.
        n: usize,
    },
}

/// An open-path problem: visit all `n` nodes once, from `start`, ending at
/// `end` if given. `dist[i * n + j]` is the cost of going from `i` to `j`.
#[derive(Copy, Clone, Debug)]
pub struct Problem<'a> {
    dist: &'a [f64],
    n: usize,
    start: usize,
    end: Option<usize>,
}

impl<'a> Problem<'a> {
    /// Validates the matrix and the endpoints.
    pub fn new(
        dist: &'a [f64],
        n: usize,
        start: usize,
        end: Option<usize>,
    ) -> Result<Self, TspError> {
        if n.checked_mul(n) != Some(dist.len()) {
            return Err(TspError::Shape { n, got: dist.len() });
        }
        if let Some(k) = dist.iter().position(|d| !d.is_finite() || *d < 0.0) {
            return Err(TspError::BadDistance {
                i: k / n,
                j: k % n,
                value: dist[k],
            });
        }
        if start >= n || end.is_some_and(|e| e >= n || e == start) {
            return Err(TspError::Endpoints { start, end, n });
        }
        Ok(Problem {
            dist,
            n,
            start,
            end,
        })
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a problem has its start node.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The start node.
    pub fn start(&self) -> usize {
        self.start
    }

    /// The fixed end node, if any.
    pub fn end(&self) -> Option<usize> {
        self.end
    }

    #[inline]
    fn d(&self, i: usize, j: usize) -> f64 {
        self.dist[i * self.n + j]
    }

    /// Positions of the path that local search may move: all but the start
    /// and a fixed end.
    fn movable(&self) -> std::ops::Range<usize> {
        1..self.n - usize::from(self.end.is_some())
    }
}

/// Cost of a path (sum of consecutive distances; no return).
pub fn path_cost(p: &Problem<'_>, path: &[usize]) -> f64 {
    path.windows(2).map(|w| p.d(w[0], w[1])).sum()
}

/// Checks that `path` is a valid solution of `p`.
pub fn is_valid(p: &Problem<'_>, path: &[usize]) -> bool {
    let mut seen = vec![false; p.n];
    path.len() == p.n
        && path[0] == p.start
        && p.end.is_none_or(|e| path[p.n - 1] == e)
        && path
            .iter()
            .all(|&v| v < p.n && !std::mem::replace(&mut seen[v], true))
}

/// A uniformly random valid path.
pub fn random_path(p: &Problem<'_>, rng: &mut impl Rng) -> Vec<usize> {
    let mut middle: Vec<usize> = (0..p.n)
        .filter(|&v| v != p.start && Some(v) != p.end)
        .collect();
    middle.shuffle(rng);
    let mut path = vec![p.start];
    path.extend(middle);
    path.extend(p.end);
    path
}

/// Exact solution by Held-Karp dynamic programming (ties broken toward the
/// lower node index, so the result is deterministic).
pub fn held_karp(p: &Problem<'_>) -> Result<Vec<usize>, TspError> {
    let n = p.n;
    if n > HELD_KARP_MAX {
        return Err(TspError::TooLarge { n });
    }
    if n == 1 {
        return Ok(vec![p.start]);
    }
    // Nodes other than the start, indexed 0..m.
    let others: Vec<usize> = (0..n).filter(|&v| v != p.start).collect();
    let m = others.len();
    let full = (1usize << m) - 1;
    let mut cost = vec![f64::INFINITY; (1 << m) * m];
    let mut parent = vec![usize::MAX; (1 << m) * m];
    for (k, &v) in others.iter().enumerate() {
        cost[(1 << k) * m + k] = p.d(p.start, v);
    }
    for set in 1..=full {
        for last in 0..m {
            if set & (1 << last) == 0 {
                continue;
            }
            let c = cost[set * m + last];
            if !c.is_finite() {
                continue;
            }
            // A fixed end may only be added last.
            for next in 0..m {
                if set & (1 << next) != 0 {
                    continue;
                }
                let nset = set | (1 << next);
                if p.end == Some(others[next]) && nset != full {
                    continue;
                }
                let nc = c + p.d(others[last], others[next]);
                if nc < cost[nset * m + next] {
                    cost[nset * m + next] = nc;
                    parent[nset * m + next] = last;
                }
            }
        }
    }
    let mut last = match p.end {
        Some(e) => others.iter().position(|&v| v == e).unwrap_or(0),
        None => {
            let mut best = 0;
            for k in 1..m {
                if cost[full * m + k] < cost[full * m + best] {
                    best = k;
                }
            }
            best
        }
    };
    let mut rev = Vec::with_capacity(n);
    let mut set = full;
    while last != usize::MAX {
        rev.push(others[last]);
        let prev = parent[set * m + last];
        set &= !(1 << last);
        last = prev;
    }
    rev.push(p.start);
    rev.reverse();
    Ok(rev)
}

/// Greedy: from the start, always the nearest unvisited node (the fixed end
/// last); ties toward the lower index.
pub fn nearest_neighbor(p: &Problem<'_>) -> Vec<usize> {
    let mut left: Vec<usize> = (0..p.n)
        .filter(|&v| v != p.start && Some(v) != p.end)
        .collect();
    let mut path = vec![p.start];
    while !left.is_empty() {
        let cur = path[path.len() - 1];
        let mut best = 0;
        for k in 1..left.len() {
            if p.d(cur, left[k]) < p.d(cur, left[best]) {
                best = k;
            }
        }
        path.push(left.remove(best));
    }
    path.extend(p.end);
    path
}

/// Cost change of reversing `path[i..=j]`.
fn two_opt_delta(p: &Problem<'_>, path: &[usize], i: usize, j: usize) -> f64 {
    let (a, b) = (path[i - 1], path[i]);
    let c = path[j];
    let removed_in = p.d(a, b);
    let added_in = p.d(a, c);
    if j + 1 < path.len() {
        let d = path[j + 1];
        added_in + p.d(b, d) - removed_in - p.d(c, d)
    } else {
        added_in - removed_in
    }
}

/// 2-opt local search from `initial` (a valid path): reverses segments
/// while that shortens the path (first improvement, scanning in order).
pub fn two_opt(p: &Problem<'_>, initial: Vec<usize>) -> Vec<usize> {
    let mut path = initial;
    let r = p.movable();
    let mut improved = true;
    while improved {
        improved = false;
        for i in r.clone() {
            for j in i + 1..r.end {
                if two_opt_delta(p, &path, i, j) < -1e-12 {
                    path[i..=j].reverse();
                    improved = true;
                }
            }
        }
    }
    path
}

/// Or-opt local search: moves segments of 1 to 3 consecutive nodes (either
/// way round) to a better place, while that shortens the path (first
/// improvement). Moves are scored by their cost change and applied in
/// place, so the scan allocates nothing.
pub fn or_opt(p: &Problem<'_>, initial: Vec<usize>) -> Vec<usize> {
    let mut path = initial;
    let n = path.len();
    let r = p.movable();
    let mut improved = true;
    while improved {
        improved = false;
        'scan: for len in 1..=3usize {
            for i in r.clone() {
                let j = i + len; // segment is path[i..j]
                if j > r.end {
                    break;
                }
                let (a, s0, s1) = (path[i - 1], path[i], path[j - 1]);
                let b = (j < n).then(|| path[j]);
                let removed =
                    p.d(a, s0) + b.map_or(0.0, |b| p.d(s1, b)) - b.map_or(0.0, |b| p.d(a, b));
                // Insert after path[k], k outside the segment and not i - 1;
                // never after a fixed end.
                let last_k = n - 1 - usize::from(p.end.is_some());
                for k in (0..=last_k).filter(|&k| k + 1 < i || k >= j) {
                    let u = path[k];
                    let v = (k + 1 < n).then(|| path[k + 1]);
                    for rev in [false, true] {
                        let (f, l) = if rev { (s1, s0) } else { (s0, s1) };
                        let added =
                            p.d(u, f) + v.map_or(0.0, |v| p.d(l, v)) - v.map_or(0.0, |v| p.d(u, v));
                        if added - removed < -1e-12 {
                            if k >= j {
                                path[i..=k].rotate_left(len);
                                if rev {
                                    path[k + 1 - len..=k].reverse();
                                }
                            } else {
                                path[k + 1..j].rotate_right(len);
                                if rev {
                                    path[k + 1..k + 1 + len].reverse();
                                }
                            }
                            improved = true;
                            break 'scan;
                        }
                    }
                }
            }
        }
    }
    path
}

/// Simulated annealing settings.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Annealing {
    /// Starting temperature, as a fraction of the initial path's mean edge.
    pub t0: f64,
    /// Multiplicative cooling per step.
    pub cooling: f64,
    /// Steps.
    pub steps: usize,
}

impl Default for Annealing {
    /// `t0 = 1`, `cooling = 0.995`, `steps = 2000`.
    fn default() -> Self {
        Annealing {
            t0: 1.0,
            cooling: 0.995,
            steps: 2000,
        }
    }
}

/// Simulated annealing with random 2-opt moves from `initial`; returns the
/// best path seen, polished by [`two_opt`].
pub fn simulated_annealing(
    p: &Problem<'_>,
    initial: Vec<usize>,
    a: Annealing,
    rng: &mut impl Rng,
) -> Vec<usize> {
    let r = p.movable();
    if r.end <= r.start + 1 {
        return initial;
    }
    let mut path = initial;
    let mut cost = path_cost(p, &path);
    let mut best = path.clone();
    let mut best_cost = cost;
    let mut t = a.t0 * cost / (p.n - 1).max(1) as f64;
    for _ in 0..a.steps {
        let i = rng.random_range(r.clone());
        let j = rng.random_range(r.clone());
        let (i, j) = if i < j { (i, j) } else { (j, i) };
        if i == j {
            continue;
        }
        let delta = two_opt_delta(p, &path, i, j);
        if delta < 0.0 || (t > 0.0 && rng.random::<f64>() < (-delta / t).exp()) {
            path[i..=j].reverse();
            cost += delta;
            if cost < best_cost - 1e-12 {
                best_cost = cost;
                best.clone_from(&path);
            }
        }
        t *= a.cooling;
    }
    two_opt(p, best)
}

/// A solver chosen by configuration.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub enum Solver {
    /// Held-Karp (falls back to 2-opt from nearest neighbour above
    /// [`HELD_KARP_MAX`] nodes).
    Exact,
    /// Nearest neighbour only.
    NearestNeighbor,
    /// 2-opt from a random path (python-tsp's default).
    #[default]
    TwoOpt,
    /// 2-opt from nearest neighbour, then Or-opt.
    OrOpt,
    /// Simulated annealing from a random path.
    Annealing(Annealing),
}

impl Solver {
    /// Solves `p`, drawing any random choice from `rng`.
    pub fn solve(&self, p: &Problem<'_>, rng: &mut impl Rng) -> Vec<usize> {
        match *self {
            Solver::Exact => held_karp(p).unwrap_or_else(|_| two_opt(p, nearest_neighbor(p))),
            Solver::NearestNeighbor => nearest_neighbor(p),
            Solver::TwoOpt => {
                let start = random_path(p, rng);
                two_opt(p, start)
            }
            Solver::OrOpt => or_opt(p, two_opt(p, nearest_neighbor(p))),
            Solver::Annealing(a) => {
                let start = random_path(p, rng);
                simulated_annealing(p, start, a, rng)
            }
        }
    }
}
