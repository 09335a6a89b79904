//! A Gaussian process learned from past fields on a fixed, finite set of
//! locations (the cells of a grid, say): the *learned belief* of the
//! belief issue.
//!
//! From `m` training fields `F` (each a value per location) the prior is
//!
//! ```text
//! mean   mu = the fields' mean
//! C      = (1 - lambda) S + lambda diag(S) + K + t2 I
//! S      = (F - mu)^T (F - mu) / (m - 1)        the sample covariance
//! K_ij   = psill - gamma(|p_i - p_j|)           a stationary part (a bounded variogram)
//! ```
//!
//! with `lambda` a shrinkage of `S` towards its diagonal and `t2` a nugget
//! ([`LearnedOptions`]). An episode conditions it on exact readings at
//! some locations ([`Belief`]); its covariance is `alpha C` with one scale
//! `alpha` per episode, fitted to the readings by maximum likelihood
//! (`alpha = r^T C_ss^-1 r / k` for the `k` residuals `r = z - mu_s`), so
//! the variance follows the episode's field while the shape of the
//! covariance is the training fields'.
//!
//! Sampling is an update, never a refit: with `L` the Cholesky factor of
//! `C_ss`, a new location `j` adds a row to `L` (`l = L^-1 C_sj`, `d =
//! sqrt(C_jj - l.l)`) and a row to `W = L^-1 C_s*` (`(C_j* - l^T W) / d`),
//! from which the mean is `mu + W^T v` (`v = L^-1 r`, one more entry) and
//! the unscaled variance `diag C - sum_rows W^2`.
//!
//! The covariance is held dense (`n x n` for `n` locations: 8 MB at 32 x 32
//! cells) up to [`DENSE_LIMIT`] locations, and above it as its parts
//! ([`Storage::LowRank`]): `S` by the `n x m` factor of the centred fields
//! (rank below `m`), the stationary part applied by the fast transform
//! when the locations lie on a lattice ([`crate::lattice`]). Then a reading
//! costs `O(n m)` and the variance reduction of every candidate `O(n k^2 +
//! n m)` for `k` readings; 26 MB for 128 x 128 cells and 200 fields.

use std::borrow::Cow;
use std::sync::Arc;

use faer::{Mat, Side};
use rand::Rng;

use crate::error::GeostatError;
use crate::lowrank::{Factors, LowRank};
use crate::variogram::Variogram;

/// A learned model's settings: the stationary part, the nugget and the
/// shrinkage of the sample covariance.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct LearnedOptions {
    /// The stationary part's partial sill (`s2`, in the values' units
    /// squared; 0: none).
    pub psill: f64,
    /// Its spherical range (in the locations' units).
    pub range: f64,
    /// The nugget `t2` added to every location's variance (> 0: it keeps
    /// `C` positive definite, since `S` has rank below the fields).
    pub nugget: f64,
    /// `lambda` in `[0, 1]`: the sample covariance shrunk towards its
    /// diagonal (0: not at all).
    pub shrinkage: f64,
}

impl Default for LearnedOptions {
    /// No stationary part, a nugget of 1e-4 and no shrinkage.
    fn default() -> Self {
        LearnedOptions {
            psill: 0.0,
            range: 1.0,
            nugget: 1e-4,
            shrinkage: 0.0,
        }
    }
}

impl LearnedOptions {
    /// Checks the settings: `psill >= 0` and finite, `range > 0`, `nugget
    /// > 0` (finite), `shrinkage` in `[0, 1]`.
    pub fn check(&self) -> Result<(), GeostatError> {
        let bad = |param, value, expected| GeostatError::InvalidParameter {
            model: "learned",
            param,
            value,
            expected,
        };
        if !(self.psill.is_finite() && self.psill >= 0.0) {
            return Err(bad("psill", self.psill, "a finite number >= 0"));
        }
        if !(self.range.is_finite() && self.range > 0.0) {
            return Err(bad("range", self.range, "a finite number > 0"));
        }
        if !(self.nugget.is_finite() && self.nugget > 0.0) {
            return Err(bad(
                "nugget",
                self.nugget,
                "a finite number > 0 (it keeps the covariance positive definite)",
            ));
        }
        if !(0.0..=1.0).contains(&self.shrinkage) {
            return Err(bad("shrinkage", self.shrinkage, "a number in [0, 1]"));
        }
        Ok(())
    }
}

impl LearnedOptions {
    /// The default candidate settings relative to the training fields' mean
    /// sample variance `v` (84 of them): a spherical part of partial sill 0,
    /// 0.03, 0.1, 0.3, 1 or 3 `v` and range 4, 10, 25 or 50 (one range
    /// without it), times a nugget of 1e-4, 1e-3, 1e-2 or 0.1 `v`; no
    /// shrinkage (it did not help on the lab's fields: docs/results.md).
    pub fn candidates(v: f64) -> Vec<LearnedOptions> {
        let mut out = Vec::new();
        for psill in [0.0, 0.03, 0.1, 0.3, 1.0, 3.0] {
            for range in [4.0, 10.0, 25.0, 50.0] {
                if psill == 0.0 && range > 4.0 {
                    continue;
                }
                for nugget in [1e-4, 1e-3, 1e-2, 1e-1] {
                    out.push(LearnedOptions {
                        psill: psill * v,
                        range,
                        nugget: nugget * v,
                        shrinkage: 0.0,
                    });
                }
            }
        }
        out
    }
}

/// What [`LearnedGp::learn`] chose from: the candidates in order, each
/// one's held-back score, and how they were scored.
#[derive(Clone, Debug, PartialEq)]
pub struct Choice {
    /// The candidate settings.
    pub candidates: Vec<LearnedOptions>,
    /// Each candidate's mean held-back RMSE ([`LearnedGp::select`]).
    pub scores: Vec<f64>,
    /// The scoring.
    pub selection: Selection,
}

/// How [`LearnedGp::select`] scores candidate settings: `designs` random
/// sets of `readings` locations (each beginning with the `start`
/// locations) on each of the last `held_back` training fields.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Selection {
    /// Training fields held back from learning, to score on.
    pub held_back: usize,
    /// Readings per design.
    pub readings: usize,
    /// Random designs per held-back field.
    pub designs: usize,
    /// What a candidate's maps are scored by.
    pub criterion: Criterion,
    /// Locations every design reads first (an episode's seeds, say; at most
    /// `readings`, distinct); the rest are drawn at random.
    pub start: Vec<usize>,
}

/// How [`LearnedGp::select`] scores a candidate's maps of a held-back field.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Criterion {
    /// The RMSE of the posterior mean over every location.
    Rmse,
    /// The mean negative log predictive density at the unread locations,
    /// `0.5 ln(2 pi v) + e^2 / (2 v)` with the episode's scaled variance
    /// `v`: a proper score, so it rewards a variance that matches the error
    /// as well as a mean near the truth.
    LogScore,
}

impl Criterion {
    /// Its name (`rmse`, `log-score`).
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Rmse => "rmse",
            Criterion::LogScore => "log-score",
        }
    }
}

impl Selection {
    /// The default scoring for `m` training fields: the last tenth of them
    /// (at least one) held back, 3 random designs of 15 readings on each,
    /// scored by [`Criterion::LogScore`] (a belief that planners steer by
    /// must be right about its error, not only near the truth: on the lab's
    /// blocked split the RMSE criterion picks a variance 3x the error on
    /// LS-2's paths; docs/results.md, "Beliefs").
    pub fn for_fields(m: usize) -> Selection {
        Selection {
            held_back: (m / 10).max(1),
            readings: 15,
            designs: 3,
            criterion: Criterion::LogScore,
            start: Vec::new(),
        }
    }
}

/// The largest number of locations a dense learned model takes (8 n^2
/// bytes: 512 MB here).
pub const MAX_DENSE_LOCATIONS: usize = 8192;

/// The largest number of locations a learned model takes (low rank: 8 n m
/// bytes for `m` fields).
pub const MAX_LOCATIONS: usize = 1 << 20;

/// Up to this many locations [`Storage::for_locations`] holds a model
/// dense (64 x 64 cells: 128 MB).
pub const DENSE_LIMIT: usize = 4096;

/// How a learned model holds its covariance `C` (`"dense"` or
/// `"low-rank"` in a config).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "kebab-case")
)]
pub enum Storage {
    /// The `n x n` matrix: `8 n^2` bytes, every entry at hand (what
    /// every model up to [`DENSE_LIMIT`] locations uses).
    Dense,
    /// Its parts: the `n x m` factor of the sample covariance, the
    /// diagonal, and the stationary part by the fast transform on a
    /// lattice (off a lattice, `O(n^2)` a product); no `n x n` matrix
    /// anywhere. The same model as [`Storage::Dense`] to rounding.
    LowRank,
}

impl Storage {
    /// [`Storage::Dense`] up to [`DENSE_LIMIT`] locations, else
    /// [`Storage::LowRank`].
    pub fn for_locations(n: usize) -> Storage {
        if n <= DENSE_LIMIT {
            Storage::Dense
        } else {
            Storage::LowRank
        }
    }

    /// Its name in a config: `dense`, `low-rank`.
    pub fn name(self) -> &'static str {
        match self {
            Storage::Dense => "dense",
            Storage::LowRank => "low-rank",
        }
    }

    /// The storage of a [`Storage::name`].
    ///
    /// ```
    /// use ipp_geostat::Storage;
    /// assert_eq!(Storage::from_name("low-rank"), Some(Storage::LowRank));
    /// assert_eq!(Storage::from_name("sparse"), None);
    /// ```
    pub fn from_name(name: &str) -> Option<Storage> {
        [Storage::Dense, Storage::LowRank]
            .into_iter()
            .find(|s| s.name() == name)
    }

    /// The most locations it takes.
    pub fn max_locations(self) -> usize {
        match self {
            Storage::Dense => MAX_DENSE_LOCATIONS,
            Storage::LowRank => MAX_LOCATIONS,
        }
    }
}

/// The prior learned from training fields (see the [module docs](self)).
/// Its `Debug` shows the sizes and settings, not the covariance.
/// Cloning one is cheap (its parts are shared), so a [`Belief`] owns a
/// clone and an episode holding one can be cloned.
#[derive(Clone)]
pub struct LearnedGp {
    inner: Arc<Model>,
}

/// The parts of a [`LearnedGp`].
struct Model {
    locations: Vec<(f64, f64)>,
    mean: Vec<f64>,
    cov: Cov,
    options: LearnedOptions,
    fields: usize,
    /// The lower Cholesky factor of a dense `C`, made on the first draw.
    chol: std::sync::OnceLock<Result<Mat<f64>, String>>,
}

/// `C`, dense or by its parts.
enum Cov {
    /// Row-major `n x n`.
    Dense(Vec<f64>),
    LowRank(Box<LowRank>),
}

impl Model {
    /// `C_ij`.
    fn cov_at(&self, i: usize, j: usize) -> f64 {
        match &self.cov {
            Cov::Dense(c) => c[i * self.locations.len() + j],
            Cov::LowRank(lr) => lr.entry(&self.locations, i, j),
        }
    }

    /// `C_ii`.
    fn diag(&self, i: usize) -> f64 {
        match &self.cov {
            Cov::Dense(c) => c[i * self.locations.len() + i],
            Cov::LowRank(lr) => lr.diag()[i],
        }
    }

    /// Row `j` of `C`.
    fn row(&self, j: usize) -> Cow<'_, [f64]> {
        let n = self.locations.len();
        match &self.cov {
            Cov::Dense(c) => Cow::Borrowed(&c[j * n..(j + 1) * n]),
            Cov::LowRank(lr) => Cow::Owned(lr.row(&self.locations, j)),
        }
    }
}

impl PartialEq for LearnedGp {
    /// The same model (shared), or one with equal parts.
    fn eq(&self, other: &Self) -> bool {
        let (a, b) = (&*self.inner, &*other.inner);
        let same_cov = match (&a.cov, &b.cov) {
            (Cov::Dense(x), Cov::Dense(y)) => x == y,
            (Cov::LowRank(x), Cov::LowRank(y)) => x.same_factors(y),
            _ => false,
        };
        Arc::ptr_eq(&self.inner, &other.inner)
            || (a.locations == b.locations
                && a.mean == b.mean
                && same_cov
                && a.options == b.options
                && a.fields == b.fields)
    }
}

impl std::fmt::Debug for LearnedGp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LearnedGp")
            .field("locations", &self.inner.locations.len())
            .field("storage", &self.storage())
            .field("fields", &self.inner.fields)
            .field("options", &self.inner.options)
            .finish_non_exhaustive()
    }
}

/// The part of a learned model that does not depend on its settings: the
/// training fields' mean and sample covariance (row-major `n x n`, or its
/// factor).
struct Moments {
    mean: Vec<f64>,
    s: SampleCov,
    fields: usize,
}

enum SampleCov {
    Dense(Vec<f64>),
    Factor(Arc<Factors>),
}

impl Moments {
    /// The moments of `fields` (at least two, each one finite value per
    /// location of `locations`), held as `storage` says.
    fn of(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
        storage: Storage,
    ) -> Result<Moments, GeostatError> {
        let n = locations.len();
        let most = storage.max_locations();
        if n == 0 || n > most {
            return Err(GeostatError::Learned(format!(
                "{n} locations, expected 1 to {most} ({storage:?} storage)"
            )));
        }
        if locations
            .iter()
            .any(|(x, y)| !(x.is_finite() && y.is_finite()))
        {
            return Err(GeostatError::Learned(
                "a location is not finite".to_string(),
            ));
        }
        if fields.len() < 2 {
            return Err(GeostatError::Learned(format!(
                "{} training fields, expected at least 2",
                fields.len()
            )));
        }
        if let Some(k) = fields.iter().position(|f| f.len() != n) {
            return Err(GeostatError::Learned(format!(
                "training field {k} has {} values, expected one per location ({n})",
                fields[k].len()
            )));
        }
        if let Some(k) = fields.iter().position(|f| f.iter().any(|v| !v.is_finite())) {
            return Err(GeostatError::Learned(format!(
                "training field {k} holds a value that is not finite"
            )));
        }
        let m = fields.len() as f64;
        let mut mean = vec![0.0; n];
        for f in fields {
            for (a, v) in mean.iter_mut().zip(f.iter()) {
                *a += v;
            }
        }
        mean.iter_mut().for_each(|a| *a /= m);
        if storage == Storage::LowRank {
            return Ok(Moments {
                s: SampleCov::Factor(Arc::new(Factors::of(fields, &mean))),
                mean,
                fields: fields.len(),
            });
        }
        // S by a product of the centred fields (fields x n).
        let centred = Mat::<f64>::from_fn(fields.len(), n, |k, i| fields[k][i] - mean[i]);
        let s = centred.transpose() * &centred;
        let mut out = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                out[i * n + j] = s[(i, j)] / (m - 1.0);
            }
        }
        Ok(Moments {
            mean,
            s: SampleCov::Dense(out),
            fields: fields.len(),
        })
    }

    /// `diag S`.
    fn s_diag(&self, n: usize) -> Vec<f64> {
        match &self.s {
            SampleCov::Dense(s) => (0..n).map(|i| s[i * n + i]).collect(),
            SampleCov::Factor(f) => f.s_diag().to_vec(),
        }
    }
}

impl LearnedGp {
    /// The model of the `fields` (each one value per location of
    /// `locations`, at least two fields).
    ///
    /// ```
    /// use ipp_geostat::{LearnedGp, LearnedOptions};
    /// let locations = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)];
    /// let fields: [&[f64]; 3] = [&[1.0, 2.0, 3.0], &[2.0, 3.0, 4.5], &[0.0, 1.0, 1.5]];
    /// let gp = LearnedGp::new(&fields, &locations, &LearnedOptions::default())?;
    /// let mut belief = gp.belief();
    /// belief.sample(0, 1.5)?;
    /// // A field of the family: the rest follow the reading.
    /// assert!((belief.mean()[1] - 2.5).abs() < 0.1);
    /// assert!(belief.variance()[0].abs() < 1e-12);
    /// # Ok::<(), ipp_geostat::GeostatError>(())
    /// ```
    pub fn new(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
        options: &LearnedOptions,
    ) -> Result<Self, GeostatError> {
        Self::new_in(
            fields,
            locations,
            options,
            Storage::for_locations(locations.len()),
        )
    }

    /// [`LearnedGp::new`] held as `storage` says (the same model to
    /// rounding either way).
    ///
    /// ```
    /// use ipp_geostat::{LearnedGp, LearnedOptions, Storage};
    /// let cells: Vec<(f64, f64)> = (0..16).map(|k| ((k % 4) as f64, (k / 4) as f64)).collect();
    /// let fields: Vec<Vec<f64>> = (0..5)
    ///     .map(|f| (0..16).map(|k| ((k * (f + 1)) as f64 * 0.3).sin()).collect())
    ///     .collect();
    /// let fields: Vec<&[f64]> = fields.iter().map(|f| f.as_slice()).collect();
    /// let o = LearnedOptions { psill: 0.2, range: 3.0, ..LearnedOptions::default() };
    /// let dense = LearnedGp::new_in(&fields, &cells, &o, Storage::Dense)?;
    /// let low = LearnedGp::new_in(&fields, &cells, &o, Storage::LowRank)?;
    /// assert!((dense.prior_cov(2, 9) - low.prior_cov(2, 9)).abs() < 1e-12);
    /// # Ok::<(), ipp_geostat::GeostatError>(())
    /// ```
    pub fn new_in(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
        options: &LearnedOptions,
        storage: Storage,
    ) -> Result<Self, GeostatError> {
        options.check()?;
        let moments = Moments::of(fields, locations, storage)?;
        Ok(Self::assemble(&moments, locations, options))
    }

    /// How it holds its covariance.
    pub fn storage(&self) -> Storage {
        match self.inner.cov {
            Cov::Dense(_) => Storage::Dense,
            Cov::LowRank(_) => Storage::LowRank,
        }
    }

    /// The model of `moments` with `options` (checked):
    /// `C = (1 - lambda) S + lambda diag(S) + K + t2 I`.
    fn assemble(m: &Moments, locations: &[(f64, f64)], options: &LearnedOptions) -> Self {
        let n = locations.len();
        let s = match &m.s {
            SampleCov::Dense(s) => s,
            SampleCov::Factor(f) => {
                let lr = LowRank::new(
                    f.clone(),
                    locations,
                    options.shrinkage,
                    options.psill,
                    options.range,
                    options.nugget,
                );
                return LearnedGp::from_parts(
                    locations.to_vec(),
                    m.mean.clone(),
                    Cov::LowRank(Box::new(lr)),
                    *options,
                    m.fields,
                );
            }
        };
        let stationary = Variogram::Spherical {
            psill: options.psill,
            range: options.range,
            nugget: 0.0,
        };
        let lambda = options.shrinkage;
        let mut cov = vec![0.0; n * n];
        for i in 0..n {
            let (xi, yi) = locations[i];
            for j in 0..n {
                let sij = s[i * n + j];
                let shrunk = if i == j { sij } else { (1.0 - lambda) * sij };
                let (xj, yj) = locations[j];
                let h = (xi - xj).hypot(yi - yj);
                let k = options.psill - stationary.gamma(h);
                let t = if i == j { options.nugget } else { 0.0 };
                cov[i * n + j] = shrunk + k + t;
            }
        }
        LearnedGp::from_parts(
            locations.to_vec(),
            m.mean.clone(),
            Cov::Dense(cov),
            *options,
            m.fields,
        )
    }

    fn from_parts(
        locations: Vec<(f64, f64)>,
        mean: Vec<f64>,
        cov: Cov,
        options: LearnedOptions,
        fields: usize,
    ) -> Self {
        LearnedGp {
            inner: Arc::new(Model {
                locations,
                mean,
                cov,
                options,
                fields,
                chol: std::sync::OnceLock::new(),
            }),
        }
    }

    /// A Gaussian process with mean 0 and the stationary covariance of a
    /// bounded `variogram`, `C(h) = sill - gamma(h)` (the nugget on the
    /// diagonal alone), on `locations`: the covariance a kriging belief's
    /// fitted variogram stands for, for the questions a Gaussian belief
    /// answers ([`Belief::variance_reduction`]); it learns from no fields.
    /// Its [`LearnedGp::options`] are the variogram's partial sill, range
    /// and nugget. An unbounded variogram (linear, power) has no covariance
    /// and is refused.
    ///
    /// ```
    /// use ipp_geostat::{LearnedGp, Variogram};
    /// let v = Variogram::Spherical { psill: 1.0, range: 4.0, nugget: 0.0 };
    /// let gp = LearnedGp::stationary(&[(0.0, 0.0), (1.0, 0.0), (9.0, 0.0)], &v)?;
    /// assert!((gp.prior_cov(0, 1) - (1.0 - v.gamma(1.0))).abs() < 1e-12);
    /// assert_eq!(gp.prior_cov(0, 2), 0.0);
    /// # Ok::<(), ipp_geostat::GeostatError>(())
    /// ```
    pub fn stationary(
        locations: &[(f64, f64)],
        variogram: &Variogram,
    ) -> Result<Self, GeostatError> {
        variogram.validate()?;
        let Some(sill) = variogram.sill() else {
            return Err(GeostatError::Learned(format!(
                "a {} variogram is unbounded: it has no covariance",
                variogram.kind().name()
            )));
        };
        let n = locations.len();
        if n == 0 || n > MAX_DENSE_LOCATIONS {
            return Err(GeostatError::Learned(format!(
                "{n} locations, expected 1 to {MAX_DENSE_LOCATIONS} (a stationary model is dense)"
            )));
        }
        if !(sill.is_finite() && sill > 0.0) {
            return Err(GeostatError::Learned(format!(
                "the variogram's sill is {sill}, expected a number > 0"
            )));
        }
        // A jitter at rounding level keeps C positive definite without a
        // nugget (coincident locations, a spherical range below the spacing).
        let jitter = 1e-10 * sill;
        let mut cov = vec![0.0; n * n];
        for i in 0..n {
            let (xi, yi) = locations[i];
            for j in 0..n {
                let (xj, yj) = locations[j];
                cov[i * n + j] = if i == j {
                    sill + jitter
                } else {
                    sill - variogram.gamma((xi - xj).hypot(yi - yj))
                };
            }
        }
        let (p, k) = variogram.params();
        let range = if k >= 2 { p[1] } else { 1.0 };
        let options = LearnedOptions {
            psill: sill - variogram.nugget(),
            range,
            nugget: variogram.nugget(),
            shrinkage: 0.0,
        };
        Ok(LearnedGp::from_parts(
            locations.to_vec(),
            vec![0.0; n],
            Cov::Dense(cov),
            options,
            0,
        ))
    }

    /// The documented default choice of settings: the candidates of
    /// [`LearnedOptions::candidates`] (scaled to the fields'
    /// [`LearnedGp::mean_sample_variance`]) scored by [`LearnedGp::select`]
    /// with [`Selection::for_fields`], its designs beginning at `start` (an
    /// episode's seeds), then the model of all `fields` with the winner. What `belief = { kind = "learned" }` builds.
    pub fn learn(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
        start: &[usize],
        rng: &mut impl Rng,
    ) -> Result<(Self, Choice), GeostatError> {
        let storage = Storage::for_locations(locations.len());
        LearnedGp::learn_in(fields, locations, start, storage, rng)
    }

    /// [`LearnedGp::learn`] with every model held as `storage` says.
    pub fn learn_in(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
        start: &[usize],
        storage: Storage,
        rng: &mut impl Rng,
    ) -> Result<(Self, Choice), GeostatError> {
        let v = LearnedGp::mean_sample_variance_in(fields, locations, storage)?;
        let candidates = LearnedOptions::candidates(v);
        let selection = Selection {
            start: start.to_vec(),
            ..Selection::for_fields(fields.len())
        };
        let (chosen, scores) =
            LearnedGp::select_in(fields, locations, &candidates, &selection, storage, rng)?;
        let gp = LearnedGp::new_in(fields, locations, &chosen, storage)?;
        Ok((
            gp,
            Choice {
                candidates,
                scores,
                selection,
            },
        ))
    }

    /// The mean over locations of the training fields' sample variance (the
    /// diagonal of `S`): the scale candidate settings are set against.
    pub fn mean_sample_variance(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
    ) -> Result<f64, GeostatError> {
        let storage = Storage::for_locations(locations.len());
        LearnedGp::mean_sample_variance_in(fields, locations, storage)
    }

    fn mean_sample_variance_in(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
        storage: Storage,
    ) -> Result<f64, GeostatError> {
        let n = locations.len();
        let m = Moments::of(fields, locations, storage)?;
        Ok(m.s_diag(n).iter().sum::<f64>() / n as f64)
    }

    /// Number of locations.
    pub fn len(&self) -> usize {
        self.inner.locations.len()
    }

    /// Whether it has no locations (never: [`LearnedGp::new`] refuses it).
    pub fn is_empty(&self) -> bool {
        self.inner.locations.is_empty()
    }

    /// The prior mean, one value per location.
    pub fn prior_mean(&self) -> &[f64] {
        &self.inner.mean
    }

    /// The prior covariance `C(i, j)` (before an episode's scale).
    pub fn prior_cov(&self, i: usize, j: usize) -> f64 {
        self.inner.cov_at(i, j)
    }

    /// The settings it was built with.
    pub fn options(&self) -> &LearnedOptions {
        &self.inner.options
    }

    /// Number of training fields it was learned from.
    pub fn fields(&self) -> usize {
        self.inner.fields
    }

    /// The locations, in the order of the model's values.
    pub fn locations(&self) -> &[(f64, f64)] {
        &self.inner.locations
    }

    /// Chooses the settings among `candidates` from the training fields
    /// alone: each candidate's model is learned from all fields but the
    /// last `held_back`, and scored on each held-back field after `designs`
    /// random sets of `readings` locations (drawn from `rng`, the same sets
    /// for every candidate) by the selection's [`Criterion`]: the RMSE over
    /// every location of its posterior mean, or its log score at the unread
    /// locations. The lowest mean score wins; every candidate's score comes
    /// back, in order.
    ///
    /// Why held-back fields and not the marginal likelihood of the
    /// training fields: the sample
    /// covariance has rank below the fields, so the likelihood of the fields
    /// it was learned from rewards the smallest nugget without bound, while
    /// the error of maps from a few readings of fields it has not seen is
    /// what a planner pays for.
    pub fn select(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
        candidates: &[LearnedOptions],
        selection: &Selection,
        rng: &mut impl Rng,
    ) -> Result<(LearnedOptions, Vec<f64>), GeostatError> {
        let storage = Storage::for_locations(locations.len());
        LearnedGp::select_in(fields, locations, candidates, selection, storage, rng)
    }

    /// [`LearnedGp::select`] with every candidate's model held as `storage`
    /// says.
    pub fn select_in(
        fields: &[&[f64]],
        locations: &[(f64, f64)],
        candidates: &[LearnedOptions],
        selection: &Selection,
        storage: Storage,
        rng: &mut impl Rng,
    ) -> Result<(LearnedOptions, Vec<f64>), GeostatError> {
        let Selection {
            held_back,
            readings,
            designs,
            criterion,
            ref start,
        } = *selection;
        let n = locations.len();
        if candidates.is_empty() {
            return Err(GeostatError::Learned("no candidate settings".into()));
        }
        if held_back == 0 || held_back + 2 > fields.len() {
            return Err(GeostatError::Learned(format!(
                "held_back = {held_back}: expected 1 to {} (two fields left to learn from)",
                fields.len().saturating_sub(2)
            )));
        }
        if readings == 0 || readings >= n || designs == 0 {
            return Err(GeostatError::Learned(format!(
                "readings = {readings}, designs = {designs}: expected 1 to {} readings and at least one design",
                n.saturating_sub(1)
            )));
        }
        let (learn, held) = fields.split_at(fields.len() - held_back);
        for c in candidates {
            c.check()?;
        }
        if let Some(truth) = held.iter().find(|t| t.len() != n) {
            return Err(GeostatError::Learned(format!(
                "a held-back field has {} values, expected {n}",
                truth.len()
            )));
        }
        // The moments do not depend on the settings: computed once.
        let moments = Moments::of(learn, locations, storage)?;
        let sets = random_designs(n, start, readings, designs, rng)?;
        let mut scores = Vec::with_capacity(candidates.len());
        let mut values = Vec::with_capacity(readings);
        for c in candidates {
            let gp = LearnedGp::assemble(&moments, locations, c);
            // A set's factorization does not depend on the values read:
            // made once per set, then read with each field's values.
            let mut unread = Vec::with_capacity(sets.len());
            for set in &sets {
                let mut b = gp.belief();
                for &j in set {
                    b.sample(j, 0.0)?;
                }
                unread.push(b);
            }
            let mut total = 0.0;
            for truth in held {
                for (set, b) in sets.iter().zip(&unread) {
                    values.clear();
                    values.extend(set.iter().map(|&j| truth[j]));
                    let b = b.reread(&values)?;
                    total += score(&b, truth, set, criterion);
                }
            }
            scores.push(total / (held.len() * sets.len()) as f64);
        }
        let best = (0..scores.len())
            .min_by(|&a, &b| scores[a].total_cmp(&scores[b]))
            .unwrap_or(0);
        Ok((candidates[best], scores))
    }

    /// The model before any reading: an episode's belief.
    pub fn belief(&self) -> Belief {
        let n = self.len();
        Belief {
            gp: self.clone(),
            sampled: Vec::new(),
            values: Vec::new(),
            l: Vec::new(),
            w: Vec::new(),
            v: Vec::new(),
            explained: vec![0.0; n],
            shift: vec![0.0; n],
        }
    }
}

/// `designs` random sets of `readings` of `n` locations, each the `start`
/// locations (distinct, on the model) and random others.
fn random_designs(
    n: usize,
    start: &[usize],
    readings: usize,
    designs: usize,
    rng: &mut impl Rng,
) -> Result<Vec<Vec<usize>>, GeostatError> {
    let mut seen = vec![false; n];
    for &j in start {
        if j >= n || std::mem::replace(&mut seen[j], true) {
            return Err(GeostatError::Learned(format!(
                "start: location {j} is off the model or given twice"
            )));
        }
    }
    if start.len() > readings {
        return Err(GeostatError::Learned(format!(
            "start: {} locations, more than the {readings} readings",
            start.len()
        )));
    }
    let free: Vec<usize> = (0..n).filter(|&j| !seen[j]).collect();
    Ok((0..designs)
        .map(|_| {
            let mut set = start.to_vec();
            set.extend(
                rand::seq::index::sample(rng, free.len(), readings - start.len())
                    .into_iter()
                    .map(|i| free[i]),
            );
            set
        })
        .collect())
}

/// The score of belief `b` (conditioned on `set`) against `truth`.
fn score(b: &Belief, truth: &[f64], set: &[usize], criterion: Criterion) -> f64 {
    let n = truth.len();
    match criterion {
        Criterion::Rmse => {
            let se: f64 = b
                .mean()
                .iter()
                .zip(truth)
                .map(|(m, t)| (m - t).powi(2))
                .sum();
            (se / n as f64).sqrt()
        }
        Criterion::LogScore => {
            let (mean, var) = (b.mean(), b.variance());
            let mut read = vec![false; n];
            set.iter().for_each(|&j| read[j] = true);
            let (mut sum, mut k) = (0.0, 0usize);
            for i in (0..n).filter(|&i| !read[i]) {
                let v = var[i].max(1e-300);
                let e = truth[i] - mean[i];
                sum += 0.5 * (2.0 * std::f64::consts::PI * v).ln() + e * e / (2.0 * v);
                k += 1;
            }
            sum / k.max(1) as f64
        }
    }
}

/// A learned model conditioned on exact readings (see the [module
/// docs](self)): each [`Belief::sample`] updates the factorization.
#[derive(Clone, Debug)]
pub struct Belief {
    gp: LearnedGp,
    sampled: Vec<usize>,
    values: Vec<f64>,
    /// `L`, packed rows: row `r` holds `r + 1` entries.
    l: Vec<Vec<f64>>,
    /// `W = L^-1 C_s*`, one row of `n` per reading.
    w: Vec<Vec<f64>>,
    /// `v = L^-1 (z - mu_s)`.
    v: Vec<f64>,
    /// `sum_rows W^2` per location: the prior variance explained.
    explained: Vec<f64>,
    /// `W^T v` per location: the mean's shift from the prior.
    shift: Vec<f64>,
}

impl Belief {
    /// Adds an exact reading `value` at location `j`: one more row of the
    /// factorization. A location already read, outside the model, a value
    /// that is not finite, or a reading the model holds to be already known
    /// (its variance at rounding level) are errors.
    pub fn sample(&mut self, j: usize, value: f64) -> Result<(), GeostatError> {
        let gp = &*self.gp.inner;
        let n = gp.locations.len();
        let dense = matches!(gp.cov, Cov::Dense(_));
        if j >= n {
            return Err(GeostatError::Learned(format!(
                "location {j}, expected below {n}"
            )));
        }
        if !value.is_finite() {
            return Err(GeostatError::Learned(format!(
                "the reading at {j} is {value}, expected a finite number"
            )));
        }
        if self.sampled.contains(&j) {
            return Err(GeostatError::Learned(format!("location {j} is read twice")));
        }
        let row_c = gp.row(j);
        // l = L^-1 C_sj, by forward substitution on the packed rows.
        let k = self.sampled.len();
        let mut l = Vec::with_capacity(k + 1);
        for r in 0..k {
            let s = self.sampled[r];
            let c = if dense { gp.cov_at(s, j) } else { row_c[s] };
            let dot: f64 = self.l[r][..r].iter().zip(&l).map(|(a, b)| a * b).sum();
            l.push((c - dot) / self.l[r][r]);
        }
        let cjj = gp.diag(j);
        let d2 = cjj - l.iter().map(|a| a * a).sum::<f64>();
        if d2.is_nan() || d2 <= 1e-12 * cjj {
            return Err(GeostatError::Learned(format!(
                "location {j}: its variance given the readings is {d2:e}, at rounding level (the readings already determine it)"
            )));
        }
        let d = d2.sqrt();
        // The new row of W, v's new entry, and the running sums.
        let mut row = row_c.into_owned();
        for (r, lr) in l.iter().enumerate() {
            for (x, wr) in row.iter_mut().zip(&self.w[r]) {
                *x -= lr * wr;
            }
        }
        row.iter_mut().for_each(|x| *x /= d);
        let resid = value - gp.mean[j];
        let vnew = (resid - l.iter().zip(&self.v).map(|(a, b)| a * b).sum::<f64>()) / d;
        for i in 0..n {
            self.explained[i] += row[i] * row[i];
            self.shift[i] += row[i] * vnew;
        }
        l.push(d);
        self.l.push(l);
        self.w.push(row);
        self.v.push(vnew);
        self.sampled.push(j);
        self.values.push(value);
        Ok(())
    }

    /// The belief with the same locations read but the values `values`
    /// (one per reading, in order): the factorization kept, the mean
    /// recomputed, in the same arithmetic as reading them one by one.
    fn reread(&self, values: &[f64]) -> Result<Belief, GeostatError> {
        let gp = &*self.gp.inner;
        let n = gp.locations.len();
        let mut b = Belief {
            gp: self.gp.clone(),
            sampled: self.sampled.clone(),
            values: Vec::with_capacity(values.len()),
            l: self.l.clone(),
            w: self.w.clone(),
            v: Vec::with_capacity(values.len()),
            explained: self.explained.clone(),
            shift: vec![0.0; n],
        };
        for (r, (&j, &value)) in self.sampled.iter().zip(values).enumerate() {
            if !value.is_finite() {
                return Err(GeostatError::Learned(format!(
                    "the reading at {j} is {value}, expected a finite number"
                )));
            }
            let l = &self.l[r];
            let resid = value - gp.mean[j];
            let vnew = (resid - l[..r].iter().zip(&b.v).map(|(a, b)| a * b).sum::<f64>()) / l[r];
            for (s, w) in b.shift.iter_mut().zip(&self.w[r]) {
                *s += w * vnew;
            }
            b.v.push(vnew);
            b.values.push(value);
        }
        Ok(b)
    }

    /// The locations read, in order.
    pub fn sampled(&self) -> &[usize] {
        &self.sampled
    }

    /// The episode's scale `alpha` by maximum likelihood, `|v|^2 / k`
    /// (`r^T C_ss^-1 r / k`); 1 before any reading.
    pub fn scale(&self) -> f64 {
        if self.v.is_empty() {
            return 1.0;
        }
        self.v.iter().map(|x| x * x).sum::<f64>() / self.v.len() as f64
    }

    /// The posterior mean at every location (exact at the readings).
    pub fn mean(&self) -> Vec<f64> {
        let mut m = Vec::new();
        self.mean_into(&mut m);
        m
    }

    /// [`Belief::mean`] into `out` (cleared first; no allocation once it
    /// has the capacity).
    pub fn mean_into(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.gp
                .inner
                .mean
                .iter()
                .zip(&self.shift)
                .map(|(a, s)| a + s),
        );
        for (&j, &z) in self.sampled.iter().zip(&self.values) {
            out[j] = z;
        }
    }

    /// The posterior variance at every location, scaled by
    /// [`Belief::scale`] (0 at the readings).
    pub fn variance(&self) -> Vec<f64> {
        let mut v = Vec::new();
        self.variance_into(&mut v);
        v
    }

    /// [`Belief::variance`] into `out` (cleared first; no allocation once
    /// it has the capacity).
    pub fn variance_into(&self, out: &mut Vec<f64>) {
        let n = self.gp.len();
        let alpha = self.scale();
        out.clear();
        out.extend((0..n).map(|i| alpha * (self.gp.inner.diag(i) - self.explained[i]).max(0.0)));
        for &j in &self.sampled {
            out[j] = 0.0;
        }
    }

    /// `W^T W` (`n x n`, column-major), the prior covariance the readings
    /// explain; `None` before any reading.
    fn explained_cov(&self) -> Option<Mat<f64>> {
        if self.w.is_empty() {
            return None;
        }
        let n = self.gp.len();
        let w = Mat::<f64>::from_fn(self.w.len(), n, |r, i| self.w[r][i]);
        Some(w.transpose() * &w)
    }

    /// For every location, the total posterior variance (summed over all
    /// locations, scaled by [`Belief::scale`]) that an exact reading there
    /// would remove: `alpha sum_i P_ij^2 / P_jj` with `P` the posterior
    /// covariance; 0 at the readings. Under a Gaussian belief it does not
    /// depend on the value read, so a plan can be made before the readings.
    pub fn variance_reduction(&self) -> Vec<f64> {
        let alpha = self.scale();
        let mut r = self.unscaled_variance_reduction();
        r.iter_mut().for_each(|x| *x *= alpha);
        r
    }

    /// [`Belief::variance_reduction`] before the episode's scale (the
    /// model's own `C`): it depends on where the readings are, never on
    /// their values, so a design can be planned with it before any is read.
    pub fn unscaled_variance_reduction(&self) -> Vec<f64> {
        let n = self.gp.len();
        let cov = match &self.gp.inner.cov {
            Cov::Dense(c) => c,
            Cov::LowRank(lr) => return self.low_rank_reduction(lr),
        };
        // P = C - W^T W column by column: C is symmetric, so its row j
        // (contiguous) is its column j, as is G's (column-major).
        let g = self.explained_cov();
        let mut read = vec![false; n];
        self.sampled.iter().for_each(|&j| read[j] = true);
        (0..n)
            .map(|j| {
                let c = &cov[j * n..(j + 1) * n];
                let (sq, pjj) = match &g {
                    Some(g) => {
                        let gj = g.col(j);
                        let sq: f64 = c
                            .iter()
                            .zip(gj.iter())
                            .map(|(a, b)| (a - b) * (a - b))
                            .sum();
                        (sq, c[j] - gj[j])
                    }
                    None => (c.iter().map(|a| a * a).sum(), c[j]),
                };
                if read[j] || pjj <= 1e-12 * c[j] {
                    return 0.0;
                }
                sq / pjj
            })
            .collect()
    }

    /// [`Belief::unscaled_variance_reduction`] without `C`: with `P e_j =
    /// c_j - W^T W e_j`, `|P e_j|^2 = |c_j|^2 - 2 (W e_j).(W C e_j) + (W
    /// e_j)^T (W W^T) (W e_j)`, the rows of `W C` made from the rows of
    /// `C^2` at the readings as `W`'s are from `C`'s; `O(n k^2)`.
    fn low_rank_reduction(&self, lr: &LowRank) -> Vec<f64> {
        let gp = &*self.gp.inner;
        let n = gp.locations.len();
        let k = self.w.len();
        let norms = lr.norms(&gp.locations);
        let diag = lr.diag();
        // W C, row by row: (q_s - sum_t l_t (W C)_t) / d.
        let mut wc: Vec<Vec<f64>> = Vec::with_capacity(k);
        for (r, &s) in self.sampled.iter().enumerate() {
            let mut row = lr.q_row(&gp.locations, s).to_vec();
            for t in 0..r {
                let lt = self.l[r][t];
                for (x, y) in row.iter_mut().zip(&wc[t]) {
                    *x -= lt * y;
                }
            }
            let d = self.l[r][r];
            row.iter_mut().for_each(|x| *x /= d);
            wc.push(row);
        }
        let mut g = vec![0.0; k * k];
        for a in 0..k {
            for b in 0..=a {
                let dot: f64 = self.w[a].iter().zip(&self.w[b]).map(|(x, y)| x * y).sum();
                g[a * k + b] = dot;
                g[b * k + a] = dot;
            }
        }
        let mut read = vec![false; n];
        self.sampled.iter().for_each(|&j| read[j] = true);
        let mut a = vec![0.0; k];
        (0..n)
            .map(|j| {
                let pjj = diag[j] - self.explained[j];
                if read[j] || pjj <= 1e-12 * diag[j] {
                    return 0.0;
                }
                a.iter_mut().zip(&self.w).for_each(|(x, w)| *x = w[j]);
                let cross: f64 = a.iter().zip(&wc).map(|(x, c)| x * c[j]).sum();
                let mut quad = 0.0;
                for r in 0..k {
                    let gr = &g[r * k..(r + 1) * k];
                    quad += a[r] * gr.iter().zip(&a).map(|(x, y)| x * y).sum::<f64>();
                }
                (norms[j] - 2.0 * cross + quad).max(0.0) / pjj
            })
            .collect()
    }

    /// The total posterior variance over every location before the
    /// episode's scale: `trace(C - W^T W)`; like
    /// [`Belief::unscaled_variance_reduction`] it does not depend on the
    /// values read.
    pub fn unscaled_total_variance(&self) -> f64 {
        let n = self.gp.len();
        (0..n)
            .map(|i| (self.gp.inner.diag(i) - self.explained[i]).max(0.0))
            .sum()
    }

    /// The model this belief conditions.
    pub fn model(&self) -> &LearnedGp {
        &self.gp
    }

    /// `count` draws of the field from the posterior (the readings
    /// honoured; scale [`Belief::scale`]), each one value per location, from
    /// `rng`: an unconditional draw of the prior (by the Cholesky factor of
    /// `C`), conditioned by the update of its residuals at the readings.
    pub fn simulate(
        &self,
        count: usize,
        rng: &mut impl Rng,
    ) -> Result<Vec<Vec<f64>>, GeostatError> {
        use rand_distr::{Distribution, StandardNormal};
        let gp = &*self.gp.inner;
        let n = gp.locations.len();
        enum Draw<'a> {
            Chol(&'a Mat<f64>),
            LowRank(&'a LowRank),
        }
        let prior = match &gp.cov {
            Cov::Dense(cov) => Draw::Chol(
                gp.chol
                    .get_or_init(|| {
                        let c = Mat::<f64>::from_fn(n, n, |i, j| cov[i * n + j]);
                        c.llt(Side::Lower)
                            .map(|llt| llt.L().to_owned())
                            .map_err(|e| format!("the prior covariance: {e}"))
                    })
                    .as_ref()
                    .map_err(|e| GeostatError::Learned(e.clone()))?,
            ),
            Cov::LowRank(lr) => Draw::LowRank(lr),
        };
        let sd = self.scale().sqrt();
        let mean = self.mean();
        let mut out = Vec::with_capacity(count);
        for _ in 0..count {
            // x, a draw of the prior's deviation from its mean: L e, or
            // the low-rank model's own draw.
            let x: Vec<f64> = match prior {
                Draw::Chol(l) => {
                    let e: Vec<f64> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
                    (0..n)
                        .map(|i| (0..=i).map(|k| l[(i, k)] * e[k]).sum::<f64>())
                        .collect()
                }
                Draw::LowRank(lr) => lr.draw(rng)?,
            };
            // Conditioned: x - W^T L_s^-1 x_s (the draw's own kriging at the
            // readings), plus the posterior mean.
            let mut u = Vec::with_capacity(self.sampled.len());
            for (r, &s) in self.sampled.iter().enumerate() {
                let dot: f64 = self.l[r][..r].iter().zip(&u).map(|(a, b)| a * b).sum();
                u.push((x[s] - dot) / self.l[r][r]);
            }
            let mut f: Vec<f64> = (0..n)
                .map(|i| {
                    let k: f64 = self.w.iter().zip(&u).map(|(w, ur)| w[i] * ur).sum();
                    mean[i] + sd * (x[i] - k)
                })
                .collect();
            for (&j, &z) in self.sampled.iter().zip(&self.values) {
                f[j] = z;
            }
            out.push(f);
        }
        Ok(out)
    }
}
