//! `ipp eval`.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{ipp, root, tmpdir};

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
            "unknown variant `magic`",
        ),
        (
            "ref",
            format!("references = [\"Nope\"]\n{METHODS}"),
            "no method named \"Nope\"",
        ),
        (
            "r",
            "[[method]]\nname = \"GS\"\nkind = \"gs\"\nr = 2\n".to_string(),
            "unknown field `r`",
        ),
        (
            // A key of another kind is refused, never ignored.
            "cf-solver",
            "[[method]]\nname = \"CF\"\nkind = \"cf\"\npolicy = \"X\"\nsolver = \"exact\"\n"
                .to_string(),
            "unknown field `solver`",
        ),
        // Reliability: a name that would write outside --out.
        (
            "name-escapes-out",
            "[[method]]\nname = \"../../x\"\nkind = \"gs\"\n".to_string(),
            "name must be non-empty",
        ),
        // Reliability: sizes beyond the limits, refused before any work.
        (
            "tsp-initial",
            "references = [\"T\"]\n[[method]]\nname = \"T\"\nkind = \"gs-tsp\"\ninitial = 1000000\n"
                .to_string(),
            "initial = 1000000",
        ),
        (
            "solver",
            "[[method]]\nname = \"T\"\nkind = \"gs-tsp\"\nsolver = \"fast\"\n".to_string(),
            "unknown variant `fast`",
        ),
        // Reliability, misleading messages: a third number in a seed pair
        // was dropped silently.
        (
            "misleading_message_seed_triple",
            format!("seeds = [[1, 1, 7], [2, 2], [3, 3]]\n{METHODS}"),
            "seeds[0] has 3 numbers, expected an [x, y] pair",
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

/// The headroom kinds: a CF frontier, truth oracles (marked as bounds) and
/// the belief rollout, with the headroom table and figure; a group row
/// (e.g. a policy's training seeds) averages its members field by field.
#[test]
fn headroom_methods_run_and_oracles_are_marked_as_bounds() {
    let dir = tmpdir("headroom");
    let methods = "references = [\"LS-2\"]\n[headroom]\nreference = \"LS-2\"\nfrontier = \"CF\"\n\
        [[headroom.group]]\nname = \"G\"\nmembers = [\"LS-2\", \"Mix\"]\nfigure = false\n\
        [[method]]\nname = \"LS-2\"\nkind = \"ls\"\nr = 2\n\
        [[method]]\nname = \"CF\"\nkind = \"cf-frontier\"\nactions = [2, 1]\np = [0, 0.5, 1]\n\
        [[method]]\nname = \"Mix\"\nkind = \"cf\"\nactions = [2, 1]\nprobabilities = [0.3, 0.7]\n\
        [[method]]\nname = \"O\"\nkind = \"oracle\"\nactions = [2, 1]\nlookahead = \"rollout\"\n\
        [[method]]\nname = \"BR\"\nkind = \"belief-rollout\"\nactions = [2, 1]\nsamples = 2\n";
    let cfg = small_eval_config(&dir, "headroom", methods);
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("limit = 6", "limit = 2")
        .replace("runs = 2", "runs = 1");
    std::fs::write(&cfg, text).unwrap();
    let out = dir.join("out");
    let r = ipp(&[
        "eval",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let h = std::fs::read_to_string(out.join("headroom.csv")).unwrap();
    let kinds: Vec<(&str, &str)> = h
        .lines()
        .skip(1)
        .map(|l| {
            let mut f = l.split(',');
            (f.next().unwrap(), f.next().unwrap())
        })
        .collect();
    assert_eq!(
        kinds,
        [
            ("LS-2", "fixed"),
            ("CF p=0", "frontier"),
            ("CF p=0.5", "frontier"),
            ("CF p=1", "frontier"),
            ("Mix", "mixture"),
            ("O", "bound"),
            ("BR", "adaptive"),
            ("G", "group"),
        ]
    );
    let col = |method: &str, name: &str| -> f64 {
        let head: Vec<&str> = h.lines().next().unwrap().split(',').collect();
        let k = head.iter().position(|c| *c == name).unwrap();
        let line = h
            .lines()
            .find(|l| l.starts_with(&format!("{method},")))
            .unwrap();
        line.split(',').nth(k).unwrap().parse().unwrap()
    };
    for c in ["rmse_mean", "distance_mean"] {
        let want = (col("LS-2", c) + col("Mix", c)) / 2.0;
        assert!((col("G", c) - want).abs() < 1e-12, "{c}: {h}");
    }
    let sd = (col("LS-2", "rmse_mean") - col("Mix", "rmse_mean")).abs() / 2f64.sqrt();
    assert!((col("G", "rmse_sd_members") - sd).abs() < 1e-12, "{h}");
    assert_eq!(col("G", "members"), 2.0);
    // Without groups, the tables have no group columns (as before groups).
    let plain_text = std::fs::read_to_string(&cfg).unwrap().replace(
        "[[headroom.group]]\nname = \"G\"\nmembers = [\"LS-2\", \"Mix\"]\nfigure = false\n",
        "",
    );
    assert!(!plain_text.contains("headroom.group"));
    let plain = dir.join("plain.toml");
    std::fs::write(&plain, plain_text).unwrap();
    let plain_out = dir.join("plain-out");
    let r = ipp(&[
        "eval",
        "--config",
        plain.to_str().unwrap(),
        "--out",
        plain_out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let p = std::fs::read_to_string(plain_out.join("headroom.csv")).unwrap();
    assert!(
        p.lines().next().unwrap().ends_with(",p_rmse_vs_frontier"),
        "{p}"
    );
    assert!(p.lines().all(|l| l.split(',').count() == 9), "{p}");
    // A group of a method that is not there is refused before any work.
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("\"Mix\"]", "\"Nope\"]");
    let bad_group = dir.join("bad-group.toml");
    std::fs::write(&bad_group, text).unwrap();
    let r = ipp(&["eval", "--config", bad_group.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("headroom: group 1 (\"G\"): members: no method named \"Nope\""),
        "{err}"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("| O (bound: reads the truth) |"), "{md}");
    assert!(!md.contains("BR (bound"));
    assert!(out.join("fig_headroom.png").is_file());
    // Either form of cf, never both.
    let bad = small_eval_config(
        &dir,
        "bad",
        "references = [\"C\"]\n[[method]]\nname = \"C\"\nkind = \"cf\"\npolicy = \"X\"\nactions = [2, 1]\n",
    );
    let r = ipp(&["eval", "--config", bad.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("either `policy` or `actions`"));
}

/// Reliability: sizes a user sets are bounded and checked before any work,
/// and budget or seed errors exit 2 naming the config (once).
#[test]
fn eval_limits_budget_and_seeds_are_checked_up_front() {
    let dir = tmpdir("evallimits");
    let data = root().join("datasets/intel-lab");
    for (name, head, want) in [
        (
            "runs-overflow",
            "runs = 18446744073709551615\n",
            "runs = 18446744073709551615, expected 1 to 1000",
        ),
        ("runs-huge", "runs = 1000000000\n", "expected 1 to 1000"),
        ("budget-huge", "runs = 1\nbudget = 1024\n", "budget = 1024"),
        ("budget-seeds", "runs = 1\nbudget = 3\n", "budget = 3"),
        (
            "seed-off-grid",
            "runs = 1\nseeds = [[1, 1], [40, 2]]\n",
            "seeds: [40, 2] is off the 32 x 32 grid",
        ),
        (
            "seed-twice",
            "runs = 1\nseeds = [[1, 1], [1, 1]]\n",
            "appears twice",
        ),
    ] {
        let cfg = dir.join(format!("{name}.toml"));
        std::fs::write(
            &cfg,
            format!(
                "dataset = \"{}\"\nseed = 0\n{head}{METHODS}",
                data.display()
            ),
        )
        .unwrap();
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
        assert!(
            err.contains(cfg.to_str().unwrap()) && err.contains(want),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked") && !out.exists(), "{name}: {err}");
    }
    // A model card whose network is not the environment's: exit 2, no panic.
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root().join("models/rl21.json")).unwrap())
            .unwrap();
    let mut bad = card.clone();
    bad["net"]["channels"] = 0.into();
    std::fs::copy(root().join("models/rl21.bpk"), dir.join("m.bpk")).unwrap();
    std::fs::write(dir.join("m.json"), bad.to_string()).unwrap();
    let cfg = dir.join("card.toml");
    std::fs::write(
        &cfg,
        format!(
            "dataset = \"{}\"\nseed = 0\nruns = 1\nlimit = 1\nreferences = [\"P\"]\n[[method]]\nname = \"P\"\nkind = \"rl\"\nweights = \"{}\"\n",
            data.display(),
            dir.join("m.bpk").display()
        ),
    )
    .unwrap();
    let r = ipp(&["eval", "--config", cfg.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("m.json") && err.contains("channels"), "{err}");
    // Reliability, no integrity checks: a card with swapped actions, and
    // weights with a flipped byte or garbage appended, loaded before.
    let mut swapped = card.clone();
    swapped["actions"] = serde_json::json!([1.0, 2.0]);
    std::fs::write(dir.join("m.json"), swapped.to_string()).unwrap();
    let r = ipp(&["eval", "--config", cfg.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("m.json") && err.contains("card_sha256 does not match"),
        "{err}"
    );
    std::fs::write(dir.join("m.json"), card.to_string()).unwrap();
    let weights = std::fs::read(root().join("models/rl21.bpk")).unwrap();
    let mut flipped = weights.clone();
    let at = flipped.len() / 2;
    flipped[at] ^= 0x10;
    let mut longer = weights.clone();
    longer.extend_from_slice(b"garbage");
    for bytes in [flipped, longer] {
        std::fs::write(dir.join("m.bpk"), &bytes).unwrap();
        let r = ipp(&["eval", "--config", cfg.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{err}");
        assert!(
            err.contains("m.bpk") && err.contains("weights_sha256"),
            "{err}"
        );
    }
}

/// Reliability: an output folder in use by another process is refused
/// (naming the holder); a lock left by a process that is gone is taken over.
#[test]
fn a_locked_output_folder_is_refused() {
    let dir = tmpdir("evallock");
    let cfg = small_eval_config(&dir, "lock", METHODS);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // This test process stands for another ipp holding the folder: it
    // holds the lock file's lock, as a live ipp does.
    std::fs::write(
        out.join(".ipp.lock"),
        format!("{} host ipp eval\n", std::process::id()),
    )
    .unwrap();
    let held = std::fs::File::open(out.join(".ipp.lock")).unwrap();
    held.try_lock().unwrap();
    let args = [
        "eval",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let r = ipp(&args);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("in use by process") && err.contains(out.to_str().unwrap()),
        "{err}"
    );
    assert!(!out.join("summary.csv").exists());
    // Gone (its lock released by the kernel): the lock file is taken over.
    drop(held);
    let r = ipp(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!out.join(".ipp.lock").exists(), "released");
}

/// Reliability, misleading messages: `--config /etc/passwd` echoed the
/// file's first line; a file that is not `.toml` is not quoted.
#[test]
fn misleading_message_a_config_that_is_not_toml_is_not_echoed() {
    let dir = tmpdir("notoml");
    let cfg = dir.join("passwd");
    std::fs::write(&cfg, "root:x:0:0:secret-line:/root:/bin/bash\n").unwrap();
    for args in [
        vec!["eval", "--config", cfg.to_str().unwrap(), "--out", "x"],
        vec!["train", "--config", cfg.to_str().unwrap(), "--check"],
    ] {
        let r = ipp(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{err}");
        assert!(!err.contains("secret-line"), "{err}");
        assert!(err.contains("expected a TOML config"), "{err}");
    }
}

/// Reliability: eval outputs are replaced as a whole (a file an earlier run
/// wrote and this one does not goes; nothing is left beside the folder),
/// and a folder that is not an earlier evaluation's is refused untouched.
#[test]
fn eval_outputs_replace_the_folder_whole() {
    let dir = tmpdir("evalswap");
    let cfg = small_eval_config(&dir, "swap", METHODS);
    let out = dir.join("out");
    let run = |out: &Path| {
        ipp(&[
            "eval",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    assert!(run(&out).status.success());
    let first = std::fs::read(out.join("summary.csv")).unwrap();
    std::fs::write(out.join("fig5_actions_gone.png"), "an earlier run's").unwrap();
    let r = run(&out);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!out.join("fig5_actions_gone.png").exists());
    assert_eq!(std::fs::read(out.join("summary.csv")).unwrap(), first);
    let beside: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(beside.is_empty(), "{beside:?}");
    let home = dir.join("home");
    std::fs::create_dir_all(&home).unwrap();
    std::fs::write(home.join("notes.txt"), "mine").unwrap();
    let r = run(&home);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no summary.csv, so ipp did not write it"),
        "{err}"
    );
    assert_eq!(std::fs::read_dir(&home).unwrap().count(), 1);
}

/// Reliability, late checks destroy earlier results: a bad `figure1`,
/// `figure_field` or `cf_comparison` was checked only after the tables were
/// written over a good folder. Now each exits 2 before any work and the
/// earlier results stay as they were.
#[test]
fn late_checks_never_destroy_earlier_results() {
    let dir = tmpdir("evallate");
    let out = dir.join("out");
    let good = small_eval_config(&dir, "good", METHODS);
    let run = |cfg: &Path| {
        ipp(&[
            "eval",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    assert!(run(&good).status.success());
    let before = std::fs::read(out.join("summary.csv")).unwrap();
    let names = |d: &Path| {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let listing = names(&out);
    for (name, head, needle) in [
        (
            "figure1",
            "figure1 = { method = \"Nope\", field = 0 }\n",
            "figure1",
        ),
        ("figure_field", "figure_field = 99999\n", "figure_field"),
        (
            "cf_comparison",
            "[cf_comparison]\npolicy = \"Nope\"\nbaseline = \"GS\"\nruns = 2\n",
            "Nope",
        ),
    ] {
        let cfg = small_eval_config(&dir, name, &format!("{head}{METHODS}"));
        // Top-level keys must precede the tables: put [cf_comparison] last.
        let text = std::fs::read_to_string(&cfg).unwrap();
        let text = if let Some(i) = text.find("[cf_comparison]") {
            let j = text.find("[[method]]").unwrap();
            format!("{}{}{}", &text[..i], &text[j..], &text[i..j])
        } else {
            text
        };
        std::fs::write(&cfg, text).unwrap();
        let r = run(&cfg);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
        assert_eq!(
            std::fs::read(out.join("summary.csv")).unwrap(),
            before,
            "{name}"
        );
        assert_eq!(names(&out), listing, "{name}");
    }
}

/// Reliability: `--input /dev/urandom` read forever. Every reader of a
/// user's file is bounded: an endless file is refused with exit 2.
#[cfg(unix)]
#[test]
fn endless_inputs_are_refused_not_read_forever() {
    for args in [
        vec!["eval", "--config", "/dev/zero", "--out", "/nonexistent/x"],
        vec!["train", "--config", "/dev/urandom", "--check"],
        vec![
            "krige",
            "--input",
            "/dev/zero",
            "--output",
            "/nonexistent/x.json",
        ],
    ] {
        let r = ipp(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        // Devices are refused before a byte is read.
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
    }
}

/// The generalisation issue: an evaluation on another split, another
/// attribute and with sensor noise; `sensor_noise = 0` is today's output
/// byte for byte, and a noisy run is deterministic.
#[test]
fn eval_on_the_blocked_split_humidity_and_noisy_sensors() {
    let dir = tmpdir("evalgen");
    let run = |name: &str, head: &str| {
        let cfg = small_eval_config(&dir, name, &format!("{head}{METHODS}"));
        let out = dir.join(format!("{name}-out"));
        let r = ipp(&[
            "eval",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(
            r.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
        (read("summary.csv"), read("steps.csv"))
    };
    let (base, base_steps) = run("base", "");
    assert_eq!(run("zero", "sensor_noise = 0.0\n").0, base);
    // The blocked split's test fields are the last 120 snapshots.
    let (_, steps) = run("blocked", "split = \"blocked\"\n");
    let fields: Vec<usize> = steps
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect();
    assert!(fields.iter().all(|&f| f >= 120), "{fields:?}");
    let (_, random_steps) = run("random", "split = \"random\"\n");
    assert_eq!(random_steps, base_steps);
    let (humid, _) = run("humidity", "attribute = \"humidity\"\n");
    assert_ne!(humid, base);
    let (noisy, _) = run("noisy", "sensor_noise = 0.3\n");
    assert_ne!(noisy, base);
    assert_eq!(run("noisy-again", "sensor_noise = 0.3\n").0, noisy);
    let cfg = small_eval_config(&dir, "bad", &format!("sensor_noise = -1.0\n{METHODS}"));
    let r = ipp(&["eval", "--config", cfg.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("sensor_noise = -1"));
}

/// The prior issue, items 2-3: `prior = { components = P }` krigs with
/// the split's training fields' mean map and components (recorded in
/// prior.json: the training ids, never a test field), changes the maps,
/// is refused where it would evaluate on its own training fields or asks
/// for more components than the fields span; `ipp compare` pairs the two
/// evaluations.
#[test]
fn eval_with_a_prior_and_compare() {
    let dir = tmpdir("evalprior");
    let run = |name: &str, head: &str| {
        let cfg = small_eval_config(&dir, name, &format!("split = \"blocked\"\n{head}{METHODS}"));
        let out = dir.join(format!("{name}-out"));
        let r = ipp(&[
            "eval",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        (r, out)
    };
    let (r, plain) = run("plain", "");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (r, prior) = run("prior", "prior = { components = 2 }\n");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_ne!(read(&plain, "summary.csv"), read(&prior, "summary.csv"));
    assert!(!plain.join("prior.json").exists());
    let note: serde_json::Value = serde_json::from_str(&read(&prior, "prior.json")).unwrap();
    assert_eq!(note["components"], 2);
    let ids: Vec<u64> = note["training_ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(ids.len(), 120);
    assert!(
        ids.iter().all(|&i| i < 120),
        "the blocked split trains on the first 120"
    );
    // Compare: LS-1 with and without the prior, paired over 6 x 2 episodes.
    let side = |d: &Path| format!("{}:LS-1", d.display());
    let r = ipp(&["compare", &side(&prior), &side(&plain)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = String::from_utf8_lossy(&r.stdout);
    let last: serde_json::Value =
        serde_json::from_str(text.trim_end().lines().last().unwrap()).unwrap();
    assert_eq!(last["pairs"], 12);
    assert!(last["rmse_a"].as_f64().unwrap() > 0.0);
    let r = ipp(&[
        "compare",
        &format!("{}:Nope", prior.display()),
        &side(&plain),
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("no episodes of method \"Nope\""));
    // Refused: evaluating on the fields it learns from; too many components.
    let cfg = small_eval_config(
        &dir,
        "ontrain",
        &format!("prior = {{ components = 1 }}\n{METHODS}"),
    );
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("fields = \"test\"", "fields = \"train\"");
    std::fs::write(&cfg, text).unwrap();
    let r = ipp(&[
        "eval",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert_eq!(r.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("test fields only"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let (r, _) = run("many", "prior = { components = 500 }\n");
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("components"));
}

/// The belief issue, items 2-5: `belief = { kind = "learned" }` maps every
/// episode with the learned Gaussian process (belief.json: its settings,
/// how they were chosen, the training ids, never a test field), the design
/// and expected-error planners run on it, every evaluation writes
/// calibration.csv, `prior` and `belief` together are refused, and `ipp
/// frontiers` draws several evaluations in one figure.
#[test]
fn eval_on_the_learned_belief() {
    let dir = tmpdir("evalbelief");
    let methods = format!(
        "{METHODS}[[method]]\nname = \"Design\"\nkind = \"design\"\n\
         [[method]]\nname = \"EE\"\nkind = \"expected-error\"\nprice = 0.01\n\
         [[method]]\nname = \"CF\"\nkind = \"cf-frontier\"\nactions = [2, 1]\np = [0, 1]\n"
    );
    let run = |name: &str, head: &str| {
        let cfg = small_eval_config(&dir, name, &format!("split = \"blocked\"\n{head}{methods}"));
        let out = dir.join(format!("{name}-out"));
        let r = ipp(&[
            "eval",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        (r, out)
    };
    let (r, plain) = run("ordinary", "");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let (r, learned) = run("learned", "belief = { kind = \"learned\" }\n");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert!(!plain.join("belief.json").exists());
    let note: serde_json::Value = serde_json::from_str(&read(&learned, "belief.json")).unwrap();
    assert_eq!(note["kind"], "learned");
    assert!(note["settings"]["nugget"].as_f64().unwrap() > 0.0);
    assert_eq!(note["selection"]["candidates"], 84);
    let ids = note["training_ids"].as_array().unwrap();
    assert_eq!(ids.len(), 120);
    assert!(ids.iter().all(|v| v.as_u64().unwrap() < 120));
    // Calibration per method: a row each, z^2 and coverage in range.
    let cal = read(&learned, "calibration.csv");
    let mut lines = cal.lines();
    assert_eq!(
        lines.next().unwrap(),
        "method,episodes,cells,z2_mean,z2_median,coverage90,corr_sd_error"
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 8, "{cal}");
    for r in &rows {
        assert_eq!(r[1], "12", "{r:?}");
        let cover: f64 = r[5].parse().unwrap();
        assert!((0.0..=1.0).contains(&cover), "{r:?}");
    }
    // The learned belief maps the test fields better than kriging.
    let rmse = |d: &Path, m: &str| -> f64 {
        read(d, "summary.csv")
            .lines()
            .find(|l| l.starts_with(&format!("{m},")))
            .unwrap()
            .split(',')
            .nth(3)
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(rmse(&learned, "LS-1") < rmse(&plain, "LS-1"));
    assert!(rmse(&learned, "Design") < rmse(&plain, "GS"));
    // Both keys: refused, naming them.
    let (r, _) = run(
        "both",
        "belief = { kind = \"learned\" }\nprior = { components = 1 }\n",
    );
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("prior and belief"));
    let (r, _) = run("bad", "belief = { kind = \"learned\", nugget = 0 }\n");
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("nugget"));
    // One figure of both.
    let png = dir.join("frontiers.png");
    let r = ipp(&[
        "frontiers",
        "--out",
        png.to_str().unwrap(),
        &format!("{}:ordinary", plain.display()),
        &format!("{}:learned", learned.display()),
        "--method",
        "Design",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
}

/// Sharded evaluation (the sweeps issue, item 3): three shards, merged,
/// give every table and figure byte-identical to the unsharded run, a
/// trained policy and its CF baseline (built from all the policy's
/// episodes, so in the merge) included; bad merges are refused.
#[test]
fn sharded_eval_merges_byte_identically() {
    let dir = tmpdir("shards");
    let methods = format!(
        "{METHODS}[[method]]\nname = \"RL-21\"\nkind = \"rl\"\nweights = \"{}\"\n[[method]]\nname = \"CF-21\"\nkind = \"cf\"\npolicy = \"RL-21\"\n",
        root().join("models/rl21.bpk").display()
    );
    let cfg = small_eval_config(&dir, "sharded", &methods);
    let cfg = cfg.to_str().unwrap();
    let whole = dir.join("whole");
    let r = ipp(&["eval", "--config", cfg, "--out", whole.to_str().unwrap()]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let parts: Vec<PathBuf> = (1..=3).map(|k| dir.join(format!("part{k}"))).collect();
    for (k, part) in parts.iter().enumerate() {
        let shard = format!("{}/3", k + 1);
        let r = ipp(&[
            "eval",
            "--config",
            cfg,
            "--shard",
            &shard,
            "--out",
            part.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert!(part.join("shard.json").is_file());
    }
    let merged = dir.join("merged");
    let mut args = vec!["eval", "merge", "--out", merged.to_str().unwrap()];
    // In any order.
    args.extend(parts.iter().rev().map(|p| p.to_str().unwrap()));
    let r = ipp(&args);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let mut files: Vec<_> = std::fs::read_dir(&whole)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    for f in &files {
        let same = std::fs::read(whole.join(f)).unwrap() == std::fs::read(merged.join(f)).unwrap();
        assert!(
            same,
            "{f:?} differs between the whole and the merged evaluation"
        );
    }
    let steps = std::fs::read_to_string(merged.join("steps.csv")).unwrap();
    assert_eq!(steps.lines().count(), 1 + 6 * 6 * 2 * 15);
    // A part missing, a part twice, an edited config: refused with exit 2.
    let bad = |args: &[&str], what: &str| {
        let r = ipp(args);
        assert_eq!(
            r.status.code(),
            Some(2),
            "{what}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        String::from_utf8_lossy(&r.stderr).into_owned()
    };
    let out2 = dir.join("merged2");
    let (p1, p2) = (parts[0].to_str().unwrap(), parts[1].to_str().unwrap());
    let o2 = out2.to_str().unwrap();
    assert!(
        bad(&["eval", "merge", "--out", o2, p1, p2], "missing").contains("shard 3/3 is missing")
    );
    assert!(bad(&["eval", "merge", "--out", o2, p1, p1, p2], "twice").contains("is also"));
    assert!(bad(&["eval", "--config", cfg, "--shard", "4/3"], "bad K/N").contains("K/N"));
    std::fs::write(cfg, std::fs::read_to_string(cfg).unwrap() + "\n# edited\n").unwrap();
    let all: Vec<&str> = parts.iter().map(|p| p.to_str().unwrap()).collect();
    let mut args = vec!["eval", "merge", "--out", o2];
    args.extend(all);
    assert!(bad(&args, "edited").contains("changed since the shards ran"));
}
