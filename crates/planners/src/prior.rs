//! A prior learned from a room's past fields: their mean map and leading
//! principal components, used as external drift terms of the episode's
//! kriging (universal kriging with external drift).
//!
//! A robot that maps the same room again has seen its fields before. With a
//! [`Prior`] in the [`EpisodeConfig`](crate::EpisodeConfig), every refit of
//! the episode krigs with the drift `a + b0 mean(x) + sum_p b_p pc_p(x)`
//! (coefficients unknown, estimated from the samples with the residual
//! field), instead of an unknown constant mean; the variogram is fitted to
//! the drift's least-squares residuals. With `n` samples at most `n - 2`
//! drift maps are used (the mean map first, then the components in order):
//! 1 or 2 samples krige as today, and a fit that fails (the maps dependent
//! at the samples) falls back to fewer maps, then to ordinary kriging; never
//! a singular system.

use std::sync::Arc;

use crate::error::PlanError;

/// The mean map and leading principal components of a set of fields, on
/// their grid (row-major, `y * nx + x`).
#[derive(Clone, Debug, PartialEq)]
pub struct Prior {
    /// The fields' mean, per cell.
    pub mean: Vec<f64>,
    /// Principal components of the centred fields, largest variance first,
    /// each of unit norm with its largest-magnitude entry positive.
    pub components: Vec<Vec<f64>>,
    /// Variance of the fields along each component (squared singular value
    /// over the number of fields).
    pub explained: Vec<f64>,
}

impl Prior {
    /// The prior of `fields` (each one map of `cells` values; at least one)
    /// with its first `components` principal components (at most the number
    /// of fields minus one; fewer when the fields span fewer).
    ///
    /// ```
    /// use ipp_planners::Prior;
    /// let a = vec![1.0, 2.0, 3.0, 4.0];
    /// let b = vec![2.0, 3.0, 4.0, 5.0];
    /// let c = vec![0.0, 2.0, 2.0, 4.0];
    /// let p = Prior::from_fields(&[&a, &b, &c], 1)?;
    /// assert_eq!(p.mean, vec![1.0, 7.0 / 3.0, 3.0, 13.0 / 3.0]);
    /// assert_eq!(p.components.len(), 1);
    /// # Ok::<(), ipp_planners::PlanError>(())
    /// ```
    pub fn from_fields(fields: &[&[f64]], components: usize) -> Result<Self, PlanError> {
        let Some(first) = fields.first() else {
            return Err(PlanError::Config("prior: no fields to learn from".into()));
        };
        let cells = first.len();
        if cells == 0 || fields.iter().any(|f| f.len() != cells) {
            return Err(PlanError::Config(
                "prior: the fields differ in size (or are empty)".into(),
            ));
        }
        if fields.iter().any(|f| f.iter().any(|v| !v.is_finite())) {
            return Err(PlanError::Config(
                "prior: a field value is not finite".into(),
            ));
        }
        let m = fields.len();
        if components > 0 && components >= m {
            return Err(PlanError::Config(format!(
                "prior: {components} components from {m} fields, expected at most {}",
                m - 1
            )));
        }
        let mut mean = vec![0.0; cells];
        for f in fields {
            for (a, v) in mean.iter_mut().zip(f.iter()) {
                *a += v;
            }
        }
        mean.iter_mut().for_each(|a| *a /= m as f64);
        let (mut comps, mut explained) = (Vec::new(), Vec::new());
        if components > 0 {
            let centred = faer::Mat::<f64>::from_fn(m, cells, |i, c| fields[i][c] - mean[c]);
            let svd = centred
                .thin_svd()
                .map_err(|e| PlanError::Config(format!("prior: the SVD failed: {e:?}")))?;
            let (s, v) = (svd.S(), svd.V());
            let s0 = s[0];
            for p in 0..components.min(v.ncols()) {
                // A component the fields do not span is not a direction.
                if s[p] <= s0 * 1e-10 || s[p] == 0.0 {
                    break;
                }
                let mut col: Vec<f64> = (0..cells).map(|c| v[(c, p)]).collect();
                let big = col
                    .iter()
                    .fold(0.0f64, |b, &x| if x.abs() > b.abs() { x } else { b });
                if big < 0.0 {
                    col.iter_mut().for_each(|x| *x = -*x);
                }
                comps.push(col);
                explained.push(s[p] * s[p] / m as f64);
            }
        }
        Ok(Prior {
            mean,
            components: comps,
            explained,
        })
    }

    /// The drift maps, the mean map first: at most `limit`.
    pub fn maps(&self, limit: usize) -> impl Iterator<Item = &[f64]> {
        std::iter::once(self.mean.as_slice())
            .chain(self.components.iter().map(Vec::as_slice))
            .take(limit)
    }

    /// Drift maps in all (the mean and the components).
    pub fn len(&self) -> usize {
        1 + self.components.len()
    }

    /// Never: a prior has its mean map.
    pub fn is_empty(&self) -> bool {
        false
    }
}

/// A shared prior, as an [`EpisodeConfig`](crate::EpisodeConfig) holds it.
pub type SharedPrior = Arc<Prior>;
