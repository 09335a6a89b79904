//! The measurements behind `ipp bench`: kriging, a GS episode, the
//! reward's C ablation, DQN speed and the beliefs' calibration
//! ([`belief()`]). Each returns the lines to print,
//! the last one JSON where a script reads it.

use std::time::Instant;

use ipp_geostat::{FitOptions, Grid, KrigingOptions, ModelKind, OrdinaryKriging};
use rand::{SeedableRng, rngs::StdRng, seq::SliceRandom};

use crate::error::{ExperimentError, Result, as_input};

mod belief;

pub use belief::{belief, design};

/// The smooth synthetic field the benchmark samples (about 17..23, like the
/// lab's temperatures).
pub fn smooth_field(x: f64, y: f64) -> f64 {
    20.0 + 2.0 * (x / 6.0).sin() * (y / 7.0).cos() + 0.05 * x - 0.03 * y
}

/// `n` distinct random cells of a 32 x 32 grid with the field's values.
pub fn sample(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    sample_on(n, 32, 32, seed)
}

/// `n` distinct random nodes of an `nx` x `ny` unit grid with the field's
/// values (`n` at most the nodes).
pub fn sample_on(n: usize, nx: usize, ny: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut cells: Vec<usize> = (0..nx * ny).collect();
    let mut rng = StdRng::seed_from_u64(seed);
    cells.shuffle(&mut rng);
    let xs: Vec<f64> = cells[..n].iter().map(|c| (c % nx) as f64).collect();
    let ys: Vec<f64> = cells[..n].iter().map(|c| (c / nx) as f64).collect();
    let zs = xs
        .iter()
        .zip(&ys)
        .map(|(&x, &y)| smooth_field(x, y))
        .collect();
    (xs, ys, zs)
}

/// What `ipp bench krige` measures.
#[derive(Clone, Debug)]
pub struct KrigeBench {
    /// Sample points.
    pub points: usize,
    /// Local kriging from this many nearest samples (`None`: global).
    pub neighbors: Option<usize>,
    /// Repetitions.
    pub reps: usize,
    /// Seed of the point set.
    pub seed: u64,
    /// The prediction grid (unit spacing from the origin).
    pub grid: (usize, usize),
    /// Threads (`None`: rayon's global pool).
    pub threads: Option<usize>,
    /// Move the samples off the grid nodes by (0.37, 0.61) cells (the
    /// scattered-sample path instead of the on-node one).
    pub scattered: bool,
}

/// The largest grid `ipp bench krige` takes (4096 x 4096 nodes).
pub const MAX_BENCH_GRID: usize = 1 << 24;

impl KrigeBench {
    /// Checks the settings: the grid (1 to [`MAX_BENCH_GRID`] nodes), the
    /// points (2 to the nodes, at most the global or local limit of `ipp
    /// krige`), `neighbors`, the repetitions and threads. Gives the nodes.
    fn check(&self) -> Result<usize> {
        let b = self;
        let (nx, ny) = b.grid;
        let cells = nx.checked_mul(ny).filter(|&c| c > 0 && c <= MAX_BENCH_GRID);
        let Some(cells) = cells else {
            return Err(ExperimentError::Input(format!(
                "--grid {nx}x{ny}: expected at least 1 and at most {MAX_BENCH_GRID} nodes"
            )));
        };
        let (cap, kind) = match b.neighbors {
            None => (crate::krige::MAX_POINTS, "global kriging"),
            Some(_) => (crate::krige::MAX_LOCAL_POINTS, "local kriging"),
        };
        let most = cells.min(cap);
        let points = b.points;
        if !(2..=most).contains(&points) {
            let hint = if b.neighbors.is_none() && points > cap {
                " (more with --neighbors K)"
            } else {
                ""
            };
            return Err(ExperimentError::Input(format!(
                "--points: expected 2..={most} (the grid's nodes, at most {cap} for {kind}), got {points}{hint}"
            )));
        }
        // The kriging crate's own check of `neighbors`.
        let options = KrigingOptions {
            neighbors: b.neighbors,
            ..KrigingOptions::default()
        };
        options
            .check(points)
            .map_err(|e| ExperimentError::Input(format!("--neighbors: {e}")))?;
        if !(1..=MAX_REPS).contains(&b.reps) {
            return Err(ExperimentError::Input(format!(
                "--reps {}: expected 1 to {MAX_REPS}",
                b.reps
            )));
        }
        if b.threads.is_some_and(|t| !(1..=MAX_THREADS).contains(&t)) {
            return Err(ExperimentError::Input(format!(
                "--threads: expected 1 to {MAX_THREADS}"
            )));
        }
        Ok(cells)
    }
}

/// Runs the benchmark (fit + predict on the grid, `reps` times) and prints
/// the median as a JSON last line.
pub fn krige(b: &KrigeBench, save_points: Option<&std::path::Path>) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let cells = b.check()?;
    let (nx, ny) = b.grid;
    let points = b.points;
    let reps = b.reps;
    let (mut xs, mut ys, zs) = sample_on(points, nx, ny, b.seed);
    if b.scattered {
        xs.iter_mut().for_each(|x| *x += 0.37);
        ys.iter_mut().for_each(|y| *y += 0.61);
    }
    if let Some(path) = save_points {
        let json = serde_json::json!({"xs": xs, "ys": ys, "zs": zs});
        let bytes = serde_json::to_vec_pretty(&json).map_err(as_input)?;
        crate::krige::write_output(path, &bytes)?;
    }
    let grid = Grid::cells(nx, ny);
    let opts = FitOptions::new(ModelKind::Spherical);
    let kopts = KrigingOptions {
        neighbors: b.neighbors,
        ..KrigingOptions::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(b.threads.unwrap_or(0))
        .build()
        .map_err(as_input)?;
    let threads = pool.current_num_threads();
    let probe = cells / 2;
    let (times, checksum) = pool.install(|| -> Result<(Vec<f64>, f64)> {
        let mut times = Vec::with_capacity(reps);
        let mut checksum = 0.0;
        for _ in 0..reps {
            let t = Instant::now();
            let ok = OrdinaryKriging::with_options(&xs, &ys, &zs, opts.clone(), &kopts)?;
            let p = ok.predict_grid(&grid);
            times.push(t.elapsed().as_secs_f64() * 1e6);
            checksum += p.mean[probe] + p.variance[probe];
        }
        Ok((times, checksum))
    })?;
    let mut times = times;
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let on = if b.scattered { "scattered" } else { "on nodes" };
    let how = match b.neighbors {
        None => "global".to_string(),
        Some(k) => format!("k = {k}"),
    };
    out.push(format!(
        "fit + predict {nx}x{ny}, n = {points} ({on}, {how}), {threads} threads, {reps} reps: min {:.1} us, median {median:.1} us, max {:.1} us (checksum {checksum:.6})",
        times[0],
        times[times.len() - 1]
    ));
    out.push(format!(
        "{}",
        serde_json::json!({"points": points, "neighbors": b.neighbors, "grid": [nx, ny], "threads": threads, "samples": on, "median_us": median})
    ));
    Ok(out)
}

/// `ipp bench episode`: a GS episode on one field, timed.
pub fn episode(dataset: &std::path::Path, field: usize, reps: usize) -> Result<Vec<String>> {
    let mut out = Vec::new();
    use ipp_planners::{EpisodeConfig, GlobalSearch, run_episode};
    let (ds, _) = ipp_fields::Dataset::load(dataset).map_err(as_input)?;
    let truth = ds.field(field).ok_or_else(|| {
        ExperimentError::Input(format!(
            "--field {field}: {} has {} fields",
            dataset.display(),
            ds.len()
        ))
    })?;
    if !(1..=MAX_REPS).contains(&reps) {
        return Err(ExperimentError::Input(format!(
            "--reps {reps}: expected 1 to {MAX_REPS}"
        )));
    }
    let cfg = EpisodeConfig::default().check(ds.nx(), ds.ny())?;
    let mut times = Vec::with_capacity(reps);
    let mut last = 0.0;
    for rep in 0..reps {
        let mut rng = StdRng::seed_from_u64(rep as u64);
        let t = Instant::now();
        let recs = run_episode(truth, &cfg, &mut GlobalSearch, &mut rng)?;
        times.push(t.elapsed().as_secs_f64() * 1e6);
        last = recs[recs.len() - 1].rmse;
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    out.push(format!(
        "GS episode on field {field}, {reps} reps: median {median:.1} us (final RMSE of the last rep {last:.4})"
    ));
    out.push(format!(
        "{}",
        serde_json::json!({"method": "GS", "field": field, "median_us": median})
    ));
    Ok(out)
}

/// `ipp bench reward-ablation`.
pub fn reward_ablation(dataset: &std::path::Path, runs: usize) -> Result<Vec<String>> {
    let mut out = Vec::new();
    use ipp_env::{IppEnv, IppEnvConfig, RewardConfig};
    use ipp_rl::Env;
    use rand::RngExt;
    if !(1..=1000).contains(&runs) {
        return Err(ExperimentError::Input(format!(
            "--runs {runs}: expected 1 to 1000"
        )));
    }
    let (ds, meta) = ipp_fields::Dataset::load(dataset).map_err(as_input)?;
    let fields: Vec<&[f64]> = meta.train.iter().filter_map(|&k| ds.field(k)).collect();
    if fields.is_empty() {
        return Err(ExperimentError::Input(format!(
            "{}: the default split has no train fields",
            dataset.display()
        )));
    }
    // A huge C so that no step errors: the RMSEs are what is measured.
    let episode = ipp_planners::EpisodeConfig::default().check(ds.nx(), ds.ny())?;
    let cfg = |normalise| -> Result<IppEnvConfig> {
        Ok(IppEnvConfig {
            episode: episode.clone(),
            actions: vec![3.0, 2.0, 1.0],
            reward: RewardConfig {
                c: 1e9,
                beta: 1.0,
                normalise,
                ..RewardConfig::default()
            }
            .check()?,
            extra_scalars: false,
        })
    };
    let mut rows = Vec::new();
    for normalise in [true, false] {
        let mut rho = Vec::new();
        let mut t_frac = Vec::new();
        for (i, f) in fields.iter().enumerate() {
            let mut env = IppEnv::new(vec![*f], cfg(normalise)?)?;
            for run in 0..runs {
                let mut rng =
                    StdRng::seed_from_u64(ipp_planners::stream_seed(0, "ablation", i, run));
                env.reset(rng.random())?;
                loop {
                    let s = env.step(rng.random_range(0..3))?;
                    let info = env.last_step().map(|l| l.rho).unwrap_or(f64::NAN);
                    rho.push(info);
                    t_frac.push(f64::from(s.observation.scalars[0]));
                    if s.terminated {
                        break;
                    }
                }
            }
        }
        rows.push((normalise, rho, t_frac));
    }
    out.extend(ablation_lines(&rows, fields.len(), runs));
    Ok(out)
}

/// The lines of `ipp bench reward-ablation`: per normalisation, the
/// decisions' RMSE quantiles and, for each C, the steps where `C - RMSE`
/// is not positive and the range of the rewards.
fn ablation_lines(rows: &[(bool, Vec<f64>, Vec<f64>)], fields: usize, runs: usize) -> Vec<String> {
    let mut out = Vec::new();
    out.push(format!(
        "RMSE after each decision, random LS-3/LS-2/LS-1 actions, {} train fields x {runs} runs:",
        fields
    ));
    for (normalise, rho, t) in rows {
        let mut sorted = rho.clone();
        sorted.sort_by(f64::total_cmp);
        let q = |p: f64| sorted[((sorted.len() - 1) as f64 * p) as usize];
        out.push(format!(
            "  {}: median {:.3}, 99th pct {:.3}, max {:.3}",
            if *normalise {
                "RMSE / RMSE after seeds"
            } else {
                "raw RMSE (C)"
            },
            q(0.5),
            q(0.99),
            q(1.0)
        ));
        for c in [1.0, 1.25, 1.5, 2.0, 3.0] {
            let bad = rho.iter().filter(|&&r| c - r <= 0.0).count();
            let beta = 4.0 * std::f64::consts::E;
            let rewards: Vec<f64> = rho
                .iter()
                .zip(t)
                .filter(|(r, _)| c - **r > 0.0)
                .map(|(r, t)| t / (c - r).powf(beta))
                .collect();
            let lo = rewards.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = rewards.iter().copied().fold(0.0, f64::max);
            out.push(format!(
                "    C = {c:<4}: C - RMSE <= 0 on {bad} of {} steps; |r| from {lo:.3e} to {hi:.3e}",
                rho.len()
            ));
        }
    }
    out
}

/// The most repetitions of a timed benchmark.
pub const MAX_REPS: usize = 1_000_000;

/// The most threads a benchmark's pool may have.
pub const MAX_THREADS: usize = 1024;

/// The most environment or train steps `bench dqn` times.
pub const MAX_STEPS: usize = 100_000;

/// `ipp bench dqn`.
pub fn dqn(
    dataset: &std::path::Path,
    env_steps: usize,
    train_steps: usize,
    backend: ipp_dqn::Backend,
) -> Result<Vec<String>> {
    let mut out = Vec::new();
    use ipp_rl::Env;
    if !(1..=MAX_STEPS).contains(&env_steps) || !(1..=MAX_STEPS).contains(&train_steps) {
        return Err(ExperimentError::Input(format!(
            "--env-steps / --train-steps: expected 1 to {MAX_STEPS}"
        )));
    }
    let device = backend
        .device()
        .map_err(|e| ExperimentError::Input(format!("--backend: {e}")))?;
    let (ds, meta) = ipp_fields::Dataset::load(dataset).map_err(as_input)?;
    let mut env = paper_env(&ds, &meta.train)?;
    let net = ipp_dqn::QNetConfig::paper(3, 2);
    let cfg = ipp_dqn::DqnConfig {
        buffer_size: 10_000,
        ..ipp_dqn::DqnConfig::default()
    };
    let cfg = cfg.check()?;
    let mut agent = ipp_dqn::Dqn::new(net, cfg, device);
    let mut obs = env.reset(1)?;
    let mut act_time = 0.0;
    let t0 = Instant::now();
    for k in 0..env_steps {
        let ta = Instant::now();
        let a = agent.greedy(&obs)?;
        act_time += ta.elapsed().as_secs_f64();
        let s = env.step(a)?;
        agent.remember(&obs, a, s.reward, &s.observation, s.terminated);
        obs = if s.terminated {
            env.reset(2 + k as u64)?
        } else {
            s.observation
        };
    }
    let env_s = t0.elapsed().as_secs_f64() / env_steps as f64;
    let act_us = act_time / env_steps as f64 * 1e6;
    // Enough transitions for a batch of 32.
    let mut fill_rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(3);
    while agent.replay().len() < 32 {
        let a = agent.act(&obs, 1.0, &mut fill_rng)?;
        let s = env.step(a)?;
        agent.remember(&obs, a, s.reward, &s.observation, s.terminated);
        obs = if s.terminated {
            env.reset(99)?
        } else {
            s.observation
        };
    }
    agent.gradient_step()?; // warm-up
    let t1 = Instant::now();
    for _ in 0..train_steps {
        agent.gradient_step()?;
    }
    let train_s = t1.elapsed().as_secs_f64() / train_steps as f64;
    out.push(format!(
        "paper network, {backend} backend, {} rayon threads: env step {:.1} ms (act {:.2} ms), train step {:.1} ms",
        rayon::current_num_threads(),
        env_s * 1e3,
        act_us / 1e3,
        train_s * 1e3
    ));
    out.push(format!(
        "{}",
        serde_json::json!({"env_steps_per_s": 1.0 / env_s, "train_steps_per_s": 1.0 / train_s, "act_us": act_us})
    ));
    Ok(out)
}

/// The paper's RL-21 environment (default episode and reward) over the
/// fields `ids` of `ds`.
fn paper_env<'a>(ds: &'a ipp_fields::Dataset, ids: &[usize]) -> Result<ipp_env::IppEnv<'a>> {
    let fields: Vec<&[f64]> = ids.iter().filter_map(|&k| ds.field(k)).collect();
    Ok(ipp_env::IppEnv::new(
        fields,
        ipp_env::IppEnvConfig {
            episode: ipp_planners::EpisodeConfig::default().check(ds.nx(), ds.ny())?,
            actions: vec![2.0, 1.0],
            reward: ipp_env::RewardConfig::default().check()?,
            extra_scalars: false,
        },
    )?)
}
