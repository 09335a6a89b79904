//! `ipp dataset build | show | synth`.

use std::path::Path;

use crate::common::{ipp, ok, root, tmpdir};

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
    let tmp = tmpdir("show");
    let png = tmp.join("f.png");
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
    // Reliability, misleading messages: an unknown extension gave a Debug
    // dump of the image library's error (`ImageError(Unsupported(...))`)
    // after the work; a missing folder exited 1.
    for (png, needle) in [
        (tmp.join("f.bmpz"), "expected a file name ending in .png"),
        (tmp.join("no/f.png"), "does not exist"),
    ] {
        let r = ipp(&[
            "dataset",
            "show",
            "--instance",
            "7",
            "--png",
            png.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{err}");
        assert!(err.contains(needle) && !err.contains("Error("), "{err}");
        assert!(r.stdout.is_empty());
    }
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
        (
            "holdout_too_many",
            format!("holdout = {{ motes = 45, seed = 1 }}\n{good}"),
            "holdout: motes = 45: expected 1 to 40",
        ),
        (
            "holdout_unknown_mote",
            format!("holdout = {{ ids = [3, 99] }}\n{good}"),
            "holdout: ids: mote 99 is not among the source's motes",
        ),
        (
            "holdout_both",
            format!("holdout = {{ ids = [3], motes = 2, seed = 1 }}\n{good}"),
            "holdout: expected { motes = K, seed = S } or { ids = [..] }",
        ),
        // Reliability: a grid beyond the cap, refused before any work.
        (
            "huge_grid",
            good.replace("nx = 32", "nx = 100000"),
            "at most 65536 cells",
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

/// Reliability: `dataset synth` refuses zero fields and sizes beyond the cap.
#[test]
fn synth_sizes_are_bounded() {
    let dir = tmpdir("synthcap");
    let good = std::fs::read_to_string(root().join("configs/dataset/synth.toml")).unwrap();
    for (name, text, want) in [
        ("zero", good.replace("n = 240", "n = 0"), "n = 0"),
        (
            "huge",
            good.replace("n = 240", "n = 1000000000"),
            "n = 1000000000",
        ),
    ] {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(&cfg, text).unwrap();
        let out = dir.join(name);
        let r = ipp(&[
            "dataset",
            "synth",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(want), "{name}: {err}");
        assert!(!out.exists(), "{name}");
    }
}

/// Reliability: the builder's default `--out` was the shipped dataset
/// folder, which it overwrote. `--out` is now required.
#[test]
fn dataset_build_has_no_default_out() {
    let r = ipp(&[
        "dataset",
        "build",
        "--config",
        "configs/dataset/intel-lab.toml",
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("--out"), "{err}");
}

/// The belief issue's scale case, small: a synthetic grid above the dense
/// limit (drawn by circulant embedding), its learned belief held low rank
/// by default, and `ipp bench design` on it.
#[test]
fn a_grid_above_the_dense_limit_synthesises_and_plans_low_rank() {
    let dir = tmpdir("synth80");
    let good = std::fs::read_to_string(root().join("configs/dataset/synth-128.toml")).unwrap();
    let text = good
        .replace("n = 220", "n = 40")
        .replace("nx = 128", "nx = 80")
        .replace("ny = 128", "ny = 80")
        .replace("n_train = 200", "n_train = 30");
    let cfg = dir.join("synth80.toml");
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("synth80");
    ok(&[
        "dataset",
        "synth",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let values = read_npy_f64(&out.join("temperature.npy"));
    assert_eq!(values.len(), 40 * 6400);
    // The fields' variance per cell, pooled: the sill (2), within sampling.
    let var: f64 = (0..6400)
        .map(|c| {
            let m = (0..40).map(|k| values[k * 6400 + c]).sum::<f64>() / 40.0;
            (0..40)
                .map(|k| (values[k * 6400 + c] - m).powi(2))
                .sum::<f64>()
                / 39.0
        })
        .sum::<f64>()
        / 6400.0;
    assert!((1.0..3.0).contains(&var), "pooled variance {var}");
    let lines = ok(&[
        "bench",
        "design",
        "--dataset",
        out.to_str().unwrap(),
        "--reps",
        "1",
    ]);
    let json: serde_json::Value = serde_json::from_str(lines.lines().last().unwrap()).unwrap();
    assert_eq!(json["storage"], "low-rank");
    assert_eq!(json["nx"], 80);
    let rmse = json["rmse"].as_f64().unwrap();
    assert!(rmse.is_finite() && rmse < 2f64.sqrt(), "RMSE {rmse}");
    let r = ipp(&["bench", "design", "--storage", "sparse"]);
    assert!(!r.status.success());
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("--storage sparse: expected dense or low-rank")
    );
}

/// The held-out motes issue: a dataset built with motes held out keeps
/// their readings (checksummed) and positions, its grids come from the
/// other motes, and an evaluation on it scores every map at the held-out
/// motes (motes.csv with the floor, motes_episodes.csv, ipp compare);
/// the shipped dataset and its evaluations have none of it.
#[test]
fn a_holdout_dataset_scores_maps_at_its_held_out_motes() {
    let dir = tmpdir("holdout");
    let out = dir.join("ds");
    ok(&[
        "dataset",
        "build",
        "--config",
        "configs/dataset/intel-lab-holdout.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("meta.json")).unwrap()).unwrap();
    let ids = meta["holdout"]["ids"].as_array().unwrap();
    assert_eq!(ids.len(), 10);
    assert_eq!(meta["holdout"]["positions"].as_array().unwrap().len(), 10);
    assert_eq!(meta["sensors"].as_array().unwrap().len(), 40);
    let readings = read_npy_f64(&out.join("holdout_temperature.npy"));
    assert_eq!(readings.len(), 240 * 10);
    assert!(meta["checksums"]["holdout_humidity.npy"].is_string());
    // The grids are not the shipped ones (40 motes, not 50).
    let grids = read_npy_f64(&out.join("temperature.npy"));
    let shipped = read_npy_f64(&root().join("datasets/intel-lab/temperature.npy"));
    assert_eq!(grids.len(), shipped.len());
    assert!(
        grids
            .iter()
            .zip(&shipped)
            .any(|(a, b)| (a - b).abs() > 1e-3)
    );
    // An evaluation on it: both RMSEs per method, and the floor.
    let cfg = dir.join("eval.toml");
    let methods = "[[method]]\nname = \"GS\"\nkind = \"gs\"\n[[method]]\nname = \"LS-2\"\nkind = \"ls\"\nr = 2\n";
    std::fs::write(
        &cfg,
        format!(
            "dataset = \"{}\"\nfields = \"test\"\nlimit = 5\nruns = 2\nseed = 1\nreferences = [\"GS\"]\n{methods}",
            out.display()
        ),
    )
    .unwrap();
    let res = dir.join("res");
    ok(&[
        "eval",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        res.to_str().unwrap(),
    ]);
    let motes = std::fs::read_to_string(res.join("motes.csv")).unwrap();
    let lines: Vec<&str> = motes.lines().collect();
    assert_eq!(
        lines[0],
        "method,fields,rmse_mean,rmse_se,mote_rmse_mean,mote_rmse_se,p_mote_rmse_vs_GS"
    );
    assert_eq!(lines.len(), 4, "{motes}");
    assert!(lines[3].starts_with("Truth grid (floor),5,0,0,"), "{motes}");
    let num = |line: &str, k: usize| line.split(',').nth(k).unwrap().parse::<f64>().unwrap();
    let floor = num(lines[3], 4);
    assert!(floor > 0.1 && floor < 3.0, "floor {floor}");
    for l in &lines[1..3] {
        let m = num(l, 4);
        assert!(m.is_finite() && m > 0.0, "{l}");
    }
    // The grid RMSE here is summary.csv's.
    let summary = std::fs::read_to_string(res.join("summary.csv")).unwrap();
    let gs_summary = summary.lines().find(|l| l.starts_with("GS,")).unwrap();
    assert_eq!(num(gs_summary, 3), num(lines[1], 2));
    let episodes = std::fs::read_to_string(res.join("motes_episodes.csv")).unwrap();
    assert_eq!(episodes.lines().count(), 1 + 2 * 5 * 2);
    // ipp compare pairs the held-out scores too.
    let a = format!("{}:GS", res.display());
    let b = format!("{}:LS-2", res.display());
    let cmp = ok(&["compare", &a, &b]);
    let json: serde_json::Value = serde_json::from_str(cmp.lines().last().unwrap()).unwrap();
    assert!(json["p_mote_rmse"].as_f64().is_some(), "{cmp}");
    assert!(cmp.contains("at the held-out motes"), "{cmp}");
    // A tampered holdout file is refused on load.
    let file = out.join("holdout_temperature.npy");
    let mut bytes = std::fs::read(&file).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&file, bytes).unwrap();
    let r = ipp(&[
        "eval",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        dir.join("res2").to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("holdout_temperature.npy"));
    // The shipped dataset has no held-out motes: no motes tables.
    let plain = dir.join("plain.toml");
    std::fs::write(
        &plain,
        std::fs::read_to_string(&cfg).unwrap().replace(
            &out.display().to_string(),
            &root().join("datasets/intel-lab").display().to_string(),
        ),
    )
    .unwrap();
    let res3 = dir.join("res3");
    ok(&[
        "eval",
        "--config",
        plain.to_str().unwrap(),
        "--out",
        res3.to_str().unwrap(),
    ]);
    assert!(!res3.join("motes.csv").exists());
    assert!(!res3.join("motes_episodes.csv").exists());
}
