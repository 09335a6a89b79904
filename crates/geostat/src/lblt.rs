//! A small symmetric-indefinite factorization, `P A P^T = L B L^T`, for the
//! kriging systems of up to [`UNBLOCKED`] equations: faer's unblocked
//! Bunch-Kaufman (its default partial pivoting with the diagonal search),
//! the same pivots and the same operations in the same order, so the factor
//! is bit-identical to `faer::Mat::lblt`'s, without its per-column
//! dispatch, views and checks (measured on a Zen 1 VM, loops of 20 000 or
//! 100 000 calls: building a 51-equation Ordinary Kriging model, 22k
//! multiply-adds of factorisation, took 63-69 us with faer's, 44 us with
//! this one, 38-41 us once its updates ran in whole vectors). One vector
//! dispatch per factorization; each rank-1 or rank-2 update is a vectorised multiply-add
//! per entry (fused where the CPU has FMA, as faer's `mul_add_e`).
//!
//! Above [`UNBLOCKED`] faer factors in blocks of 64 columns and the
//! callers use it.

use pulp::{Arch, Simd, WithSimd};

use crate::simd::lanes;

/// The largest system this kernel factors: faer factors systems of up to
/// its block size (64) unblocked, and this is that algorithm.
pub(crate) const UNBLOCKED: usize = 64;

/// A factored system: `l` column-major `n x n` (strict lower part: `L`
/// below its unit diagonal; the diagonal and upper part hold `B`'s
/// diagonal and whatever the input had), `B` as its diagonal and
/// subdiagonal (non-zero where a 2x2 block starts), and the permutation
/// (`fwd[r]`: the original row in pivot row `r`).
pub(crate) struct Parts {
    pub(crate) l: Vec<f64>,
    pub(crate) diag: Vec<f64>,
    pub(crate) sub: Vec<f64>,
    pub(crate) fwd: Vec<usize>,
}

impl Parts {
    /// The strict lower part of `-L`, row-major packed (row `r` at
    /// `r (r - 1) / 2`), as the prediction kernel reads it.
    pub(crate) fn negated_packed(&self) -> Vec<f64> {
        let n = self.diag.len();
        let mut lpack = Vec::with_capacity(n * n.saturating_sub(1) / 2);
        for r in 0..n {
            lpack.extend((0..r).map(|c| -self.l[r + c * n]));
        }
        lpack
    }

    /// The same entries in the kernel's grouped layout
    /// ([`group_offset`](crate::simd::group_offset)): each column's entries
    /// of a group are contiguous in `l`.
    pub(crate) fn negated_groups(&self) -> Vec<f64> {
        use crate::simd::{GROUP, group_offset};
        let n = self.diag.len();
        let groups = n / GROUP;
        let mut lg = Vec::with_capacity(group_offset(groups));
        for g in 0..groups {
            let r0 = g * GROUP;
            for c in 0..r0 {
                lg.extend(self.l[r0 + c * n..r0 + GROUP + c * n].iter().map(|v| -v));
            }
        }
        lg
    }
}

/// Factors the symmetric matrix whose lower triangle (diagonal included)
/// is in `a`, column-major `n x n`: by [`factor`] up to [`UNBLOCKED`]
/// equations, by faer's blocked `LBL^T` above.
pub(crate) fn factor_any(a: Vec<f64>, n: usize) -> Parts {
    if n <= UNBLOCKED {
        factor(a, n)
    } else {
        by_faer(&a, n)
    }
}

/// faer's `LBL^T` of the same lower triangle, as [`Parts`].
fn by_faer(a: &[f64], n: usize) -> Parts {
    let lblt = faer::Mat::from_fn(n, n, |i, j| a[i + j * n]).lblt(faer::Side::Lower);
    let l = lblt.L();
    Parts {
        l: (0..n * n).map(|k| l[(k % n, k / n)]).collect(),
        diag: (0..n).map(|i| lblt.B_diag()[i]).collect(),
        sub: (0..n).map(|i| lblt.B_subdiag()[i]).collect(),
        fwd: lblt.P().arrays().0.to_vec(),
    }
}

/// Factors the symmetric matrix whose lower triangle (diagonal included)
/// is in `a`, column-major `n x n` (the upper part is not read), for
/// `n <= UNBLOCKED`.
pub(crate) fn factor(a: Vec<f64>, n: usize) -> Parts {
    debug_assert!(a.len() == n * n && n <= UNBLOCKED);
    let mut run = Run {
        a,
        n,
        sub: vec![0.0; n],
        pivots: [0usize; UNBLOCKED],
    };
    run = Arch::new().dispatch(run);
    let Run { a, sub, pivots, .. } = run;
    let diag = (0..n).map(|i| a[i * (n + 1)]).collect();
    let mut fwd: Vec<usize> = (0..n).collect();
    for (i, &p) in pivots[..n].iter().enumerate() {
        fwd.swap(i, p);
    }
    Parts {
        l: a,
        diag,
        sub,
        fwd,
    }
}

struct Run {
    a: Vec<f64>,
    n: usize,
    sub: Vec<f64>,
    pivots: [usize; UNBLOCKED],
}

/// Whether this vector type's `mul_add_e` rounds once (FMA) or twice, as
/// faer's updates do with it: found by one product whose fused and unfused
/// results differ.
#[inline(always)]
fn fuses<S: Simd>(simd: S) -> bool {
    let e = f64::EPSILON;
    let (a, b, c) = (
        simd.splat_f64s(1.0 + e),
        simd.splat_f64s(1.0 - e),
        simd.splat_f64s(-1.0),
    );
    let mut out = [0.0f64; 16];
    simd.partial_store_f64s(&mut out[..lanes::<S>()], simd.mul_add_e_f64s(a, b, c));
    out[0] != 0.0
}

/// `dst[i] += x[i] * s`, rounded once (`fused`) or twice, as faer's
/// update: whole vectors, then the last few entries one by one (the same
/// rounding: a scalar `mul_add` is fused too). Columns here are a few
/// dozen entries, so the compiler's own vectorised loop (unrolled by 16)
/// left most of them to its scalar remainder.
#[inline(always)]
fn axpy<S: Simd>(simd: S, fused: bool, dst: &mut [f64], x: &[f64], s: f64) {
    let len = dst.len();
    let (dh, dt) = S::as_mut_simd_f64s(dst);
    let (xh, xt) = S::as_simd_f64s(&x[..len]);
    let sv = simd.splat_f64s(s);
    if fused {
        for (d, &x) in dh.iter_mut().zip(xh) {
            *d = simd.mul_add_e_f64s(x, sv, *d);
        }
        for (d, &x) in dt.iter_mut().zip(xt) {
            *d = x.mul_add(s, *d);
        }
    } else {
        for (d, &x) in dh.iter_mut().zip(xh) {
            *d = simd.add_f64s(*d, simd.mul_f64s(x, sv));
        }
        for (d, &x) in dt.iter_mut().zip(xt) {
            *d += x * s;
        }
    }
}

/// [`axpy`] into two columns from the same `x`: `d0[i] += x[i] * s0` and
/// `d1[i] += x[i] * s1`, each entry rounded as there (two columns of a
/// rank-1 update, `x` loaded once for both).
#[inline(always)]
fn axpy_two<S: Simd>(
    simd: S,
    fused: bool,
    d0: &mut [f64],
    s0: f64,
    d1: &mut [f64],
    s1: f64,
    x: &[f64],
) {
    let len = d1.len();
    let (ah, at) = S::as_mut_simd_f64s(&mut d0[..len]);
    let (bh, bt) = S::as_mut_simd_f64s(d1);
    let (xh, xt) = S::as_simd_f64s(&x[..len]);
    let (v0, v1) = (simd.splat_f64s(s0), simd.splat_f64s(s1));
    if fused {
        for ((a, b), &x) in ah.iter_mut().zip(bh.iter_mut()).zip(xh) {
            *a = simd.mul_add_e_f64s(x, v0, *a);
            *b = simd.mul_add_e_f64s(x, v1, *b);
        }
        for ((a, b), &x) in at.iter_mut().zip(bt.iter_mut()).zip(xt) {
            *a = x.mul_add(s0, *a);
            *b = x.mul_add(s1, *b);
        }
    } else {
        for ((a, b), &x) in ah.iter_mut().zip(bh.iter_mut()).zip(xh) {
            *a = simd.add_f64s(*a, simd.mul_f64s(x, v0));
            *b = simd.add_f64s(*b, simd.mul_f64s(x, v1));
        }
        for ((a, b), &x) in at.iter_mut().zip(bt.iter_mut()).zip(xt) {
            *a += x * s0;
            *b += x * s1;
        }
    }
}

/// `dst[i] = (dst[i] + x0[i] * s0) + x1[i] * s1`, as faer's rank-2 update,
/// vectorised as [`axpy`].
#[inline(always)]
fn axpy2<S: Simd>(simd: S, fused: bool, dst: &mut [f64], x0: &[f64], s0: f64, x1: &[f64], s1: f64) {
    let len = dst.len();
    let (dh, dt) = S::as_mut_simd_f64s(dst);
    let (ah, at) = S::as_simd_f64s(&x0[..len]);
    let (bh, bt) = S::as_simd_f64s(&x1[..len]);
    let (v0, v1) = (simd.splat_f64s(s0), simd.splat_f64s(s1));
    if fused {
        for ((d, &a), &b) in dh.iter_mut().zip(ah).zip(bh) {
            *d = simd.mul_add_e_f64s(b, v1, simd.mul_add_e_f64s(a, v0, *d));
        }
        for ((d, &a), &b) in dt.iter_mut().zip(at).zip(bt) {
            *d = b.mul_add(s1, a.mul_add(s0, *d));
        }
    } else {
        for ((d, &a), &b) in dh.iter_mut().zip(ah).zip(bh) {
            *d = simd.add_f64s(
                simd.add_f64s(*d, simd.mul_f64s(a, v0)),
                simd.mul_f64s(b, v1),
            );
        }
        for ((d, &a), &b) in dt.iter_mut().zip(at).zip(bt) {
            *d = (*d + a * s0) + b * s1;
        }
    }
}

/// The first index of the largest `|v|` (0 when all are 0), and that value;
/// `None` for no values.
#[inline(always)]
fn argmax(vals: impl Iterator<Item = f64>) -> (Option<usize>, f64) {
    let mut any = false;
    let (mut i, mut best) = (0, 0.0);
    for (j, v) in vals.enumerate() {
        any = true;
        let v = v.abs();
        if v > best {
            best = v;
            i = j;
        }
    }
    (any.then_some(i), best)
}

impl Run {
    /// Entry `(i, j)` of the trailing matrix from `k`.
    #[inline(always)]
    fn at(&self, k: usize, i: usize, j: usize) -> f64 {
        self.a[(k + i) + (k + j) * self.n]
    }

    /// The largest off-diagonal entry of row/column `idx` of the trailing
    /// matrix (size `m`) from `k`, as faer's `offdiag_argmax`.
    #[inline(always)]
    fn offdiag(&self, k: usize, m: usize, idx: usize) -> (Option<usize>, f64) {
        let (col_i, col_max) = argmax((idx + 1..m).map(|r| self.at(k, r, idx)));
        let (row_i, row_max) = argmax((0..idx).map(|c| self.at(k, idx, c)));
        if col_max > row_max {
            (col_i.map(|c| c + idx + 1), col_max)
        } else {
            (row_i, row_max)
        }
    }

    /// Swaps rows and columns `i < j` of the trailing matrix from `k`
    /// (lower storage) and rows `i`, `j` of the factor's columns before
    /// `k`: faer's `swap_self_adjoint` and `swap_rows_idx`.
    fn swap(&mut self, k: usize, m: usize, i: usize, j: usize) {
        let n = self.n;
        let a = &mut self.a;
        let at = |r: usize, c: usize| (k + r) + (k + c) * n;
        for r in j + 1..m {
            a.swap(at(r, i), at(r, j));
        }
        for c in 0..i {
            a.swap(at(i, c), at(j, c));
        }
        a.swap(at(i, i), at(j, j));
        for r in i + 1..j {
            a.swap(at(r, i), at(j, r));
        }
        for c in 0..k {
            a.swap((k + i) + c * n, (k + j) + c * n);
        }
    }
}

impl WithSimd for Run {
    type Output = Run;

    // Long: one Bunch-Kaufman step per iteration (pivot search, swaps, the 1x1 or 2x2 update), kept as faer writes it so the bits match.
    #[inline(always)]
    fn with_simd<S: Simd>(mut self, simd: S) -> Run {
        let alpha = (1.0 + 17f64.sqrt()) * 0.125;
        let fused = fuses(simd);
        let n = self.n;
        let mut k = 0;
        while k < n {
            let m = n - k;
            let (i0d, _) = argmax((0..m).map(|j| self.at(k, j, j)));
            let mut i0 = i0d.unwrap_or(0);
            let mut i1 = usize::MAX;
            let (r, gamma_i) = self.offdiag(k, m, i0);
            let npiv;
            let nothing = k + 1 == n || gamma_i == 0.0;
            if nothing || self.at(k, i0, i0).abs() >= alpha * gamma_i {
                npiv = 1;
            } else {
                i1 = r.unwrap_or(0);
                let (_, gamma_r) = self.offdiag(k, m, i1);
                if self.at(k, i0, i0).abs() >= (alpha * gamma_r) * (gamma_r / gamma_i) {
                    npiv = 1;
                } else if self.at(k, i1, i1).abs() >= alpha * gamma_r {
                    npiv = 1;
                    i0 = i1;
                } else {
                    npiv = 2;
                }
            }
            if npiv == 2 && i0 > i1 {
                (i0, i1) = (i1, i0);
            }
            if i0 != 0 {
                self.swap(k, m, 0, i0);
            }
            if npiv == 2 && i1 != 1 {
                self.swap(k, m, 1, i1);
            }
            if !nothing {
                if npiv == 1 {
                    let d = 1.0 / self.at(k, 0, 0);
                    self.sub[k] = 0.0;
                    // Column k below the diagonal is L's column; columns
                    // k + 1.. of the trailing matrix are updated.
                    let (left, right) = self.a.split_at_mut((k + 1) * n);
                    let l = &mut left[k * n + k + 1..(k + 1) * n];
                    // Two columns at a time: below column jj's first
                    // entry both take the same entries of `l`, loaded once.
                    let mut jj = 0;
                    while jj + 2 < m {
                        let (w0, w1) = (l[jj] * d, l[jj + 1] * d);
                        let (c0, c1) = right[jj * n..(jj + 2) * n].split_at_mut(n);
                        let (c0, c1) = (&mut c0[k + 1 + jj..], &mut c1[k + 2 + jj..]);
                        c0[0] = if fused {
                            l[jj].mul_add(-w0, c0[0])
                        } else {
                            c0[0] + l[jj] * -w0
                        };
                        axpy_two(simd, fused, &mut c0[1..], -w0, c1, -w1, &l[jj + 1..]);
                        l[jj] = w0;
                        l[jj + 1] = w1;
                        jj += 2;
                    }
                    if jj + 1 < m {
                        let w = l[jj] * d;
                        let col = &mut right[jj * n + k + 1 + jj..(jj + 1) * n];
                        axpy(simd, fused, col, &l[jj..], -w);
                        l[jj] = w;
                    }
                } else {
                    let (a00, a11, a10) = (self.at(k, 0, 0), self.at(k, 1, 1), self.at(k, 1, 0));
                    self.sub[k] = a10;
                    self.sub[k + 1] = 0.0;
                    self.a[(k + 1) + k * n] = 0.0;
                    let d10 = a10.abs();
                    let d10_inv = 1.0 / d10;
                    let d00 = a00 * d10_inv;
                    let d11 = a11 * d10_inv;
                    let t = 1.0 / (d00 * d11 - 1.0);
                    let d10 = a10 * d10_inv;
                    let d = t * d10_inv;
                    let (left, right) = self.a.split_at_mut((k + 2) * n);
                    let (c0, c1) = left[k * n..].split_at_mut(n);
                    let (l0, l1) = (&mut c0[k + 2..], &mut c1[k + 2..]);
                    for jj in 0..m - 2 {
                        let (x0, x1) = (l0[jj], l1[jj]);
                        let w0 = (x0 * d11 - x1 * d10) * d;
                        let w1 = (x1 * d00 - x0 * d10) * d;
                        let col = &mut right[jj * n + k + 2 + jj..(jj + 1) * n];
                        axpy2(simd, fused, col, &l0[jj..], -w0, &l1[jj..], -w1);
                        l0[jj] = w0;
                        l1[jj] = w1;
                    }
                }
            }
            self.pivots[k] = i0 + k;
            if npiv == 2 {
                self.pivots[k + 1] = i1 + k;
            }
            k += npiv;
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng, rngs::StdRng};

    fn check(a: Vec<f64>, n: usize) {
        let want = by_faer(&a, n);
        let got = factor(a, n);
        assert_eq!(got.fwd, want.fwd);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got.diag), bits(&want.diag));
        assert_eq!(bits(&got.sub), bits(&want.sub));
        for j in 0..n {
            for i in j + 1..n {
                assert_eq!(
                    got.l[i + j * n].to_bits(),
                    want.l[i + j * n].to_bits(),
                    "L[{i}, {j}] of {n}"
                );
            }
        }
    }

    /// Kriging systems (zero diagonal, the border of ones) and random
    /// symmetric matrices of every size up to the limit: the same bits as
    /// faer's factor.
    #[test]
    fn bit_identical_to_faer() {
        let mut rng = StdRng::seed_from_u64(7);
        for n1 in 1..=UNBLOCKED {
            for case in 0..4 {
                let n = n1 - 1;
                let mut a = vec![0.0; n1 * n1];
                if case < 2 {
                    let xs: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..10.0)).collect();
                    let ys: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..10.0)).collect();
                    let range = if case == 0 { 4.0 } else { 40.0 };
                    for i in 0..n {
                        for j in i + 1..n {
                            let h = (xs[i] - xs[j]).hypot(ys[i] - ys[j]) / range;
                            let g = if h < 1.0 {
                                1.5 * h - 0.5 * h.powi(3)
                            } else {
                                1.0
                            };
                            a[j + i * n1] = -g;
                        }
                        a[n + i * n1] = 1.0;
                    }
                } else {
                    for j in 0..n1 {
                        for i in j..n1 {
                            a[i + j * n1] = if case == 3 && rng.random_range(0..4) == 0 {
                                0.0
                            } else {
                                rng.random_range(-1.0..1.0)
                            };
                        }
                    }
                }
                check(a, n1);
            }
        }
    }

    /// The kernel's grouped layout holds the packed rows' entries left of
    /// each whole group, column by column, at every size (partial last
    /// groups, the unblocked and the blocked factor).
    #[test]
    fn groups_are_the_packed_rows() {
        let mut rng = StdRng::seed_from_u64(11);
        for n in [1, 5, 6, 7, 12, 13, 51, 64, 65, 130] {
            let mut a = vec![0.0; n * n];
            for j in 0..n {
                for i in j..n {
                    a[i + j * n] = rng.random_range(-1.0..1.0);
                }
            }
            let parts = factor_any(a, n);
            let lpack = parts.negated_packed();
            assert_eq!(
                parts.negated_groups(),
                crate::simd::group_rows(&lpack, n),
                "{n} rows"
            );
        }
    }
}
