//! A port of scipy's trust-region reflective least squares (`method="trf"`,
//! dense exact trust-region solver, `x_scale = 1`, 2-point finite-difference
//! Jacobian, soft-L1 loss with `f_scale = 1`), as PyKrige calls it.
//!
//! It follows scipy 1.17's `trf_bounds` step for step (Coleman-Li scaling,
//! reflected and gradient steps, radius updates, `ftol`/`xtol`/`gtol` =
//! 1e-8 termination), so that it stops where PyKrige stops, including where
//! scipy's tolerances end the search a little short of the exact minimum.
//! Dimensions are tiny (at most 3 parameters), so the SVD of the augmented
//! Jacobian is a one-sided Jacobi sweep on the stack.

use crate::variogram::{ModelKind, gamma_value};

const EPS: f64 = f64::EPSILON;
const TOL: f64 = 1e-8;
/// Upper bound on the number of lags handled without allocation.
pub(crate) const MAX_M: usize = 64;

/// The residual function: model(lag) - semivariance, over the free
/// parameters `xf` (placed into `full` at `idx`).
struct Problem<'a> {
    kind: ModelKind,
    full: [f64; 3],
    idx: &'a [usize],
    lags: &'a [f64],
    sv: &'a [f64],
}

impl Problem<'_> {
    fn residuals(&self, xf: &[f64; 3], out: &mut [f64]) {
        let mut p = self.full;
        for (i, &a) in self.idx.iter().enumerate() {
            p[a] = xf[i];
        }
        for ((o, &h), &s) in out.iter_mut().zip(self.lags).zip(self.sv) {
            *o = gamma_value(self.kind, &p, h) - s;
        }
    }
}

fn soft_l1_cost(f: &[f64]) -> f64 {
    0.5 * f
        .iter()
        .map(|&r| 2.0 * ((1.0 + r * r).sqrt() - 1.0))
        .sum::<f64>()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// scipy's `step_size_to_bound`: the smallest step along `s` to a bound and
/// which components hit it (with the sign of `s`).
fn step_size_to_bound(x: &[f64], s: &[f64], lb: &[f64], ub: &[f64]) -> (f64, [f64; 3]) {
    let n = x.len();
    let mut steps = [f64::INFINITY; 3];
    for i in 0..n {
        if s[i] != 0.0 {
            steps[i] = ((lb[i] - x[i]) / s[i]).max((ub[i] - x[i]) / s[i]);
        }
    }
    let min = steps[..n].iter().copied().fold(f64::INFINITY, f64::min);
    let mut hits = [0.0; 3];
    for i in 0..n {
        if steps[i] == min {
            hits[i] = if s[i] > 0.0 {
                1.0
            } else if s[i] < 0.0 {
                -1.0
            } else {
                0.0
            };
        }
    }
    (min, hits)
}

fn intersect_trust_region(x: &[f64], s: &[f64], delta: f64) -> (f64, f64) {
    let a = dot(s, s);
    let b = dot(x, s);
    let c = dot(x, x) - delta * delta;
    let d = (b * b - a * c).max(0.0).sqrt();
    let q = -(b + d.copysign(b));
    let (t1, t2) = (q / a, c / q);
    if t1 < t2 { (t1, t2) } else { (t2, t1) }
}

/// `J_h s` for the m x n `jh` (row-major rows of length 3).
fn jmul(jh: &[[f64; 3]], s: &[f64], out: &mut [f64]) {
    for (o, row) in out.iter_mut().zip(jh) {
        *o = dot(&row[..s.len()], s);
    }
}

fn evaluate_quadratic(jh: &[[f64; 3]], g: &[f64], s: &[f64], diag: &[f64], buf: &mut [f64]) -> f64 {
    jmul(jh, s, buf);
    let mut q = dot(buf, buf);
    q += s.iter().zip(diag).map(|(si, di)| si * di * si).sum::<f64>();
    0.5 * q + dot(s, g)
}

#[allow(clippy::too_many_arguments)]
fn build_quadratic_1d(
    jh: &[[f64; 3]],
    g: &[f64],
    s: &[f64],
    diag: &[f64],
    s0: Option<&[f64]>,
    v: &mut [f64],
    u: &mut [f64],
) -> (f64, f64, f64) {
    jmul(jh, s, v);
    let mut a = dot(v, v);
    a += s.iter().zip(diag).map(|(si, di)| si * di * si).sum::<f64>();
    a *= 0.5;
    let mut b = dot(g, s);
    let mut c = 0.0;
    if let Some(s0) = s0 {
        jmul(jh, s0, u);
        b += dot(u, v);
        c = 0.5 * dot(u, u) + dot(g, s0);
        b += s0
            .iter()
            .zip(diag)
            .zip(s)
            .map(|((x, d), y)| x * d * y)
            .sum::<f64>();
        c += 0.5 * s0.iter().zip(diag).map(|(x, d)| x * d * x).sum::<f64>();
    }
    (a, b, c)
}

fn minimize_quadratic_1d(a: f64, b: f64, lb: f64, ub: f64, c: f64) -> (f64, f64) {
    let mut t = [lb, ub, 0.0];
    let mut k = 2;
    if a != 0.0 {
        let e = -0.5 * b / a;
        if lb < e && e < ub {
            t[2] = e;
            k = 3;
        }
    }
    let mut best = (t[0], t[0] * (a * t[0] + b) + c);
    for &ti in &t[1..k] {
        let y = ti * (a * ti + b) + c;
        if y < best.1 {
            best = (ti, y);
        }
    }
    best
}

/// One-sided Jacobi SVD of the (m + n) x n augmented matrix given as its n
/// columns; returns singular values (descending) and V (columns).
fn jacobi_svd(
    cols: &mut [[f64; 2 * MAX_M]; 3],
    rows: usize,
    n: usize,
) -> ([f64; 3], [[f64; 3]; 3]) {
    let mut v = [[0.0; 3]; 3];
    for (i, vi) in v.iter_mut().enumerate().take(n) {
        vi[i] = 1.0;
    }
    for _sweep in 0..30 {
        let mut off: f64 = 0.0;
        for p in 0..n {
            for q in p + 1..n {
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for r in 0..rows {
                    alpha += cols[p][r] * cols[p][r];
                    beta += cols[q][r] * cols[q][r];
                    gamma += cols[p][r] * cols[q][r];
                }
                // Columns already orthogonal to working precision: no rotation.
                if gamma.abs() <= 4.0 * EPS * (alpha * beta).sqrt() {
                    continue;
                }
                off = off.max(gamma.abs() / (alpha * beta).sqrt());
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let t = if zeta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                for r in 0..rows {
                    let (xp, xq) = (cols[p][r], cols[q][r]);
                    cols[p][r] = c * xp - s * xq;
                    cols[q][r] = s * xp + c * xq;
                }
                for vi in v.iter_mut().take(n) {
                    let (xp, xq) = (vi[p], vi[q]);
                    vi[p] = c * xp - s * xq;
                    vi[q] = s * xp + c * xq;
                }
            }
        }
        if off == 0.0 {
            break;
        }
    }
    let mut s = [0.0; 3];
    for (j, sj) in s.iter_mut().enumerate().take(n) {
        *sj = cols[j][..rows].iter().map(|x| x * x).sum::<f64>().sqrt();
    }
    // Sort descending, permuting V's columns alike.
    let mut order = [0usize, 1, 2];
    order[..n].sort_by(|&a, &b| s[b].total_cmp(&s[a]));
    let mut s2 = [0.0; 3];
    let mut v2 = [[0.0; 3]; 3];
    for (k, &o) in order[..n].iter().enumerate() {
        s2[k] = s[o];
        for i in 0..n {
            v2[i][k] = v[i][o];
        }
    }
    (s2, v2)
}

/// Overwrites the n columns (length `rows`) with their R factor (n x n,
/// upper triangular, in the first `min(rows, n)` entries of each column)
/// and returns the number of rows of R.
fn householder_r(cols: &mut [[f64; 2 * MAX_M]; 3], rows: usize, n: usize) -> usize {
    let k = rows.min(n);
    for j in 0..k {
        let norm: f64 = cols[j][j..rows].iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm == 0.0 {
            continue;
        }
        let alpha = if cols[j][j] > 0.0 { -norm } else { norm };
        // v = x - alpha e1, stored in a scratch copy.
        let mut v = [0.0; MAX_M + 3];
        v[j..rows].copy_from_slice(&cols[j][j..rows]);
        v[j] -= alpha;
        let vv: f64 = v[j..rows].iter().map(|x| x * x).sum();
        if vv == 0.0 {
            continue;
        }
        for col in cols.iter_mut().take(n).skip(j) {
            let dot: f64 = v[j..rows]
                .iter()
                .zip(&col[j..rows])
                .map(|(a, b)| a * b)
                .sum();
            let f = 2.0 * dot / vv;
            for (c, &vi) in col[j..rows].iter_mut().zip(&v[j..rows]) {
                *c -= f * vi;
            }
        }
        for c in cols[j][j + 1..rows].iter_mut() {
            *c = 0.0;
        }
    }
    k
}

/// scipy's `solve_lsq_trust_region` given `s` and `V` of the augmented
/// Jacobian and `suf = s * (U^T f)`.
fn solve_lsq_trust_region(
    n: usize,
    m: usize,
    suf: &[f64; 3],
    s: &[f64; 3],
    v: &[[f64; 3]; 3],
    delta: f64,
    initial_alpha: f64,
) -> ([f64; 3], f64) {
    let phi_and_derivative = |alpha: f64| {
        let mut pn = 0.0;
        let mut d3 = 0.0;
        for i in 0..n {
            let denom = s[i] * s[i] + alpha;
            pn += (suf[i] / denom).powi(2);
            d3 += suf[i] * suf[i] / (denom * denom * denom);
        }
        let pn = pn.sqrt();
        (pn - delta, -d3 / pn)
    };
    let vdot = |w: &[f64; 3]| {
        let mut p = [0.0; 3];
        for (i, pi) in p.iter_mut().enumerate().take(n) {
            *pi = (0..n).map(|k| v[i][k] * w[k]).sum();
        }
        p
    };
    let full_rank = m >= n && s[n - 1] > EPS * m as f64 * s[0];
    if full_rank {
        let mut w = [0.0; 3];
        for i in 0..n {
            w[i] = -(suf[i] / (s[i] * s[i]));
        }
        let p = vdot(&w);
        if norm(&p[..n]) <= delta {
            return (p, 0.0);
        }
    }
    let mut alpha_upper = norm(&suf[..n]) / delta;
    let mut alpha_lower = if full_rank {
        let (phi, phi_prime) = phi_and_derivative(0.0);
        -phi / phi_prime
    } else {
        0.0
    };
    let mut alpha = if !full_rank && initial_alpha == 0.0 {
        (0.001 * alpha_upper).max((alpha_lower * alpha_upper).sqrt())
    } else {
        initial_alpha
    };
    for _ in 0..10 {
        if alpha < alpha_lower || alpha > alpha_upper {
            alpha = (0.001 * alpha_upper).max((alpha_lower * alpha_upper).sqrt());
        }
        let (phi, phi_prime) = phi_and_derivative(alpha);
        if phi < 0.0 {
            alpha_upper = alpha;
        }
        let ratio = phi / phi_prime;
        alpha_lower = alpha_lower.max(alpha - ratio);
        alpha -= (phi + delta) * ratio / delta;
        if phi.abs() < 0.01 * delta {
            break;
        }
    }
    let mut w = [0.0; 3];
    for i in 0..n {
        w[i] = -(suf[i] / (s[i] * s[i] + alpha));
    }
    let mut p = vdot(&w);
    let pn = norm(&p[..n]);
    for pi in p.iter_mut().take(n) {
        *pi *= delta / pn;
    }
    (p, alpha)
}

/// 2-point forward-difference Jacobian with scipy's step and bound rules.
#[allow(clippy::too_many_arguments)]
fn fd_jacobian(
    prob: &Problem<'_>,
    x: &[f64; 3],
    f0: &[f64],
    lb: &[f64],
    ub: &[f64],
    n: usize,
    jac: &mut [[f64; 3]],
    buf: &mut [f64],
) {
    let rstep = EPS.sqrt();
    for i in 0..n {
        let sign = if x[i] >= 0.0 { 1.0 } else { -1.0 };
        let mut h = rstep * sign * x[i].abs().max(1.0);
        let (lower_dist, upper_dist) = (x[i] - lb[i], ub[i] - x[i]);
        let xt = x[i] + h;
        let violated = xt < lb[i] || xt > ub[i];
        let fitting = h.abs() <= lower_dist.max(upper_dist);
        if violated && fitting {
            h = -h;
        } else if !fitting {
            h = if upper_dist >= lower_dist {
                upper_dist
            } else {
                -lower_dist
            };
        }
        let mut x1 = *x;
        x1[i] = x[i] + h;
        let dx = x1[i] - x[i];
        prob.residuals(&x1, buf);
        for (r, row) in jac.iter_mut().enumerate() {
            row[i] = (buf[r] - f0[r]) / dx;
        }
    }
}

fn cl_scaling(x: &[f64], g: &[f64], lb: &[f64], ub: &[f64]) -> ([f64; 3], [f64; 3]) {
    let mut v = [1.0; 3];
    let mut dv = [0.0; 3];
    for i in 0..x.len() {
        if g[i] < 0.0 && ub[i].is_finite() {
            v[i] = ub[i] - x[i];
            dv[i] = -1.0;
        }
        if g[i] > 0.0 && lb[i].is_finite() {
            v[i] = x[i] - lb[i];
            dv[i] = 1.0;
        }
    }
    (v, dv)
}

fn next_after(from: f64, toward: f64) -> f64 {
    if from == toward || from.is_nan() || toward.is_nan() {
        return from;
    }
    if from == 0.0 {
        return f64::from_bits(1).copysign(toward);
    }
    let bits = from.to_bits();
    let up = (toward > from) == (from > 0.0);
    f64::from_bits(if up { bits + 1 } else { bits - 1 })
}

fn strictly_feasible(x: &mut [f64], lb: &[f64], ub: &[f64], rstep: f64) {
    for i in 0..x.len() {
        if rstep == 0.0 {
            if x[i] <= lb[i] {
                x[i] = next_after(lb[i], ub[i]);
            } else if x[i] >= ub[i] {
                x[i] = next_after(ub[i], lb[i]);
            }
        } else {
            let lower_dist = x[i] - lb[i];
            let upper_dist = ub[i] - x[i];
            let lt = rstep * lb[i].abs().max(1.0);
            let ut = rstep * ub[i].abs().max(1.0);
            if lb[i].is_finite() && lower_dist <= upper_dist.min(lt) {
                x[i] = lb[i] + lt;
            } else if ub[i].is_finite() && upper_dist <= lower_dist.min(ut) {
                x[i] = ub[i] - ut;
            }
        }
        if x[i] < lb[i] || x[i] > ub[i] {
            x[i] = 0.5 * (lb[i] + ub[i]);
        }
    }
}

/// Runs scipy's TRF on the free parameters `idx` of `kind`, starting at
/// `start` (full parameter vector; fixed entries stay), within `lo`/`hi`.
/// Returns the full parameter vector and the number of residual
/// evaluations. `lags.len()` must be at most [`MAX_M`].
// Long: a numeric kernel, scipy's trust-region reflective loop ported in its own order, so the fit stops where PyKrige's stops.
#[allow(clippy::too_many_arguments)]
pub(crate) fn trf(
    kind: ModelKind,
    start: [f64; 3],
    idx: &[usize],
    lo: &[f64; 3],
    hi: &[f64; 3],
    lags: &[f64],
    sv: &[f64],
) -> ([f64; 3], usize) {
    let n = idx.len();
    let m = lags.len();
    let prob = Problem {
        kind,
        full: start,
        idx,
        lags,
        sv,
    };
    let mut lb = [0.0; 3];
    let mut ub = [0.0; 3];
    let mut x = [0.0; 3];
    for (i, &a) in idx.iter().enumerate() {
        lb[i] = lo[a];
        ub[i] = hi[a];
        x[i] = start[a];
    }
    let (lb, ub) = (&lb[..n], &ub[..n]);
    strictly_feasible(&mut x[..n], lb, ub, 1e-10);
    let finish = |x: &[f64; 3], nfev: usize| {
        let mut p = start;
        for (i, &a) in idx.iter().enumerate() {
            p[a] = x[i];
        }
        (p, nfev)
    };
    if n == 0 || m == 0 {
        return finish(&x, 0);
    }
    let mut f = [0.0; MAX_M];
    let mut fs = [0.0; MAX_M];
    let mut f_new = [0.0; MAX_M];
    let mut buf = [0.0; MAX_M];
    let mut buf2 = [0.0; MAX_M];
    let mut jac = [[0.0; 3]; MAX_M];
    let mut jh = [[0.0; 3]; MAX_M];
    prob.residuals(&x, &mut f[..m]);
    let mut nfev = 1;
    let max_nfev = 100 * n;

    // Scale J and f for the robust loss; gradient g = J^T f.
    let scale_and_grad =
        |x: &[f64; 3], f: &[f64], jac: &mut [[f64; 3]], fs: &mut [f64], buf: &mut [f64]| {
            fd_jacobian(&prob, x, f, lb, ub, n, jac, buf);
            let mut g = [0.0; 3];
            for r in 0..f.len() {
                let t = 1.0 + f[r] * f[r];
                let rho1 = 1.0 / t.sqrt();
                let rho2 = -0.5 * rho1 / t;
                let mut js = rho1 + 2.0 * rho2 * f[r] * f[r];
                if js < EPS {
                    js = EPS;
                }
                let js = js.sqrt();
                fs[r] = f[r] * (rho1 / js);
                for row_i in 0..n {
                    jac[r][row_i] *= js;
                }
            }
            for (r, row) in jac.iter().enumerate().take(f.len()) {
                for i in 0..n {
                    g[i] += row[i] * fs[r];
                }
            }
            g
        };
    let mut cost = soft_l1_cost(&f[..m]);
    let mut g = scale_and_grad(&x, &f[..m], &mut jac[..m], &mut fs[..m], &mut buf[..m]);
    let (v0, _) = cl_scaling(&x[..n], &g[..n], lb, ub);
    let mut delta = (0..n)
        .map(|i| (x[i] / v0[i].sqrt()).powi(2))
        .sum::<f64>()
        .sqrt();
    if delta == 0.0 {
        delta = 1.0;
    }
    let mut alpha = 0.0;
    let mut cols = [[0.0; 2 * MAX_M]; 3];
    loop {
        let (v, dv) = cl_scaling(&x[..n], &g[..n], lb, ub);
        let g_norm = (0..n).map(|i| (g[i] * v[i]).abs()).fold(0.0, f64::max);
        if g_norm < TOL || nfev >= max_nfev {
            break;
        }
        let mut d = [0.0; 3];
        let mut diag_h = [0.0; 3];
        let mut g_h = [0.0; 3];
        for i in 0..n {
            d[i] = v[i].sqrt();
            diag_h[i] = g[i] * dv[i];
            g_h[i] = d[i] * g[i];
        }
        for col in cols.iter_mut().take(n) {
            col[..m + n].fill(0.0);
        }
        for r in 0..m {
            for i in 0..n {
                jh[r][i] = jac[r][i] * d[i];
                cols[i][r] = jh[r][i];
            }
        }
        for i in 0..n {
            cols[i][m + i] = diag_h[i].sqrt();
        }
        // Householder QR first: the singular values and right vectors of the
        // (m + n) x n matrix are those of its n x n R, which Jacobi then
        // diagonalises in a few tiny sweeps.
        let rows = householder_r(&mut cols, m + n, n);
        let (s, vmat) = jacobi_svd(&mut cols, rows, n);
        // suf = s * (U^T f_aug) = V^T (J_h^T f) = V^T g_h.
        let mut suf = [0.0; 3];
        for k in 0..n {
            suf[k] = (0..n).map(|i| vmat[i][k] * g_h[i]).sum();
        }
        let theta = (1.0 - g_norm).max(0.995);
        let mut actual_reduction = -1.0;
        let mut terminate = false;
        let mut x_new = x;
        let mut cost_new = cost;
        while actual_reduction <= 0.0 && nfev < max_nfev {
            let (p_h, a_new) = solve_lsq_trust_region(n, m, &suf, &s, &vmat, delta, alpha);
            alpha = a_new;
            let mut p = [0.0; 3];
            for i in 0..n {
                p[i] = d[i] * p_h[i];
            }
            let (step, step_h, predicted) = select_step(
                &x,
                &jh[..m],
                &diag_h,
                &g_h,
                p,
                p_h,
                &d,
                delta,
                lb,
                ub,
                theta,
                n,
                &mut buf[..m],
                &mut buf2[..m],
            );
            for i in 0..n {
                x_new[i] = x[i] + step[i];
            }
            strictly_feasible(&mut x_new[..n], lb, ub, 0.0);
            prob.residuals(&x_new, &mut f_new[..m]);
            nfev += 1;
            let step_h_norm = norm(&step_h[..n]);
            if !f_new[..m].iter().all(|v| v.is_finite()) {
                delta = 0.25 * step_h_norm;
                continue;
            }
            cost_new = soft_l1_cost(&f_new[..m]);
            actual_reduction = cost - cost_new;
            // update_tr_radius
            let ratio = if predicted > 0.0 {
                actual_reduction / predicted
            } else if predicted == 0.0 && actual_reduction == 0.0 {
                1.0
            } else {
                0.0
            };
            let mut delta_new = delta;
            if ratio < 0.25 {
                delta_new = 0.25 * step_h_norm;
            } else if ratio > 0.75 && step_h_norm > 0.95 * delta {
                delta_new *= 2.0;
            }
            let step_norm = norm(&step[..n]);
            let ftol_ok = actual_reduction < TOL * cost && ratio > 0.25;
            let xtol_ok = step_norm < TOL * (TOL + norm(&x[..n]));
            if ftol_ok || xtol_ok {
                terminate = true;
                break;
            }
            if delta_new == 0.0 {
                terminate = true;
                break;
            }
            alpha *= delta / delta_new;
            delta = delta_new;
        }
        if actual_reduction > 0.0 {
            x = x_new;
            f[..m].copy_from_slice(&f_new[..m]);
            cost = cost_new;
            g = scale_and_grad(&x, &f[..m], &mut jac[..m], &mut fs[..m], &mut buf[..m]);
        }
        if terminate || nfev >= max_nfev {
            break;
        }
    }
    finish(&x, nfev)
}

// Long: a numeric kernel, scipy's `select_step` (the reflected and the gradient steps compared) in its own order.
#[allow(clippy::too_many_arguments)]
fn select_step(
    x: &[f64; 3],
    jh: &[[f64; 3]],
    diag_h: &[f64; 3],
    g_h: &[f64; 3],
    mut p: [f64; 3],
    mut p_h: [f64; 3],
    d: &[f64; 3],
    delta: f64,
    lb: &[f64],
    ub: &[f64],
    theta: f64,
    n: usize,
    buf: &mut [f64],
    buf2: &mut [f64],
) -> ([f64; 3], [f64; 3], f64) {
    let inb = (0..n).all(|i| x[i] + p[i] >= lb[i] && x[i] + p[i] <= ub[i]);
    if inb {
        let pv = evaluate_quadratic(jh, &g_h[..n], &p_h[..n], &diag_h[..n], buf);
        return (p, p_h, -pv);
    }
    let (p_stride, hits) = step_size_to_bound(&x[..n], &p[..n], lb, ub);
    let mut r_h = p_h;
    for i in 0..n {
        if hits[i] != 0.0 {
            r_h[i] = -r_h[i];
        }
    }
    let mut r = [0.0; 3];
    for i in 0..n {
        r[i] = d[i] * r_h[i];
        p[i] *= p_stride;
        p_h[i] *= p_stride;
    }
    let mut x_on_bound = [0.0; 3];
    for i in 0..n {
        x_on_bound[i] = x[i] + p[i];
    }
    let (_, to_tr) = intersect_trust_region(&p_h[..n], &r_h[..n], delta);
    let (to_bound, _) = step_size_to_bound(&x_on_bound[..n], &r[..n], lb, ub);
    let r_stride = to_bound.min(to_tr);
    let (r_stride_l, r_stride_u) = if r_stride > 0.0 {
        let l = (1.0 - theta) * p_stride / r_stride;
        let u = if r_stride == to_bound {
            theta * to_bound
        } else {
            to_tr
        };
        (l, u)
    } else {
        (0.0, -1.0)
    };
    let r_value = if r_stride_l <= r_stride_u {
        let (a, b, c) = build_quadratic_1d(
            jh,
            &g_h[..n],
            &r_h[..n],
            &diag_h[..n],
            Some(&p_h[..n]),
            buf,
            buf2,
        );
        let (rs, rv) = minimize_quadratic_1d(a, b, r_stride_l, r_stride_u, c);
        for i in 0..n {
            r_h[i] = r_h[i] * rs + p_h[i];
            r[i] = r_h[i] * d[i];
        }
        rv
    } else {
        f64::INFINITY
    };
    for i in 0..n {
        p[i] *= theta;
        p_h[i] *= theta;
    }
    let p_value = evaluate_quadratic(jh, &g_h[..n], &p_h[..n], &diag_h[..n], buf);
    let mut ag_h = [0.0; 3];
    let mut ag = [0.0; 3];
    for i in 0..n {
        ag_h[i] = -g_h[i];
        ag[i] = d[i] * ag_h[i];
    }
    let to_tr = delta / norm(&ag_h[..n]);
    let (to_bound, _) = step_size_to_bound(&x[..n], &ag[..n], lb, ub);
    let ag_stride = if to_bound < to_tr {
        theta * to_bound
    } else {
        to_tr
    };
    let (a, b, _) = build_quadratic_1d(jh, &g_h[..n], &ag_h[..n], &diag_h[..n], None, buf, buf2);
    let (ag_stride, ag_value) = minimize_quadratic_1d(a, b, 0.0, ag_stride, 0.0);
    for i in 0..n {
        ag_h[i] *= ag_stride;
        ag[i] *= ag_stride;
    }
    if p_value < r_value && p_value < ag_value {
        (p, p_h, -p_value)
    } else if r_value < p_value && r_value < ag_value {
        (r, r_h, -r_value)
    } else {
        (ag, ag_h, -ag_value)
    }
}
