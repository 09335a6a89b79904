//! Least-squares fit of a variogram model to an experimental variogram,
//! set up as PyKrige sets it up.
//!
//! PyKrige 1.7.3 minimises, over the model parameters `p`,
//!
//! ```text
//! cost(p) = 1/2 sum_k rho(r_k(p)^2),   r_k = gamma_p(lag_k) - semivariance_k,
//! rho(s)  = 2 (sqrt(1 + s) - 1)        (scipy's "soft_l1" loss, f_scale = 1)
//! ```
//!
//! within box bounds, from a fixed start point (`max sv`, `min sv` and
//! `max lag` are taken over the experimental variogram):
//!
//! | model | start | lower | upper |
//! | --- | --- | --- | --- |
//! | spherical, exponential, gaussian | `[max sv - min sv, max lag / 4, min sv]` | `[0, 0, 0]` | `[10 max sv, max lag, max sv]` |
//! | linear | `[(max sv - min sv) / (max lag - min lag), min sv]` | `[0, 0]` | `[inf, max sv]` |
//! | power | `[same slope, 1.1, min sv]` | `[0, 0.001, 0]` | `[inf, 1.999, max sv]` |
//!
//! scipy solves it with a trust-region reflective method. Here a projected
//! Levenberg-Marquardt method with the same robust Gauss-Newton model
//! (residuals weighted by `rho'`, curvature by `rho' + 2 s rho''`) runs from
//! the same start to a tighter tolerance; it reaches the same local minimum
//! on PyKrige's reference cases, at a cost no higher than scipy's.
//!
//! Parameters can be held fixed ([`FitOptions::fix`]); the others are fitted
//! within PyKrige's bounds.

use crate::error::GeostatError;
use crate::experimental::{DEFAULT_N_LAGS, ExperimentalVariogram};
use crate::variogram::{ModelKind, Param, Variogram, gamma_and_grad, gamma_value};

/// How to fit a variogram: which model, how many lag bins, which parameters
/// to hold fixed.
///
/// Defaults (as PyKrige's): 6 lags, nothing fixed.
///
/// ```
/// use ipp_geostat::{FitOptions, ModelKind, Param};
/// let opts = FitOptions::new(ModelKind::Spherical).n_lags(8).fix(Param::Nugget, 0.0);
/// assert_eq!(opts.kind(), ModelKind::Spherical);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    kind: ModelKind,
    n_lags: usize,
    fixed: Vec<(Param, f64)>,
}

impl Default for FitOptions {
    /// A spherical fit with PyKrige's defaults.
    fn default() -> Self {
        Self::new(ModelKind::Spherical)
    }
}

impl FitOptions {
    /// Fit `kind` with 6 lag bins and every parameter free.
    pub fn new(kind: ModelKind) -> Self {
        FitOptions {
            kind,
            n_lags: DEFAULT_N_LAGS,
            fixed: Vec::new(),
        }
    }

    /// Sets the number of lag bins of the experimental variogram (at least 1).
    pub fn n_lags(mut self, n_lags: usize) -> Self {
        self.n_lags = n_lags;
        self
    }

    /// Holds `param` at `value` instead of fitting it. A second call for the
    /// same parameter replaces the first.
    pub fn fix(mut self, param: Param, value: f64) -> Self {
        self.fixed.retain(|(p, _)| *p != param);
        self.fixed.push((param, value));
        self
    }

    /// The model to fit.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// The number of lag bins.
    pub fn lags(&self) -> usize {
        self.n_lags
    }

    /// The fixed parameters.
    pub fn fixed(&self) -> &[(Param, f64)] {
        &self.fixed
    }

    /// Checks the options against the model: lags >= 1, fixed parameters
    /// belong to the model and are valid values for it.
    pub fn validate(&self) -> Result<(), GeostatError> {
        if self.n_lags == 0 {
            return Err(GeostatError::InvalidLags(self.n_lags));
        }
        for &(param, value) in &self.fixed {
            let Some(k) = self.kind.params().iter().position(|p| *p == param) else {
                return Err(GeostatError::ParamNotInModel {
                    model: self.kind.name(),
                    param: param.name(),
                });
            };
            // Validate the value by building a model with it in place.
            let mut p = [1.0, 1.0, 0.0];
            p[k] = value;
            self.kind.with_params(&p[..self.kind.params().len()])?;
        }
        Ok(())
    }
}

/// The least-squares problem PyKrige sets up: start point and bounds.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FitProblem {
    /// Start point, PyKrige's order.
    pub x0: Vec<f64>,
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
}

impl FitProblem {
    /// PyKrige's start point and bounds for `kind` on `ev`.
    pub fn pykrige(kind: ModelKind, ev: &ExperimentalVariogram) -> Self {
        let max_sv = ev
            .semivariance
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let min_sv = ev
            .semivariance
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let max_lag = ev.lags.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let min_lag = ev.lags.iter().copied().fold(f64::INFINITY, f64::min);
        match kind {
            ModelKind::Spherical | ModelKind::Exponential | ModelKind::Gaussian => FitProblem {
                x0: vec![max_sv - min_sv, 0.25 * max_lag, min_sv],
                lower: vec![0.0, 0.0, 0.0],
                upper: vec![10.0 * max_sv, max_lag, max_sv],
            },
            ModelKind::Linear => FitProblem {
                x0: vec![(max_sv - min_sv) / (max_lag - min_lag), min_sv],
                lower: vec![0.0, 0.0],
                upper: vec![f64::INFINITY, max_sv],
            },
            ModelKind::Power => FitProblem {
                x0: vec![(max_sv - min_sv) / (max_lag - min_lag), 1.1, min_sv],
                lower: vec![0.0, 0.001, 0.0],
                upper: vec![f64::INFINITY, 1.999, max_sv],
            },
        }
    }
}

/// A fitted variogram with the problem it solved.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FitReport {
    /// The fitted model.
    pub variogram: Variogram,
    /// The experimental variogram it was fitted to.
    pub experimental: ExperimentalVariogram,
    /// Start point and bounds.
    pub problem: FitProblem,
    /// Final soft-L1 cost (see [`soft_l1_cost`]).
    pub cost: f64,
    /// Levenberg-Marquardt iterations taken.
    pub iterations: usize,
    /// True when every semivariance was 0 (all values equal): PyKrige raises
    /// here; this crate returns a zero-sill model instead.
    pub degenerate: bool,
}

/// scipy's soft-L1 cost of `variogram` on the lags and semivariances:
/// `sum_k (sqrt(1 + r_k^2) - 1)` with `r_k = gamma(lag_k) - sv_k`.
///
/// ```
/// use ipp_geostat::{soft_l1_cost, Variogram};
/// let v = Variogram::Linear { slope: 1.0, nugget: 0.0 };
/// assert_eq!(soft_l1_cost(&v, &[1.0, 2.0], &[1.0, 2.0]), 0.0);
/// ```
pub fn soft_l1_cost(variogram: &Variogram, lags: &[f64], semivariance: &[f64]) -> f64 {
    lags.iter()
        .zip(semivariance)
        .map(|(&h, &s)| {
            let r = variogram.gamma(h) - s;
            (1.0 + r * r).sqrt() - 1.0
        })
        .sum()
}

/// Fits `opts.kind()` to `ev` from PyKrige's start point within PyKrige's
/// bounds, holding `opts.fixed()` parameters.
///
/// When every semivariance is 0 (all values equal), the result is the
/// zero-sill model (partial sill, slope or scale 0, nugget 0, range the
/// largest lag, exponent 1) with `degenerate = true`.
// Long: a numeric kernel, PyKrige's start point, bounds, fixed parameters, the fit and its restarts, in PyKrige's order.
pub fn fit_variogram(
    ev: &ExperimentalVariogram,
    opts: &FitOptions,
) -> Result<FitReport, GeostatError> {
    opts.validate()?;
    if ev.lags.is_empty() {
        return Err(GeostatError::TooFewPoints {
            what: "a variogram fit",
            needed: 2,
            got: 0,
        });
    }
    let kind = opts.kind;
    let np = kind.params().len();
    let problem = FitProblem::pykrige(kind, ev);
    let max_sv = ev.semivariance.iter().copied().fold(0.0, f64::max);
    if max_sv <= 0.0 {
        let max_lag = problem.upper[1.min(np - 1)];
        let p = match kind {
            ModelKind::Linear => [0.0, 0.0, 0.0],
            ModelKind::Power => [0.0, 1.0, 0.0],
            _ => [0.0, max_lag, 0.0],
        };
        let mut p = p;
        apply_fixed(kind, opts, &mut p);
        let variogram = kind.with_params(&p[..np])?;
        return Ok(FitReport {
            cost: soft_l1_cost(&variogram, &ev.lags, &ev.semivariance),
            variogram,
            experimental: ev.clone(),
            problem,
            iterations: 0,
            degenerate: true,
        });
    }

    let mut lo = [0.0; 3];
    let mut hi = [0.0; 3];
    let mut free = [false; 3];
    for k in 0..np {
        lo[k] = problem.lower[k];
        hi[k] = problem.upper[k];
        free[k] = !opts.fixed.iter().any(|(p, _)| *p == kind.params()[k]);
    }
    let x = x0_clamped(&problem, np, opts);
    // PyKrige's start first. The cost is flat in the range wherever every
    // lag lies beyond it (spherical) and can have several local minima, so a
    // few more starts spread over the range (or exponent) follow; one of
    // them replaces the first result only if it is clearly lower.
    let free_idx: Vec<usize> = (0..np).filter(|&a| free[a]).collect();
    let (mut x, mut iterations) = if ev.lags.len() <= crate::trf::MAX_M {
        crate::trf::trf(kind, x, &free_idx, &lo, &hi, &ev.lags, &ev.semivariance)
    } else {
        levenberg_marquardt(kind, np, x, free, lo, hi, &ev.lags, &ev.semivariance)
    };
    let mut best = cost_only(kind, &x, &ev.lags, &ev.semivariance);
    let (alt_index, alts): (usize, &[f64]) = match kind {
        ModelKind::Spherical | ModelKind::Exponential | ModelKind::Gaussian => {
            (1, &[0.3, 0.6, 1.0])
        }
        ModelKind::Power => (1, &[0.5, 1.0, 1.9]),
        ModelKind::Linear => (0, &[]),
    };
    if free[alt_index] && is_stuck(kind, np, &x, &free, &ev.lags) {
        let start = x0_clamped(&problem, np, opts);
        for &a in alts {
            let mut s = start;
            s[alt_index] = match kind {
                ModelKind::Power => a,
                _ => a * hi[1],
            }
            .clamp(lo[alt_index], hi[alt_index]);
            let (xa, ia) =
                levenberg_marquardt(kind, np, s, free, lo, hi, &ev.lags, &ev.semivariance);
            iterations += ia;
            let ca = cost_only(kind, &xa, &ev.lags, &ev.semivariance);
            if ca < best - RESTART_MARGIN * best.abs() {
                best = ca;
                x = xa;
            }
        }
    }
    let variogram = kind.with_params(&x[..np])?;
    Ok(FitReport {
        cost: soft_l1_cost(&variogram, &ev.lags, &ev.semivariance),
        variogram,
        experimental: ev.clone(),
        problem,
        iterations,
        degenerate: false,
    })
}

/// True when some fitted parameter has no effect on any lag (every
/// derivative below 1e-12 of the largest): a flat region, such as a range
/// below every lag, where the local search cannot move.
fn is_stuck(kind: ModelKind, np: usize, x: &[f64; 3], free: &[bool; 3], lags: &[f64]) -> bool {
    let mut col = [0.0f64; 3];
    for &h in lags {
        let (_, g) = gamma_and_grad(kind, x, h);
        for a in 0..np {
            col[a] = col[a].max(g[a].abs() * x[a].abs().max(1.0));
        }
    }
    let top = col[..np].iter().copied().fold(0.0, f64::max);
    (0..np).any(|a| free[a] && col[a] <= 1e-12 * top)
}

/// A restart replaces the result from PyKrige's start only when its cost is
/// lower by more than this fraction: enough to tell a stuck search (three
/// collinear seeds, a range below every lag) from scipy stopping at its
/// `ftol` a hair above the exact minimum, where PyKrige's answer is kept.
pub const RESTART_MARGIN: f64 = 1e-6;

/// PyKrige's start clamped into the bounds, fixed parameters in place and
/// any non-finite entry (a single-lag linear or power start) replaced.
fn x0_clamped(problem: &FitProblem, np: usize, opts: &FitOptions) -> [f64; 3] {
    let mut x = [0.0; 3];
    for k in 0..np {
        let lo = problem.lower[k];
        let v = problem.x0[k];
        x[k] = if v.is_finite() {
            v.clamp(lo, problem.upper[k])
        } else {
            lo.max(0.0)
        };
    }
    let mut p = x;
    apply_fixed(opts.kind, opts, &mut p);
    p
}

fn apply_fixed(kind: ModelKind, opts: &FitOptions, p: &mut [f64; 3]) {
    for &(param, value) in &opts.fixed {
        if let Some(k) = kind.params().iter().position(|q| *q == param) {
            p[k] = value;
        }
    }
}

/// Cost, gradient and robust Gauss-Newton curvature at `x`.
fn evaluate(
    kind: ModelKind,
    np: usize,
    x: &[f64; 3],
    lags: &[f64],
    sv: &[f64],
) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let mut cost = 0.0;
    let mut g = [0.0; 3];
    let mut h = [[0.0; 3]; 3];
    for (&lag, &s) in lags.iter().zip(sv) {
        let (gamma, jac) = gamma_and_grad(kind, x, lag);
        let r = gamma - s;
        let q = 1.0 + r * r;
        let sq = q.sqrt();
        cost += sq - 1.0;
        let w1 = 1.0 / sq; // rho'(s)
        let w3 = w1 / q; // rho'(s) + 2 s rho''(s)
        for a in 0..np {
            g[a] += w1 * r * jac[a];
            for b in 0..np {
                h[a][b] += w3 * jac[a] * jac[b];
            }
        }
    }
    (cost, g, h)
}

fn cost_only(kind: ModelKind, x: &[f64; 3], lags: &[f64], sv: &[f64]) -> f64 {
    lags.iter()
        .zip(sv)
        .map(|(&lag, &s)| {
            let r = gamma_value(kind, x, lag) - s;
            (1.0 + r * r).sqrt() - 1.0
        })
        .sum()
}

/// Solves the small dense symmetric positive system `m y = rhs` over the
/// indices in `idx` by Gaussian elimination with partial pivoting.
fn solve_small(m: &mut [[f64; 3]; 3], rhs: &mut [f64; 3], k: usize) -> Option<()> {
    for c in 0..k {
        let mut piv = c;
        for r in c + 1..k {
            if m[r][c].abs() > m[piv][c].abs() {
                piv = r;
            }
        }
        if m[piv][c] == 0.0 || !m[piv][c].is_finite() {
            return None;
        }
        m.swap(c, piv);
        rhs.swap(c, piv);
        for r in c + 1..k {
            let f = m[r][c] / m[c][c];
            for cc in c..k {
                m[r][cc] -= f * m[c][cc];
            }
            rhs[r] -= f * rhs[c];
        }
    }
    for c in (0..k).rev() {
        let mut s = rhs[c];
        for cc in c + 1..k {
            s -= m[c][cc] * rhs[cc];
        }
        rhs[c] = s / m[c][c];
    }
    Some(())
}

/// Moves free parameters sitting on a bound just inside it, as scipy does
/// before a trust-region reflective run.
fn strictly_feasible(x: &mut [f64; 3], free: &[bool; 3], lo: &[f64; 3], hi: &[f64; 3], np: usize) {
    const RSTEP: f64 = 1e-10;
    for a in 0..np {
        if !free[a] {
            continue;
        }
        if x[a] <= lo[a] {
            x[a] = lo[a] + RSTEP * lo[a].abs().max(1.0);
        } else if x[a] >= hi[a] {
            x[a] = hi[a] - RSTEP * hi[a].abs().max(1.0);
        }
        if x[a] < lo[a] || x[a] > hi[a] {
            x[a] = 0.5 * (lo[a] + hi[a]);
        }
    }
}

/// Levenberg-Marquardt in Coleman-Li scaled variables, the scaling of
/// scipy's trust-region reflective method: each free parameter is scaled by
/// the square root of its distance to the bound its gradient points at, and
/// iterates stay strictly inside the bounds. In a flat direction (such as
/// psill against nugget when every lag lies beyond the range) this moves the
/// parameters in proportion to their distances from the bounds, as scipy
/// does, so it ends where PyKrige ends.
// Long: a numeric kernel, projected Levenberg-Marquardt with its damping schedule in one loop.
#[allow(clippy::too_many_arguments)]
fn levenberg_marquardt(
    kind: ModelKind,
    np: usize,
    mut x: [f64; 3],
    free: [bool; 3],
    lo: [f64; 3],
    hi: [f64; 3],
    lags: &[f64],
    sv: &[f64],
) -> ([f64; 3], usize) {
    const MAX_ITER: usize = 200;
    strictly_feasible(&mut x, &free, &lo, &hi, np);
    let mut idx = [0usize; 3];
    let mut k = 0;
    for a in 0..np {
        if free[a] {
            idx[k] = a;
            k += 1;
        }
    }
    if k == 0 {
        return (x, 0);
    }
    let idx = &idx[..k];
    let mut mu = 1e-3;
    let (mut cost, mut g, mut h) = evaluate(kind, np, &x, lags, sv);
    let mut it = 0;
    'outer: while it < MAX_ITER {
        it += 1;
        // Coleman-Li scaling vector v and its derivative sign dv.
        let mut d = [1.0; 3];
        let mut c = [0.0; 3];
        let mut gnorm: f64 = 0.0;
        for &a in idx {
            let (v, dv) = if g[a] < 0.0 && hi[a].is_finite() {
                (hi[a] - x[a], -1.0)
            } else if g[a] > 0.0 && lo[a].is_finite() {
                (x[a] - lo[a], 1.0)
            } else {
                (1.0, 0.0)
            };
            d[a] = v.max(0.0).sqrt();
            c[a] = g[a] * dv;
            gnorm = gnorm.max((g[a] * v).abs());
        }
        if gnorm <= 1e-15 * (1.0 + cost) {
            break;
        }
        let theta = (1.0 - gnorm).max(0.995);
        let mut hmax: f64 = 0.0;
        for &a in idx {
            hmax = hmax.max(d[a] * h[a][a] * d[a] + c[a]);
        }
        let hmax = hmax.max(1e-300);
        loop {
            let mut m = [[0.0; 3]; 3];
            let mut rhs = [0.0; 3];
            for (i, &a) in idx.iter().enumerate() {
                for (j, &b) in idx.iter().enumerate() {
                    m[i][j] = d[a] * h[a][b] * d[b];
                }
                m[i][i] += c[a] + mu * hmax;
                rhs[i] = -d[a] * g[a];
            }
            if solve_small(&mut m, &mut rhs, k).is_none() {
                mu *= 10.0;
                if mu > 1e30 {
                    break 'outer;
                }
                continue;
            }
            // Step in the original variables, cut back to stay inside.
            let mut p = [0.0; 3];
            let mut alpha: f64 = 1.0;
            for (i, &a) in idx.iter().enumerate() {
                p[a] = d[a] * rhs[i];
                if p[a] > 0.0 && hi[a].is_finite() {
                    alpha = alpha.min((hi[a] - x[a]) / p[a]);
                } else if p[a] < 0.0 {
                    alpha = alpha.min((lo[a] - x[a]) / p[a]);
                }
            }
            let t = if alpha < 1.0 { theta * alpha } else { 1.0 };
            let mut xn = x;
            for &a in idx {
                xn[a] = (x[a] + t * p[a]).clamp(lo[a], hi[a]);
            }
            let rel = idx
                .iter()
                .map(|&a| (xn[a] - x[a]).abs() / (x[a].abs() + 1e-12))
                .fold(0.0, f64::max);
            if rel <= 1e-12 {
                // The damped step no longer moves anything: converged.
                break 'outer;
            }
            let cn = cost_only(kind, &xn, lags, sv);
            if cn < cost {
                let step = idx
                    .iter()
                    .map(|&a| (xn[a] - x[a]).abs() / (x[a].abs() + 1e-12))
                    .fold(0.0, f64::max);
                let decrease = cost - cn;
                x = xn;
                (cost, g, h) = evaluate(kind, np, &x, lags, sv);
                mu = (mu / 3.0).max(1e-15);
                if decrease <= 1e-13 * cost && step <= 1e-9 {
                    break 'outer;
                }
                continue 'outer;
            }
            if xn == x {
                break 'outer;
            }
            mu *= 4.0;
            if mu > 1e30 {
                break 'outer;
            }
        }
    }
    (x, it)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_exact_spherical() {
        let truth = Variogram::Spherical {
            psill: 2.0,
            range: 9.0,
            nugget: 0.3,
        };
        let lags: Vec<f64> = (1..=6).map(|k| k as f64 * 2.0).collect();
        let sv: Vec<f64> = lags.iter().map(|&h| truth.gamma(h)).collect();
        let ev = ExperimentalVariogram {
            lags,
            semivariance: sv,
            counts: vec![1; 6],
        };
        let fit = fit_variogram(&ev, &FitOptions::new(ModelKind::Spherical)).unwrap();
        let (p, _) = fit.variogram.params();
        assert!((p[0] - 2.0).abs() < 1e-8, "{p:?}");
        assert!((p[1] - 9.0).abs() < 1e-8, "{p:?}");
        assert!((p[2] - 0.3).abs() < 1e-8, "{p:?}");
        assert!(fit.cost < 1e-15);
    }

    #[test]
    fn fixed_parameters_stay_fixed() {
        let truth = Variogram::Exponential {
            psill: 1.0,
            range: 6.0,
            nugget: 0.2,
        };
        let lags: Vec<f64> = (1..=6).map(|k| k as f64 * 1.5).collect();
        let sv: Vec<f64> = lags.iter().map(|&h| truth.gamma(h)).collect();
        let ev = ExperimentalVariogram {
            lags,
            semivariance: sv,
            counts: vec![1; 6],
        };
        let opts = FitOptions::new(ModelKind::Exponential).fix(Param::Nugget, 0.0);
        let fit = fit_variogram(&ev, &opts).unwrap();
        assert_eq!(fit.variogram.nugget(), 0.0);
        let bad = FitOptions::new(ModelKind::Linear).fix(Param::Range, 1.0);
        assert!(matches!(
            fit_variogram(&ev, &bad),
            Err(GeostatError::ParamNotInModel { .. })
        ));
    }
}

/// Why fits are not warm-started (the kriging-limit issue asked for it
/// "where it is safe: the same result to 1e-12"): started from the
/// previous fit of a growing sample set, as an episode refits after each
/// sample, the trust-region search takes fewer iterations but stops
/// elsewhere within its 1e-8 tolerances: almost no fit (3 of 900 here) is
/// the same to 1e-12. The test fails if fewer than half of them move.
/// Run with `--nocapture` for the numbers (docs/benchmarks.md quotes them).
#[cfg(test)]
mod warm_start {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::ExperimentalVariogram;
    use rand::{SeedableRng, rngs::StdRng, seq::SliceRandom};

    #[test]
    fn a_warm_start_saves_iterations_but_moves_the_fit_beyond_1e_12() {
        let kind = ModelKind::Spherical;
        let opts = FitOptions::new(kind);
        let (mut fits, mut cold_iters, mut warm_iters, mut beyond) = (0, 0, 0, 0);
        let (mut lower, mut higher) = (0, 0);
        // Scaled differences by decade: > 1e-1, 1e-1..1e-2, ..., <= 1e-7.
        let mut decades = [0usize; 8];
        for seed in 0..20u64 {
            let mut cells: Vec<usize> = (0..1024).collect();
            cells.shuffle(&mut StdRng::seed_from_u64(seed));
            let xs: Vec<f64> = cells.iter().map(|c| (c % 32) as f64).collect();
            let ys: Vec<f64> = cells.iter().map(|c| (c / 32) as f64).collect();
            // A smooth field with a trend and a deterministic rough part.
            let zs: Vec<f64> = xs
                .iter()
                .zip(&ys)
                .map(|(x, y)| {
                    let rough = ((x * 12.9898 + y * 78.233).sin() * 43758.5453).fract();
                    20.0 + 2.0 * (x / 6.0).sin() * (y / 7.0).cos() + 0.05 * x + 0.3 * rough
                })
                .collect();
            let mut previous: Option<[f64; 3]> = None;
            for k in 5..=50 {
                let ev = ExperimentalVariogram::new(&xs[..k], &ys[..k], &zs[..k], 6).unwrap();
                let problem = FitProblem::pykrige(kind, &ev);
                let lo = [problem.lower[0], problem.lower[1], problem.lower[2]];
                let hi = [problem.upper[0], problem.upper[1], problem.upper[2]];
                let run = |start: [f64; 3]| {
                    crate::trf::trf(
                        kind,
                        start,
                        &[0, 1, 2],
                        &lo,
                        &hi,
                        &ev.lags,
                        &ev.semivariance,
                    )
                };
                let (cold, ic) = run(x0_clamped(&problem, 3, &opts));
                if let Some(p) = previous {
                    let start = [0, 1, 2].map(|a| p[a].clamp(lo[a], hi[a]));
                    let (warm, iw) = run(start);
                    fits += 1;
                    cold_iters += ic;
                    warm_iters += iw;
                    // Each parameter's difference on its bound's scale
                    // (psill and nugget: the largest semivariance).
                    let scale = [hi[0], hi[1], hi[0]];
                    let d = (0..3)
                        .map(|a| (warm[a] - cold[a]).abs() / scale[a])
                        .fold(0.0, f64::max);
                    if d > 1e-12 {
                        beyond += 1;
                    }
                    let decade = if d > 0.0 {
                        (-d.log10()).floor().max(0.0) as usize
                    } else {
                        7
                    };
                    decades[decade.min(7)] += 1;
                    let (cw, cc) = (
                        cost_only(kind, &warm, &ev.lags, &ev.semivariance),
                        cost_only(kind, &cold, &ev.lags, &ev.semivariance),
                    );
                    if cw < cc * (1.0 - 1e-9) {
                        lower += 1;
                    } else if cw > cc * (1.0 + 1e-9) {
                        higher += 1;
                    }
                }
                previous = Some(cold);
            }
        }
        println!(
            "{fits} fits: iterations {cold_iters} cold, {warm_iters} warm; {beyond} differ beyond \
             1e-12 of their bounds; by decade (> 1e-1 .. <= 1e-7) {decades:?}; warm cost lower in \
             {lower}, higher in {higher} (beyond 1e-9)"
        );
        assert_eq!(fits, 20 * 45);
        assert!(warm_iters < cold_iters, "{warm_iters} >= {cold_iters}");
        assert!(
            2 * beyond > fits,
            "only {beyond} of {fits} fits moved beyond 1e-12"
        );
    }
}
