//! The DQN loop (stable-baselines3's algorithm and defaults).

use burn::grad_clipping::GradientClippingConfig;
use burn::nn::loss::{HuberLossConfig, Reduction};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::TensorData;
use ipp_rl::{Env, EnvError, Observation};
use rand::{RngExt, SeedableRng, rngs::StdRng};

use crate::net::{QNet, QNetConfig};
use crate::replay::Replay;

/// DQN settings; the defaults are stable-baselines3's (2.3 and later).
#[derive(Clone, Debug, PartialEq)]
pub struct DqnConfig {
    /// Adam's learning rate (SB3: 1e-4).
    pub learning_rate: f64,
    /// Replay capacity in transitions (SB3: 1e6; storage grows as needed).
    pub buffer_size: usize,
    /// Steps of pure exploration before learning (SB3 >= 2.3: 100; before
    /// 2.3, the paper's time: 50 000).
    pub learning_starts: u64,
    /// Minibatch size (SB3: 32).
    pub batch_size: usize,
    /// Discount (SB3: 0.99).
    pub gamma: f64,
    /// Environment steps between gradient updates (SB3: 4).
    pub train_freq: u64,
    /// Gradient steps per update (SB3: 1).
    pub gradient_steps: usize,
    /// Steps between hard target-network updates (SB3: 10 000).
    pub target_update_interval: u64,
    /// Fraction of the run over which epsilon decays linearly (SB3: 0.1).
    pub exploration_fraction: f64,
    /// Epsilon at the start (SB3: 1.0).
    pub exploration_initial_eps: f64,
    /// Epsilon after the decay (SB3: 0.05).
    pub exploration_final_eps: f64,
    /// Gradient-norm clipping (SB3: 10).
    pub max_grad_norm: f64,
    /// Double DQN targets (not in SB3's DQN; off by default).
    pub double_dqn: bool,
    /// Seed of burn's RNG and of every random choice.
    pub seed: u64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            learning_rate: 1e-4,
            buffer_size: 1_000_000,
            learning_starts: 100,
            batch_size: 32,
            gamma: 0.99,
            train_freq: 4,
            gradient_steps: 1,
            target_update_interval: 10_000,
            exploration_fraction: 0.1,
            exploration_initial_eps: 1.0,
            exploration_final_eps: 0.05,
            max_grad_norm: 10.0,
            double_dqn: false,
            seed: 0,
        }
    }
}

/// Errors of training.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DqnError {
    /// The environment failed.
    #[error("environment: {0}")]
    Env(#[from] EnvError),
    /// Observations disagree with the network's input shape.
    #[error("observation {got:?} does not match the network's input {want:?}")]
    Shape {
        /// What arrived.
        got: [usize; 4],
        /// What the network takes.
        want: [usize; 4],
    },
    /// A tensor could not be read back.
    #[error("tensor read-back: {0}")]
    Data(String),
}

/// One finished training episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeLog {
    /// Episode number, from 0.
    pub episode: usize,
    /// Environment steps so far.
    pub timesteps: u64,
    /// Sum of rewards.
    pub reward: f64,
    /// Epsilon at the episode's end.
    pub epsilon: f64,
    /// Mean loss of the gradient steps during the episode (NaN if none).
    pub loss: f64,
}

/// A DQN agent: online and target networks, optimizer, replay, counters.
pub struct Dqn {
    cfg: DqnConfig,
    net: QNetConfig,
    device: Device,
    ad: Device,
    online: QNet,
    target: QNet,
    optim: ModuleOptimizer,
    replay: Replay,
    rng: StdRng,
    timesteps: u64,
    total: u64,
}

impl Dqn {
    /// A fresh agent on `device` (plain; training uses its autodiff twin).
    pub fn new(net: QNetConfig, cfg: DqnConfig, device: Device) -> Self {
        device.seed(cfg.seed);
        let ad = device.clone().autodiff();
        let online = net.init(&ad);
        let target = online.valid();
        let optim = AdamConfig::new()
            .with_grad_clipping(Some(GradientClippingConfig::Norm(cfg.max_grad_norm as f32)))
            .init();
        Dqn {
            replay: Replay::new(cfg.buffer_size),
            rng: StdRng::seed_from_u64(cfg.seed ^ 0x9e37_79b9_7f4a_7c15),
            cfg,
            net,
            device,
            ad,
            online,
            target,
            optim,
            timesteps: 0,
            total: 1,
        }
    }

    /// Environment steps taken.
    pub fn timesteps(&self) -> u64 {
        self.timesteps
    }

    /// The replay buffer.
    pub fn replay(&self) -> &Replay {
        &self.replay
    }

    /// Epsilon now (linear decay over `exploration_fraction` of the run).
    pub fn epsilon(&self) -> f64 {
        let c = &self.cfg;
        let progress = self.timesteps as f64 / self.total.max(1) as f64;
        let frac = (progress / c.exploration_fraction.max(1e-12)).min(1.0);
        c.exploration_initial_eps + frac * (c.exploration_final_eps - c.exploration_initial_eps)
    }

    fn check(&self, o: &Observation) -> Result<(), DqnError> {
        let want = [
            self.net.channels,
            self.net.height,
            self.net.width,
            self.net.scalars,
        ];
        let got = [o.channels, o.height, o.width, o.scalars.len()];
        if got != want || o.planes.len() != o.channels * o.height * o.width {
            return Err(DqnError::Shape { got, want });
        }
        Ok(())
    }

    fn batch(&self, obs: &[&Observation], device: &Device) -> (Tensor<4>, Tensor<2>) {
        let b = obs.len();
        let (c, h, w, s) = (
            self.net.channels,
            self.net.height,
            self.net.width,
            self.net.scalars.max(1),
        );
        let mut planes = Vec::with_capacity(b * c * h * w);
        let mut scalars = Vec::with_capacity(b * s);
        for o in obs {
            planes.extend_from_slice(&o.planes);
            // Exactly `s` scalars per observation (zeros if it has none).
            for k in 0..s {
                scalars.push(o.scalars.get(k).copied().unwrap_or(0.0));
            }
        }
        (
            Tensor::from_data(TensorData::new(planes, [b, c, h, w]), device),
            Tensor::from_data(TensorData::new(scalars, [b, s]), device),
        )
    }

    /// Q-values of one observation (plain device, no gradients).
    pub fn q_values(&self, o: &Observation) -> Result<Vec<f32>, DqnError> {
        self.check(o)?;
        let model = self.online.valid();
        let (p, s) = self.batch(&[o], &self.device);
        model
            .forward(p, s)
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| DqnError::Data(format!("{e:?}")))
    }

    /// An epsilon-greedy action (`epsilon = 0`: greedy).
    pub fn act(&mut self, o: &Observation, epsilon: f64) -> Result<usize, DqnError> {
        if self.rng.random::<f64>() < epsilon {
            return Ok(self.rng.random_range(0..self.net.actions));
        }
        let q = self.q_values(o)?;
        Ok(argmax(&q))
    }

    /// Trains for `timesteps` environment steps; `on_episode` sees every
    /// finished episode.
    pub fn learn(
        &mut self,
        env: &mut dyn Env,
        timesteps: u64,
        mut on_episode: impl FnMut(&EpisodeLog),
    ) -> Result<(), DqnError> {
        self.total = self.timesteps + timesteps;
        let end = self.total;
        let mut obs = env.reset(self.rng.random())?;
        self.check(&obs)?;
        let mut seq = self.replay.push_obs(obs.clone());
        let (mut ep_reward, mut losses, mut episode) = (0.0, Vec::new(), 0usize);
        while self.timesteps < end {
            let eps = self.epsilon();
            let a = self.act(&obs, eps)?;
            let step = env.step(a)?;
            let next = self.replay.push_obs(step.observation.clone());
            self.replay.push(seq, a, step.reward, next, step.terminated);
            ep_reward += step.reward;
            self.timesteps += 1;
            if self.timesteps > self.cfg.learning_starts
                && self.timesteps.is_multiple_of(self.cfg.train_freq.max(1))
            {
                for _ in 0..self.cfg.gradient_steps {
                    if let Some(l) = self.train_step()? {
                        losses.push(l);
                    }
                }
            }
            if self
                .timesteps
                .is_multiple_of(self.cfg.target_update_interval.max(1))
            {
                self.target = self.online.valid();
            }
            if step.terminated || step.truncated {
                let loss = if losses.is_empty() {
                    f64::NAN
                } else {
                    losses.iter().sum::<f64>() / losses.len() as f64
                };
                on_episode(&EpisodeLog {
                    episode,
                    timesteps: self.timesteps,
                    reward: ep_reward,
                    epsilon: eps,
                    loss,
                });
                episode += 1;
                ep_reward = 0.0;
                losses.clear();
                obs = env.reset(self.rng.random())?;
                seq = self.replay.push_obs(obs.clone());
            } else {
                obs = step.observation;
                seq = next;
            }
        }
        Ok(())
    }

    /// Saves the online network's weights to `path` (burnpack), through a
    /// temporary file and a rename.
    pub fn save_weights(&self, path: &std::path::Path) -> Result<(), DqnError> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
        self.online
            .valid()
            .save_file(&tmp)
            .map_err(|e| DqnError::Data(format!("{}: {e:?}", tmp.display())))?;
        // burn may add its extension; find what it wrote.
        let written = if tmp.exists() {
            tmp.clone()
        } else {
            tmp.with_extension(format!(
                "{}.bpk",
                tmp.extension()
                    .map(|e| e.to_string_lossy())
                    .unwrap_or_default()
            ))
        };
        std::fs::rename(&written, path)
            .map_err(|e| DqnError::Data(format!("{}: {e}", path.display())))
    }

    /// Loads weights saved by [`Dqn::save_weights`] into both networks.
    pub fn load_weights(&mut self, path: &std::path::Path) -> Result<(), DqnError> {
        let online = self
            .net
            .init(&self.ad)
            .try_load_file(path)
            .map_err(|e| DqnError::Data(format!("{}: {e:?}", path.display())))?;
        self.target = online.valid();
        self.online = online;
        Ok(())
    }

    /// Stores a transition (both observations) in the replay buffer, for
    /// callers that drive the environment themselves.
    pub fn remember(
        &mut self,
        obs: &Observation,
        action: usize,
        reward: f64,
        next: &Observation,
        done: bool,
    ) {
        let a = self.replay.push_obs(obs.clone());
        let b = self.replay.push_obs(next.clone());
        self.replay.push(a, action, reward, b, done);
    }

    /// One gradient step on a minibatch from the replay buffer (with the
    /// target network's forward); `None` while the buffer holds fewer than
    /// a batch. Returns the loss.
    pub fn gradient_step(&mut self) -> Result<Option<f64>, DqnError> {
        self.train_step()
    }

    /// One gradient step on a minibatch; `None` while the buffer is smaller
    /// than a batch.
    fn train_step(&mut self) -> Result<Option<f64>, DqnError> {
        let b = self.cfg.batch_size;
        if self.replay.len() < b {
            return Ok(None);
        }
        let batch = self.replay.sample(b, &mut self.rng);
        if batch.len() < b {
            return Ok(None);
        }
        let obs: Vec<&Observation> = batch.iter().map(|t| t.0).collect();
        let next: Vec<&Observation> = batch.iter().map(|t| t.3).collect();
        let actions: Vec<i64> = batch.iter().map(|t| t.1 as i64).collect();
        let rewards: Vec<f32> = batch.iter().map(|t| t.2).collect();
        let not_done: Vec<f32> = batch.iter().map(|t| if t.4 { 0.0 } else { 1.0 }).collect();
        // Targets on the plain device.
        let (np, ns) = self.batch(&next, &self.device);
        let next_q = self.target.forward(np.clone(), ns.clone());
        let best: Tensor<2> = if self.cfg.double_dqn {
            let online = self.online.valid();
            let pick = online.forward(np, ns).argmax(1);
            next_q.gather(1, pick)
        } else {
            next_q.max_dim(1)
        };
        let r = Tensor::<2>::from_data(TensorData::new(rewards, [b, 1]), &self.device);
        let nd = Tensor::<2>::from_data(TensorData::new(not_done, [b, 1]), &self.device);
        let y = r + nd * best * self.cfg.gamma;
        let y = Tensor::<2>::from_data(y.into_data(), &self.ad);
        // Q(s, a) on the autodiff device.
        let (p, s) = self.batch(&obs, &self.ad);
        let q = self.online.forward(p, s);
        let a = Tensor::<2, Int>::from_data(TensorData::new(actions, [b, 1]), &self.ad);
        let q_sa = q.gather(1, a);
        let loss = HuberLossConfig::new(1.0)
            .init()
            .forward(q_sa, y, Reduction::Mean);
        let value = loss
            .clone()
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| DqnError::Data(format!("{e:?}")))?
            .first()
            .copied()
            .unwrap_or(f32::NAN);
        let grads = GradientsParams::from_grads(loss.backward(), &self.online);
        self.online = self
            .optim
            .step(self.cfg.learning_rate, self.online.clone(), grads);
        Ok(Some(f64::from(value)))
    }
}

fn argmax(q: &[f32]) -> usize {
    let mut best = 0;
    for (i, v) in q.iter().enumerate() {
        if *v > q[best] {
            best = i;
        }
    }
    best
}
