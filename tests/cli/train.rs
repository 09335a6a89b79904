//! `ipp train`, and the shipped configs and models.

use std::path::{Path, PathBuf};

use crate::common::{ipp, read, root, tmpdir};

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
    // What a run killed mid-write leaves (a dead process's temporaries):
    // removed by the next run in the folder.
    let stale_dir = b.join(format!(".ckpt-000000000012.tmp{}", u32::MAX));
    let stale_file = b.join(format!(".model.bpk.tmp{}_0.bpk", u32::MAX));
    std::fs::create_dir_all(&stale_dir).unwrap();
    // Its owner marker, which nobody holds locked any more.
    std::fs::write(stale_dir.join(".ipp-owner"), format!("ipp {}\n", u32::MAX)).unwrap();
    std::fs::write(&stale_file, "half").unwrap();
    let r = ipp(&["train", "--resume", &s(&b)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!stale_dir.exists() && !stale_file.exists());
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
             [cf_comparison]\npolicy = \"RL-tiny\"\nbaseline = \"Mix-tiny\"\nruns = 3\n\
             [[method]]\nname = \"LS-2\"\nkind = \"ls\"\nr = 2\n\
             [[method]]\nname = \"Mix-tiny\"\nkind = \"cf\"\npolicy = \"RL-tiny\"\n\
             [[method]]\nname = \"RL-tiny\"\nkind = \"rl\"\nweights = \"{}\"\n",
            first_test_field(),
            s(&a.join("model.bpk"))
        ),
    )
    .unwrap();
    let out = dir.join("ev");
    std::fs::create_dir_all(&out).unwrap();
    let stale = out.join(format!(".summary.csv.tmp{}", u32::MAX));
    std::fs::write(&stale, "half").unwrap();
    let r = ipp(&["eval", "--config", &s(&ev), "--out", &s(&out)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!stale.exists(), "a killed eval's temporary is removed");
    let summary = read(&out.join("summary.csv"));
    assert!(
        summary.lines().any(|l| l.starts_with("RL-tiny,")),
        "{summary}"
    );
    assert!(
        summary.lines().any(|l| l.starts_with("Mix-tiny,")),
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
            .filter(|l| l.starts_with("Mix-tiny,"))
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
    // Fig. 5 is drawn for policies (kind rl), whatever the CF method's name.
    assert!(!out.join("fig5_actions_mix-tiny.png").exists());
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
        // Reliability: settings that make training meaningless.
        (
            "lr",
            "actions = [2, 1]\n[dqn]\nlearning_rate = 1e30\n",
            "learning_rate",
        ),
        (
            "buffer",
            "actions = [2, 1]\n[dqn]\nbuffer_size = 1\n",
            "buffer_size",
        ),
        (
            "gradsteps",
            "actions = [2, 1]\n[dqn]\ngradient_steps = 0\n",
            "gradient_steps",
        ),
        ("dup-actions", "actions = [2, 2]\n", "appears twice"),
        ("budget", "actions = [2, 1]\nbudget = 3\n", "budget = 3"),
        (
            "seeds",
            "actions = [2, 1]\nseeds = [[1, 1], [99, 0]]\n",
            "off the 32 x 32 grid",
        ),
        ("c", "actions = [2, 1]\n[reward]\nc = 1.0\n", "reward.c"),
        (
            "huge-net",
            "actions = [2, 1]\n[network]\nhidden = 1000000000\n",
            "at most 65536",
        ),
    ] {
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(&p, format!("dataset = \"datasets/intel-lab\"\n{text}")).unwrap();
        let r = ipp(&["train", "--config", &s(&p), "--out", &s(&dir.join(name))]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(want) && err.contains(&s(&p)), "{name}: {err}");
        assert_eq!(err.lines().count(), 1, "{name}: {err}");
        // Nothing written, and --check finds the same.
        assert!(!dir.join(name).exists(), "{name}: run folder made");
        let r = ipp(&["train", "--config", &s(&p), "--check"]);
        assert_eq!(r.status.code(), Some(2), "{name}: --check");
        assert!(
            String::from_utf8_lossy(&r.stderr).contains(want),
            "{name}: --check"
        );
    }
    let r = ipp(&["train", "--resume", &s(&dir.join("nothing"))]);
    assert_eq!(r.status.code(), Some(2));
    let r = ipp(&["train"]);
    assert_eq!(r.status.code(), Some(2));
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
    configs.extend(toml_configs("configs/rl/beyond"));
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
}

/// Reliability: a run killed before its first checkpoint starts again in
/// place (and `--resume` says so); an edited config.toml is refused on
/// resume.
#[test]
fn runs_restart_before_a_checkpoint_and_refuse_edited_configs() {
    let dir = tmpdir("train-restart");
    let cfg = tiny_train_config(&dir, "");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let run = dir.join("run");
    // What a kill before the first checkpoint leaves.
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join(".ipp-run"), "ipp run folder\n").unwrap();
    std::fs::copy(&cfg, run.join("config.toml")).unwrap();
    std::fs::write(run.join("train.csv"), "episode,timesteps\n0,12\n").unwrap();
    let r = ipp(&["train", "--resume", &s(&run)]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("start it again in place"));
    let r = ipp(&[
        "train",
        "--config",
        &s(&cfg),
        "--out",
        &s(&run),
        "--until",
        "40",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(read(&run.join("train.log")).contains("started again in place"));
    assert_eq!(read(&run.join("train.csv")).lines().count(), 1 + 4);
    // Edit the config: the resume is refused, naming the file.
    let text = read(&run.join("config.toml"));
    std::fs::write(
        run.join("config.toml"),
        text.replace("validate_every = 24", "validate_every = 25"),
    )
    .unwrap();
    let r = ipp(&["train", "--resume", &s(&run)]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(
        err.contains("config.toml") && err.contains("edited since the checkpoint"),
        "{err}"
    );
    std::fs::write(run.join("config.toml"), text).unwrap();
    // A run folder in use by another process (it holds the lock file's
    // lock) is refused.
    std::fs::write(
        run.join(".ipp.lock"),
        format!("{} host ipp train\n", std::process::id()),
    )
    .unwrap();
    let held = std::fs::File::open(run.join(".ipp.lock")).unwrap();
    held.try_lock().unwrap();
    let r = ipp(&["train", "--resume", &s(&run)]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("in use by process"));
    drop(held);
    std::fs::remove_file(run.join(".ipp.lock")).unwrap();
    let r = ipp(&["train", "--resume", &s(&run)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}

/// The non-myopic issue, item 1: a run on the `improvement` reward with the
/// extra scalar (and, the prior issue, a prior) records them in its model
/// card (a network of 2 scalars), and `ipp eval` runs it with the same
/// observation; the paper's cards carry none of these fields; a negative
/// lambda is refused.
#[test]
fn train_with_the_improvement_reward_and_the_extra_scalar() {
    let dir = tmpdir("trainimprove");
    let cfg = tiny_train_config(
        &dir,
        "extra_scalars = true\nprior = { components = 1 }\n[reward]\nkind = \"improvement\"\nlambda = 0.002",
    );
    let out = dir.join("run");
    let _ = std::fs::remove_dir_all(&out);
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let r = ipp(&["train", "--config", &s(&cfg), "--out", &s(&out)]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let card: serde_json::Value = serde_json::from_str(&read(&out.join("model.json"))).unwrap();
    assert_eq!(card["reward"], "improvement");
    assert_eq!(card["lambda"], 0.002);
    assert_eq!(card["extra_scalars"], true);
    assert_eq!(card["net"]["scalars"], 2);
    assert_eq!(card["prior_components"], 1);
    let shipped: serde_json::Value =
        serde_json::from_str(&read(&root().join("models/rl21.json"))).unwrap();
    assert!(
        ["reward", "extra_scalars", "prior_components"]
            .iter()
            .all(|k| shipped.get(k).is_none())
    );
    let ev = dir.join("eval.toml");
    std::fs::write(
        &ev,
        format!(
            "dataset = \"datasets/intel-lab\"\nlimit = 2\nruns = 1\nseed = 0\nreferences = [\"RL-imp\"]\n\
             [[method]]\nname = \"RL-imp\"\nkind = \"rl\"\nweights = \"{}\"\n",
            s(&out.join("model.bpk"))
        ),
    )
    .unwrap();
    let r = ipp(&["eval", "--config", &s(&ev), "--out", &s(&dir.join("ev"))]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let bad = tiny_train_config(&dir, "[reward]\nkind = \"improvement\"\nlambda = -1");
    let r = ipp(&["train", "--config", &s(&bad), "--check"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("lambda"));
}

/// The checked-configs issue, item 7: a model card records what its policy
/// was trained on (dataset, meta.json's SHA-256, split, attribute, field
/// counts); cards without it (the shipped ones) stay readable.
#[test]
fn the_card_records_what_the_policy_was_trained_on() {
    let dir = tmpdir("train-provenance");
    let cfg = tiny_train_config(&dir, "split = \"blocked\"");
    let run = dir.join("run");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let r = ipp(&[
        "train",
        "--config",
        &s(&cfg),
        "--out",
        &s(&run),
        "--until",
        "24",
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let card: serde_json::Value = serde_json::from_str(&read(&run.join("model.json"))).unwrap();
    let t = &card["trained_on"];
    assert_eq!(t["split"], "blocked", "{card}");
    assert_eq!(t["attribute"], "temperature");
    assert_eq!(t["dataset"], "datasets/intel-lab");
    assert_eq!(t["validation_fields"], 2);
    assert_eq!(t["train_fields"], 118);
    let sum = std::process::Command::new("sha256sum")
        .arg(root().join("datasets/intel-lab/meta.json"))
        .output()
        .unwrap();
    let sum = String::from_utf8_lossy(&sum.stdout);
    assert_eq!(
        Some(t["meta_sha256"].as_str().unwrap()),
        sum.split_whitespace().next()
    );
    // The shipped cards hold no provenance and still load.
    let old: serde_json::Value =
        serde_json::from_str(&read(&root().join("models/rl21-blocked.json"))).unwrap();
    assert!(old.get("trained_on").is_none());
    ipp_experiment::TrainedPolicy::load(&root().join("models/rl21-blocked.bpk"), 15, 0.0).unwrap();
}
