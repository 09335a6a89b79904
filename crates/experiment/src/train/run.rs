//! The training loop over a run folder: new runs, resumes, `--until`
//! stops and exports, validation, checkpoints and the best model.

use std::path::{Path, PathBuf};
use std::time::Instant;

use ipp_dqn::{CheckpointExtra, Dqn};
use ipp_env::{IppEnv, IppEnvConfig};
use ipp_fields::Dataset;
use rand::{SeedableRng, rngs::StdRng, seq::SliceRandom};
use serde::{Deserialize, Serialize};

use super::config::{TrainConfig, TrainPlan};
use super::folder::{Appender, BEST, RUN_MARKER, RunFolder, TrainRow, ValidationRow};
use super::validation::Validation;
use crate::error::{ExperimentError, Result, as_input};
use crate::policy::ModelCard;

/// How a training session starts.
#[derive(Clone, Debug)]
pub enum Start {
    /// A new run of the config at `config` in `run_dir` (which must not
    /// hold a run yet).
    New {
        /// The config file.
        config: PathBuf,
        /// The run folder.
        run_dir: PathBuf,
    },
    /// Continue the run in `run_dir` from its newest checkpoint (its
    /// `config.toml` is the config).
    Resume {
        /// The run folder.
        run_dir: PathBuf,
    },
}

impl Start {
    /// The default run folder of a config: `runs/<config stem>/`.
    pub fn default_run_dir(config: &Path) -> PathBuf {
        PathBuf::from("runs").join(
            config
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "train".into()),
        )
    }
}

/// What the loop reports after every episode.
#[derive(Clone, Debug)]
pub struct Progress {
    /// The episode's row of `train.csv`.
    pub row: TrainRow,
    /// Environment steps per second this session.
    pub steps_per_s: f64,
}

/// Sees a training session as it goes (the runner's progress bar).
pub trait TrainObserver {
    /// Training (re)starts at `timesteps` of `total`; `resumed` says from
    /// which checkpoint and whether the replay buffer came back.
    fn begin(&mut self, timesteps: u64, total: u64, resumed: Option<&str>) {
        let _ = (timesteps, total, resumed);
    }
    /// An episode finished.
    fn episode(&mut self, progress: &Progress) {
        let _ = progress;
    }
    /// Whether to stop after this episode as `--until` stops (a
    /// checkpoint and the weights so far; a resume continues to the bit):
    /// the runner says yes after SIGTERM (Slurm's preemption signal) or
    /// SIGINT.
    fn stop_requested(&self) -> bool {
        false
    }
}

impl TrainObserver for () {}

/// How a session ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// `--until` at or below the checkpoint: its weights exported, no
    /// training.
    Exported {
        /// The checkpoint folder.
        checkpoint: PathBuf,
        /// Its steps.
        timesteps: u64,
    },
    /// Stopped at `--until` with a checkpoint and the weights so far.
    Stopped {
        /// Steps.
        timesteps: u64,
        /// Episodes.
        episodes: u64,
    },
    /// Reached `total_timesteps`.
    Finished {
        /// Steps.
        timesteps: u64,
        /// Episodes.
        episodes: u64,
        /// Gradient steps.
        gradient_steps: u64,
        /// Seconds this session.
        seconds: f64,
        /// The last validation of this session.
        last_validation: Option<ValidationRow>,
    },
}

/// What `ipp train --check` found.
#[derive(Clone, Debug)]
pub struct CheckReport {
    /// The checked config.
    pub plan: TrainPlan,
    /// Train fields.
    pub train_fields: usize,
    /// Validation fields.
    pub validation_fields: usize,
}

/// What a checkpoint stores beside the agent (`state.json`'s `extra`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunState {
    /// The best validation so far, whose weights `best_model.bpk` holds.
    best: Option<Best>,
    /// SHA-256 of the run's `config.toml` when the checkpoint was written
    /// (a resume refuses an edited config).
    #[serde(default)]
    config_sha256: Option<String>,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Best {
    timesteps: u64,
    final_rmse: f64,
}

fn read_plan(path: &Path) -> Result<TrainPlan> {
    let cfg: TrainConfig = crate::read_toml(path)?;
    cfg.check(path)
}

/// What a run trains on: the dataset, its train fields and the validation
/// fields (the train split, less a validation subset drawn with the DQN
/// seed), and the episode checked on the dataset's grid (with the prior
/// learned from the train fields, when configured).
pub(super) struct Fields {
    ds: Dataset,
    train_ids: Vec<usize>,
    val_ids: Vec<usize>,
    episode: ipp_planners::CheckedEpisode,
}

fn load_fields(plan: &TrainPlan) -> Result<Fields> {
    let cfg = &plan.config;
    let input = |m: String| ExperimentError::input(&plan.path, m);
    let (ds, mut train_ids, _) = crate::load_dataset(
        &cfg.dataset,
        ipp_fields::Attribute::Temperature,
        cfg.split,
        &plan.path,
    )?;
    let episode = cfg
        .episode()
        .check(ds.nx(), ds.ny())
        .map_err(|e| input(e.to_string()))?;
    if cfg.validation_fields >= train_ids.len() {
        return Err(input(format!(
            "validation_fields = {}, but the train split has {} fields",
            cfg.validation_fields,
            train_ids.len()
        )));
    }
    train_ids.shuffle(&mut StdRng::seed_from_u64(cfg.dqn.seed ^ 0x005e_ed0f_7a11));
    let val_ids: Vec<usize> = train_ids.drain(..cfg.validation_fields).collect();
    train_ids.sort_unstable();
    let episode = match crate::belief::resolve(cfg.belief.as_ref(), cfg.prior).map_err(input)? {
        Some(b) => {
            let split = cfg.split.map(|k| k.name()).unwrap_or("default");
            let built = crate::belief::build(
                &b,
                false,
                &ds,
                &train_ids,
                split,
                &episode.seeds,
                cfg.dqn.seed,
            )
            .map_err(input)?;
            episode
                .with_belief(built.model)
                .map_err(|e| input(e.to_string()))?
        }
        None => episode,
    };
    Ok(Fields {
        ds,
        train_ids,
        val_ids,
        episode,
    })
}

/// What a run of `plan` trains on, for its model card: the dataset, the
/// SHA-256 of its `meta.json`, the split (the config's or the dataset's
/// default), the attribute and the field counts.
fn trained_on(plan: &TrainPlan) -> Result<crate::TrainedOn> {
    let cfg = &plan.config;
    let path = cfg.dataset.join("meta.json");
    let bytes = ipp_atomic::read_bytes(&path, ipp_atomic::MAX_SMALL_FILE)
        .map_err(|e| ExperimentError::input(&path, format!("cannot read: {e}")))?;
    let meta: ipp_fields::dataset::Meta = serde_json::from_slice(&bytes)
        .map_err(|e| ExperimentError::input(&path, format!("not a dataset's meta.json: {e}")))?;
    let split = cfg.split.unwrap_or(meta.split);
    let train = meta.split_ids(Some(split)).0.len();
    Ok(crate::TrainedOn {
        dataset: cfg.dataset.to_string_lossy().into_owned(),
        meta_sha256: ipp_fields::dataset::sha256_hex(&bytes),
        split,
        attribute: ipp_fields::Attribute::Temperature,
        train_fields: train.saturating_sub(cfg.validation_fields),
        validation_fields: cfg.validation_fields,
    })
}

/// `ipp train --check`: reads and checks a config and its dataset; trains
/// and writes nothing.
pub fn check(config: &Path) -> Result<CheckReport> {
    let plan = read_plan(config)?;
    // The prior the run would learn is learned here: its errors come now.
    let fields = load_fields(&plan)?;
    Ok(CheckReport {
        plan,
        train_fields: fields.train_ids.len(),
        validation_fields: fields.val_ids.len(),
    })
}

/// Seconds since the Unix epoch (0 if the clock is before it).
fn unix_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// A session on a run folder: the agent, its folder and the best model.
struct Session {
    plan: TrainPlan,
    folder: RunFolder,
    agent: Dqn,
    /// The best validation so far (whose weights `best_model.bpk` holds).
    best: Option<Best>,
    /// SHA-256 of the run's `config.toml`, kept in every checkpoint.
    config_sha256: String,
    /// What the run trains on, read once, for every card it writes.
    trained_on: crate::TrainedOn,
    /// Held while the session runs: a second `ipp train` there is refused.
    _lock: ipp_atomic::FolderLock,
}

impl Session {
    /// Writes the online network's weights and card as `<stem>.bpk` and
    /// `<stem>.json` in the run folder.
    fn write_model(&self, stem: &str) -> Result<()> {
        let weights = self.folder.file(&format!("{stem}.bpk"));
        self.agent.save_weights(&weights)?;
        ModelCard {
            net: self.agent.net_config().clone(),
            actions: self.plan.config.actions.clone(),
            budget: self.plan.config.budget,
            timesteps: self.agent.timesteps(),
            gradient_steps: self.agent.gradient_steps(),
            reward: (self.plan.config.reward.kind != ipp_env::RewardKind::Hallucination)
                .then(|| self.plan.config.reward.kind.name().to_string()),
            lambda: (self.plan.config.reward.kind != ipp_env::RewardKind::Hallucination)
                .then_some(self.plan.config.reward.lambda),
            extra_scalars: self.plan.config.extra_scalars,
            prior_components: self.plan.config.prior.map(|p| p.components),
            belief: self.plan.config.belief.clone(),
            trained_on: Some(self.trained_on.clone()),
            weights_sha256: None,
            card_sha256: None,
        }
        .write_sealed(&weights)
    }

    /// Cuts both CSVs to the agent's checkpoint (rows of later episodes
    /// and steps go), or makes them with their headers.
    fn cut_logs(&self) -> Result<()> {
        let (episodes, steps) = (self.agent.episodes(), self.agent.timesteps());
        self.folder
            .cut_rows::<TrainRow>("train.csv", |r| r.episode < episodes)?;
        self.folder
            .cut_rows::<ValidationRow>("validation.csv", |r| r.timesteps <= steps)
    }

    fn checkpoint(&self) -> Result<PathBuf> {
        let best_files: Vec<PathBuf> = ["bpk", "json"]
            .iter()
            .map(|e| self.folder.file(&format!("{BEST}.{e}")))
            .filter(|p| p.is_file())
            .collect();
        let state = serde_json::to_value(RunState {
            best: self.best,
            config_sha256: Some(self.config_sha256.clone()),
        })
        .map_err(|e| ExperimentError::io(self.folder.dir(), std::io::Error::other(e)))?;
        let extra = CheckpointExtra {
            state,
            files: best_files,
        };
        Ok(self.agent.save_checkpoint_with(
            self.folder.dir(),
            self.plan.config.save_replay,
            &extra,
        )?)
    }
}

/// What [`open`] gives: the session, the note for the log, the checkpoint
/// resumed from and (a new run) the fields already loaded.
type Opened = (Session, String, Option<PathBuf>, Option<Fields>);

/// Opens the session of `start`: a fresh agent in a new run folder, or
/// the newest checkpoint's.
fn open(start: &Start, until: Option<u64>) -> Result<Opened> {
    match start {
        Start::New { config, run_dir } => open_new(config, run_dir),
        Start::Resume { run_dir } => open_resume(run_dir, until),
    }
}

/// A new run of `config` in `run_dir` (or one started again in place).
fn open_new(config: &Path, run_dir: &Path) -> Result<Opened> {
    let plan = read_plan(config)?;
    // The dataset is checked before the run folder is made.
    let fields = load_fields(&plan)?;
    let folder = RunFolder::new(run_dir);
    check_run_target(&folder)?;
    std::fs::create_dir_all(run_dir).map_err(|e| ExperimentError::io(run_dir, e))?;
    let lock = ipp_atomic::FolderLock::acquire(run_dir, "ipp train").map_err(as_input)?;
    // Checked again under the lock (another process may have written).
    check_run_target(&folder)?;
    if !folder.is_ipp_run() {
        ipp_atomic::write(&folder.file(RUN_MARKER), b"ipp run folder\n")?;
    }
    // A run killed before its first checkpoint has logs but nothing
    // to resume: it starts again in place.
    let restart = !folder.file("latest").exists() && folder.holds_run();
    if folder.holds_run() && !restart {
        return Err(ExperimentError::input(
            run_dir,
            format!(
                "already holds a run; continue it with --resume {} or choose another --out",
                run_dir.display()
            ),
        ));
    }
    ipp_atomic::remove_stale(run_dir)?;
    let text = ipp_atomic::read_bytes(config, ipp_atomic::MAX_SMALL_FILE)
        .map_err(|e| ExperimentError::input(config, format!("cannot read: {e}")))?;
    if restart {
        folder.remove_best()?;
    }
    ipp_atomic::write(&folder.config(), &text)?;
    let agent = Dqn::new(plan.net.clone(), plan.dqn.clone(), plan.device.clone());
    let s = Session {
        trained_on: trained_on(&plan)?,
        plan,
        folder,
        agent,
        best: None,
        config_sha256: ipp_fields::dataset::sha256_hex(&text),
        _lock: lock,
    };
    let note = if restart {
        "started again in place (the earlier run stopped before its first checkpoint)"
    } else {
        "started"
    };
    Ok((s, note.into(), None, Some(fields)))
}

/// Refuses a `--out` that `ipp train` must not write into: anything but a
/// folder, or a folder that holds files but is not a run folder of ipp's
/// (it would overwrite a user's `train.csv` or `model.json`).
fn check_run_target(folder: &RunFolder) -> Result<()> {
    let refuse = |e: ipp_atomic::AtomicError| ExperimentError::Input(format!("--out {e}"));
    ipp_atomic::check_out_name(folder.dir()).map_err(refuse)?;
    if folder.is_ipp_run() {
        return Ok(());
    }
    // Missing, empty, or marked as a run folder: ipp_atomic's rule for
    // every output folder.
    ipp_atomic::check_replaceable(folder.dir(), RUN_MARKER).map_err(refuse)
}

/// The run in `run_dir`, from its newest checkpoint.
/// The run's state kept in the checkpoint `r`, and the SHA-256 of the run's
/// `config.toml`, refused if it was edited since the checkpoint.
fn checkpoint_state(folder: &RunFolder, r: &ipp_dqn::Resumed) -> Result<(RunState, String)> {
    let state: RunState = if r.extra.is_null() {
        RunState::default()
    } else {
        serde_json::from_value(r.extra.clone()).map_err(|e| {
            ExperimentError::input(&r.checkpoint.join("state.json"), format!("extra: {e}"))
        })?
    };
    let now = ipp_atomic::read_bytes(&folder.config(), ipp_atomic::MAX_SMALL_FILE)
        .map_err(|e| ExperimentError::io(&folder.config(), e))?;
    let config_sha256 = ipp_fields::dataset::sha256_hex(&now);
    if let Some(want) = &state.config_sha256
        && config_sha256 != *want
    {
        return Err(ExperimentError::input(
            &folder.config(),
            format!(
                "edited since the checkpoint {} (its SHA-256 was {want}); restore it, or start a new run with --config",
                r.checkpoint.display()
            ),
        ));
    }
    Ok((state, config_sha256))
}

fn open_resume(run_dir: &Path, until: Option<u64>) -> Result<Opened> {
    if !run_dir.is_dir() {
        return Err(ExperimentError::input(run_dir, "no such run folder"));
    }
    let folder = RunFolder::new(run_dir);
    if !folder.is_ipp_run() {
        return Err(ExperimentError::input(
            run_dir,
            format!("is not a run folder of ipp train (no {RUN_MARKER})"),
        ));
    }
    let lock = ipp_atomic::FolderLock::acquire(run_dir, "ipp train").map_err(as_input)?;
    if !folder.file("latest").exists() && folder.config().is_file() {
        return Err(ExperimentError::input(
            run_dir,
            format!(
                "no checkpoint to resume (the run stopped before its first one); start it again in place with --config {} --out {}",
                folder.config().display(),
                run_dir.display()
            ),
        ));
    }
    let plan = read_plan(&folder.config())?;
    ipp_atomic::remove_stale(run_dir)?;
    let (agent, r) = Dqn::resume(run_dir, plan.device.clone()).map_err(as_input)?;
    if agent.net_config() != &plan.net || agent.config() != &*plan.dqn {
        return Err(ExperimentError::input(
            &folder.config(),
            format!(
                "the config no longer matches the checkpoint's settings ({})",
                r.checkpoint.join("state.json").display()
            ),
        ));
    }
    let (state, config_sha256) = checkpoint_state(&folder, &r)?;
    let mut s = Session {
        trained_on: trained_on(&plan)?,
        plan,
        folder,
        agent,
        best: state.best,
        config_sha256,
        _lock: lock,
    };
    let exporting = until.is_some_and(|u| u <= s.agent.timesteps());
    let best_note = restore_best(&mut s, &r.checkpoint)?;
    let note = format!(
        "resumed from {} at {} steps; replay buffer {}{}",
        r.checkpoint.display(),
        s.agent.timesteps(),
        if r.replay_restored {
            format!("restored ({} transitions)", s.agent.replay().len())
        } else {
            "not saved: continuing with an EMPTY buffer (not bit-identical to an uninterrupted run)"
                .into()
        },
        if exporting {
            String::new()
        } else {
            format!("; {best_note}")
        }
    );
    Ok((s, note, Some(r.checkpoint), None))
}

/// On resume: the run folder's best model becomes the checkpoint's copy;
/// with none there, one written after the checkpoint is removed. Returns
/// what to say in the log.
fn restore_best(s: &mut Session, checkpoint: &Path) -> Result<String> {
    if RunFolder::new(checkpoint).copy_best(s.folder.dir())? {
        if s.best.is_none() {
            // A checkpoint from before the best RMSE was kept in its
            // state: the validation row of the best model's steps.
            let card = ModelCard::read(&s.folder.file(&format!("{BEST}.json")))?;
            s.best = s
                .folder
                .read_rows::<ValidationRow>("validation.csv")?
                .iter()
                .find(|r| r.timesteps == card.timesteps)
                .map(|r| Best {
                    timesteps: r.timesteps,
                    final_rmse: r.mean_final_rmse,
                });
        }
        return Ok(format!("{BEST}.bpk restored from the checkpoint"));
    }
    s.best = None;
    let card = s.folder.file(&format!("{BEST}.json"));
    if card.is_file() && ModelCard::read(&card)?.timesteps > s.agent.timesteps() {
        s.folder.remove_best()?;
        return Ok(format!(
            "{BEST}.bpk was written after the checkpoint: removed"
        ));
    }
    Ok(format!("no {BEST}.bpk in the checkpoint"))
}

/// Runs a training session (see the module docs for the run folder):
/// trains to `total_timesteps`, or stops after the episode that reaches
/// `until` (with a checkpoint and the weights so far); a resume with
/// `until` at or below its checkpoint only exports the checkpoint's
/// weights.
pub fn train(start: &Start, until: Option<u64>, obs: &mut dyn TrainObserver) -> Result<Outcome> {
    let (mut s, note, checkpoint, fields) = open(start, until)?;
    if let (Some(u), Some(ckpt)) = (until, &checkpoint)
        && u <= s.agent.timesteps()
    {
        return export(&s, u, ckpt);
    }
    let fields = match fields {
        Some(f) => f,
        None => load_fields(&s.plan)?,
    };
    let mut run = Loop::new(&mut s, &fields)?;
    run.event(&format!(
        "{note}; {} train fields, {} validation fields {:?}; backend {}, {} rayon threads",
        fields.train_ids.len(),
        fields.val_ids.len(),
        fields.val_ids,
        run.s.plan.config.backend,
        rayon_threads()
    ))?;
    let resumed = checkpoint.is_some().then_some(note.as_str());
    obs.begin(
        run.s.agent.timesteps(),
        run.s.plan.dqn.total_timesteps,
        resumed,
    );
    while !run.s.agent.finished() {
        if let Some(outcome) = run.episode(until, obs)? {
            return Ok(outcome);
        }
    }
    run.s.write_model("model")?;
    plot_learning_curve(run.s.folder.dir())?;
    run.event(&format!("finished at {} steps", run.s.agent.timesteps()))?;
    Ok(Outcome::Finished {
        timesteps: run.s.agent.timesteps(),
        episodes: run.s.agent.episodes(),
        gradient_steps: run.s.agent.gradient_steps(),
        seconds: run.t0.elapsed().as_secs_f64(),
        last_validation: run.last_validation,
    })
}

/// `--until` at or below the resumed checkpoint: its weights, with the
/// logs cut to the checkpoint as a resume would; no training.
fn export(s: &Session, until: u64, checkpoint: &Path) -> Result<Outcome> {
    s.cut_logs()?;
    plot_learning_curve(s.folder.dir())?;
    s.write_model("model")?;
    s.folder.append("train.log")?.line(&format!(
        "[unix {}] exported model.bpk at {} steps (--until {until})",
        unix_now(),
        s.agent.timesteps()
    ))?;
    Ok(Outcome::Exported {
        checkpoint: checkpoint.to_path_buf(),
        timesteps: s.agent.timesteps(),
    })
}

/// The training loop's state: the session, the environments and the logs.
struct Loop<'a> {
    s: &'a mut Session,
    env: IppEnv<'a>,
    validation: Validation<'a>,
    train_log: Appender,
    val_log: Appender,
    events: Appender,
    t0: Instant,
    start_steps: u64,
    last_validation: Option<ValidationRow>,
}

impl<'a> Loop<'a> {
    /// The environments on `ds`'s train and validation fields; the logs
    /// cut to the agent's steps; the validation baselines written.
    fn new(s: &'a mut Session, fields: &'a Fields) -> Result<Self> {
        let cfg = &s.plan.config;
        let ds = &fields.ds;
        let env_cfg = IppEnvConfig {
            episode: fields.episode.clone(),
            actions: cfg.actions.clone(),
            reward: s.plan.reward,
            extra_scalars: cfg.extra_scalars,
        };
        let train = fields
            .train_ids
            .iter()
            .map(|&k| ds.field(k).unwrap_or_default())
            .collect();
        let env = IppEnv::new(train, env_cfg.clone())?;
        let validation = Validation::new(ds, &fields.val_ids, cfg.validation_runs, &env_cfg)?;
        s.cut_logs()?;
        s.folder.write_rows(
            "validation_baselines.csv",
            &validation.baselines(ds, &env_cfg)?,
        )?;
        Ok(Loop {
            train_log: s.folder.append("train.csv")?,
            val_log: s.folder.append("validation.csv")?,
            events: s.folder.append("train.log")?,
            t0: Instant::now(),
            start_steps: s.agent.timesteps(),
            last_validation: None,
            env,
            validation,
            s,
        })
    }

    /// A line of `train.log`, with the wall-clock time.
    fn event(&mut self, msg: &str) -> Result<()> {
        self.events.line(&format!(
            "[unix {}, +{:.0} s] {msg}",
            unix_now(),
            self.t0.elapsed().as_secs_f64()
        ))
    }

    /// One training episode, then the validation and checkpoint it is due
    /// for; `Some` when `until` stops the run here.
    fn episode(
        &mut self,
        until: Option<u64>,
        obs: &mut dyn TrainObserver,
    ) -> Result<Option<Outcome>> {
        let before = self.s.agent.timesteps();
        let log = self.s.agent.train_episode(&mut self.env)?;
        let (final_rmse, final_distance) = self
            .env
            .last_step()
            .map_or((f64::NAN, f64::NAN), |i| (i.rmse[i.action], i.distance));
        let row = TrainRow {
            episode: log.episode,
            timesteps: log.timesteps,
            reward: log.reward,
            final_rmse,
            final_distance,
            epsilon: log.epsilon,
            loss: log.loss,
        };
        self.train_log.row(&row)?;
        let now = self.s.agent.timesteps();
        let secs = self.t0.elapsed().as_secs_f64().max(1e-9);
        obs.episode(&Progress {
            row,
            steps_per_s: (now - self.start_steps) as f64 / secs,
        });
        let finished = self.s.agent.finished();
        let crossed = |every: u64| before / every != now / every || finished;
        let (validate_every, checkpoint_every) = (
            self.s.plan.config.validate_every,
            self.s.plan.config.checkpoint_every,
        );
        if crossed(validate_every) {
            self.validate(now)?;
        }
        let signal = obs.stop_requested() && !finished;
        let stop = (until.is_some_and(|u| now >= u) && !finished) || signal;
        if crossed(checkpoint_every) || stop {
            self.checkpoint(now)?;
        }
        if !stop {
            return Ok(None);
        }
        self.s.write_model("model")?;
        let why = if signal { "a stop signal" } else { "--until" };
        self.event(&format!(
            "stopped at {now} steps ({why}); model.bpk holds these weights"
        ))?;
        Ok(Some(Outcome::Stopped {
            timesteps: now,
            episodes: self.s.agent.episodes(),
        }))
    }

    /// A validation: its row, and the best model when it is the best.
    fn validate(&mut self, now: u64) -> Result<()> {
        let v = self.validation.run(&self.s.agent)?;
        self.val_log.row(&v)?;
        self.last_validation = Some(v);
        self.event(&format!(
            "validation at {now} steps: mean reward {:.4e}, final RMSE {:.4}, distance {:.1}",
            v.mean_reward, v.mean_final_rmse, v.mean_final_distance
        ))?;
        if v.mean_final_rmse < self.s.best.map_or(f64::INFINITY, |b| b.final_rmse) {
            self.s.best = Some(Best {
                timesteps: now,
                final_rmse: v.mean_final_rmse,
            });
            self.s.write_model(BEST)?;
            self.event(&format!(
                "best validation so far: {BEST}.bpk holds the weights of {now} steps"
            ))?;
        }
        Ok(())
    }

    /// A checkpoint and the learning curve redrawn.
    fn checkpoint(&mut self, now: u64) -> Result<()> {
        let dir = self.s.checkpoint()?;
        plot_learning_curve(self.s.folder.dir())?;
        let replay = if self.s.plan.config.save_replay {
            ", replay saved"
        } else {
            ", replay not saved"
        };
        self.event(&format!(
            "checkpoint {} ({now} steps, {} gradient steps{replay})",
            dir.display(),
            self.s.agent.gradient_steps(),
        ))
    }
}

fn rayon_threads() -> usize {
    rayon::current_num_threads()
}

/// Draws `run_dir/learning_curve.png` from the run's CSVs (rolling mean
/// over 100 episodes); returns its path.
pub fn plot_learning_curve(run_dir: &Path) -> Result<PathBuf> {
    let folder = RunFolder::new(run_dir);
    let episodes: Vec<(f64, f64, f64)> = folder
        .read_rows::<TrainRow>("train.csv")?
        .iter()
        .filter(|r| r.reward.is_finite() && r.final_rmse.is_finite())
        .map(|r| (r.timesteps as f64, r.reward, r.final_rmse))
        .collect();
    let validation: Vec<(f64, f64)> = folder
        .read_rows::<ValidationRow>("validation.csv")?
        .iter()
        .filter(|r| r.mean_final_rmse.is_finite())
        .map(|r| (r.timesteps as f64, r.mean_final_rmse))
        .collect();
    let name = run_dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let refs: Vec<(String, f64)> = folder
        .read_rows::<super::folder::BaselineRow>("validation_baselines.csv")
        .unwrap_or_default()
        .into_iter()
        .map(|r| {
            (
                format!("{} on the validation fields", r.planner),
                r.mean_final_rmse,
            )
        })
        .collect();
    let out = folder.file("learning_curve.png");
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

impl CheckReport {
    /// The one line `ipp train --check` prints.
    pub fn line(&self) -> String {
        format!(
            "{}: ok (actions {:?}, {} train fields, {} validation fields, {} steps)",
            self.plan.path.display(),
            self.plan.config.actions,
            self.train_fields,
            self.validation_fields,
            self.plan.config.dqn.total_timesteps
        )
    }
}
