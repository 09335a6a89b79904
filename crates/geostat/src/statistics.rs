//! PyKrige's variogram fit statistics: how well a variogram predicts the
//! samples it was given, by sequential cross-validation.
//!
//! Sample `i` (from the second on) is kriged from samples `0..i` with the
//! model's variogram (global kriging of those subsets, for a local model
//! too, as PyKrige computes them whatever `n_closest_points`); `delta[i]` is its error (value minus prediction),
//! `sigma[i]` the kriging standard deviation and `epsilon = delta / sigma`
//! the standardised error. Entries whose kriging variance is below 1e-10
//! (a sample at or next to an earlier one) are dropped, as PyKrige drops
//! them. Then (Kitanidis, *Introduction to Geostatistics*, 1997):
//!
//! * `Q1 = |sum epsilon| / (m - 1)`: near 0 for an unbiased model;
//! * `Q2 = sum epsilon^2 / (m - 1)`: near 1 when the variance is right;
//! * `cR = Q2 exp(mean(ln sigma^2))`: small for a model that predicts well.
//!
//! These are PyKrige's `OrdinaryKriging(..., enable_statistics=True)`
//! values (`delta`, `sigma`, `epsilon`, `Q1`, `Q2`, `cR`), matched to 1e-9
//! by the parity tests. Cost: one kriging system per sample, O(n^4) in
//! all, as in PyKrige: fine for hundreds of samples.

use crate::error::GeostatError;
use crate::kriging::OrdinaryKriging;

/// The statistics of [`OrdinaryKriging::statistics`] (see the
/// [module docs](self)).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FitStatistics {
    /// Value minus prediction of each kept sample.
    pub delta: Vec<f64>,
    /// Kriging standard deviation of each kept sample.
    pub sigma: Vec<f64>,
    /// `delta / sigma`.
    pub epsilon: Vec<f64>,
    /// `|sum epsilon| / (m - 1)`.
    pub q1: f64,
    /// `sum epsilon^2 / (m - 1)`.
    pub q2: f64,
    /// `Q2 exp(mean(ln sigma^2))`.
    pub cr: f64,
}

/// PyKrige's threshold on the kriging variance.
const EPS: f64 = 1e-10;

impl OrdinaryKriging {
    /// PyKrige's variogram fit statistics of this model (see
    /// [`statistics`](crate::statistics)).
    ///
    /// ```
    /// use ipp_geostat::{OrdinaryKriging, Variogram};
    /// let v = Variogram::Spherical { psill: 1.0, range: 10.0, nugget: 0.1 };
    /// let xs = [0.0, 3.0, 6.0, 1.0, 8.0, 4.0];
    /// let ys = [0.0, 1.0, 5.0, 7.0, 2.0, 9.0];
    /// let zs = [1.0, 1.4, 2.1, 1.2, 1.9, 2.6];
    /// let s = OrdinaryKriging::new(&xs, &ys, &zs, v)?.statistics()?;
    /// assert_eq!(s.epsilon.len(), 5);
    /// assert!(s.q1 >= 0.0 && s.q2 > 0.0 && s.cr > 0.0);
    /// # Ok::<(), ipp_geostat::GeostatError>(())
    /// ```
    ///
    /// Errors: fewer than three samples (the statistics divide by
    /// `m - 1`), or a singular system of a subset.
    pub fn statistics(&self) -> Result<FitStatistics, GeostatError> {
        let (_, _, zs) = self.samples();
        // In the anisotropy's space, as PyKrige computes them.
        let (xs, ys) = self.space_samples();
        if xs.len() < 3 {
            return Err(GeostatError::TooFewPoints {
                what: "the fit statistics",
                needed: 3,
                got: xs.len(),
            });
        }
        let v = *self.variogram();
        let (mut delta, mut sigma) = (Vec::new(), Vec::new());
        for i in 1..xs.len() {
            let p = OrdinaryKriging::new(&xs[..i], &ys[..i], &zs[..i], v)?.predict(xs[i], ys[i])?;
            if p.variance.abs() < EPS {
                continue;
            }
            let s = p.variance.sqrt();
            // A negative variance (rounding) gives NaN and is dropped, as
            // PyKrige's `sigma > eps` drops it.
            if s > EPS {
                delta.push(zs[i] - p.mean);
                sigma.push(s);
            }
        }
        let m = delta.len();
        if m < 2 {
            return Err(GeostatError::TooFewPoints {
                what: "the fit statistics (samples with a kriging variance above 1e-10)",
                needed: 2,
                got: m,
            });
        }
        let epsilon: Vec<f64> = delta.iter().zip(&sigma).map(|(d, s)| d / s).collect();
        let q1 = (epsilon.iter().sum::<f64>() / (m - 1) as f64).abs();
        let q2 = epsilon.iter().map(|e| e * e).sum::<f64>() / (m - 1) as f64;
        let cr = q2 * (sigma.iter().map(|s| (s * s).ln()).sum::<f64>() / m as f64).exp();
        Ok(FitStatistics {
            delta,
            sigma,
            epsilon,
            q1,
            q2,
            cr,
        })
    }
}
