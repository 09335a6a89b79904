//! `ipp krige` and `ipp bench krige`.

use std::path::Path;
use std::process::Output;

use crate::common::{ipp, root, tmpdir};

fn krige(input: &Path, output: &Path) -> Output {
    ipp(&[
        "krige",
        "--input",
        input.to_str().unwrap(),
        "--output",
        output.to_str().unwrap(),
    ])
}

#[test]
fn krige_reproduces_the_pykrige_fixture_it_ships() {
    let input = root().join("datasets/examples/episode15.json");
    let tmp = tmpdir("ok");
    let out = tmp.join("out.json");
    let r = krige(&input, &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let got: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let want: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            root().join("crates/geostat/tests/fixtures/pykrige/07_episode15.output.json"),
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(got["variogram_source"], "fitted");
    assert_eq!(got["grid"]["nx"], 32);
    for key in ["mean", "variance"] {
        let g = got[key].as_array().unwrap();
        let w = want[key].as_array().unwrap();
        assert_eq!(g.len(), 1024);
        let d = g
            .iter()
            .zip(w)
            .map(|(a, b)| (a.as_f64().unwrap() - b.as_f64().unwrap()).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-6, "{key} differs by {d}");
    }
    for key in ["lags", "semivariance"] {
        assert_eq!(
            got[key].as_array().unwrap().len(),
            want[key].as_array().unwrap().len()
        );
    }
}

#[test]
fn krige_given_variogram_and_grid() {
    let dir = tmpdir("given");
    let input = dir.join("in.json");
    std::fs::write(
        &input,
        r#"{"xs":[1,5,9],"ys":[2,8,3],"zs":[20.0,21.0,19.5],"model":"linear",
            "variogram":{"slope":0.1,"nugget":0.0},"grid":{"nx":4,"ny":3}}"#,
    )
    .unwrap();
    let out = dir.join("out.json");
    let r = krige(&input, &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let got: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(got["variogram_source"], "given");
    assert_eq!(got["variogram"]["slope"], 0.1);
    assert_eq!(got["mean"].as_array().unwrap().len(), 12);
}

/// Every bad input exits with status 2 and one line naming the file and the
/// field; the output file is never created.
#[test]
fn bad_inputs_exit_2_with_one_line() {
    let dir = tmpdir("bad");
    let cases: &[(&str, &str, &str)] = &[
        ("malformed", r#"{"xs": [1, 2"#, "malformed JSON"),
        (
            "not_number",
            r#"{"xs":[1,"a",3],"ys":[1,2,3],"zs":[1,2,3]}"#,
            "xs[1]",
        ),
        (
            "mismatch",
            r#"{"xs":[1,2,3],"ys":[1,2],"zs":[1,2,3]}"#,
            "lengths differ",
        ),
        ("missing", r#"{"xs":[1,2,3],"ys":[1,2,3]}"#, "zs"),
        (
            "huge_number",
            r#"{"xs":[1,2,1e999],"ys":[1,2,3],"zs":[1,2,3]}"#,
            "malformed JSON",
        ),
        (
            "unknown_model",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"model":"cubic"}"#,
            "model",
        ),
        (
            "bad_param",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"variogram":{"psill":-1,"range":3,"nugget":0}}"#,
            "psill",
        ),
        (
            "wrong_param",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"model":"linear","variogram":{"psill":1,"nugget":0}}"#,
            "variogram.psill",
        ),
        (
            "missing_param",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"variogram":{"psill":1,"nugget":0}}"#,
            "variogram.range",
        ),
        (
            "huge_grid",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"grid":{"nx":100000,"ny":100000}}"#,
            "above the limit",
        ),
        (
            "overflow_grid",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"grid":{"nx":18446744073709551615,"ny":3}}"#,
            "grid",
        ),
        (
            "zero_grid",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"grid":{"nx":0,"ny":3}}"#,
            "grid.nx",
        ),
        (
            "duplicate",
            r#"{"xs":[1,1,3],"ys":[2,2,3],"zs":[1,2,3]}"#,
            "share the location",
        ),
        (
            "too_few",
            r#"{"xs":[1],"ys":[2],"zs":[1]}"#,
            "too few points",
        ),
        (
            "unknown_key",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"extra":1}"#,
            "unknown field `extra`",
        ),
        ("not_object", r#"[1,2,3]"#, "expected a JSON object"),
        // Reliability, misleading messages: each says what is wrong.
        (
            "misleading_message_huge_coordinates",
            r#"{"xs":[1e300,2e300,3e300],"ys":[1,2,3],"zs":[1,2,3]}"#,
            "xs[0] is 1e300: coordinates must be at most 1e150",
        ),
        (
            "misleading_message_points_1e-300_apart",
            r#"{"xs":[0,1e-300,3],"ys":[0,0,3],"zs":[1,2,3]}"#,
            "they are 1e-300 apart, at most 1e-10",
        ),
        (
            "misleading_message_duplicate_keys",
            "{\"xs\":[1,2,3],\"ys\":[1,2,3],\n\"xs\":[4,5,6],\"zs\":[1,2,3]}",
            "duplicate field `xs` at line 2",
        ),
        (
            "misleading_message_singular_given_variogram",
            r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[1,2,3],"variogram":{"psill":0,"range":3,"nugget":0}}"#,
            "singular (at equation",
        ),
    ];
    for (name, text, needle) in cases {
        let input = dir.join(format!("{name}.json"));
        std::fs::write(&input, text).unwrap();
        let out = dir.join(format!("{name}.out.json"));
        let r = krige(&input, &out);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(input.to_str().unwrap()), "{name}: {err}");
        assert!(err.contains(needle), "{name}: expected {needle:?} in {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(!out.exists(), "{name}: output written");
    }
    // A missing input file.
    let r = krige(&dir.join("nope.json"), &dir.join("nope.out.json"));
    assert_eq!(r.status.code(), Some(2));
}

#[test]
fn constant_values_give_a_constant_map() {
    let dir = tmpdir("const");
    let input = dir.join("in.json");
    std::fs::write(&input, r#"{"xs":[1,2,3],"ys":[1,2,3],"zs":[20,20,20]}"#).unwrap();
    let out = dir.join("out.json");
    assert!(krige(&input, &out).status.success());
    let got: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert!(got["mean"].as_array().unwrap().iter().all(|v| v == 20.0));
    assert!(got["variance"].as_array().unwrap().iter().all(|v| v == 0.0));
}

#[test]
fn bench_prints_json_last_line() {
    let r = ipp(&["bench", "krige", "--points", "5", "--reps", "3"]);
    assert!(r.status.success());
    let text = String::from_utf8_lossy(&r.stdout);
    let last: serde_json::Value =
        serde_json::from_str(text.trim_end().lines().last().unwrap()).unwrap();
    assert_eq!(last["points"], 5);
    assert!(last["median_us"].as_f64().unwrap() > 0.0);
    let r = ipp(&["bench", "krige", "--points", "1", "--reps", "3"]);
    assert_eq!(r.status.code(), Some(2));
    let r = ipp(&[
        "bench",
        "krige",
        "--points",
        "200",
        "--neighbors",
        "8",
        "--grid",
        "40x30",
        "--reps",
        "2",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    let last: serde_json::Value =
        serde_json::from_str(text.trim_end().lines().last().unwrap()).unwrap();
    assert_eq!(last["neighbors"], 8);
    let r = ipp(&["bench", "krige", "--points", "20000"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--neighbors"));
    // Reliability: no panic on zero runs.
    let r = ipp(&["bench", "reward-ablation", "--runs", "0"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--runs"));
}

/// `ipp bench belief` (the belief issue's calibration table) on the
/// shipped dataset: a row per belief with its RMSE and calibration, the
/// same numbers for the same seed, and bad settings refused.
#[test]
fn bench_belief_reports_each_beliefs_calibration() {
    let args = ["bench", "belief", "--split", "blocked", "--all-random"];
    let r = ipp(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout).to_string();
    let rows: serde_json::Value =
        serde_json::from_str(text.trim_end().lines().last().unwrap()).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for row in rows {
        for key in [
            "rmse",
            "rmse_se",
            "z2_mean",
            "z2_median",
            "coverage90",
            "corr_sd_error",
        ] {
            assert!(row[key].as_f64().unwrap().is_finite(), "{row}");
        }
        let c = row["coverage90"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&c));
    }
    // The learned belief maps the fields better than ordinary kriging.
    assert!(rows[2]["rmse"].as_f64().unwrap() < rows[0]["rmse"].as_f64().unwrap());
    let again = ipp(&args);
    assert_eq!(
        String::from_utf8_lossy(&again.stdout),
        text,
        "a seed repeats it"
    );
    let r = ipp(&["bench", "belief", "--split", "weekly"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--split"));
    let r = ipp(&["bench", "belief", "--designs", "0"]);
    assert_eq!(r.status.code(), Some(2));
}

/// Outputs replace only regular files: `--output /dev/null` (and `dataset
/// show --png /dev/null`) are refused, and /dev/null stays a device.
#[cfg(unix)]
#[test]
fn outputs_never_replace_a_device_or_a_symlink() {
    use std::os::unix::fs::FileTypeExt as _;
    let input = root().join("datasets/examples/episode15.json");
    let r = krige(&input, Path::new("/dev/null"));
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("only replaces regular files"));
    let r = ipp(&["dataset", "show", "--instance", "0", "--png", "/dev/null"]);
    assert_ne!(r.status.code(), Some(0));
    let t = std::fs::symlink_metadata("/dev/null").unwrap().file_type();
    assert!(t.is_char_device(), "/dev/null is still a device");
    // A symlink at the output path is refused; its target is untouched.
    let dir = tmpdir("symlink");
    let victim = dir.join("victim.json");
    std::fs::write(&victim, "keep").unwrap();
    std::os::unix::fs::symlink(&victim, dir.join("out.json")).unwrap();
    let r = krige(&input, &dir.join("out.json"));
    assert_eq!(r.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
}

/// Reliability: global kriging is capped (10 000 points) and the input
/// file's size too.
#[test]
fn krige_refuses_too_many_points() {
    let dir = tmpdir("krigecap");
    let n = 10_001;
    let xs: Vec<String> = (0..n).map(|i| (i % 200).to_string()).collect();
    let ys: Vec<String> = (0..n).map(|i| (i / 200).to_string()).collect();
    let zs: Vec<String> = (0..n)
        .map(|i| (1.5 + (i as f64 * 0.1).sin()).to_string())
        .collect();
    let input = dir.join("big.json");
    let write = |extra: &str| {
        std::fs::write(
            &input,
            format!(
                "{{\"xs\": [{}], \"ys\": [{}], \"zs\": [{}]{extra}}}",
                xs.join(","),
                ys.join(","),
                zs.join(",")
            ),
        )
        .unwrap()
    };
    write("");
    let r = krige(&input, &dir.join("out.json"));
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("limit of 10000"), "{err}");
    assert!(
        err.contains("\"neighbors\""),
        "points at local kriging: {err}"
    );
    assert!(!dir.join("out.json").exists());
    // Local kriging takes them (given a variogram, as a user past the cap
    // would; a fit visits all 50 million pairs).
    write(
        r#", "neighbors": 12, "variogram": {"psill": 1, "range": 30, "nugget": 0.01}, "grid": {"nx": 40, "ny": 30}"#,
    );
    let r = krige(&input, &dir.join("out.json"));
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let got: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("out.json")).unwrap()).unwrap();
    assert_eq!(got["neighbors"], 12);
    assert_eq!(got["mean"].as_array().unwrap().len(), 1200);
}

/// The case of a generated fixture (`crates/geostat/tests/fixtures/FILE`)
/// that `pick` selects.
fn fixture_case(file: &str, pick: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let path = root().join("crates/geostat/tests/fixtures").join(file);
    let all: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    all["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| pick(c))
        .unwrap()
        .clone()
}

/// `ipp krige`'s output `got` has the fixture case's grid mean and variance
/// to 1e-9 (relative to magnitudes above 1).
fn assert_grid_matches(got: &serde_json::Value, case: &serde_json::Value) {
    for (key, want) in [("mean", "grid_mean"), ("variance", "grid_variance")] {
        let g = got[key].as_array().unwrap();
        let w = case[want].as_array().unwrap();
        assert_eq!(g.len(), w.len());
        for (a, b) in g.iter().zip(w) {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "{key}: {a} vs {b}"
            );
        }
    }
}

/// The kriging issue, items 2 and 6: `ipp krige` with `"neighbors"` gives
/// PyKrige's `n_closest_points` numbers (a case of
/// crates/geostat/tests/fixtures/pykrige_local.json); a bad k is refused.
#[test]
fn krige_takes_neighbors() {
    let case = fixture_case("pykrige_local.json", |c| {
        c["model"] == "gaussian" && c["k"] == 12 && c["n"] == 150
    });
    let p = &case["variogram"];
    let input = serde_json::json!({
        "xs": case["xs"], "ys": case["ys"], "zs": case["zs"],
        "model": "gaussian",
        "variogram": {"psill": p[0], "range": p[1], "nugget": p[2]},
        "neighbors": 12,
        "grid": {"nx": 30, "ny": 25},
    });
    let dir = tmpdir("krigelocal");
    let (inp, out) = (dir.join("in.json"), dir.join("out.json"));
    std::fs::write(&inp, input.to_string()).unwrap();
    let r = krige(&inp, &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let got: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_grid_matches(&got, &case);
    for bad in ["0", "-3", "2.5", "\"20\""] {
        let text = format!(r#"{{"xs":[1,2,3],"ys":[1,2,4],"zs":[1,2,3],"neighbors":{bad}}}"#);
        std::fs::write(&inp, text).unwrap();
        let r = krige(&inp, &out);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("field `neighbors`"), "{bad}: {err}");
    }
}

/// The kriging issue, item 6: `ipp krige` takes anisotropy, exact_values
/// and a grid from axes, and gives PyKrige's numbers for them (a case of
/// crates/geostat/tests/fixtures/pykrige_options.json).
#[test]
fn krige_takes_anisotropy_exact_values_and_axes() {
    let case = fixture_case("pykrige_options.json", |c| {
        c["model"] == "exponential"
            && c["scaling"] == 1.8
            && c["exact_values"] == false
            && c["fitted"] == false
    });
    let p = &case["variogram"];
    let input = serde_json::json!({
        "xs": case["xs"], "ys": case["ys"], "zs": case["zs"],
        "model": "exponential",
        "variogram": {"psill": p[0], "range": p[1], "nugget": p[2]},
        "anisotropy": {"scaling": case["scaling"], "angle": case["angle"]},
        "exact_values": false,
        "grid": {"x": (0..24).map(f64::from).collect::<Vec<_>>(), "y": (0..20).map(f64::from).collect::<Vec<_>>()},
    });
    let dir = tmpdir("krigeopts");
    let (inp, out) = (dir.join("in.json"), dir.join("out.json"));
    std::fs::write(&inp, input.to_string()).unwrap();
    let r = krige(&inp, &out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let got: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(
        (got["grid"]["nx"].as_u64(), got["grid"]["ny"].as_u64()),
        (Some(24), Some(20))
    );
    assert_grid_matches(&got, &case);
    for (name, extra, needle) in [
        ("scaling", r#""anisotropy":{"scaling":-1}"#, "anisotropy"),
        ("angle_key", r#""anisotropy":{"tilt":3}"#, "anisotropy.tilt"),
        ("exact", r#""exact_values":"yes""#, "exact_values"),
        (
            "uneven",
            r#""grid":{"x":[0,1,3],"y":[0,1]}"#,
            "equally spaced",
        ),
        ("mixed", r#""grid":{"x":[0,1],"nx":3}"#, "grid.nx"),
    ] {
        let text = format!(r#"{{"xs":[1,2,3],"ys":[1,2,4],"zs":[1,2,3],{extra}}}"#);
        std::fs::write(&inp, text).unwrap();
        let r = krige(&inp, &dir.join(format!("{name}.json")));
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
    }
}
