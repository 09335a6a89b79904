//! Local (moving-window) kriging: each target is kriged from its `k`
//! nearest samples only, PyKrige's `n_closest_points` (backend `"loop"`).
//!
//! The samples go into an R*-tree (`rstar`) once. For a target, the `k`
//! nearest samples (in the anisotropy's space; ties in distance broken by
//! the lower sample index) form the `(k + 1) x (k + 1)` kriging system of
//! their pair distances, as PyKrige builds it. For a model with a sill
//! (spherical, exponential, gaussian) it is solved in the equivalent
//! covariance form, `C = sill - Gamma` factored by Cholesky, one triangular
//! solve per target (below); for linear and power
//! models, or where that Cholesky fails, by LU with partial pivoting of the
//! kriging system itself (LAPACK's `getrf` rule, as PyKrige's
//! `scipy.linalg.solve`). Both agree with PyKrige to 1e-9 on the fixtures.
//!
//! The covariance form: with `K = -Gamma`, the kriging equations
//! `K w + mu 1 = b`, `1^T w = 1` are, adding `c 1 (1^T w) = c 1` to the
//! first, `C w + mu 1 = beta` with `C = K + c 1 1^T` (`c` the sill) and
//! `beta = b + c 1`. With `C = L L^T`, `y = L^-1 beta`, `u = L^-1 1`,
//! `zeta = L^-1 z` (the last two once per neighbourhood):
//! `mu = (u.y - 1) / u.u`, mean `= zeta.y - mu zeta.u`, variance
//! `= -(w.b + mu) = c - y.y + mu (u.y) - mu`.
//!
//! Reuse: a target whose neighbourhood is the one of the target before it,
//! or (on a grid) of the node above it, reuses that factorization, and a
//! new neighbourhood reuses the variogram values of the pairs it shares
//! with the last one. Reused numbers are the ones computing them again
//! gives, so a target's result does not depend on the targets, block or
//! thread before it. The neighbour search near the previous target is a
//! radius query bounded by the previous `k`-th distance plus the step.
//!
//! The small factorizations are written here rather than taken from faer:
//! at k = 20, faer's general LU (one matrix product per column, with its
//! dispatch) cost more than the rest of the prediction together.
//!
//! Memory is the tree and one small system per thread: no `n x n` matrix is
//! ever formed, so local kriging scales to samples that global kriging
//! (an `(n + 1)^2` system) cannot hold.

use rstar::RTree;
use rstar::primitives::GeomWithData;

use crate::options::EXACT_EPS;
use crate::variogram::Variogram;

type Node = GeomWithData<[f64; 2], usize>;

/// Targets per block of a parallel local prediction (rounded up to whole
/// rows on a grid, so that a node finds the one above it in its block).
pub(crate) const LOCAL_BLOCK: usize = 2048;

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

/// A factored neighbourhood system.
struct Slot {
    /// Its neighbourhood, ascending (empty: unused).
    idx: Vec<usize>,
    singular: bool,
    /// `Some(sill)`: `lu` holds the Cholesky factor `L` (`k x k`,
    /// row-major) of the covariance `C = sill - Gamma` (see
    /// [`Local::predict`]); `None`: the LU factors of the `(k + 1)^2`
    /// kriging system, row-major, with its pivots `piv`.
    chol: Option<f64>,
    lu: Vec<f64>,
    piv: Vec<usize>,
    /// With `chol`: `u = L^-1 1`, `zeta = L^-1 z`, `u . u` and `zeta . u`.
    u: Vec<f64>,
    zeta: Vec<f64>,
    /// With `chol`: the reciprocals of `L`'s diagonal.
    dinv: Vec<f64>,
    uu: f64,
    zu: f64,
}

/// One thread's buffers for local solves, allocated once per call or block.
pub(crate) struct LocalScratch {
    cand: Vec<(f64, usize)>,
    /// The previous target and its `k`-th neighbour's distance.
    last: Option<(f64, f64, f64)>,
    /// The current neighbourhood, ascending sample indices.
    idx: Vec<usize>,
    /// The neighbourhood whose `-gamma` values `gam` holds.
    gam_set: Vec<usize>,
    gam: Vec<f64>,
    /// The next `gam`, and where each new neighbour sat in `gam_set`.
    gam_next: Vec<f64>,
    pos: Vec<usize>,
    /// Factored systems: a ring, `cur` the one in use; on a grid, `above[i]`
    /// the slot used at column `i` of the row before (a ring one row wide
    /// keeps it alive until it is read).
    slots: Vec<Slot>,
    cur: usize,
    next: usize,
    above: Vec<usize>,
    /// The right-hand side, and the solution.
    b: Vec<f64>,
    x: Vec<f64>,
}

impl LocalScratch {
    /// Buffers for `k` neighbours, targets on grid rows of `row` nodes (1
    /// for scattered targets).
    pub(crate) fn new(k: usize, row: usize) -> Self {
        let n1 = k + 1;
        let slot = || Slot {
            idx: Vec::with_capacity(k),
            singular: false,
            chol: None,
            lu: vec![0.0; n1 * n1],
            piv: vec![0; n1],
            u: vec![0.0; k],
            zeta: vec![0.0; k],
            dinv: vec![0.0; k],
            uu: 0.0,
            zu: 0.0,
        };
        let count = if row > 1 { row + 2 } else { 1 };
        LocalScratch {
            cand: Vec::with_capacity(4 * k),
            last: None,
            idx: Vec::with_capacity(k),
            gam_set: Vec::with_capacity(k),
            gam: vec![0.0; k * k],
            gam_next: vec![0.0; k * k],
            pos: vec![0; k],
            slots: (0..count).map(|_| slot()).collect(),
            cur: 0,
            next: 0,
            above: vec![usize::MAX; if row > 1 { row } else { 0 }],
            b: vec![0.0; n1],
            x: vec![0.0; n1],
        }
    }
}

/// Cholesky `A = L L^T` of the `n x n` symmetric row-major `a` (lower
/// triangle read), `L` written over it and the reciprocals of its diagonal
/// into `dinv` (multiplications instead of divisions in the solves);
/// `false` when a pivot is at most `tol` (not positive definite at working
/// precision).
#[inline(always)]
fn cholesky_in_place(a: &mut [f64], n: usize, dinv: &mut [f64], tol: f64) -> bool {
    for j in 0..n {
        let (head, tail) = a.split_at_mut(j * n);
        let row_j = &mut tail[..n];
        for i in 0..j {
            let row_i = &head[i * n..i * n + i];
            let s: f64 = row_i.iter().zip(&row_j[..i]).map(|(x, y)| x * y).sum();
            row_j[i] = (row_j[i] - s) * dinv[i];
        }
        let d = row_j[j] - row_j[..j].iter().map(|x| x * x).sum::<f64>();
        if d.is_nan() || d <= tol {
            return false;
        }
        row_j[j] = d.sqrt();
        dinv[j] = 1.0 / row_j[j];
    }
    true
}

/// `x = L^-1 x` for [`cholesky_in_place`]'s `L` and `dinv`.
#[inline(always)]
fn forward_in_place(l: &[f64], dinv: &[f64], n: usize, x: &mut [f64]) {
    for r in 0..n {
        let s: f64 = l[r * n..r * n + r]
            .iter()
            .zip(&x[..r])
            .map(|(a, b)| a * b)
            .sum();
        x[r] = (x[r] - s) * dinv[r];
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

    /// Builds and factors the system of the neighbourhood `s.idx` into the
    /// next slot (made current), taking `-gamma` of the pairs it shares
    /// with `s.gam_set` from `s.gam`.
    // Long: a numeric kernel, the neighbourhood's system built from reused pairs and factored by a small LU in place.
    #[inline(always)]
    fn factor(&self, v: &Variogram, s: &mut LocalScratch) {
        let k = self.k;
        let n1 = k + 1;
        // Where each new neighbour sat in the last neighbourhood (both
        // ascending), or usize::MAX.
        let mut o = 0;
        for a in 0..k {
            while o < s.gam_set.len() && s.gam_set[o] < s.idx[a] {
                o += 1;
            }
            s.pos[a] = if o < s.gam_set.len() && s.gam_set[o] == s.idx[a] {
                o
            } else {
                usize::MAX
            };
        }
        // The lower triangle of -Gamma (both orders ascending, so a pair
        // of the last neighbourhood stays below the diagonal), and its
        // largest entry for the singularity threshold (the border's ones
        // at least).
        let mut scale = 1.0f64;
        for a in 0..k {
            let (ia, pa) = (s.idx[a], s.pos[a]);
            let (xa, ya) = (self.xs[ia], self.ys[ia]);
            let row = &mut s.gam_next[a * k..a * k + a];
            if pa == usize::MAX {
                for (b, g) in row.iter_mut().enumerate() {
                    let ib = s.idx[b];
                    let d = ((xa - self.xs[ib]).powi(2) + (ya - self.ys[ib]).powi(2)).sqrt();
                    *g = -v.gamma(d);
                }
            } else {
                for (b, g) in row.iter_mut().enumerate() {
                    let pb = s.pos[b];
                    *g = if pb != usize::MAX {
                        s.gam[pa * k + pb]
                    } else {
                        let ib = s.idx[b];
                        let d = ((xa - self.xs[ib]).powi(2) + (ya - self.ys[ib]).powi(2)).sqrt();
                        -v.gamma(d)
                    };
                }
            }
            scale = row.iter().fold(scale, |m, g| m.max(g.abs()));
        }
        std::mem::swap(&mut s.gam, &mut s.gam_next);
        s.gam_set.clear();
        s.gam_set.extend_from_slice(&s.idx);
        s.cur = s.next;
        s.next = (s.next + 1) % s.slots.len();
        let slot = &mut s.slots[s.cur];
        slot.idx.clear();
        slot.idx.extend_from_slice(&s.idx);
        // A model with a sill: the covariance form, positive definite for
        // these models at distinct points, by Cholesky (half the LU's work,
        // and one triangular solve per target); the LU of the kriging
        // system where it fails.
        if let Some(c) = v.sill().filter(|&c| c > 0.0) {
            for a in 0..k {
                for b in 0..a {
                    slot.lu[a * k + b] = c + s.gam[a * k + b];
                }
                slot.lu[a * k + a] = c;
            }
            let tol = k as f64 * f64::EPSILON * c;
            if cholesky_in_place(&mut slot.lu[..k * k], k, &mut slot.dinv, tol) {
                let l = &slot.lu[..k * k];
                slot.u.fill(1.0);
                forward_in_place(l, &slot.dinv, k, &mut slot.u);
                for a in 0..k {
                    slot.zeta[a] = self.zs[s.idx[a]];
                }
                forward_in_place(l, &slot.dinv, k, &mut slot.zeta);
                slot.uu = slot.u.iter().map(|x| x * x).sum();
                slot.zu = slot.zeta.iter().zip(&slot.u).map(|(a, b)| a * b).sum();
                slot.chol = Some(c);
                slot.singular = !(slot.uu.is_finite() && slot.uu > 0.0);
                return;
            }
        }
        slot.chol = None;
        for a in 0..k {
            for b in 0..a {
                let g = s.gam[a * k + b];
                slot.lu[a * n1 + b] = g;
                slot.lu[b * n1 + a] = g;
            }
            slot.lu[a * n1 + a] = 0.0;
            slot.lu[a * n1 + k] = 1.0;
        }
        slot.lu[k * n1..k * n1 + k].fill(1.0);
        slot.lu[k * n1 + k] = 0.0;
        // The global system's test: a pivot at rounding level is singular.
        let tol = n1 as f64 * f64::EPSILON * scale;
        slot.singular = !lu_in_place(&mut slot.lu, n1, &mut slot.piv, tol);
    }

    /// Mean and variance at `(tx, ty)` (in the anisotropy's space), at
    /// column `col` of a grid row when on a grid (its neighbourhood may be
    /// the one of the node above); NaN for both when the neighbourhood's
    /// system is singular.
    #[inline(always)]
    pub(crate) fn predict(
        &self,
        v: &Variogram,
        exact: bool,
        (tx, ty): (f64, f64),
        col: Option<usize>,
        s: &mut LocalScratch,
    ) -> (f64, f64) {
        self.neighbours(tx, ty, s);
        if s.slots[s.cur].idx != s.idx {
            let up = col.map_or(usize::MAX, |c| s.above[c]);
            if up != usize::MAX && s.slots[up].idx == s.idx {
                s.cur = up;
            } else {
                self.factor(v, s);
            }
        }
        if let Some(c) = col {
            s.above[c] = s.cur;
        }
        let slot = &s.slots[s.cur];
        if slot.singular {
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
        if let Some(c) = slot.chol {
            let y = &mut s.x[..k];
            for (ya, ba) in y.iter_mut().zip(&s.b) {
                *ya = ba + c;
            }
            forward_in_place(&slot.lu[..k * k], &slot.dinv, k, y);
            let uy: f64 = slot.u.iter().zip(y.iter()).map(|(a, b)| a * b).sum();
            let yy: f64 = y.iter().map(|a| a * a).sum();
            let zy: f64 = slot.zeta.iter().zip(y.iter()).map(|(a, b)| a * b).sum();
            let mu = (uy - 1.0) / slot.uu;
            s.x[k] = mu;
            let mean = zy - mu * slot.zu;
            let var = c - yy + mu * uy - mu;
            if !(mean.is_finite() && var.is_finite()) {
                return (f64::NAN, f64::NAN);
            }
            return (mean, var);
        }
        s.x.copy_from_slice(&s.b);
        lu_solve(&slot.lu, k + 1, &slot.piv, &mut s.x);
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
        let mut s = LocalScratch::new(self.k, 1);
        self.predict(v, exact, (tx, ty), None, &mut s);
        let slot = &s.slots[s.cur];
        if slot.singular {
            return None;
        }
        let k = self.k;
        if slot.chol.is_some() {
            // w = L^-T (y - mu u), by back substitution.
            let mu = s.x[k];
            let l = &slot.lu[..k * k];
            for a in 0..k {
                s.x[a] -= mu * slot.u[a];
            }
            for r in (0..k).rev() {
                let t: f64 = (r + 1..k).map(|i| l[i * k + r] * s.x[i]).sum();
                s.x[r] = (s.x[r] - t) * slot.dinv[r];
            }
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
            let mut s = LocalScratch::new(n, 1);
            for t in 0..200 {
                let (tx, ty) = ((t % 20) as f64 * 0.9, (t / 20) as f64 * 1.4);
                let (m, var) = local.predict(&v, true, (tx, ty), None, &mut s);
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
