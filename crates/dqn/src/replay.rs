//! A compact replay buffer.
//!
//! Every observation is stored once: a transition holds the sequence
//! numbers of its observation and of the next one (the following
//! transition's observation), not copies. Storage grows as transitions
//! arrive and is never preallocated to the capacity.

use std::io::{self, Read, Write};

use ipp_rl::Observation;
use rand::{Rng, RngExt};

#[derive(Clone, Debug, PartialEq)]
struct Transition {
    obs: u64,
    next: u64,
    action: u32,
    reward: f32,
    done: bool,
}

/// One transition drawn from a [`Replay`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<'a> {
    /// The observation acted on.
    pub obs: &'a Observation,
    /// The action taken.
    pub action: usize,
    /// The reward received.
    pub reward: f32,
    /// The observation after the step.
    pub next: &'a Observation,
    /// Whether the episode terminated there.
    pub done: bool,
}

/// Replay memory of at most `capacity` transitions.
#[derive(Clone, Debug, PartialEq)]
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

    /// `n` transitions drawn uniformly with replacement; transitions whose
    /// observations were overwritten are skipped and redrawn.
    pub fn sample(&self, n: usize, rng: &mut impl Rng) -> Vec<Sample<'_>> {
        let mut out = Vec::with_capacity(n);
        let mut tries = 0;
        while out.len() < n && tries < 100 * n && !self.transitions.is_empty() {
            tries += 1;
            let t = &self.transitions[rng.random_range(0..self.transitions.len())];
            if let (Some(o), Some(x)) = (self.obs(t.obs), self.obs(t.next)) {
                out.push(Sample {
                    obs: o,
                    action: t.action as usize,
                    reward: t.reward,
                    next: x,
                    done: t.done,
                });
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

    /// Writes the buffer in a little-endian binary format (see
    /// [`Replay::read_from`]).
    pub fn write_to(&self, w: &mut impl Write) -> io::Result<()> {
        w.write_all(MAGIC)?;
        for v in [
            self.capacity as u64,
            self.obs_capacity as u64,
            self.obs_next_seq,
            self.next_slot as u64,
            self.obs.len() as u64,
        ] {
            w.write_all(&v.to_le_bytes())?;
        }
        for o in &self.obs {
            for v in [o.channels, o.height, o.width, o.scalars.len()] {
                w.write_all(&(v as u32).to_le_bytes())?;
            }
            for v in o.planes.iter().chain(&o.scalars) {
                w.write_all(&v.to_le_bytes())?;
            }
        }
        w.write_all(&(self.transitions.len() as u64).to_le_bytes())?;
        for t in &self.transitions {
            w.write_all(&t.obs.to_le_bytes())?;
            w.write_all(&t.next.to_le_bytes())?;
            w.write_all(&t.action.to_le_bytes())?;
            w.write_all(&t.reward.to_le_bytes())?;
            w.write_all(&[u8::from(t.done)])?;
        }
        Ok(())
    }

    /// Reads a buffer written by [`Replay::write_to`]; a truncated or
    /// foreign file is an `InvalidData` error, never a panic.
    pub fn read_from(r: &mut impl Read) -> io::Result<Replay> {
        let bad = |what: &str| io::Error::new(io::ErrorKind::InvalidData, what.to_string());
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic)?;
        if &magic != MAGIC {
            return Err(bad("not an ipp replay buffer (bad magic)"));
        }
        let capacity = read_u64(r)? as usize;
        let obs_capacity = read_u64(r)? as usize;
        let obs_next_seq = read_u64(r)?;
        let next_slot = read_u64(r)? as usize;
        let n_obs = read_u64(r)? as usize;
        if capacity == 0 || obs_capacity == 0 || n_obs > obs_capacity || next_slot >= capacity {
            return Err(bad("inconsistent replay header"));
        }
        let mut obs = Vec::with_capacity(n_obs.min(1 << 20));
        for _ in 0..n_obs {
            let mut dims = [0usize; 4];
            for d in &mut dims {
                *d = read_u32(r)? as usize;
            }
            let planes = dims[0]
                .checked_mul(dims[1])
                .and_then(|x| x.checked_mul(dims[2]))
                .filter(|&x| x <= 1 << 24)
                .ok_or_else(|| bad("observation too large"))?;
            if dims[3] > 1 << 16 {
                return Err(bad("too many scalars"));
            }
            let mut read_f32s = |n: usize| -> io::Result<Vec<f32>> {
                let mut buf = vec![0u8; 4 * n];
                r.read_exact(&mut buf)?;
                Ok(buf
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect())
            };
            let p = read_f32s(planes)?;
            let s = read_f32s(dims[3])?;
            obs.push(Observation {
                channels: dims[0],
                height: dims[1],
                width: dims[2],
                planes: p,
                scalars: s,
            });
        }
        let n_trans = read_u64(r)? as usize;
        if n_trans > capacity {
            return Err(bad("more transitions than the capacity"));
        }
        let mut transitions = Vec::with_capacity(n_trans.min(1 << 20));
        for _ in 0..n_trans {
            let obs = read_u64(r)?;
            let next = read_u64(r)?;
            let action = read_u32(r)?;
            let reward = f32::from_bits(read_u32(r)?);
            let mut done = [0u8; 1];
            r.read_exact(&mut done)?;
            transitions.push(Transition {
                obs,
                next,
                action,
                reward,
                done: done[0] != 0,
            });
        }
        Ok(Replay {
            capacity,
            obs_capacity,
            obs,
            obs_next_seq,
            transitions,
            next_slot,
        })
    }
}

const MAGIC: &[u8; 8] = b"IPPRPL01";

fn read_u64(r: &mut impl Read) -> io::Result<u64> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b)?;
    Ok(u64::from_le_bytes(b))
}

fn read_u32(r: &mut impl Read) -> io::Result<u32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}
