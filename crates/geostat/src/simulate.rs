//! Gaussian simulation on a grid: fields drawn with a variogram's
//! covariance, unconditionally or conditioned on samples.
//!
//! For a bounded variogram with sill `c0 = psill + nugget` the covariance
//! of two nodes `h` apart is `C(h) = c0 - gamma(h)` (`C(0) = c0`). The
//! grid covariance is factored once, `C = L L^T` (Cholesky, with a jitter
//! of `1e-10 c0` on the diagonal, more if needed), and an unconditional
//! draw is `L e` with `e` standard normal.
//!
//! A conditional draw is an unconditional draw `u` corrected by kriging its
//! residuals at the samples: `u + OK(z - u(s))`, with Ordinary Kriging
//! under the same variogram. Its values at the samples are the data
//! (kriging is exact there); over many draws its mean tends to the kriged
//! mean and its variance to the kriging variance (the residual `u -
//! OK(u(s))` has mean zero, since the weights sum to 1, and the kriging
//! variance as its variance). Samples must lie on grid nodes.
//!
//! ```
//! use ipp_geostat::{ConditionalSimulator, Grid, Variogram};
//! use rand::SeedableRng;
//! let v = Variogram::Spherical { psill: 1.0, range: 8.0, nugget: 0.0 };
//! let sim = ConditionalSimulator::new(v, &Grid::cells(16, 16))?;
//! let (xs, ys, zs) = ([2.0, 12.0, 7.0], [3.0, 9.0, 14.0], [20.5, 21.5, 19.0]);
//! let mut rng = rand::rngs::StdRng::seed_from_u64(7);
//! let draws = sim.conditional(&xs, &ys, &zs, 4, &mut rng)?;
//! assert_eq!(draws.len(), 4);
//! for d in &draws {
//!     assert!((d[3 * 16 + 2] - 20.5).abs() < 1e-9); // honours the samples
//! }
//! # Ok::<(), ipp_geostat::GeostatError>(())
//! ```

use faer::{Mat, Side};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::GeostatError;
use crate::grid::Grid;
use crate::kriging::{GridPrediction, OrdinaryKriging};
use crate::variogram::Variogram;

/// Draws Gaussian fields on a grid under one variogram (the factorization
/// of the grid covariance is computed once, in [`ConditionalSimulator::new`]).
#[derive(Clone, Debug)]
pub struct ConditionalSimulator {
    variogram: Variogram,
    grid: Grid,
    /// Lower Cholesky factor of the grid covariance (`None`: zero sill,
    /// every draw is the kriged mean).
    l: Option<Mat<f64>>,
}

impl ConditionalSimulator {
    /// The simulator of `variogram` on `grid`. Errors for unbounded models
    /// (linear, power: no covariance) or a covariance that stays indefinite
    /// with jitter. A zero sill (the model of a constant fit) gives draws
    /// equal to the samples' mean everywhere.
    pub fn new(variogram: Variogram, grid: &Grid) -> Result<Self, GeostatError> {
        variogram.validate()?;
        let sill = variogram.sill().ok_or_else(|| {
            GeostatError::Simulation(format!(
                "the {} variogram is unbounded: it has no covariance",
                variogram.kind()
            ))
        })?;
        let n = grid.len();
        if sill <= 0.0 {
            return Ok(ConditionalSimulator {
                variogram,
                grid: *grid,
                l: None,
            });
        }
        let nx = grid.nx();
        let node = |k: usize| (grid.x(k % nx), grid.y(k / nx));
        let mut last = String::new();
        for jitter in [1e-10, 1e-8, 1e-6] {
            let mut cov = Mat::<f64>::zeros(n, n);
            for j in 0..n {
                let (xj, yj) = node(j);
                cov[(j, j)] = sill * (1.0 + jitter);
                for i in j + 1..n {
                    let (xi, yi) = node(i);
                    let h = ((xi - xj).powi(2) + (yi - yj).powi(2)).sqrt();
                    cov[(i, j)] = sill - variogram.gamma(h);
                }
            }
            match cov.llt(Side::Lower) {
                Ok(llt) => {
                    return Ok(ConditionalSimulator {
                        variogram,
                        grid: *grid,
                        l: Some(llt.L().to_owned()),
                    });
                }
                Err(e) => last = e.to_string(),
            }
        }
        Err(GeostatError::Simulation(format!(
            "the grid covariance is not positive definite ({last})"
        )))
    }

    /// The variogram.
    pub fn variogram(&self) -> &Variogram {
        &self.variogram
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// `count` unconditional draws with mean zero, each row-major over the
    /// grid (`y * nx + x`), from `rng`.
    pub fn unconditional(&self, count: usize, rng: &mut impl Rng) -> Vec<Vec<f64>> {
        let n = self.grid.len();
        let Some(l) = &self.l else {
            return vec![vec![0.0; n]; count];
        };
        let mut e = Mat::<f64>::zeros(n, count);
        for k in 0..count {
            for i in 0..n {
                e[(i, k)] = StandardNormal.sample(rng);
            }
        }
        let z = l * &e;
        (0..count)
            .map(|k| (0..n).map(|i| z[(i, k)]).collect())
            .collect()
    }

    /// `count` draws conditioned on the samples `(xs, ys, zs)` (on grid
    /// nodes), from `rng`.
    pub fn conditional(
        &self,
        xs: &[f64],
        ys: &[f64],
        zs: &[f64],
        count: usize,
        rng: &mut impl Rng,
    ) -> Result<Vec<Vec<f64>>, GeostatError> {
        let nodes = xs
            .iter()
            .zip(ys)
            .map(|(&x, &y)| self.grid.node_of(x, y).map(|(i, j)| j * self.grid.nx() + i))
            .collect::<Option<Vec<usize>>>()
            .ok_or(GeostatError::Simulation(
                "conditioning samples must lie on grid nodes".into(),
            ))?;
        if zs.len() != nodes.len() {
            return Err(GeostatError::LengthMismatch {
                xs: xs.len(),
                ys: ys.len(),
                zs: zs.len(),
            });
        }
        if self.l.is_none() {
            // Zero sill: no variation is left around the (constant) mean.
            let mean = zs.iter().sum::<f64>() / zs.len().max(1) as f64;
            return Ok(vec![vec![mean; self.grid.len()]; count]);
        }
        let mut draws = self.unconditional(count, rng);
        let mut pred = GridPrediction::default();
        let mut resid = vec![0.0; zs.len()];
        for d in &mut draws {
            for ((r, &z), &k) in resid.iter_mut().zip(zs).zip(&nodes) {
                *r = z - d[k];
            }
            let ok = OrdinaryKriging::new(xs, ys, &resid, self.variogram)?;
            ok.predict_grid_into(&self.grid, &mut pred);
            for (v, m) in d.iter_mut().zip(&pred.mean) {
                *v += m;
            }
        }
        Ok(draws)
    }
}
