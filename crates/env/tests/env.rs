//! The IPP environment on synthetic fields, and the reward on hand-made cases.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ipp_env::{IppEnv, IppEnvConfig, RewardConfig, reward};
use ipp_planners::EpisodeConfig;
use ipp_rl::{Env, EnvError};

fn fields() -> Vec<Vec<f64>> {
    (0..3)
        .map(|f| {
            (0..1024)
                .map(|k| {
                    let (x, y) = ((k % 32) as f64, (k / 32) as f64);
                    20.0 + 2.0 * ((x + f as f64 * 3.0) / 5.0).sin() * (y / 7.0).cos() + 0.05 * x
                })
                .collect()
        })
        .collect()
}

fn env(fields: &[Vec<f64>], actions: Vec<f64>) -> IppEnv<'_> {
    IppEnv::new(
        fields.iter().map(|f| f.as_slice()).collect(),
        32,
        32,
        IppEnvConfig {
            episode: EpisodeConfig::default(),
            actions,
            reward: RewardConfig::default(),
        },
    )
    .unwrap()
}

#[test]
fn reward_follows_the_formula() {
    let cfg = RewardConfig {
        c: 1.5,
        beta: 4.0 * std::f64::consts::E,
        normalise: true,
        scale: 1.0,
    };
    let r = reward(0.6, 0.8, &[0.9, 1.0], &cfg).unwrap();
    assert!((r - 0.6 / 0.7f64.powf(cfg.beta)).abs() < 1e-12 * r.abs());
    let scaled = RewardConfig { scale: 1e4, ..cfg };
    let rs = reward(0.6, 0.8, &[0.9, 1.0], &scaled).unwrap();
    assert!((rs - 1e4 * r).abs() < 1e-12 * rs.abs(), "scale multiplies");
    let r = reward(0.6, 0.8, &[0.7, 1.0], &cfg).unwrap();
    assert!(
        (r + 0.6 / 0.7f64.powf(cfg.beta)).abs() < 1e-12 * r.abs(),
        "worse than the best alternative: negative"
    );
    assert!(reward(0.6, 0.8, &[0.8], &cfg).unwrap() > 0.0, "sgn(0) = 1");
    assert!(reward(0.6, 1.5, &[0.8], &cfg).is_err(), "C - RMSE = 0");
    assert!(reward(0.6, f64::NAN, &[0.8], &cfg).is_err());
    assert!(
        reward(1.0, 0.8, &[], &cfg).unwrap() > 0.0,
        "a single action"
    );
}

#[test]
fn observation_and_episode_protocol() {
    let f = fields();
    let mut e = env(&f, vec![2.0, 1.0]);
    assert_eq!(e.n_actions(), 2);
    let obs = e.reset(7).unwrap();
    assert_eq!((obs.channels, obs.height, obs.width), (3, 32, 32));
    assert!((obs.scalars[0] - 3.0 / 15.0).abs() < 1e-6);
    let m = obs.plane(0);
    let mean: f32 = m.iter().sum::<f32>() / 1024.0;
    assert!(mean.abs() < 1e-4, "M standardised");
    let v = obs.plane(1);
    assert!(v.iter().all(|&x| (0.0..=1.0).contains(&x)));
    assert!(v.contains(&1.0));
    assert_eq!(v[3 * 32 + 3], 0.0, "no variance at a sample");
    let p = obs.plane(2);
    assert_eq!(p.iter().sum::<f32>(), 1.0);
    assert_eq!(p[3 * 32 + 3], 1.0, "robot at the last seed");
    let mut decisions = 0;
    let mut rewards = Vec::new();
    loop {
        let s = e.step(decisions % 2).unwrap();
        decisions += 1;
        rewards.push(s.reward);
        let info = e.last_step().unwrap().clone();
        assert_eq!(info.rmse.len(), 2);
        // Delta is the other action's normalised RMSE minus the taken one's.
        let taken = (decisions - 1) % 2;
        let rmse0 = info.rmse[taken] / info.rho;
        assert!((info.delta - (info.rmse[1 - taken] - info.rmse[taken]) / rmse0).abs() < 1e-9);
        assert_eq!(s.reward > 0.0, info.delta >= 0.0);
        if s.terminated {
            break;
        }
        assert!((s.observation.scalars[0] - (3 + decisions) as f32 / 15.0).abs() < 1e-6);
    }
    assert_eq!(decisions, 12, "decisions at samples 4..15");
    assert!(rewards.iter().all(|r| r.is_finite()));
    assert!(matches!(e.step(0), Err(EnvError::NotRunning)));
    assert!(matches!(e.step(5), Err(EnvError::BadAction { .. })));
}

#[test]
fn same_seed_same_trajectory() {
    let f = fields();
    let run = |seed| {
        let mut e = env(&f, vec![3.0, 2.0, 1.0]);
        e.reset(seed).unwrap();
        let mut out = Vec::new();
        loop {
            let s = e.step(out.len() % 3).unwrap();
            out.push((s.reward, e.episode().map(|ep| ep.robot())));
            if s.terminated {
                return out;
            }
        }
    };
    assert_eq!(run(11), run(11));
}
