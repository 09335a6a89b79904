//! `ipp train --config C [--out DIR]` and `ipp train --resume DIR`: DQN
//! training of a planner-selection policy.
//!
//! A run folder (default `runs/<config name>/`) holds:
//! * `config.toml`: the config, copied at the start (a resume reads it);
//! * `train.csv`: one row per training episode (episode, timesteps,
//!   reward, final_rmse, final_distance, epsilon, loss);
//! * `validation.csv`: every `validate_every` steps, the greedy policy on
//!   each validation field (`validation_runs` noise seeds each) (timesteps, episodes, mean_reward,
//!   mean_final_rmse, mean_final_distance);
//! * `validation_baselines.csv`: each action's LS planner alone on the
//!   validation fields (mean final RMSE and distance), for reference;
//! * `train.log`: events with wall-clock times (start, validation,
//!   checkpoints, resumes and whether the replay buffer was restored);
//! * `ckpt-<timesteps>/` and `latest`: the newest checkpoint;
//! * `model.bpk` + `model.json`: the final weights and their model card
//!   (network shape, actions, budget), what `ipp eval` loads;
//! * `best_model.bpk` + `best_model.json`: the weights of the validation
//!   with the lowest final RMSE so far (stable-baselines3's best model;
//!   each checkpoint keeps a copy, so a resume restores the one of its
//!   checkpoint), for choosing the policy by validation;
//! * `learning_curve.png`: episode rewards with their rolling mean, and
//!   final RMSE of training and validation (redrawn at every checkpoint;
//!   `ipp train --plot DIR` redraws it from the CSVs).
//!
//! The CSVs are a function of the config (same config and seed, same
//! rows); `train.log` is not (it has times). A resume truncates both CSVs
//! to the checkpoint, so a resumed run's files equal an uninterrupted one's
//! when the replay buffer was saved.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use ipp_dqn::{Dqn, DqnConfig, QNetConfig};
use ipp_env::{IppEnv, IppEnvConfig, RewardConfig};
use rand::{SeedableRng, rngs::StdRng, seq::SliceRandom};
use serde::{Deserialize, Serialize};

use crate::InputError;
use crate::dataset::read_config;

/// `configs/rl/*.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Dataset folder; training uses its default split's train fields.
    pub dataset: PathBuf,
    /// The actions, as LS radii (RL-21: `[2, 1]`).
    pub actions: Vec<f64>,
    /// Samples per episode, seeds included (default 15).
    #[serde(default = "default_budget")]
    pub budget: usize,
    /// Seed cells (default `[[1, 1], [2, 2], [3, 3]]`).
    #[serde(default = "default_seeds")]
    pub seeds: Vec<[usize; 2]>,
    /// Train fields held out for validation (drawn with the DQN seed;
    /// default 12, a tenth of the shipped train split).
    #[serde(default = "default_validation")]
    pub validation_fields: usize,
    /// Greedy episodes per validation field, each with its own noise seed
    /// (default 3; the validation's mean is over fields and runs).
    #[serde(default = "default_validation_runs")]
    pub validation_runs: usize,
    /// Environment steps between validations (default 5000).
    #[serde(default = "default_every")]
    pub validate_every: u64,
    /// Environment steps between checkpoints (default 5000).
    #[serde(default = "default_every")]
    pub checkpoint_every: u64,
    /// Save the replay buffer in checkpoints, for a bit-identical resume
    /// (default true; about 12 KB per stored observation).
    #[serde(default = "default_true")]
    pub save_replay: bool,
    /// The reward.
    #[serde(default)]
    pub reward: RewardToml,
    /// The network's widths.
    #[serde(default)]
    pub network: NetworkToml,
    /// DQN settings (stable-baselines3's defaults when absent).
    #[serde(default)]
    pub dqn: DqnConfig,
    /// The burn backend that trains: `flex` (default), `ndarray` or
    /// `libtorch` (the last two only in builds with their cargo features).
    /// A resume continues bit-identically on the run's own backend.
    #[serde(default)]
    pub backend: ipp_dqn::Backend,
}

fn default_budget() -> usize {
    15
}
fn default_seeds() -> Vec<[usize; 2]> {
    vec![[1, 1], [2, 2], [3, 3]]
}
fn default_validation() -> usize {
    12
}
fn default_validation_runs() -> usize {
    3
}
fn default_every() -> u64 {
    5000
}
fn default_true() -> bool {
    true
}

/// `[reward]`: defaults of [`RewardConfig::default`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardToml {
    /// C.
    pub c: f64,
    /// beta.
    pub beta: f64,
    /// Normalise RMSE by the RMSE after the seeds.
    pub normalise: bool,
    /// Factor on every reward (default 1, the paper's reward).
    pub scale: f64,
}

impl Default for RewardToml {
    fn default() -> Self {
        let r = RewardConfig::default();
        RewardToml {
            c: r.c,
            beta: r.beta,
            normalise: r.normalise,
            scale: r.scale,
        }
    }
}

/// `[network]`: the paper's widths by default.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NetworkToml {
    /// Convolution widths.
    pub conv: Vec<usize>,
    /// Width of the t' branch.
    pub scalar_width: usize,
    /// Hidden width.
    pub hidden: usize,
}

impl Default for NetworkToml {
    fn default() -> Self {
        let p = QNetConfig::paper(3, 2);
        NetworkToml {
            conv: p.conv,
            scalar_width: p.scalar_width,
            hidden: p.hidden,
        }
    }
}

/// `model.json` beside a weights file: what `ipp eval` needs to run it.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelCard {
    /// The network's shape.
    pub net: QNetConfig,
    /// LS radii, in the network's action order.
    pub actions: Vec<f64>,
    /// Episode budget of the observation's t' = t / budget.
    pub budget: usize,
    /// Environment steps trained.
    pub timesteps: u64,
    /// Gradient steps taken.
    pub gradient_steps: u64,
}

impl ModelCard {
    /// Reads `path` (JSON), naming the file in errors.
    pub fn read(path: &Path) -> anyhow::Result<ModelCard> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            InputError(format!(
                "{}: cannot read the model card ({e}); `ipp train` writes it beside model.bpk (see scripts/reproduce.sh)",
                path.display()
            ))
        })?;
        serde_json::from_str(&text)
            .map_err(|e| InputError(format!("{}: {e}", path.display())).into())
    }
}

fn reward_config(r: &RewardToml) -> RewardConfig {
    RewardConfig {
        c: r.c,
        beta: r.beta,
        normalise: r.normalise,
        scale: r.scale,
    }
}

/// The network of a config.
fn net_config(cfg: &TrainConfig) -> QNetConfig {
    QNetConfig {
        conv: cfg.network.conv.clone(),
        scalar_width: cfg.network.scalar_width,
        hidden: cfg.network.hidden,
        ..QNetConfig::paper(3, cfg.actions.len())
    }
}

/// Checks a train config; on success gives the device of its backend (an
/// error when this build lacks it, so `--check` catches that too).
fn check(cfg: &TrainConfig, path: &Path) -> anyhow::Result<burn::prelude::Device> {
    let bad =
        |msg: String| -> anyhow::Error { InputError(format!("{}: {msg}", path.display())).into() };
    ipp_env::check_actions(&cfg.actions).map_err(|e| bad(e.to_string()))?;
    let device = cfg
        .backend
        .device()
        .map_err(|e| bad(e.to_string().trim_start_matches("dqn settings: ").into()))?;
    if cfg.validation_runs == 0 {
        return Err(bad("validation_runs: expected at least 1".into()));
    }
    if cfg.validate_every == 0 || cfg.checkpoint_every == 0 {
        return Err(bad(
            "validate_every / checkpoint_every: expected at least 1".into(),
        ));
    }
    if cfg.network.conv.len() > 5 || cfg.network.conv.contains(&0) {
        return Err(bad(
            "network.conv: expected at most 5 positive widths (32 x 32 planes)".into(),
        ));
    }
    if cfg.network.hidden == 0 || cfg.network.scalar_width == 0 {
        return Err(bad(
            "network.hidden / network.scalar_width: expected at least 1".into(),
        ));
    }
    reward_config(&cfg.reward)
        .validate()
        .map_err(|e| bad(e.to_string()))?;
    cfg.dqn.validate().map_err(|e| {
        bad(format!(
            "[dqn] {}",
            e.to_string().trim_start_matches("dqn settings: ")
        ))
    })?;
    Ok(device)
}

/// The dataset, its train fields and the validation fields: the train
/// split, less a validation subset drawn with the seed.
fn load_fields(
    cfg: &TrainConfig,
    cfg_path: &Path,
) -> anyhow::Result<(ipp_fields::Dataset, Vec<usize>, Vec<usize>)> {
    let (ds, meta) =
        ipp_fields::Dataset::load(&cfg.dataset).map_err(|e| InputError(e.to_string()))?;
    let mut train_ids = meta.train.clone();
    if cfg.validation_fields >= train_ids.len() {
        return Err(InputError(format!(
            "{}: validation_fields = {}, but the train split has {} fields",
            cfg_path.display(),
            cfg.validation_fields,
            train_ids.len()
        ))
        .into());
    }
    train_ids.shuffle(&mut StdRng::seed_from_u64(cfg.dqn.seed ^ 0x005e_ed0f_7a11));
    let val_ids: Vec<usize> = train_ids.drain(..cfg.validation_fields).collect();
    train_ids.sort_unstable();
    Ok((ds, train_ids, val_ids))
}

/// `ipp train --config C --check`: reads and checks the config and its
/// dataset without training or writing anything.
pub fn check_only(config: &Path) -> anyhow::Result<()> {
    let cfg: TrainConfig = read_config(config)?;
    check(&cfg, config)?;
    let (_, train_ids, val_ids) = load_fields(&cfg, config)?;
    say!(
        "{}: ok (actions {:?}, {} train fields, {} validation fields, {} steps)",
        config.display(),
        cfg.actions,
        train_ids.len(),
        val_ids.len(),
        cfg.dqn.total_timesteps
    );
    Ok(())
}

/// Runs `ipp train`.
pub fn run(
    config: Option<&Path>,
    resume: Option<&Path>,
    out: Option<&Path>,
    until: Option<u64>,
) -> anyhow::Result<()> {
    let (run_dir, cfg_path, resuming) = match (config, resume) {
        (Some(c), None) => {
            let dir = match out {
                Some(o) => o.to_path_buf(),
                None => PathBuf::from("runs").join(
                    c.file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_else(|| "train".into()),
                ),
            };
            (dir, c.to_path_buf(), false)
        }
        (None, Some(d)) => {
            if out.is_some() {
                return Err(InputError(
                    "--out does not apply to --resume (the run folder is DIR)".into(),
                )
                .into());
            }
            (d.to_path_buf(), d.join("config.toml"), true)
        }
        _ => {
            return Err(InputError(
                "give either --config C (a new run) or --resume DIR (continue one)".into(),
            )
            .into());
        }
    };
    let cfg: TrainConfig = read_config(&cfg_path)?;
    let device = check(&cfg, &cfg_path)?;
    let net = net_config(&cfg);

    let (mut agent, note) = if resuming {
        let (agent, r) = Dqn::resume(&run_dir, device).map_err(|e| InputError(e.to_string()))?;
        if agent.net_config() != &net || agent.config() != &cfg.dqn {
            return Err(InputError(format!(
                "{}: the config no longer matches the checkpoint's settings ({})",
                cfg_path.display(),
                r.checkpoint.join("state.json").display()
            ))
            .into());
        }
        let best_note = if until.is_some_and(|u| u <= agent.timesteps()) {
            String::new()
        } else {
            format!(
                "; {}",
                restore_best(&r.checkpoint, &run_dir, agent.timesteps())?
            )
        };
        let note = format!(
            "resumed from {} at {} steps; replay buffer {}{best_note}",
            r.checkpoint.display(),
            agent.timesteps(),
            if r.replay_restored {
                format!("restored ({} transitions)", agent.replay().len())
            } else {
                "not saved: continuing with an EMPTY buffer (not bit-identical to an uninterrupted run)".into()
            }
        );
        if let Some(u) = until.filter(|&u| u <= agent.timesteps()) {
            // Nothing to train: export the checkpoint's weights, with the
            // logs cut to the checkpoint as a resume would.
            prepare_logs(&run_dir, &agent)?;
            restore_best(&r.checkpoint, &run_dir, agent.timesteps())?;
            plot_learning_curve(&run_dir)?;
            write_model(&agent, &run_dir, &cfg)?;
            let mut log = append(&run_dir.join("train.log"))?;
            writeln!(
                log,
                "[unix {}] exported model.bpk at {} steps (--until {u})",
                unix_now(),
                agent.timesteps()
            )?;
            log.flush()?;
            say!(
                "{} holds {} steps (--until {u}): wrote {} and model.json, no training",
                r.checkpoint.display(),
                agent.timesteps(),
                run_dir.join("model.bpk").display()
            );
            return Ok(());
        }
        (agent, note)
    } else {
        if run_dir.join("latest").exists() || run_dir.join("train.csv").exists() {
            return Err(InputError(format!(
                "{}: already holds a run; continue it with --resume {} or choose another --out",
                run_dir.display(),
                run_dir.display()
            ))
            .into());
        }
        std::fs::create_dir_all(&run_dir).with_context(|| run_dir.display().to_string())?;
        let text = std::fs::read(&cfg_path).with_context(|| cfg_path.display().to_string())?;
        ipp_fields::write_atomic(&run_dir.join("config.toml"), &text)?;
        (
            Dqn::new(net, cfg.dqn.clone(), device),
            "started".to_string(),
        )
    };

    let (ds, train_ids, val_ids) = load_fields(&cfg, &cfg_path)?;
    let field = |k: usize| ds.field(k).unwrap_or_default();
    let env_cfg = IppEnvConfig {
        episode: ipp_planners::EpisodeConfig {
            budget: cfg.budget,
            seeds: cfg.seeds.iter().map(|s| (s[0], s[1])).collect(),
        },
        actions: cfg.actions.clone(),
        reward: reward_config(&cfg.reward),
    };
    let mut env = IppEnv::new(
        train_ids.iter().map(|&k| field(k)).collect(),
        ds.nx(),
        ds.ny(),
        env_cfg.clone(),
    )?;
    let mut val_envs = val_ids
        .iter()
        .map(|&k| IppEnv::new(vec![field(k)], ds.nx(), ds.ny(), env_cfg.clone()))
        .collect::<Result<Vec<_>, _>>()?;

    let (train_csv, val_csv) = prepare_logs(&run_dir, &agent)?;
    // Reference: each action's LS planner alone on the validation fields.
    let mut refs = String::from("planner,mean_final_rmse,mean_final_distance\n");
    for &r in &cfg.actions {
        let (mut rmse, mut dist) = (0.0, 0.0);
        let n = (val_ids.len() * cfg.validation_runs) as f64;
        for &k in &val_ids {
            for run in 0..cfg.validation_runs {
                let mut rng = StdRng::seed_from_u64(validation_seed(k, run));
                let recs = ipp_planners::run_episode(
                    field(k),
                    ds.nx(),
                    ds.ny(),
                    &env_cfg.episode,
                    &mut ipp_planners::LocalSearch::new(r),
                    &mut rng,
                )?;
                if let Some(last) = recs.last() {
                    rmse += last.rmse / n;
                    dist += last.distance / n;
                }
            }
        }
        refs.push_str(&format!("LS-{r},{rmse},{dist}\n"));
    }
    ipp_fields::write_atomic(&run_dir.join("validation_baselines.csv"), refs.as_bytes())?;
    let mut train_log = append(&train_csv)?;
    let mut val_log = append(&val_csv)?;
    let mut events = append(&run_dir.join("train.log"))?;
    let t0 = Instant::now();
    let mut event = |msg: &str| -> anyhow::Result<()> {
        writeln!(
            events,
            "[unix {}, +{:.0} s] {msg}",
            unix_now(),
            t0.elapsed().as_secs_f64()
        )?;
        events.flush()?;
        Ok(())
    };
    event(&format!(
        "{note}; {} train fields, {} validation fields {:?}; backend {}, {} rayon threads",
        train_ids.len(),
        val_ids.len(),
        val_ids,
        cfg.backend,
        rayon::current_num_threads()
    ))?;
    if resuming {
        eprintln!("ipp train: {note}");
    }

    let total = cfg.dqn.total_timesteps;
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} steps ({elapsed}, eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix("ipp train");
    bar.set_position(agent.timesteps());
    bar.reset_eta();
    let start_steps = agent.timesteps();
    let mut last_val = None;
    let mut best = best_so_far(&run_dir)?;
    while !agent.finished() {
        let before = agent.timesteps();
        let log = agent.train_episode(&mut env)?;
        let info = env.last_step().cloned();
        let (rmse, dist) = info
            .as_ref()
            .map_or((f64::NAN, f64::NAN), |i| (i.rmse[i.action], i.distance));
        writeln!(
            train_log,
            "{},{},{},{},{},{},{}",
            log.episode, log.timesteps, log.reward, rmse, dist, log.epsilon, log.loss
        )?;
        // One row per episode (a second or more apart): flushed so that
        // `tail -f train.csv` follows a run.
        train_log.flush()?;
        bar.set_position(agent.timesteps());
        let rate = (agent.timesteps() - start_steps) as f64 / t0.elapsed().as_secs_f64().max(1e-9);
        bar.set_message(format!(
            "{rate:.1} steps/s, ep {} reward {:.3e} rmse {rmse:.3}",
            log.episode, log.reward
        ));
        let now = agent.timesteps();
        let crossed = |every: u64| before / every != now / every || agent.finished();
        if crossed(cfg.validate_every) {
            let v = validate(&agent, &mut val_envs, &val_ids, cfg.validation_runs)?;
            writeln!(
                val_log,
                "{now},{},{},{},{}",
                agent.episodes(),
                v.0,
                v.1,
                v.2
            )?;
            val_log.flush()?;
            last_val = Some(v);
            event(&format!(
                "validation at {now} steps: mean reward {:.4e}, final RMSE {:.4}, distance {:.1}",
                v.0, v.1, v.2
            ))?;
            if v.1 < best {
                best = v.1;
                write_model_as(&agent, &run_dir, &cfg, BEST)?;
                event(&format!(
                    "best validation so far: {BEST}.bpk holds the weights of {now} steps"
                ))?;
            }
        }
        let stop = until.is_some_and(|u| now >= u) && !agent.finished();
        if crossed(cfg.checkpoint_every) || stop {
            train_log.flush()?;
            let dir = agent.save_checkpoint(&run_dir, cfg.save_replay)?;
            copy_best(&run_dir, &dir)?;
            plot_learning_curve(&run_dir)?;
            event(&format!(
                "checkpoint {} ({} steps, {} gradient steps{})",
                dir.display(),
                now,
                agent.gradient_steps(),
                if cfg.save_replay {
                    ", replay saved"
                } else {
                    ", replay not saved"
                }
            ))?;
        }
        if stop {
            bar.finish_and_clear();
            write_model(&agent, &run_dir, &cfg)?;
            event(&format!(
                "stopped at {now} steps (--until); model.bpk holds these weights"
            ))?;
            say!(
                "stopped at {now} steps ({} episodes), weights in {}; continue with: ipp train --resume {}",
                agent.episodes(),
                run_dir.join("model.bpk").display(),
                run_dir.display()
            );
            return Ok(());
        }
    }
    train_log.flush()?;
    bar.finish_and_clear();
    write_model(&agent, &run_dir, &cfg)?;
    plot_learning_curve(&run_dir)?;
    event(&format!("finished at {} steps", agent.timesteps()))?;
    say!(
        "trained {} steps ({} episodes, {} gradient steps) in {:.1} s this session; last validation: {}",
        agent.timesteps(),
        agent.episodes(),
        agent.gradient_steps(),
        t0.elapsed().as_secs_f64(),
        last_val.map_or("none".to_string(), |v| format!(
            "final RMSE {:.4}, distance {:.1}",
            v.1, v.2
        ))
    );
    say!("weights: {}", run_dir.join("model.bpk").display());
    Ok(())
}

/// The noise seed of validation run `run` on dataset field `k` (run 0:
/// `k`), shared by the greedy policy and the reference planners.
fn validation_seed(k: usize, run: usize) -> u64 {
    k as u64 + 1_000_003 * run as u64
}

/// Greedy episodes on every validation field, `runs` each: mean reward,
/// final RMSE and distance. The seeds are fixed ([`validation_seed`]), so
/// validations differ only by the weights.
fn validate(
    agent: &Dqn,
    envs: &mut [IppEnv<'_>],
    ids: &[usize],
    runs: usize,
) -> anyhow::Result<(f64, f64, f64)> {
    let (mut r, mut rmse, mut dist) = (0.0, 0.0, 0.0);
    for (env, &k) in envs.iter_mut().zip(ids) {
        for run in 0..runs {
            let (reward, _) = agent.evaluate(env, validation_seed(k, run), 0.0)?;
            r += reward;
            if let Some(i) = env.last_step() {
                rmse += i.rmse[i.action];
                dist += i.distance;
            }
        }
    }
    let n = (envs.len() * runs).max(1) as f64;
    Ok((r / n, rmse / n, dist / n))
}

/// Makes `path` a CSV with `header` and the existing rows that `keep`
/// accepts (all of them on a fresh run: there are none), atomically.
fn prepare_csv(path: &Path, header: &str, keep: impl Fn(&str) -> bool) -> anyhow::Result<()> {
    let mut text = format!("{header}\n");
    if let Ok(old) = std::fs::read_to_string(path) {
        for row in old.lines().skip(1).filter(|r| keep(r)) {
            text.push_str(row);
            text.push('\n');
        }
    }
    ipp_fields::write_atomic(path, text.as_bytes())?;
    Ok(())
}

/// Creates the run's `train.csv` and `validation.csv` with their headers,
/// or cuts them to `agent`'s checkpoint (a resume): rows of later episodes
/// and steps are dropped. Returns their paths.
fn prepare_logs(run_dir: &Path, agent: &Dqn) -> anyhow::Result<(PathBuf, PathBuf)> {
    let train_csv = run_dir.join("train.csv");
    let val_csv = run_dir.join("validation.csv");
    let episodes = agent.episodes();
    let steps = agent.timesteps();
    prepare_csv(
        &train_csv,
        "episode,timesteps,reward,final_rmse,final_distance,epsilon,loss",
        |row| {
            row.split(',')
                .next()
                .and_then(|v| v.parse::<u64>().ok())
                .is_some_and(|e| e < episodes)
        },
    )?;
    prepare_csv(
        &val_csv,
        "timesteps,episodes,mean_reward,mean_final_rmse,mean_final_distance",
        |row| {
            row.split(',')
                .next()
                .and_then(|v| v.parse::<u64>().ok())
                .is_some_and(|t| t <= steps)
        },
    )?;
    Ok((train_csv, val_csv))
}

/// Writes the online network's weights to `run_dir/model.bpk` and its
/// model card to `run_dir/model.json` (each atomically).
fn write_model(agent: &Dqn, run_dir: &Path, cfg: &TrainConfig) -> anyhow::Result<()> {
    write_model_as(agent, run_dir, cfg, "model")
}

/// The stem of the best validation's weights and card in a run folder.
const BEST: &str = "best_model";

/// As [`write_model`], to `run_dir/<stem>.bpk` and `<stem>.json`.
fn write_model_as(
    agent: &Dqn,
    run_dir: &Path,
    cfg: &TrainConfig,
    stem: &str,
) -> anyhow::Result<()> {
    agent.save_weights(&run_dir.join(format!("{stem}.bpk")))?;
    let card = ModelCard {
        net: agent.net_config().clone(),
        actions: cfg.actions.clone(),
        budget: cfg.budget,
        timesteps: agent.timesteps(),
        gradient_steps: agent.gradient_steps(),
    };
    ipp_fields::write_atomic(
        &run_dir.join(format!("{stem}.json")),
        &serde_json::to_vec_pretty(&card)?,
    )?;
    Ok(())
}

/// Copies the best model (weights, then card) from folder `from` to `to`,
/// each file atomically; whether there was one.
fn copy_best(from: &Path, to: &Path) -> anyhow::Result<bool> {
    let mut any = false;
    for ext in ["bpk", "json"] {
        let src = from.join(format!("{BEST}.{ext}"));
        if src.is_file() {
            let bytes = std::fs::read(&src).with_context(|| src.display().to_string())?;
            ipp_fields::write_atomic(&to.join(format!("{BEST}.{ext}")), &bytes)?;
            any = true;
        }
    }
    Ok(any)
}

/// On resume: the run folder's best model becomes the checkpoint's copy;
/// with none there (a checkpoint older than best models), one written
/// after the checkpoint is removed. Returns what to say in the log.
fn restore_best(checkpoint: &Path, run_dir: &Path, steps: u64) -> anyhow::Result<String> {
    if copy_best(checkpoint, run_dir)? {
        return Ok(format!("{BEST}.bpk restored from the checkpoint"));
    }
    let card = run_dir.join(format!("{BEST}.json"));
    if card.is_file() && ModelCard::read(&card)?.timesteps > steps {
        for ext in ["bpk", "json"] {
            let f = run_dir.join(format!("{BEST}.{ext}"));
            std::fs::remove_file(&f).with_context(|| f.display().to_string())?;
        }
        return Ok(format!(
            "{BEST}.bpk was written after the checkpoint: removed"
        ));
    }
    Ok(format!("no {BEST}.bpk in the checkpoint"))
}

/// The final RMSE of the validation whose weights `best_model.bpk` holds
/// (its card's timesteps in `validation.csv`); infinity when there is none.
fn best_so_far(run_dir: &Path) -> anyhow::Result<f64> {
    let card = run_dir.join(format!("{BEST}.json"));
    if !card.is_file() {
        return Ok(f64::INFINITY);
    }
    let t = ModelCard::read(&card)?.timesteps.to_string();
    let val = run_dir.join("validation.csv");
    let text = std::fs::read_to_string(&val).with_context(|| val.display().to_string())?;
    Ok(text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|f| f.first() == Some(&t.as_str()))
        .and_then(|f| f.get(3).and_then(|v| v.parse().ok()))
        .unwrap_or(f64::INFINITY))
}

/// Seconds since the Unix epoch (0 if the clock is before it).
fn unix_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

fn append(path: &Path) -> anyhow::Result<std::io::BufWriter<std::fs::File>> {
    let f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .with_context(|| path.display().to_string())?;
    Ok(std::io::BufWriter::new(f))
}

/// Draws `run_dir/learning_curve.png` from the run's CSVs (rolling mean
/// over 100 episodes).
pub fn plot_learning_curve(run_dir: &Path) -> anyhow::Result<PathBuf> {
    let read = |name: &str| -> anyhow::Result<Vec<Vec<f64>>> {
        let p = run_dir.join(name);
        let text = std::fs::read_to_string(&p)
            .map_err(|e| InputError(format!("{}: cannot read: {e}", p.display())))?;
        Ok(text
            .lines()
            .skip(1)
            .map(|l| {
                l.split(',')
                    .map(|v| v.parse::<f64>().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect())
    };
    let episodes: Vec<(f64, f64, f64)> = read("train.csv")?
        .iter()
        .filter(|r| r.len() >= 4 && r[1].is_finite() && r[2].is_finite() && r[3].is_finite())
        .map(|r| (r[1], r[2], r[3]))
        .collect();
    let validation: Vec<(f64, f64)> = read("validation.csv")?
        .iter()
        .filter(|r| r.len() >= 4 && r[0].is_finite() && r[3].is_finite())
        .map(|r| (r[0], r[3]))
        .collect();
    let name = run_dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let refs: Vec<(String, f64)> =
        std::fs::read_to_string(run_dir.join("validation_baselines.csv"))
            .unwrap_or_default()
            .lines()
            .skip(1)
            .filter_map(|l| {
                let mut it = l.split(',');
                let name = it.next()?.to_string();
                let v = it.next()?.parse::<f64>().ok()?;
                Some((format!("{name} on the validation fields"), v))
            })
            .collect();
    let out = run_dir.join("learning_curve.png");
    ipp_eval::plots::learning_curve(
        &out,
        &format!("{name}: learning curve ({} episodes)", episodes.len()),
        &episodes,
        &validation,
        &refs,
        100,
    )?;
    Ok(out)
}
