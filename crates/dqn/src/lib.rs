//! `ipp-dqn`: deep Q-learning on burn, for any [`ipp_rl::Env`].
//!
//! This crate's one job is learning a discrete policy from an environment
//! it knows only through the `ipp-rl` trait: the Q-network ([`QNet`]), a
//! compact replay buffer ([`Replay`]) and the DQN loop of
//! stable-baselines3 ([`Dqn`], defaults in [`DqnConfig`]).
//!
//! Backends: [`Backend`] picks, at run time, one of the burn CPU backends
//! compiled in (features `flex`, the default, `ndarray` and `tch`).
//!
//! Devices: the online network trains on an autodiff device; acting and the
//! target network use the plain (inner) device. burn's own RNG (weight
//! initialisation) is seeded from the config, and every other random choice
//! (exploration, minibatches) draws from a `StdRng` seeded from it too.

//!
//! Modules: `config` (settings, checked before an agent takes them),
//! `error`, `net`, `replay`, `train` (the agent and its loop), `weights`
//! (weights files), `checkpoint` (save and resume of a whole agent, built
//! on `weights`) and `policy` (saved weights as an `ipp_rl::Policy`).

mod backend;
mod checkpoint;
mod config;
mod error;
mod net;
mod policy;
mod replay;
mod train;
mod weights;

pub use backend::Backend;
/// burn's device type (what [`Backend::device`] gives).
pub use burn::prelude::Device;
pub use checkpoint::{CheckpointExtra, MANIFEST, Resumed, sha256_file};
pub use config::{CheckedDqnConfig, DqnConfig};
pub use error::DqnError;
pub use net::{MAX_ACTIVATIONS, MAX_PARAMETERS, MAX_WIDTH, NetWidths, QNet, QNetConfig};
pub use policy::GreedyPolicy;
pub use replay::{Replay, Sample};
pub use train::{Dqn, EpisodeLog, Played};
