//! Stationary covariances on a regular lattice by the fast Fourier
//! transform (rustfft): the product of the `n x n` covariance with a vector
//! in `O(n log n)` and without the matrix, and exact draws of the
//! stationary field by circulant embedding.
//!
//! The lattice's `nx x ny` points (spacing `dx`, `dy`) are embedded in a
//! torus of `lx x ly` points with `lx >= 2 nx` (and `ly >= 2 ny`), on which
//! the covariance is the kernel at each offset's shortest image. Every
//! offset between two lattice points is then its own shortest image, so
//! the torus's circulant covariance restricted to the lattice is the
//! lattice's covariance, and a product with it is a circular convolution:
//! two 2-D transforms and one multiplication by the kernel's spectrum.
//! When the torus is also wider than twice the kernel's reach (its
//! support, as a spherical model's range), the spectrum is that of the
//! sampled kernel, which is non-negative for a valid covariance, so the
//! circulant is itself a covariance and its square root draws the field
//! exactly (Dietrich and Newsam, 1997). Negative spectrum entries at
//! rounding level are set to 0; larger ones are refused.

use std::sync::{Arc, Mutex};

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use crate::error::GeostatError;
use crate::variogram::Variogram;

/// The smallest number `>= n` with no prime factor above 3 (the fast
/// transform's sizes).
fn smooth_at_least(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        while r.is_multiple_of(2) {
            r /= 2;
        }
        while r.is_multiple_of(3) {
            r /= 3;
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

/// A set of locations on a regular lattice, embedded in a torus for the
/// fast transform (see the [module docs](self)).
pub struct Lattice {
    lx: usize,
    ly: usize,
    dx: f64,
    dy: f64,
    /// Each location's index on the torus (row-major, `ly` rows of `lx`).
    index: Vec<usize>,
    fwd_x: Arc<dyn Fft<f64>>,
    fwd_y: Arc<dyn Fft<f64>>,
    inv_x: Arc<dyn Fft<f64>>,
    inv_y: Arc<dyn Fft<f64>>,
    scratch_len: usize,
    /// Buffers kept between products (a product allocates only when
    /// another holds them).
    pool: Mutex<Vec<Work>>,
}

impl std::fmt::Debug for Lattice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lattice")
            .field("torus", &(self.lx, self.ly))
            .field("spacing", &(self.dx, self.dy))
            .field("locations", &self.index.len())
            .finish_non_exhaustive()
    }
}

/// The distinct values of `v` if they are evenly spaced: the first, the
/// spacing (1 for one value) and their number; `None` otherwise.
fn axis(v: &mut Vec<f64>) -> Option<(f64, f64, usize)> {
    v.sort_by(f64::total_cmp);
    v.dedup();
    let k = v.len();
    if k < 2 {
        return v.first().map(|&a| (a, 1.0, 1));
    }
    let (a, b) = (v[0], v[k - 1]);
    let d = (b - a) / (k - 1) as f64;
    let tol = 1e-9 * (a.abs().max(b.abs()).max(d));
    let even = v
        .iter()
        .enumerate()
        .all(|(i, &x)| (x - (a + i as f64 * d)).abs() <= tol);
    (even && d > 0.0).then_some((a, d, k))
}

/// Reusable buffers of one product.
struct Work {
    buf: Vec<Complex<f64>>,
    tmp: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl Lattice {
    /// The lattice of `locations` when they are distinct points of a
    /// regular lattice filling at least a quarter of its bounding box,
    /// embedded in a torus wide enough for a kernel that vanishes beyond
    /// `reach` (in the locations' units; 0 for none); `None` otherwise.
    ///
    /// ```
    /// use ipp_geostat::lattice::Lattice;
    /// let cells: Vec<(f64, f64)> = (0..12).map(|k| ((k % 4) as f64, (k / 4) as f64)).collect();
    /// assert!(Lattice::of(&cells, 0.0).is_some());
    /// assert!(Lattice::of(&[(0.0, 0.0), (1.0, 0.0), (2.5, 0.0)], 0.0).is_none());
    /// ```
    pub fn of(locations: &[(f64, f64)], reach: f64) -> Option<Lattice> {
        if locations.is_empty() || !reach.is_finite() || reach < 0.0 {
            return None;
        }
        let (x0, dx, nx) = axis(&mut locations.iter().map(|p| p.0).collect())?;
        let (y0, dy, ny) = axis(&mut locations.iter().map(|p| p.1).collect())?;
        if nx.checked_mul(ny)? > 4 * locations.len() {
            return None;
        }
        // The torus: every lattice offset its own shortest image, and the
        // kernel's support inside half the torus.
        let lx = smooth_at_least((2 * nx).max((2.0 * reach / dx).ceil() as usize + 2));
        let ly = smooth_at_least((2 * ny).max((2.0 * reach / dy).ceil() as usize + 2));
        let mut seen = vec![false; nx * ny];
        let mut index = Vec::with_capacity(locations.len());
        for &(x, y) in locations {
            let ix = ((x - x0) / dx).round() as usize;
            let iy = ((y - y0) / dy).round() as usize;
            if ix >= nx || iy >= ny || std::mem::replace(&mut seen[iy * nx + ix], true) {
                return None;
            }
            index.push(iy * lx + ix);
        }
        let mut planner = FftPlanner::new();
        let (fwd_x, inv_x) = (planner.plan_fft_forward(lx), planner.plan_fft_inverse(lx));
        let (fwd_y, inv_y) = (planner.plan_fft_forward(ly), planner.plan_fft_inverse(ly));
        let scratch_len = [&fwd_x, &fwd_y, &inv_x, &inv_y]
            .iter()
            .map(|f| f.get_inplace_scratch_len())
            .max()
            .unwrap_or(0);
        Some(Lattice {
            lx,
            ly,
            dx,
            dy,
            index,
            fwd_x,
            fwd_y,
            inv_x,
            inv_y,
            scratch_len,
            pool: Mutex::new(Vec::new()),
        })
    }

    /// Number of locations.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether it has no locations (never: [`Lattice::of`] refuses none).
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The torus's size `(lx, ly)`.
    pub fn torus(&self) -> (usize, usize) {
        (self.lx, self.ly)
    }

    fn work(&self) -> Work {
        let zero = Complex::new(0.0, 0.0);
        Work {
            buf: vec![zero; self.lx * self.ly],
            tmp: vec![zero; self.lx * self.ly],
            scratch: vec![zero; self.scratch_len],
        }
    }

    /// `f` on buffers from the pool (or new ones), returned after.
    fn with_work<R>(&self, f: impl FnOnce(&mut Work) -> R) -> R {
        let mut w = self
            .pool
            .lock()
            .ok()
            .and_then(|mut p| p.pop())
            .unwrap_or_else(|| self.work());
        let out = f(&mut w);
        if let Ok(mut p) = self.pool.lock() {
            p.push(w);
        }
        out
    }

    /// `w.buf` (rows of `lx`) to its 2-D transform in `w.tmp` (rows of
    /// `ly`: the transpose).
    fn forward(&self, w: &mut Work) {
        self.fwd_x.process_with_scratch(&mut w.buf, &mut w.scratch);
        transpose::transpose(&w.buf, &mut w.tmp, self.lx, self.ly);
        self.fwd_y.process_with_scratch(&mut w.tmp, &mut w.scratch);
    }

    /// The inverse of [`Lattice::forward`], unnormalised: `w.tmp` back to
    /// `w.buf`.
    fn inverse(&self, w: &mut Work) {
        self.inv_y.process_with_scratch(&mut w.tmp, &mut w.scratch);
        transpose::transpose(&w.tmp, &mut w.buf, self.ly, self.lx);
        self.inv_x.process_with_scratch(&mut w.buf, &mut w.scratch);
    }

    /// The spectrum of the covariance `kernel(h)` on the torus (`h` the
    /// distance of an offset's shortest image), in the transform's order.
    pub fn spectrum(&self, kernel: impl Fn(f64) -> f64) -> Spectrum {
        let mut w = self.work();
        for oy in 0..self.ly {
            let sy = oy.min(self.ly - oy) as f64 * self.dy;
            for ox in 0..self.lx {
                let sx = ox.min(self.lx - ox) as f64 * self.dx;
                w.buf[oy * self.lx + ox] = Complex::new(kernel(sx.hypot(sy)), 0.0);
            }
        }
        self.forward(&mut w);
        Spectrum(w.tmp.iter().map(|c| c.re).collect())
    }

    /// `out_a = K a` and, given `b`, `out_b = K b` (one complex transform
    /// carries both), for the covariance `K` of `spectrum`; every slice one
    /// value per location.
    pub fn apply(
        &self,
        spectrum: &Spectrum,
        a: &[f64],
        b: Option<&[f64]>,
        out_a: &mut [f64],
        out_b: Option<&mut [f64]>,
    ) {
        self.with_work(|w| {
            w.buf.fill(Complex::new(0.0, 0.0));
            for (k, &t) in self.index.iter().enumerate() {
                w.buf[t] = Complex::new(a[k], b.map_or(0.0, |b| b[k]));
            }
            self.forward(w);
            for (c, &s) in w.tmp.iter_mut().zip(&spectrum.0) {
                *c *= s;
            }
            self.inverse(w);
            let norm = 1.0 / (self.lx * self.ly) as f64;
            for (o, &t) in out_a.iter_mut().zip(&self.index) {
                *o = w.buf[t].re * norm;
            }
            if let Some(out_b) = out_b {
                for (o, &t) in out_b.iter_mut().zip(&self.index) {
                    *o = w.buf[t].im * norm;
                }
            }
        })
    }

    /// Two independent draws of the zero-mean field of covariance
    /// `spectrum` at the locations, from `rng`: the real and imaginary
    /// parts of the inverse transform of `sqrt(spectrum / N)` times complex
    /// white noise. Refused when the spectrum is negative beyond rounding
    /// (the torus too narrow for the kernel, or not a covariance).
    pub fn draw(
        &self,
        spectrum: &Spectrum,
        rng: &mut impl Rng,
    ) -> Result<[Vec<f64>; 2], GeostatError> {
        let top = spectrum.0.iter().fold(0.0f64, |a, &s| a.max(s.abs()));
        let low = spectrum.0.iter().fold(0.0f64, |a, &s| a.min(s));
        if low < -1e-8 * top {
            return Err(GeostatError::Learned(format!(
                "the stationary part's circulant embedding has a negative eigenvalue ({low:e} of {top:e}): not a covariance on this torus"
            )));
        }
        let mut w = self.work();
        let n = (self.lx * self.ly) as f64;
        for (c, &s) in w.tmp.iter_mut().zip(&spectrum.0) {
            let sd = (s.max(0.0) / n).sqrt();
            let re: f64 = StandardNormal.sample(rng);
            let im: f64 = StandardNormal.sample(rng);
            *c = Complex::new(sd * re, sd * im);
        }
        self.inverse(&mut w);
        let re = self.index.iter().map(|&t| w.buf[t].re).collect();
        let im = self.index.iter().map(|&t| w.buf[t].im).collect();
        Ok([re, im])
    }
}

/// A stationary covariance's spectrum on a [`Lattice`]'s torus.
#[derive(Clone, Debug, PartialEq)]
pub struct Spectrum(Vec<f64>);

/// `count` draws of the zero-mean stationary field of a bounded `variogram`
/// (`C(h) = sill - gamma(h)`, the nugget on its own) on the `nx x ny` cells
/// of spacing 1, row-major, by circulant embedding: memory and time
/// `O(nx ny log(nx ny))` a draw, for grids too large for a Cholesky factor.
/// A kernel without compact support (exponential, gaussian) is embedded on
/// a torus at least twice its practical range and refused if that leaves
/// its spectrum negative beyond rounding.
///
/// ```
/// use ipp_geostat::{Variogram, lattice::stationary_draws};
/// use rand::{SeedableRng, rngs::StdRng};
/// let v = Variogram::Spherical { psill: 1.0, range: 8.0, nugget: 0.0 };
/// let f = stationary_draws(64, 64, &v, 3, &mut StdRng::seed_from_u64(1))?;
/// assert_eq!((f.len(), f[0].len()), (3, 64 * 64));
/// # Ok::<(), ipp_geostat::GeostatError>(())
/// ```
pub fn stationary_draws(
    nx: usize,
    ny: usize,
    variogram: &Variogram,
    count: usize,
    rng: &mut impl Rng,
) -> Result<Vec<Vec<f64>>, GeostatError> {
    variogram.validate()?;
    let Some(sill) = variogram.sill() else {
        return Err(GeostatError::Learned(format!(
            "a {} variogram is unbounded: it has no covariance",
            variogram.kind().name()
        )));
    };
    let cells: Vec<(f64, f64)> = (0..nx * ny)
        .map(|k| ((k % nx) as f64, (k / nx) as f64))
        .collect();
    let (p, k) = variogram.params();
    let reach = if k >= 2 { p[1] } else { 0.0 };
    let lattice = Lattice::of(&cells, reach).ok_or_else(|| {
        GeostatError::Learned(format!(
            "a grid of {nx} x {ny} cells: expected at least one"
        ))
    })?;
    let nugget = variogram.nugget();
    let spectrum = lattice.spectrum(|h| {
        if h == 0.0 {
            sill - nugget
        } else {
            sill - variogram.gamma(h)
        }
    });
    let mut out: Vec<Vec<f64>> = Vec::with_capacity(count);
    while out.len() < count {
        for f in lattice.draw(&spectrum, rng)? {
            if out.len() < count {
                out.push(f);
            }
        }
    }
    if nugget > 0.0 {
        let sd = nugget.sqrt();
        for f in &mut out {
            for v in f.iter_mut() {
                let e: f64 = StandardNormal.sample(rng);
                *v += sd * e;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    fn cells(nx: usize, ny: usize) -> Vec<(f64, f64)> {
        (0..nx * ny)
            .map(|k| ((k % nx) as f64 * 0.5, (k / nx) as f64 * 2.0))
            .collect()
    }

    #[test]
    fn the_product_equals_the_dense_matrix_times_the_vector() {
        let (nx, ny) = (7, 5);
        let mut loc = cells(nx, ny);
        loc.reverse();
        let v = Variogram::Spherical {
            psill: 1.5,
            range: 3.0,
            nugget: 0.0,
        };
        let k = |h: f64| 1.5 - v.gamma(h);
        let lat = Lattice::of(&loc, 3.0).expect("a lattice");
        let spec = lat.spectrum(k);
        let n = loc.len();
        let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let (mut oa, mut ob) = (vec![0.0; n], vec![0.0; n]);
        lat.apply(&spec, &a, Some(&b), &mut oa, Some(&mut ob));
        for i in 0..n {
            let (mut ea, mut eb) = (0.0, 0.0);
            for j in 0..n {
                let h = (loc[i].0 - loc[j].0).hypot(loc[i].1 - loc[j].1);
                ea += k(h) * a[j];
                eb += k(h) * b[j];
            }
            assert!((oa[i] - ea).abs() < 1e-12, "{i}: {} vs {ea}", oa[i]);
            assert!((ob[i] - eb).abs() < 1e-12);
        }
    }

    #[test]
    fn draws_have_the_covariance() {
        // Two neighbours and a far pair, over many draws.
        let v = Variogram::Spherical {
            psill: 2.0,
            range: 6.0,
            nugget: 0.0,
        };
        let mut rng = StdRng::seed_from_u64(3);
        let draws = stationary_draws(16, 12, &v, 4000, &mut rng).expect("draws");
        let cov = |i: usize, j: usize| {
            draws.iter().map(|f| f[i] * f[j]).sum::<f64>() / draws.len() as f64
        };
        assert!((cov(0, 0) - 2.0).abs() < 0.15, "{}", cov(0, 0));
        let want = 2.0 - v.gamma(2.0);
        assert!(
            (cov(20, 22) - want).abs() < 0.15,
            "{} vs {want}",
            cov(20, 22)
        );
        assert!(cov(0, 191).abs() < 0.15);
    }

    #[test]
    fn odd_sets_are_not_lattices() {
        assert!(Lattice::of(&[], 0.0).is_none());
        assert!(Lattice::of(&[(0.0, 0.0), (0.0, 0.0)], 0.0).is_none());
        assert!(Lattice::of(&[(0.0, 0.0), (1.0, 0.0), (9.0, 0.0)], 0.0).is_none());
        // Too sparse for its box.
        let sparse: Vec<(f64, f64)> = (0..5).map(|k| (k as f64, k as f64)).collect();
        assert!(Lattice::of(&sparse, 0.0).is_none());
        assert!(Lattice::of(&[(0.0, 0.0)], 0.0).is_some());
    }
}
