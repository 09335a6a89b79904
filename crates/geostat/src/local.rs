//! Local (moving-window) kriging: each target is kriged from its `k`
//! nearest samples only, PyKrige's `n_closest_points` (backend `"loop"`).
//!
//! The samples go into an R*-tree (`rstar`) once. For a target, the `k`
//! nearest samples (in the anisotropy's space; ties in distance broken by
//! the lower sample index) form a `(k + 1) x (k + 1)` kriging system built
//! from their pair distances, as PyKrige builds it, factored by LU with
//! partial pivoting (LAPACK's `getrf` rule, as PyKrige's `scipy.linalg.solve`)
//! and solved for the target's right-hand side. A target whose
//! neighbourhood is the one of the target before it (neighbouring grid
//! nodes often share theirs) reuses that factorization, and a new
//! neighbourhood reuses the variogram values of the pairs it shares with
//! the last one: the same numbers as computing them again, so a target's
//! result does not depend on the targets solved before it.
//!
//! The small LU is written here rather than taken from faer: at k = 20,
//! faer's general LU (one matrix product per column, with its dispatch)
//! spent more time than the rest of the prediction together.
//!
//! Memory is the tree and one small system per thread: no `n x n` matrix is
//! ever formed, so local kriging scales to samples that global kriging
//! (an `(n + 1)^2` system) cannot hold.

use rstar::RTree;
use rstar::primitives::GeomWithData;

use crate::kriging::EXACT_EPS;
use crate::variogram::Variogram;

type Node = GeomWithData<[f64; 2], usize>;

/// Targets per block of a parallel local prediction.
pub(crate) const LOCAL_BLOCK: usize = 512;

/// The samples of a local model, indexed.
#[derive(Clone)]
pub(crate) struct Local {
    tree: RTree<Node>,
    /// Sample coordinates (the anisotropy's space) and values.
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    k: usize,
}

impl std::fmt::Debug for Local {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Local {{ samples: {}, k: {} }}", self.xs.len(), self.k)
    }
}

/// The first pair of samples within [`EXACT_EPS`] of each other (lowest
/// `i`, then lowest `j > i`, as the global check finds it), found with
/// the tree.
fn first_duplicate(tree: &RTree<Node>, xs: &[f64], ys: &[f64]) -> Option<(usize, usize)> {
    // A slightly wider search; the test itself is the global one.
    let r2 = (2.0 * EXACT_EPS).powi(2);
    (0..xs.len()).find_map(|i| {
        tree.locate_within_distance([xs[i], ys[i]], r2)
            .map(|p| p.data)
            .filter(|&j| {
                j > i && ((xs[i] - xs[j]).powi(2) + (ys[i] - ys[j]).powi(2)).sqrt() <= EXACT_EPS
            })
            .min()
            .map(|j| (i, j))
    })
}

impl Local {
    /// Indexes the samples (already in the anisotropy's space); `Err` with
    /// the first duplicate pair.
    pub(crate) fn new(
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        k: usize,
    ) -> Result<Self, (usize, usize)> {
        let nodes: Vec<Node> = xs
            .iter()
            .zip(ys)
            .enumerate()
            .map(|(i, (&x, &y))| GeomWithData::new([x, y], i))
            .collect();
        let tree = RTree::bulk_load(nodes);
        if let Some(pair) = first_duplicate(&tree, xs, ys) {
            return Err(pair);
        }
        Ok(Local {
            tree,
            xs: xs.to_vec(),
            ys: ys.to_vec(),
            zs: zs.to_vec(),
            k,
        })
    }

    /// The number of neighbours per target.
    pub(crate) fn k(&self) -> usize {
        self.k
    }

    /// Multiply-adds of one target's factorization, for the decision to
    /// split a prediction over threads.
    pub(crate) fn work_per_target(&self) -> usize {
        (self.k + 1).pow(3) / 3
    }
}

/// One thread's buffers for local solves, allocated once per call or block.
pub(crate) struct LocalScratch {
    cand: Vec<(f64, usize)>,
    /// The previous target and its `k`-th neighbour's distance.
    last: Option<(f64, f64, f64)>,
    /// The current neighbourhood, ascending sample indices.
    idx: Vec<usize>,
    /// The neighbourhood whose system `gam` and `lu` hold (empty: none).
    factored: Vec<usize>,
    /// `-gamma` between the samples of `factored`, `k x k` row-major.
    gam: Vec<f64>,
    /// The next `gam`, and where each new neighbour sat in `factored`.
    gam_next: Vec<f64>,
    pos: Vec<usize>,
    singular: bool,
    /// LU factors of the `(k + 1)^2` system, row-major, and its pivots.
    lu: Vec<f64>,
    piv: Vec<usize>,
    /// The right-hand side, and the solution.
    b: Vec<f64>,
    x: Vec<f64>,
}

impl LocalScratch {
    pub(crate) fn new(k: usize) -> Self {
        let n1 = k + 1;
        LocalScratch {
            cand: Vec::with_capacity(4 * k),
            last: None,
            idx: Vec::with_capacity(k),
            factored: Vec::with_capacity(k),
            gam: vec![0.0; k * k],
            gam_next: vec![0.0; k * k],
            pos: vec![0; k],
            singular: false,
            lu: vec![0.0; n1 * n1],
            piv: vec![0; n1],
            b: vec![0.0; n1],
            x: vec![0.0; n1],
        }
    }
}

/// LU with partial pivoting of the `n x n` row-major `a`, in place (unit
/// lower `L` below the diagonal, `U` on and above it), row `c` swapped
/// with `piv[c]` at step `c`; the first pivot column of largest magnitude
/// wins, as in LAPACK. `false` when a pivot is at most `tol` (or NaN).
#[inline(always)]
fn lu_in_place(a: &mut [f64], n: usize, piv: &mut [usize], tol: f64) -> bool {
    for c in 0..n {
        let mut p = c;
        let mut m = a[c * n + c].abs();
        for r in c + 1..n {
            let v = a[r * n + c].abs();
            if v > m {
                m = v;
                p = r;
            }
        }
        piv[c] = p;
        if p != c {
            let (top, bottom) = a.split_at_mut(p * n);
            top[c * n..c * n + n].swap_with_slice(&mut bottom[..n]);
        }
        let d = a[c * n + c];
        if d.is_nan() || d.abs() <= tol {
            return false;
        }
        let inv = 1.0 / d;
        let (head, tail) = a.split_at_mut((c + 1) * n);
        let pivot_row = &head[c * n + c + 1..c * n + n];
        for row in tail.chunks_exact_mut(n) {
            let l = row[c] * inv;
            row[c] = l;
            if l != 0.0 {
                for (x, &u) in row[c + 1..].iter_mut().zip(pivot_row) {
                    *x -= l * u;
                }
            }
        }
    }
    true
}

/// Solves `A x = b` with [`lu_in_place`]'s factors; `x` holds `b` on
/// entry.
#[inline(always)]
fn lu_solve(a: &[f64], n: usize, piv: &[usize], x: &mut [f64]) {
    for c in 0..n {
        x.swap(c, piv[c]);
    }
    for r in 1..n {
        let row = &a[r * n..r * n + r];
        let s: f64 = row.iter().zip(&x[..r]).map(|(l, v)| l * v).sum();
        x[r] -= s;
    }
    for r in (0..n).rev() {
        let row = &a[r * n + r + 1..r * n + n];
        let s: f64 = row.iter().zip(&x[r + 1..n]).map(|(u, v)| u * v).sum();
        x[r] = (x[r] - s) / a[r * n + r];
    }
}

impl Local {
    /// The `k` nearest samples of `(tx, ty)` into `s.idx`, ascending: the
    /// `k` smallest by (squared distance, index). Near the previous target
    /// (a step below its `k`-th distance, as along a grid row) the search
    /// is a radius query: the previous `k` neighbours lie within that
    /// distance plus the step, so the ball holds the `k` nearest and all
    /// their ties, and the choice is the one the nearest-first search makes.
    fn neighbours(&self, tx: f64, ty: f64, s: &mut LocalScratch) {
        let k = self.k;
        s.cand.clear();
        let warm = s.last.and_then(|(px, py, dk)| {
            let step = (tx - px).hypot(ty - py);
            (step <= dk).then_some((dk + step) * (1.0 + 1e-9))
        });
        match warm {
            Some(r) => {
                for p in self.tree.locate_within_distance([tx, ty], r * r) {
                    let j = p.data;
                    let d2 = (tx - self.xs[j]).powi(2) + (ty - self.ys[j]).powi(2);
                    s.cand.push((d2, j));
                }
            }
            None => {
                let mut last = f64::NEG_INFINITY;
                for (p, d2) in self.tree.nearest_neighbor_iter_with_distance_2([tx, ty]) {
                    // Past k, only ties with the k-th distance may enter.
                    if s.cand.len() >= k && d2 > last {
                        break;
                    }
                    last = d2;
                    s.cand.push((d2, p.data));
                }
            }
        }
        let by = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        if s.cand.len() > k {
            s.cand.select_nth_unstable_by(k - 1, by);
            s.cand.truncate(k);
        }
        let dk = s.cand.iter().fold(0.0f64, |m, c| m.max(c.0)).sqrt();
        s.last = Some((tx, ty, dk));
        s.idx.clear();
        s.idx.extend(s.cand.iter().map(|c| c.1));
        s.idx.sort_unstable();
    }

    /// Builds and factors the system of the neighbourhood `s.idx`,
    /// taking `-gamma` of the pairs it shares with `s.factored` from
    /// `s.gam`.
    #[inline(always)]
    fn factor(&self, v: &Variogram, s: &mut LocalScratch) {
        let k = self.k;
        let n1 = k + 1;
        // Where each new neighbour sat in the last neighbourhood (both
        // ascending), or usize::MAX.
        let mut o = 0;
        for a in 0..k {
            while o < s.factored.len() && s.factored[o] < s.idx[a] {
                o += 1;
            }
            s.pos[a] = if o < s.factored.len() && s.factored[o] == s.idx[a] {
                o
            } else {
                usize::MAX
            };
        }
        // The largest entry, for the singularity threshold (the border's
        // ones at least).
        let mut scale = 1.0f64;
        for a in 0..k {
            let (ia, pa) = (s.idx[a], s.pos[a]);
            s.gam_next[a * k + a] = 0.0;
            for b in a + 1..k {
                let (ib, pb) = (s.idx[b], s.pos[b]);
                let g = if pa != usize::MAX && pb != usize::MAX {
                    s.gam[pa * k + pb]
                } else {
                    let d = ((self.xs[ia] - self.xs[ib]).powi(2)
                        + (self.ys[ia] - self.ys[ib]).powi(2))
                    .sqrt();
                    -v.gamma(d)
                };
                scale = scale.max(g.abs());
                s.gam_next[a * k + b] = g;
                s.gam_next[b * k + a] = g;
            }
        }
        std::mem::swap(&mut s.gam, &mut s.gam_next);
        for a in 0..k {
            s.lu[a * n1..a * n1 + k].copy_from_slice(&s.gam[a * k..a * k + k]);
            s.lu[a * n1 + k] = 1.0;
        }
        s.lu[k * n1..k * n1 + k].fill(1.0);
        s.lu[k * n1 + k] = 0.0;
        // The global system's test: a pivot at rounding level is singular.
        let tol = n1 as f64 * f64::EPSILON * scale;
        s.singular = !lu_in_place(&mut s.lu, n1, &mut s.piv, tol);
        s.factored.clear();
        s.factored.extend_from_slice(&s.idx);
    }

    /// Mean and variance at `(tx, ty)` (in the anisotropy's space); NaN
    /// for both when the neighbourhood's system is singular.
    #[inline(always)]
    pub(crate) fn predict(
        &self,
        v: &Variogram,
        exact: bool,
        tx: f64,
        ty: f64,
        s: &mut LocalScratch,
    ) -> (f64, f64) {
        self.neighbours(tx, ty, s);
        if s.factored != s.idx {
            self.factor(v, s);
        }
        if s.singular {
            return (f64::NAN, f64::NAN);
        }
        let k = self.k;
        for a in 0..k {
            let j = s.idx[a];
            let d = ((tx - self.xs[j]).powi(2) + (ty - self.ys[j]).powi(2)).sqrt();
            s.b[a] = if exact && d <= EXACT_EPS {
                0.0
            } else {
                -v.gamma(d)
            };
        }
        s.b[k] = 1.0;
        s.x.copy_from_slice(&s.b);
        lu_solve(&s.lu, k + 1, &s.piv, &mut s.x);
        let (mut mean, mut var) = (0.0, 0.0);
        for a in 0..k {
            mean += s.x[a] * self.zs[s.idx[a]];
            var -= s.x[a] * s.b[a];
        }
        var -= s.x[k];
        if !(mean.is_finite() && var.is_finite()) {
            return (f64::NAN, f64::NAN);
        }
        (mean, var)
    }

    /// The weights at `(tx, ty)` over all samples (0 outside the
    /// neighbourhood) and the Lagrange multiplier; `None` when singular.
    pub(crate) fn weights(
        &self,
        v: &Variogram,
        exact: bool,
        tx: f64,
        ty: f64,
    ) -> Option<(Vec<f64>, f64)> {
        let mut s = LocalScratch::new(self.k);
        self.predict(v, exact, tx, ty, &mut s);
        if s.singular {
            return None;
        }
        let mut w = vec![0.0; self.xs.len()];
        for a in 0..self.k {
            w[s.idx[a]] = s.x[a];
        }
        Some((w, s.x[self.k]))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::OrdinaryKriging;

    /// With every sample a neighbour (k = n, which the public options send
    /// to the global path), the local solve is global kriging, to rounding.
    #[test]
    fn all_samples_as_neighbours_is_global_kriging() {
        let n = 25;
        let xs: Vec<f64> = (0..n).map(|i| ((i * 7) % 11) as f64 * 1.7 + 0.3).collect();
        let ys: Vec<f64> = (0..n).map(|i| ((i * 5) % 13) as f64 * 1.1 + 0.7).collect();
        let zs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.61).cos()).collect();
        for v in [
            Variogram::Spherical {
                psill: 1.0,
                range: 9.0,
                nugget: 0.05,
            },
            Variogram::Gaussian {
                psill: 1.0,
                range: 6.0,
                nugget: 0.01,
            },
            Variogram::Power {
                scale: 0.4,
                exponent: 1.3,
                nugget: 0.0,
            },
        ] {
            let global = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap();
            let local = Local::new(&xs, &ys, &zs, n).unwrap();
            let mut s = LocalScratch::new(n);
            for t in 0..200 {
                let (tx, ty) = ((t % 20) as f64 * 0.9, (t / 20) as f64 * 1.4);
                let (m, var) = local.predict(&v, true, tx, ty, &mut s);
                let p = global.predict(tx, ty).unwrap();
                assert!(
                    (m - p.mean).abs() <= 1e-9,
                    "{v:?} at {t}: {m} vs {}",
                    p.mean
                );
                assert!((var - p.variance).abs() <= 1e-9, "{v:?} at {t}");
            }
        }
    }

    /// The small LU solves what faer's does.
    #[test]
    fn small_lu_agrees_with_faer() {
        let n = 9;
        let mut a = vec![0.0; n * n];
        for r in 0..n {
            for c in 0..n {
                a[r * n + c] =
                    ((r * 31 + c * 17) % 23) as f64 - 11.0 + if r == c { 0.0 } else { 0.5 };
            }
        }
        let b: Vec<f64> = (0..n).map(|i| i as f64 - 3.5).collect();
        use faer::linalg::solvers::Solve;
        let m = faer::Mat::<f64>::from_fn(n, n, |r, c| a[r * n + c]);
        let want = m
            .partial_piv_lu()
            .solve(faer::Mat::<f64>::from_fn(n, 1, |r, _| b[r]));
        let mut piv = vec![0; n];
        assert!(lu_in_place(&mut a, n, &mut piv, 1e-12));
        let mut x = b.clone();
        lu_solve(&a, n, &piv, &mut x);
        for r in 0..n {
            assert!((x[r] - want[(r, 0)]).abs() <= 1e-10, "row {r}");
        }
    }
}
