//! Parity with PyKrige 1.7.3 on the reference cases in `tests/fixtures/pykrige`
//! (copied from the project's shared fixtures; see their README).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use ipp_geostat::{
    FitOptions, Grid, ModelKind, OrdinaryKriging, Variogram, VariogramSource, soft_l1_cost,
};
use serde_json::Value;

struct Case {
    name: String,
    input: Value,
    output: Value,
}

fn cases() -> Vec<Case> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pykrige");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("fixture dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter_map(|f| f.strip_suffix(".input.json").map(str::to_string))
        .collect();
    names.sort();
    assert_eq!(names.len(), 18, "expected the 18 PyKrige cases");
    names
        .into_iter()
        .map(|name| {
            let read = |suffix: &str| -> Value {
                let text = std::fs::read_to_string(dir.join(format!("{name}.{suffix}.json")))
                    .expect("fixture file");
                serde_json::from_str(&text).expect("fixture json")
            };
            Case {
                input: read("input"),
                output: read("output"),
                name,
            }
        })
        .collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn kind_of(input: &Value) -> ModelKind {
    input
        .get("model")
        .and_then(Value::as_str)
        .unwrap_or("spherical")
        .parse()
        .expect("model name")
}

fn variogram_of(kind: ModelKind, v: &Value) -> Variogram {
    let p: Vec<f64> = kind
        .params()
        .iter()
        .map(|p| v[p.name()].as_f64().expect("parameter"))
        .collect();
    kind.with_params(&p).expect("valid parameters")
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// How closely a fitted case's predictions must match PyKrige's, or `None`
/// to compare the fit by cost only.
///
/// * 01 (three collinear seeds) and 03 (a start range below every lag, where
///   the cost is flat in the range): scipy leaves the flat region only
///   through round-off in LAPACK's SVD of a rank-deficient Jacobian (a
///   singular value of 2e-24 instead of 0), so its path cannot be followed;
///   our restarts reach a cost at least as low.
/// * 05 now matches to about 1e-8, but it is the most path-sensitive
///   case: PyKrige itself moves its variance by 2.9e-6 when the same 15
///   points are given rotated by one place (measured with PyKrige 1.7.3 /
///   scipy 1.17.1), since its 2-point finite differences turn one-ulp
///   differences into 1e-8 Jacobian changes and `ftol` stops it there. A
///   change in the fit's rounding can move it past 1e-6 again; that would
///   not be a regression of the fit.
/// * 11, 13 (exponential, gaussian fits of this point set) are poorly
///   identified (see the fixtures' README) and numpy's vectorised `exp`
///   differs from libm's in the last bit.
fn fitted_tolerance(name: &str) -> Option<f64> {
    match &name[..2] {
        "01" | "03" | "11" | "13" => None,
        _ => Some(1e-6),
    }
}

#[test]
fn every_pykrige_case_agrees() {
    let grid = Grid::cells(32, 32);
    let mut report = Vec::new();
    for case in cases() {
        let xs = floats(&case.input["xs"]);
        let ys = floats(&case.input["ys"]);
        let zs = floats(&case.input["zs"]);
        let kind = kind_of(&case.input);
        if case.output.get("error").is_some() {
            // PyKrige raises on all-equal values; we give a constant model.
            let ok = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::new(kind)).unwrap();
            assert!(ok.is_constant(), "{}", case.name);
            let p = ok.predict_grid(&grid);
            assert!(p.mean.iter().all(|&m| m == zs[0]), "{}", case.name);
            assert!(p.variance.iter().all(|&v| v == 0.0), "{}", case.name);
            report.push(format!("{}: constant model", case.name));
            continue;
        }
        let want_mean = floats(&case.output["mean"]);
        let want_var = floats(&case.output["variance"]);
        let pk_variogram = variogram_of(kind, &case.output["variogram"]);
        let source = case.output["variogram_source"].as_str().unwrap();

        // The given-parameter path, for every case: PyKrige's own parameters in.
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, pk_variogram).unwrap();
        let p = ok.predict_grid(&grid);
        let dm = max_abs_diff(&p.mean, &want_mean);
        let dv = max_abs_diff(&p.variance, &want_var);
        assert!(
            dm <= 1e-9 && dv <= 1e-9,
            "{}: given-parameter mean {dm:e} variance {dv:e}",
            case.name
        );
        if source == "given" {
            report.push(format!("{}: given, mean {dm:.1e} var {dv:.1e}", case.name));
            continue;
        }

        // The fitted path.
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::new(kind)).unwrap();
        assert_eq!(ok.variogram_source(), VariogramSource::Fitted);
        let fit = ok.fit_report().unwrap();
        let lags = floats(&case.output["lags"]);
        let sv = floats(&case.output["semivariance"]);
        assert!(
            max_abs_diff(&fit.experimental.lags, &lags) <= 1e-12,
            "{} lags",
            case.name
        );
        assert!(
            max_abs_diff(&fit.experimental.semivariance, &sv) <= 1e-12,
            "{} semivariance",
            case.name
        );
        let pk_cost = soft_l1_cost(&pk_variogram, &lags, &sv);
        if let Some(c) = case.output.get("fit").and_then(|f| f["cost"].as_f64()) {
            assert!(
                (c - pk_cost).abs() <= 1e-12 * c.max(1.0),
                "{} cost definition",
                case.name
            );
        }
        let our_cost = soft_l1_cost(ok.variogram(), &lags, &sv);
        assert!(
            our_cost <= pk_cost * (1.0 + 1e-6),
            "{}: cost {our_cost} above PyKrige's {pk_cost}",
            case.name
        );
        let p = ok.predict_grid(&grid);
        let dm = max_abs_diff(&p.mean, &want_mean);
        let dv = max_abs_diff(&p.variance, &want_var);
        report.push(format!(
            "{}: fitted cost {our_cost:.12} vs {pk_cost:.12}, mean {dm:.1e} var {dv:.1e}, ours {:?} theirs {:?}",
            case.name, ok.variogram(), pk_variogram
        ));
        if let Some(tol) = fitted_tolerance(&case.name) {
            assert!(
                dm <= tol && dv <= tol,
                "{}: fitted mean {dm:e} variance {dv:e} (tolerance {tol:e})",
                case.name
            );
        }
    }
    println!("{}", report.join("\n"));
}

/// PyKrige's `enable_statistics=True` (delta, sigma, epsilon, Q1, Q2, cR)
/// on every case, with the variogram of its parity output given
/// (fixtures: scripts/fixtures/pykrige_statistics.py).
#[test]
fn fit_statistics_agree_with_pykrige() {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pykrige_statistics.json");
    let all: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = all["cases"].as_object().unwrap();
    assert_eq!(cases.len(), 17);
    for (name, want) in cases {
        let case = cases_by_name(name);
        let kind: ModelKind = want["model"].as_str().unwrap().parse().unwrap();
        let v = variogram_of(kind, &want["variogram"]);
        let (xs, ys, zs) = (
            floats(&case.input["xs"]),
            floats(&case.input["ys"]),
            floats(&case.input["zs"]),
        );
        let s = OrdinaryKriging::new(&xs, &ys, &zs, v)
            .unwrap()
            .statistics()
            .unwrap();
        for (key, got) in [
            ("delta", &s.delta),
            ("sigma", &s.sigma),
            ("epsilon", &s.epsilon),
        ] {
            let w = floats(&want[key]);
            assert_eq!(got.len(), w.len(), "{name}: {key}");
            for (g, w) in got.iter().zip(&w) {
                assert!(
                    (g - w).abs() <= 1e-9 * w.abs().max(1.0),
                    "{name}: {key} {g} vs {w}"
                );
            }
        }
        for (key, got) in [("q1", s.q1), ("q2", s.q2), ("cr", s.cr)] {
            let w = want[key].as_f64().unwrap();
            assert!(
                (got - w).abs() <= 1e-9 * w.abs().max(1.0),
                "{name}: {key} {got} vs {w}"
            );
        }
    }
}

/// The grid and point predictions of a fixture case `c` (`grid_mean`,
/// `grid_variance`, `point_mean`, `point_variance`) agree with ours to
/// `tol`, relative to the value's magnitude (at least 1).
fn assert_case_close(
    c: &Value,
    grid_mean: &[f64],
    grid_variance: &[f64],
    point_mean: &[f64],
    point_variance: &[f64],
    tol: f64,
    label: &str,
) {
    for (what, got) in [
        ("grid_mean", grid_mean),
        ("grid_variance", grid_variance),
        ("point_mean", point_mean),
        ("point_variance", point_variance),
    ] {
        let want = floats(&c[what]);
        assert_eq!(got.len(), want.len(), "{label}: {what}");
        let worst = got
            .iter()
            .zip(&want)
            .map(|(g, w)| (g - w).abs() / w.abs().max(1.0))
            .fold(0.0, f64::max);
        assert!(worst <= tol, "{label}: {what} off by {worst}");
    }
}

fn cases_by_name(name: &str) -> Case {
    cases().into_iter().find(|c| c.name == name).unwrap()
}

fn variogram_from_list(model: &str, p: &[f64]) -> Variogram {
    let kind: ModelKind = model.parse().expect("model name");
    kind.with_params(p).expect("valid parameters")
}

/// The kriging issue, items 3 and 4: geometric anisotropy (PyKrige's
/// `anisotropy_scaling`, `anisotropy_angle`) and `exact_values = False`,
/// matching PyKrige 1.7.3 to 1e-9 with given variograms on every model, on
/// a grid and at the samples; fitted (spherical), the fit reaches
/// PyKrige's cost (fixtures: scripts/fixtures/pykrige_anisotropy.py).
#[test]
fn anisotropy_and_inexact_values_agree_with_pykrige() {
    use ipp_geostat::{Anisotropy, KrigingOptions};
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pykrige_options.json");
    let all: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = all["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 48);
    let grid = Grid::cells(24, 20);
    for (k, c) in cases.iter().enumerate() {
        let model = c["model"].as_str().unwrap();
        let (scaling, angle) = (c["scaling"].as_f64().unwrap(), c["angle"].as_f64().unwrap());
        let opts = KrigingOptions {
            anisotropy: (scaling != 1.0 || angle != 0.0).then_some(Anisotropy { scaling, angle }),
            exact_values: c["exact_values"].as_bool().unwrap(),
            ..KrigingOptions::default()
        };
        let (xs, ys, zs) = (floats(&c["xs"]), floats(&c["ys"]), floats(&c["zs"]));
        let want_v = variogram_from_list(model, &floats(&c["variogram"]));
        let fitted = c["fitted"].as_bool().unwrap();
        let ok = if fitted {
            let kind: ModelKind = model.parse().unwrap();
            OrdinaryKriging::with_options(&xs, &ys, &zs, FitOptions::new(kind), &opts).unwrap()
        } else {
            OrdinaryKriging::with_options(&xs, &ys, &zs, want_v, &opts).unwrap()
        };
        let tol = if fitted { 1e-6 } else { 1e-9 };
        if fitted {
            let ours = ok.fit_report().unwrap().cost;
            let theirs = c["cost"].as_f64().unwrap();
            assert!(
                ours <= theirs * (1.0 + 1e-9) + 1e-12,
                "case {k}: cost {ours} vs {theirs}"
            );
        }
        let p = ok.predict_grid(&grid);
        let (pm, pv) = ok.predict_points(&xs, &ys).unwrap();
        let label = format!("case {k} ({model}, {scaling}, {angle}, fitted {fitted})");
        assert_case_close(c, &p.mean, &p.variance, &pm, &pv, tol, &label);
    }
}

/// The kriging issue, item 2: local kriging (`KrigingOptions::neighbors`)
/// matches PyKrige 1.7.3's `n_closest_points` (backend "loop") to 1e-9 on
/// PyKrige's variogram, for every model, k = 4, 12, 20 of 40 and 150
/// samples, with anisotropy and with inexact values, on a grid and at the
/// samples; fitted (spherical), our own fit krigs within 1e-6 (fixtures:
/// scripts/fixtures/pykrige_local.py).
#[test]
fn local_kriging_agrees_with_pykrige_n_closest_points() {
    use ipp_geostat::{Anisotropy, KrigingOptions};
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pykrige_local.json");
    let all: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = all["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 48);
    let grid = Grid::cells(30, 25);
    for (i, c) in cases.iter().enumerate() {
        let model = c["model"].as_str().unwrap();
        let k = c["k"].as_u64().unwrap() as usize;
        let anisotropy = c["anisotropy"].as_object().map(|a| Anisotropy {
            scaling: a["scaling"].as_f64().unwrap(),
            angle: a["angle"].as_f64().unwrap(),
        });
        let opts = KrigingOptions {
            anisotropy,
            exact_values: c["exact_values"].as_bool().unwrap(),
            neighbors: Some(k),
            ..KrigingOptions::default()
        };
        let (xs, ys, zs) = (floats(&c["xs"]), floats(&c["ys"]), floats(&c["zs"]));
        let theirs = variogram_from_list(model, &floats(&c["variogram"]));
        let fitted = c["fitted"].as_bool().unwrap();
        let mut models = vec![(
            1e-9,
            OrdinaryKriging::with_options(&xs, &ys, &zs, theirs, &opts).unwrap(),
        )];
        if fitted {
            let kind: ModelKind = model.parse().unwrap();
            models.push((
                1e-6,
                OrdinaryKriging::with_options(&xs, &ys, &zs, FitOptions::new(kind), &opts).unwrap(),
            ));
        }
        for (tol, ok) in models {
            assert_eq!(ok.neighbors(), Some(k));
            let p = ok.predict_grid(&grid);
            let (pm, pv) = ok.predict_points(&xs, &ys).unwrap();
            let label = format!("case {i} ({model}, k {k}, fitted {fitted})");
            assert_case_close(c, &p.mean, &p.variance, &pm, &pv, tol, &label);
        }
    }
}

/// Universal kriging (the prior issue, item 1): PyKrige 1.7.3's
/// `UniversalKriging` with specified drift terms (1 or 2) and the regional
/// linear drift, every model given, matched to 1e-9 on a grid and at the
/// samples, with exact and inexact values; fitted to the values as
/// PyKrige fits (spherical, linear), our fit krigs within 1e-6 (fixtures:
/// scripts/fixtures/pykrige_universal.py).
#[test]
fn universal_kriging_agrees_with_pykrige() {
    use ipp_geostat::{UniversalKriging, UniversalOptions};
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pykrige_universal.json");
    let all: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let cases = all["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 54);
    let grid = Grid::cells(20, 16);
    let arrays =
        |v: &Value| -> Vec<Vec<f64>> { v.as_array().unwrap().iter().map(floats).collect() };
    for (i, c) in cases.iter().enumerate() {
        let model = c["model"].as_str().unwrap();
        let opts = UniversalOptions {
            regional_linear: c["regional_linear"].as_bool().unwrap(),
            exact_values: c["exact_values"].as_bool().unwrap(),
            fit_to_values: true,
        };
        let (xs, ys, zs) = (floats(&c["xs"]), floats(&c["ys"]), floats(&c["zs"]));
        let ds = arrays(&c["drift_samples"]);
        let dg = arrays(&c["drift_grid"]);
        let ds: Vec<&[f64]> = ds.iter().map(Vec::as_slice).collect();
        let dg: Vec<&[f64]> = dg.iter().map(Vec::as_slice).collect();
        let theirs = variogram_from_list(model, &floats(&c["variogram"]));
        let fitted = c["fitted"].as_bool().unwrap();
        let mut models = vec![(
            1e-9,
            UniversalKriging::new(&xs, &ys, &zs, &ds, theirs, &opts).unwrap(),
        )];
        if fitted {
            let kind: ModelKind = model.parse().unwrap();
            models.push((
                1e-6,
                UniversalKriging::new(&xs, &ys, &zs, &ds, FitOptions::new(kind), &opts).unwrap(),
            ));
        }
        for (tol, uk) in models {
            let p = uk.predict_grid(&grid, &dg).unwrap();
            let (pm, pv) = uk.predict_points(&xs, &ys, &ds).unwrap();
            let label = format!(
                "case {i} ({model}, {} terms, linear {}, fitted {fitted})",
                c["terms"], c["regional_linear"]
            );
            assert_case_close(c, &p.mean, &p.variance, &pm, &pv, tol, &label);
        }
    }
}
