//! The Rust side of the Python package's episode check (the Python issue,
//! item 4): episodes of `ipp_env::IppEnv` on the shipped dataset's train
//! split, recorded step by step in `crates/python/tests/fixtures/
//! episodes.json`, which `crates/python/tests/test_env.py` replays through
//! `ipp.env.PlannerSelectionEnv` with the same seed and actions.
//!
//! This test fails when the environment's episodes change; rewrite the
//! file with `IPP_BLESS=1 cargo test --release -p ipp-experiment --test
//! python_episodes` and review the diff.

#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use ipp_env::{IppEnv, IppEnvConfig, RewardConfig, RewardKind};
use ipp_fields::Dataset;
use ipp_fields::dataset::sha256_hex;
use ipp_planners::EpisodeConfig;
use ipp_rl::{Env, Observation};
use serde_json::{Value, json};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// SHA-256 of an observation: its planes' f32 values (little-endian) and
/// then its scalars'.
fn digest(o: &Observation) -> String {
    let bytes: Vec<u8> = o
        .planes
        .iter()
        .chain(&o.scalars)
        .flat_map(|v| v.to_le_bytes())
        .collect();
    sha256_hex(&bytes)
}

/// One recorded episode: the settings Python passes, then per step the
/// action, reward, RMSE, distance, field id and observation digest.
fn episode(ds: &Dataset, train: &[usize], name: &str, reward: RewardConfig, extra: bool) -> Value {
    let seed = 20_261_216u64;
    let actions = [2.0, 1.0];
    let cfg = IppEnvConfig {
        episode: EpisodeConfig::default().check(ds.nx(), ds.ny()).unwrap(),
        actions: actions.to_vec(),
        reward: reward.check().unwrap(),
        extra_scalars: extra,
    };
    let fields = train.iter().map(|&k| ds.field(k).unwrap()).collect();
    let mut env = IppEnv::new(fields, cfg).unwrap();
    let first = env.reset(seed).unwrap();
    let mut steps = Vec::new();
    for t in 0.. {
        // A fixed, mixed action sequence.
        let action = [0usize, 1, 1, 0, 1, 0, 0, 1][t % 8];
        let s = env.step(action).unwrap();
        let info = env.last_step().unwrap();
        steps.push(json!({
            "action": action,
            "reward": s.reward,
            "rmse": info.rmse[action],
            "distance": info.distance,
            "field": train[info.field],
            "terminated": s.terminated,
            "observation": digest(&s.observation),
        }));
        if s.terminated {
            break;
        }
    }
    json!({
        "name": name,
        "seed": seed,
        "actions": actions,
        "reward": {"kind": reward.kind.name(), "lambda": reward.lambda, "scale": reward.scale},
        "extra_scalars": extra,
        "reset_observation": digest(&first),
        "steps": steps,
    })
}

#[test]
fn episodes_for_the_python_package() {
    let (ds, meta) = Dataset::load(&root().join("datasets/intel-lab")).unwrap();
    let improvement = RewardConfig {
        kind: RewardKind::Improvement,
        lambda: 0.25,
        scale: 10.0,
        ..RewardConfig::default()
    };
    let got = json!({
        "dataset": "datasets/intel-lab",
        "split": "train",
        "episodes": [
            episode(&ds, &meta.train, "hallucination", RewardConfig::default(), false),
            episode(&ds, &meta.train, "improvement", improvement, true),
        ],
    });
    let path = root().join("crates/python/tests/fixtures/episodes.json");
    let text = serde_json::to_string_pretty(&got).unwrap() + "\n";
    if std::env::var_os("IPP_BLESS").is_some() {
        std::fs::write(&path, &text).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        text, want,
        "the environment's episodes changed; see this file's docs"
    );
}
