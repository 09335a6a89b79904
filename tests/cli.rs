//! End-to-end tests of the `ipp` binary.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn ipp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ipp"))
        .current_dir(root())
        .args(args)
        .output()
        .expect("run ipp")
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ipp-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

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
    let out = tmpdir("ok").join("out.json");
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
}

fn read_npy_f64(path: &Path) -> Vec<f64> {
    let bytes = std::fs::read(path).unwrap();
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[10 + header_len..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// The shipped Intel Lab fields are what the builder makes: two rebuilds
/// are byte-identical, and both agree with the committed files to 1e-12.
#[test]
fn dataset_build_is_reproducible_and_matches_the_shipped_fields() {
    let dir = tmpdir("build");
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let r = ipp(&[
            "dataset",
            "build",
            "--config",
            "configs/dataset/intel-lab.toml",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    for f in ["temperature.npy", "humidity.npy", "meta.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs between rebuilds"
        );
    }
    for f in ["temperature.npy", "humidity.npy"] {
        let built = read_npy_f64(&a.join(f));
        let shipped = read_npy_f64(&root().join("datasets/intel-lab").join(f));
        assert_eq!(built.len(), 240 * 32 * 32);
        let d = built
            .iter()
            .zip(&shipped)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            d <= 1e-12,
            "{f}: rebuilt differs from the shipped file by {d}"
        );
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["train"].as_array().unwrap().len(), 120);
    assert_eq!(
        meta["blocked_split"]["train"].as_array().unwrap().len(),
        120
    );
    assert_eq!(meta["mapping"]["inferred"], true);
    assert_eq!(meta["sensors"].as_array().unwrap().len(), 50);
}

#[test]
fn dataset_show_prints_stats_and_draws_a_png() {
    let png = tmpdir("show").join("f.png");
    let r = ipp(&[
        "dataset",
        "show",
        "--instance",
        "7",
        "--png",
        png.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out = String::from_utf8_lossy(&r.stdout);
    assert!(
        out.contains("temperature: min") && out.contains("humidity: min"),
        "{out}"
    );
    assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let r = ipp(&["dataset", "show", "--instance", "240"]);
    assert_eq!(r.status.code(), Some(2));
}

#[test]
fn dataset_synth_and_raw_log_builds() {
    let dir = tmpdir("synth");
    let out = dir.join("synth");
    let r = ipp(&[
        "dataset",
        "synth",
        "--config",
        "configs/dataset/synth.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(read_npy_f64(&out.join("temperature.npy")).len(), 240 * 1024);
    // A raw log in the Intel Lab format, with dirt.
    std::fs::write(
        dir.join("locs.txt"),
        "1 0.5 1\n2 10.5 1\n3 0.5 11\n4 10.5 11\n5 5 6\n",
    )
    .unwrap();
    let mut log = String::new();
    for w in 0..6 {
        for mote in 1..=4 {
            let t = 20.0 + mote as f64 * 0.7 + w as f64 * 0.3;
            log += &format!(
                "2004-03-01 {:02}:{:02}:10.5 {w} {mote} {t} 40.0 97.5 2.6\n",
                w / 2,
                (w % 2) * 30 + 5
            );
        }
    }
    log += "2004-03-01 00:06:00 1 5\n2004-03-01 00:07:00 1 77 20.0 40.0 1 2\n2004-03-01 00:08:00 1 2 130.0 40.0 1 2\n";
    std::fs::write(dir.join("data.txt"), log).unwrap();
    let cfg = dir.join("raw.toml");
    std::fs::write(
        &cfg,
        format!(
            "[source]\nkind = \"raw\"\nlog = \"{}\"\nmote_locations = \"{}\"\n[grid]\nnx = 8\nny = 8\n[split]\nseed = 1\nn_train = 3\n",
            dir.join("data.txt").display(),
            dir.join("locs.txt").display()
        ),
    )
    .unwrap();
    let out = dir.join("raw");
    let r = ipp(&[
        "dataset",
        "build",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["n_instances"], 6);
    assert_eq!(
        meta["mapping"]["kept_motes"],
        serde_json::json!([1, 2, 3, 4])
    );
    assert_eq!(meta["mapping"]["skipped_lines"], 3);
}

/// Bad configs exit 2 with one line naming the file (and line); the output
/// folder is not created.
#[test]
fn bad_dataset_configs_exit_2() {
    let dir = tmpdir("badcfg");
    let good = std::fs::read_to_string(root().join("configs/dataset/intel-lab.toml")).unwrap();
    let cases = [
        (
            "unknown_key",
            good.replace("[grid]", "[grid]\ncolour = 3"),
            "unknown field `colour`",
        ),
        (
            "bad_kind",
            good.replace("kind = \"processed\"", "kind = \"cooked\""),
            "unknown variant",
        ),
        (
            "bad_mote",
            good.replace("[16, 17, 21, 44]", "[16, 17, 21, 99]"),
            "dropped mote 99",
        ),
        (
            "wrong_rows",
            good.replace("[16, 17, 21, 44]", "[16, 17, 21]"),
            "50 data rows",
        ),
        (
            "missing_dir",
            good.replace("dir = \"datasets/intel-lab/raw\"", "dir = \"nowhere\""),
            "nowhere",
        ),
    ];
    for (name, text, needle) in cases {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(&cfg, text).unwrap();
        let out = dir.join(format!("{name}-out"));
        let r = ipp(&[
            "dataset",
            "build",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(needle), "{name}: expected {needle:?} in {err}");
        assert!(!out.exists(), "{name}: output created");
    }
    let synth = std::fs::read_to_string(root().join("configs/dataset/synth.toml")).unwrap();
    let cfg = dir.join("synth_linear.toml");
    std::fs::write(
        &cfg,
        synth.replace("model = \"spherical\"", "model = \"linear\""),
    )
    .unwrap();
    let r = ipp(&[
        "dataset",
        "synth",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        dir.join("s").to_str().unwrap(),
    ]);
    assert_eq!(
        r.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
}

fn small_eval_config(dir: &Path, name: &str, methods: &str) -> PathBuf {
    let cfg = dir.join(format!("{name}.toml"));
    let text = format!(
        "dataset = \"{}\"\nfields = \"test\"\nlimit = 6\nruns = 2\nseed = 5\n{methods}",
        root().join("datasets/intel-lab").display()
    );
    std::fs::write(&cfg, text).unwrap();
    cfg
}

const METHODS: &str = "[[method]]\nname = \"GS\"\nkind = \"gs\"\n[[method]]\nname = \"LS-1\"\nkind = \"ls\"\nr = 1\n[[method]]\nname = \"GS-TSP\"\nkind = \"gs-tsp\"\n[[method]]\nname = \"Rand\"\nkind = \"rand\"\n";

/// Same config and seed: byte-identical outputs with 1 and 2 threads; and
/// adding a method never changes another method's rows.
#[test]
fn eval_is_deterministic_across_threads_and_methods() {
    let dir = tmpdir("eval");
    let cfg = small_eval_config(&dir, "small", METHODS);
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.join(format!("out{threads}"));
        let r = Command::new(env!("CARGO_BIN_EXE_ipp"))
            .current_dir(root())
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "eval",
                "--config",
                cfg.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        outs.push(out);
    }
    for f in [
        "steps.csv",
        "summary.csv",
        "summary.md",
        "curves.csv",
        "ls_wins.csv",
        "gstsp.csv",
        "fig2_paths.png",
        "fig3_curves.png",
        "fig3_final.png",
        "fig4a_tradeoff.png",
    ] {
        let a = std::fs::read(outs[0].join(f)).unwrap();
        assert!(!a.is_empty(), "{f} empty");
        assert_eq!(
            a,
            std::fs::read(outs[1].join(f)).unwrap(),
            "{f} differs between 1 and 2 threads"
        );
    }
    let steps = std::fs::read_to_string(outs[0].join("steps.csv")).unwrap();
    assert_eq!(steps.lines().count(), 1 + 4 * 6 * 2 * 15);
    // LS-1 alone gives the same LS-1 rows.
    let only = small_eval_config(
        &dir,
        "only",
        "references = [\"LS-1\"]\n[[method]]\nname = \"LS-1\"\nkind = \"ls\"\nr = 1\n",
    );
    let out = dir.join("only");
    let r = ipp(&[
        "eval",
        "--config",
        only.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let ls = |t: &str| {
        t.lines()
            .filter(|l| l.starts_with("LS-1,"))
            .map(String::from)
            .collect::<Vec<_>>()
    };
    assert_eq!(
        ls(&steps),
        ls(&std::fs::read_to_string(out.join("steps.csv")).unwrap())
    );
    // The summary has the reference columns.
    let summary = std::fs::read_to_string(outs[0].join("summary.csv")).unwrap();
    assert!(summary.starts_with("method,fields,runs,rmse_mean,rmse_std,distance_mean,distance_std,p_rmse_vs_GS,p_distance_vs_GS"));
}

#[test]
fn bad_eval_configs_exit_2() {
    let dir = tmpdir("evalbad");
    let cases = [
        (
            "unknown",
            format!("colour = 1\n{METHODS}"),
            "unknown field `colour`",
        ),
        (
            "kind",
            "[[method]]\nname = \"X\"\nkind = \"magic\"\n".to_string(),
            "kind \"magic\"",
        ),
        (
            "ref",
            format!("references = [\"Nope\"]\n{METHODS}"),
            "no method named \"Nope\"",
        ),
        (
            "r",
            "[[method]]\nname = \"GS\"\nkind = \"gs\"\nr = 2\n".to_string(),
            "`r` does not apply",
        ),
    ];
    for (name, methods, needle) in cases {
        let cfg = small_eval_config(&dir, name, &methods);
        let out = dir.join(format!("{name}-out"));
        let r = ipp(&[
            "eval",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: {err}");
        assert!(err.contains(needle), "{name}: expected {needle:?} in {err}");
        assert!(!out.exists(), "{name}");
    }
}

/// A tiny training config (two 2-filter convolutions, 96 steps).
fn tiny_train_config(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(
        &p,
        format!(
            "dataset = \"datasets/intel-lab\"\nactions = [2, 1]\nvalidation_fields = 2\n\
             validate_every = 24\ncheckpoint_every = 36\n{extra}\n[network]\nconv = [2, 2]\n\
             scalar_width = 2\nhidden = 8\n[dqn]\ntotal_timesteps = 96\nlearning_starts = 20\n\
             buffer_size = 1000\nlearning_rate = 0.01\nseed = 5\n"
        ),
    )
    .unwrap();
    p
}

fn first_test_field() -> u64 {
    let meta: serde_json::Value =
        serde_json::from_str(&read(&root().join("datasets/intel-lab/meta.json"))).unwrap();
    meta["test"][0].as_u64().unwrap()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn train_writes_logs_checkpoints_and_a_model_and_resumes_bit_identically() {
    let dir = tmpdir("train");
    let cfg = tiny_train_config(&dir, "");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let r = ipp(&["train", "--config", &s(&cfg), "--out", &s(&a)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let csv = read(&a.join("train.csv"));
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(
        rows[0],
        "episode,timesteps,reward,final_rmse,final_distance,epsilon,loss"
    );
    assert_eq!(rows.len(), 1 + 8, "96 steps = 8 episodes of 12 decisions");
    for row in &rows[1..] {
        let v: Vec<f64> = row.split(',').map(|x| x.parse().unwrap()).collect();
        assert!(v[2].is_finite() && v[3] > 0.0 && v[4] > 0.0, "{row}");
    }
    assert!(rows.last().unwrap().split(',').nth(6).unwrap() != "NaN");
    assert_eq!(read(&a.join("validation.csv")).lines().count(), 1 + 4);
    assert!(a.join("model.bpk").is_file() && a.join("model.json").is_file());
    assert_eq!(read(&a.join("latest")).trim(), "ckpt-000000000096");

    // A new run never overwrites an existing one.
    let r = ipp(&["train", "--config", &s(&cfg), "--out", &s(&a)]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--resume"));

    // Stopped by --until 40 (after episode 4, 48 steps) and resumed: the same files.
    let r = ipp(&[
        "train",
        "--config",
        &s(&cfg),
        "--out",
        &s(&b),
        "--until",
        "40",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(read(&b.join("train.csv")).lines().count(), 1 + 4);
    // A stopped run's weights so far, with their card.
    let card = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&read(&d.join("model.json"))).unwrap()
    };
    assert_eq!(card(&b)["timesteps"], 48);
    let early = std::fs::read(b.join("model.bpk")).unwrap();
    // --until at or below the checkpoint only exports its weights, and cuts
    // the log to the checkpoint (a run killed after it logged one more episode).
    let mut log = read(&b.join("train.csv"));
    log.push_str("4,60,0.1,0.5,100.0,0.5,0.01\n");
    std::fs::write(b.join("train.csv"), log).unwrap();
    let r = ipp(&["train", "--resume", &s(&b), "--until", "10"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stdout).contains("no training"));
    assert_eq!(read(&b.join("train.csv")).lines().count(), 1 + 4);
    assert_eq!(std::fs::read(b.join("model.bpk")).unwrap(), early);
    assert_eq!(card(&b)["timesteps"], 48);
    let r = ipp(&["train", "--resume", &s(&b)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for f in ["train.csv", "validation.csv"] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f}");
    }
    assert_eq!(
        std::fs::read(a.join("model.bpk")).unwrap(),
        std::fs::read(b.join("model.bpk")).unwrap()
    );
    assert!(read(&b.join("train.log")).contains("replay buffer restored (48 transitions)"));
    // The best validation's weights: the same in both runs, and its card
    // names the validation with the lowest final RMSE.
    for f in ["best_model.bpk", "best_model.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let val = read(&a.join("validation.csv"));
    let (best_t, _) = val
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse::<u64>().unwrap(), f[3].parse::<f64>().unwrap())
        })
        .fold(
            (0, f64::INFINITY),
            |acc, x| if x.1 < acc.1 { x } else { acc },
        );
    let best_card: serde_json::Value =
        serde_json::from_str(&read(&a.join("best_model.json"))).unwrap();
    assert_eq!(best_card["timesteps"], best_t);
    assert!(read(&b.join("train.log")).contains("best_model.bpk restored from the checkpoint"));

    // The trained policy is a method of `ipp eval`.
    let ev = dir.join("eval.toml");
    std::fs::write(
        &ev,
        format!(
            "dataset = \"datasets/intel-lab\"\nlimit = 3\nruns = 2\nseed = 0\nreferences = [\"LS-2\"]\n\
             figure1 = {{ method = \"RL-tiny\", field = {} }}\n\
             [cf_comparison]\npolicy = \"RL-tiny\"\nbaseline = \"CF-tiny\"\nruns = 3\n\
             [[method]]\nname = \"LS-2\"\nkind = \"ls\"\nr = 2\n\
             [[method]]\nname = \"CF-tiny\"\nkind = \"cf\"\npolicy = \"RL-tiny\"\n\
             [[method]]\nname = \"RL-tiny\"\nkind = \"rl\"\nweights = \"{}\"\n",
            first_test_field(),
            s(&a.join("model.bpk"))
        ),
    )
    .unwrap();
    let out = dir.join("ev");
    let r = ipp(&["eval", "--config", &s(&ev), "--out", &s(&out)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let summary = read(&out.join("summary.csv"));
    assert!(
        summary.lines().any(|l| l.starts_with("RL-tiny,")),
        "{summary}"
    );
    assert!(
        summary.lines().any(|l| l.starts_with("CF-tiny,")),
        "{summary}"
    );
    // Choices: 2 runs x 3 fields x 12 decisions per selector method.
    let choices = read(&out.join("choices.csv"));
    assert_eq!(
        choices
            .lines()
            .filter(|l| l.starts_with("RL-tiny,"))
            .count(),
        72
    );
    assert_eq!(
        choices
            .lines()
            .filter(|l| l.starts_with("CF-tiny,"))
            .count(),
        72
    );
    let first = read(&out.join("first_decision.csv"));
    let share = |m: &str, col: usize| -> f64 {
        first
            .lines()
            .filter(|l| l.starts_with(m))
            .map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap())
            .sum()
    };
    assert!((share("RL-tiny,", 2) - 1.0).abs() < 1e-12);
    assert!((share("RL-tiny,", 3) - 1.0).abs() < 1e-12);
    assert!(out.join("fig5_actions_rl-tiny.png").is_file());
    assert!(out.join("fig1_episode.png").is_file());
    let test = read(&out.join("cf_test.csv"));
    assert_eq!(test.lines().count(), 1 + 3, "{test}");
    assert_eq!(
        read(&out.join("cf_comparison.csv")).lines().count(),
        1 + 2 * 3
    );
    // Fig. 5 over the comparison's runs: 3 runs x 3 fields x 12 decisions.
    assert!(out.join("fig5_actions_rl-tiny_3runs.png").is_file());
    let cc = read(&out.join("cf_comparison/choices.csv"));
    assert_eq!(
        cc.lines().filter(|l| l.starts_with("RL-tiny,")).count(),
        108
    );
    assert!(out.join("cf_comparison/first_decision.csv").is_file());

    // A missing weights file or model card: exit 2 naming it.
    let bad = dir.join("bad_eval.toml");
    std::fs::write(
        &bad,
        read(&ev).replace(&s(&a.join("model.bpk")), &s(&dir.join("none.bpk"))),
    )
    .unwrap();
    let r = ipp(&["eval", "--config", &s(&bad)]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("none.json"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn train_resume_without_replay_says_the_buffer_is_empty() {
    let dir = tmpdir("train-noreplay");
    let cfg = tiny_train_config(&dir, "save_replay = false");
    let run = dir.join("run");
    let _ = std::fs::remove_dir_all(&run);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let r = ipp(&[
        "train",
        "--config",
        &s(&cfg),
        "--out",
        &s(&run),
        "--until",
        "30",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let r = ipp(&["train", "--resume", &s(&run)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("EMPTY buffer"));
    assert!(read(&run.join("train.log")).contains("EMPTY buffer"));
    assert_eq!(read(&run.join("train.csv")).lines().count(), 1 + 8);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_train_configs_exit_2() {
    let dir = tmpdir("train-bad");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    for (name, text, want) in [
        (
            "unknown",
            "actions = [2, 1]\n[dqn]\nlearnin_rate = 1.0\n",
            "learnin_rate",
        ),
        ("noactions", "actions = []\n", "actions"),
        ("gamma", "actions = [2, 1]\n[dqn]\ngamma = 2.0\n", "gamma"),
        (
            "val",
            "actions = [2, 1]\nvalidation_fields = 1000\n",
            "validation_fields",
        ),
        (
            "conv",
            "actions = [2, 1]\n[network]\nconv = [0]\n",
            "network.conv",
        ),
    ] {
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(&p, format!("dataset = \"datasets/intel-lab\"\n{text}")).unwrap();
        let r = ipp(&["train", "--config", &s(&p), "--out", &s(&dir.join(name))]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(want) && err.contains(&s(&p)), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
    }
    let r = ipp(&["train", "--resume", &s(&dir.join("nothing"))]);
    assert_eq!(r.status.code(), Some(2));
    let r = ipp(&["train"]);
    assert_eq!(r.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_readme_paper_config_runs_on_the_shipped_models() {
    // configs/paper.toml (the README's main command) on 2 test fields, 1 run:
    // every shipped model loads with its card and acts.
    let dir = tmpdir("paper");
    let text = read(&root().join("configs/paper.toml"))
        .replace("runs = 3\n", "runs = 1\nlimit = 2\n")
        .replace("runs = 10\n", "runs = 2\n");
    // Both cuts took (else this would run the whole comparison).
    assert!(text.contains("limit = 2\n") && text.contains("runs = 2\n"));
    let cfg = dir.join("paper.toml");
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("out");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let r = ipp(&["eval", "--config", &s(&cfg), "--out", &s(&out)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let summary = read(&out.join("summary.csv"));
    for m in ["GS", "LS-2", "RL-32", "RL-21", "RL-321", "CF-21"] {
        assert!(
            summary.lines().any(|l| l.starts_with(&format!("{m},"))),
            "{m}: {summary}"
        );
    }
    assert!(out.join("fig1_episode.png").is_file());
    assert_eq!(read(&out.join("cf_test.csv")).lines().count(), 1 + 3);
    for m in ["rl32", "rl21", "rl321"] {
        let size = std::fs::metadata(root().join(format!("models/{m}.bpk")))
            .unwrap()
            .len();
        assert!(size < 20 << 20, "models/{m}.bpk: {size} bytes");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The `.toml` files in a folder of the repository, as paths from its root.
fn toml_configs(dir: &str) -> Vec<String> {
    let mut configs = Vec::new();
    for e in std::fs::read_dir(root().join(dir)).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            configs.push(format!(
                "{dir}/{}",
                p.file_name().unwrap().to_str().unwrap()
            ));
        }
    }
    configs
}

#[test]
fn every_shipped_train_config_checks() {
    let mut configs = toml_configs("configs/rl");
    configs.extend(toml_configs("configs/rl/ablation"));
    assert!(configs.len() >= 3, "{configs:?}");
    for c in &configs {
        let r = ipp(&["train", "--config", c, "--check"]);
        assert!(
            r.status.success(),
            "{c}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        assert!(String::from_utf8_lossy(&r.stdout).contains(": ok"), "{c}");
    }
    // A bad one exits 2 naming the field, and --check writes nothing.
    let dir = tmpdir("check");
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "dataset = \"datasets/intel-lab\"\nactions = [2, 1]\n[dqn]\ngamma = 2.0\n",
    )
    .unwrap();
    let r = ipp(&["train", "--config", bad.to_str().unwrap(), "--check"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("gamma"));
    assert!(!root().join("runs/bad").exists());
    // An unknown backend, and one this build lacks, name the field.
    let good = std::fs::read_to_string(root().join("configs/rl/rl21.toml")).unwrap();
    std::fs::write(&bad, format!("backend = \"cuda\"\n{good}")).unwrap();
    let r = ipp(&["train", "--config", bad.to_str().unwrap(), "--check"]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("backend") && err.contains("libtorch"), "{err}");
    // Every LibTorch config checks in a `tch` build; any other build refuses
    // it naming the feature.
    let torch = toml_configs("configs/rl/libtorch");
    assert!(torch.len() >= 2, "{torch:?}");
    for c in &torch {
        let r = ipp(&["train", "--config", c, "--check"]);
        let err = String::from_utf8_lossy(&r.stderr);
        if cfg!(feature = "tch") {
            assert!(r.status.success(), "{c}: {err}");
        } else {
            assert_eq!(r.status.code(), Some(2), "{c}");
            assert!(
                err.contains("backend") && err.contains("--features tch"),
                "{c}: {err}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
