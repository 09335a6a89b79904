//! The `ipp krige` format: the fixtures' JSON schema in, kriged grid out.
//!
//! Input: `{"xs": [...], "ys": [...], "zs": [...]}` plus optional
//! `"model"` (`spherical` (default), `exponential`, `gaussian`, `linear`,
//! `power`), `"variogram"` with that model's parameters as PyKrige names
//! them (`psill`, `range`, `nugget`; linear `slope`, `nugget`; power
//! `scale`, `exponent`, `nugget`; fitted when absent), `"grid"`: either
//! `{"nx", "ny"}` (default 32 x 32, nodes at the integer cells `0..nx` by
//! `0..ny`) or the axes `{"x": [...], "y": [...]}` (equally spaced,
//! increasing; PyKrige's `execute("grid", gx, gy)`), at most
//! [`MAX_GRID_CELLS`] nodes; `"anisotropy"` `{"scaling", "angle"}`
//! (PyKrige's `anisotropy_scaling`, default 1, and `anisotropy_angle` in
//! degrees, default 0), `"exact_values"` (default `true`) and
//! `"neighbors"`: local kriging from the `k` nearest samples of each node
//! (PyKrige's `n_closest_points`; default: global kriging).
//!
//! Global kriging takes at most [`MAX_POINTS`] samples (its dense system
//! grows as n^2); above it the input is refused, pointing at
//! `"neighbors"`, which takes up to [`MAX_LOCAL_POINTS`].
//!
//! Output: `variogram`, `variogram_source` (`fitted`/`given`),
//! `neighbors` (`k`, or null for global kriging), `lags`,
//! `semivariance` (the experimental variogram, 6 lags), `grid` (`nx`, `ny`,
//! `x`, `y`, `order`), `mean` and `variance` (row-major, index `y*nx + x`).

use std::path::Path;

use ipp_geostat::{
    Anisotropy, DEFAULT_N_LAGS, ExperimentalVariogram, FitOptions, GeostatError, Grid,
    KrigingOptions, ModelKind, OrdinaryKriging, VariogramSpec,
};
use serde_json::{Map, Value, json};

use crate::error::{ExperimentError, Result};

/// The most samples `ipp krige` krigs globally (one dense system of
/// `(n + 1)^2` values: 800 MB at this limit).
pub const MAX_POINTS: usize = 10_000;

/// The most samples `ipp krige` krigs locally (`"neighbors"`): the
/// variogram's fit and the experimental variogram still visit all
/// `n (n - 1) / 2` pairs (1.25 billion here, seconds).
pub const MAX_LOCAL_POINTS: usize = 50_000;

/// The largest input file `ipp krige` reads (256 MB: far more than
/// [`MAX_POINTS`] samples need; a device such as `/dev/urandom` is cut
/// off here instead of read forever).
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Reads `path` as UTF-8, at most [`MAX_INPUT_BYTES`].
fn read_capped(path: &Path) -> Result<String> {
    ipp_atomic::read_text(path, MAX_INPUT_BYTES).map_err(|e| bad(path, format!("cannot read: {e}")))
}

/// The largest grid `ipp krige` accepts (1024 x 1024 nodes): its output
/// JSON is then about 40 MB.
pub const MAX_GRID_CELLS: usize = 1 << 20;

const KEYS: [&str; 9] = [
    "xs",
    "ys",
    "zs",
    "model",
    "variogram",
    "grid",
    "anisotropy",
    "exact_values",
    "neighbors",
];

fn bad(path: &Path, msg: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::input(path, msg)
}

fn numbers(path: &Path, obj: &Map<String, Value>, key: &str) -> Result<Vec<f64>> {
    numbers_named(path, obj, key, key)
}

/// The array `obj[lookup]` of finite numbers; errors name it `key`.
fn numbers_named(
    path: &Path,
    obj: &Map<String, Value>,
    key: &str,
    lookup: &str,
) -> Result<Vec<f64>> {
    let v = obj
        .get(lookup)
        .ok_or_else(|| bad(path, format!("missing field `{key}` (an array of numbers)")))?;
    let arr = v
        .as_array()
        .ok_or_else(|| bad(path, format!("field `{key}`: expected an array of numbers")))?;
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_f64().filter(|f| f.is_finite()).ok_or_else(|| {
                bad(
                    path,
                    format!("field `{key}[{i}]`: expected a finite number, got {x}"),
                )
            })
        })
        .collect()
}

fn grid_size(path: &Path, v: &Value, key: &str) -> Result<usize> {
    let n = v.get(key).ok_or_else(|| {
        bad(
            path,
            format!("field `grid.{key}`: missing (a positive integer)"),
        )
    })?;
    n.as_u64()
        .filter(|&n| n >= 1)
        .and_then(|n| usize::try_from(n).ok())
        .ok_or_else(|| {
            bad(
                path,
                format!("field `grid.{key}`: expected a positive integer, got {n}"),
            )
        })
}

/// The `variogram` field: the model's parameters, or a fit when absent.
fn variogram_spec(
    input: &Path,
    obj: &Map<String, Value>,
    kind: ModelKind,
) -> Result<VariogramSpec> {
    Ok(match obj.get("variogram") {
        None => FitOptions::new(kind).into(),
        Some(Value::Object(v)) => {
            let names: Vec<&str> = kind.params().iter().map(|p| p.name()).collect();
            if let Some(k) = v.keys().find(|k| !names.contains(&k.as_str())) {
                return Err(bad(
                    input,
                    format!(
                        "field `variogram.{k}`: not a parameter of the {kind} model ({})",
                        names.join(", ")
                    ),
                ));
            }
            let mut p = Vec::new();
            for name in &names {
                let x = v.get(*name).ok_or_else(|| {
                    bad(
                        input,
                        format!(
                            "field `variogram.{name}`: missing ({kind} takes {})",
                            names.join(", ")
                        ),
                    )
                })?;
                p.push(x.as_f64().filter(|f| f.is_finite()).ok_or_else(|| {
                    bad(
                        input,
                        format!("field `variogram.{name}`: expected a finite number, got {x}"),
                    )
                })?);
            }
            kind.with_params(&p)
                .map_err(|e| bad(input, format!("field `variogram`: {e}")))?
                .into()
        }
        Some(v) => {
            return Err(bad(
                input,
                format!("field `variogram`: expected an object, got {v}"),
            ));
        }
    })
}

/// The `grid` field: `{"nx", "ny"}` (32 x 32 when absent) or the axes
/// `{"x", "y"}`.
fn grid_of(input: &Path, obj: &Map<String, Value>) -> Result<Grid> {
    if let Some(Value::Object(m)) = obj.get("grid")
        && (m.contains_key("x") || m.contains_key("y"))
    {
        if let Some(k) = m.keys().find(|k| *k != "x" && *k != "y") {
            return Err(bad(
                input,
                format!("field `grid.{k}`: unknown beside the axes x and y"),
            ));
        }
        let gx = numbers_named(input, m, "grid.x", "x")?;
        let gy = numbers_named(input, m, "grid.y", "y")?;
        if gx
            .len()
            .checked_mul(gy.len())
            .is_none_or(|c| c > MAX_GRID_CELLS)
        {
            return Err(bad(
                input,
                format!(
                    "field `grid`: {} x {} nodes is above the limit of {MAX_GRID_CELLS}",
                    gx.len(),
                    gy.len()
                ),
            ));
        }
        return Grid::from_axes(&gx, &gy).map_err(|e| bad(input, format!("field `grid`: {e}")));
    }
    let (nx, ny) = grid_dims(input, obj)?;
    if nx.checked_mul(ny).is_none_or(|c| c > MAX_GRID_CELLS) {
        return Err(bad(
            input,
            format!("field `grid`: {nx} x {ny} nodes is above the limit of {MAX_GRID_CELLS}"),
        ));
    }
    Grid::new(0.0, 1.0, nx, 0.0, 1.0, ny).map_err(|e| bad(input, format!("field `grid`: {e}")))
}

/// The `anisotropy` and `exact_values` fields.
fn options_of(input: &Path, obj: &Map<String, Value>) -> Result<KrigingOptions> {
    let mut opts = KrigingOptions::default();
    match obj.get("anisotropy") {
        None => {}
        Some(Value::Object(m)) => {
            if let Some(k) = m.keys().find(|k| *k != "scaling" && *k != "angle") {
                return Err(bad(
                    input,
                    format!("field `anisotropy.{k}`: unknown, expected scaling and angle"),
                ));
            }
            let num = |k: &str, default: f64| -> Result<f64> {
                match m.get(k) {
                    None => Ok(default),
                    Some(v) => v.as_f64().filter(|f| f.is_finite()).ok_or_else(|| {
                        bad(
                            input,
                            format!("field `anisotropy.{k}`: expected a finite number, got {v}"),
                        )
                    }),
                }
            };
            opts.anisotropy = Some(Anisotropy {
                scaling: num("scaling", 1.0)?,
                angle: num("angle", 0.0)?,
            });
        }
        Some(v) => {
            return Err(bad(
                input,
                format!("field `anisotropy`: expected {{\"scaling\", \"angle\"}}, got {v}"),
            ));
        }
    }
    match obj.get("exact_values") {
        None => {}
        Some(Value::Bool(b)) => opts.exact_values = *b,
        Some(v) => {
            return Err(bad(
                input,
                format!("field `exact_values`: expected true or false, got {v}"),
            ));
        }
    }
    Ok(opts)
}

/// The `grid` field's `{"nx", "ny"}`, 32 x 32 when absent.
fn grid_dims(input: &Path, obj: &Map<String, Value>) -> Result<(usize, usize)> {
    Ok(match obj.get("grid") {
        None => (32, 32),
        Some(g @ Value::Object(m)) => {
            if let Some(k) = m.keys().find(|k| *k != "nx" && *k != "ny") {
                return Err(bad(
                    input,
                    format!("field `grid.{k}`: unknown, expected nx and ny (or the axes x and y)"),
                ));
            }
            (grid_size(input, g, "nx")?, grid_size(input, g, "ny")?)
        }
        Some(v) => {
            return Err(bad(
                input,
                format!("field `grid`: expected {{\"nx\", \"ny\"}}, got {v}"),
            ));
        }
    })
}

/// `"neighbors"` (`k`, or none for global kriging) for `n` samples: a
/// positive integer; global kriging (`k >= n` included) up to
/// [`MAX_POINTS`] samples, local up to [`MAX_LOCAL_POINTS`]; `k` as the
/// kriging crate's own check takes it.
fn neighbors_of(input: &Path, obj: &Map<String, Value>, n: usize) -> Result<Option<usize>> {
    let neighbors = match obj.get("neighbors") {
        None | Some(Value::Null) => None,
        Some(v) => Some(
            v.as_u64()
                .filter(|&k| k >= 1)
                .and_then(|k| usize::try_from(k).ok())
                .ok_or_else(|| {
                    bad(
                        input,
                        format!("field `neighbors`: expected a positive integer (the k nearest samples per node), got {v}"),
                    )
                })?,
        ),
    };
    // `k >= n` neighbours is global kriging, under its limit too.
    let global = neighbors.is_none_or(|k| k >= n);
    match neighbors {
        _ if global && n > MAX_POINTS => {
            return Err(bad(
                input,
                format!(
                    "fields `xs`, `ys`, `zs`: {} points is above the limit of {MAX_POINTS} for global kriging (its system alone would need {} MB); set \"neighbors\" (e.g. 20) for local kriging, which takes up to {MAX_LOCAL_POINTS}",
                    n,
                    (n + 1) * (n + 1) * 8 / 1_000_000
                ),
            ));
        }
        Some(_) if n > MAX_LOCAL_POINTS => {
            return Err(bad(
                input,
                format!(
                    "fields `xs`, `ys`, `zs`: {} points is above the limit of {MAX_LOCAL_POINTS} for local kriging (the variogram visits all pairs)",
                    n
                ),
            ));
        }
        _ => {}
    }
    // The kriging crate's own check of `neighbors`, before anything is
    // built (its other options are checked where they are read).
    let options = ipp_geostat::KrigingOptions {
        neighbors,
        ..ipp_geostat::KrigingOptions::default()
    };
    options
        .check(n)
        .map_err(|e| bad(input, format!("field `neighbors`: {e}")))?;
    Ok(neighbors)
}

/// `ipp krige`: krigs the samples in the JSON file `input` and writes the
/// result to `output` (atomically). Every input error names `input` and
/// the field.
pub fn run(input: &Path, output: &Path) -> Result<()> {
    let text = read_capped(input)?;
    let root: Value =
        serde_json::from_str(&text).map_err(|e| bad(input, format!("malformed JSON: {e}")))?;
    crate::json::no_duplicate_keys(&text).map_err(|e| bad(input, e))?;
    let obj = root
        .as_object()
        .ok_or_else(|| bad(input, "expected a JSON object with fields xs, ys, zs"))?;
    if let Some(k) = obj.keys().find(|k| !KEYS.contains(&k.as_str())) {
        return Err(bad(
            input,
            format!("unknown field `{k}`, expected one of {}", KEYS.join(", ")),
        ));
    }
    let xs = numbers(input, obj, "xs")?;
    let ys = numbers(input, obj, "ys")?;
    let zs = numbers(input, obj, "zs")?;
    let neighbors = neighbors_of(input, obj, xs.len())?;
    if xs.len() != ys.len() || xs.len() != zs.len() {
        return Err(bad(
            input,
            format!(
                "fields `xs`, `ys`, `zs`: lengths differ ({}, {}, {})",
                xs.len(),
                ys.len(),
                zs.len()
            ),
        ));
    }
    let kind = match obj.get("model") {
        None => ModelKind::Spherical,
        Some(Value::String(s)) => s
            .parse()
            .map_err(|e| bad(input, format!("field `model`: {e}")))?,
        Some(v) => {
            return Err(bad(
                input,
                format!("field `model`: expected a string, got {v}"),
            ));
        }
    };
    let spec = variogram_spec(input, obj, kind)?;
    let grid = grid_of(input, obj)?;
    let mut opts = options_of(input, obj)?;
    opts.neighbors = neighbors;
    let ok = OrdinaryKriging::with_options(&xs, &ys, &zs, spec, &opts).map_err(|e| {
        let field = match e {
            GeostatError::InvalidParameter {
                model: "anisotropy",
                ..
            } => "anisotropy",
            _ => "fields `xs`, `ys`, `zs`",
        };
        bad(input, format!("{field}: {e}"))
    })?;
    let pred = ok.predict_grid(&grid);

    let out = answer(&ok, kind, &grid, &pred, (&xs, &ys, &zs));
    let bytes = serde_json::to_vec(&out).map_err(|e| bad(output, e))?;
    write_output(output, &bytes)
}

/// The JSON answer of `ipp krige`: the variogram (and where it came from),
/// the experimental variogram, the grid and the prediction.
fn answer(
    ok: &OrdinaryKriging,
    kind: ModelKind,
    grid: &Grid,
    pred: &ipp_geostat::GridPrediction,
    (xs, ys, zs): (&[f64], &[f64], &[f64]),
) -> Value {
    let (nx, ny) = (grid.nx(), grid.ny());
    let ev = match ok.fit_report() {
        Some(f) => Some(f.experimental.clone()),
        None if xs.len() >= 2 => ExperimentalVariogram::new(xs, ys, zs, DEFAULT_N_LAGS).ok(),
        None => None,
    };
    let (lags, sv) = ev.map(|e| (e.lags, e.semivariance)).unwrap_or_default();
    let mut variogram = Map::new();
    for (p, v) in ok.variogram().named_params() {
        variogram.insert(p.name().to_string(), json!(v));
    }
    json!({
        "variogram_model": kind.name(),
        "variogram": variogram,
        "variogram_source": ok.variogram_source().name(),
        "neighbors": ok.neighbors(),
        "n_obs": xs.len(),
        "lags": lags,
        "semivariance": sv,
        "grid": {
            "nx": nx,
            "ny": ny,
            "x": (0..nx).map(|i| grid.x(i)).collect::<Vec<_>>(),
            "y": (0..ny).map(|j| grid.y(j)).collect::<Vec<_>>(),
            "order": format!("row-major: index k = y*{nx} + x"),
        },
        "mean": pred.mean,
        "variance": pred.variance,
    })
}

/// Writes `bytes` to a file the user named (atomically); a failure names
/// the file and is an input error (a folder that does not exist, say).
pub fn write_output(path: &Path, bytes: &[u8]) -> Result<()> {
    ipp_atomic::write(path, bytes).map_err(|e| ExperimentError::Input(e.to_string()))
}
