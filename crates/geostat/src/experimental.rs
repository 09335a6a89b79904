//! The experimental (binned) semivariogram, binned as PyKrige bins it.
//!
//! For `n` points there are `n (n - 1) / 2` pairs, each with a distance
//! `d_ij` and a semivariance `(z_i - z_j)^2 / 2`. The distances are cut into
//! `n_lags` equal-width bins from the smallest to the largest pair distance;
//! the last edge is moved out by 0.001 so the largest pair falls inside. Bins
//! are half-open, `[lo, hi)`. Each non-empty bin reports the mean distance and
//! mean semivariance of its pairs; empty bins are dropped, so there may be
//! fewer than `n_lags` lags.

use crate::error::GeostatError;
use crate::validate_samples;

/// PyKrige's default number of lag bins.
pub const DEFAULT_N_LAGS: usize = 6;

/// A binned experimental semivariogram.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ExperimentalVariogram {
    /// Mean pair distance of each non-empty bin, increasing.
    pub lags: Vec<f64>,
    /// Mean semivariance of each non-empty bin.
    pub semivariance: Vec<f64>,
    /// Number of pairs in each non-empty bin.
    pub counts: Vec<usize>,
}

impl ExperimentalVariogram {
    /// Bins the semivariances of all pairs of the samples `(xs[i], ys[i],
    /// zs[i])` into `n_lags` bins (PyKrige's default is
    /// [`DEFAULT_N_LAGS`]).
    ///
    /// ```
    /// use ipp_geostat::ExperimentalVariogram;
    /// let ev = ExperimentalVariogram::new(&[0.0, 1.0, 2.0], &[0.0; 3], &[1.0, 2.0, 4.0], 2).unwrap();
    /// // pairs: d=1 (g=0.5), d=1 (g=2), d=2 (g=4.5)
    /// assert_eq!(ev.lags, vec![1.0, 2.0]);
    /// assert_eq!(ev.semivariance, vec![1.25, 4.5]);
    /// ```
    pub fn new(xs: &[f64], ys: &[f64], zs: &[f64], n_lags: usize) -> Result<Self, GeostatError> {
        validate_samples(xs, ys, zs, 2, "an experimental variogram")?;
        let n = xs.len();
        let mut d = Vec::with_capacity(n * (n - 1) / 2);
        let mut g = Vec::with_capacity(n * (n - 1) / 2);
        for i in 0..n {
            for j in i + 1..n {
                d.push(((xs[i] - xs[j]).powi(2) + (ys[i] - ys[j]).powi(2)).sqrt());
                g.push(0.5 * (zs[i] - zs[j]).powi(2));
            }
        }
        Self::from_pairs(&d, &g, n_lags)
    }

    /// Bins given pair distances `d` and semivariances `g` (same length,
    /// at least one pair).
    pub fn from_pairs(d: &[f64], g: &[f64], n_lags: usize) -> Result<Self, GeostatError> {
        if n_lags == 0 {
            return Err(GeostatError::InvalidLags(n_lags));
        }
        if d.is_empty() || d.len() != g.len() {
            return Err(GeostatError::TooFewPoints {
                what: "an experimental variogram",
                needed: 2,
                got: usize::from(!d.is_empty()),
            });
        }
        let dmin = d.iter().copied().fold(f64::INFINITY, f64::min);
        let dmax = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let dd = (dmax - dmin) / n_lags as f64;
        // Edges exactly as PyKrige computes them: dmin + k * dd, the last
        // one dmax + 0.001.
        let mut edges = Vec::with_capacity(n_lags + 1);
        edges.extend((0..n_lags).map(|k| dmin + k as f64 * dd));
        edges.push(dmax + 0.001);
        let inv = if dd > 0.0 { 1.0 / dd } else { 0.0 };
        // Bin of each pair (n_lags = outside every bin): the arithmetic
        // guess, corrected against the exact edges so that pairs on an edge
        // land where PyKrige puts them.
        let mut bin = Vec::with_capacity(d.len());
        let mut count = vec![0usize; n_lags + 1];
        for &di in d {
            let mut k = (((di - dmin) * inv) as usize).min(n_lags - 1);
            while k > 0 && di < edges[k] {
                k -= 1;
            }
            while k + 1 < n_lags && di >= edges[k + 1] {
                k += 1;
            }
            let b = if di >= edges[k] && di < edges[k + 1] {
                k
            } else {
                n_lags
            };
            count[b] += 1;
            bin.push(b);
        }
        // Counting sort by bin (order kept within a bin, as numpy's masks
        // keep it), then numpy's pairwise sum over each bin.
        let mut offset = vec![0usize; n_lags + 2];
        for k in 0..=n_lags {
            offset[k + 1] = offset[k] + count[k];
        }
        let mut sorted_d = vec![0.0; d.len()];
        let mut sorted_g = vec![0.0; d.len()];
        let mut next = offset.clone();
        for ((&b, &di), &gi) in bin.iter().zip(d).zip(g) {
            sorted_d[next[b]] = di;
            sorted_g[next[b]] = gi;
            next[b] += 1;
        }
        let mut sum_d = vec![0.0; n_lags];
        let mut sum_g = vec![0.0; n_lags];
        for k in 0..n_lags {
            sum_d[k] = pairwise_sum(&sorted_d[offset[k]..offset[k + 1]]);
            sum_g[k] = pairwise_sum(&sorted_g[offset[k]..offset[k + 1]]);
        }
        let mut ev = ExperimentalVariogram {
            lags: Vec::new(),
            semivariance: Vec::new(),
            counts: Vec::new(),
        };
        for k in 0..n_lags {
            if count[k] > 0 {
                ev.lags.push(sum_d[k] / count[k] as f64);
                ev.semivariance.push(sum_g[k] / count[k] as f64);
                ev.counts.push(count[k]);
            }
        }
        Ok(ev)
    }
}

/// numpy's pairwise summation (what `np.mean` adds with), so that bin means
/// agree with PyKrige's to the last bit.
pub(crate) fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        let mut r = 0.0;
        for &x in a {
            r += x;
        }
        r
    } else if n <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let full = n - n % 8;
        let mut i = 8;
        while i < full {
            for j in 0..8 {
                r[j] += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[full..] {
            res += x;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}
