//! A toy environment with a known optimal policy.

use rand::{RngExt, SeedableRng, rngs::StdRng};

use crate::{Env, EnvError, Observation, Step};

/// A corridor of `len` cells; the agent starts at a random cell and moves
/// left (action 0) or right (action 1). Reaching the right end pays 1 and
/// ends the episode; every other step pays -0.01; episodes are truncated
/// after `2 len` steps. The observation is a one-hot `1 x 1 x len` plane
/// and the fraction of the time limit used.
#[derive(Clone, Debug)]
pub struct Corridor {
    len: usize,
    pos: usize,
    steps: usize,
    running: bool,
}

impl Corridor {
    /// A corridor of `len >= 2` cells.
    pub fn new(len: usize) -> Self {
        Corridor {
            len: len.max(2),
            pos: 0,
            steps: 0,
            running: false,
        }
    }

    fn obs(&self) -> Observation {
        let mut planes = vec![0.0; self.len];
        planes[self.pos] = 1.0;
        Observation {
            channels: 1,
            height: 1,
            width: self.len,
            planes,
            scalars: vec![self.steps as f32 / (2 * self.len) as f32],
        }
    }
}

impl Env for Corridor {
    fn n_actions(&self) -> usize {
        2
    }

    fn reset(&mut self, seed: u64) -> Result<Observation, EnvError> {
        let mut rng = StdRng::seed_from_u64(seed);
        self.pos = rng.random_range(0..self.len - 1);
        self.steps = 0;
        self.running = true;
        Ok(self.obs())
    }

    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        if action >= 2 {
            return Err(EnvError::BadAction { action, n: 2 });
        }
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        self.steps += 1;
        if action == 0 {
            self.pos = self.pos.saturating_sub(1);
        } else {
            self.pos += 1;
        }
        let terminated = self.pos == self.len - 1;
        let truncated = !terminated && self.steps >= 2 * self.len;
        self.running = !(terminated || truncated);
        Ok(Step {
            observation: self.obs(),
            reward: if terminated { 1.0 } else { -0.01 },
            terminated,
            truncated,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn always_right_reaches_the_end() {
        let mut env = Corridor::new(6);
        env.reset(3).unwrap();
        let mut total = 0.0;
        loop {
            let s = env.step(1).unwrap();
            total += s.reward;
            if s.terminated || s.truncated {
                assert!(s.terminated);
                break;
            }
        }
        assert!(total > 0.9);
        assert!(matches!(env.step(1), Err(EnvError::NotRunning)));
        assert!(matches!(env.step(5), Err(EnvError::BadAction { .. })));
    }
}
