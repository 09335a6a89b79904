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
            let a = agent.act(&obs, 0.0).unwrap();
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
        ..DqnConfig::default()
    };
    let mut agent = Dqn::new(net, cfg, Device::flex());
    let mut episodes = 0;
    agent.learn(&mut env, 4000, |_| episodes += 1).unwrap();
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
        },
        Device::flex(),
    );
    let dir = std::env::temp_dir().join(format!("ipp-dqn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("q.bpk");
    a.save_weights(&path).unwrap();
    let mut b = Dqn::new(
        net,
        DqnConfig {
            seed: 4,
            ..DqnConfig::default()
        },
        Device::flex(),
    );
    let mut env = Corridor::new(6);
    let obs = env.reset(0).unwrap();
    assert_ne!(a.q_values(&obs).unwrap(), b.q_values(&obs).unwrap());
    b.load_weights(&path).unwrap();
    assert_eq!(a.q_values(&obs).unwrap(), b.q_values(&obs).unwrap());
    assert!(b.load_weights(&dir.join("missing.bpk")).is_err());
}
