//! `ipp-geostat`: variogram models, experimental variograms and their fit,
//! and Ordinary Kriging, giving PyKrige 1.7.3's answers.
//!
//! This crate's one job is geostatistics on scattered 2-D samples. It reads
//! and writes no files and can be used on its own, as PyKrige is in
//! Python:
//!
//! * [`Variogram`] / [`ModelKind`]: spherical, exponential, gaussian, linear
//!   and power models with PyKrige's parameters (see [`variogram`]);
//! * [`ExperimentalVariogram`]: PyKrige's binning (6 lags by default);
//! * [`fit_variogram`] / [`FitOptions`]: PyKrige's soft-L1 least-squares
//!   fit, start point and bounds, with options for the number of lags and for
//!   fixed parameters (see [`fit`]);
//! * [`OrdinaryKriging`]: mean and kriging variance at points or on a
//!   [`Grid`], from a factorization of the kriging system computed once (see
//!   [`kriging`] for the math and the all-values-equal rule), with
//!   PyKrige's geometric anisotropy and `exact_values` ([`KrigingOptions`]);
//! * [`ConditionalSimulator`]: Gaussian fields on a grid under a variogram,
//!   unconditional or honouring the samples (see [`simulate`]);
//! * [`FitStatistics`]: PyKrige's variogram fit statistics Q1, Q2 and cR
//!   ([`OrdinaryKriging::statistics`], see [`statistics`]);
//! * [`UniversalKriging`]: kriging with external drift terms (covariates,
//!   a prior mean map) and the regional linear drift, PyKrige's
//!   `UniversalKriging` (see [`universal`]);
//! * [`LearnedGp`] / [`Belief`]: a Gaussian process learned from past
//!   fields on a fixed set of locations, conditioned one reading at a time
//!   (see [`learned`]; dense, or [`Storage::LowRank`] for large grids);
//! * [`matrix`]: kriging on given variogram matrices (any distance, a
//!   variogram given as a function, PyKrige's pseudo-inverse);
//! * [`lattice`]: stationary covariances on a regular lattice by the fast
//!   Fourier transform: products without the matrix, exact draws by
//!   circulant embedding.
//!
//! Every fallible call returns [`GeostatError`]; nothing here panics on user
//! input.
//!
//! # Example: fit and predict a grid
//!
//! ```
//! use ipp_geostat::{FitOptions, Grid, ModelKind, OrdinaryKriging, Variogram};
//!
//! // Five temperature samples on a 32 x 32 cell grid.
//! let xs = [1.0, 2.0, 3.0, 20.0, 28.0];
//! let ys = [1.0, 2.0, 3.0, 9.0, 25.0];
//! let zs = [21.4, 21.8, 22.3, 19.7, 18.9];
//!
//! // Fit a spherical variogram as PyKrige does (6 lags, soft-L1 loss) ...
//! let ok = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::new(ModelKind::Spherical))?;
//! println!("fitted {:?}", ok.variogram());
//!
//! // ... and predict the whole grid, row-major (index y * 32 + x).
//! let pred = ok.predict_grid(&Grid::cells(32, 32));
//! assert_eq!(pred.mean.len(), 1024);
//! assert!((pred.mean[20 + 9 * 32] - 19.7).abs() < 1e-9); // exact at a sample
//! assert!(pred.variance.iter().all(|&v| v >= -1e-9));
//!
//! // Or give the variogram instead of fitting it.
//! let given = Variogram::Spherical { psill: 1.5, range: 12.0, nugget: 0.05 };
//! let ok = OrdinaryKriging::new(&xs, &ys, &zs, given)?;
//! let p = ok.predict(10.0, 10.0)?;
//! assert!(p.variance > 0.0);
//! # Ok::<(), ipp_geostat::GeostatError>(())
//! ```

pub mod error;
pub mod experimental;
pub mod fit;
mod grid;
pub mod kriging;
pub mod lattice;
mod lblt;
pub mod learned;
pub mod local;
mod lowrank;
pub mod matrix;
pub mod options;
mod simd;
pub mod simulate;
mod solve;
pub mod statistics;
mod trf;
pub mod universal;
pub mod variogram;

pub use error::{GeostatError, MAX_COORDINATE};
pub use experimental::{DEFAULT_N_LAGS, ExperimentalVariogram};
pub use fit::{FitOptions, FitProblem, FitReport, fit_variogram, soft_l1_cost};
pub use kriging::{
    Anisotropy, EXACT_EPS, Grid, GridPrediction, KrigingOptions, MAX_NEIGHBORS, OrdinaryKriging,
    Parallelism, Prediction, VariogramSource, VariogramSpec, Weights,
};
pub use learned::{
    Belief, Choice, Criterion, DENSE_LIMIT, LearnedGp, LearnedOptions, MAX_DENSE_LOCATIONS,
    Selection, Storage,
};
pub use simulate::ConditionalSimulator;
pub use statistics::FitStatistics;
pub use universal::{UniversalKriging, UniversalOptions};
pub use variogram::{ModelKind, Param, Variogram};

/// Checks coordinates (samples' `xs`/`ys` or targets' `x`/`y`): finite and
/// at most [`MAX_COORDINATE`] in magnitude; the error names `field` and
/// the index.
pub(crate) fn check_coordinates(field: &'static str, vals: &[f64]) -> Result<(), GeostatError> {
    for (index, &value) in vals.iter().enumerate() {
        if !value.is_finite() {
            return Err(GeostatError::NonFinite {
                field,
                index,
                value,
            });
        }
        if value.abs() > MAX_COORDINATE {
            return Err(GeostatError::CoordinateRange {
                field,
                index,
                value,
            });
        }
    }
    Ok(())
}

/// Checks sample slices: equal lengths, at least `needed` points, all
/// finite, coordinates in range.
pub(crate) fn validate_samples(
    xs: &[f64],
    ys: &[f64],
    zs: &[f64],
    needed: usize,
    what: &'static str,
) -> Result<(), GeostatError> {
    if xs.len() != ys.len() || xs.len() != zs.len() {
        return Err(GeostatError::LengthMismatch {
            xs: xs.len(),
            ys: ys.len(),
            zs: zs.len(),
        });
    }
    if xs.len() < needed {
        return Err(GeostatError::TooFewPoints {
            what,
            needed,
            got: xs.len(),
        });
    }
    check_coordinates("xs", xs)?;
    check_coordinates("ys", ys)?;
    if let Some((index, &value)) = zs.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(GeostatError::NonFinite {
            field: "zs",
            index,
            value,
        });
    }
    Ok(())
}

/// The README's example, compiled and run as a doctest.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
