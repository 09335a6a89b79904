//! The DQN loop (stable-baselines3's algorithm and defaults).

use crate::config::{CheckedDqnConfig, DqnConfig};
use crate::error::DqnError;
use crate::net::{QNet, QNetConfig};
use crate::replay::Replay;
use burn::grad_clipping::GradientClippingConfig;
use burn::nn::loss::{HuberLossConfig, Reduction};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::TensorData;
use ipp_rl::{Env, Observation};
use rand::{Rng, RngExt, SeedableRng, rngs::StdRng};

/// An episode played by [`Dqn::evaluate`].
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Played {
    /// Sum of rewards.
    pub reward: f64,
    /// Steps.
    pub steps: u64,
}

/// One finished training episode.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeLog {
    /// Episode number, from 0.
    pub episode: u64,
    /// Environment steps so far.
    pub timesteps: u64,
    /// Steps of this episode.
    pub steps: u64,
    /// Sum of rewards.
    pub reward: f64,
    /// Epsilon at the episode's last step.
    pub epsilon: f64,
    /// Mean loss of the gradient steps during the episode (NaN if none).
    pub loss: f64,
}

/// Random streams: every draw at counter `n` of kind `kind` comes from its
/// own generator, so a run's randomness is a function of its counters and
/// a checkpoint needs no generator state.
pub(crate) fn stream(seed: u64, kind: u64, n: u64) -> StdRng {
    StdRng::seed_from_u64(splitmix(
        splitmix(seed ^ kind.wrapping_mul(0x9e37_79b9_7f4a_7c15)) ^ n,
    ))
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const STREAM_ACT: u64 = 1;
const STREAM_RESET: u64 = 2;
const STREAM_BATCH: u64 = 3;

/// A DQN agent: online and target networks, optimizer, replay, counters.
///
/// Randomness: burn's RNG (seeded from [`DqnConfig::seed`]) draws the
/// initial weights; exploration at step `t`, the reset seed of episode `e`
/// and the minibatch of gradient step `g` come from generators seeded by
/// (seed, t), (seed, e) and (seed, g). A run is therefore a function of its
/// config, and a checkpoint (weights, optimizer, counters, optionally the
/// replay buffer) resumes it bit-identically.
pub struct Dqn {
    pub(crate) cfg: DqnConfig,
    pub(crate) net: QNetConfig,
    pub(crate) device: Device,
    pub(crate) ad: Device,
    pub(crate) online: QNet,
    pub(crate) target: QNet,
    pub(crate) optim: ModuleOptimizer,
    pub(crate) replay: Replay,
    pub(crate) timesteps: u64,
    pub(crate) episodes: u64,
    pub(crate) grad_steps: u64,
}

impl Dqn {
    /// A fresh agent on `device` (plain; training uses its autodiff twin),
    /// with checked settings ([`DqnConfig::check`]).
    pub fn new(net: QNetConfig, cfg: CheckedDqnConfig, device: Device) -> Self {
        let cfg = cfg.into_inner();
        device.seed(cfg.seed);
        let ad = device.clone().autodiff();
        let online = net.init(&ad);
        let target = online.valid();
        let optim = AdamConfig::new()
            .with_grad_clipping(Some(GradientClippingConfig::Norm(cfg.max_grad_norm as f32)))
            .init();
        Dqn {
            replay: Replay::new(cfg.buffer_size),
            cfg,
            net,
            device,
            ad,
            online,
            target,
            optim,
            timesteps: 0,
            episodes: 0,
            grad_steps: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &DqnConfig {
        &self.cfg
    }

    /// The network's shape.
    pub fn net_config(&self) -> &QNetConfig {
        &self.net
    }

    /// Environment steps taken.
    pub fn timesteps(&self) -> u64 {
        self.timesteps
    }

    /// Training episodes finished.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// Gradient steps taken.
    pub fn gradient_steps(&self) -> u64 {
        self.grad_steps
    }

    /// The replay buffer.
    pub fn replay(&self) -> &Replay {
        &self.replay
    }

    /// True once the run has reached `total_timesteps`.
    pub fn finished(&self) -> bool {
        self.timesteps >= self.cfg.total_timesteps
    }

    /// Epsilon now (linear decay over `exploration_fraction` of
    /// `total_timesteps`).
    pub fn epsilon(&self) -> f64 {
        let c = &self.cfg;
        // Checked: total_timesteps >= 1, exploration_fraction in (0, 1].
        let progress = self.timesteps as f64 / c.total_timesteps as f64;
        let frac = (progress / c.exploration_fraction).min(1.0);
        c.exploration_initial_eps + frac * (c.exploration_final_eps - c.exploration_initial_eps)
    }

    fn check(&self, o: &Observation) -> Result<(), DqnError> {
        self.net.check(o)
    }

    fn batch(&self, obs: &[&Observation], device: &Device) -> (Tensor<4>, Tensor<2>) {
        self.net.batch(obs, device)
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
            .map_err(|e| DqnError::Data(e.to_string()))
    }

    /// The greedy action (ties to the lowest index).
    pub fn greedy(&self, o: &Observation) -> Result<usize, DqnError> {
        Ok(argmax(&self.q_values(o)?))
    }

    /// An epsilon-greedy action drawn with `rng` (`epsilon = 0`: greedy).
    pub fn act(
        &self,
        o: &Observation,
        epsilon: f64,
        rng: &mut impl Rng,
    ) -> Result<usize, DqnError> {
        if epsilon > 0.0 && rng.random::<f64>() < epsilon {
            return Ok(rng.random_range(0..self.net.actions));
        }
        self.greedy(o)
    }

    /// Trains until `total_timesteps` (finishing the episode that reaches
    /// it); `on_episode` sees every finished episode.
    pub fn learn(
        &mut self,
        env: &mut dyn Env,
        mut on_episode: impl FnMut(&EpisodeLog),
    ) -> Result<(), DqnError> {
        while !self.finished() {
            let log = self.train_episode(env)?;
            on_episode(&log);
        }
        Ok(())
    }

    /// Runs one training episode: epsilon-greedy acting, storing every
    /// transition, a gradient step every `train_freq` steps after
    /// `learning_starts`, hard target updates every
    /// `target_update_interval` steps.
    pub fn train_episode(&mut self, env: &mut dyn Env) -> Result<EpisodeLog, DqnError> {
        let reset_seed = stream(self.cfg.seed, STREAM_RESET, self.episodes).random();
        let mut obs = env.reset(reset_seed)?;
        self.check(&obs)?;
        let mut seq = self.replay.push_obs(obs.clone());
        let (mut reward, mut loss_sum, mut n_loss, mut steps) = (0.0, 0.0, 0u64, 0);
        let mut eps;
        loop {
            eps = self.epsilon();
            let a = self.act(
                &obs,
                eps,
                &mut stream(self.cfg.seed, STREAM_ACT, self.timesteps),
            )?;
            let step = env.step(a)?;
            self.check(&step.observation)?;
            let next = self.replay.push_obs(step.observation.clone());
            self.replay.push(seq, a, step.reward, next, step.terminated);
            reward += step.reward;
            steps += 1;
            self.timesteps += 1;
            if self.timesteps > self.cfg.learning_starts
                && self.timesteps.is_multiple_of(self.cfg.train_freq)
            {
                for _ in 0..self.cfg.gradient_steps {
                    if let Some(l) = self.train_step()? {
                        loss_sum += l;
                        n_loss += 1;
                    }
                }
            }
            if self
                .timesteps
                .is_multiple_of(self.cfg.target_update_interval)
            {
                self.target = self.online.valid();
            }
            if step.terminated || step.truncated {
                break;
            }
            obs = step.observation;
            seq = next;
        }
        let log = EpisodeLog {
            episode: self.episodes,
            timesteps: self.timesteps,
            steps,
            reward,
            epsilon: eps,
            loss: if n_loss == 0 {
                f64::NAN
            } else {
                loss_sum / n_loss as f64
            },
        };
        self.episodes += 1;
        Ok(log)
    }

    /// Plays one episode with `epsilon`-greedy actions (0: greedy), without
    /// learning or storing anything. Exploration draws from a generator
    /// seeded by `seed`, and the environment is reset with `seed`.
    pub fn evaluate(&self, env: &mut dyn Env, seed: u64, epsilon: f64) -> Result<Played, DqnError> {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut obs = env.reset(seed)?;
        let (mut reward, mut steps) = (0.0, 0);
        loop {
            let a = self.act(&obs, epsilon, &mut rng)?;
            let s = env.step(a)?;
            reward += s.reward;
            steps += 1;
            if s.terminated || s.truncated {
                return Ok(Played { reward, steps });
            }
            obs = s.observation;
        }
    }

    /// Saves the online network's weights to `path` (burnpack), through a
    /// temporary file and a rename.
    pub fn save_weights(&self, path: &std::path::Path) -> Result<(), DqnError> {
        crate::weights::save_module(&self.online.valid(), path)
    }

    /// Loads weights saved by [`Dqn::save_weights`] into both networks.
    pub fn load_weights(&mut self, path: &std::path::Path) -> Result<(), DqnError> {
        let online = crate::weights::load_module(&self.net, &self.ad, path)?;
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
        let mut rng = stream(self.cfg.seed, STREAM_BATCH, self.grad_steps);
        self.grad_steps += 1;
        let batch = self.replay.sample(b, &mut rng);
        if batch.len() < b {
            return Ok(None);
        }
        let obs: Vec<&Observation> = batch.iter().map(|t| t.obs).collect();
        let next: Vec<&Observation> = batch.iter().map(|t| t.next).collect();
        let actions: Vec<i64> = batch.iter().map(|t| t.action as i64).collect();
        let rewards: Vec<f32> = batch.iter().map(|t| t.reward).collect();
        let not_done: Vec<f32> = batch
            .iter()
            .map(|t| if t.done { 0.0 } else { 1.0 })
            .collect();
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
            .map_err(|e| DqnError::Data(e.to_string()))?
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

pub(crate) fn argmax(q: &[f32]) -> usize {
    let mut best = 0;
    for (i, v) in q.iter().enumerate() {
        if *v > q[best] {
            best = i;
        }
    }
    best
}
