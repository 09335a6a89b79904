//! The options of an ordinary kriging model beyond its samples and
//! variogram (PyKrige's keyword arguments that ipp-geostat supports), and
//! the constants the global and the local model share. Its own module so
//! that `kriging` and `local` both depend on it, not on each other.

/// Distance at or below which a target counts as a sample location
/// (PyKrige's `eps`).
pub const EXACT_EPS: f64 = 1e-10;

/// Geometric anisotropy as PyKrige defines it: the coordinates are rotated
/// by `-angle` degrees (counter-clockwise angles) about the centre of the
/// samples' bounding box, then the rotated y axis is stretched by
/// `scaling`; distances are measured in that space. `scaling = 1` and
/// `angle = 0` are isotropy.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Anisotropy {
    /// PyKrige's `anisotropy_scaling` (> 0).
    pub scaling: f64,
    /// PyKrige's `anisotropy_angle`, in degrees.
    pub angle: f64,
}

/// What an [`OrdinaryKriging`](crate::OrdinaryKriging) model takes beyond its samples and
/// variogram: PyKrige's keyword arguments that ipp-geostat supports.
///
/// ```
/// use ipp_geostat::{Anisotropy, KrigingOptions, OrdinaryKriging, Variogram};
/// let v = Variogram::Exponential { psill: 1.0, range: 8.0, nugget: 0.2 };
/// let opts = KrigingOptions {
///     anisotropy: Some(Anisotropy { scaling: 2.0, angle: 30.0 }),
///     exact_values: false,
///     ..KrigingOptions::default()
/// };
/// let (xs, ys, zs) = ([0.0, 4.0, 9.0, 2.0], [1.0, 6.0, 2.0, 8.0], [1.0, 2.0, 1.5, 2.5]);
/// let ok = OrdinaryKriging::with_options(&xs, &ys, &zs, v, &opts)?;
/// // Not exact: at a sample the nugget smooths the value.
/// assert!((ok.predict(0.0, 1.0)?.mean - 1.0).abs() > 1e-6);
/// # Ok::<(), ipp_geostat::GeostatError>(())
/// ```
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct KrigingOptions {
    /// Geometric anisotropy (none by default).
    pub anisotropy: Option<Anisotropy>,
    /// PyKrige's `exact_values` (default `true`): a target on a sample
    /// takes the sample's value with variance 0. With `false`, the nugget
    /// acts there too, so the map is smooth where the data are noisy.
    pub exact_values: bool,
    /// An opt-in fallback for a singular or ill-conditioned system (a
    /// fitted gaussian model with a nugget of 1e-21, say): when the
    /// factorization fails and the variogram's nugget is below this floor,
    /// the nugget is raised to it (in the values' units squared) and the
    /// system factored again. [`OrdinaryKriging::nugget_raised`](crate::OrdinaryKriging::nugget_raised) reports
    /// it, and [`OrdinaryKriging::variogram`](crate::OrdinaryKriging::variogram) is then the raised model.
    /// `None` (the default): such a system is an error.
    pub nugget_floor: Option<f64>,
    /// Local (moving-window) kriging, PyKrige's `n_closest_points`: each
    /// target is kriged from its `k` nearest samples only (ties in distance
    /// go to the lower sample index), one small system per neighbourhood,
    /// no `n x n` system at all (see [`local`](crate::local)). The way past
    /// a few thousand samples. `k` from 1 to [`MAX_NEIGHBORS`]; `k >= n` is
    /// global kriging.
    /// A variogram is still fitted to all pairs, as PyKrige fits it. With
    /// it, [`nugget_floor`](Self::nugget_floor) is not used: a target whose
    /// neighbourhood system is singular gets NaN mean and variance. `None`
    /// (the default): global kriging.
    pub neighbors: Option<usize>,
}

/// The most neighbours [`KrigingOptions::neighbors`] takes (below the
/// number of samples; `k >= n` is global kriging).
pub const MAX_NEIGHBORS: usize = 1000;

impl KrigingOptions {
    /// Checks these options for a model of `n` samples: an anisotropy
    /// scaling in `1e-6..=1e6` (beyond it either way the transformed
    /// coordinates lose the other axis, or overflow) and a finite angle;
    /// `neighbors` at least 1 and, below `n`, at most [`MAX_NEIGHBORS`].
    /// Gives the local model's `k` (`None`: global kriging, `k >= n`
    /// included). The one check of kriging options: every model
    /// constructor calls it, and `ipp krige` and the Python bindings pass
    /// their users' values through the constructors.
    ///
    /// ```
    /// use ipp_geostat::KrigingOptions;
    /// let local = KrigingOptions { neighbors: Some(20), ..KrigingOptions::default() };
    /// assert_eq!(local.check(100).unwrap(), Some(20));
    /// assert_eq!(local.check(20).unwrap(), None, "k >= n is global");
    /// let wide = KrigingOptions { neighbors: Some(5000), ..KrigingOptions::default() };
    /// assert!(wide.check(10_000).is_err());
    /// ```
    pub fn check(&self, n: usize) -> Result<Option<usize>, crate::GeostatError> {
        use crate::GeostatError;
        if let Some(a) = self.anisotropy {
            if !(a.scaling.is_finite() && (1e-6..=1e6).contains(&a.scaling)) {
                return Err(GeostatError::InvalidParameter {
                    model: "anisotropy",
                    param: "scaling",
                    value: a.scaling,
                    expected: "a number in 1e-6..=1e6",
                });
            }
            if !a.angle.is_finite() {
                return Err(GeostatError::InvalidParameter {
                    model: "anisotropy",
                    param: "angle",
                    value: a.angle,
                    expected: "a finite number of degrees",
                });
            }
        }
        match self.neighbors {
            Some(0) => Err(GeostatError::InvalidOption {
                option: "neighbors",
                value: "0".into(),
                expected: "at least 1 (or none, for global kriging)",
            }),
            Some(k) if k < n && k > MAX_NEIGHBORS => Err(GeostatError::InvalidOption {
                option: "neighbors",
                value: k.to_string(),
                expected: "at most 1000 (each neighbourhood's system takes (k + 1)^2 values)",
            }),
            Some(k) if k < n => Ok(Some(k)),
            _ => Ok(None),
        }
    }
}

impl Default for KrigingOptions {
    fn default() -> Self {
        KrigingOptions {
            anisotropy: None,
            exact_values: true,
            nugget_floor: None,
            neighbors: None,
        }
    }
}
