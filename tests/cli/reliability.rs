//! The third reliability round: ipp removes only what it made, writes only
//! inside the paths it is given, generates no injectable script, and
//! refuses with one line and exit status 2 (before any work) whatever a
//! careless or hostile input asks for. One test (or one block) per finding
//! of the issue, named after it.

use std::path::{Path, PathBuf};

use crate::common::{ipp, ok, root, tmpdir};

/// Runs `ipp` and checks it refused with exit 2 and one line on stderr
/// holding `want`; returns that line.
fn refused(args: &[&str], want: &str) -> String {
    let r = ipp(args);
    let err = String::from_utf8_lossy(&r.stderr).into_owned();
    assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(want), "{args:?}: expected {want:?} in {err}");
    // One line (clap's argument errors add their usual pointer to --help).
    let lines: Vec<&str> = err
        .trim_end()
        .lines()
        .filter(|l| !l.is_empty() && !l.starts_with("For more information, try"))
        .collect();
    assert_eq!(lines.len(), 1, "{args:?}: not one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A two-field, one-run evaluation of the baselines `GS` and `LS-1`.
fn tiny_eval(dir: &Path, extra: &str, methods: &str) -> PathBuf {
    let cfg = dir.join("eval.toml");
    // The first method is the reference.
    let first = methods
        .split("name = \"")
        .nth(1)
        .and_then(|t| t.split('"').next())
        .unwrap_or("GS");
    std::fs::write(
        &cfg,
        format!(
            "dataset = \"{}\"\nfields = \"test\"\nlimit = 2\nruns = 1\nseed = 5\nreferences = [\"{first}\"]\n{extra}\n{methods}",
            root().join("datasets/intel-lab").display()
        ),
    )
    .unwrap();
    cfg
}

const TWO: &str =
    "[[method]]\nname = \"GS\"\nkind = \"gs\"\n[[method]]\nname = \"LS-1\"\nkind = \"ls\"\nr = 1\n";

fn tiny_train(dir: &Path, extra: &str, network: &str) -> PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(
        &p,
        format!(
            "dataset = \"{}\"\nactions = [2, 1]\nvalidation_fields = 2\n\
             validate_every = 24\ncheckpoint_every = 36\n{extra}\n[network]\n{network}\n[dqn]\ntotal_timesteps = 24\nlearning_starts = 20\n\
             buffer_size = 1000\nlearning_rate = 0.01\nseed = 5\n",
            root().join("datasets/intel-lab").display()
        ),
    )
    .unwrap();
    p
}

const SMALL_NET: &str = "conv = [2, 2]\nscalar_width = 2\nhidden = 8";

/// Shard `k_of_n` of [`tiny_eval`]'s baselines, in `dir/part`: the folder
/// and its `shard.json`.
fn tiny_shard(dir: &Path, k_of_n: &str) -> (PathBuf, PathBuf) {
    let cfg = tiny_eval(dir, "", TWO);
    let part = dir.join("part");
    ok(&[
        "eval",
        "--config",
        s(&cfg),
        "--shard",
        k_of_n,
        "--out",
        s(&part),
    ]);
    let shard = part.join("shard.json");
    (part, shard)
}

/// Points the shard's `config` at `/dev/zero`.
fn shard_config_to_dev_zero(shard: &Path) {
    let text = std::fs::read_to_string(shard).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let was = doc["config"].as_str().unwrap().to_string();
    std::fs::write(shard, text.replace(&was, "/dev/zero")).unwrap();
}

/// The user's look-alike files beside an output folder.
fn plant_lookalikes(parent: &Path) {
    std::fs::write(parent.join(".notes.tmp99999"), "mine").unwrap();
    std::fs::create_dir_all(parent.join(".thesis.tmp99998")).unwrap();
    std::fs::write(parent.join(".thesis.tmp99998/ch1.tex"), "mine").unwrap();
    std::fs::create_dir_all(parent.join(".photos.old99997_ab")).unwrap();
    std::fs::write(parent.join(".photos.old99997_ab/a.jpg"), "mine").unwrap();
}

fn lookalikes_intact(parent: &Path) {
    assert_eq!(
        std::fs::read_to_string(parent.join(".notes.tmp99999")).unwrap(),
        "mine"
    );
    assert!(parent.join(".thesis.tmp99998/ch1.tex").is_file());
    assert!(parent.join(".photos.old99997_ab/a.jpg").is_file());
    assert!(!parent.join("photos").exists(), "renamed a user's folder");
}

/// Finding 1: the stale-temporary cleanup of `eval`, `dataset build` and
/// `dataset synth` touches nothing in the parent of `--out` but that
/// folder's own swap leftovers.
#[test]
fn finding_01_cleanup_never_touches_foreign_files_beside_out() {
    let dir = tmpdir("r3-cleanup");
    plant_lookalikes(&dir);
    let cfg = tiny_eval(&dir, "", TWO);
    ok(&["eval", "--config", s(&cfg), "--out", s(&dir.join("res"))]);
    lookalikes_intact(&dir);
    let synth = dir.join("synth.toml");
    std::fs::write(
        &synth,
        "n = 3\nmean = 20.0\nseed = 1\n[grid]\nnx = 8\nny = 8\n[variogram]\nmodel = \"spherical\"\npsill = 1.0\nrange = 3.0\nnugget = 0.0\n[split]\ndefault = \"random\"\nseed = 1\nn_train = 2\n",
    )
    .unwrap();
    ok(&[
        "dataset",
        "synth",
        "--config",
        s(&synth),
        "--out",
        s(&dir.join("ds")),
    ]);
    ok(&[
        "dataset",
        "synth",
        "--config",
        s(&synth),
        "--out",
        s(&dir.join("ds")),
    ]);
    lookalikes_intact(&dir);
}

/// Finding 2: `train --out` into a folder that is not a run folder is
/// refused, and nothing in it is touched.
#[test]
fn finding_02_train_refuses_a_folder_that_is_not_a_run_folder() {
    let dir = tmpdir("r3-train-out");
    let cfg = tiny_train(&dir, "", SMALL_NET);
    let user = dir.join("mine");
    std::fs::create_dir_all(user.join("ckpt-1")).unwrap();
    for f in ["train.csv", "model.json", "best_model.json", "ckpt-1/data"] {
        std::fs::write(user.join(f), "mine").unwrap();
    }
    refused(
        &["train", "--config", s(&cfg), "--out", s(&user)],
        "no .ipp-run",
    );
    refused(&["train", "--resume", s(&user)], "not a run folder");
    for f in ["train.csv", "model.json", "best_model.json", "ckpt-1/data"] {
        assert_eq!(
            std::fs::read_to_string(user.join(f)).unwrap(),
            "mine",
            "{f}"
        );
    }
    assert!(!user.join(".ipp.lock").exists());
}

/// Finding 3: a dataset rebuild keeps every file it does not write.
#[test]
fn finding_03_a_dataset_rebuild_keeps_foreign_npy_files() {
    let dir = tmpdir("r3-npy");
    let synth = dir.join("synth.toml");
    std::fs::write(
        &synth,
        "n = 3\nmean = 20.0\nseed = 1\n[grid]\nnx = 8\nny = 8\n[variogram]\nmodel = \"spherical\"\npsill = 1.0\nrange = 3.0\nnugget = 0.0\n[split]\ndefault = \"random\"\nseed = 1\nn_train = 2\n",
    )
    .unwrap();
    let out = dir.join("ds");
    ok(&["dataset", "synth", "--config", s(&synth), "--out", s(&out)]);
    std::fs::write(out.join("my_mask.npy"), "mine").unwrap();
    ok(&["dataset", "synth", "--config", s(&synth), "--out", s(&out)]);
    assert_eq!(
        std::fs::read_to_string(out.join("my_mask.npy")).unwrap(),
        "mine"
    );
    // Finding 10: `--out .` (the folder itself) is refused before work.
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_ipp"))
        .current_dir(&out)
        .args(["dataset", "synth", "--config", s(&synth), "--out", "."])
        .output()
        .unwrap();
    assert_eq!(
        r.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(String::from_utf8_lossy(&r.stderr).contains("not '.'"));
}

fn sweep_file(dir: &Path, grid: &str, slurm: &str) -> PathBuf {
    let base = tiny_train(dir, "", SMALL_NET);
    let p = dir.join("sweep.toml");
    std::fs::write(
        &p,
        format!(
            "base = \"{}\"\nout = \"{}\"\n[grid]\n{grid}\n[slurm]\n{slurm}\n",
            base.display(),
            dir.join("sw").display()
        ),
    )
    .unwrap();
    p
}

/// Findings 4 and 5: sweep names stay inside the sweep folder; nothing
/// reaches the Slurm script's lines but checked values.
#[test]
fn finding_04_05_sweep_paths_stay_inside_and_scripts_take_no_injection() {
    let dir = tmpdir("r3-sweep");
    let escaped = dir.join("ESCAPED");
    let sw = sweep_file(
        &dir,
        &format!("\"{}\" = [1, 2]", escaped.display()),
        "time = \"00:10:00\"",
    );
    refused(
        &[
            "sweep",
            "--config",
            s(&sw),
            "--engine",
            "slurm",
            "--dry-run",
        ],
        "expected a dotted train-config key",
    );
    assert!(!dir.join("ESCAPED-1.toml").exists() && !escaped.exists());
    let bad_values = [
        ("time = \"00:10:00\\ntouch /tmp/x\"", "control characters"),
        ("\"time\\nrm\" = \"1\"", "sbatch option name"),
        ("\"x y\" = 1", "sbatch option name"),
        ("time = [1]", "expected a string, number or boolean"),
    ];
    for (slurm, want) in bad_values {
        let sw = sweep_file(&dir, "\"dqn.seed\" = [1, 2]", slurm);
        refused(
            &[
                "sweep",
                "--config",
                s(&sw),
                "--engine",
                "slurm",
                "--dry-run",
            ],
            want,
        );
        assert!(!dir.join("sw/sweep.sbatch").exists(), "{slurm}");
    }
    // A sweep file whose name holds a newline.
    let good = sweep_file(&dir, "\"dqn.seed\" = [1, 2]", "time = \"00:10:00\"");
    let odd = dir.join("a\nextra_scalars = true\n.toml");
    std::fs::copy(&good, &odd).unwrap();
    refused(
        &["sweep", "--config", s(&odd), "--dry-run"],
        "control characters",
    );
    // Point names: at most 200 bytes.
    let long = format!(
        "\"dqn.seed\" = [1, 2]\n\"dataset\" = [\"{}\", \"b\"]",
        "a".repeat(250)
    );
    let sw = sweep_file(&dir, &long, "time = \"00:10:00\"");
    refused(&["sweep", "--config", s(&sw), "--dry-run"], "point name");
    // A good one writes a script that names only checked values.
    let good = sweep_file(&dir, "\"dqn.seed\" = [1, 2]", "time = \"00:10:00\"");
    ok(&[
        "sweep",
        "--config",
        s(&good),
        "--engine",
        "slurm",
        "--dry-run",
    ]);
    let script = std::fs::read_to_string(dir.join("sw/sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --time=00:10:00\n"), "{script}");
}

/// Finding 6: locks and cleanup do not rest on process ids. A holder the
/// kernel knows (here a lock held by this test process on the file, as a
/// process in another PID namespace would hold it) is respected whatever
/// pid the file names; a lock file that no process holds is taken over,
/// even when it names a live pid.
#[test]
fn finding_06_locks_hold_across_pid_namespaces() {
    let dir = tmpdir("r3-lock");
    let cfg = tiny_eval(&dir, "", TWO);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let lock = out.join(".ipp.lock");
    std::fs::write(&lock, "4242 otherhost ipp eval\n").unwrap();
    let held = std::fs::File::open(&lock).unwrap();
    held.try_lock().unwrap();
    let args = ["eval", "--config", s(&cfg), "--out", s(&out)];
    refused(&args, "in use by process 4242 on otherhost");
    drop(held);
    // Names pid 1, which runs: no lock is held, so it is taken over.
    std::fs::write(&lock, "1 ipp eval\n").unwrap();
    ok(&args);
    assert!(!lock.exists(), "released");
    // A lock file that is a symlink to /dev/zero, or a FIFO: refused at
    // once, never read.
    std::os::unix::fs::symlink("/dev/zero", &lock).unwrap();
    refused(&args, "not a regular file");
    std::fs::remove_file(&lock).unwrap();
    if std::process::Command::new("mkfifo")
        .arg(&lock)
        .status()
        .is_ok_and(|s| s.success())
    {
        refused(&args, "not a regular file");
        std::fs::remove_file(&lock).unwrap();
    }
}

/// Finding 7: counts a user supplies are bounded before allocation.
#[test]
fn finding_07_huge_counts_are_refused_not_allocated() {
    let dir = tmpdir("r3-counts");
    // eval merge with a shard count of 1e18.
    let (part, shard) = tiny_shard(&dir, "1/2");
    let text = std::fs::read_to_string(&shard).unwrap();
    for n in ["1000000000000000000", "1000000000"] {
        let edited = text.replace("\"shards\":2", &format!("\"shards\":{n}"));
        assert_ne!(edited, text);
        std::fs::write(&shard, &edited).unwrap();
        refused(
            &["eval", "merge", "--out", s(&dir.join("m")), s(&part)],
            "is missing",
        );
    }
    // A belief rollout with 2^63 - 1 samples.
    let br = "[[method]]\nname = \"BR\"\nkind = \"belief-rollout\"\nactions = [2, 1]\nsamples = 9223372036854775807\n";
    let cfg = tiny_eval(&dir, "", br);
    refused(
        &["eval", "--config", s(&cfg), "--out", s(&dir.join("br"))],
        "samples",
    );
    // ipp krige: 20 000 points with neighbors = 20 000 is global kriging.
    let n = 20_000;
    let xs: Vec<String> = (0..n).map(|i| format!("{}", i % 200)).collect();
    let ys: Vec<String> = (0..n).map(|i| format!("{}", i / 200)).collect();
    let zs: Vec<String> = (0..n).map(|i| format!("{}", (i % 7) as f64)).collect();
    let input = dir.join("k.json");
    std::fs::write(
        &input,
        format!(
            "{{\"xs\": [{}], \"ys\": [{}], \"zs\": [{}], \"neighbors\": {n}, \"grid\": {{\"nx\": 4, \"ny\": 4}}}}",
            xs.join(","),
            ys.join(","),
            zs.join(",")
        ),
    )
    .unwrap();
    refused(
        &[
            "krige",
            "--input",
            s(&input),
            "--output",
            s(&dir.join("k.out.json")),
        ],
        "global kriging",
    );
    // A network of two 65 536-wide convolutions: refused by train --check.
    let cfg = tiny_train(
        &dir,
        "",
        "conv = [65536, 65536]\nscalar_width = 2\nhidden = 8",
    );
    refused(&["train", "--config", s(&cfg), "--check"], "weights");
    // bench repetitions and threads.
    refused(
        &["bench", "krige", "--reps", "18446744073709551615"],
        "reps",
    );
    refused(
        &["bench", "episode", "--reps", "18446744073709551615"],
        "reps",
    );
    refused(&["bench", "krige", "--threads", "100000"], "threads");
    refused(
        &["bench", "reward-ablation", "--runs", "18446744073709551615"],
        "runs",
    );
    refused(
        &["bench", "dqn", "--env-steps", "18446744073709551615"],
        "env-steps",
    );
}

/// Finding 9: readers refuse FIFOs and devices before opening them, and
/// regular files over their limit by size.
#[test]
fn finding_09_non_regular_inputs_are_refused_before_reading() {
    let dir = tmpdir("r3-reads");
    let sw = sweep_file(&dir, "\"dqn.seed\" = [1, 2]", "");
    let text = std::fs::read_to_string(&sw).unwrap();
    let base_line = text.lines().next().unwrap().to_string();
    std::fs::write(&sw, text.replace(&base_line, "base = \"/dev/zero\"")).unwrap();
    refused(
        &["sweep", "--config", s(&sw), "--dry-run"],
        "not a regular file",
    );
    // A card's weights that are /dev/zero.
    let card = std::fs::read_to_string(root().join("models/rl21.json")).unwrap();
    let weights = dir.join("w.bpk");
    std::os::unix::fs::symlink("/dev/zero", &weights).unwrap();
    std::fs::write(dir.join("w.json"), card).unwrap();
    let m = format!(
        "[[method]]\nname = \"RL\"\nkind = \"rl\"\nweights = \"{}\"\n",
        weights.display()
    );
    let cfg = tiny_eval(&dir, "", &m);
    refused(
        &["eval", "--config", s(&cfg), "--out", s(&dir.join("o"))],
        "not a regular file",
    );
    // A shard whose config is /dev/zero.
    let (part, shard) = tiny_shard(&dir, "1/1");
    shard_config_to_dev_zero(&shard);
    refused(
        &["eval", "merge", "--out", s(&dir.join("m")), s(&part)],
        "not a regular file",
    );
    // Regular files over their limit are refused by their size, before a
    // byte is read (sparse files: nothing is written to disk).
    let big = dir.join("big");
    std::fs::create_dir_all(&big).unwrap();
    std::fs::File::create(big.join("meta.json"))
        .unwrap()
        .set_len(20 << 20)
        .unwrap();
    let cfg = tiny_eval(&dir, "", TWO);
    let text = std::fs::read_to_string(&cfg).unwrap().replace(
        &root().join("datasets/intel-lab").display().to_string(),
        &big.display().to_string(),
    );
    std::fs::write(&cfg, text).unwrap();
    let t0 = std::time::Instant::now();
    refused(
        &["eval", "--config", s(&cfg), "--out", s(&dir.join("b"))],
        "larger than the limit",
    );
    let raw = dir.join("raw.toml");
    let log = dir.join("data.txt");
    std::fs::File::create(&log)
        .unwrap()
        .set_len(5 << 30)
        .unwrap();
    std::fs::write(
        &raw,
        format!(
            "[source]\nkind = \"raw\"\nlog = \"{}\"\nmote_locations = \"{}\"\n[grid]\nnx = 8\nny = 8\n[split]\ndefault = \"random\"\nseed = 1\nn_train = 2\n",
            log.display(),
            root().join("datasets/intel-lab/raw/mote_locs.txt").display()
        ),
    )
    .unwrap();
    refused(
        &[
            "dataset",
            "build",
            "--config",
            s(&raw),
            "--out",
            s(&dir.join("rawds")),
        ],
        "larger than the limit",
    );
    assert!(t0.elapsed().as_secs() < 20, "read before refusing");
    // A dataset whose meta.json is a FIFO.
    let ds = dir.join("ds");
    std::fs::create_dir_all(&ds).unwrap();
    if std::process::Command::new("mkfifo")
        .arg(ds.join("meta.json"))
        .status()
        .is_ok_and(|s| s.success())
    {
        let cfg = tiny_eval(&dir, "", TWO);
        let text = std::fs::read_to_string(&cfg).unwrap().replace(
            &root().join("datasets/intel-lab").display().to_string(),
            &ds.display().to_string(),
        );
        std::fs::write(&cfg, text).unwrap();
        refused(
            &["eval", "--config", s(&cfg), "--out", s(&dir.join("f"))],
            "not a regular file",
        );
    }
}

/// Finding 12: settings that pass `train --check` train: a reward the
/// network cannot fit, a prior the fields cannot give, 65 actions.
#[test]
fn finding_12_train_check_runs_the_checks_training_needs() {
    let dir = tmpdir("r3-check");
    let cases = [
        ("[reward]\nscale = 1e308", "scale"),
        ("[reward]\nc = 1.2\nbeta = 1e308", "beta"),
        ("prior = { components = 100000 }", "components"),
    ];
    for (extra, want) in cases {
        let cfg = tiny_train(&dir, extra, SMALL_NET);
        refused(&["train", "--config", s(&cfg), "--check"], want);
    }
    let actions: Vec<String> = (1..=65).map(|i| i.to_string()).collect();
    let cfg = tiny_train(&dir, "", SMALL_NET);
    let text = std::fs::read_to_string(&cfg).unwrap().replace(
        "actions = [2, 1]",
        &format!("actions = [{}]", actions.join(", ")),
    );
    std::fs::write(&cfg, text).unwrap();
    refused(&["train", "--config", s(&cfg), "--check"], "actions");
    // sensor_noise: the documented maximum runs; above it is refused.
    let cfg = tiny_eval(&dir, "sensor_noise = 100.0", TWO);
    ok(&["eval", "--config", s(&cfg), "--out", s(&dir.join("noisy"))]);
    let cfg = tiny_eval(&dir, "sensor_noise = 1e6", TWO);
    refused(
        &["eval", "--config", s(&cfg), "--out", s(&dir.join("noisy2"))],
        "sensor_noise",
    );
}

/// Finding 13: names that would fail only after the run fail before it.
#[test]
fn finding_13_long_and_dot_names_fail_before_the_work() {
    let dir = tmpdir("r3-names");
    let long = "M".repeat(300);
    let m = format!("[[method]]\nname = \"{long}\"\nkind = \"gs\"\n");
    let cfg = tiny_eval(&dir, "", &m);
    refused(
        &["eval", "--config", s(&cfg), "--out", s(&dir.join("o"))],
        "at most 100",
    );
    let cfg = tiny_eval(&dir, "", TWO);
    refused(
        &[
            "eval",
            "--config",
            s(&cfg),
            "--out",
            s(&dir.join("o".repeat(250))),
        ],
        "at most 200",
    );
    for out in [".", "X/."] {
        let r = std::process::Command::new(env!("CARGO_BIN_EXE_ipp"))
            .current_dir(&*dir)
            .args(["eval", "--config", s(&cfg), "--out", out])
            .output()
            .unwrap();
        assert_eq!(
            r.status.code(),
            Some(2),
            "{out}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
    let file = dir.join("afile");
    std::fs::write(&file, "x").unwrap();
    refused(
        &[
            "eval",
            "--config",
            s(&cfg),
            "--shard",
            "1/2",
            "--out",
            s(&file),
        ],
        "not a folder",
    );
    // Two names, one figure file.
    let m = "[[method]]\nname = \"RL 21\"\nkind = \"gs\"\n[[method]]\nname = \"rl_21\"\nkind = \"gs\"\n";
    let cfg = tiny_eval(&dir, "", m);
    refused(
        &["eval", "--config", s(&cfg), "--out", s(&dir.join("o"))],
        "figure file",
    );
}

/// Finding 16: `p = []`, huge frontiers, and merges of off-grid cells or
/// empty episodes are refused; `compare` reads method names with `:`.
#[test]
fn finding_16_small_checks() {
    let dir = tmpdir("r3-small");
    let f = |p: &str| {
        format!("[[method]]\nname = \"F\"\nkind = \"cf-frontier\"\nactions = [2, 1]\np = {p}\n")
    };
    let cfg = tiny_eval(&dir, "", &f("[]"));
    refused(
        &["eval", "--config", s(&cfg), "--out", s(&dir.join("o"))],
        "p has 0 points",
    );
    let many: Vec<String> = (0..200_001)
        .map(|i| format!("{}", i as f64 / 200_000.0))
        .collect();
    let cfg = tiny_eval(&dir, "", &f(&format!("[{}]", many.join(", "))));
    refused(
        &["eval", "--config", s(&cfg), "--out", s(&dir.join("o"))],
        "p has 200001 points",
    );
    // Off-grid cells and empty episodes in a shard.
    let (part, shard) = tiny_shard(&dir, "1/1");
    let text = std::fs::read_to_string(&shard).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    doc["episodes"][0]["records"][3][1] = serde_json::json!(1000);
    std::fs::write(&shard, doc.to_string()).unwrap();
    refused(
        &["eval", "merge", "--out", s(&dir.join("m")), s(&part)],
        "off the",
    );
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    doc["episodes"][0]["records"] = serde_json::json!([]);
    std::fs::write(&shard, doc.to_string()).unwrap();
    refused(
        &["eval", "merge", "--out", s(&dir.join("m")), s(&part)],
        "records",
    );
    // compare: a method name with ':'.
    let m = "[[method]]\nname = \"LS:1\"\nkind = \"ls\"\nr = 1\n";
    let cfg = tiny_eval(&dir, "", m);
    let (a, b) = (dir.join("a"), dir.join("b"));
    ok(&["eval", "--config", s(&cfg), "--out", s(&a)]);
    ok(&["eval", "--config", s(&cfg), "--out", s(&b)]);
    let out = ok(&[
        "compare",
        &format!("{}:LS:1", a.display()),
        &format!("{}:LS:1", b.display()),
    ]);
    assert!(out.contains("LS:1"), "{out}");
    // A NaN RMSE in steps.csv is refused naming its line.
    let steps = std::fs::read_to_string(a.join("steps.csv")).unwrap();
    let mut lines: Vec<String> = steps.lines().map(str::to_string).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = header.iter().position(|h| *h == "rmse").unwrap();
    let mut f: Vec<String> = lines[1].split(',').map(str::to_string).collect();
    f[col] = "NaN".into();
    lines[1] = f.join(",");
    std::fs::write(a.join("steps.csv"), lines.join("\n") + "\n").unwrap();
    refused(
        &[
            "compare",
            &format!("{}:LS:1", a.display()),
            &format!("{}:LS:1", b.display()),
        ],
        "not a finite number",
    );
}

/// Finding 8: values near the largest float (a diverged run) are plotted
/// clipped instead of sending the plotting library's tick search into an
/// endless loop: `eval merge` and `train --plot` finish.
#[test]
fn finding_08_extreme_values_plot_and_finish() {
    let dir = tmpdir("r3-plot");
    let (part, shard) = tiny_shard(&dir, "1/1");
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&shard).unwrap()).unwrap();
    for e in doc["episodes"].as_array_mut().unwrap() {
        for r in e["records"].as_array_mut().unwrap() {
            r[3] = serde_json::json!(1.7e308f64.to_bits());
        }
    }
    std::fs::write(&shard, doc.to_string()).unwrap();
    ok(&["eval", "merge", "--out", s(&dir.join("m")), s(&part)]);
    assert!(dir.join("m/summary.csv").is_file());
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(
        run.join("train.csv"),
        "episode,timesteps,reward,final_rmse,final_distance,epsilon,loss\n\
         0,12,1.7e308,1.7e308,100.0,0.5,0.01\n1,24,-1.7e308,0.5,100.0,0.4,0.01\n",
    )
    .unwrap();
    std::fs::write(
        run.join("validation.csv"),
        "timesteps,mean_final_rmse,mean_final_distance,mean_reward,episodes\n12,1.7e308,100.0,0.1,2\n",
    )
    .unwrap();
    ok(&["train", "--plot", s(&run)]);
}

/// Finding 14: messages are one line without Debug dumps or doubled
/// prefixes.
#[test]
fn finding_14_messages_are_plain_single_lines() {
    let dir = tmpdir("r3-msg");
    // Anisotropy scaling 1e308 names the option, not "too few points".
    let input = dir.join("k.json");
    std::fs::write(
        &input,
        "{\"xs\": [0, 1, 2, 3, 4], \"ys\": [0, 2, 1, 3, 0], \"zs\": [1, 2, 3, 2, 1], \"grid\": {\"nx\": 3, \"ny\": 3}, \"anisotropy\": {\"scaling\": 1e308, \"angle\": 0}}",
    )
    .unwrap();
    let r = ipp(&[
        "krige",
        "--input",
        s(&input),
        "--output",
        s(&dir.join("o.json")),
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("scaling") && !err.contains("too few"), "{err}");
    // A prior the fields cannot give: "prior:" once.
    let cfg = tiny_train(&dir, "prior = { components = 100000 }", SMALL_NET);
    let err = refused(&["train", "--config", s(&cfg), "--check"], "components");
    assert_eq!(err.matches("prior:").count(), 1, "{err}");
    assert!(!err.contains("episode:"), "{err}");
    // An I/O error names its file once.
    let (part, shard) = tiny_shard(&dir, "1/1");
    shard_config_to_dev_zero(&shard);
    let err = refused(
        &["eval", "merge", "--out", s(&dir.join("m")), s(&part)],
        "/dev/zero",
    );
    assert_eq!(err.matches("not a regular file").count(), 1, "{err}");
}

/// Finding 15: a local sweep passes SIGTERM on to its points (each
/// checkpoints and stops), and a sweep killed outright leaves no orphan.
#[test]
fn finding_15_sweep_points_stop_with_their_sweep() {
    let dir = tmpdir("r3-sweepsig");
    let sw = sweep_file(&dir, "\"dqn.seed\" = [1, 2]", "");
    // Long enough to be interrupted: 20 000 steps.
    let base = dir.join("tiny.toml");
    let text = std::fs::read_to_string(&base)
        .unwrap()
        .replace("total_timesteps = 24", "total_timesteps = 20000");
    std::fs::write(&base, text).unwrap();
    for sig in ["TERM", "KILL"] {
        let _ = std::fs::remove_dir_all(dir.join("sw"));
        let mut sweep = std::process::Command::new(env!("CARGO_BIN_EXE_ipp"))
            .current_dir(root())
            .args(["sweep", "--config", s(&sw), "--jobs", "1"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // The first point's process, from its run folder's lock.
        let lock = dir.join("sw/seed-1/.ipp.lock");
        let mut child = None;
        for _ in 0..600 {
            if let Some(pid) = std::fs::read_to_string(&lock)
                .ok()
                .and_then(|t| t.split_whitespace().next().map(str::to_string))
                && dir.join("sw/seed-1/train.csv").is_file()
            {
                child = Some(pid);
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        let child = child.expect("the point started");
        let killed = std::process::Command::new("kill")
            .args([&format!("-{sig}"), &sweep.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let _ = sweep.wait();
        // The point ends by itself soon after (a checkpoint at the end of
        // its episode), not at its 20 000 steps.
        let proc = PathBuf::from(format!("/proc/{child}"));
        let mut gone = false;
        for _ in 0..600 {
            let zombie_or_gone = std::fs::read_to_string(proc.join("stat"))
                .map_or(true, |st| st.split_whitespace().nth(2) == Some("Z"));
            if zombie_or_gone {
                gone = true;
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        assert!(gone, "SIG{sig}: point process {child} still runs");
        let log = std::fs::read_to_string(dir.join("sw/seed-1/train.log")).unwrap_or_default();
        assert!(log.contains("stopped at"), "SIG{sig}: {log}");
        assert!(
            dir.join("sw/seed-1/latest").is_file(),
            "SIG{sig}: no checkpoint"
        );
    }
}
