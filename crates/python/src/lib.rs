//! `ipp-python`: the extension module `ipp._ipp` behind the Python package
//! `ipp` (PyO3, abi3 for CPython >= 3.9, built by maturin).
//!
//! This crate's one job is the boundary between Python and the Rust crates:
//! numpy arrays in and out, ipp's errors as `ValueError`, the GIL released
//! while Rust computes. What Python users call lives in `python/ipp/`: the
//! PyKrige-compatible `ipp.kriging.OrdinaryKriging` (argument checks and
//! PyKrige's conventions, over [`OrdinaryKriging`] here), the Gymnasium
//! environment `ipp.env.PlannerSelectionEnv` (over [`Env`] here) and
//! `ipp.datasets.load` (over [`load_dataset`]).
//!
//! Nothing here panics on user input: every failure reaches Python as an
//! exception whose message is ipp's.

mod general;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use ipp_env::{IppEnv, IppEnvConfig, RewardConfig};
use ipp_fields::Dataset;
use ipp_fields::dataset::Meta;
use ipp_geostat::{
    Anisotropy, FitOptions, Grid, KrigingOptions, ModelKind, OrdinaryKriging as RustKriging,
    Variogram, VariogramSpec,
};
use ipp_planners::EpisodeConfig;
use ipp_rl::Env as _;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The most samples a model krigs globally (its dense system grows as
/// `n^2`: 800 MB here); above it only local kriging (`n_closest_points`).
pub const MAX_GLOBAL_POINTS: usize = 10_000;

pub(crate) fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A contiguous view of a float64 array (the Python layer passes
/// contiguous arrays, so this is no copy).
pub(crate) fn slice<'a>(a: &'a PyReadonlyArray1<'_, f64>, name: &str) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| value_error(format!("{name}: expected a contiguous float64 array")))
}

pub(crate) fn model_kind(name: &str) -> PyResult<ModelKind> {
    ModelKind::ALL
        .into_iter()
        .find(|k| k.name() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = ModelKind::ALL.iter().map(|k| k.name()).collect();
            value_error(format!(
                "variogram_model: '{name}' is not one of {}",
                names.join(", ")
            ))
        })
}

/// Ordinary Kriging of one set of samples (the model behind
/// `ipp.kriging.OrdinaryKriging`): the variogram fitted (or given) once at
/// construction and the global system factored then, up to
/// [`MAX_GLOBAL_POINTS`] samples; above it the samples are checked at
/// construction and the variogram fitted on first need (a local model's,
/// or an attribute's), so that a global call is refused before any fit.
/// Local models for `n_closest_points` are built on first use from the
/// same variogram and kept for the next call with the same `k`.
#[pyclass(frozen, module = "ipp._ipp", name = "OrdinaryKriging")]
pub struct OrdinaryKriging {
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    options: KrigingOptions,
    spec: VariogramSpec,
    nlags: usize,
    fitted: OnceLock<Result<Fitted, String>>,
    global: Option<RustKriging>,
    local: Mutex<Option<(usize, std::sync::Arc<RustKriging>)>>,
}

/// The variogram and the experimental variogram of a model.
struct Fitted {
    variogram: Variogram,
    lags: Vec<f64>,
    semivariance: Vec<f64>,
}

impl Fitted {
    /// Of `m`: its variogram, and the experimental one it was fitted to (or,
    /// for a given variogram, `nlags` lags of it, as PyKrige).
    fn of(m: &RustKriging, nlags: usize) -> PyResult<Fitted> {
        let ev = match m.fit_report() {
            Some(f) => f.experimental.clone(),
            None => m.experimental_variogram(nlags).map_err(value_error)?,
        };
        Ok(Fitted {
            variogram: *m.variogram(),
            lags: ev.lags,
            semivariance: ev.semivariance,
        })
    }
}

impl OrdinaryKriging {
    /// The variogram, fitted now if it was deferred (the samples are
    /// above [`MAX_GLOBAL_POINTS`]: by a local model, which needs no n x n
    /// system).
    fn fitted(&self) -> PyResult<&Fitted> {
        self.fitted
            .get_or_init(|| {
                let first = KrigingOptions {
                    neighbors: Some(1),
                    ..self.options.clone()
                };
                RustKriging::with_options(&self.xs, &self.ys, &self.zs, self.spec.clone(), &first)
                    .map_err(|e| e.to_string())
                    .and_then(|m| Fitted::of(&m, self.nlags).map_err(|e| e.to_string()))
            })
            .as_ref()
            .map_err(|e| value_error(e.clone()))
    }

    /// The model that krigs with `k` neighbours (`None`: global).
    fn model(&self, k: Option<usize>) -> PyResult<ModelRef<'_>> {
        let n = self.xs.len();
        match k {
            None => self.global.as_ref().map(ModelRef::Borrowed).ok_or_else(|| {
                value_error(format!(
                    "{n} samples: global kriging takes at most {MAX_GLOBAL_POINTS} \
                     (a dense n x n system); pass n_closest_points"
                ))
            }),
            Some(0) => Err(value_error("n_closest_points: expected at least 1")),
            Some(k) if k >= n && self.global.is_some() => {
                Ok(ModelRef::Borrowed(self.global.as_ref().ok_or_else(
                    || PyRuntimeError::new_err("internal: no global model"),
                )?))
            }
            Some(k) => {
                let mut slot = self.local.lock().unwrap_or_else(|e| e.into_inner());
                if let Some((kk, m)) = slot.as_ref()
                    && *kk == k
                {
                    return Ok(ModelRef::Shared(m.clone()));
                }
                let opts = KrigingOptions {
                    neighbors: Some(k),
                    ..self.options.clone()
                };
                let variogram = self.fitted()?.variogram;
                let m = std::sync::Arc::new(
                    RustKriging::with_options(&self.xs, &self.ys, &self.zs, variogram, &opts)
                        .map_err(value_error)?,
                );
                *slot = Some((k, m.clone()));
                Ok(ModelRef::Shared(m))
            }
        }
    }
}

enum ModelRef<'a> {
    Borrowed(&'a RustKriging),
    Shared(std::sync::Arc<RustKriging>),
}

impl std::ops::Deref for ModelRef<'_> {
    type Target = RustKriging;
    fn deref(&self) -> &RustKriging {
        match self {
            ModelRef::Borrowed(m) => m,
            ModelRef::Shared(m) => m,
        }
    }
}

pub(crate) type Arrays<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

#[pymethods]
impl OrdinaryKriging {
    /// Fits (or takes) the variogram and factors the system. `params`, when
    /// given, are in ipp's (and PyKrige's internal) order: psill, range,
    /// nugget; linear slope, nugget; power scale, exponent, nugget.
    #[new]
    #[pyo3(signature = (x, y, z, model, params, nlags, anisotropy_scaling, anisotropy_angle, exact_values))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        x: PyReadonlyArray1<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
        z: PyReadonlyArray1<'_, f64>,
        model: &str,
        params: Option<Vec<f64>>,
        nlags: usize,
        anisotropy_scaling: f64,
        anisotropy_angle: f64,
        exact_values: bool,
    ) -> PyResult<Self> {
        let kind = model_kind(model)?;
        let (xs, ys, zs) = (
            slice(&x, "x")?.to_vec(),
            slice(&y, "y")?.to_vec(),
            slice(&z, "z")?.to_vec(),
        );
        let spec = match params {
            Some(p) => VariogramSpec::Given(
                kind.with_params(&p)
                    .map_err(|e| value_error(format!("variogram_parameters: {e}")))?,
            ),
            None => VariogramSpec::Fit(FitOptions::new(kind).n_lags(nlags)),
        };
        let anisotropy =
            (anisotropy_scaling != 1.0 || anisotropy_angle != 0.0).then_some(Anisotropy {
                scaling: anisotropy_scaling,
                angle: anisotropy_angle,
            });
        let options = KrigingOptions {
            anisotropy,
            exact_values,
            ..KrigingOptions::default()
        };
        py.detach(move || {
            let n = xs.len();
            let fitted = OnceLock::new();
            let global = if n > MAX_GLOBAL_POINTS {
                // Checked now; fitted on first need (`fitted`).
                RustKriging::check_samples(&xs, &ys, &zs, &spec).map_err(value_error)?;
                options.check(n).map_err(value_error)?;
                None
            } else {
                let m = RustKriging::with_options(&xs, &ys, &zs, spec.clone(), &options)
                    .map_err(value_error)?;
                let _ = fitted.set(Ok(Fitted::of(&m, nlags)?));
                Some(m)
            };
            Ok(OrdinaryKriging {
                xs,
                ys,
                zs,
                options,
                spec,
                nlags,
                fitted,
                global,
                local: Mutex::new(None),
            })
        })
    }

    /// The variogram model's name.
    #[getter]
    fn variogram_model(&self) -> &'static str {
        match &self.spec {
            VariogramSpec::Given(v) => v.kind().name(),
            VariogramSpec::Fit(f) => f.kind().name(),
        }
    }

    /// Whether the variogram is fitted yet (always, up to
    /// `MAX_GLOBAL_POINTS` samples).
    #[getter]
    fn is_fitted(&self) -> bool {
        self.fitted.get().is_some()
    }

    /// The variogram's parameters in PyKrige's internal order (fitted now
    /// if deferred).
    #[getter]
    fn variogram_model_parameters(&self, py: Python<'_>) -> PyResult<Vec<f64>> {
        let f = py.detach(|| self.fitted())?;
        Ok(f.variogram
            .named_params()
            .into_iter()
            .map(|(_, v)| v)
            .collect())
    }

    /// The experimental variogram's lag centres (fitted now if deferred).
    #[getter]
    fn lags<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = py.detach(|| self.fitted())?;
        Ok(PyArray1::from_slice(py, &f.lags))
    }

    /// The experimental variogram's semivariances (fitted now if
    /// deferred).
    #[getter]
    fn semivariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let f = py.detach(|| self.fitted())?;
        Ok(PyArray1::from_slice(py, &f.semivariance))
    }

    /// Mean and variance on the grid of axes `gx` (fastest) and `gy`,
    /// row-major (`gy.len() x gx.len()`). Equally spaced increasing axes
    /// take the grid path; any others are kriged as points.
    #[pyo3(signature = (gx, gy, n_closest_points=None))]
    fn grid<'py>(
        &self,
        py: Python<'py>,
        gx: PyReadonlyArray1<'py, f64>,
        gy: PyReadonlyArray1<'py, f64>,
        n_closest_points: Option<usize>,
    ) -> PyResult<Arrays<'py>> {
        let (gx, gy) = (slice(&gx, "xpoints")?, slice(&gy, "ypoints")?);
        let model = py.detach(|| self.model(n_closest_points))?;
        let (mean, variance) = py.detach(|| match Grid::from_axes(gx, gy) {
            Ok(grid) => {
                let p = model.predict_grid(&grid);
                Ok((p.mean, p.variance))
            }
            Err(_) => {
                let (px, py_): (Vec<f64>, Vec<f64>) = gy
                    .iter()
                    .flat_map(|&y| gx.iter().map(move |&x| (x, y)))
                    .unzip();
                model.predict_points(&px, &py_).map_err(value_error)
            }
        })?;
        Ok((
            PyArray1::from_vec(py, mean),
            PyArray1::from_vec(py, variance),
        ))
    }

    /// Mean and variance at the points `(xp[i], yp[i])`.
    #[pyo3(signature = (xp, yp, n_closest_points=None))]
    fn points<'py>(
        &self,
        py: Python<'py>,
        xp: PyReadonlyArray1<'py, f64>,
        yp: PyReadonlyArray1<'py, f64>,
        n_closest_points: Option<usize>,
    ) -> PyResult<Arrays<'py>> {
        let (xp, yp) = (slice(&xp, "xpoints")?, slice(&yp, "ypoints")?);
        let model = py.detach(|| self.model(n_closest_points))?;
        let (mean, variance) = py.detach(|| model.predict_points(xp, yp).map_err(value_error))?;
        Ok((
            PyArray1::from_vec(py, mean),
            PyArray1::from_vec(py, variance),
        ))
    }
}

/// Datasets opened by the environment, by content (the SHA-256 of their
/// arrays, which `Dataset::load` checked): an environment borrows its
/// fields for the life of the process, so each distinct dataset is read
/// once and kept (a few MB each).
fn interned(dir: &Path) -> PyResult<(&'static Dataset, Meta)> {
    static CACHE: OnceLock<Mutex<HashMap<String, &'static Dataset>>> = OnceLock::new();
    let (ds, meta) = Dataset::load(dir).map_err(value_error)?;
    let key: String = meta
        .checksums
        .values()
        .cloned()
        .collect::<Vec<_>>()
        .join(",");
    let mut cache = CACHE
        .get_or_init(|| Mutex::new(HashMap::new()))
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let ds: &'static Dataset = cache.entry(key).or_insert_with(|| Box::leak(Box::new(ds)));
    Ok((ds, meta))
}

/// The train and test ids of `split_kind` (`None`: the dataset's default).
/// The split is chosen by `ipp_fields` (`Meta::split_ids`), as for configs.
fn split_ids(meta: &Meta, split_kind: Option<&str>) -> PyResult<(Vec<usize>, Vec<usize>)> {
    let kind = split_kind
        .map(|k| k.parse::<ipp_fields::split::SplitKind>())
        .transpose()
        .map_err(|e| value_error(format!("split_kind: {e}")))?;
    let (train, test) = meta.split_ids(kind);
    Ok((train.to_vec(), test.to_vec()))
}

/// Reads a dataset folder (`meta.json` + `.npy`): a dict with
/// `temperature` (and `humidity` when present) as float64 arrays of shape
/// `(n, ny, nx)`, `train`/`test` (the default split's ids), `split` (its
/// kind), `random_split`/`blocked_split` (`{"train", "test"}`), `nx`, `ny`
/// and `sensors` (`(k, 2)` cell coordinates).
#[pyfunction]
fn load_dataset<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let (ds, meta) = py.detach(|| Dataset::load(&path).map_err(value_error))?;
    let d = PyDict::new(py);
    let shape = [ds.len(), ds.ny(), ds.nx()];
    d.set_item(
        "temperature",
        PyArray1::from_slice(py, ds.temperature()).reshape(shape)?,
    )?;
    if let Some(h) = ds.humidity() {
        d.set_item("humidity", PyArray1::from_slice(py, h).reshape(shape)?)?;
    }
    let ids = |v: &[usize]| PyArray1::from_vec(py, v.iter().map(|&k| k as i64).collect());
    d.set_item("train", ids(&meta.train))?;
    d.set_item("test", ids(&meta.test))?;
    d.set_item("split", meta.split.name())?;
    for (name, (train, test)) in [
        (
            "random_split",
            (&meta.random_split.train, &meta.random_split.test),
        ),
        (
            "blocked_split",
            (&meta.blocked_split.train, &meta.blocked_split.test),
        ),
    ] {
        let s = PyDict::new(py);
        s.set_item("train", ids(train))?;
        s.set_item("test", ids(test))?;
        d.set_item(name, s)?;
    }
    d.set_item("nx", ds.nx())?;
    d.set_item("ny", ds.ny())?;
    let sensors: Vec<f64> = meta.sensors.iter().flatten().copied().collect();
    d.set_item(
        "sensors",
        PyArray1::from_vec(py, sensors).reshape([meta.sensors.len(), 2])?,
    )?;
    Ok(d)
}

/// The planner-selection environment of `ipp-env` (the one `ipp train`
/// trains on) over one split of a dataset: the Rust core of
/// `ipp.env.PlannerSelectionEnv`.
#[pyclass(module = "ipp._ipp", name = "Env")]
pub struct Env {
    inner: IppEnv<'static>,
    budget: usize,
    /// The dataset ids of the environment's fields.
    ids: Vec<usize>,
}

type Obs<'py> = (Bound<'py, PyAny>, Bound<'py, PyArray1<f32>>);

fn observation<'py>(py: Python<'py>, o: ipp_rl::Observation) -> PyResult<Obs<'py>> {
    let planes = PyArray1::from_vec(py, o.planes)
        .reshape([o.channels, o.height, o.width])?
        .into_any();
    Ok((planes, PyArray1::from_vec(py, o.scalars)))
}

#[pymethods]
impl Env {
    /// The environment over `split` (`"train"` or `"test"`) of the dataset
    /// at `dataset`; `reward` a dict of `ipp_env::RewardConfig`'s fields
    /// (`kind`, `lambda`, `scale`, `c`, `beta`, `normalise`), missing ones
    /// at their defaults; `belief` a dict of `ipp_planners::BeliefConfig`
    /// (`kind` = `ordinary`, `drift` with `components`, or `learned` with
    /// optional `psill`, `range`, `nugget`, `shrinkage`), learned from the
    /// split's training fields whichever `split` the env runs on.
    #[new]
    #[pyo3(signature = (dataset, split, split_kind, actions, reward, budget, seeds, extra_scalars, belief))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        dataset: PathBuf,
        split: &str,
        split_kind: Option<&str>,
        actions: Vec<f64>,
        reward: &Bound<'_, PyDict>,
        budget: usize,
        seeds: Vec<(usize, usize)>,
        extra_scalars: bool,
        belief: &Bound<'_, PyDict>,
    ) -> PyResult<Self> {
        let belief: ipp_planners::BeliefConfig = dict_config("belief", belief)?;
        let (ds, meta) = interned(&dataset)?;
        let (train, test) = split_ids(&meta, split_kind)?;
        let ids = match split {
            "train" => train.clone(),
            "test" => test,
            other => {
                return Err(value_error(format!(
                    "split: '{other}', expected 'train' or 'test'"
                )));
            }
        };
        let fields: Vec<&'static [f64]> = ids.iter().filter_map(|&k| ds.field(k)).collect();
        if fields.len() != ids.len() {
            return Err(value_error(format!(
                "{}: split '{split}' names fields the dataset does not hold",
                dataset.display()
            )));
        }
        let train_fields: Vec<&[f64]> = train.iter().filter_map(|&k| ds.field(k)).collect();
        let episode = EpisodeConfig {
            budget,
            seeds,
            ..EpisodeConfig::default()
        }
        .check(ds.nx(), ds.ny())
        .map_err(value_error)?;
        let model = belief
            .build(&train_fields, ds.nx(), ds.ny(), &episode.seeds, 0)
            .map_err(value_error)?
            .model;
        let cfg = IppEnvConfig {
            episode: episode.with_belief(model).map_err(value_error)?,
            actions,
            reward: reward_config(reward)?.check().map_err(value_error)?,
            extra_scalars,
        };
        let inner = IppEnv::new(fields, cfg).map_err(value_error)?;
        Ok(Env { inner, budget, ids })
    }

    /// Number of actions.
    #[getter]
    fn n_actions(&self) -> usize {
        self.inner.n_actions()
    }

    /// Samples per episode (the seeds included).
    #[getter]
    fn budget(&self) -> usize {
        self.budget
    }

    /// Starts an episode from `seed`: `(planes, scalars)`.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Obs<'py>> {
        let inner = &mut self.inner;
        let o = py.detach(|| inner.reset(seed).map_err(value_error))?;
        observation(py, o)
    }

    /// Applies `action`: `(planes, scalars, reward, terminated, info)`;
    /// `info` holds `rmse` (after the sample), `distance` (travelled so
    /// far, cells), `field` (the field's id in the dataset), `action`,
    /// and `rmse_actions` (every action's RMSE where the reward tried
    /// it, None elsewhere).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: usize,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        Bound<'py, PyDict>,
    )> {
        let inner = &mut self.inner;
        let s = py.detach(|| inner.step(action).map_err(value_error))?;
        let info = PyDict::new(py);
        if let Some(last) = self.inner.last_step() {
            info.set_item("rmse", last.rmse.get(last.action).copied())?;
            let tried: Vec<Option<f64>> = last
                .rmse
                .iter()
                .map(|r| (!r.is_nan()).then_some(*r))
                .collect();
            info.set_item("rmse_actions", tried)?;
            info.set_item("distance", last.distance)?;
            info.set_item("field", self.ids.get(last.field).copied())?;
            info.set_item("action", last.action)?;
        }
        let (planes, scalars) = observation(py, s.observation)?;
        Ok((planes, scalars, s.reward, s.terminated, info))
    }
}

/// A `[reward]` table given as a dict: its values as TOML values, read by
/// [`RewardConfig`]'s own deserialiser (the one a train config's `[reward]`
/// goes through), so that unknown keys, kinds and types are refused with
/// the same message.
fn reward_config(reward: &Bound<'_, PyDict>) -> PyResult<RewardConfig> {
    dict_config("reward", reward)
}

/// A config table from a dict, deserialised by the type's own serde (the
/// same checks as a TOML config's); `name` prefixes the messages.
fn dict_config<T: serde::de::DeserializeOwned>(
    name: &str,
    dict: &Bound<'_, PyDict>,
) -> PyResult<T> {
    let mut table = toml::Table::new();
    for (k, v) in dict.iter() {
        let key: String = k
            .extract()
            .map_err(|_| value_error(format!("{name}: expected string keys")))?;
        let value = if v.is_instance_of::<pyo3::types::PyBool>() {
            toml::Value::Boolean(v.extract()?)
        } else if v.is_instance_of::<pyo3::types::PyInt>() {
            toml::Value::Integer(
                v.extract()
                    .map_err(|_| value_error(format!("{name}: {key}: out of range")))?,
            )
        } else if v.is_instance_of::<pyo3::types::PyFloat>() {
            toml::Value::Float(v.extract()?)
        } else if v.is_instance_of::<pyo3::types::PyString>() {
            toml::Value::String(v.extract()?)
        } else {
            return Err(value_error(format!(
                "{name}: {key}: expected a number, a boolean or a string"
            )));
        };
        table.insert(key, value);
    }
    T::deserialize(toml::Value::Table(table))
        .map_err(|e| value_error(format!("{name}: {}", e.message().trim())))
}

/// The extension module.
#[pymodule]
fn _ipp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<OrdinaryKriging>()?;
    m.add_class::<Env>()?;
    m.add_class::<general::UniversalKriging>()?;
    m.add_class::<general::PyMatrixKriging>()?;
    m.add_function(wrap_pyfunction!(general::matrix_local, m)?)?;
    m.add_function(wrap_pyfunction!(general::matrix_statistics, m)?)?;
    m.add_function(wrap_pyfunction!(general::fit_pairs, m)?)?;
    m.add_function(wrap_pyfunction!(load_dataset, m)?)?;
    m.add("MAX_GLOBAL_POINTS", MAX_GLOBAL_POINTS)?;
    // The `datasets/` folder of the checkout this extension was built
    // from (`ipp.datasets.resolve` looks there last).
    m.add(
        "SOURCE_DATASETS",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../datasets"),
    )?;
    Ok(())
}
