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
        IppEnvConfig {
            episode: EpisodeConfig::default().check(32, 32).unwrap(),
            actions,
            reward: RewardConfig::default().check().unwrap(),
            extra_scalars: false,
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
        ..RewardConfig::default()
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

/// A policy that always answers the same action, counting its calls.
struct Always(usize, std::sync::atomic::AtomicUsize);

impl ipp_rl::Policy for Always {
    fn n_actions(&self) -> usize {
        2
    }
    fn action(&self, o: &ipp_rl::Observation) -> Result<usize, EnvError> {
        assert_eq!((o.channels, o.height, o.width), (3, 32, 32));
        self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(self.0)
    }
}

#[test]
fn selector_with_a_constant_policy_is_that_planner() {
    use ipp_planners::{LocalSearch, run_episode};
    use rand::{SeedableRng, rngs::StdRng};
    use std::sync::Arc;
    let f = fields();
    let cfg = EpisodeConfig::default().check(32, 32).unwrap();
    for (action, r) in [(0, 2.0), (1, 1.0)] {
        let policy = Arc::new(Always(action, Default::default()));
        let mut sel = ipp_env::Selector::new(&[2.0, 1.0], 15, policy.clone(), 0.0).unwrap();
        let a = run_episode(&f[0], &cfg, &mut sel, &mut StdRng::seed_from_u64(4)).unwrap();
        let b = run_episode(
            &f[0],
            &cfg,
            &mut LocalSearch::new(r),
            &mut StdRng::seed_from_u64(4),
        )
        .unwrap();
        assert_eq!(a, b, "action {action} = LS-{r}");
        assert_eq!(sel.chosen(), &[action; 12]);
        assert_eq!(policy.1.load(std::sync::atomic::Ordering::Relaxed), 12);
    }
    // A policy over the wrong number of actions, or a bad epsilon: errors.
    let p = Arc::new(Always(0, Default::default()));
    assert!(ipp_env::Selector::new(&[3.0, 2.0, 1.0], 15, p.clone(), 0.0).is_err());
    assert!(ipp_env::Selector::new(&[2.0, 1.0], 15, p, 1.5).is_err());
}

/// The non-myopic issue, item 1: the `improvement` reward pays each step
/// the normalised RMSE gain minus the priced travel, so an episode's return
/// is (RMSE_seeds - RMSE_T) / RMSE_seeds - lambda x travel / diagonal;
/// `final` pays that same total at the last step (0 before) on the same
/// trajectory; neither samples the other actions. The extra scalar is the
/// distance so far in grid diagonals over the budget.
#[test]
fn improvement_and_final_rewards_pay_the_episode_total() {
    use ipp_env::{RewardKind, grid_diagonal};
    let f = fields();
    let run = |kind, extra| {
        let mut e = IppEnv::new(
            f.iter().map(|v| v.as_slice()).collect(),
            IppEnvConfig {
                episode: EpisodeConfig::default().check(32, 32).unwrap(),
                actions: vec![2.0, 1.0],
                reward: RewardConfig {
                    kind,
                    lambda: 0.01,
                    scale: 2.0,
                    ..RewardConfig::default()
                }
                .check()
                .unwrap(),
                extra_scalars: extra,
            },
        )
        .unwrap();
        let obs = e.reset(5).unwrap();
        assert_eq!(obs.scalars.len(), if extra { 2 } else { 1 });
        let start = *e.episode().unwrap().records().last().unwrap();
        let (mut rewards, mut path) = (Vec::new(), Vec::new());
        loop {
            let s = e.step(rewards.len() % 2).unwrap();
            rewards.push(s.reward);
            let info = e.last_step().unwrap().clone();
            assert!(
                info.rmse[1 - info.action].is_nan(),
                "the other action is not sampled"
            );
            path.push((info.rmse[info.action], info.distance));
            if extra {
                let want = info.distance / grid_diagonal(32, 32) / 15.0;
                assert!((f64::from(s.observation.scalars[1]) - want).abs() < 1e-6);
            }
            if s.terminated {
                return (rewards, path, start);
            }
        }
    };
    let (imp, path, start) = run(RewardKind::Improvement, false);
    let (fin, fin_path, _) = run(RewardKind::Final, true);
    assert_eq!(path, fin_path, "the reward does not change the trajectory");
    let (rmse_t, d_t) = *path.last().unwrap();
    let total = 2.0
        * ((start.rmse - rmse_t) / start.rmse
            - 0.01 * (d_t - start.distance) / grid_diagonal(32, 32));
    let sum: f64 = imp.iter().sum();
    assert!((sum - total).abs() < 1e-9, "{sum} vs {total}");
    assert!(fin[..fin.len() - 1].iter().all(|&r| r == 0.0));
    assert!((fin[fin.len() - 1] - total).abs() < 1e-9);
    let bad = RewardConfig {
        lambda: -1.0,
        ..RewardConfig::default()
    };
    assert!(bad.check().is_err());
    let undefined = RewardConfig {
        c: 1.0,
        ..RewardConfig::default()
    };
    assert!(undefined.check().is_err(), "normalised with C <= 1");
}
