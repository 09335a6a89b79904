//! Universal kriging with external drift: the mean is not a constant but a
//! linear combination of known functions ("drift terms") whose
//! coefficients are unknown, as PyKrige's `UniversalKriging` with
//! `drift_terms=["specified"]` (values of each term given at the samples
//! and at the targets: a covariate map, a prior mean map, its principal
//! components) and `"regional_linear"` (the coordinates `x` and `y`
//! themselves).
//!
//! With `n` samples, `m` drift columns `F` (`n x m`, the specified terms
//! then `x`, `y`) and the constant, the system is PyKrige's
//!
//! ```text
//! A = [ -Gamma  F  1 ]     b = [ -gamma(|p_i - t|) ]
//!     [  F^T    0  0 ]         [  f(t)             ]
//!     [  1^T    0  0 ]         [  1                ]
//! ```
//!
//! (`b_i = 0` within 1e-10 of a sample with exact values), weights
//! `x = A^-1 b`, mean `sum_i x_i z_i` and variance `-(x . b)`: the variance
//! includes the estimation variance of the drift's coefficients. `A` is
//! factored once by faer's Bunch-Kaufman `LBL^T`, never inverted; targets are
//! solved in blocks (on rayon's pool when large; blocks fixed by the target
//! count alone, so results do not depend on the threads).
//!
//! A fitted variogram is fitted to the residuals of the ordinary
//! least-squares fit of the values on the drift (the variogram of what the
//! drift leaves), by default; PyKrige fits it to the values themselves,
//! which [`UniversalOptions::fit_to_values`] reproduces. When the drift
//! explains the values exactly (residuals within 1e-10 of the values'
//! scale) there is nothing left to krige: the map is the fitted drift with
//! variance 0 ([`UniversalKriging::is_exact_drift`]), as ordinary kriging
//! maps equal values to a constant.
//!
//! ```
//! use ipp_geostat::{UniversalKriging, UniversalOptions, Variogram};
//! // A field that is mostly a known covariate c(x, y) = x + 2y, plus noise.
//! let xs = [0.0, 4.0, 9.0, 2.0, 7.0, 5.0];
//! let ys = [1.0, 6.0, 2.0, 8.0, 4.0, 0.0];
//! let c: Vec<f64> = xs.iter().zip(&ys).map(|(x, y)| x + 2.0 * y).collect();
//! let zs: Vec<f64> = c.iter().enumerate().map(|(i, c)| 3.0 + 0.5 * c + 0.1 * (i as f64).sin()).collect();
//! let v = Variogram::Exponential { psill: 0.05, range: 4.0, nugget: 0.0 };
//! let uk = UniversalKriging::new(&xs, &ys, &zs, &[&c], v, &UniversalOptions::default())?;
//! // Far from every sample, the prediction follows the drift.
//! let (m, s) = uk.predict_points(&[30.0], &[30.0], &[&[30.0 + 60.0]])?;
//! assert!((m[0] - (3.0 + 0.5 * 90.0)).abs() < 0.5 && s[0] > 0.0);
//! # Ok::<(), ipp_geostat::GeostatError>(())
//! ```

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

use crate::error::GeostatError;
use crate::experimental::ExperimentalVariogram;
use crate::fit::{FitReport, fit_variogram};
use crate::grid::Grid;
use crate::kriging::{GridPrediction, VariogramSource, VariogramSpec};
use crate::options::EXACT_EPS;
use crate::validate_samples;
use crate::variogram::Variogram;

/// Targets per solve block.
const BLOCK: usize = 256;

/// Options of a [`UniversalKriging`] model.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct UniversalOptions {
    /// PyKrige's `"regional_linear"` drift: `x` and `y` as two more drift
    /// terms (after the specified ones). Default `false`.
    pub regional_linear: bool,
    /// PyKrige's `exact_values` (default `true`).
    pub exact_values: bool,
    /// Fit the variogram to the values, as PyKrige does, instead of to the
    /// residuals of the drift's least-squares fit (the default, `false`).
    pub fit_to_values: bool,
}

impl Default for UniversalOptions {
    fn default() -> Self {
        UniversalOptions {
            regional_linear: false,
            exact_values: true,
            fit_to_values: false,
        }
    }
}

/// A universal kriging model with external drift (see the
/// [module docs](self)).
#[derive(Clone)]
pub struct UniversalKriging {
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    /// Specified drift terms.
    terms: usize,
    options: UniversalOptions,
    variogram: Variogram,
    source: VariogramSource,
    fit: Option<FitReport>,
    solver: UkSolver,
}

#[derive(Clone)]
enum UkSolver {
    /// The factored system.
    Lblt(Box<faer::linalg::solvers::Lblt<f64>>),
    /// The drift's coefficients (drift columns, then the constant).
    Drift(Vec<f64>),
}

impl std::fmt::Debug for UniversalKriging {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UniversalKriging")
            .field("samples", &self.xs.len())
            .field("specified_terms", &self.terms)
            .field("options", &self.options)
            .field("variogram", &self.variogram)
            .field("source", &self.source)
            .finish()
    }
}

/// `-gamma` by grid cell offset (`table[dy * nx + dx]`) and each sample's
/// node.
struct Offsets<'a> {
    table: &'a [f64],
    nodes: &'a [(usize, usize)],
    nx: usize,
}

/// Checks drift values: `expected` terms, each `len` finite numbers.
fn check_drift(
    drift: &[&[f64]],
    expected: usize,
    len: usize,
    what: &'static str,
) -> Result<(), GeostatError> {
    if drift.len() != expected {
        return Err(GeostatError::Drift(format!(
            "{what}: {} drift terms given, the model has {expected}",
            drift.len()
        )));
    }
    for (t, d) in drift.iter().enumerate() {
        if d.len() != len {
            return Err(GeostatError::Drift(format!(
                "{what}: drift term {t} has {} values, expected {len}",
                d.len()
            )));
        }
        if let Some((i, v)) = d.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(GeostatError::Drift(format!(
                "{what}: drift term {t}[{i}] is {v}, expected a finite number"
            )));
        }
    }
    Ok(())
}

impl UniversalKriging {
    /// Builds the model from samples `(xs[i], ys[i], zs[i])`, the values of
    /// each specified drift term at the samples (`drift[t][i]`; none for
    /// only the regional linear drift), a fitted or given variogram and
    /// `options`, and factors the system.
    ///
    /// Errors: as [`OrdinaryKriging::new`](crate::OrdinaryKriging::new);
    /// drift values of the wrong count, length or not finite; fewer samples
    /// than drift terms + 1; drift terms linearly dependent at the samples
    /// (with each other or with the constant); a singular system.
    // Long: a numeric kernel, the drift's rank test, the residual fit and the (n + m + 1) system share the drift columns and their Gram matrix.
    pub fn new(
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        drift: &[&[f64]],
        variogram: impl Into<VariogramSpec>,
        options: &UniversalOptions,
    ) -> Result<Self, GeostatError> {
        let n = xs.len();
        let m = drift.len() + if options.regional_linear { 2 } else { 0 };
        let spec = variogram.into();
        let needed = (m + 1).max(match spec {
            VariogramSpec::Fit(_) => 2,
            VariogramSpec::Given(_) => 1,
        });
        validate_samples(xs, ys, zs, needed, "universal kriging (drift terms + 1)")?;
        check_drift(drift, drift.len(), n, "samples")?;
        // The drift columns: the specified terms, then x and y.
        let column = |c: usize, i: usize| -> f64 {
            match c.checked_sub(drift.len()) {
                None => drift[c][i],
                Some(0) => xs[i],
                Some(_) => ys[i],
            }
        };
        // [F 1] must have full column rank: Cholesky of its Gram matrix,
        // columns scaled to unit norm, with a relative threshold.
        let q = m + 1;
        let fcol = |c: usize, i: usize| if c < m { column(c, i) } else { 1.0 };
        let gram = Mat::<f64>::from_fn(q, q, |a, b| (0..n).map(|i| fcol(a, i) * fcol(b, i)).sum());
        let norms: Vec<f64> = (0..q).map(|c| gram[(c, c)].sqrt()).collect();
        let scaled = Mat::<f64>::from_fn(q, q, |a, b| {
            gram[(a, b)] / (norms[a] * norms[b]).max(f64::MIN_POSITIVE)
        });
        let rank_ok = norms.iter().all(|&v| v > 0.0 && v.is_finite())
            && scaled.llt(Side::Lower).is_ok_and(|l| {
                let l = l.L();
                (0..q).all(|i| l[(i, i)] > 1e-7)
            });
        if !rank_ok {
            return Err(GeostatError::Drift(format!(
                "the {m} drift terms and the constant are linearly dependent at the {n} samples (a term constant, or a combination of the others): drop a term"
            )));
        }
        let d = crate::solve::pair_distances(xs, ys).map_err(|(i, j)| {
            GeostatError::DuplicatePoint {
                first: i,
                second: j,
                x: xs[i],
                y: ys[i],
                distance: (xs[i] - xs[j]).hypot(ys[i] - ys[j]),
            }
        })?;
        // The drift's least-squares coefficients when they explain the
        // values exactly (see `is_exact_drift`).
        let mut exact_beta = None;
        let (variogram, source, fit) = match spec {
            VariogramSpec::Given(v) => {
                v.validate()?;
                (v, VariogramSource::Given, None)
            }
            VariogramSpec::Fit(opts) => {
                opts.validate()?;
                let values = if options.fit_to_values {
                    zs.to_vec()
                } else {
                    // Residuals of the least-squares fit on [F 1] (its
                    // Gram matrix above).
                    let rhs = Mat::<f64>::from_fn(q, 1, |a, _| {
                        (0..n).map(|i| fcol(a, i) * zs[i]).sum::<f64>()
                    });
                    let beta = gram.partial_piv_lu().solve(rhs);
                    let r: Vec<f64> = (0..n)
                        .map(|i| zs[i] - (0..q).map(|c| beta[(c, 0)] * fcol(c, i)).sum::<f64>())
                        .collect();
                    // The drift explains the values (to rounding): no
                    // residual field to krige, as all values equal in
                    // ordinary kriging; the map is the drift, variance 0.
                    let big = zs.iter().fold(1.0f64, |m, z| m.max(z.abs()));
                    if r.iter().all(|v| v.abs() <= 1e-10 * big) {
                        exact_beta = Some((0..q).map(|c| beta[(c, 0)]).collect::<Vec<f64>>());
                        vec![0.0; n]
                    } else {
                        r
                    }
                };
                let mut g = Vec::with_capacity(d.len());
                for i in 0..n {
                    for j in i + 1..n {
                        g.push(0.5 * (values[i] - values[j]).powi(2));
                    }
                }
                let ev = ExperimentalVariogram::from_pairs(&d, &g, opts.lags())?;
                let report = fit_variogram(&ev, &opts)?;
                (report.variogram, VariogramSource::Fitted, Some(report))
            }
        };
        let solver = match exact_beta {
            Some(beta) => UkSolver::Drift(beta),
            None => {
                let size = n + m + 1;
                let mut gd = vec![0.0; d.len()];
                variogram.gamma_into(&d, &mut gd);
                // Lower triangle only: the factorization reads no more.
                let mut a = Mat::<f64>::zeros(size, size);
                let mut k = 0;
                for i in 0..n {
                    for j in i + 1..n {
                        a[(j, i)] = -gd[k];
                        k += 1;
                    }
                    for c in 0..m {
                        a[(n + c, i)] = column(c, i);
                    }
                    a[(n + m, i)] = 1.0;
                }
                let scale = a.norm_max();
                let lblt = a.lblt(Side::Lower);
                // The ordinary model's pivot test.
                let (diag, sub) = (lblt.B_diag(), lblt.B_subdiag());
                let diag: Vec<f64> = (0..diag.dim()).map(|i| diag[i]).collect();
                let sub: Vec<f64> = (0..sub.dim()).map(|i| sub[i]).collect();
                crate::solve::invert_b(&diag, &sub, scale).map_err(|pivot| {
                    GeostatError::SingularSystem {
                        pivot,
                        size,
                        variogram,
                        fitted: source == VariogramSource::Fitted,
                    }
                })?;
                UkSolver::Lblt(Box::new(lblt))
            }
        };
        Ok(UniversalKriging {
            xs: xs.to_vec(),
            ys: ys.to_vec(),
            zs: zs.to_vec(),
            terms: drift.len(),
            options: options.clone(),
            variogram,
            source,
            fit,
            solver,
        })
    }

    /// True when the fitted drift explained the values exactly: the map is
    /// the drift and its variance 0 (the drift's counterpart of ordinary
    /// kriging's all-values-equal rule).
    pub fn is_exact_drift(&self) -> bool {
        matches!(self.solver, UkSolver::Drift(_))
    }

    /// The variogram in use.
    pub fn variogram(&self) -> &Variogram {
        &self.variogram
    }

    /// Whether the variogram was fitted or given.
    pub fn variogram_source(&self) -> VariogramSource {
        self.source
    }

    /// The fit, when the variogram was fitted.
    pub fn fit_report(&self) -> Option<&FitReport> {
        self.fit.as_ref()
    }

    /// Number of specified drift terms (the values each prediction needs).
    pub fn drift_terms(&self) -> usize {
        self.terms
    }

    /// Mean and variance at the targets `(xs[k], ys[k])`, with the value of
    /// each specified drift term there (`drift[t][k]`).
    pub fn predict_points(
        &self,
        xs: &[f64],
        ys: &[f64],
        drift: &[&[f64]],
    ) -> Result<(Vec<f64>, Vec<f64>), GeostatError> {
        let len = xs.len();
        if ys.len() != len {
            return Err(GeostatError::LengthMismatch {
                xs: len,
                ys: ys.len(),
                zs: len,
            });
        }
        crate::check_coordinates("x", xs)?;
        crate::check_coordinates("y", ys)?;
        check_drift(drift, self.terms, len, "targets")?;
        Ok(self.solve(len, |t| (xs[t], ys[t]), drift, None))
    }

    /// Mean and variance on every node of `grid`, with the value of each
    /// specified drift term at each node (`drift[t]`, row-major as the
    /// grid, index `j * nx + i`).
    pub fn predict_grid(
        &self,
        grid: &Grid,
        drift: &[&[f64]],
    ) -> Result<GridPrediction, GeostatError> {
        let len = grid.len();
        check_drift(drift, self.terms, len, "grid nodes")?;
        let nx = grid.nx();
        // Samples on grid nodes (a field sampled cell by cell): -gamma by
        // cell offset, one variogram evaluation per offset instead of one
        // per sample and node.
        let nodes: Option<Vec<(usize, usize)>> = self
            .xs
            .iter()
            .zip(&self.ys)
            .map(|(&x, &y)| grid.node_of(x, y))
            .collect();
        let table = nodes.map(|nodes| {
            let ny = grid.ny();
            let mut t = Vec::with_capacity(len);
            for j in 0..ny {
                let ddy = j as f64 * grid.dy();
                t.extend((0..nx).map(|i| {
                    let ddx = i as f64 * grid.dx();
                    let d = (ddx * ddx + ddy * ddy).sqrt();
                    if self.options.exact_values && d <= EXACT_EPS {
                        0.0
                    } else {
                        -self.variogram.gamma(d)
                    }
                }));
            }
            (t, nodes)
        });
        let by_offset = table.as_ref().map(|(t, nodes)| Offsets {
            table: t,
            nodes,
            nx,
        });
        let (mean, variance) = self.solve(
            len,
            |t| (grid.x(t % nx), grid.y(t / nx)),
            drift,
            by_offset.as_ref(),
        );
        Ok(GridPrediction::from_parts(nx, grid.ny(), mean, variance))
    }

    /// Solves `len` targets in blocks (grid nodes by cell offset when
    /// `offsets` is given).
    // Long: a numeric kernel, the blocked per-target solves with the drift rows of each right-hand side.
    fn solve(
        &self,
        len: usize,
        at: impl Fn(usize) -> (f64, f64) + Sync,
        drift: &[&[f64]],
        offsets: Option<&Offsets<'_>>,
    ) -> (Vec<f64>, Vec<f64>) {
        use rayon::prelude::*;
        let n = self.xs.len();
        let m = self.terms + if self.options.regional_linear { 2 } else { 0 };
        let size = n + m + 1;
        let (mut mean, mut variance) = (vec![0.0; len], vec![0.0; len]);
        let block = |start: usize, mc: &mut [f64], vc: &mut [f64]| {
            let cols = mc.len();
            let lblt = match &self.solver {
                UkSolver::Lblt(l) => l,
                UkSolver::Drift(beta) => {
                    for c in 0..cols {
                        let t = start + c;
                        let (x, y) = at(t);
                        let mut v = beta[m];
                        for (k, b) in beta[..m].iter().enumerate() {
                            let f = match k.checked_sub(self.terms) {
                                None => drift[k][t],
                                Some(0) => x,
                                Some(_) => y,
                            };
                            v += b * f;
                        }
                        mc[c] = v;
                        vc[c] = 0.0;
                    }
                    return;
                }
            };
            // The right-hand sides, one column per target.
            let mut b = Mat::<f64>::zeros(size, cols);
            let exact = self.options.exact_values;
            for c in 0..cols {
                let t = start + c;
                let (x, y) = at(t);
                let col = b.col_as_slice_mut(c);
                match offsets {
                    Some(o) => {
                        let (ti, tj) = (t % o.nx, t / o.nx);
                        for (v, &(i, j)) in col[..n].iter_mut().zip(o.nodes) {
                            *v = o.table[tj.abs_diff(j) * o.nx + ti.abs_diff(i)];
                        }
                    }
                    None => {
                        for ((v, &sx), &sy) in col[..n].iter_mut().zip(&self.xs).zip(&self.ys) {
                            let d = ((x - sx).powi(2) + (y - sy).powi(2)).sqrt();
                            *v = if exact && d <= EXACT_EPS {
                                0.0
                            } else {
                                -self.variogram.gamma(d)
                            };
                        }
                    }
                }
                for (k, d) in drift.iter().enumerate() {
                    col[n + k] = d[t];
                }
                if m > self.terms {
                    col[n + self.terms] = x;
                    col[n + self.terms + 1] = y;
                }
                col[size - 1] = 1.0;
            }
            let mut x = b.clone();
            lblt.solve_in_place(x.as_mut());
            for c in 0..cols {
                let (xc, bc) = (x.col_as_slice(c), b.col_as_slice(c));
                mc[c] = xc[..n].iter().zip(&self.zs).map(|(w, z)| w * z).sum();
                vc[c] = -xc.iter().zip(bc).map(|(w, v)| w * v).sum::<f64>();
            }
        };
        let parallel =
            len.saturating_mul(size * size) >= 1 << 24 && rayon::current_num_threads() > 1;
        if parallel {
            mean.par_chunks_mut(BLOCK)
                .zip(variance.par_chunks_mut(BLOCK))
                .enumerate()
                .for_each(|(k, (mc, vc))| block(k * BLOCK, mc, vc));
        } else {
            for (k, (mc, vc)) in mean
                .chunks_mut(BLOCK)
                .zip(variance.chunks_mut(BLOCK))
                .enumerate()
            {
                block(k * BLOCK, mc, vc);
            }
        }
        (mean, variance)
    }
}
