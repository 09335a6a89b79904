//! Seeded Gaussian random fields on the cell grid.
//!
//! A field is `mean + L e`, where `L L^T` is the covariance of the cells
//! under a bounded variogram model (`C(h) = psill + nugget - gamma(h)` for
//! `h > 0`, `C(0) = psill + nugget`), factored once by Cholesky (faer), and
//! `e` is standard normal noise from a `StdRng` seeded by the caller. A
//! jitter of `1e-10 * sill` on the diagonal keeps nugget-free gaussian
//! models factorable. Cells are 1 apart, as in the planners' grid.
//!
//! Grids above [`MAX_CHOLESKY_CELLS`] (whose factor would not fit) are
//! drawn by circulant embedding instead
//! ([`ipp_geostat::lattice::stationary_draws`]: two transforms a field),
//! the same distribution by other arithmetic.

use faer::{Mat, Side};
use ipp_geostat::Variogram;
use rand::{SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, StandardNormal};

use crate::error::FieldsError;

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthSpec {
    /// Number of fields.
    pub n: usize,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Mean of every cell.
    pub mean: f64,
    /// A bounded model (spherical, exponential or gaussian).
    pub variogram: Variogram,
    /// Seed of the noise.
    pub seed: u64,
}

/// Largest grid drawn by the Cholesky factor of the cells' covariance
/// (cells x cells).
pub const MAX_CHOLESKY_CELLS: usize = 4096;

/// Largest grid accepted (above [`MAX_CHOLESKY_CELLS`], by circulant
/// embedding).
pub const MAX_CELLS: usize = 1 << 20;

/// Generates `spec.n` fields, row-major `[k][y][x]`.
///
/// ```
/// use ipp_fields::synth::{SynthSpec, generate};
/// use ipp_geostat::Variogram;
/// let spec = SynthSpec { n: 2, nx: 8, ny: 8, mean: 20.0, seed: 1,
///     variogram: Variogram::Spherical { psill: 1.0, range: 5.0, nugget: 0.0 } };
/// let a = generate(&spec).unwrap();
/// assert_eq!(a.len(), 128);
/// assert_eq!(a, generate(&spec).unwrap());
/// ```
pub fn generate(spec: &SynthSpec) -> Result<Vec<f64>, FieldsError> {
    spec.variogram
        .validate()
        .map_err(|e| FieldsError::Setting(format!("variogram: {e}")))?;
    let Some(sill) = spec.variogram.sill() else {
        return Err(FieldsError::Setting(format!(
            "variogram: the {} model has no sill, so no covariance; use spherical, exponential or gaussian",
            spec.variogram.kind()
        )));
    };
    let cells = spec.nx * spec.ny;
    if cells == 0 || cells > MAX_CELLS {
        return Err(FieldsError::Setting(format!(
            "grid {} x {}: expected 1 to {MAX_CELLS} cells",
            spec.nx, spec.ny
        )));
    }
    if sill <= 0.0 {
        return Err(FieldsError::Setting(
            "variogram: sill must be positive".into(),
        ));
    }
    if !spec.mean.is_finite() {
        return Err(FieldsError::Setting("mean must be finite".into()));
    }
    if cells > MAX_CHOLESKY_CELLS {
        let mut rng = StdRng::seed_from_u64(spec.seed);
        let draws = ipp_geostat::lattice::stationary_draws(
            spec.nx,
            spec.ny,
            &spec.variogram,
            spec.n,
            &mut rng,
        )
        .map_err(|e| FieldsError::Setting(format!("variogram: {e}")))?;
        return Ok(draws
            .into_iter()
            .flat_map(|f| f.into_iter().map(|v| spec.mean + v))
            .collect());
    }
    let pos = |c: usize| ((c % spec.nx) as f64, (c / spec.nx) as f64);
    let mut cov = Mat::<f64>::zeros(cells, cells);
    for j in 0..cells {
        for i in j..cells {
            let (xi, yi) = pos(i);
            let (xj, yj) = pos(j);
            let h = ((xi - xj).powi(2) + (yi - yj).powi(2)).sqrt();
            cov[(i, j)] = if i == j {
                sill * (1.0 + 1e-10)
            } else {
                sill - spec.variogram.gamma(h)
            };
        }
    }
    let llt = cov
        .llt(Side::Lower)
        .map_err(|e| FieldsError::Setting(format!("covariance not positive definite: {e}")))?;
    let l = llt.L();
    let mut rng = StdRng::seed_from_u64(spec.seed);
    let mut out = Vec::with_capacity(spec.n * cells);
    let mut e = vec![0.0; cells];
    for _ in 0..spec.n {
        for v in e.iter_mut() {
            *v = StandardNormal.sample(&mut rng);
        }
        for i in 0..cells {
            let mut s = 0.0;
            for (j, ej) in e.iter().enumerate().take(i + 1) {
                s += l[(i, j)] * ej;
            }
            out.push(spec.mean + s);
        }
    }
    Ok(out)
}
