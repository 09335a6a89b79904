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

mod backend;
mod checkpoint;
mod net;
mod policy;
mod replay;
mod train;

pub use backend::Backend;
pub use checkpoint::Resumed;
pub use net::{QNet, QNetConfig};
pub use policy::GreedyPolicy;
pub use replay::Replay;
pub use train::{Dqn, DqnConfig, DqnError, EpisodeLog};
