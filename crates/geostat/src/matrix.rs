//! Kriging on given variogram matrices: any distance, any variogram
//! function.
//!
//! [`OrdinaryKriging`](crate::OrdinaryKriging) and
//! [`UniversalKriging`](crate::UniversalKriging) compute Euclidean
//! distances and evaluate one of this crate's models themselves. This
//! module takes the semivariances instead, so that the caller chooses both:
//! great-circle distances on the sphere (PyKrige's
//! `coordinates_type="geographic"`), a variogram given as a function (a
//! Python callable, evaluated once on a whole distance matrix), a GSTools
//! model. The system is PyKrige's, with the drift columns `F` (`n x p`,
//! none for ordinary kriging) and the constant:
//!
//! ```text
//! A = [ -Gamma  F  1 ]     b = [ -gamma(t) ]
//!     [  F^T    0  0 ]         [  f(t)     ]
//!     [  1^T    0  0 ]         [  1        ]
//! ```
//!
//! `Gamma`'s diagonal is taken as 0 whatever is given (PyKrige fills it
//! with 0: a sample is its own exact value). The caller gives `b`'s
//! semivariances as it wants them (PyKrige zeroes those within 1e-10 of a
//! sample when `exact_values`). Weights `x = A^-1 b`, mean `x[..n] . z`,
//! variance `-(x . b)`.
//!
//! [`Inverse`] chooses how `A` is inverted: factored ([`Inverse::Factor`],
//! faer's Bunch-Kaufman `LBL^T`, refused when singular), or by
//! pseudo-inverse, PyKrige's `pseudo_inv=True` ([`Inverse::Pinv`] from the
//! SVD, [`Inverse::Pinvh`] from the symmetric eigendecomposition; both
//! drop singular values below `max(rows, cols) * eps` times the largest,
//! scipy's default), which krigs redundant samples (two values at one
//! place) to their mean.
//!
//! ```
//! use ipp_geostat::matrix::{Inverse, MatrixKriging};
//! // Two samples at one place and one beside them, linear variogram
//! // gamma(h) = h: the pseudo-inverse krigs the pair to its mean.
//! let d = |a: f64, b: f64| (a - b).abs();
//! let xs = [0.0, 0.0, 1.0];
//! let gamma: Vec<f64> = xs.iter().flat_map(|&a| xs.iter().map(move |&b| d(a, b))).collect();
//! let m = MatrixKriging::new(&gamma, &[], 0, &[1.0, 3.0, 6.0], Inverse::Pinv)?;
//! let (mean, _var) = m.predict(&[0.0, 0.0, 1.0], &[])?;
//! assert!((mean[0] - 2.0).abs() < 1e-9);
//! // Factored, the same system is singular and refused.
//! assert!(MatrixKriging::new(&gamma, &[], 0, &[1.0, 3.0, 6.0], Inverse::Factor).is_err());
//! # Ok::<(), ipp_geostat::GeostatError>(())
//! ```

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

use crate::error::GeostatError;

/// How a [`MatrixKriging`] system is inverted (see the
/// [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inverse {
    /// Factored by `LBL^T`; a singular system is refused.
    Factor,
    /// Moore-Penrose pseudo-inverse from the SVD (scipy's `pinv`).
    Pinv,
    /// Pseudo-inverse from the symmetric eigendecomposition (scipy's
    /// `pinvh`).
    Pinvh,
}

impl Inverse {
    /// PyKrige's name (`"pinv"`, `"pinvh"`; `"factor"` for
    /// [`Inverse::Factor`]).
    pub fn name(self) -> &'static str {
        match self {
            Inverse::Factor => "factor",
            Inverse::Pinv => "pinv",
            Inverse::Pinvh => "pinvh",
        }
    }
}

impl std::str::FromStr for Inverse {
    type Err = GeostatError;
    fn from_str(s: &str) -> Result<Self, GeostatError> {
        [Inverse::Factor, Inverse::Pinv, Inverse::Pinvh]
            .into_iter()
            .find(|i| i.name() == s)
            .ok_or_else(|| {
                GeostatError::Matrix(format!("inverse '{s}': expected factor, pinv or pinvh"))
            })
    }
}

enum Solver {
    Lblt(Box<faer::linalg::solvers::Lblt<f64>>),
    /// An explicit (pseudo-)inverse.
    Dense(Mat<f64>),
}

/// A kriging system built from given semivariances (see the
/// [module docs](self)).
pub struct MatrixKriging {
    n: usize,
    p: usize,
    zs: Vec<f64>,
    solver: Solver,
}

impl std::fmt::Debug for MatrixKriging {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MatrixKriging")
            .field("samples", &self.n)
            .field("drift_terms", &self.p)
            .finish()
    }
}

fn check_finite(what: &str, v: &[f64]) -> Result<(), GeostatError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(GeostatError::Matrix(format!(
            "{what}[{i}] is {}, expected a finite number",
            v[i]
        ))),
        None => Ok(()),
    }
}

/// The bordered system of `gamma` (`n x n`, row-major) and `drift`
/// (`n x p`, row-major), diagonal 0.
fn system(gamma: &[f64], drift: &[f64], n: usize, p: usize) -> Mat<f64> {
    let q = n + p + 1;
    Mat::from_fn(q, q, |i, j| match (i < n, j < n) {
        (true, true) if i == j => 0.0,
        (true, true) => -gamma[i * n + j],
        (true, false) if j - n < p => drift[i * p + (j - n)],
        (true, false) => 1.0,
        (false, true) if i - n < p => drift[j * p + (i - n)],
        (false, true) => 1.0,
        (false, false) => 0.0,
    })
}

/// A factored system whose solution of a generic right-hand side grows
/// beyond this (relative to `|A| / |b|`, a lower bound on the condition
/// number) is singular to double precision.
const SINGULAR_GROWTH: f64 = 1e15;

/// `max|x| max|A| / max|b|` for `A x = b`, `b` a fixed generic vector: a
/// lower bound on `A`'s condition number (infinite or NaN when a pivot is
/// 0).
fn growth(a: &Mat<f64>, lblt: &faer::linalg::solvers::Lblt<f64>) -> f64 {
    let q = a.nrows();
    let b = Mat::from_fn(q, 1, |i, _| {
        1.0 + 0.5 * ((i as f64) * 0.7548776662466927).sin()
    });
    let mut x = b.clone();
    lblt.solve_in_place(x.as_mut());
    let top = |m: &Mat<f64>| {
        let mut t = 0.0f64;
        for j in 0..m.ncols() {
            for i in 0..m.nrows() {
                let v = m[(i, j)].abs();
                if v.is_nan() {
                    return f64::NAN;
                }
                t = t.max(v);
            }
        }
        t
    };
    top(&x) * top(a) / top(&b)
}

/// scipy's cutoff: values below `max(rows, cols) * eps` times the largest
/// are dropped.
fn cutoff(q: usize, largest: f64) -> f64 {
    q as f64 * f64::EPSILON * largest
}

/// The pseudo-inverse of the symmetric `a` by `inverse`.
fn pseudo_inverse(a: &Mat<f64>, inverse: Inverse) -> Result<Mat<f64>, GeostatError> {
    let q = a.nrows();
    let fail = |e: String| GeostatError::Matrix(format!("the pseudo-inverse failed: {e}"));
    let (u, s, v): (Mat<f64>, Vec<f64>, Mat<f64>) = match inverse {
        Inverse::Pinvh => {
            let e = a
                .self_adjoint_eigen(Side::Lower)
                .map_err(|e| fail(format!("{e:?}")))?;
            let s: Vec<f64> = (0..q).map(|k| e.S()[k]).collect();
            (e.U().to_owned(), s, e.U().to_owned())
        }
        _ => {
            let svd = a.svd().map_err(|e| fail(format!("{e:?}")))?;
            let s: Vec<f64> = (0..q).map(|k| svd.S()[k]).collect();
            (svd.U().to_owned(), s, svd.V().to_owned())
        }
    };
    let top = s.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let cut = cutoff(q, top);
    // A^+ = V diag(1/s) U^T over the kept values.
    let kept: Vec<(usize, f64)> = s
        .iter()
        .enumerate()
        .filter(|(_, x)| x.abs() > cut)
        .map(|(k, x)| (k, 1.0 / x))
        .collect();
    Ok(Mat::from_fn(q, q, |i, j| {
        kept.iter().map(|&(k, r)| v[(i, k)] * r * u[(j, k)]).sum()
    }))
}

impl MatrixKriging {
    /// The system of `n = zs.len()` samples: `gamma` their semivariances
    /// (`n x n`, row-major; the diagonal is not read), `drift` the values
    /// of `p` drift terms at them (`n x p`, row-major; empty for ordinary
    /// kriging), inverted by `inverse`.
    ///
    /// Errors: shapes that do not match, values not finite, no samples, a
    /// singular system with [`Inverse::Factor`].
    pub fn new(
        gamma: &[f64],
        drift: &[f64],
        p: usize,
        zs: &[f64],
        inverse: Inverse,
    ) -> Result<Self, GeostatError> {
        let n = zs.len();
        if n == 0 {
            return Err(GeostatError::TooFewPoints {
                what: "kriging",
                needed: 1,
                got: 0,
            });
        }
        if gamma.len() != n * n {
            return Err(GeostatError::Matrix(format!(
                "the variogram matrix has {} values, expected {n} x {n}",
                gamma.len()
            )));
        }
        if drift.len() != n * p {
            return Err(GeostatError::Matrix(format!(
                "the drift matrix has {} values, expected {n} x {p}",
                drift.len()
            )));
        }
        check_finite("z", zs)?;
        for i in 0..n {
            for j in 0..n {
                let g = gamma[i * n + j];
                if i != j && !g.is_finite() {
                    return Err(GeostatError::Matrix(format!(
                        "the variogram between samples {i} and {j} is {g}, expected a finite number"
                    )));
                }
            }
        }
        check_finite("drift", drift)?;
        let a = system(gamma, drift, n, p);
        let solver = match inverse {
            Inverse::Factor => {
                let lblt = a.lblt(Side::Lower);
                let growth = growth(&a, &lblt);
                if !growth.is_finite() || growth > SINGULAR_GROWTH {
                    return Err(GeostatError::Matrix(format!(
                        "the kriging system of {n} samples and {p} drift terms is singular \
                         (samples at one place, or dependent drift terms; condition above {growth:.1e}): \
                         use a pseudo-inverse"
                    )));
                }
                Solver::Lblt(Box::new(lblt))
            }
            _ => Solver::Dense(pseudo_inverse(&a, inverse)?),
        };
        Ok(MatrixKriging {
            n,
            p,
            zs: zs.to_vec(),
            solver,
        })
    }

    /// Samples.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there are no samples (never: [`MatrixKriging::new`] refuses
    /// them).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Mean and variance at `m` targets: `gamma` the semivariances between
    /// each target and the samples (`m x n`, row-major: as the caller wants
    /// them, PyKrige's zeroed within 1e-10 of a sample when exact),
    /// `drift` the drift terms' values at the targets (`m x p`).
    pub fn predict(
        &self,
        gamma: &[f64],
        drift: &[f64],
    ) -> Result<(Vec<f64>, Vec<f64>), GeostatError> {
        let (n, p) = (self.n, self.p);
        if !gamma.len().is_multiple_of(n) {
            return Err(GeostatError::Matrix(format!(
                "the targets' variogram matrix has {} values, not a multiple of {n} samples",
                gamma.len()
            )));
        }
        let m = gamma.len() / n;
        if drift.len() != m * p {
            return Err(GeostatError::Matrix(format!(
                "the targets' drift matrix has {} values, expected {m} x {p}",
                drift.len()
            )));
        }
        check_finite("the targets' variogram", gamma)?;
        check_finite("the targets' drift", drift)?;
        let q = n + p + 1;
        let b = Mat::from_fn(q, m, |i, t| {
            if i < n {
                -gamma[t * n + i]
            } else if i < n + p {
                drift[t * p + (i - n)]
            } else {
                1.0
            }
        });
        let x = match &self.solver {
            Solver::Lblt(l) => {
                let mut x = b.clone();
                l.solve_in_place(x.as_mut());
                x
            }
            Solver::Dense(inv) => inv * &b,
        };
        let mut mean = Vec::with_capacity(m);
        let mut var = Vec::with_capacity(m);
        for t in 0..m {
            mean.push((0..n).map(|i| x[(i, t)] * self.zs[i]).sum());
            var.push(-(0..q).map(|i| x[(i, t)] * b[(i, t)]).sum::<f64>());
        }
        Ok((mean, var))
    }
}

/// Ordinary kriging of each target from its own samples (a moving window,
/// PyKrige's `n_closest_points`): `gamma` the samples' semivariances
/// (`n x n`), `neighbors` the `k` sample indices of each target (`m x k`,
/// row-major), `gamma_t` the semivariances between each target and its
/// neighbours (`m x k`, in `neighbors`' order, as the caller wants them).
/// Each target's `(k + 1)` system is solved by LU with partial pivoting
/// (by the pseudo-inverse with `pseudo`).
pub fn predict_local(
    gamma: &[f64],
    zs: &[f64],
    neighbors: &[usize],
    k: usize,
    gamma_t: &[f64],
    pseudo: bool,
) -> Result<(Vec<f64>, Vec<f64>), GeostatError> {
    let n = zs.len();
    if gamma.len() != n * n
        || k == 0
        || !neighbors.len().is_multiple_of(k)
        || gamma_t.len() != neighbors.len()
    {
        return Err(GeostatError::Matrix(format!(
            "local kriging: {} semivariances for {n} samples, {} neighbours and {} target semivariances for k = {k}",
            gamma.len(),
            neighbors.len(),
            gamma_t.len()
        )));
    }
    if let Some(&bad) = neighbors.iter().find(|&&j| j >= n) {
        return Err(GeostatError::Matrix(format!(
            "local kriging: neighbour {bad} of {n} samples"
        )));
    }
    check_finite("the targets' variogram", gamma_t)?;
    let m = neighbors.len() / k;
    let (mut mean, mut var) = (Vec::with_capacity(m), Vec::with_capacity(m));
    let inverse = if pseudo {
        Inverse::Pinv
    } else {
        Inverse::Factor
    };
    // Each target's system is its own (k + 1) x (k + 1) solve; the
    // neighbours' values are gathered into buffers kept across targets.
    let (mut sub, mut z) = (Vec::with_capacity(k * k), Vec::with_capacity(k));
    for t in 0..m {
        let idx = &neighbors[t * k..(t + 1) * k];
        sub.clear();
        sub.extend(
            idx.iter()
                .flat_map(|&i| idx.iter().map(move |&j| gamma[i * n + j])),
        );
        z.clear();
        z.extend(idx.iter().map(|&i| zs[i]));
        let model = MatrixKriging::new(&sub, &[], 0, &z, inverse)?;
        let (mu, s2) = model.predict(&gamma_t[t * k..(t + 1) * k], &[])?;
        mean.push(mu[0]);
        var.push(s2[0]);
    }
    Ok((mean, var))
}

/// PyKrige's sequential cross-validation on given matrices (see
/// [`statistics`](crate::statistics)): sample `i` (from the second on)
/// kriged from samples `0..i`, its semivariances `gamma[j][i]` with the
/// first within 1e-10 of it (`dist`) taken as 0. Returns `(delta, sigma)`
/// of the kept samples (kriging variance at least 1e-10), which is what
/// PyKrige's `_find_statistics` keeps; `Q1`, `Q2`, `cR` follow from them.
pub fn sequential_statistics(
    gamma: &[f64],
    dist: &[f64],
    zs: &[f64],
    pseudo: bool,
) -> Result<(Vec<f64>, Vec<f64>), GeostatError> {
    let n = zs.len();
    if gamma.len() != n * n || dist.len() != n * n {
        return Err(GeostatError::Matrix(format!(
            "statistics: {} semivariances and {} distances for {n} samples",
            gamma.len(),
            dist.len()
        )));
    }
    const EPS: f64 = 1e-10;
    let inverse = if pseudo {
        Inverse::Pinv
    } else {
        Inverse::Factor
    };
    let (mut delta, mut sigma) = (Vec::new(), Vec::new());
    for i in 1..n {
        let sub: Vec<f64> = (0..i)
            .flat_map(|a| (0..i).map(move |b| gamma[a * n + b]))
            .collect();
        let mut g: Vec<f64> = (0..i).map(|j| gamma[j * n + i]).collect();
        if let Some(j) = (0..i).find(|&j| dist[j * n + i] <= EPS) {
            g[j] = 0.0;
        }
        let model = MatrixKriging::new(&sub, &[], 0, &zs[..i], inverse)?;
        let (mu, s2) = model.predict(&g, &[])?;
        if s2[0].abs() < EPS {
            continue;
        }
        let s = s2[0].sqrt();
        if s > EPS {
            delta.push(zs[i] - mu[0]);
            sigma.push(s);
        }
    }
    Ok((delta, sigma))
}
