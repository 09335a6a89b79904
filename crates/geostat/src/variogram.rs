//! Variogram models with PyKrige's parameter conventions.
//!
//! A semivariogram `gamma(h)` gives half the expected squared difference of
//! the field at two points `h` apart. Every model here follows PyKrige 1.7.3
//! (`pykrige.variogram_models`), parameters in PyKrige's order:
//!
//! | model | parameters | `gamma(h)` |
//! | --- | --- | --- |
//! | spherical | `[psill, range, nugget]` | `psill (1.5 h/r - 0.5 (h/r)^3) + nugget` for `h <= r`, `psill + nugget` beyond |
//! | exponential | `[psill, range, nugget]` | `psill (1 - exp(-h / (r/3))) + nugget` |
//! | gaussian | `[psill, range, nugget]` | `psill (1 - exp(-h^2 / (4r/7)^2)) + nugget` |
//! | linear | `[slope, nugget]` | `slope h + nugget` |
//! | power | `[scale, exponent, nugget]` | `scale h^exponent + nugget` |
//!
//! `range` is PyKrige's *effective* range: the spherical model reaches its
//! sill at `h = range`, the exponential and gaussian models reach about 95% of
//! it there. A range of 0 is allowed and means a pure nugget effect
//! (`gamma(h) = psill + nugget` for every `h > 0`); the least-squares fit can
//! end there, since PyKrige's lower bound on the range is 0.
//!
//! As in PyKrige, the nugget is part of `gamma(h)` for every `h > 0`, and the
//! kriging system never evaluates the model at `h = 0` (its diagonal is 0), so
//! the prediction honours the data exactly.

use crate::error::GeostatError;

/// The five variogram families, without their parameters.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum ModelKind {
    /// The spherical model.
    Spherical,
    /// The exponential model.
    Exponential,
    /// The gaussian model.
    Gaussian,
    /// The linear model (unbounded).
    Linear,
    /// The power model (unbounded).
    Power,
}

impl ModelKind {
    /// Every kind, in PyKrige's documentation order.
    pub const ALL: [ModelKind; 5] = [
        ModelKind::Spherical,
        ModelKind::Exponential,
        ModelKind::Gaussian,
        ModelKind::Linear,
        ModelKind::Power,
    ];

    /// PyKrige's name for the model (`"spherical"`, `"linear"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Spherical => "spherical",
            ModelKind::Exponential => "exponential",
            ModelKind::Gaussian => "gaussian",
            ModelKind::Linear => "linear",
            ModelKind::Power => "power",
        }
    }

    /// The model's parameters, in PyKrige's order.
    pub fn params(self) -> &'static [Param] {
        match self {
            ModelKind::Spherical | ModelKind::Exponential | ModelKind::Gaussian => {
                &[Param::Psill, Param::Range, Param::Nugget]
            }
            ModelKind::Linear => &[Param::Slope, Param::Nugget],
            ModelKind::Power => &[Param::Scale, Param::Exponent, Param::Nugget],
        }
    }

    /// Builds a model of this kind from parameters in PyKrige's order
    /// (see [`ModelKind::params`]), validated as by [`Variogram::validate`].
    ///
    /// ```
    /// use ipp_geostat::{ModelKind, Variogram};
    /// let v = ModelKind::Spherical.with_params(&[1.5, 12.0, 0.05]).unwrap();
    /// assert_eq!(v, Variogram::Spherical { psill: 1.5, range: 12.0, nugget: 0.05 });
    /// ```
    pub fn with_params(self, p: &[f64]) -> Result<Variogram, GeostatError> {
        let want = self.params().len();
        if p.len() != want {
            return Err(GeostatError::ParamCount {
                model: self.name(),
                expected: want,
                got: p.len(),
            });
        }
        let v = match self {
            ModelKind::Spherical => Variogram::Spherical {
                psill: p[0],
                range: p[1],
                nugget: p[2],
            },
            ModelKind::Exponential => Variogram::Exponential {
                psill: p[0],
                range: p[1],
                nugget: p[2],
            },
            ModelKind::Gaussian => Variogram::Gaussian {
                psill: p[0],
                range: p[1],
                nugget: p[2],
            },
            ModelKind::Linear => Variogram::Linear {
                slope: p[0],
                nugget: p[1],
            },
            ModelKind::Power => Variogram::Power {
                scale: p[0],
                exponent: p[1],
                nugget: p[2],
            },
        };
        v.validate()?;
        Ok(v)
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ModelKind {
    type Err = GeostatError;

    /// Parses PyKrige's model names (case-insensitive).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.to_ascii_lowercase();
        ModelKind::ALL
            .into_iter()
            .find(|k| k.name() == lower)
            .ok_or_else(|| GeostatError::UnknownModel(s.to_string()))
    }
}

/// A variogram parameter, named as PyKrige names it.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Param {
    /// Partial sill (spherical, exponential, gaussian): sill minus nugget.
    Psill,
    /// Effective range (spherical, exponential, gaussian).
    Range,
    /// Nugget (every model).
    Nugget,
    /// Slope (linear).
    Slope,
    /// Scale (power).
    Scale,
    /// Exponent (power), in (0, 2).
    Exponent,
}

impl Param {
    /// PyKrige's name for the parameter (`"psill"`, `"range"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Param::Psill => "psill",
            Param::Range => "range",
            Param::Nugget => "nugget",
            Param::Slope => "slope",
            Param::Scale => "scale",
            Param::Exponent => "exponent",
        }
    }
}

impl std::fmt::Display for Param {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A variogram model with its parameters (PyKrige's conventions; see the
/// [module docs](self)).
///
/// With the `serde` feature it reads and writes PyKrige's names, tagged by
/// the model: `{"model": "spherical", "psill": 1.5, "range": 12, "nugget": 0}`.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "model", rename_all = "lowercase", deny_unknown_fields)
)]
pub enum Variogram {
    /// `psill (1.5 h/r - 0.5 (h/r)^3) + nugget` for `h <= range`, else `psill + nugget`.
    Spherical {
        /// Partial sill, `>= 0`.
        psill: f64,
        /// Range where the sill is reached, `>= 0`.
        range: f64,
        /// Nugget, `>= 0`.
        nugget: f64,
    },
    /// `psill (1 - exp(-3 h / range)) + nugget`.
    Exponential {
        /// Partial sill, `>= 0`.
        psill: f64,
        /// Effective range (95% of the sill), `>= 0`.
        range: f64,
        /// Nugget, `>= 0`.
        nugget: f64,
    },
    /// `psill (1 - exp(-h^2 / (4 range / 7)^2)) + nugget`.
    Gaussian {
        /// Partial sill, `>= 0`.
        psill: f64,
        /// Effective range, `>= 0`.
        range: f64,
        /// Nugget, `>= 0`.
        nugget: f64,
    },
    /// `slope h + nugget`.
    Linear {
        /// Slope, `>= 0`.
        slope: f64,
        /// Nugget, `>= 0`.
        nugget: f64,
    },
    /// `scale h^exponent + nugget`.
    Power {
        /// Scale, `>= 0`.
        scale: f64,
        /// Exponent, strictly between 0 and 2.
        exponent: f64,
        /// Nugget, `>= 0`.
        nugget: f64,
    },
}

impl std::fmt::Display for Variogram {
    /// The model and its parameters in PyKrige's order, e.g.
    /// `spherical (psill 1.5, range 4, nugget 0)`.
    ///
    /// ```
    /// let v = ipp_geostat::Variogram::Linear { slope: 2.0, nugget: 1e-21 };
    /// assert_eq!(v.to_string(), "linear (slope 2, nugget 1e-21)");
    /// ```
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (", self.kind())?;
        for (i, (p, v)) in self.named_params().into_iter().enumerate() {
            let sep = if i == 0 { "" } else { ", " };
            write!(f, "{sep}{p} {}", crate::error::short(v))?;
        }
        f.write_str(")")
    }
}

impl Variogram {
    /// The model's family.
    pub fn kind(&self) -> ModelKind {
        match self {
            Variogram::Spherical { .. } => ModelKind::Spherical,
            Variogram::Exponential { .. } => ModelKind::Exponential,
            Variogram::Gaussian { .. } => ModelKind::Gaussian,
            Variogram::Linear { .. } => ModelKind::Linear,
            Variogram::Power { .. } => ModelKind::Power,
        }
    }

    /// The parameters in PyKrige's order (see [`ModelKind::params`]); unused
    /// trailing entries are 0 and `len` says how many count.
    pub fn params(&self) -> ([f64; 3], usize) {
        match *self {
            Variogram::Spherical {
                psill,
                range,
                nugget,
            }
            | Variogram::Exponential {
                psill,
                range,
                nugget,
            }
            | Variogram::Gaussian {
                psill,
                range,
                nugget,
            } => ([psill, range, nugget], 3),
            Variogram::Linear { slope, nugget } => ([slope, nugget, 0.0], 2),
            Variogram::Power {
                scale,
                exponent,
                nugget,
            } => ([scale, exponent, nugget], 3),
        }
    }

    /// The parameters as `(name, value)` pairs in PyKrige's order.
    pub fn named_params(&self) -> Vec<(Param, f64)> {
        let (p, len) = self.params();
        self.kind()
            .params()
            .iter()
            .copied()
            .zip(p[..len].iter().copied())
            .collect()
    }

    /// The nugget.
    pub fn nugget(&self) -> f64 {
        match *self {
            Variogram::Spherical { nugget, .. }
            | Variogram::Exponential { nugget, .. }
            | Variogram::Gaussian { nugget, .. }
            | Variogram::Linear { nugget, .. }
            | Variogram::Power { nugget, .. } => nugget,
        }
    }

    /// The sill (`psill + nugget`) of a bounded model; `None` for linear and
    /// power.
    pub fn sill(&self) -> Option<f64> {
        match *self {
            Variogram::Spherical { psill, nugget, .. }
            | Variogram::Exponential { psill, nugget, .. }
            | Variogram::Gaussian { psill, nugget, .. } => Some(psill + nugget),
            Variogram::Linear { .. } | Variogram::Power { .. } => None,
        }
    }

    /// Checks every parameter is finite and in its documented range.
    pub fn validate(&self) -> Result<(), GeostatError> {
        let kind = self.kind();
        let (p, len) = self.params();
        for (&param, &value) in kind.params().iter().zip(&p[..len]) {
            let (ok, expected) = match param {
                Param::Exponent => (value > 0.0 && value < 2.0, "a number in (0, 2)"),
                _ => (value >= 0.0, "a finite number >= 0"),
            };
            if !value.is_finite() || !ok {
                return Err(GeostatError::InvalidParameter {
                    model: kind.name(),
                    param: param.name(),
                    value,
                    expected,
                });
            }
        }
        Ok(())
    }

    /// `gamma(h)` for a lag `h >= 0`, computed with PyKrige's formulas (the
    /// fit evaluates them with PyKrige's exact operations, `pow` included;
    /// here cubes are products, which may differ in the last bit).
    ///
    /// ```
    /// use ipp_geostat::Variogram;
    /// let v = Variogram::Spherical { psill: 2.0, range: 10.0, nugget: 0.1 };
    /// assert!((v.gamma(5.0) - (2.0 * (0.75 - 0.0625) + 0.1)).abs() < 1e-12);
    /// assert_eq!(v.gamma(20.0), 2.1);
    /// ```
    #[inline]
    pub fn gamma(&self, h: f64) -> f64 {
        match *self {
            Variogram::Spherical {
                psill,
                range,
                nugget,
            } => {
                if h <= range && range > 0.0 {
                    psill
                        * ((3.0 * h) / (2.0 * range) - (h * h * h) / (2.0 * range * range * range))
                        + nugget
                } else {
                    psill + nugget
                }
            }
            Variogram::Exponential {
                psill,
                range,
                nugget,
            } => {
                if range > 0.0 {
                    psill * (1.0 - (-h / (range / 3.0)).exp()) + nugget
                } else {
                    psill + nugget
                }
            }
            Variogram::Gaussian {
                psill,
                range,
                nugget,
            } => {
                if range > 0.0 {
                    let a = range * 4.0 / 7.0;
                    psill * (1.0 - (-(h * h) / (a * a)).exp()) + nugget
                } else {
                    psill + nugget
                }
            }
            Variogram::Linear { slope, nugget } => slope * h + nugget,
            Variogram::Power {
                scale,
                exponent,
                nugget,
            } => scale * h.powf(exponent) + nugget,
        }
    }
}

impl Variogram {
    /// `out[k] = gamma(h[k])` for every lag (as [`Variogram::gamma`]), with
    /// the model chosen once outside the loop.
    ///
    /// ```
    /// use ipp_geostat::Variogram;
    /// let v = Variogram::Linear { slope: 2.0, nugget: 1.0 };
    /// let mut out = [0.0; 2];
    /// v.gamma_into(&[0.5, 2.0], &mut out);
    /// assert_eq!(out, [2.0, 5.0]);
    /// ```
    pub fn gamma_into(&self, h: &[f64], out: &mut [f64]) {
        self.signed_gamma_into::<false>(h, out, None);
    }

    /// `out[k] = -gamma(h[k])`, the values [`Variogram::gamma_into`] writes
    /// with their signs flipped (the kriging system's and the grid table's
    /// entries), in one pass; with `zero_within`, `0.0` wherever `h[k]` is
    /// at most that (exact values at the samples).
    pub(crate) fn neg_gamma_into(&self, h: &[f64], out: &mut [f64], zero_within: Option<f64>) {
        self.signed_gamma_into::<true>(h, out, zero_within);
    }

    fn signed_gamma_into<const NEG: bool>(
        &self,
        h: &[f64],
        out: &mut [f64],
        zero_within: Option<f64>,
    ) {
        let len = out.len().min(h.len());
        let (h, out) = (&h[..len], &mut out[..len]);
        match *self {
            Variogram::Spherical {
                psill,
                range,
                nugget,
            } if range > 0.0 => {
                let (a, b) = (3.0 / (2.0 * range), 1.0 / (2.0 * range * range * range));
                let model = Spherical {
                    psill,
                    range,
                    nugget,
                    a,
                    b,
                };
                pulp::Arch::new().dispatch(SphericalInto::<NEG> {
                    model,
                    h,
                    out,
                    zero_within,
                });
            }
            _ => {
                for (o, &h) in out.iter_mut().zip(h) {
                    let g = self.gamma(h);
                    let g = if NEG { -g } else { g };
                    *o = match zero_within {
                        Some(eps) if h <= eps => 0.0,
                        _ => g,
                    };
                }
            }
        }
    }
}

/// The spherical model's constants for [`SphericalInto`].
#[derive(Clone, Copy)]
struct Spherical {
    psill: f64,
    range: f64,
    nugget: f64,
    a: f64,
    b: f64,
}

impl Spherical {
    /// `psill (a h - b h^3) + nugget` within the range, `psill + nugget`
    /// beyond (or for NaN), in that order of operations.
    #[inline(always)]
    fn at(self, h: f64) -> f64 {
        if h <= self.range {
            self.psill * (self.a * h - self.b * (h * h * h)) + self.nugget
        } else {
            self.psill + self.nugget
        }
    }
}

/// The spherical model over a slice in whole vectors (pulp's runtime
/// dispatch: AVX-512 or AVX2 where the CPU has it; compiled for the
/// baseline, the loop ran two lanes at a time). Separate multiplies and
/// adds as in [`Spherical::at`], no FMA, so every lane has its bits.
struct SphericalInto<'a, const NEG: bool> {
    model: Spherical,
    h: &'a [f64],
    out: &'a mut [f64],
    zero_within: Option<f64>,
}

impl<const NEG: bool> pulp::WithSimd for SphericalInto<'_, NEG> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let Self {
            model,
            h,
            out,
            zero_within,
        } = self;
        let (oh, ot) = S::as_mut_simd_f64s(out);
        let (hh, ht) = S::as_simd_f64s(h);
        let v = |x: f64| simd.splat_f64s(x);
        let (psill, range, nugget, a, b) = (
            v(model.psill),
            v(model.range),
            v(model.nugget),
            v(model.a),
            v(model.b),
        );
        let beyond = v(model.psill + model.nugget);
        let (zeroing, eps) = (zero_within.is_some(), zero_within.unwrap_or(0.0));
        let (zero, epsv) = (v(0.0), v(eps));
        for (o, &h) in oh.iter_mut().zip(hh) {
            let h3 = simd.mul_f64s(simd.mul_f64s(h, h), h);
            let shape = simd.sub_f64s(simd.mul_f64s(a, h), simd.mul_f64s(b, h3));
            let within = simd.add_f64s(simd.mul_f64s(psill, shape), nugget);
            let g = simd.select_f64s(simd.less_than_or_equal_f64s(h, range), within, beyond);
            let g = if NEG { simd.neg_f64s(g) } else { g };
            *o = if zeroing {
                simd.select_f64s(simd.less_than_or_equal_f64s(h, epsv), zero, g)
            } else {
                g
            };
        }
        for (o, &h) in ot.iter_mut().zip(ht) {
            let g = model.at(h);
            let g = if NEG { -g } else { g };
            *o = if zeroing && h <= eps { 0.0 } else { g };
        }
    }
}

/// `gamma(h)` alone, with the arithmetic of [`gamma_and_grad`]'s value (the
/// fit's finite differences call this).
#[inline]
pub(crate) fn gamma_value(kind: ModelKind, p: &[f64; 3], h: f64) -> f64 {
    match kind {
        ModelKind::Spherical => {
            let (psill, range, nugget) = (p[0], p[1], p[2]);
            if h <= range && range > 0.0 {
                psill * ((3.0 * h) / (2.0 * range) - (h * h * h) / (2.0 * range * range * range))
                    + nugget
            } else {
                psill + nugget
            }
        }
        ModelKind::Exponential | ModelKind::Gaussian | ModelKind::Linear => {
            gamma_and_grad(kind, p, h).0
        }
        ModelKind::Power => p[0] * h.powf(p[1]) + p[2],
    }
}

/// `gamma(h)` and its gradient with respect to the parameters (PyKrige's
/// order), for the least-squares fit.
pub(crate) fn gamma_and_grad(kind: ModelKind, p: &[f64; 3], h: f64) -> (f64, [f64; 3]) {
    match kind {
        ModelKind::Spherical => {
            let (psill, range, nugget) = (p[0], p[1], p[2]);
            if h <= range && range > 0.0 {
                let t = h / range;
                let shape = (3.0 * h) / (2.0 * range) - (h * h * h) / (2.0 * range * range * range);
                let d_range = psill * (-1.5 * t + 1.5 * t * t * t) / range;
                (psill * shape + nugget, [shape, d_range, 1.0])
            } else {
                (psill + nugget, [1.0, 0.0, 1.0])
            }
        }
        ModelKind::Exponential => {
            let (psill, range, nugget) = (p[0], p[1], p[2]);
            if range > 0.0 {
                let e = (-h / (range / 3.0)).exp();
                let d_range = -psill * e * 3.0 * h / (range * range);
                (psill * (1.0 - e) + nugget, [1.0 - e, d_range, 1.0])
            } else {
                (psill + nugget, [1.0, 0.0, 1.0])
            }
        }
        ModelKind::Gaussian => {
            let (psill, range, nugget) = (p[0], p[1], p[2]);
            if range > 0.0 {
                let a = range * 4.0 / 7.0;
                let e = (-(h * h) / (a * a)).exp();
                // d/dr of h^2 / a^2 with a = 4r/7 is -2 h^2 / (a^2 r).
                let d_range = -psill * e * 2.0 * h * h / (a * a * range);
                (psill * (1.0 - e) + nugget, [1.0 - e, d_range, 1.0])
            } else {
                (psill + nugget, [1.0, 0.0, 1.0])
            }
        }
        ModelKind::Linear => (p[0] * h + p[1], [h, 1.0, 0.0]),
        ModelKind::Power => {
            let (scale, exponent, nugget) = (p[0], p[1], p[2]);
            let he = h.powf(exponent);
            let d_exp = if h > 0.0 { scale * he * h.ln() } else { 0.0 };
            (scale * he + nugget, [he, d_exp, 1.0])
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_match_finite_differences() {
        let cases: [(ModelKind, [f64; 3]); 5] = [
            (ModelKind::Spherical, [1.3, 9.0, 0.2]),
            (ModelKind::Exponential, [1.3, 9.0, 0.2]),
            (ModelKind::Gaussian, [1.3, 9.0, 0.2]),
            (ModelKind::Linear, [0.3, 0.2, 0.0]),
            (ModelKind::Power, [0.3, 1.4, 0.2]),
        ];
        for (kind, p) in cases {
            let n = kind.params().len();
            for h in [0.5, 3.0, 8.5, 12.0] {
                let (g, grad) = gamma_and_grad(kind, &p, h);
                let v = kind.with_params(&p[..n]).unwrap();
                assert!((g - v.gamma(h)).abs() < 1e-12, "{kind} value at {h}");
                for k in 0..n {
                    let mut hi = p;
                    let mut lo = p;
                    let step = 1e-6 * p[k].abs().max(1e-3);
                    hi[k] += step;
                    lo[k] -= step;
                    let fd = (gamma_and_grad(kind, &hi, h).0 - gamma_and_grad(kind, &lo, h).0)
                        / (2.0 * step);
                    assert!(
                        (fd - grad[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                        "{kind} d/dp{k} at h={h}: {fd} vs {}",
                        grad[k]
                    );
                }
            }
        }
    }

    #[test]
    fn names_round_trip_and_reject_unknown() {
        for k in ModelKind::ALL {
            assert_eq!(k.name().parse::<ModelKind>().unwrap(), k);
        }
        assert!("cubic".parse::<ModelKind>().is_err());
    }

    #[test]
    fn validation_rejects_out_of_range() {
        assert!(
            Variogram::Power {
                scale: 1.0,
                exponent: 2.0,
                nugget: 0.0
            }
            .validate()
            .is_err()
        );
        assert!(
            Variogram::Spherical {
                psill: -1.0,
                range: 1.0,
                nugget: 0.0
            }
            .validate()
            .is_err()
        );
        assert!(
            Variogram::Linear {
                slope: f64::NAN,
                nugget: 0.0
            }
            .validate()
            .is_err()
        );
    }

    /// The vectorised spherical model gives every lag the bits of the
    /// one-at-a-time formula (`Spherical::at`, the loop it replaced), for
    /// every length (whole vectors and tails), lags at and either side of
    /// the range, 0, NaN and infinity; `neg_gamma_into` flips the signs
    /// and zeroes the lags within `zero_within`, and other models take
    /// their own `gamma`.
    #[test]
    fn gamma_into_matches_the_scalar_formula() {
        let (psill, range, nugget) = (1.7, 9.3, 0.25);
        let model = Spherical {
            psill,
            range,
            nugget,
            a: 3.0 / (2.0 * range),
            b: 1.0 / (2.0 * range * range * range),
        };
        let v = Variogram::Spherical {
            psill,
            range,
            nugget,
        };
        let mut h: Vec<f64> = (0..40).map(|i| f64::from(i) * 0.37).collect();
        h.extend([0.0, 1e-11, range, range.next_up(), range.next_down()]);
        h.extend([f64::NAN, f64::INFINITY, 1e300]);
        let bits = |x: f64| x.to_bits();
        for len in 0..=h.len() {
            let h = &h[..len];
            let mut out = vec![7.0; len];
            v.gamma_into(h, &mut out);
            for (&o, &hk) in out.iter().zip(h) {
                assert_eq!(bits(o), bits(model.at(hk)), "gamma({hk}), {len} lags");
            }
            v.neg_gamma_into(h, &mut out, None);
            for (&o, &hk) in out.iter().zip(h) {
                assert_eq!(bits(o), bits(-model.at(hk)), "-gamma({hk}), {len} lags");
            }
            v.neg_gamma_into(h, &mut out, Some(1e-10));
            for (&o, &hk) in out.iter().zip(h) {
                let want = if hk <= 1e-10 { 0.0 } else { -model.at(hk) };
                assert_eq!(bits(o), bits(want), "exact -gamma({hk}), {len} lags");
            }
        }
        let e = Variogram::Exponential {
            psill,
            range,
            nugget,
        };
        let mut out = vec![0.0; h.len()];
        e.neg_gamma_into(&h, &mut out, Some(1e-10));
        for (&o, &hk) in out.iter().zip(&h) {
            let want = if hk <= 1e-10 { 0.0 } else { -e.gamma(hk) };
            // (A NaN's sign bit is the compiler's choice of operand order.)
            assert!(
                bits(o) == bits(want) || o.is_nan() && want.is_nan(),
                "exponential at {hk}"
            );
        }
    }
}
