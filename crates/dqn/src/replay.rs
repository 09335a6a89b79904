//! A compact replay buffer.
//!
//! Every observation is stored once: a transition holds the sequence
//! numbers of its observation and of the next one (the following
//! transition's observation), not copies. Storage grows as transitions
//! arrive and is never preallocated to the capacity.

use ipp_rl::Observation;
use rand::{Rng, RngExt};

#[derive(Clone, Debug)]
struct Transition {
    obs: u64,
    next: u64,
    action: u32,
    reward: f32,
    done: bool,
}

/// Replay memory of at most `capacity` transitions.
#[derive(Clone, Debug)]
pub struct Replay {
    capacity: usize,
    obs_capacity: usize,
    obs: Vec<Observation>,
    obs_next_seq: u64,
    transitions: Vec<Transition>,
    next_slot: usize,
}

impl Replay {
    /// A buffer for `capacity` transitions (observations kept: capacity +
    /// a quarter, for the episodes' first observations).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Replay {
            capacity,
            obs_capacity: capacity + capacity / 4 + 2,
            obs: Vec::new(),
            obs_next_seq: 0,
            transitions: Vec::new(),
            next_slot: 0,
        }
    }

    /// Stores an observation; returns its sequence number.
    pub fn push_obs(&mut self, o: Observation) -> u64 {
        let seq = self.obs_next_seq;
        let slot = (seq % self.obs_capacity as u64) as usize;
        if slot < self.obs.len() {
            self.obs[slot] = o;
        } else {
            self.obs.push(o);
        }
        self.obs_next_seq += 1;
        seq
    }

    fn has(&self, seq: u64) -> bool {
        seq < self.obs_next_seq && self.obs_next_seq - seq <= self.obs_capacity as u64
    }

    /// An observation by sequence number, if still stored.
    pub fn obs(&self, seq: u64) -> Option<&Observation> {
        self.has(seq)
            .then(|| &self.obs[(seq % self.obs_capacity as u64) as usize])
    }

    /// Stores a transition between two stored observations.
    pub fn push(&mut self, obs: u64, action: usize, reward: f64, next: u64, done: bool) {
        let t = Transition {
            obs,
            next,
            action: action as u32,
            reward: reward as f32,
            done,
        };
        if self.transitions.len() < self.capacity {
            self.transitions.push(t);
        } else {
            self.transitions[self.next_slot] = t;
        }
        self.next_slot = (self.next_slot + 1) % self.capacity;
    }

    /// Number of transitions stored.
    pub fn len(&self) -> usize {
        self.transitions.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.transitions.is_empty()
    }

    /// `n` transitions drawn uniformly with replacement, as
    /// `(obs, action, reward, next_obs, done)`; transitions whose
    /// observations were overwritten are skipped and redrawn.
    pub fn sample(
        &self,
        n: usize,
        rng: &mut impl Rng,
    ) -> Vec<(&Observation, usize, f32, &Observation, bool)> {
        let mut out = Vec::with_capacity(n);
        let mut tries = 0;
        while out.len() < n && tries < 100 * n && !self.transitions.is_empty() {
            tries += 1;
            let t = &self.transitions[rng.random_range(0..self.transitions.len())];
            if let (Some(o), Some(x)) = (self.obs(t.obs), self.obs(t.next)) {
                out.push((o, t.action as usize, t.reward, x, t.done));
            }
        }
        out
    }

    /// Approximate memory held, in bytes.
    pub fn bytes(&self) -> usize {
        self.obs
            .iter()
            .map(|o| o.planes.len() * 4 + o.scalars.len() * 4 + std::mem::size_of::<Observation>())
            .sum::<usize>()
            + self.transitions.len() * std::mem::size_of::<Transition>()
    }
}
