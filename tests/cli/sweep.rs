//! `ipp sweep`: a tiny sweep of 2 seeds x 2 learning rates on the local
//! engine, resumed and reported; the Slurm engine's script.

use std::path::{Path, PathBuf};

use crate::common::{ipp, ok, tmpdir};

/// The tiny train config of `train.rs` (two 2-filter convolutions, 96
/// steps, checkpoints every 36) and a sweep over it.
fn tiny_sweep(dir: &Path) -> PathBuf {
    let base = dir.join("tiny.toml");
    std::fs::write(
        &base,
        "dataset = \"datasets/intel-lab\"\nactions = [2, 1]\nvalidation_fields = 2\n\
         validate_every = 24\ncheckpoint_every = 36\n[network]\nconv = [2, 2]\n\
         scalar_width = 2\nhidden = 8\n[dqn]\ntotal_timesteps = 96\nlearning_starts = 20\n\
         buffer_size = 1000\nlearning_rate = 0.01\nseed = 5\n",
    )
    .unwrap();
    let sweep = dir.join("tiny-sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "base = \"{}\"\nout = \"{}\"\n[grid]\n\"dqn.seed\" = [1, 2]\n\"dqn.learning_rate\" = [0.01, 0.02]\n\
             [slurm]\ntime = \"00:10:00\"\ncpus-per-task = 1\n",
            base.display(),
            dir.join("sweep").display()
        ),
    )
    .unwrap();
    sweep
}

#[test]
fn a_local_sweep_runs_resumes_and_reports() {
    let dir = tmpdir("sweep");
    let sweep = tiny_sweep(&dir);
    let s = sweep.to_str().unwrap();
    let folder = dir.join("sweep");
    let names = [
        "learning_rate-0.01_seed-1",
        "learning_rate-0.01_seed-2",
        "learning_rate-0.02_seed-1",
        "learning_rate-0.02_seed-2",
    ];
    // Point 1 interrupted at 48 steps (a checkpoint at 36), as by a
    // preemption: the sweep resumes it.
    assert!(ok(&["sweep", "--config", s, "--dry-run"]).contains("4 points, 0 finished, 4 to run"));
    let cfg1 = folder.join("configs").join(format!("{}.toml", names[1]));
    ok(&[
        "train",
        "--config",
        cfg1.to_str().unwrap(),
        "--out",
        folder.join(names[1]).to_str().unwrap(),
        "--until",
        "48",
    ]);
    // Point 2 stopped before its first checkpoint (at 12 steps, < 36): it
    // starts again in place.
    let cfg2 = folder.join("configs").join(format!("{}.toml", names[2]));
    ok(&[
        "train",
        "--config",
        cfg2.to_str().unwrap(),
        "--out",
        folder.join(names[2]).to_str().unwrap(),
        "--until",
        "12",
    ]);
    // As if killed before it: no checkpoint left.
    for e in std::fs::read_dir(folder.join(names[2])).unwrap() {
        let p = e.unwrap().path();
        let n = p.file_name().unwrap().to_string_lossy().into_owned();
        if n == "latest" {
            std::fs::remove_file(&p).unwrap();
        } else if n.starts_with("ckpt-") {
            std::fs::remove_dir_all(&p).unwrap();
        }
    }
    assert!(ok(&["sweep", "--config", s, "--jobs", "2"]).contains("all 4 points finished"));
    for n in names {
        let log = std::fs::read_to_string(folder.join(n).join("train.log")).unwrap();
        assert!(log.contains("] finished at 96 steps"), "{n}: {log}");
    }
    // The resumed point is the uninterrupted run, to the bit.
    let straight = dir.join("straight");
    ok(&[
        "train",
        "--config",
        cfg1.to_str().unwrap(),
        "--out",
        straight.to_str().unwrap(),
    ]);
    assert_eq!(
        std::fs::read(straight.join("model.bpk")).unwrap(),
        std::fs::read(folder.join(names[1]).join("model.bpk")).unwrap()
    );
    assert_eq!(
        std::fs::read_to_string(straight.join("train.csv")).unwrap(),
        std::fs::read_to_string(folder.join(names[1]).join("train.csv")).unwrap(),
        "an episode lost or counted twice"
    );
    // Again: nothing to run.
    assert!(ok(&["sweep", "--config", s]).contains("4 finished, 0 to run"));
    let md = ok(&["sweep", "report", folder.to_str().unwrap()]);
    assert!(md.contains("| dqn.learning_rate = 0.01 | 2 |"), "{md}");
    assert!(md.contains("| dqn.learning_rate = 0.02 | 2 |"), "{md}");
    for k in 0..2 {
        assert!(folder.join(format!("report_curve_{k}.png")).is_file());
    }
    let csv = std::fs::read_to_string(folder.join("report.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert_eq!(csv.matches(",finished,96,").count(), 4, "{csv}");
    // The test split of the final weights, per point and per setting.
    let md = ok(&["sweep", "report", folder.to_str().unwrap(), "--test"]);
    assert!(md.contains("Test split"), "{md}");
    assert!(md.contains("| dqn.learning_rate = 0.02 | 2 |"), "{md}");
    let test = std::fs::read_to_string(folder.join("report_test.csv")).unwrap();
    assert_eq!(test.lines().count(), 5, "{test}");
    // The Slurm engine's script, not submitted.
    ok(&["sweep", "--config", s, "--engine", "slurm", "--dry-run"]);
    let script = std::fs::read_to_string(folder.join("sweep.sbatch")).unwrap();
    for want in [
        "#SBATCH --array=0-3",
        "#SBATCH --requeue",
        "#SBATCH --signal=B:TERM@120",
        "#SBATCH --time=00:10:00",
        "#SBATCH --cpus-per-task=1",
        "sweep point --config",
        "--index \"$SLURM_ARRAY_TASK_ID\"",
    ] {
        assert!(script.contains(want), "{want}: {script}");
    }
    // An edited base config is refused, not mixed in.
    let base = dir.join("tiny.toml");
    std::fs::write(
        &base,
        std::fs::read_to_string(&base)
            .unwrap()
            .replace("hidden = 8", "hidden = 9"),
    )
    .unwrap();
    let r = ipp(&["sweep", "--config", s]);
    assert_eq!(
        r.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(String::from_utf8_lossy(&r.stderr).contains("edited since"));
}

/// SIGTERM (Slurm's preemption signal): the run finishes its episode,
/// checkpoints and exits; resumed, it is the uninterrupted run to the bit
/// (no episode lost or counted twice).
#[test]
fn sigterm_checkpoints_and_the_resume_loses_nothing() {
    let dir = tmpdir("sigterm");
    tiny_sweep(&dir);
    let cfg = dir.join("long.toml");
    std::fs::write(
        &cfg,
        std::fs::read_to_string(dir.join("tiny.toml"))
            .unwrap()
            .replace("total_timesteps = 96", "total_timesteps = 100000")
            .replace("checkpoint_every = 36", "checkpoint_every = 10000"),
    )
    .unwrap();
    let run = dir.join("run");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_ipp"))
        .current_dir(crate::common::root())
        .args([
            "train",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            run.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let rows = || {
        std::fs::read_to_string(run.join("train.csv"))
            .map(|t| t.lines().count())
            .unwrap_or(0)
    };
    let t0 = std::time::Instant::now();
    while rows() < 6 && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let kill = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let stopped: u64 = log
        .split("stopped at ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no stop in {log}"));
    assert!(log.contains("(a stop signal)"), "{log}");
    assert!(stopped < 100_000);
    let until = (stopped + 60).to_string();
    ok(&[
        "train",
        "--resume",
        run.to_str().unwrap(),
        "--until",
        &until,
    ]);
    let straight = dir.join("straight");
    ok(&[
        "train",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        straight.to_str().unwrap(),
        "--until",
        &until,
    ]);
    for f in ["train.csv", "validation.csv"] {
        assert_eq!(
            std::fs::read_to_string(run.join(f)).unwrap(),
            std::fs::read_to_string(straight.join(f)).unwrap(),
            "{f}: the interrupted run differs from the straight one"
        );
    }
    assert_eq!(
        std::fs::read(run.join("model.bpk")).unwrap(),
        std::fs::read(straight.join("model.bpk")).unwrap()
    );
}

/// Every shipped sweep file expands, and each point's config checks as a
/// train config (`--dry-run` into a scratch folder).
#[test]
fn every_shipped_sweep_expands() {
    let dir = tmpdir("sweeps");
    let mut n = 0;
    for e in std::fs::read_dir(crate::common::root().join("configs/sweeps")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name.ends_with("-base.toml") || !name.ends_with(".toml") {
            continue;
        }
        let out = dir.join(&name);
        let text = ok(&[
            "sweep",
            "--config",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--dry-run",
        ]);
        assert!(text.contains(" to run "), "{name}: {text}");
        n += 1;
    }
    assert!(n >= 3, "{n}");
}
