//! `ipp-eval`: evaluate IPP methods and report.
//!
//! This crate's one job is the experiment behind the paper's tables and
//! figures: every (method, field, run) episode in parallel ([`run_suite`],
//! rayon, results in a fixed order so that outputs do not depend on the
//! number of threads), the statistics over fields ([`stats`]), and the
//! files a user reads ([`report`]: CSV and Markdown tables; [`plots`]: PNG
//! figures). It knows nothing of configs or the command line.
//!
//! Statistics follow the paper: a method's score on a field is the mean
//! over runs of its final-sample RMSE (or distance); a method's summary is
//! the mean over fields of those per-field means, with the sample standard
//! deviation across fields; comparisons are t-tests over the per-field
//! means, paired by default.

pub mod plots;
pub mod report;
pub mod stats;

use ipp_planners::{
    CheckedEpisode, GlobalSearch, GsTsp, LocalSearch, PlanError, Planner, QueuePolicy, Rand,
    StepRecord,
};
use rand::{SeedableRng, rngs::StdRng};
use rayon::prelude::*;

/// A method to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub struct Method {
    /// Its name in tables (also keys its random stream).
    pub name: String,
    /// What it is.
    pub kind: MethodKind,
}

/// The planners of `ipp-planners`, with their settings.
#[derive(Clone, Debug, PartialEq)]
pub enum MethodKind {
    /// Uniform random cells.
    Rand,
    /// Global search.
    Gs,
    /// Local search with radius `10 r`.
    Ls {
        /// R.
        r: f64,
    },
    /// GS with a TSP route.
    GsTsp {
        /// Initial random cells in the queue.
        initial: usize,
        /// Queue policy.
        policy: QueuePolicy,
        /// TSP solver.
        solver: ipp_tsp::Solver,
    },
    /// A planner the caller builds (a trained policy, say), one per episode.
    Custom(Factory),
}

/// Builds one planner per episode, for methods this crate does not know.
pub trait PlannerFactory: Send + Sync {
    /// A fresh planner.
    fn planner(&self) -> Box<dyn Planner>;
}

/// A shared [`PlannerFactory`] with a description; two are equal when they
/// are the same factory.
#[derive(Clone)]
pub struct Factory {
    /// What it builds (for messages).
    pub description: String,
    /// Names of the choices its planners report (e.g. `["LS-2", "LS-1"]`),
    /// for the choice tables.
    pub choice_labels: Vec<String>,
    /// The factory.
    pub factory: std::sync::Arc<dyn PlannerFactory>,
    /// Whether its planners read the ground truth (oracles): marked as
    /// bounds in tables and figures.
    pub bound: bool,
}

impl std::fmt::Debug for Factory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Factory({})", self.description)
    }
}

impl PartialEq for Factory {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.factory, &other.factory)
    }
}

impl Method {
    /// A fresh planner for one episode.
    pub fn planner(&self) -> Box<dyn Planner> {
        match &self.kind {
            MethodKind::Rand => Box::new(Rand),
            MethodKind::Gs => Box::new(GlobalSearch),
            MethodKind::Ls { r } => Box::new(LocalSearch::new(*r)),
            MethodKind::GsTsp {
                initial,
                policy,
                solver,
            } => Box::new(GsTsp::new(*initial, *policy, *solver)),
            MethodKind::Custom(f) => f.factory.planner(),
        }
    }

    /// True for LS-R methods.
    pub fn is_local(&self) -> bool {
        matches!(self.kind, MethodKind::Ls { .. })
    }

    /// True for methods that read the ground truth (bounds).
    pub fn is_bound(&self) -> bool {
        matches!(&self.kind, MethodKind::Custom(f) if f.bound)
    }

    /// True for GS-TSP methods.
    pub fn is_tsp(&self) -> bool {
        matches!(self.kind, MethodKind::GsTsp { .. })
    }
}

/// The fields to run on: `fields[i]` is dataset instance `ids[i]`.
#[derive(Clone, Copy, Debug)]
pub struct Fields<'a> {
    /// Instance ids (for tables).
    pub ids: &'a [usize],
    /// The ground truths, row-major, each of the cells of the grid the
    /// episode config was checked against.
    pub truths: &'a [&'a [f64]],
    /// Readings of sensors held out of the truths, to score the final
    /// maps at (`None`: the dataset has none).
    pub motes: Option<Motes<'a>>,
}

/// Sensors held out of the truth grids: where they are and what they read
/// at each field, so that a map is also scored at real readings no grid
/// has seen ([`Motes::rmse`]).
#[derive(Clone, Copy, Debug)]
pub struct Motes<'a> {
    /// Positions in cell coordinates (x, y; cell `(i, j)` at `(i, j)`).
    pub positions: &'a [[f64; 2]],
    /// Per field (as [`Fields::truths`]), one reading per position.
    pub readings: &'a [Vec<f64>],
}

impl Motes<'_> {
    /// The RMSE of the `nx` x `ny` row-major `map` read at each position
    /// ([`bilinear`]) against field `field`'s readings.
    pub fn rmse(&self, map: &[f64], nx: usize, ny: usize, field: usize) -> f64 {
        let se: f64 = self
            .positions
            .iter()
            .zip(&self.readings[field])
            .map(|(&p, &z)| (bilinear(map, nx, ny, p) - z).powi(2))
            .sum();
        (se / self.positions.len().max(1) as f64).sqrt()
    }
}

/// The bilinear interpolation of the `nx` x `ny` row-major `map` at `p` in
/// cell coordinates (cell `(i, j)` at `(i, j)`), clamped to the grid: the
/// four surrounding cells weighted by their nearness.
///
/// ```
/// let map = [0.0, 1.0, 2.0, 3.0]; // 2 x 2: (0,0)=0, (1,0)=1, (0,1)=2, (1,1)=3
/// assert_eq!(ipp_eval::bilinear(&map, 2, 2, [0.5, 0.5]), 1.5);
/// assert_eq!(ipp_eval::bilinear(&map, 2, 2, [1.0, 0.0]), 1.0);
/// assert_eq!(ipp_eval::bilinear(&map, 2, 2, [9.0, -1.0]), 1.0);
/// ```
pub fn bilinear(map: &[f64], nx: usize, ny: usize, p: [f64; 2]) -> f64 {
    let clamp = |v: f64, n: usize| v.clamp(0.0, (n.max(1) - 1) as f64);
    let (x, y) = (clamp(p[0], nx), clamp(p[1], ny));
    let (i, j) = (x.floor() as usize, y.floor() as usize);
    let (i1, j1) = ((i + 1).min(nx - 1), (j + 1).min(ny - 1));
    let (fx, fy) = (x - i as f64, y - j as f64);
    let at = |a: usize, b: usize| map[b * nx + a];
    (1.0 - fy) * ((1.0 - fx) * at(i, j) + fx * at(i1, j))
        + fy * ((1.0 - fx) * at(i, j1) + fx * at(i1, j1))
}

/// One episode's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeResult {
    /// Index into the methods.
    pub method: usize,
    /// Index into the fields.
    pub field: usize,
    /// Run number.
    pub run: usize,
    /// The records, one per sample.
    pub records: Vec<StepRecord>,
    /// The planner's choices (see [`Planner::choices`]; empty for the
    /// baselines).
    pub choices: Vec<usize>,
    /// How the final belief's variance matched its error (`None` for
    /// episodes read back from shard files, which do not keep it).
    pub calibration: Option<Calibration>,
    /// The final map's RMSE at the held-out sensors' readings ([`Motes`];
    /// `None` when the fields have none).
    pub mote_rmse: Option<f64>,
}

/// How an episode's final belief matched its error at the cells it did not
/// sample: `z^2 = (truth - mean)^2 / variance` per cell (a variance below
/// 1e-300 counts as 1e-300), and the sums of the pooled correlation of the
/// predicted sd with the absolute error. Pooled over episodes by
/// [`Calibration::merge`]; summarised by [`report::CalibrationRow`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Calibration {
    /// `z^2` per unsampled cell, in cell order (single precision: it feeds
    /// the median; the mean comes from `z2_sum`).
    pub z2: Vec<f32>,
    /// The sum of `z^2` in double precision.
    pub z2_sum: f64,
    /// Cells with `z^2 <= 1.6449^2` (inside the central 90% interval).
    pub inside90: usize,
    /// `[n, sum sd, sum e, sum sd^2, sum e^2, sum sd e]` over the cells,
    /// `e = |truth - mean|`.
    pub sums: [f64; 6],
}

/// The 95% quantile of the standard normal: the half-width of the central
/// 90% interval in standard deviations.
pub const Z90: f64 = 1.644_853_626_951_472_2;

impl Calibration {
    /// The calibration of `episode`'s current belief against its truth.
    pub fn of(episode: &ipp_planners::Episode<'_>) -> Self {
        let mut c = Calibration::default();
        let (truth, mean, var) = (episode.truth(), episode.mean(), episode.variance());
        for (k, &seen) in episode.visited().iter().enumerate() {
            if seen {
                continue;
            }
            let e = truth[k] - mean[k];
            let v = var[k].max(1e-300);
            let z2 = e * e / v;
            c.z2.push(z2 as f32);
            c.z2_sum += z2;
            c.inside90 += usize::from(z2 <= Z90 * Z90);
            let (sd, a) = (v.sqrt(), e.abs());
            for (s, x) in c.sums.iter_mut().zip([1.0, sd, a, sd * sd, a * a, sd * a]) {
                *s += x;
            }
        }
        c
    }

    /// `other`'s cells added to these.
    pub fn merge(&mut self, other: &Calibration) {
        self.z2.extend_from_slice(&other.z2);
        self.z2_sum += other.z2_sum;
        self.inside90 += other.inside90;
        for (s, o) in self.sums.iter_mut().zip(other.sums) {
            *s += o;
        }
    }
}

/// Errors of the evaluation.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// An episode failed.
    #[error("{method} on field {field}, run {run}: {source}")]
    Episode {
        /// Method name.
        method: String,
        /// Dataset instance.
        field: usize,
        /// Run.
        run: usize,
        /// The cause.
        source: PlanError,
    },
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A plot failed.
    #[error("{path}: {msg}")]
    Plot {
        /// The file.
        path: std::path::PathBuf,
        /// What failed.
        msg: String,
    },
    /// Settings that cannot be evaluated.
    #[error("{0}")]
    Setting(String),
}

/// The seed of the sensor noise of (field, run): the same for every
/// method, so that paired comparisons see the same readings
/// ([`ipp_planners::EpisodeConfig::sensor_noise`]).
pub fn noise_seed(seed: u64, field: usize, run: usize) -> u64 {
    ipp_planners::stream_seed(seed, "sensor noise", field, run)
}

/// Runs every (method, field, run) episode, in parallel on rayon's pool;
/// the result order (method, field, run) never depends on scheduling, and
/// each episode's RNG is [`ipp_planners::stream_seed`] of (seed, method
/// name, dataset instance, run). `progress` is called once per episode.
pub fn run_suite(
    methods: &[Method],
    fields: Fields<'_>,
    runs: usize,
    seed: u64,
    episode: &CheckedEpisode,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeResult>, EvalError> {
    run_jobs(methods, fields, runs, seed, episode, progress, &|_| true)
}

/// [`run_suite`] restricted to the episodes whose job index `keep` accepts:
/// job `j` is the `j`-th (method, field, run) in that order. An episode's
/// result does not depend on which others run (its RNG is its own), so
/// disjoint subsets run apart (shards) give exactly the whole suite's
/// episodes.
pub fn run_jobs(
    methods: &[Method],
    fields: Fields<'_>,
    runs: usize,
    seed: u64,
    episode: &CheckedEpisode,
    progress: &(dyn Fn() + Sync),
    keep: &(dyn Fn(usize) -> bool + Sync),
) -> Result<Vec<EpisodeResult>, EvalError> {
    let jobs: Vec<(usize, usize, usize)> = (0..methods.len())
        .flat_map(|m| (0..fields.ids.len()).flat_map(move |f| (0..runs).map(move |r| (m, f, r))))
        .enumerate()
        .filter(|(j, _)| keep(*j))
        .map(|(_, job)| job)
        .collect();
    jobs.par_iter()
        .map(|&(m, f, r)| {
            let method = &methods[m];
            let mut rng = StdRng::seed_from_u64(ipp_planners::stream_seed(
                seed,
                &method.name,
                fields.ids[f],
                r,
            ));
            let mut planner = method.planner();
            let episode = episode.for_episode(noise_seed(seed, fields.ids[f], r));
            let mut calibration = None;
            let mut mote_rmse = None;
            let records = ipp_planners::run_episode_observed(
                fields.truths[f],
                &episode,
                planner.as_mut(),
                &mut rng,
                &mut |ep| {
                    if ep.done() {
                        calibration = Some(Calibration::of(ep));
                        let (nx, ny) = ep.size();
                        mote_rmse = fields.motes.map(|m| m.rmse(ep.mean(), nx, ny, f));
                    }
                },
            )
            .map_err(|source| EvalError::Episode {
                method: method.name.clone(),
                field: fields.ids[f],
                run: r,
                source,
            })?;
            progress();
            Ok(EpisodeResult {
                method: m,
                field: f,
                run: r,
                records,
                choices: planner.choices().to_vec(),
                calibration,
                mote_rmse,
            })
        })
        .collect()
}
