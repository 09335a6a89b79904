//! The sampling episode.

use ipp_geostat::{
    FitOptions, Grid, GridPrediction, ModelKind, OrdinaryKriging, UniversalKriging,
    UniversalOptions, Variogram,
};

use crate::belief::{BeliefModel, grid_locations};
pub use crate::error::PlanError;
use crate::prior::SharedPrior;

/// A cell `(x, y)` of the grid.
pub type Cell = (usize, usize);

/// The largest sensor noise an episode takes (a standard deviation in the
/// field's units: 100 C is far past any reading the lab's sensors give;
/// measured, all 2160 episodes of `configs/baselines.toml` with 3 runs run
/// there, where 1e6 failed mid-run).
pub const MAX_SENSOR_NOISE: f64 = 100.0;

/// Budget, seeds and sensor noise. With the `serde` feature it
/// deserialises from a table in which every field is optional (missing
/// ones take [`EpisodeConfig::default`]) and unknown ones are errors; seeds
/// are `[x, y]` pairs.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct EpisodeConfig {
    /// Samples in all, seeds included (the paper's T = 15).
    pub budget: usize,
    /// Cells sampled first, in order.
    #[cfg_attr(feature = "serde", serde(deserialize_with = "deserialize_cells"))]
    pub seeds: Vec<Cell>,
    /// Standard deviation of the Gaussian measurement noise added to each
    /// sampled value, in the field's units (0: exact readings, the paper's
    /// setting). The kriging sees the noisy values and fits its own
    /// nugget; RMSE stays against the noise-free truth. Each cell has one
    /// reading per episode (sampling it in a what-if branch reads the same
    /// value), drawn from [`EpisodeConfig::noise_seed`].
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "is_zero"))]
    pub sensor_noise: f64,
    /// The seed of this episode's noise readings: set per episode by the
    /// caller ([`EpisodeConfig::for_episode`]); unused without noise.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub noise_seed: u64,
    /// What the episode maps with ([`BeliefModel`]): ordinary kriging (the
    /// default, the paper's setting), kriging with a prior's maps as
    /// external drift, or a learned Gaussian process. Set by the caller
    /// that owns the training fields ([`crate::BeliefConfig::build`]),
    /// never read from a config file directly.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub belief: BeliefModel,
}

#[cfg(feature = "serde")]
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The largest budget an episode takes (samples, seeds included).
pub const MAX_BUDGET: usize = 256;

impl EpisodeConfig {
    /// Checks this config against an `nx` x `ny` grid: at least one seed,
    /// every seed on the grid and distinct, a budget above the seeds and
    /// at most [`MAX_BUDGET`] and the cells, a sensor noise in
    /// `0..=`[`MAX_SENSOR_NOISE`], and a belief of the grid's cells.
    /// The one check of an episode's settings: the TOML configs and the
    /// Python bindings call it, and [`Episode::new`] takes only its result.
    /// The message names the key.
    ///
    /// ```
    /// use ipp_planners::EpisodeConfig;
    /// assert!(EpisodeConfig::default().check(32, 32).is_ok());
    /// let big = EpisodeConfig { budget: 300, ..EpisodeConfig::default() };
    /// assert_eq!(
    ///     big.check(32, 32).unwrap_err().to_string(),
    ///     "budget = 300, expected more than the 3 seeds and at most 256"
    /// );
    /// ```
    pub fn check(self, nx: usize, ny: usize) -> Result<CheckedEpisode, PlanError> {
        let bad = |m: String| Err(PlanError::Setting(m));
        if nx == 0 || ny == 0 {
            return bad(format!("grid: {nx} x {ny}, expected at least one cell"));
        }
        if self.seeds.is_empty() {
            return bad("seeds: expected at least one cell".into());
        }
        if let Some(&(x, y)) = self.seeds.iter().find(|&&(x, y)| x >= nx || y >= ny) {
            return bad(format!("seeds: [{x}, {y}] is off the {nx} x {ny} grid"));
        }
        if let Some(i) = (1..self.seeds.len()).find(|&i| self.seeds[..i].contains(&self.seeds[i])) {
            let (x, y) = self.seeds[i];
            return bad(format!("seeds: [{x}, {y}] appears twice"));
        }
        let most = MAX_BUDGET.min(nx.saturating_mul(ny));
        if self.budget <= self.seeds.len() || self.budget > most {
            return bad(format!(
                "budget = {}, expected more than the {} seeds and at most {most}",
                self.budget,
                self.seeds.len()
            ));
        }
        check_noise(self.sensor_noise)?;
        let belief = self.belief.clone();
        let checked = CheckedEpisode {
            config: EpisodeConfig {
                belief: BeliefModel::Ordinary,
                ..self
            },
            nx,
            ny,
        };
        checked.with_belief(belief)
    }
}

/// Checks a sensor noise: a standard deviation in `0..=`[`MAX_SENSOR_NOISE`].
fn check_noise(sd: f64) -> Result<(), PlanError> {
    if sd.is_finite() && (0.0..=MAX_SENSOR_NOISE).contains(&sd) {
        Ok(())
    } else {
        Err(PlanError::Setting(format!(
            "sensor_noise = {sd}, expected a standard deviation in 0..={MAX_SENSOR_NOISE}"
        )))
    }
}

/// An [`EpisodeConfig`] checked against its grid by
/// [`EpisodeConfig::check`]: the only config [`Episode::new`] and the
/// episode loops take. Read its settings through `Deref`.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedEpisode {
    config: EpisodeConfig,
    nx: usize,
    ny: usize,
}

impl std::ops::Deref for CheckedEpisode {
    type Target = EpisodeConfig;
    fn deref(&self) -> &EpisodeConfig {
        &self.config
    }
}

impl CheckedEpisode {
    /// The grid's width (cells).
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// The grid's height (cells).
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// This config with `prior` as drift, whose maps must have the grid's
    /// cells.
    pub fn with_prior(self, prior: SharedPrior) -> Result<Self, PlanError> {
        self.with_belief(BeliefModel::Drift(prior))
    }

    /// This config with `belief`, which must be of the grid's cells (a
    /// prior's maps of its size; a learned model's locations its cells,
    /// row-major).
    pub fn with_belief(mut self, belief: BeliefModel) -> Result<Self, PlanError> {
        let cells = self.nx * self.ny;
        match &belief {
            BeliefModel::Ordinary => {}
            BeliefModel::Drift(prior) => {
                if prior.mean.len() != cells || prior.components.iter().any(|c| c.len() != cells) {
                    return Err(PlanError::Setting(format!(
                        "prior: its maps have {} cells, the grid {} x {}",
                        prior.mean.len(),
                        self.nx,
                        self.ny
                    )));
                }
            }
            BeliefModel::Learned(gp) => {
                if gp.locations() != grid_locations(self.nx, self.ny).as_slice() {
                    return Err(PlanError::Setting(format!(
                        "belief: the learned model has {} locations, not the cells of the {} x {} grid",
                        gp.len(),
                        self.nx,
                        self.ny
                    )));
                }
            }
        }
        self.config.belief = belief;
        Ok(self)
    }

    /// This config with `noise_seed` set for one episode (a copy only when
    /// there is noise to seed).
    pub fn for_episode(&self, noise_seed: u64) -> std::borrow::Cow<'_, CheckedEpisode> {
        if self.sensor_noise > 0.0 {
            std::borrow::Cow::Owned(CheckedEpisode {
                config: EpisodeConfig {
                    noise_seed,
                    ..self.config.clone()
                },
                nx: self.nx,
                ny: self.ny,
            })
        } else {
            std::borrow::Cow::Borrowed(self)
        }
    }
}

/// Deserialises a list of `[x, y]` cells, refusing an entry of another
/// length (serde's tuples ignore a third number in TOML). For configs'
/// `seeds` fields: `#[serde(deserialize_with = "ipp_planners::deserialize_cells")]`.
#[cfg(feature = "serde")]
pub fn deserialize_cells<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<Cell>, D::Error> {
    use serde::Deserialize as _;
    let raw = Vec::<Vec<usize>>::deserialize(d)?;
    raw.into_iter()
        .enumerate()
        .map(|(i, c)| match c[..] {
            [x, y] => Ok((x, y)),
            _ => Err(serde::de::Error::custom(format!(
                "seeds[{i}] has {} numbers, expected an [x, y] pair",
                c.len()
            ))),
        })
        .collect()
}

impl Default for EpisodeConfig {
    /// `budget = 15`, seeds (1,1), (2,2), (3,3).
    fn default() -> Self {
        EpisodeConfig {
            budget: 15,
            seeds: vec![(1, 1), (2, 2), (3, 3)],
            sensor_noise: 0.0,
            noise_seed: 0,
            belief: BeliefModel::Ordinary,
        }
    }
}

/// Where a visit came from.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum VisitOrigin {
    /// One of the seeds.
    Seed,
    /// Chosen directly by the planner.
    Planned,
    /// GS-TSP: one of the initial random queue cells.
    InitialRandom,
    /// GS-TSP: a cell that joined the queue as the max-KV cell; its KV rank
    /// percentile at the time of the visit, `100 rank / unvisited` (rank 1
    /// = the largest KV).
    MaxKv {
        /// The percentile.
        rank_percentile: f64,
    },
}

/// One sample of an episode.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct StepRecord {
    /// Samples so far, 1-based (this one included).
    pub step: usize,
    /// The cell sampled.
    pub cell: Cell,
    /// RMSE of the kriged mean over every cell after this sample.
    pub rmse: f64,
    /// Cumulative Euclidean distance (cells), seed hops included.
    pub distance: f64,
    /// Where the visit came from.
    pub origin: VisitOrigin,
}

/// An episode in progress. Cloning one is cheap (a few kilobytes), which
/// is how "what if another planner had been chosen" is answered.
#[derive(Clone, Debug)]
pub struct Episode<'a> {
    truth: &'a [f64],
    nx: usize,
    ny: usize,
    budget: usize,
    visited: Vec<bool>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    pred: GridPrediction,
    grid: Grid,
    variogram: Option<Variogram>,
    distance: f64,
    robot: Cell,
    records: Vec<StepRecord>,
    /// The episode's sensor noise per cell (none without noise), shared by
    /// its clones.
    noise: Option<std::sync::Arc<[f64]>>,
    /// The belief's model, shared by clones.
    belief: BeliefModel,
    /// The learned belief conditioned on the samples (a learned model only).
    learned: Option<ipp_geostat::Belief>,
    /// Drift maps used by the last refit (0: ordinary kriging).
    drift_maps: usize,
}

/// The samples of an episode so far, in order.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Samples<'e> {
    /// x of each sample (cells).
    pub xs: &'e [f64],
    /// y of each sample.
    pub ys: &'e [f64],
    /// The sampled values.
    pub zs: &'e [f64],
}

impl<'a> Episode<'a> {
    /// Starts an episode on `truth` (row-major `y * nx + x` on the grid the
    /// config was checked against) and samples the seeds.
    pub fn new(truth: &'a [f64], config: &CheckedEpisode) -> Result<Self, PlanError> {
        let (nx, ny) = (config.nx, config.ny);
        if truth.len() != nx * ny {
            return Err(PlanError::Truth(format!(
                "{} values for a {nx} x {ny} grid",
                truth.len()
            )));
        }
        if truth.iter().any(|v| !v.is_finite()) {
            return Err(PlanError::Truth("a value is not finite".into()));
        }
        let config = &config.config;
        let grid =
            Grid::new(0.0, 1.0, nx, 0.0, 1.0, ny).map_err(|e| PlanError::Config(e.to_string()))?;
        let sd = config.sensor_noise;
        let noise = (sd > 0.0).then(|| {
            use rand::{RngExt as _, SeedableRng as _};
            let mut rng = rand::rngs::StdRng::seed_from_u64(config.noise_seed);
            (0..nx * ny)
                .map(|_| sd * rng.sample::<f64, _>(rand_distr::StandardNormal))
                .collect()
        });
        let mut ep = Episode {
            truth,
            nx,
            ny,
            budget: config.budget,
            visited: vec![false; nx * ny],
            xs: Vec::with_capacity(config.budget),
            ys: Vec::with_capacity(config.budget),
            zs: Vec::with_capacity(config.budget),
            pred: GridPrediction::default(),
            grid,
            variogram: None,
            distance: 0.0,
            robot: config.seeds[0],
            records: Vec::with_capacity(config.budget),
            noise,
            learned: match &config.belief {
                BeliefModel::Learned(gp) => Some(gp.belief()),
                _ => None,
            },
            belief: config.belief.clone(),
            drift_maps: 0,
        };
        for &s in &config.seeds {
            ep.sample(s, VisitOrigin::Seed)?;
        }
        Ok(ep)
    }

    /// Samples `cell`, refits, predicts and records.
    pub fn sample(&mut self, cell: Cell, origin: VisitOrigin) -> Result<(), PlanError> {
        let (x, y) = cell;
        if x >= self.nx || y >= self.ny {
            return Err(PlanError::Cell {
                x,
                y,
                why: "outside the grid",
            });
        }
        if self.visited[y * self.nx + x] {
            return Err(PlanError::Cell {
                x,
                y,
                why: "already visited",
            });
        }
        if self.records.len() >= self.budget {
            return Err(PlanError::Config("budget spent".into()));
        }
        if !self.records.is_empty() {
            self.distance += dist(self.robot, cell);
        }
        self.robot = cell;
        self.visited[y * self.nx + x] = true;
        self.xs.push(x as f64);
        self.ys.push(y as f64);
        let reading = match &self.noise {
            Some(n) => self.truth[y * self.nx + x] + n[y * self.nx + x],
            None => self.truth[y * self.nx + x],
        };
        self.zs.push(reading);
        if let Some(b) = &mut self.learned {
            b.sample(y * self.nx + x, reading)
                .map_err(|source| PlanError::Kriging {
                    samples: self.zs.len(),
                    source,
                })?;
            b.mean_into(&mut self.pred.mean);
            b.variance_into(&mut self.pred.variance);
        } else if self.zs.len() == 1 {
            // One observation: the kriged mean is that value everywhere.
            self.pred.mean.clear();
            self.pred.mean.resize(self.nx * self.ny, self.zs[0]);
            self.pred.variance.clear();
            self.pred.variance.resize(self.nx * self.ny, 0.0);
        } else if !self.krige_with_prior() {
            let ok = OrdinaryKriging::new(
                &self.xs,
                &self.ys,
                &self.zs,
                FitOptions::new(ModelKind::Spherical),
            )
            .map_err(|source| PlanError::Kriging {
                samples: self.zs.len(),
                source,
            })?;
            ok.predict_grid_into(&self.grid, &mut self.pred);
            self.variogram = Some(*ok.variogram());
            self.drift_maps = 0;
        }
        let rmse = (self
            .pred
            .mean
            .iter()
            .zip(self.truth)
            .map(|(m, t)| (m - t) * (m - t))
            .sum::<f64>()
            / self.truth.len() as f64)
            .sqrt();
        self.records.push(StepRecord {
            step: self.records.len() + 1,
            cell,
            rmse,
            distance: self.distance,
            origin,
        });
        Ok(())
    }

    /// With a prior: universal kriging with its first `n - 2` maps as
    /// drift (`n` samples), fewer when a fit fails; `false` when no prior
    /// or no drift map fits (ordinary kriging then).
    fn krige_with_prior(&mut self) -> bool {
        let BeliefModel::Drift(prior) = &self.belief else {
            return false;
        };
        let prior = prior.clone();
        let n = self.zs.len();
        let cells: Vec<usize> = self
            .xs
            .iter()
            .zip(&self.ys)
            .map(|(&x, &y)| y as usize * self.nx + x as usize)
            .collect();
        let most = prior.len().min(n.saturating_sub(2));
        for maps in (1..=most).rev() {
            let grids: Vec<&[f64]> = prior.maps(maps).collect();
            let at: Vec<Vec<f64>> = grids
                .iter()
                .map(|g| cells.iter().map(|&c| g[c]).collect())
                .collect();
            let at: Vec<&[f64]> = at.iter().map(Vec::as_slice).collect();
            let fit = UniversalKriging::new(
                &self.xs,
                &self.ys,
                &self.zs,
                &at,
                FitOptions::new(ModelKind::Spherical),
                &UniversalOptions::default(),
            );
            if let Ok(uk) = fit
                && let Ok(p) = uk.predict_grid(&self.grid, &grids)
                && p.mean.iter().chain(&p.variance).all(|v| v.is_finite())
            {
                self.pred.mean.clear();
                self.pred.mean.extend_from_slice(&p.mean);
                self.pred.variance.clear();
                self.pred.variance.extend_from_slice(&p.variance);
                self.variogram = Some(*uk.variogram());
                self.drift_maps = maps;
                return true;
            }
        }
        false
    }

    /// Drift maps of the prior the last refit used (0: ordinary kriging).
    pub fn drift_maps(&self) -> usize {
        self.drift_maps
    }

    /// The belief the episode maps with.
    pub fn belief(&self) -> &BeliefModel {
        &self.belief
    }

    /// The learned belief conditioned on the samples so far (a learned
    /// model only).
    pub fn learned(&self) -> Option<&ipp_geostat::Belief> {
        self.learned.as_ref()
    }

    /// `count` draws of the field given the samples so far, from the
    /// episode's belief, drawing from `rng`: conditional simulations under
    /// the last fitted variogram (the kriging beliefs; an error before two
    /// samples), or of the learned Gaussian process.
    pub fn simulate(
        &self,
        count: usize,
        rng: &mut impl rand::Rng,
    ) -> Result<Vec<Vec<f64>>, PlanError> {
        let kriging = |source| PlanError::Kriging {
            samples: self.samples(),
            source,
        };
        if let Some(b) = &self.learned {
            return b.simulate(count, rng).map_err(kriging);
        }
        let variogram = *self.variogram().ok_or_else(|| {
            PlanError::Config("conditional simulation: no variogram before two samples".into())
        })?;
        let sim =
            ipp_geostat::ConditionalSimulator::new(variogram, self.grid()).map_err(kriging)?;
        sim.conditional(&self.xs, &self.ys, &self.zs, count, rng)
            .map_err(kriging)
    }

    /// For every cell, the total variance over the grid that sampling it
    /// would remove (0 at the samples), under the belief as a Gaussian
    /// process: the learned model conditioned on the samples (scaled as its
    /// variance is), or, for the kriging beliefs, the stationary covariance
    /// of the last fitted variogram (`sill - gamma(h)`, its mean's and
    /// drift's uncertainty left out; an error before two samples). It does
    /// not depend on the values the cell would read.
    pub fn variance_reduction(&self) -> Result<Vec<f64>, PlanError> {
        match &self.learned {
            Some(b) => Ok(b.variance_reduction()),
            None => Ok(self.gaussian()?.unscaled_variance_reduction()),
        }
    }

    /// The belief as a Gaussian process conditioned on the samples' cells:
    /// the learned one, or the stationary covariance of the last fitted
    /// variogram with the samples read as 0 (its variances, what a design
    /// needs, do not depend on the values; an error before two samples).
    pub fn gaussian(&self) -> Result<ipp_geostat::Belief, PlanError> {
        if let Some(b) = &self.learned {
            return Ok(b.clone());
        }
        let kriging = |source| PlanError::Kriging {
            samples: self.samples(),
            source,
        };
        let variogram = self.variogram().ok_or_else(|| {
            PlanError::Config("a Gaussian belief: no variogram before two samples".into())
        })?;
        let gp = ipp_geostat::LearnedGp::stationary(&grid_locations(self.nx, self.ny), variogram)
            .map_err(kriging)?;
        let mut b = gp.belief();
        for (&x, &y) in self.xs.iter().zip(&self.ys) {
            b.sample(y as usize * self.nx + x as usize, 0.0)
                .map_err(kriging)?;
        }
        Ok(b)
    }

    /// True when the budget is spent.
    pub fn done(&self) -> bool {
        self.records.len() >= self.budget
    }

    /// Samples taken so far.
    pub fn samples(&self) -> usize {
        self.records.len()
    }

    /// Samples left.
    pub fn remaining(&self) -> usize {
        self.budget - self.records.len()
    }

    /// The robot's cell (the last sample).
    pub fn robot(&self) -> Cell {
        self.robot
    }

    /// Grid size `(nx, ny)`.
    pub fn size(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Whether `cell` has been sampled.
    pub fn is_visited(&self, cell: Cell) -> bool {
        self.visited[cell.1 * self.nx + cell.0]
    }

    /// Visited flags, row-major (`y * nx + x`).
    pub fn visited(&self) -> &[bool] {
        &self.visited
    }

    /// Current kriged mean, row-major.
    pub fn mean(&self) -> &[f64] {
        &self.pred.mean
    }

    /// Current kriging variance, row-major.
    pub fn variance(&self) -> &[f64] {
        &self.pred.variance
    }

    /// The ground truth.
    pub fn truth(&self) -> &[f64] {
        self.truth
    }

    /// The records so far.
    pub fn records(&self) -> &[StepRecord] {
        &self.records
    }

    /// The samples so far.
    pub fn sampled(&self) -> Samples<'_> {
        Samples {
            xs: &self.xs,
            ys: &self.ys,
            zs: &self.zs,
        }
    }

    /// The variogram of the last refit (`None` before two samples).
    pub fn variogram(&self) -> Option<&Variogram> {
        self.variogram.as_ref()
    }

    /// The kriging grid (the cells, 1 apart).
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// This episode as if `truth` were the ground truth: the same samples,
    /// prediction and path, with later samples read from `truth` and RMSE
    /// measured against it (what-if rollouts on a simulated field; the
    /// records so far keep their RMSE). `truth` must agree with the samples
    /// taken so far for the result to be consistent.
    pub fn with_truth<'b>(&self, truth: &'b [f64]) -> Result<Episode<'b>, PlanError> {
        if truth.len() != self.truth.len() {
            return Err(PlanError::Truth(format!(
                "{} values for a {} x {} grid",
                truth.len(),
                self.nx,
                self.ny
            )));
        }
        if truth.iter().any(|v| !v.is_finite()) {
            return Err(PlanError::Truth("a value is not finite".into()));
        }
        Ok(Episode {
            truth,
            nx: self.nx,
            ny: self.ny,
            budget: self.budget,
            visited: self.visited.clone(),
            xs: self.xs.clone(),
            ys: self.ys.clone(),
            zs: self.zs.clone(),
            pred: self.pred.clone(),
            grid: self.grid,
            variogram: self.variogram,
            distance: self.distance,
            robot: self.robot,
            records: self.records.clone(),
            noise: self.noise.clone(),
            belief: self.belief.clone(),
            learned: self.learned.clone(),
            drift_maps: self.drift_maps,
        })
    }

    /// The records, consuming the episode.
    pub fn into_records(self) -> Vec<StepRecord> {
        self.records
    }
}

/// Euclidean distance between cells.
pub fn dist(a: Cell, b: Cell) -> f64 {
    let dx = a.0 as f64 - b.0 as f64;
    let dy = a.1 as f64 - b.1 as f64;
    (dx * dx + dy * dy).sqrt()
}
