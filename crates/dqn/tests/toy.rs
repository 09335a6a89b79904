//! The trainer learns the toy corridor with a tiny network.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use burn::prelude::Device;
use ipp_dqn::{Dqn, DqnConfig, QNetConfig};
use ipp_rl::Env;
use ipp_rl::toy::Corridor;
use rand::{RngExt, SeedableRng, rngs::StdRng};

fn greedy_return(agent: &mut Dqn, env: &mut Corridor, episodes: u64) -> f64 {
    let mut total = 0.0;
    for e in 0..episodes {
        let mut obs = env.reset(1000 + e).unwrap();
        loop {
            let a = agent.greedy(&obs).unwrap();
            let s = env.step(a).unwrap();
            total += s.reward;
            if s.terminated || s.truncated {
                break;
            }
            obs = s.observation;
        }
    }
    total / episodes as f64
}

fn random_return(env: &mut Corridor, episodes: u64) -> f64 {
    let mut rng = StdRng::seed_from_u64(5);
    let mut total = 0.0;
    for e in 0..episodes {
        env.reset(1000 + e).unwrap();
        loop {
            let s = env.step(rng.random_range(0..2)).unwrap();
            total += s.reward;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    total / episodes as f64
}

#[test]
fn learns_the_corridor() {
    let len = 8;
    let mut env = Corridor::new(len);
    let net = QNetConfig {
        channels: 1,
        height: 1,
        width: len,
        scalars: 1,
        conv: vec![],
        scalar_width: 4,
        hidden: 32,
        actions: 2,
    };
    let cfg = DqnConfig {
        learning_rate: 1e-3,
        buffer_size: 5000,
        learning_starts: 200,
        target_update_interval: 250,
        exploration_fraction: 0.3,
        gamma: 0.95,
        seed: 1,
        total_timesteps: 4000,
        ..DqnConfig::default()
    };
    let mut agent = Dqn::new(net, cfg.check().unwrap(), Device::flex());
    let mut episodes = 0;
    agent.learn(&mut env, |_| episodes += 1).unwrap();
    assert!(episodes > 50);
    let greedy = greedy_return(&mut agent, &mut env, 30);
    let random = random_return(&mut env, 30);
    assert!(greedy > random + 0.4, "greedy {greedy} vs random {random}");
    assert!(greedy > 0.8, "greedy {greedy}");
}

#[test]
fn conv_network_shapes() {
    use burn::prelude::*;
    // The paper's layout with tiny widths: 3 x 32 x 32 planes, one scalar.
    let net = QNetConfig {
        conv: vec![2, 2, 4, 4],
        hidden: 16,
        ..QNetConfig::paper(3, 3)
    };
    let device = Device::flex();
    let q = net.init(&device);
    let out = q.forward(
        Tensor::zeros([2, 3, 32, 32], &device),
        Tensor::zeros([2, 1], &device),
    );
    assert_eq!(out.dims(), [2, 3]);
    let paper = QNetConfig::paper(3, 2);
    assert_eq!(
        (paper.conv.clone(), paper.hidden, paper.scalar_width),
        (vec![64, 128, 256, 256], 1024, 8)
    );
}

#[test]
fn weights_round_trip() {
    let net = QNetConfig {
        channels: 1,
        height: 1,
        width: 6,
        scalars: 1,
        conv: vec![],
        scalar_width: 4,
        hidden: 8,
        actions: 2,
    };
    let a = Dqn::new(
        net.clone(),
        DqnConfig {
            seed: 3,
            ..DqnConfig::default()
        }
        .check()
        .unwrap(),
        Device::flex(),
    );
    let dir_guard = tmp_dir("weights");
    let dir = dir_guard.path();
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("q.bpk");
    a.save_weights(&path).unwrap();
    let mut b = Dqn::new(
        net,
        DqnConfig {
            seed: 4,
            ..DqnConfig::default()
        }
        .check()
        .unwrap(),
        Device::flex(),
    );
    let mut env = Corridor::new(6);
    let obs = env.reset(0).unwrap();
    assert_ne!(a.q_values(&obs).unwrap(), b.q_values(&obs).unwrap());
    b.load_weights(&path).unwrap();
    assert_eq!(a.q_values(&obs).unwrap(), b.q_values(&obs).unwrap());
    assert!(b.load_weights(&dir.join("missing.bpk")).is_err());
}

fn toy_agent(seed: u64) -> (Dqn, Corridor) {
    let len = 6;
    let net = QNetConfig {
        channels: 1,
        height: 1,
        width: len,
        scalars: 1,
        conv: vec![],
        scalar_width: 4,
        hidden: 16,
        actions: 2,
    };
    let cfg = DqnConfig {
        learning_rate: 1e-3,
        buffer_size: 400,
        learning_starts: 50,
        target_update_interval: 100,
        exploration_fraction: 0.5,
        total_timesteps: 900,
        seed,
        ..DqnConfig::default()
    };
    (
        Dqn::new(net, cfg.check().unwrap(), Device::flex()),
        Corridor::new(len),
    )
}

fn bits(logs: &[ipp_dqn::EpisodeLog]) -> Vec<(u64, u64, u64, u64, u64)> {
    logs.iter()
        .map(|l| {
            (
                l.episode,
                l.timesteps,
                l.reward.to_bits(),
                l.loss.to_bits(),
                l.epsilon.to_bits(),
            )
        })
        .collect()
}

/// A scratch folder `ipp-dqn-<name>-*` in the temp folder, removed when
/// dropped (also when the test fails).
fn tmp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("ipp-dqn-{name}-"))
        .tempdir()
        .unwrap()
}

#[test]
fn resume_with_replay_is_bit_identical() {
    let dir_guard = tmp_dir("resume");
    let dir = dir_guard.path();
    let probe = Corridor::new(6).reset(7).unwrap();
    // Reference: one uninterrupted run, checkpointed half way.
    let (mut a, mut env) = toy_agent(11);
    while a.timesteps() < 450 {
        a.train_episode(&mut env).unwrap();
    }
    let at = a.timesteps();
    a.save_checkpoint(dir, true).unwrap();
    let mut rest_a = Vec::new();
    a.learn(&mut env, |l| rest_a.push(l.clone())).unwrap();
    // The buffer was full and wrapping (capacity 400) when saved.
    assert!(a.replay().len() == 400);

    let (mut b, resumed) = Dqn::resume(dir, Device::flex()).unwrap();
    assert!(resumed.replay_restored);
    assert_eq!(b.timesteps(), at);
    let mut env = Corridor::new(6);
    let mut rest_b = Vec::new();
    b.learn(&mut env, |l| rest_b.push(l.clone())).unwrap();
    assert!(rest_a.iter().any(|l| l.loss.is_finite()));
    assert_eq!(bits(&rest_a), bits(&rest_b));
    assert_eq!(a.q_values(&probe).unwrap(), b.q_values(&probe).unwrap());
    assert_eq!(a.gradient_steps(), b.gradient_steps());
    assert_eq!(a.replay(), b.replay());

    // A second checkpoint replaces the first; `latest` names it.
    b.save_checkpoint(dir, false).unwrap();
    let latest = std::fs::read_to_string(dir.join("latest")).unwrap();
    let ckpts: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("ckpt-"))
        .collect();
    assert_eq!(ckpts.len(), 1);
    assert_eq!(ckpts[0].file_name().to_string_lossy(), latest.trim());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn resume_without_replay_starts_empty_and_continues() {
    let dir_guard = tmp_dir("noreplay");
    let dir = dir_guard.path();
    let probe = Corridor::new(6).reset(7).unwrap();
    let (mut a, mut env) = toy_agent(12);
    while a.timesteps() < 300 {
        a.train_episode(&mut env).unwrap();
    }
    a.save_checkpoint(dir, false).unwrap();
    assert!(
        !std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .any(|e| e.path().join("replay.bin").exists())
    );
    let (mut b, resumed) = Dqn::resume(dir, Device::flex()).unwrap();
    assert!(!resumed.replay_restored);
    assert!(b.replay().is_empty());
    // Same weights and counters, so the same greedy values.
    assert_eq!(a.q_values(&probe).unwrap(), b.q_values(&probe).unwrap());
    assert_eq!((a.timesteps(), a.episodes()), (b.timesteps(), b.episodes()));
    let mut env = Corridor::new(6);
    b.learn(&mut env, |_| {}).unwrap();
    assert!(b.finished());
    assert!(b.replay().len() > 32);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_checkpoints_are_errors() {
    let dir_guard = tmp_dir("bad");
    let dir = dir_guard.path();
    assert!(Dqn::resume(dir, Device::flex()).is_err());
    let (a, _) = toy_agent(13);
    let ck = a.save_checkpoint(dir, true).unwrap();
    // A truncated replay buffer and a corrupt state file are errors.
    let rp = ck.join("replay.bin");
    let bytes = std::fs::read(&rp).unwrap();
    std::fs::write(&rp, &bytes[..bytes.len() / 2]).unwrap();
    let e = Dqn::resume(dir, Device::flex()).err().unwrap().to_string();
    assert!(e.contains("replay.bin") && e.contains("manifest"), "{e}");
    std::fs::write(&rp, &bytes).unwrap();
    assert!(Dqn::resume(dir, Device::flex()).is_ok());
    std::fs::write(ck.join("state.json"), "{").unwrap();
    let e = Dqn::resume(dir, Device::flex()).err().unwrap().to_string();
    assert!(e.contains("state.json"), "{e}");
    std::fs::write(dir.join("latest"), "../x").unwrap();
    assert!(Dqn::resume(dir, Device::flex()).is_err());
    let _ = std::fs::remove_dir_all(dir);
}

/// Reliability, resume trusts edited files: a `state.json` edited into
/// other valid counters (which once cut train.csv from 125 rows to 1), a
/// flipped byte in the weights, an added or a removed file: each refused
/// by the checkpoint's manifest, naming the file.
#[test]
fn tampered_checkpoints_are_refused_by_their_manifest() {
    let dir_guard = tmp_dir("tamper");
    let dir = dir_guard.path();
    let (a, _) = toy_agent(13);
    let ck = a.save_checkpoint(dir, false).unwrap();
    assert!(ck.join(ipp_dqn::MANIFEST).is_file());
    let sp = ck.join("state.json");
    let state = std::fs::read_to_string(&sp).unwrap();
    let edited = state.replacen("\"episodes\": ", "\"episodes\": 1", 1);
    assert_ne!(edited, state);
    std::fs::write(&sp, &edited).unwrap();
    let e = Dqn::resume(dir, Device::flex()).err().unwrap().to_string();
    assert!(
        e.contains("state.json") && e.contains("does not match the manifest"),
        "{e}"
    );
    std::fs::write(&sp, &state).unwrap();
    let wp = ck.join("online.bpk");
    let mut w = std::fs::read(&wp).unwrap();
    let mid = w.len() / 2;
    w[mid] ^= 1;
    std::fs::write(&wp, &w).unwrap();
    let e = Dqn::resume(dir, Device::flex()).err().unwrap().to_string();
    assert!(e.contains("online.bpk"), "{e}");
    w[mid] ^= 1;
    std::fs::write(&wp, &w).unwrap();
    std::fs::write(ck.join("extra.txt"), "x").unwrap();
    let e = Dqn::resume(dir, Device::flex()).err().unwrap().to_string();
    assert!(
        e.contains("extra.txt") && e.contains("not in the checkpoint's manifest"),
        "{e}"
    );
    std::fs::remove_file(ck.join("extra.txt")).unwrap();
    std::fs::remove_file(ck.join("target.bpk")).unwrap();
    let e = Dqn::resume(dir, Device::flex()).err().unwrap().to_string();
    assert!(e.contains("target.bpk") && e.contains("missing"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}
