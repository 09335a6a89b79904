//! The Rust side of what `ipp.kriging` does beyond the Euclidean fast
//! path: universal kriging ([`UniversalKriging`] over
//! `ipp_geostat::UniversalKriging`), kriging on given variogram matrices
//! (`ipp_geostat::matrix`: great-circle distances, custom variogram
//! functions, pseudo-inverses, PyKrige's statistics) and the variogram fit
//! on given pair distances.

use ipp_geostat::matrix::{self, Inverse, MatrixKriging};
use ipp_geostat::{
    ExperimentalVariogram, FitOptions, UniversalKriging as RustUk, UniversalOptions, fit_variogram,
};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

use crate::{Arrays, model_kind, slice, value_error};

fn inverse(name: &str) -> PyResult<Inverse> {
    name.parse::<Inverse>()
        .map_err(|e| value_error(format!("pseudo_inv_type: {e}")))
}

/// Ordinary (`p = 0`) or universal kriging on given matrices (the model
/// of `ipp.kriging`'s general path), all row-major and flattened: `gamma`
/// the samples' semivariances (`n x n`), `drift` their drift values
/// (`n x p`); `inverse_type` is `"factor"`, `"pinv"` or `"pinvh"`. Built
/// (factored or pseudo-inverted) once; `predict` per batch of targets.
#[pyclass(frozen, module = "ipp._ipp", name = "MatrixKriging")]
pub struct PyMatrixKriging {
    inner: MatrixKriging,
}

#[pymethods]
impl PyMatrixKriging {
    /// Builds the system.
    #[new]
    fn new(
        py: Python<'_>,
        gamma: PyReadonlyArray1<'_, f64>,
        drift: PyReadonlyArray1<'_, f64>,
        p: usize,
        zs: PyReadonlyArray1<'_, f64>,
        inverse_type: &str,
    ) -> PyResult<Self> {
        let inv = inverse(inverse_type)?;
        let (g, d, z) = (
            slice(&gamma, "gamma")?,
            slice(&drift, "drift")?,
            slice(&zs, "z")?,
        );
        let inner = py.detach(|| MatrixKriging::new(g, d, p, z, inv).map_err(value_error))?;
        Ok(PyMatrixKriging { inner })
    }

    /// Mean and variance at `m` targets: `gamma_t` their semivariances to
    /// the samples (`m x n`), `drift_t` their drift values (`m x p`).
    fn predict<'py>(
        &self,
        py: Python<'py>,
        gamma_t: PyReadonlyArray1<'py, f64>,
        drift_t: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Arrays<'py>> {
        let (gt, dt) = (slice(&gamma_t, "gamma_t")?, slice(&drift_t, "drift_t")?);
        let (mean, var) = py.detach(|| self.inner.predict(gt, dt).map_err(value_error))?;
        Ok((PyArray1::from_vec(py, mean), PyArray1::from_vec(py, var)))
    }
}

/// Local ordinary kriging on given matrices: `neighbors` the `k` sample
/// indices of each target (`m x k`), `gamma_t` their semivariances.
#[pyfunction]
pub fn matrix_local<'py>(
    py: Python<'py>,
    gamma: PyReadonlyArray1<'py, f64>,
    zs: PyReadonlyArray1<'py, f64>,
    neighbors: PyReadonlyArray1<'py, i64>,
    k: usize,
    gamma_t: PyReadonlyArray1<'py, f64>,
    pseudo: bool,
) -> PyResult<Arrays<'py>> {
    let (g, z, gt) = (
        slice(&gamma, "gamma")?,
        slice(&zs, "z")?,
        slice(&gamma_t, "gamma_t")?,
    );
    let idx: Vec<usize> = neighbors
        .as_slice()
        .map_err(|_| value_error("neighbors: expected a contiguous int64 array"))?
        .iter()
        .map(|&i| usize::try_from(i).map_err(|_| value_error(format!("neighbors: {i} < 0"))))
        .collect::<PyResult<_>>()?;
    let (mean, var) =
        py.detach(|| matrix::predict_local(g, z, &idx, k, gt, pseudo).map_err(value_error))?;
    Ok((PyArray1::from_vec(py, mean), PyArray1::from_vec(py, var)))
}

/// PyKrige's sequential statistics on given matrices: `(delta, sigma)`.
#[pyfunction]
pub fn matrix_statistics<'py>(
    py: Python<'py>,
    gamma: PyReadonlyArray1<'py, f64>,
    dist: PyReadonlyArray1<'py, f64>,
    zs: PyReadonlyArray1<'py, f64>,
    pseudo: bool,
) -> PyResult<Arrays<'py>> {
    let (g, d, z) = (
        slice(&gamma, "gamma")?,
        slice(&dist, "dist")?,
        slice(&zs, "z")?,
    );
    let (delta, sigma) =
        py.detach(|| matrix::sequential_statistics(g, d, z, pseudo).map_err(value_error))?;
    Ok((PyArray1::from_vec(py, delta), PyArray1::from_vec(py, sigma)))
}

type Fit<'py> = (
    Vec<f64>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// PyKrige's experimental variogram of given pair distances `d` and
/// semivariances `g` in `nlags` bins, and `model` fitted to it (`fit`) or
/// not (`params` empty): `(params, lags, semivariance)`.
#[pyfunction]
pub fn fit_pairs<'py>(
    py: Python<'py>,
    d: PyReadonlyArray1<'py, f64>,
    g: PyReadonlyArray1<'py, f64>,
    model: &str,
    nlags: usize,
    fit: bool,
) -> PyResult<Fit<'py>> {
    let (d, g) = (slice(&d, "d")?, slice(&g, "g")?);
    let kind = if fit { Some(model_kind(model)?) } else { None };
    let (params, ev) = py.detach(|| -> PyResult<_> {
        let ev = ExperimentalVariogram::from_pairs(d, g, nlags).map_err(value_error)?;
        let params = match kind {
            Some(kind) => {
                let f = fit_variogram(&ev, &FitOptions::new(kind).n_lags(nlags))
                    .map_err(value_error)?;
                f.variogram
                    .named_params()
                    .into_iter()
                    .map(|(_, v)| v)
                    .collect()
            }
            None => Vec::new(),
        };
        Ok((params, ev))
    })?;
    Ok((
        params,
        PyArray1::from_vec(py, ev.lags),
        PyArray1::from_vec(py, ev.semivariance),
    ))
}

/// Universal kriging on PyKrige's conventions (the model behind
/// `ipp.kriging.UniversalKriging`'s fast path): every drift term given as
/// values at the samples (the Python layer computes PyKrige's regional
/// linear, point-logarithmic, external, specified and functional terms)
/// and the variogram given (the Python layer fits it to the values, as
/// PyKrige, with [`fit_pairs`], whose experimental variogram it keeps).
#[pyclass(frozen, module = "ipp._ipp", name = "UniversalKriging")]
pub struct UniversalKriging {
    inner: RustUk,
}

#[pymethods]
impl UniversalKriging {
    /// Factors the system of the samples, the variogram `model` with
    /// `params` (PyKrige's internal order) and `drift` (each term's values
    /// at the samples).
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        x: PyReadonlyArray1<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
        z: PyReadonlyArray1<'_, f64>,
        model: &str,
        params: Vec<f64>,
        drift: Vec<PyReadonlyArray1<'_, f64>>,
        exact_values: bool,
    ) -> PyResult<Self> {
        let variogram = model_kind(model)?
            .with_params(&params)
            .map_err(|e| value_error(format!("variogram_parameters: {e}")))?;
        let (xs, ys, zs) = (slice(&x, "x")?, slice(&y, "y")?, slice(&z, "z")?);
        let terms: Vec<&[f64]> = drift
            .iter()
            .map(|d| slice(d, "drift"))
            .collect::<PyResult<_>>()?;
        let options = UniversalOptions {
            regional_linear: false,
            exact_values,
            fit_to_values: true,
        };
        let inner = py.detach(move || {
            RustUk::new(xs, ys, zs, &terms, variogram, &options).map_err(value_error)
        })?;
        Ok(UniversalKriging { inner })
    }

    /// Whether the drift explains the values exactly (the Rust model then
    /// maps the drift with variance 0, where PyKrige still krigs).
    #[getter]
    fn is_exact_drift(&self) -> bool {
        self.inner.is_exact_drift()
    }

    /// Mean and variance at `(xp[i], yp[i])`, `drift` each term's values
    /// there.
    fn points<'py>(
        &self,
        py: Python<'py>,
        xp: PyReadonlyArray1<'py, f64>,
        yp: PyReadonlyArray1<'py, f64>,
        drift: Vec<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Arrays<'py>> {
        let (xp, yp) = (slice(&xp, "xpoints")?, slice(&yp, "ypoints")?);
        let terms: Vec<&[f64]> = drift
            .iter()
            .map(|d| slice(d, "drift"))
            .collect::<PyResult<_>>()?;
        let (mean, var) = py.detach(|| {
            self.inner
                .predict_points(xp, yp, &terms)
                .map_err(value_error)
        })?;
        Ok((PyArray1::from_vec(py, mean), PyArray1::from_vec(py, var)))
    }
}
