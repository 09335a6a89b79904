//! Property-based fuzzing of every reader a user feeds: the `ipp krige`
//! JSON, the eval and train TOML configs, a dataset's `meta.json` and
//! `.npy` files, model cards, a checkpoint's `state.json`, the raw log,
//! the processed CSVs and the run folder's CSV logs. Each starts from a
//! valid file and applies random byte edits; every outcome must be `Ok`
//! or an error of one line, never a panic.
//!
//! `PROPTEST_CASES` sets the cases per reader (default 24 here, so the
//! suite stays fast); `scripts/fuzz.sh` runs a long campaign.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn config() -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(24);
    Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Off)),
        ..Config::default()
    }
}

/// A scratch folder `ipp-fuzz-<name>-*` in the temp folder, removed when
/// dropped (also when the test fails).
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("ipp-fuzz-{name}-"))
        .tempdir()
        .unwrap()
}

/// Bytes the edits insert: what breaks parsers most.
const ALPHABET: &[u8] = b"0123456789-+.eE,;:[]{}\"'= \n\t#xyzabcNnaInf\\\x00\xff";

/// An edit: (where, what: 0 replace, 1 delete, 2 insert, 3 repeat a run,
/// 4 cut the rest, which byte).
fn edits() -> impl Strategy<Value = Vec<(usize, u8, u8)>> {
    prop::collection::vec((any::<usize>(), 0u8..5, any::<u8>()), 1..6)
}

fn mutate(base: &[u8], edits: &[(usize, u8, u8)], window: usize) -> Vec<u8> {
    let mut v = base.to_vec();
    for &(at, op, b) in edits {
        let len = v.len().min(window).max(1);
        let i = at % len;
        let c = ALPHABET[b as usize % ALPHABET.len()];
        match op {
            0 if i < v.len() => v[i] = c,
            1 if i < v.len() => {
                v.remove(i);
            }
            3 if i < v.len() => {
                let end = (i + 1 + b as usize % 16).min(v.len());
                let run: Vec<u8> = v[i..end].to_vec();
                v.splice(i..i, run);
            }
            4 => v.truncate(i),
            _ => v.insert(i.min(v.len()), c),
        }
    }
    v
}

/// Ok, or an error of exactly one line.
fn one_line<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<(), TestCaseError> {
    if let Err(e) = r {
        let msg = e.to_string();
        prop_assert!(!msg.trim_end().contains('\n'), "multi-line error: {msg}");
        prop_assert!(!msg.is_empty());
    }
    Ok(())
}

#[test]
fn krige_json() {
    let base = std::fs::read(root().join("datasets/examples/episode15.json")).unwrap();
    let dir_guard = scratch("krige");
    let dir = dir_guard.path();
    proptest!(config(), |(e in edits())| {
        let input = dir.join("in.json");
        std::fs::write(&input, mutate(&base, &e, usize::MAX)).unwrap();
        one_line(ipp_experiment::krige::run(&input, &dir.join("out.json")))?;
    });
}

#[test]
fn eval_config() {
    let text = std::fs::read_to_string(root().join("configs/baselines.toml"))
        .unwrap()
        .replace(
            "\"datasets/intel-lab\"",
            &format!("\"{}\"", root().join("datasets/intel-lab").display()),
        );
    let dir_guard = scratch("eval");
    let dir = dir_guard.path();
    proptest!(config(), |(e in edits())| {
        let path = dir.join("eval.toml");
        std::fs::write(&path, mutate(text.as_bytes(), &e, usize::MAX)).unwrap();
        one_line(ipp_experiment::eval::EvalPlan::load(&path).map(|_| ()))?;
    });
}

#[test]
fn train_config() {
    let text = std::fs::read_to_string(root().join("configs/rl/rl21.toml"))
        .unwrap()
        .replace(
            "\"datasets/intel-lab\"",
            &format!("\"{}\"", root().join("datasets/intel-lab").display()),
        );
    let dir_guard = scratch("train");
    let dir = dir_guard.path();
    proptest!(config(), |(e in edits())| {
        let path = dir.join("train.toml");
        std::fs::write(&path, mutate(text.as_bytes(), &e, usize::MAX)).unwrap();
        one_line(ipp_experiment::train::check(&path).map(|_| ()))?;
    });
}

#[test]
fn model_card() {
    let base = std::fs::read(root().join("models/rl21.json")).unwrap();
    let dir_guard = scratch("card");
    let dir = dir_guard.path();
    let weights = dir.join("m.bpk");
    if !weights.exists() {
        std::fs::copy(root().join("models/rl21.bpk"), &weights).unwrap();
    }
    proptest!(config(), |(e in edits())| {
        std::fs::write(dir.join("m.json"), mutate(&base, &e, usize::MAX)).unwrap();
        one_line(ipp_experiment::TrainedPolicy::load(&weights, 15, 0.0).map(|_| ()))?;
    });
}

/// A small dataset to damage.
fn small_dataset(dir: &Path) {
    let n = 4;
    let data: Vec<f64> = (0..n * 16).map(|i| 20.0 + (i % 7) as f64 * 0.1).collect();
    let ds = ipp_fields::Dataset::new(n, 4, 4, data, None).unwrap();
    let split = ipp_fields::split::Split::random(n, 2, 1).unwrap();
    let mut meta = ipp_fields::dataset::Meta::new(
        ipp_fields::split::SplitKind::Random,
        ipp_fields::dataset::RandomSplit {
            seed: 1,
            train: split.train,
            test: split.test,
        },
        ipp_fields::split::Split::blocked(n, 2).unwrap(),
    );
    ds.save(dir, &mut meta).unwrap();
}

#[test]
fn dataset_meta_and_npy() {
    let good_guard = scratch("dataset-good");
    let good = good_guard.path();
    small_dataset(good);
    let meta = std::fs::read(good.join("meta.json")).unwrap();
    let npy = std::fs::read(good.join("temperature.npy")).unwrap();
    let dir_guard = scratch("dataset");
    let dir = dir_guard.path();
    proptest!(config(), |(e in edits(), which in 0u8..2)| {
        let (m, t) = if which == 0 {
            (mutate(&meta, &e, usize::MAX), npy.clone())
        } else {
            // The header and the first values.
            (meta.clone(), mutate(&npy, &e, 200))
        };
        std::fs::write(dir.join("meta.json"), m).unwrap();
        std::fs::write(dir.join("temperature.npy"), t).unwrap();
        one_line(ipp_fields::Dataset::load(dir).map(|_| ()))?;
    });
}

#[test]
fn checkpoint_state() {
    let run_guard = scratch("ckpt");
    let run = run_guard.path();
    let net = ipp_dqn::QNetConfig {
        channels: 1,
        height: 1,
        width: 4,
        scalars: 1,
        conv: vec![],
        scalar_width: 2,
        hidden: 4,
        actions: 2,
    };
    let cfg = ipp_dqn::DqnConfig::default().check().unwrap();
    let device = ipp_dqn::Backend::Flex.device().unwrap();
    let agent = ipp_dqn::Dqn::new(net, cfg, device.clone());
    let ckpt = agent.save_checkpoint(run, false).unwrap();
    let state = std::fs::read(ckpt.join("state.json")).unwrap();
    let latest = std::fs::read(run.join("latest")).unwrap();
    proptest!(config(), |(e in edits(), which in 0u8..2)| {
        let (s, l) = if which == 0 {
            (mutate(&state, &e, usize::MAX), latest.clone())
        } else {
            (state.clone(), mutate(&latest, &e, usize::MAX))
        };
        std::fs::write(ckpt.join("state.json"), s).unwrap();
        std::fs::write(run.join("latest"), l).unwrap();
        one_line(ipp_dqn::Dqn::resume(run, device.clone()).map(|_| ()))?;
    });
}

#[test]
fn raw_log_and_processed_csvs() {
    let raw = root().join("datasets/intel-lab/raw");
    let locations = ipp_fields::intel::read_mote_locations(&raw.join("mote_locs.txt")).unwrap();
    let mut log = String::new();
    for w in 0..4 {
        for mote in 1..=3 {
            log += &format!(
                "2004-03-01 {:02}:{:02}:00.1 {} {mote} {} 40.5 97.52 2.69\n",
                w / 2,
                (w % 2) * 30 + mote,
                w * 3 + mote,
                20.0 + mote as f64 * 0.3
            );
        }
    }
    let csv = std::fs::read(raw.join("intelTemperatureTrain.csv")).unwrap();
    let dir_guard = scratch("raw");
    let dir = dir_guard.path();
    for f in [
        "intelTemperatureTest.csv",
        "intelHumidityTrain.csv",
        "intelHumidityTest.csv",
    ] {
        std::fs::copy(raw.join(f), dir.join(f)).unwrap();
    }
    proptest!(config(), |(e in edits())| {
        let path = dir.join("data.txt");
        std::fs::write(&path, mutate(log.as_bytes(), &e, usize::MAX)).unwrap();
        one_line(ipp_fields::intel::read_raw_log(&path, &locations, &[], 0.5).map(|_| ()))?;
        std::fs::write(dir.join("intelTemperatureTrain.csv"), mutate(&csv, &e, 4000)).unwrap();
        let files = ipp_fields::intel::ProcessedFiles::in_dir(dir);
        one_line(ipp_fields::intel::read_processed(&files).map(|_| ()))?;
    });
}

#[test]
fn run_folder_csv_logs() {
    use ipp_experiment::train::{RunFolder, TrainRow, ValidationRow};
    let dir_guard = scratch("rows");
    let dir = dir_guard.path();
    let base = format!(
        "{}\n0,12,0.5,0.6,100.5,1,NaN\n1,24,0.25,0.55,101,0.9,0.01\n",
        <TrainRow as ipp_experiment::train::CsvRow>::HEADER
    );
    let folder = RunFolder::new(dir);
    proptest!(config(), |(e in edits())| {
        let text = mutate(base.as_bytes(), &e, usize::MAX);
        std::fs::write(dir.join("train.csv"), &text).unwrap();
        std::fs::write(dir.join("validation.csv"), &text).unwrap();
        one_line(folder.read_rows::<TrainRow>("train.csv"))?;
        one_line(folder.read_rows::<ValidationRow>("validation.csv"))?;
    });
}

/// A small evaluation's shard (2 test fields, 1 run, GS and LS-1).
fn small_shard(dir: &Path) -> PathBuf {
    let cfg = dir.join("eval.toml");
    std::fs::write(
        &cfg,
        format!(
            "dataset = \"{}\"\nfields = \"test\"\nlimit = 2\nruns = 1\nseed = 5\n\
             [[method]]\nname = \"GS\"\nkind = \"gs\"\n[[method]]\nname = \"LS-1\"\nkind = \"ls\"\nr = 1\n",
            root().join("datasets/intel-lab").display()
        ),
    )
    .unwrap();
    let plan = ipp_experiment::eval::EvalPlan::load(&cfg).unwrap();
    let part = dir.join("part");
    let shard = ipp_experiment::eval::Shard { index: 1, count: 1 };
    plan.run_shard(shard, &part, &|| {}).unwrap();
    part
}

#[test]
fn shard_file() {
    let dir_guard = scratch("shard");
    let dir = dir_guard.path();
    let part = small_shard(dir);
    let base = std::fs::read(part.join("shard.json")).unwrap();
    let fuzzed = dir.join("fuzzed");
    std::fs::create_dir_all(&fuzzed).unwrap();
    proptest!(config(), |(e in edits())| {
        std::fs::write(fuzzed.join("shard.json"), mutate(&base, &e, usize::MAX)).unwrap();
        one_line(ipp_experiment::eval::read_shards(std::slice::from_ref(&fuzzed)).map(|_| ()))?;
    });
}

#[test]
fn sweep_file() {
    let dir_guard = scratch("sweep");
    let dir = dir_guard.path();
    let base = dir.join("base.toml");
    std::fs::write(
        &base,
        format!(
            "dataset = \"{}\"\nactions = [2, 1]\nvalidation_fields = 2\n[network]\nconv = [2, 2]\n\
             scalar_width = 2\nhidden = 8\n[dqn]\ntotal_timesteps = 96\nseed = 5\n",
            root().join("datasets/intel-lab").display()
        ),
    )
    .unwrap();
    let text = format!(
        "base = \"{}\"\nout = \"{}\"\n[grid]\n\"dqn.seed\" = [1, 2]\n\"dqn.learning_rate\" = [0.01, 0.02]\n\
         [slurm]\ntime = \"00:10:00\"\ncpus-per-task = 1\n",
        base.display(),
        dir.join("out").display()
    );
    proptest!(config(), |(e in edits())| {
        let path = dir.join("sweep.toml");
        std::fs::write(&path, mutate(text.as_bytes(), &e, usize::MAX)).unwrap();
        one_line(ipp_experiment::sweep::Sweep::load(&path).map(|s| {
            let _ = s.slurm_script(&dir.join("out"), Path::new("/bin/ipp"), dir);
        }))?;
    });
}

#[test]
fn dataset_config() {
    let dir_guard = scratch("synthcfg");
    let dir = dir_guard.path();
    let text = "n = 3\nmean = 20.0\nseed = 1\n[grid]\nnx = 6\nny = 5\n[variogram]\nmodel = \"spherical\"\n\
                psill = 1.0\nrange = 3.0\nnugget = 0.0\n[split]\ndefault = \"random\"\nseed = 1\nn_train = 2\n";
    proptest!(config(), |(e in edits())| {
        let path = dir.join("synth.toml");
        std::fs::write(&path, mutate(text.as_bytes(), &e, usize::MAX)).unwrap();
        one_line(ipp_experiment::dataset::synth(&path, &dir.join("ds")).map(|_| ()))?;
    });
}
