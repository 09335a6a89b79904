//! A learned model's covariance without the `n x n` matrix (the
//! [`Storage::LowRank`](crate::learned::Storage) of
//! [`LearnedGp`](crate::LearnedGp)):
//!
//! ```text
//! C = keep V V^T + D + K
//! ```
//!
//! with `V` the centred training fields over `sqrt(m - 1)` (`n x m`, so
//! `V V^T` is the sample covariance `S`, of rank below `m`), `keep = 1 -
//! lambda` (the shrinkage), `D` diagonal (`lambda diag(S)` plus the
//! nugget) and `K` the stationary part, applied to a vector by the fast
//! transform on a lattice ([`crate::lattice`]). A row of `C` costs `O(n
//! m)`, a product `O(n m + n log n)`; memory `8 n m` bytes, never `8 n^2`.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::GeostatError;
use crate::lattice::{Lattice, Spectrum};
use crate::variogram::Variogram;

/// Rows computed once and kept, up to a memory cap (then computed each
/// time): the rows of `S` and of `C^2` an episode's readings need again.
pub(crate) struct RowCache {
    rows: Mutex<HashMap<usize, Arc<[f64]>>>,
    cap: usize,
}

impl RowCache {
    /// A cache of at most 256 MB of rows of `n` values.
    pub(crate) fn new(n: usize) -> RowCache {
        RowCache {
            rows: Mutex::new(HashMap::new()),
            cap: ((256usize << 20) / (8 * n.max(1))).max(16),
        }
    }

    fn get_or(&self, j: usize, make: impl FnOnce() -> Vec<f64>) -> Arc<[f64]> {
        if let Some(r) = self.rows.lock().ok().and_then(|m| m.get(&j).cloned()) {
            return r;
        }
        let row: Arc<[f64]> = make().into();
        if let Ok(mut m) = self.rows.lock()
            && m.len() < self.cap
        {
            m.insert(j, row.clone());
        }
        row
    }
}

/// The training fields' part, shared by every setting learned from them.
pub(crate) struct Factors {
    /// `V`, `n x m`: the centred fields over `sqrt(m - 1)`, one per column.
    v: Mat<f64>,
    /// `diag S`, the squared rows of `V`.
    s_diag: Vec<f64>,
    /// `V^T V`, made when first needed.
    gram: OnceLock<Mat<f64>>,
    s_rows: RowCache,
}

impl Factors {
    /// The factor of `fields` (checked: at least two, one finite value per
    /// location each) about their `mean`.
    pub(crate) fn of(fields: &[&[f64]], mean: &[f64]) -> Factors {
        let n = mean.len();
        let scale = 1.0 / ((fields.len() - 1) as f64).sqrt();
        let v = Mat::<f64>::from_fn(n, fields.len(), |i, k| (fields[k][i] - mean[i]) * scale);
        let mut s_diag = vec![0.0; n];
        for k in 0..v.ncols() {
            for (s, x) in s_diag.iter_mut().zip(v.col_as_slice(k)) {
                *s += x * x;
            }
        }
        Factors {
            v,
            s_diag,
            gram: OnceLock::new(),
            s_rows: RowCache::new(n),
        }
    }

    /// `diag S`.
    pub(crate) fn s_diag(&self) -> &[f64] {
        &self.s_diag
    }

    /// Row `j` of `S = V V^T`.
    fn s_row(&self, j: usize) -> Arc<[f64]> {
        self.s_rows.get_or(j, || {
            let vj = Mat::<f64>::from_fn(self.v.ncols(), 1, |k, _| self.v[(j, k)]);
            let mut out = Mat::<f64>::zeros(self.v.nrows(), 1);
            matmul(&mut out, Accum::Replace, &self.v, &vj, 1.0, Par::Seq);
            out.col_as_slice(0).to_vec()
        })
    }

    fn gram(&self) -> &Mat<f64> {
        self.gram.get_or_init(|| {
            let m = self.v.ncols();
            let mut g = Mat::<f64>::zeros(m, m);
            matmul(
                &mut g,
                Accum::Replace,
                self.v.transpose(),
                &self.v,
                1.0,
                Par::Seq,
            );
            g
        })
    }
}

/// The stationary part `K_ij = psill - gamma(|p_i - p_j|)` of a spherical
/// variogram, by the fast transform on a lattice or, off one, entry by
/// entry (`O(n^2)` a product).
struct Kernel {
    variogram: Variogram,
    psill: f64,
    fast: Option<(Lattice, Spectrum)>,
}

impl Kernel {
    fn at(&self, h: f64) -> f64 {
        self.psill - self.variogram.gamma(h)
    }

    /// `out = K x` and, given `y`, `out_y = K y`.
    fn apply(
        &self,
        locations: &[(f64, f64)],
        x: &[f64],
        y: Option<&[f64]>,
        out: &mut [f64],
        out_y: Option<&mut [f64]>,
    ) {
        if let Some((lattice, spectrum)) = &self.fast {
            lattice.apply(spectrum, x, y, out, out_y);
            return;
        }
        let mut out_y = out_y;
        for (i, &(xi, yi)) in locations.iter().enumerate() {
            let (mut a, mut b) = (0.0, 0.0);
            for (j, &(xj, yj)) in locations.iter().enumerate() {
                let k = self.at((xi - xj).hypot(yi - yj));
                a += k * x[j];
                if let Some(y) = y {
                    b += k * y[j];
                }
            }
            out[i] = a;
            if let Some(o) = out_y.as_deref_mut() {
                o[i] = b;
            }
        }
    }
}

/// A learned covariance held as `keep V V^T + D + K` (see the [module
/// docs](self)).
pub(crate) struct LowRank {
    factors: Arc<Factors>,
    keep: f64,
    d: Vec<f64>,
    diag: Vec<f64>,
    kernel: Option<Kernel>,
    /// `|C e_j|^2` per location, made when first needed.
    norms: OnceLock<Vec<f64>>,
    /// Rows of `C^2`.
    q_rows: RowCache,
}

impl LowRank {
    /// `C` with shrinkage `lambda`, the spherical part `(psill, range)` (none
    /// when `psill` is 0) and the `nugget`.
    pub(crate) fn new(
        factors: Arc<Factors>,
        locations: &[(f64, f64)],
        lambda: f64,
        psill: f64,
        range: f64,
        nugget: f64,
    ) -> LowRank {
        let n = locations.len();
        let kernel = (psill > 0.0).then(|| {
            let variogram = Variogram::Spherical {
                psill,
                range,
                nugget: 0.0,
            };
            let fast = Lattice::of(locations, range).map(|l| {
                let s = l.spectrum(|h| psill - variogram.gamma(h));
                (l, s)
            });
            Kernel {
                variogram,
                psill,
                fast,
            }
        });
        let s = factors.s_diag();
        let k0 = kernel.as_ref().map_or(0.0, |k| k.at(0.0));
        let d = s.iter().map(|&sii| lambda * sii + nugget).collect();
        let diag = s.iter().map(|&sii| sii + k0 + nugget).collect();
        LowRank {
            factors,
            keep: 1.0 - lambda,
            d,
            diag,
            kernel,
            norms: OnceLock::new(),
            q_rows: RowCache::new(n),
        }
    }

    /// The shared factor (the same one: the same training fields).
    pub(crate) fn same_factors(&self, other: &LowRank) -> bool {
        Arc::ptr_eq(&self.factors, &other.factors)
            || (self.factors.v == other.factors.v && self.keep == other.keep && self.d == other.d)
    }

    /// `C_jj`.
    pub(crate) fn diag(&self) -> &[f64] {
        &self.diag
    }

    /// `C_ij`.
    pub(crate) fn entry(&self, locations: &[(f64, f64)], i: usize, j: usize) -> f64 {
        if i == j {
            return self.diag[i];
        }
        let v = &self.factors.v;
        let s: f64 = (0..v.ncols()).map(|k| v[(i, k)] * v[(j, k)]).sum();
        let ((xi, yi), (xj, yj)) = (locations[i], locations[j]);
        let k = self
            .kernel
            .as_ref()
            .map_or(0.0, |k| k.at((xi - xj).hypot(yi - yj)));
        self.keep * s + k
    }

    /// Row `j` of `C`.
    pub(crate) fn row(&self, locations: &[(f64, f64)], j: usize) -> Vec<f64> {
        let s = self.factors.s_row(j);
        let (xj, yj) = locations[j];
        let mut row: Vec<f64> = match &self.kernel {
            Some(k) => s
                .iter()
                .zip(locations)
                .map(|(&sij, &(xi, yi))| self.keep * sij + k.at((xi - xj).hypot(yi - yj)))
                .collect(),
            None => s.iter().map(|&sij| self.keep * sij).collect(),
        };
        row[j] = self.diag[j];
        row
    }

    /// `C x`.
    fn apply(&self, locations: &[(f64, f64)], x: &[f64]) -> Vec<f64> {
        let v = &self.factors.v;
        let xm = MatRef::from_column_major_slice(x, x.len(), 1);
        let mut t = Mat::<f64>::zeros(v.ncols(), 1);
        matmul(&mut t, Accum::Replace, v.transpose(), xm, 1.0, Par::Seq);
        let mut out = Mat::<f64>::zeros(v.nrows(), 1);
        matmul(&mut out, Accum::Replace, v, &t, self.keep, Par::Seq);
        let mut out = out.col_as_slice(0).to_vec();
        for ((o, &d), &xi) in out.iter_mut().zip(&self.d).zip(x) {
            *o += d * xi;
        }
        if let Some(k) = &self.kernel {
            let mut kx = vec![0.0; x.len()];
            k.apply(locations, x, None, &mut kx, None);
            out.iter_mut().zip(&kx).for_each(|(o, a)| *o += a);
        }
        out
    }

    /// Row `j` of `C^2` (`C` times row `j` of `C`).
    pub(crate) fn q_row(&self, locations: &[(f64, f64)], j: usize) -> Arc<[f64]> {
        self.q_rows
            .get_or(j, || self.apply(locations, &self.row(locations, j)))
    }

    /// `|C e_j|^2` for every location: `keep^2 v_j^T (V^T V) v_j + 2 keep
    /// v_j . (B V)_j + |B e_j|^2` with `B = D + K` and `v_j` row `j` of `V`.
    // Long: the three terms, each with its own products, in one pass.
    pub(crate) fn norms(&self, locations: &[(f64, f64)]) -> &[f64] {
        self.norms.get_or_init(|| {
            let v = &self.factors.v;
            let (n, m) = (v.nrows(), v.ncols());
            let mut vg = Mat::<f64>::zeros(n, m);
            matmul(
                &mut vg,
                Accum::Replace,
                v,
                self.factors.gram(),
                1.0,
                Par::Seq,
            );
            // B V, two columns a transform.
            let mut bv = Mat::<f64>::zeros(n, m);
            if let Some(k) = &self.kernel {
                let mut c = 0;
                while c < m {
                    let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
                    let y = (c + 1 < m).then(|| v.col_as_slice(c + 1));
                    k.apply(
                        locations,
                        v.col_as_slice(c),
                        y,
                        &mut a,
                        y.is_some().then_some(&mut b[..]),
                    );
                    bv.col_as_slice_mut(c).copy_from_slice(&a);
                    if c + 1 < m {
                        bv.col_as_slice_mut(c + 1).copy_from_slice(&b);
                    }
                    c += 2;
                }
            }
            for c in 0..m {
                let col = bv.col_as_slice_mut(c);
                for ((o, &d), &x) in col.iter_mut().zip(&self.d).zip(v.col_as_slice(c)) {
                    *o += d * x;
                }
            }
            // sum_i K_ij^2: K squared entrywise, times ones.
            let k2: Vec<f64> = match &self.kernel {
                Some(k) => match &k.fast {
                    Some((lattice, _)) => {
                        let s2 = lattice.spectrum(|h| k.at(h).powi(2));
                        let mut out = vec![0.0; n];
                        lattice.apply(&s2, &vec![1.0; n], None, &mut out, None);
                        out
                    }
                    None => locations
                        .iter()
                        .map(|&(xi, yi)| {
                            locations
                                .iter()
                                .map(|&(xj, yj)| k.at((xi - xj).hypot(yi - yj)).powi(2))
                                .sum()
                        })
                        .collect(),
                },
                None => vec![0.0; n],
            };
            let k0 = self.kernel.as_ref().map_or(0.0, |k| k.at(0.0));
            (0..n)
                .map(|j| {
                    let (mut a, mut b) = (0.0, 0.0);
                    for c in 0..m {
                        let x = v[(j, c)];
                        a += x * vg[(j, c)];
                        b += x * bv[(j, c)];
                    }
                    let dj = self.d[j];
                    self.keep * self.keep * a
                        + 2.0 * self.keep * b
                        + dj * dj
                        + 2.0 * dj * k0
                        + k2[j]
                })
                .collect()
        })
    }

    /// A draw of the zero-mean field of covariance `C`: `sqrt(keep) V e1 +
    /// sqrt(D) e2` plus a draw of `K` by circulant embedding (a lattice
    /// only).
    pub(crate) fn draw(&self, rng: &mut impl Rng) -> Result<Vec<f64>, GeostatError> {
        let v = &self.factors.v;
        let (n, m) = (v.nrows(), v.ncols());
        let e1 = Mat::<f64>::from_fn(m, 1, |_, _| StandardNormal.sample(&mut *rng));
        let mut x = Mat::<f64>::zeros(n, 1);
        matmul(&mut x, Accum::Replace, v, &e1, self.keep.sqrt(), Par::Seq);
        let mut x = x.col_as_slice(0).to_vec();
        for (xi, &d) in x.iter_mut().zip(&self.d) {
            let e: f64 = StandardNormal.sample(&mut *rng);
            *xi += d.sqrt() * e;
        }
        if let Some(k) = &self.kernel {
            let Some((lattice, spectrum)) = &k.fast else {
                return Err(GeostatError::Learned(
                    "draws of a low-rank model's stationary part need locations on a lattice"
                        .into(),
                ));
            };
            let [s, _] = lattice.draw(spectrum, rng)?;
            x.iter_mut().zip(&s).for_each(|(a, b)| *a += b);
        }
        Ok(x)
    }
}
