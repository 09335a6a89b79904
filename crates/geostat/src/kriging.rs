//! Ordinary Kriging with PyKrige's system and exact-values behaviour.
//!
//! For `n` samples the kriging matrix is the symmetric indefinite
//! `(n + 1) x (n + 1)` matrix
//!
//! ```text
//! A = [ -Gamma  1 ]     Gamma_ij = gamma(|p_i - p_j|), Gamma_ii = 0
//!     [  1^T    0 ]
//! ```
//!
//! and for a target `t` the right-hand side is `b_i = -gamma(|p_i - t|)`
//! (`b_i = 0` where the distance is at most 1e-10: PyKrige's exact values),
//! `b_n = 1`. The weights are `x = A^-1 b`, the mean `sum_i x_i z_i` and the
//! kriging variance `-(x . b)`.
//!
//! `A` is factored once, with faer's Bunch-Kaufman `P A P^T = L B L^T` (`L`
//! unit lower triangular, `B` block diagonal with 1x1 and 2x2 blocks), never
//! inverted. With `y = L^-1 P b`:
//!
//! * mean = `y . w` with `w = B^-1 L^-1 P [z; 0]`, computed once;
//! * variance = `-(y^T B^-1 y)`.
//!
//! So each target costs one unit-triangular solve, fused with the mean and
//! variance sums; targets are processed in blocks of up to 256, stored
//! row-major and vectorised across targets (AVX-512, AVX2 or scalar, picked
//! at run time), in a buffer allocated once per call. On a [`Grid`] whose
//! nodes carry all the samples (samples at grid cells, as when a field is
//! sampled cell by cell) the right-hand sides are read from a table of
//! `gamma` by cell offset, computed once per call.
//!
//! **All values equal.** PyKrige cannot fit a variogram then (its bounds
//! collapse) and raises. Here a fitted model becomes the zero-sill model and
//! the kriging model is constant: mean = the common value, variance = 0
//! everywhere, weights `1/n`. With a *given* variogram, constant values are
//! kriged as usual (the mean is the constant, the variance that of the model).

use faer::{Mat, Par};

use crate::error::GeostatError;
use crate::experimental::ExperimentalVariogram;
use crate::fit::{FitOptions, FitReport, fit_variogram};
pub use crate::options::{Anisotropy, EXACT_EPS, KrigingOptions, MAX_NEIGHBORS};

use crate::validate_samples;
use crate::variogram::Variogram;

pub use crate::grid::Grid;
use crate::solve::{
    Factor, Scratch, invert_b, pair_distances, rhs_column, solve_blocks, solve_grid_rows,
};

/// Multiply-adds (targets x samples^2 / 2) above which a prediction called
/// from outside rayon's pool is split over it. The calling thread works
/// from the start and the pool threads it wakes join late (a cross-core
/// wake-up, tens of microseconds on a VM), so the split's gain varies:
/// measured from a main thread, two cores, 32 x 32: n = 50 (1.3M) 297 ->
/// 165 us best, 315 -> 300 us median; n = 30 (0.46M) 128 -> 76 best, 135 ->
/// 125 median; n = 15 (0.12M) 48 -> 38 best, 56 -> 52 median. From 2^20
/// the median no longer loses.
const PARALLEL_WORK: usize = 1 << 20;

/// The same threshold for a call made on one of the pool's threads (inside
/// a `ThreadPool::install`, as `ipp bench krige --threads` and the
/// evaluation's episodes run): that thread takes its share of the blocks
/// at once and only the other threads wake, so the split pays early
/// (measured: fit + 32 x 32 grid, two threads against one, n = 15 (115k)
/// 83 -> 67-77 us, n = 25 153 -> 108-110 us, n = 50 376 -> 243 us; n = 10,
/// 51k, stays on one thread).
const IN_POOL_WORK: usize = 1 << 16;

/// The targets of the prediction a global model is assumed to make next
/// (a 32 x 32 grid, as an episode's map): where it would be split, building
/// the model wakes the pool's other threads ([`crate::solve::warm_pool`]),
/// from 12 samples inside a pool and 46 outside. Measured on a Zen 5 VM
/// (`ipp bench krige --threads 2`, in a pool; medians of 4,000 calls,
/// alternating runs): n = 50 80-82 us without the wake-up, 59.5-62.1 with
/// it, one thread 76.5-80.0; n = 25 37.6-37.7, 30.6-31.0 and 36.5-36.7;
/// n = 15 25.5-26.4 and 22.3-22.8 (one thread 24.4-24.9) in one spell,
/// 28.5-28.7 and 28.6-29.6 in a slower one.
const WARM_TARGETS: usize = 1024;

/// Whether [`Parallelism::Rayon`] splits a prediction of `work`
/// multiply-adds: from [`IN_POOL_WORK`] on one of rayon's threads, from
/// [`PARALLEL_WORK`] outside, with more than one thread. The work is
/// compared first: asking rayon its thread count starts its pool, which a
/// small prediction never needs.
fn splits(work: usize) -> bool {
    let threshold = if rayon::current_thread_index().is_some() {
        IN_POOL_WORK
    } else {
        PARALLEL_WORK
    };
    work >= threshold && rayon::current_num_threads() > 1
}

/// How a prediction uses threads. Results are bit-identical either way
/// (every target takes the same arithmetic, whichever block and thread
/// solves it).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub enum Parallelism {
    /// Split large predictions over rayon's current pool: the global one
    /// (`RAYON_NUM_THREADS` sets its size) or the pool a
    /// `ThreadPool::install` runs it in. The default.
    #[default]
    Rayon,
    /// This thread only.
    Sequential,
    /// Split every prediction over rayon's current pool, however small
    /// (what `examples/stages.rs` uses to measure where a split pays).
    Split,
}

/// Where the variogram comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum VariogramSpec {
    /// Fit it to the samples' experimental variogram.
    Fit(FitOptions),
    /// Use these parameters.
    Given(Variogram),
}

impl From<FitOptions> for VariogramSpec {
    fn from(o: FitOptions) -> Self {
        VariogramSpec::Fit(o)
    }
}

impl From<Variogram> for VariogramSpec {
    fn from(v: Variogram) -> Self {
        VariogramSpec::Given(v)
    }
}

/// The anisotropy transform of a model's samples and targets.
#[derive(Copy, Clone, Debug, PartialEq)]
struct Transform {
    cx: f64,
    cy: f64,
    cos: f64,
    sin: f64,
    scaling: f64,
}

impl Transform {
    /// The transform of `a` about the centre of the samples' bounding box,
    /// and the samples transformed.
    fn of(a: Anisotropy, xs: &[f64], ys: &[f64]) -> (Transform, Vec<f64>, Vec<f64>) {
        let span = |v: &[f64]| {
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                    (l.min(x), h.max(x))
                });
            (hi + lo) / 2.0
        };
        let rad = -a.angle * std::f64::consts::PI / 180.0;
        let t = Transform {
            cx: span(xs),
            cy: span(ys),
            cos: rad.cos(),
            sin: rad.sin(),
            scaling: a.scaling,
        };
        let (ax, ay) = xs.iter().zip(ys).map(|(&x, &y)| t.apply(x, y)).unzip();
        (t, ax, ay)
    }

    /// PyKrige's `_adjust_for_anisotropy` of one point.
    fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let (x1, y1) = (x - self.cx, y - self.cy);
        let xr = self.cos * x1 - self.sin * y1;
        let yr = self.sin * x1 + self.cos * y1;
        (xr + self.cx, self.scaling * yr + self.cy)
    }
}

/// Whether a model's variogram was fitted or given.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum VariogramSource {
    /// Fitted to the experimental variogram.
    Fitted,
    /// Given by the caller.
    Given,
}

impl VariogramSource {
    /// `"fitted"` or `"given"`, as in the fixtures.
    pub fn name(self) -> &'static str {
        match self {
            VariogramSource::Fitted => "fitted",
            VariogramSource::Given => "given",
        }
    }
}

/// Mean and kriging variance at one target.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Prediction {
    /// Kriged mean.
    pub mean: f64,
    /// Kriging variance (may be a rounding error below 0 at sample points).
    pub variance: f64,
}

/// Predictions on a [`Grid`], row-major (index `j * nx + i`).
///
/// Reusing one value across [`OrdinaryKriging::predict_grid_into`] calls
/// also reuses its scratch space, so repeated predictions allocate nothing.
#[derive(Clone, Debug, Default)]
pub struct GridPrediction {
    /// Nodes along x.
    pub nx: usize,
    /// Nodes along y.
    pub ny: usize,
    /// Kriged mean per node.
    pub mean: Vec<f64>,
    /// Kriging variance per node.
    pub variance: Vec<f64>,
    scratch: Scratch,
}

impl GridPrediction {
    /// A prediction from its parts (for the crate's other models).
    pub(crate) fn from_parts(nx: usize, ny: usize, mean: Vec<f64>, variance: Vec<f64>) -> Self {
        GridPrediction {
            nx,
            ny,
            mean,
            variance,
            scratch: Scratch::default(),
        }
    }
}

impl PartialEq for GridPrediction {
    /// Compares the predictions, not the scratch space.
    fn eq(&self, other: &Self) -> bool {
        self.nx == other.nx
            && self.ny == other.ny
            && self.mean == other.mean
            && self.variance == other.variance
    }
}

/// Kriging weights at one target.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    /// One weight per sample, in the samples' order; they sum to 1.
    pub weights: Vec<f64>,
    /// The Lagrange multiplier (the last entry of `A^-1 b`).
    pub lagrange: f64,
}

#[derive(Clone, Debug)]
enum Solver {
    Constant(f64),
    Lblt(Box<Factor>),
    Local(Box<crate::local::Local>),
}

/// An Ordinary Kriging model: samples, a variogram and the factored system.
///
/// ```
/// use ipp_geostat::{FitOptions, Grid, ModelKind, OrdinaryKriging};
/// let xs = [1.0, 5.0, 9.0, 3.0, 7.0];
/// let ys = [2.0, 8.0, 3.0, 6.0, 1.0];
/// let zs = [20.1, 21.4, 19.8, 20.9, 20.0];
/// let ok = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::new(ModelKind::Spherical)).unwrap();
/// let p = ok.predict(5.0, 8.0).unwrap();
/// assert!((p.mean - 21.4).abs() < 1e-9 && p.variance.abs() < 1e-9);
/// let grid = ok.predict_grid(&Grid::cells(10, 10));
/// assert_eq!(grid.mean.len(), 100);
/// ```
///
/// Its `Debug` shows the samples' count, the variogram and its source, not
/// the factorization.
#[derive(Clone)]
pub struct OrdinaryKriging {
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    variogram: Variogram,
    source: VariogramSource,
    fit: Option<FitReport>,
    solver: Solver,
    parallelism: Parallelism,
    /// The anisotropy transform, if any, and the samples in its space.
    transform: Option<(Transform, Vec<f64>, Vec<f64>)>,
    exact: bool,
    /// The variogram's own nugget when [`KrigingOptions::nugget_floor`]
    /// replaced it.
    nugget_raised: Option<f64>,
}

impl std::fmt::Debug for OrdinaryKriging {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrdinaryKriging")
            .field("samples", &self.xs.len())
            .field("variogram", &self.variogram)
            .field("source", &self.source)
            .field("constant", &self.is_constant())
            .field("parallelism", &self.parallelism)
            .field("anisotropy", &self.transform.is_some())
            .field("exact_values", &self.exact)
            .field("nugget_raised", &self.nugget_raised)
            .field("neighbors", &self.neighbors())
            .finish()
    }
}

impl OrdinaryKriging {
    /// This model predicting with `parallelism` (default
    /// [`Parallelism::Rayon`]).
    ///
    /// ```
    /// use ipp_geostat::{FitOptions, Grid, OrdinaryKriging, Parallelism};
    /// let (xs, ys, zs) = ([1.0, 5.0, 9.0], [2.0, 8.0, 3.0], [20.1, 21.4, 19.8]);
    /// let ok = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::default()).unwrap();
    /// let one = ok.clone().with_parallelism(Parallelism::Sequential);
    /// let g = Grid::cells(300, 300);
    /// assert_eq!(ok.predict_grid(&g), one.predict_grid(&g));
    /// ```
    pub fn with_parallelism(mut self, parallelism: Parallelism) -> Self {
        self.parallelism = parallelism;
        self
    }

    /// The variogram's own nugget when [`KrigingOptions::nugget_floor`]
    /// raised it (the system was singular with it); `None` otherwise.
    pub fn nugget_raised(&self) -> Option<f64> {
        self.nugget_raised
    }

    /// The neighbours per target of a local model
    /// ([`KrigingOptions::neighbors`] below the number of samples); `None`
    /// for global kriging.
    pub fn neighbors(&self) -> Option<usize> {
        match &self.solver {
            Solver::Local(l) => Some(l.k()),
            _ => None,
        }
    }

    /// A target in the space of the factored samples (anisotropy applied).
    #[inline]
    fn target(&self, x: f64, y: f64) -> (f64, f64) {
        match &self.transform {
            None => (x, y),
            Some((t, _, _)) => t.apply(x, y),
        }
    }

    /// The samples' coordinates in that space.
    pub(crate) fn space_samples(&self) -> (&[f64], &[f64]) {
        match &self.transform {
            None => (&self.xs, &self.ys),
            Some((_, ax, ay)) => (ax, ay),
        }
    }

    /// Whether a prediction of `targets` targets runs on several threads.
    fn parallel(&self, targets: usize) -> bool {
        let per_target = match &self.solver {
            Solver::Local(l) => l.work_per_target(),
            _ => self.xs.len().pow(2) / 2,
        };
        match self.parallelism {
            Parallelism::Sequential => false,
            Parallelism::Split => true,
            Parallelism::Rayon => splits(targets.saturating_mul(per_target)),
        }
    }

    /// The checks [`OrdinaryKriging::with_options`] makes of its samples
    /// before any work (equal lengths, enough points for `variogram`: 1
    /// given, 2 to fit; finite values; coordinates in range), alone: how a
    /// caller refuses bad samples before it defers a fit.
    ///
    /// ```
    /// use ipp_geostat::{FitOptions, ModelKind, OrdinaryKriging, VariogramSpec};
    /// let fit = VariogramSpec::Fit(FitOptions::new(ModelKind::Spherical));
    /// assert!(OrdinaryKriging::check_samples(&[0.0, 1.0], &[0.0, 1.0], &[1.0, 2.0], &fit).is_ok());
    /// assert!(OrdinaryKriging::check_samples(&[0.0, 1.0], &[0.0, 1.0], &[1.0, f64::NAN], &fit).is_err());
    /// ```
    pub fn check_samples(
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        variogram: &VariogramSpec,
    ) -> Result<(), GeostatError> {
        let needed = match variogram {
            VariogramSpec::Fit(_) => 2,
            VariogramSpec::Given(_) => 1,
        };
        validate_samples(xs, ys, zs, needed, "kriging")
    }

    /// Builds the model from samples `(xs[i], ys[i], zs[i])` and a fitted or
    /// given variogram, and factors the kriging system.
    ///
    /// Errors: length mismatch, NaN or infinite inputs, too few points (1
    /// with a given variogram, 2 to fit one), two samples within 1e-10 of
    /// each other, invalid variogram parameters or fit options, a singular
    /// system.
    pub fn new(
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        variogram: impl Into<VariogramSpec>,
    ) -> Result<Self, GeostatError> {
        Self::with_options(xs, ys, zs, variogram, &KrigingOptions::default())
    }

    /// [`OrdinaryKriging::new`] with `options` (anisotropy, exact values).
    /// With anisotropy, the variogram is fitted (or used) on distances in
    /// the transformed space, as PyKrige does, and every target is
    /// transformed the same way. Errors as `new`, and a scaling that is not
    /// positive or an angle that is not finite.
    pub fn with_options(
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        variogram: impl Into<VariogramSpec>,
        options: &KrigingOptions,
    ) -> Result<Self, GeostatError> {
        let spec = variogram.into();
        Self::check_samples(xs, ys, zs, &spec)?;
        let local_k = options.check(xs.len())?;
        // Where a global model's prediction of a 32 x 32 grid would be
        // split, the pool's other threads wake while it fits and factors.
        if local_k.is_none()
            && splits((xs.len().saturating_pow(2) / 2).saturating_mul(WARM_TARGETS))
        {
            crate::solve::warm_pool();
        }
        let transform = options.anisotropy.map(|a| Transform::of(a, xs, ys));
        let (oxs, oys) = (xs, ys);
        let (xs, ys) = match &transform {
            Some((_, ax, ay)) => (&ax[..], &ay[..]),
            None => (xs, ys),
        };
        let duplicate = |(i, j): (usize, usize)| GeostatError::DuplicatePoint {
            first: i,
            second: j,
            x: oxs[i],
            y: oys[i],
            distance: (xs[i] - xs[j]).hypot(ys[i] - ys[j]),
        };
        // Global: pair distances (i < j, PyKrige's pdist order), duplicates
        // rejected. Local: the samples' tree finds duplicates instead.
        let (d, local) = match local_k {
            Some(k) => (
                Vec::new(),
                Some(crate::local::Local::new(xs, ys, zs, k).map_err(duplicate)?),
            ),
            None => (pair_distances(xs, ys).map_err(duplicate)?, None),
        };
        let constant = zs.iter().all(|&z| z == zs[0]);
        let (variogram, source, fit) = match spec {
            VariogramSpec::Given(v) => {
                v.validate()?;
                (v, VariogramSource::Given, None)
            }
            VariogramSpec::Fit(opts) => {
                let report = fit_to(xs, ys, zs, &d, local.is_some(), &opts)?;
                (report.variogram, VariogramSource::Fitted, Some(report))
            }
        };
        let mut variogram = variogram;
        let mut nugget_raised = None;
        let solver = if constant && source == VariogramSource::Fitted {
            Solver::Constant(zs[0])
        } else if let Some(l) = local {
            Solver::Local(Box::new(l))
        } else {
            let fitted = source == VariogramSource::Fitted;
            let (f, used, raised) =
                Self::factor_or_raise(xs, ys, zs, variogram, &d, options.nugget_floor, fitted)?;
            (variogram, nugget_raised) = (used, raised);
            Solver::Lblt(Box::new(f))
        };
        Ok(OrdinaryKriging {
            xs: oxs.to_vec(),
            ys: oys.to_vec(),
            zs: zs.to_vec(),
            variogram,
            source,
            fit,
            solver,
            parallelism: Parallelism::default(),
            transform,
            exact: options.exact_values,
            nugget_raised,
        })
    }

    /// The system factored with `variogram`; where it is singular and the
    /// nugget is below `floor`, factored again with the nugget raised to it
    /// (the opt-in fallback, which regularises the system). Gives the
    /// factor, the variogram used and the nugget it replaced.
    fn factor_or_raise(
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        variogram: Variogram,
        d: &[f64],
        floor: Option<f64>,
        fitted: bool,
    ) -> Result<(Factor, Variogram, Option<f64>), GeostatError> {
        let singular = |pivot, variogram| GeostatError::SingularSystem {
            pivot,
            size: xs.len() + 1,
            variogram,
            fitted,
        };
        match Self::factor(xs, ys, zs, &variogram, d) {
            Ok(f) => Ok((f, variogram, None)),
            Err(pivot) => match floor {
                Some(floor) if floor > variogram.nugget() => {
                    let (mut p, len) = variogram.params();
                    p[len - 1] = floor;
                    let raised = variogram.kind().with_params(&p[..len])?;
                    let f = Self::factor(xs, ys, zs, &raised, d)
                        .map_err(|pivot| singular(pivot, raised))?;
                    Ok((f, raised, Some(variogram.nugget())))
                }
                _ => Err(singular(pivot, variogram)),
            },
        }
    }

    fn factor(
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        v: &Variogram,
        d: &[f64],
    ) -> Result<Factor, usize> {
        let n = xs.len();
        let n1 = n + 1;
        // The lower triangle, column-major (column i: the samples after i,
        // then the border's 1): the factorization reads no more.
        let mut a = vec![0.0; n1 * n1];
        let mut k = 0;
        for i in 0..n {
            let col = &mut a[i * n1 + i + 1..(i + 1) * n1];
            v.neg_gamma_into(&d[k..k + n - 1 - i], &mut col[..n - 1 - i], None);
            col[n - 1 - i] = 1.0;
            k += n - 1 - i;
        }
        // The largest entry of the lower triangle: the border's 1 or a
        // variogram value (the diagonal and upper part are zero).
        let scale = (0..n).fold(if n > 0 { 1.0f64 } else { 0.0 }, |m, i| {
            a[i * n1 + i + 1..i * n1 + n]
                .iter()
                .fold(m, |m, x| m.max(x.abs()))
        });
        let parts = crate::lblt::factor_any(a, n1);
        let (binv_diag, binv_off) = invert_b(&parts.diag, &parts.sub, scale)?;
        let fwd = &parts.fwd;
        let mut px = vec![0.0; n1];
        let mut py = vec![0.0; n1];
        let mut orig = vec![usize::MAX; n1];
        let mut constraint = 0;
        let mut zp = Mat::<f64>::zeros(n1, 1);
        for (r, &o) in fwd.iter().enumerate() {
            if o == n {
                constraint = r;
            } else {
                px[r] = xs[o];
                py[r] = ys[o];
                orig[r] = o;
                zp[(r, 0)] = zs[o];
            }
        }
        // faer's solve reads the strict lower part only (unit diagonal).
        faer::linalg::triangular_solve::solve_unit_lower_triangular_in_place(
            faer::MatRef::from_column_major_slice(&parts.l, n1, n1),
            zp.as_mut(),
            Par::Seq,
        );
        let mut w = vec![0.0; n1];
        for r in 0..n1 {
            let mut s = binv_diag[r] * zp[(r, 0)];
            if r + 1 < n1 {
                s += binv_off[r] * zp[(r + 1, 0)];
            }
            if r > 0 {
                s += binv_off[r - 1] * zp[(r - 1, 0)];
            }
            w[r] = s;
        }
        if !w.iter().all(|v| v.is_finite()) {
            return Err(0);
        }
        Ok(Factor {
            lpack: parts.negated_packed(),
            lgroups: parts.negated_groups(),
            px,
            py,
            constraint,
            orig,
            binv_diag,
            binv_off,
            w,
        })
    }

    /// The variogram in use.
    pub fn variogram(&self) -> &Variogram {
        &self.variogram
    }

    /// Whether the variogram was fitted or given.
    pub fn variogram_source(&self) -> VariogramSource {
        self.source
    }

    /// The fit (experimental variogram, problem, cost) when the variogram
    /// was fitted.
    pub fn fit_report(&self) -> Option<&FitReport> {
        self.fit.as_ref()
    }

    /// True when the samples were all equal and the variogram fitted: the
    /// model is constant (see the [module docs](self)).
    pub fn is_constant(&self) -> bool {
        matches!(self.solver, Solver::Constant(_))
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.xs.len()
    }

    /// Always false: a model has at least one sample.
    pub fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    /// The samples `(xs, ys, zs)`.
    pub fn samples(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.xs, &self.ys, &self.zs)
    }

    /// The experimental variogram of the samples in `n_lags` bins, on the
    /// model's distances (anisotropy applied): PyKrige's `lags` and
    /// `semivariance`, which it reports whether the variogram was fitted
    /// or given. Errors: `n_lags` 0, fewer than 2 samples.
    ///
    /// ```
    /// use ipp_geostat::{OrdinaryKriging, Variogram};
    /// let v = Variogram::Linear { slope: 1.0, nugget: 0.0 };
    /// let ok = OrdinaryKriging::new(&[0.0, 1.0, 3.0], &[0.0, 0.0, 0.0], &[1.0, 2.0, 4.0], v)?;
    /// let ev = ok.experimental_variogram(2)?;
    /// assert_eq!(ev.lags.len(), ev.semivariance.len());
    /// # Ok::<(), ipp_geostat::GeostatError>(())
    /// ```
    pub fn experimental_variogram(
        &self,
        n_lags: usize,
    ) -> Result<ExperimentalVariogram, GeostatError> {
        let (xs, ys) = self.space_samples();
        ExperimentalVariogram::new(xs, ys, &self.zs, n_lags)
    }

    /// Mean and variance at one target.
    pub fn predict(&self, x: f64, y: f64) -> Result<Prediction, GeostatError> {
        let mut m = [0.0];
        let mut v = [0.0];
        self.predict_points_into(&[x], &[y], &mut m, &mut v)?;
        Ok(Prediction {
            mean: m[0],
            variance: v[0],
        })
    }

    /// Mean and variance at the targets `(xs[k], ys[k])`, as two new
    /// vectors (see [`OrdinaryKriging::predict_points_into`] to reuse
    /// buffers).
    ///
    /// ```
    /// use ipp_geostat::{OrdinaryKriging, Variogram};
    /// let v = Variogram::Linear { slope: 1.0, nugget: 0.0 };
    /// let ok = OrdinaryKriging::new(&[0.0, 2.0], &[0.0, 0.0], &[1.0, 3.0], v).unwrap();
    /// let (mean, variance) = ok.predict_points(&[0.0, 1.0], &[0.0, 0.0]).unwrap();
    /// assert!((mean[0] - 1.0).abs() < 1e-12 && (mean[1] - 2.0).abs() < 1e-12);
    /// assert!(variance[1] > 0.0);
    /// ```
    pub fn predict_points(
        &self,
        xs: &[f64],
        ys: &[f64],
    ) -> Result<(Vec<f64>, Vec<f64>), GeostatError> {
        let (mut mean, mut variance) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
        self.predict_points_into(xs, ys, &mut mean, &mut variance)?;
        Ok((mean, variance))
    }

    /// Mean and variance at the targets `(xs[k], ys[k])`, written into
    /// `mean` and `variance` (each as long as `xs`).
    pub fn predict_points_into(
        &self,
        xs: &[f64],
        ys: &[f64],
        mean: &mut [f64],
        variance: &mut [f64],
    ) -> Result<(), GeostatError> {
        let m = xs.len();
        if ys.len() != m {
            return Err(GeostatError::LengthMismatch {
                xs: m,
                ys: ys.len(),
                zs: m,
            });
        }
        for (name, buf) in [("mean", mean.len()), ("variance", variance.len())] {
            if buf != m {
                return Err(GeostatError::BufferLength {
                    name,
                    got: buf,
                    expected: m,
                });
            }
        }
        crate::check_coordinates("x", xs)?;
        crate::check_coordinates("y", ys)?;
        match &self.solver {
            Solver::Constant(c) => {
                mean.fill(*c);
                variance.fill(0.0);
            }
            Solver::Local(l) => {
                self.predict_local(l, 1, mean, variance, |t| self.target(xs[t], ys[t]));
            }
            Solver::Lblt(f) => {
                let (v, exact) = (self.variogram, self.exact);
                solve_blocks(f, m, mean, variance, self.parallel(m), |t, col| {
                    let (tx, ty) = self.target(xs[t], ys[t]);
                    rhs_column(f, v, exact, tx, ty, col);
                });
            }
        }
        Ok(())
    }

    /// Mean and variance on every node of `grid`. The scratch space (the
    /// grid's offset distances, the offset table) is this thread's from its
    /// previous call, kept up to 1 MB, and the right-hand sides go to the
    /// thread's block buffer, so a loop of refits allocates and fills only
    /// the results.
    pub fn predict_grid(&self, grid: &Grid) -> GridPrediction {
        let mut out = GridPrediction {
            scratch: crate::solve::take_scratch(),
            ..GridPrediction::default()
        };
        self.predict_grid_into(grid, &mut out);
        crate::solve::keep_scratch(std::mem::take(&mut out.scratch));
        out
    }

    /// As [`OrdinaryKriging::predict_grid`], reusing `out`'s buffers.
    // Long: a numeric kernel, the grid's three solve paths (constant, local, factored: by cell-offset table or by target) share its buffers.
    pub fn predict_grid_into(&self, grid: &Grid, out: &mut GridPrediction) {
        let len = grid.len();
        out.nx = grid.nx;
        out.ny = grid.ny;
        out.mean.resize(len, 0.0);
        out.variance.resize(len, 0.0);
        let f = match &self.solver {
            Solver::Constant(c) => {
                out.mean.fill(*c);
                out.variance.fill(0.0);
                return;
            }
            Solver::Local(l) => {
                let nx = grid.nx;
                self.predict_local(l, nx, &mut out.mean, &mut out.variance, |t| {
                    self.target(grid.x(t % nx), grid.y(t / nx))
                });
                return;
            }
            Solver::Lblt(f) => f,
        };
        let (v, exact) = (self.variogram, self.exact);
        let nx = grid.nx;
        // Samples on grid nodes: read -gamma from a table by cell offset
        // (in the samples' own space only: not with anisotropy).
        let nodes: Option<Vec<(usize, usize)>> = if self.transform.is_some() {
            None
        } else {
            f.orig
                .iter()
                .enumerate()
                .filter(|(_, o)| **o != usize::MAX)
                .map(|(r, _)| grid.node_of(f.px[r], f.py[r]))
                .collect()
        };
        if let Some(nodes) = nodes {
            let ny = grid.ny;
            let sc = &mut out.scratch;
            // Offset distances depend on the grid only: kept between calls,
            // in the table's layout (see Scratch::table).
            let key = (nx, ny, grid.dx.to_bits(), grid.dy.to_bits());
            let width = 2 * nx - 1;
            if sc.dist_key != Some(key) {
                sc.dist.clear();
                for j in 0..ny {
                    let ddy = j as f64 * grid.dy;
                    sc.dist.extend((0..width).map(|i| {
                        let ddx = i.abs_diff(nx - 1) as f64 * grid.dx;
                        (ddx * ddx + ddy * ddy).sqrt()
                    }));
                }
                sc.dist_key = Some(key);
            }
            // -gamma by offset (0 at offset 0 for exact values), in one
            // pass over the table.
            sc.table.resize(width * ny, 0.0);
            v.neg_gamma_into(&sc.dist, &mut sc.table, exact.then_some(EXACT_EPS));
            // Node per pivot row; the border row gets a dummy entry.
            sc.node_r.clear();
            sc.node_r.resize(f.px.len(), (0, 0));
            let mut it = nodes.into_iter();
            for (r, o) in f.orig.iter().enumerate() {
                if *o != usize::MAX {
                    sc.node_r[r] = it.next().unwrap_or((0, 0));
                }
            }
            let parallel = self.parallel(len);
            solve_grid_rows(f, nx, ny, sc, parallel, &mut out.mean, &mut out.variance);
        } else {
            let parallel = self.parallel(len);
            solve_blocks(
                f,
                len,
                &mut out.mean,
                &mut out.variance,
                parallel,
                |t, col| {
                    let (tx, ty) = self.target(grid.x(t % nx), grid.y(t / nx));
                    rhs_column(f, v, exact, tx, ty, col);
                },
            );
        }
    }

    /// The kriging weights at a target (the first `n` entries of
    /// `A^-1 b`), computed by a full solve with the factorization.
    pub fn weights(&self, x: f64, y: f64) -> Result<Weights, GeostatError> {
        crate::check_coordinates("x", &[x])?;
        crate::check_coordinates("y", &[y])?;
        let n = self.xs.len();
        match &self.solver {
            Solver::Constant(_) => Ok(Weights {
                weights: vec![1.0 / n as f64; n],
                lagrange: 0.0,
            }),
            Solver::Local(l) => {
                let (x, y) = self.target(x, y);
                let (weights, lagrange) =
                    l.weights(&self.variogram, self.exact, x, y)
                        .ok_or_else(|| GeostatError::SingularSystem {
                            pivot: 0,
                            size: l.k() + 1,
                            variogram: self.variogram,
                            fitted: self.source == VariogramSource::Fitted,
                        })?;
                Ok(Weights { weights, lagrange })
            }
            Solver::Lblt(f) => {
                let (x, y) = self.target(x, y);
                let mut col = vec![0.0; n + 1];
                rhs_column(f, self.variogram, self.exact, x, y, &mut col);
                f.solve(&mut col);
                let mut weights = vec![0.0; n];
                for (r, &o) in f.orig.iter().enumerate() {
                    if o != usize::MAX {
                        weights[o] = col[r];
                    }
                }
                Ok(Weights {
                    weights,
                    lagrange: col[f.constraint],
                })
            }
        }
    }
}

impl OrdinaryKriging {
    /// Local kriging of targets `0..mean.len()`, `target(t)` giving each
    /// one's coordinates in the samples' space; `row` is the grid's width
    /// (targets row-major), 1 for scattered targets. Blocks of targets
    /// (whole grid rows) go to rayon's pool when large. Each target's
    /// numbers do not depend on the block or thread that solves it (a
    /// reused factorization is the one factoring again would give).
    fn predict_local(
        &self,
        l: &crate::local::Local,
        row: usize,
        mean: &mut [f64],
        variance: &mut [f64],
        target: impl Fn(usize) -> (f64, f64) + Sync,
    ) {
        use crate::local::{LOCAL_BLOCK, LocalScratch};
        use rayon::prelude::*;
        let (v, exact) = (self.variogram, self.exact);
        // Compiled for the CPU's vector units (pulp's runtime dispatch),
        // for the small LU's row updates and the solves' dot products.
        let run = |start: usize, mc: &mut [f64], vc: &mut [f64], s: &mut LocalScratch| {
            pulp::Arch::new().dispatch(|| {
                for (c, (m, var)) in mc.iter_mut().zip(vc.iter_mut()).enumerate() {
                    let t = start + c;
                    let col = (row > 1).then_some(t % row);
                    (*m, *var) = l.predict(&v, exact, target(t), col, s);
                }
            })
        };
        let block = if row > 1 {
            LOCAL_BLOCK.div_ceil(row) * row
        } else {
            LOCAL_BLOCK
        };
        if self.parallel(mean.len()) {
            mean.par_chunks_mut(block)
                .zip(variance.par_chunks_mut(block))
                .enumerate()
                .for_each_init(
                    || LocalScratch::new(l.k(), row),
                    |s, (b, (mc, vc))| run(b * block, mc, vc, s),
                );
        } else {
            run(0, mean, variance, &mut LocalScratch::new(l.k(), row));
        }
    }
}

/// The variogram fitted as `opts` says to the samples' experimental
/// variogram: from the pair distances `d` (global), or binned as the pairs
/// are visited, in the memory of the bins only (`streamed`: local kriging,
/// which is for many samples).
fn fit_to(
    xs: &[f64],
    ys: &[f64],
    zs: &[f64],
    d: &[f64],
    streamed: bool,
    opts: &FitOptions,
) -> Result<FitReport, GeostatError> {
    opts.validate()?;
    let ev = if streamed {
        ExperimentalVariogram::streamed(xs, ys, zs, opts.lags())
    } else {
        let n = xs.len();
        let mut g = vec![0.0; d.len()];
        let mut k = 0;
        for i in 0..n {
            let zi = zs[i];
            for (gv, &zj) in g[k..k + n - 1 - i].iter_mut().zip(&zs[i + 1..]) {
                *gv = 0.5 * (zi - zj).powi(2);
            }
            k += n - 1 - i;
        }
        ExperimentalVariogram::from_pairs(d, &g, opts.lags())?
    };
    fit_variogram(&ev, opts)
}
