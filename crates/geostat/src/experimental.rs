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
        if n_lags == 0 {
            return Err(GeostatError::InvalidLags(n_lags));
        }
        let n = xs.len();
        if n * (n - 1) / 2 > STREAM_PAIRS {
            return Ok(Self::streamed(xs, ys, zs, n_lags));
        }
        // Row by row into slices (no push), then the distances' square
        // roots in one pass.
        let pairs = n * (n - 1) / 2;
        let (mut d, mut g) = (vec![0.0; pairs], vec![0.0; pairs]);
        let mut k = 0;
        for i in 0..n {
            let (xi, yi, zi) = (xs[i], ys[i], zs[i]);
            let len = n - 1 - i;
            let rows = d[k..k + len].iter_mut().zip(&mut g[k..k + len]);
            for ((dv, gv), ((&xj, &yj), &zj)) in
                rows.zip(xs[i + 1..].iter().zip(&ys[i + 1..]).zip(&zs[i + 1..]))
            {
                let (dx, dy, dz) = (xi - xj, yi - yj, zi - zj);
                *dv = dx * dx + dy * dy;
                *gv = 0.5 * (dz * dz);
            }
            k += len;
        }
        crate::solve::sqrt_in_place(&mut d);
        Self::from_pairs(&d, &g, n_lags)
    }

    /// [`ExperimentalVariogram::new`] above [`STREAM_PAIRS`] pairs (and
    /// local kriging's fit): two passes over the pairs (extremes, then
    /// bins), in memory of the bins only; compensated (Neumaier) sums
    /// instead of numpy's pairwise ones. Rows of pairs go to rayon's pool
    /// in chunks fixed by `n` alone and are combined in order, so the
    /// result does not depend on the threads.
    // Long: a numeric kernel, two passes over all pairs (extremes, then compensated bin sums) in fixed chunks.
    pub(crate) fn streamed(xs: &[f64], ys: &[f64], zs: &[f64], n_lags: usize) -> Self {
        use rayon::prelude::*;
        let n = xs.len();
        let d2 = |i: usize, j: usize| (xs[i] - xs[j]).powi(2) + (ys[i] - ys[j]).powi(2);
        // Row ranges of about equal pair counts (row i has n - 1 - i).
        let chunks = 64.min(n);
        let target = (n * (n - 1) / 2).div_ceil(chunks).max(1);
        let mut starts = vec![0];
        let mut acc = 0;
        for i in 0..n {
            acc += n - 1 - i;
            if acc >= target && i + 1 < n {
                starts.push(i + 1);
                acc = 0;
            }
        }
        starts.push(n);
        let ranges: Vec<(usize, usize)> = starts.windows(2).map(|w| (w[0], w[1])).collect();
        // The square root is monotone and correctly rounded: the extremes
        // of the distances are the roots of the extremes of their squares.
        let (lo, hi) = ranges
            .par_iter()
            .map(|&(r0, r1)| {
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for i in r0..r1 {
                    for j in i + 1..n {
                        let s = d2(i, j);
                        lo = lo.min(s);
                        hi = hi.max(s);
                    }
                }
                (lo, hi)
            })
            .reduce(
                || (f64::INFINITY, f64::NEG_INFINITY),
                |a, b| (a.0.min(b.0), a.1.max(b.1)),
            );
        let bins = Bins::new(lo.sqrt(), hi.sqrt(), n_lags);
        let parts: Vec<(Vec<usize>, Vec<Neumaier>, Vec<Neumaier>)> = ranges
            .par_iter()
            .map(|&(r0, r1)| {
                let mut count = vec![0usize; n_lags];
                let mut sum_d = vec![Neumaier::default(); n_lags];
                let mut sum_g = vec![Neumaier::default(); n_lags];
                for i in r0..r1 {
                    for j in i + 1..n {
                        let d = d2(i, j).sqrt();
                        let b = bins.of(d);
                        if b < n_lags {
                            count[b] += 1;
                            sum_d[b].add(d);
                            sum_g[b].add(0.5 * (zs[i] - zs[j]).powi(2));
                        }
                    }
                }
                (count, sum_d, sum_g)
            })
            .collect();
        let mut count = vec![0usize; n_lags];
        let mut sum_d = vec![Neumaier::default(); n_lags];
        let mut sum_g = vec![Neumaier::default(); n_lags];
        for (c, sd, sg) in &parts {
            for k in 0..n_lags {
                count[k] += c[k];
                sum_d[k].merge(sd[k]);
                sum_g[k].merge(sg[k]);
            }
        }
        let mut ev = ExperimentalVariogram {
            lags: Vec::new(),
            semivariance: Vec::new(),
            counts: Vec::new(),
        };
        for k in 0..n_lags {
            if count[k] > 0 {
                ev.lags.push(sum_d[k].total() / count[k] as f64);
                ev.semivariance.push(sum_g[k].total() / count[k] as f64);
                ev.counts.push(count[k]);
            }
        }
        ev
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
        let (dmin, dmax) = extremes(d);
        let bins = Bins::new(dmin, dmax, n_lags);
        let mut bin = vec![0usize; d.len()];
        bins.all(d, &mut bin);
        // Counting sort by bin (order kept within a bin, as numpy's masks
        // keep it), then numpy's pairwise sum over each bin.
        let (offset, sorted_d, sorted_g) = sort_by_bin(&bin, d, g, n_lags);
        let count: Vec<usize> = (0..n_lags).map(|k| offset[k + 1] - offset[k]).collect();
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

/// Consecutive runs of pairs the counting sort visits side by side.
const RUNS: usize = 4;

/// The pairs' distances `d` and semivariances `g` sorted by their `bin`
/// (in `0..=n_lags`), each bin's in list order, and where each bin starts
/// (`offset[k]..offset[k + 1]`). The pairs in four consecutive runs,
/// visited side by side, each with its own running counts: four chains of
/// count loads and stores through memory instead of one (a pair's place
/// waited on the previous pair's count whenever both fell in one bin; with
/// the bins in one pass, `ExperimentalVariogram::new` at n = 50 took
/// 9.6-10.0 us against 10.8-11.3, twelve alternations on a Zen 5 VM).
fn sort_by_bin(
    bin: &[usize],
    d: &[f64],
    g: &[f64],
    n_lags: usize,
) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
    let len = d.len();
    let q = len / RUNS;
    let mut counts = vec![[0usize; RUNS]; n_lags + 1];
    for i in 0..q {
        for r in 0..RUNS {
            counts[bin[r * q + i]][r] += 1;
        }
    }
    for &b in &bin[RUNS * q..] {
        counts[b][RUNS - 1] += 1;
    }
    let mut offset = vec![0usize; n_lags + 2];
    let mut next = vec![[0usize; RUNS]; n_lags + 1];
    for k in 0..=n_lags {
        let mut at = offset[k];
        for r in 0..RUNS {
            next[k][r] = at;
            at += counts[k][r];
        }
        offset[k + 1] = at;
    }
    let mut sorted_d = vec![0.0; len];
    let mut sorted_g = vec![0.0; len];
    for i in 0..q {
        for r in 0..RUNS {
            let j = r * q + i;
            let b = bin[j];
            sorted_d[next[b][r]] = d[j];
            sorted_g[next[b][r]] = g[j];
            next[b][r] += 1;
        }
    }
    for j in RUNS * q..len {
        let b = bin[j];
        sorted_d[next[b][RUNS - 1]] = d[j];
        sorted_g[next[b][RUNS - 1]] = g[j];
        next[b][RUNS - 1] += 1;
    }
    (offset, sorted_d, sorted_g)
}

/// The smallest and largest of `d` (no NaN), in four lanes so that the
/// comparisons vectorise (a single running minimum is one long chain).
fn extremes(d: &[f64]) -> (f64, f64) {
    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    let chunks = d.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..4 {
            lo[k] = if c[k] < lo[k] { c[k] } else { lo[k] };
            hi[k] = if c[k] > hi[k] { c[k] } else { hi[k] };
        }
    }
    let (mut l, mut h) = (
        lo[0].min(lo[1]).min(lo[2].min(lo[3])),
        hi[0].max(hi[1]).max(hi[2].max(hi[3])),
    );
    for &v in rest {
        l = l.min(v);
        h = h.max(v);
    }
    (l, h)
}

/// Number of pairs above which [`ExperimentalVariogram::new`] bins the
/// pairs as it visits them instead of storing them (2^23 pairs, about 4100
/// samples: the stored way needs 40 bytes a pair, 336 MB here). Bin means
/// then differ from PyKrige's in the last bits only (compensated sums
/// instead of numpy's pairwise ones).
pub const STREAM_PAIRS: usize = 1 << 23;

/// PyKrige's lag bins: `n_lags` equal widths from `dmin`, the last edge
/// `dmax + 0.001`, half-open.
struct Bins {
    edges: Vec<f64>,
    dmin: f64,
    inv: f64,
    n_lags: usize,
}

impl Bins {
    fn new(dmin: f64, dmax: f64, n_lags: usize) -> Self {
        let dd = (dmax - dmin) / n_lags as f64;
        // Edges exactly as PyKrige computes them: dmin + k * dd, the last
        // one dmax + 0.001.
        let mut edges = Vec::with_capacity(n_lags + 1);
        edges.extend((0..n_lags).map(|k| dmin + k as f64 * dd));
        edges.push(dmax + 0.001);
        let inv = if dd > 0.0 { 1.0 / dd } else { 0.0 };
        Bins {
            edges,
            dmin,
            inv,
            n_lags,
        }
    }

    /// The bin of every distance of `d` into `bin` ([`Bins::of`] of each).
    /// With up to 8 bins and edges in order, as counts of the inner edges
    /// at or below each distance, in one pass over the pairs (compares and
    /// adds in whole vectors, no branch): with the edges in order, the
    /// half-open bins do not overlap and that count is the one bin whose
    /// edges hold the distance. (Binning 1,225 pairs: 11.0-11.5 us against
    /// 13.5-13.7 by `of` at 6 and 8 lags, with a pass per edge; at 16 lags
    /// 14.2-14.8 against 13.5-14.3, so more bins take `of`. One pass for
    /// all edges instead of one per edge: `ExperimentalVariogram::new` at
    /// n = 50, 6 lags, 10.8-11.5 us against 11.4-12.3, Zen 5 VM.)
    fn all(&self, d: &[f64], bin: &mut [usize]) {
        let (edges, n_lags) = (&self.edges, self.n_lags);
        // Edges in order and none NaN (an infinite distance makes them NaN).
        if n_lags > 8 || !edges.windows(2).all(|w| w[0] <= w[1]) {
            for (b, &di) in bin.iter_mut().zip(d) {
                *b = self.of(di);
            }
            return;
        }
        // The inner edges in eight lanes, the unused ones infinite (no
        // finite distance reaches them, and an infinite one is outside the
        // bins anyway), all compared in one pass over the pairs.
        let mut inner = [f64::INFINITY; 8];
        inner[..n_lags - 1].copy_from_slice(&edges[1..n_lags]);
        let (lo, hi) = (edges[0], edges[n_lags]);
        for (b, &di) in bin.iter_mut().zip(d) {
            let k = inner.iter().map(|&e| usize::from(di >= e)).sum();
            *b = if di >= lo && di < hi { k } else { n_lags };
        }
    }

    /// The bin of distance `di` (`n_lags`: outside every bin): the
    /// arithmetic guess, corrected against the exact edges so that pairs on
    /// an edge land where PyKrige puts them.
    #[inline]
    fn of(&self, di: f64) -> usize {
        let (edges, n_lags) = (&self.edges, self.n_lags);
        let mut k = (((di - self.dmin) * self.inv) as usize).min(n_lags - 1);
        // The guess is almost always right.
        if di >= edges[k] && di < edges[k + 1] {
            return k;
        }
        while k > 0 && di < edges[k] {
            k -= 1;
        }
        while k + 1 < n_lags && di >= edges[k + 1] {
            k += 1;
        }
        if di >= edges[k] && di < edges[k + 1] {
            k
        } else {
            n_lags
        }
    }
}

/// Neumaier's compensated sum.
#[derive(Copy, Clone, Default)]
struct Neumaier {
    sum: f64,
    c: f64,
}

impl Neumaier {
    #[inline]
    fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.c += (self.sum - t) + x;
        } else {
            self.c += (x - t) + self.sum;
        }
        self.sum = t;
    }

    /// Adds another compensated sum.
    fn merge(&mut self, other: Neumaier) {
        self.add(other.sum);
        self.c += other.c;
    }

    fn total(self) -> f64 {
        self.sum + self.c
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

#[cfg(test)]
mod stream_tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The counting sort keeps each bin's pairs in list order: every bin's
    /// sums are numpy's pairwise sums of its pairs filtered in order, to the
    /// bit, for lengths around the pairwise sum's blocks (8 and 128).
    #[test]
    fn bins_sum_their_pairs_in_list_order() {
        use rand::{RngExt, SeedableRng, rngs::StdRng};
        let mut rng = StdRng::seed_from_u64(3);
        for len in (1..40).chain([127, 128, 129, 300, 1225]) {
            for lags in [1, 2, 6, 9] {
                let d: Vec<f64> = (0..len).map(|_| rng.random_range(0.0..10.0)).collect();
                let g: Vec<f64> = (0..len).map(|_| rng.random_range(0.0..3.0)).collect();
                let ev = ExperimentalVariogram::from_pairs(&d, &g, lags).unwrap();
                let (lo, hi) = extremes(&d);
                let bins = Bins::new(lo, hi, lags);
                let mut k = 0;
                for b in 0..lags {
                    let pick = |v: &[f64]| -> Vec<f64> {
                        v.iter()
                            .zip(&d)
                            .filter(|&(_, &di)| bins.of(di) == b)
                            .map(|(&x, _)| x)
                            .collect()
                    };
                    let (pd, pg) = (pick(&d), pick(&g));
                    if pd.is_empty() {
                        continue;
                    }
                    let c = pd.len() as f64;
                    assert_eq!(ev.counts[k], pd.len(), "{len} pairs, {lags} lags");
                    assert_eq!(ev.lags[k].to_bits(), (pairwise_sum(&pd) / c).to_bits());
                    assert_eq!(
                        ev.semivariance[k].to_bits(),
                        (pairwise_sum(&pg) / c).to_bits()
                    );
                    k += 1;
                }
                assert_eq!(k, ev.lags.len());
            }
        }
    }

    /// Every distance's bin from [`Bins::all`] is [`Bins::of`]'s: distances
    /// on the edges and a hair either side, outside the bins, NaN, all
    /// distances equal, bins above the counted path's 8, an infinite
    /// largest distance (NaN edges) and edges out of order.
    #[test]
    fn all_bins_are_each_distances_bin() {
        let cases = [
            (0.5, 9.5, 6),
            (0.0, 1.0, 1),
            (2.0, 2.0, 6),
            (0.1, 7.3, 8),
            (0.1, 7.3, 9),
            (1e16, 1e16 + 64.0, 6),
            (0.5, f64::INFINITY, 3),
        ];
        let unordered = Bins {
            edges: vec![0.0, 2.0, 1.0, 3.0],
            dmin: 0.0,
            inv: 1.0,
            n_lags: 3,
        };
        let made = cases
            .iter()
            .map(|&(lo, hi, lags)| (lo, hi, Bins::new(lo, hi, lags)));
        for (lo, hi, bins) in made.chain([(0.0, 3.0, unordered)]) {
            let lags = bins.n_lags;
            let mut d: Vec<f64> = vec![f64::NAN, lo - 1.0, hi + 1.0, hi, lo];
            for &e in &bins.edges {
                d.extend([e, e.next_down(), e.next_up()]);
            }
            d.extend((0..200).map(|i| lo + (hi - lo) * f64::from(i) / 199.0));
            let mut got = vec![0; d.len()];
            bins.all(&d, &mut got);
            for (&di, &b) in d.iter().zip(&got) {
                assert_eq!(b, bins.of(di), "{di} in {lags} bins from {lo} to {hi}");
            }
        }
    }

    /// Above [`STREAM_PAIRS`] the bins are filled as the pairs are
    /// visited: the same bins and counts, means equal to rounding.
    #[test]
    fn streamed_bins_match_the_stored_ones() {
        let n = 400;
        let xs: Vec<f64> = (0..n).map(|i| ((i * 37) % 101) as f64 * 0.3).collect();
        let ys: Vec<f64> = (0..n)
            .map(|i| ((i * 61) % 89) as f64 * 0.7 + i as f64 * 1e-3)
            .collect();
        let zs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.13).sin() * 3.0).collect();
        for lags in [1, 6, 17] {
            let stored = ExperimentalVariogram::new(&xs, &ys, &zs, lags).unwrap();
            let streamed = ExperimentalVariogram::streamed(&xs, &ys, &zs, lags);
            for threads in [1, 3] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let again = pool.install(|| ExperimentalVariogram::streamed(&xs, &ys, &zs, lags));
                assert_eq!(again, streamed, "{threads} threads");
            }
            assert_eq!(stored.counts, streamed.counts);
            for (a, b) in stored
                .lags
                .iter()
                .zip(&streamed.lags)
                .chain(stored.semivariance.iter().zip(&streamed.semivariance))
            {
                assert!((a - b).abs() <= 1e-13 * a.abs(), "{a} vs {b}");
            }
        }
    }
}
