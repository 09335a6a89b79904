//! Validation on held-out train fields, with its reference baselines.

use ipp_dqn::Dqn;
use ipp_env::{IppEnv, IppEnvConfig};
use ipp_fields::Dataset;
use rand::{SeedableRng, rngs::StdRng};

use super::folder::{BaselineRow, ValidationRow};
use crate::error::Result;

/// The noise seed of validation run `run` on dataset field `k` (run 0:
/// `k`), shared by the greedy policy and the reference planners.
pub fn validation_seed(k: usize, run: usize) -> u64 {
    k as u64 + 1_000_003 * run as u64
}

/// Greedy episodes on every validation field, `runs` (at least 1) each,
/// with fixed seeds: validations differ only by the weights.
pub struct Validation<'a> {
    ids: Vec<usize>,
    envs: Vec<IppEnv<'a>>,
    runs: usize,
}

impl<'a> Validation<'a> {
    /// One environment per validation field `ids` of `ds`.
    pub fn new(ds: &'a Dataset, ids: &[usize], runs: usize, env: &IppEnvConfig) -> Result<Self> {
        let envs = ids
            .iter()
            .map(|&k| IppEnv::new(vec![ds.field(k).unwrap_or_default()], env.clone()))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        Ok(Validation {
            ids: ids.to_vec(),
            envs,
            runs,
        })
    }

    /// The greedy policy of `agent`: mean reward, final RMSE and distance.
    pub fn run(&mut self, agent: &Dqn) -> Result<ValidationRow> {
        let (mut r, mut rmse, mut dist) = (0.0, 0.0, 0.0);
        for (env, &k) in self.envs.iter_mut().zip(&self.ids) {
            for run in 0..self.runs {
                r += agent.evaluate(env, validation_seed(k, run), 0.0)?.reward;
                if let Some(i) = env.last_step() {
                    rmse += i.rmse[i.action];
                    dist += i.distance;
                }
            }
        }
        let n = (self.envs.len() * self.runs) as f64;
        Ok(ValidationRow {
            timesteps: agent.timesteps(),
            episodes: agent.episodes(),
            mean_reward: r / n,
            mean_final_rmse: rmse / n,
            mean_final_distance: dist / n,
        })
    }

    /// Each action's LS planner alone on the same episodes.
    pub fn baselines(&self, ds: &Dataset, env: &IppEnvConfig) -> Result<Vec<BaselineRow>> {
        let n = (self.ids.len() * self.runs) as f64;
        let mut rows = Vec::new();
        for &r in &env.actions {
            let (mut rmse, mut dist) = (0.0, 0.0);
            for &k in &self.ids {
                for run in 0..self.runs {
                    let mut rng = StdRng::seed_from_u64(validation_seed(k, run));
                    let recs = ipp_planners::run_episode(
                        ds.field(k).unwrap_or_default(),
                        &env.episode,
                        &mut ipp_planners::LocalSearch::new(r),
                        &mut rng,
                    )?;
                    if let Some(last) = recs.last() {
                        rmse += last.rmse / n;
                        dist += last.distance / n;
                    }
                }
            }
            rows.push(BaselineRow {
                planner: format!("LS-{r}"),
                mean_final_rmse: rmse,
                mean_final_distance: dist,
            });
        }
        Ok(rows)
    }
}
