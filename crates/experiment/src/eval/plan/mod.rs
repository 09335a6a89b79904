//! [`EvalPlan`]: a checked evaluation config with its dataset and methods,
//! one job per file: checking the config (here), building its methods
//! ([`methods`]), running the episodes ([`run`]) and writing the results
//! ([`write`]).

use std::path::{Path, PathBuf};

use ipp_eval::Method;
use ipp_fields::Dataset;
use ipp_planners::{CheckedEpisode, EpisodeConfig};

use super::config::{EvalConfig, FieldSet, MethodConfig};
use super::method::{Role, file_stem};
use crate::error::{ExperimentError, Result, as_input};

mod methods;
mod run;
mod write;

pub use write::Evaluation;

/// The most runs an evaluation (or its CF comparison) takes.
pub const MAX_RUNS: usize = 1000;

/// The most points of one `cf-frontier` method.
pub const MAX_FRONTIER_POINTS: usize = 1000;

/// The most methods of one evaluation, `cf-frontier` points included.
pub const MAX_METHODS: usize = 2000;

/// The longest method name, in bytes (it names figure files).
pub const MAX_METHOD_NAME: usize = 100;

/// A checked evaluation: its config, dataset, fields and the methods that
/// do not depend on another's results (CF baselines are built in
/// [`EvalPlan::run`]).
pub struct EvalPlan {
    path: PathBuf,
    cfg: EvalConfig,
    /// Method names in config order, `cf-frontier` methods expanded.
    names: Vec<String>,
    /// The index in `cfg.method` each method comes from.
    origins: Vec<usize>,
    dataset: Dataset,
    ids: Vec<usize>,
    episode: CheckedEpisode,
    /// `prior.json`: what the prior was learned from (with a prior).
    prior_note: Option<serde_json::Value>,
    /// `belief.json`: the belief and what it was learned from (given a
    /// `belief` key).
    belief_note: Option<serde_json::Value>,
    /// The held-out sensors of the dataset, their readings per evaluated
    /// field (`None`: the dataset has none).
    motes: Option<HeldOutMotes>,
    /// In config order; `None` for CF methods until phase 2.
    methods: Vec<Option<Method>>,
    roles: Vec<Role>,
    references: Vec<usize>,
}

/// The held-out sensors of `dataset` (`holdout`: their ids and
/// positions) with their readings at the fields `ids`.
fn held_out_motes(
    dataset: &Dataset,
    holdout: Option<&ipp_fields::dataset::Holdout>,
    ids: &[usize],
) -> std::result::Result<Option<HeldOutMotes>, String> {
    let Some(h) = holdout else {
        return Ok(None);
    };
    let readings = ids
        .iter()
        .map(|&k| {
            dataset
                .holdout_readings(ipp_fields::Attribute::Temperature, k)
                .map(<[f64]>::to_vec)
                .ok_or_else(|| format!("dataset: no held-out readings for instance {k}"))
        })
        .collect::<std::result::Result<Vec<_>, String>>()?;
    Ok(Some(HeldOutMotes {
        positions: h.positions.clone(),
        readings,
    }))
}

/// The held-out sensors an evaluation scores at.
struct HeldOutMotes {
    positions: Vec<[f64; 2]>,
    /// Per evaluated field, one reading per position (the config's
    /// attribute).
    readings: Vec<Vec<f64>>,
}

impl EvalPlan {
    /// Reads the config at `path` and checks it and its dataset; loads the
    /// trained policies. Every input error names `path` (and the method).
    pub fn load(path: &Path) -> Result<Self> {
        let cfg: EvalConfig = crate::read_toml(path)?;
        Self::new(cfg, path)
    }

    /// Checks `cfg` (read from `path`, named in errors): its runs, its
    /// methods' names, the dataset and the episode on its grid, the prior,
    /// then builds the methods and checks the figures against them.
    pub fn new(cfg: EvalConfig, path: &Path) -> Result<Self> {
        let bad = |msg: String| ExperimentError::input(path, msg);
        check_runs(&cfg).map_err(bad)?;
        let entries = methods::expand(&cfg.method).map_err(bad)?;
        methods::check_names(&entries).map_err(bad)?;
        let references = cfg
            .references
            .iter()
            .map(|r| {
                entries
                    .iter()
                    .position(|e| e.name == *r)
                    .ok_or_else(|| bad(format!("references: no method named {r:?}")))
            })
            .collect::<Result<Vec<_>>>()?;
        let (dataset, train, test, holdout) =
            crate::load_dataset_with_holdout(&cfg.dataset, cfg.attribute, cfg.split, path)?;
        let episode = EpisodeConfig {
            budget: cfg.budget,
            seeds: cfg.seeds.clone(),
            sensor_noise: cfg.sensor_noise,
            ..EpisodeConfig::default()
        }
        .check(dataset.nx(), dataset.ny())
        .map_err(|e| bad(e.to_string()))?;
        let (episode, prior_note, belief_note) =
            with_belief(&cfg, episode, &dataset, &train).map_err(bad)?;
        let mut methods = Vec::with_capacity(entries.len());
        let mut roles = Vec::with_capacity(entries.len());
        for e in &entries {
            let (method, role) = methods::build(e, &cfg, &entries)
                .map_err(|msg| bad(format!("method {:?}: {msg}", e.name)))?;
            methods.push(method);
            roles.push(role);
        }
        let names: Vec<String> = entries.iter().map(|e| e.name.clone()).collect();
        let origins: Vec<usize> = entries.iter().map(|e| e.origin).collect();
        let mut ids: Vec<usize> = match cfg.fields {
            FieldSet::Test => test,
            FieldSet::Train => train,
            FieldSet::All => (0..dataset.len()).collect(),
        };
        if let Some(l) = cfg.limit {
            ids.truncate(l);
        }
        if ids.is_empty() {
            return Err(bad("no fields to evaluate".into()));
        }
        let motes = held_out_motes(&dataset, holdout.as_ref(), &ids).map_err(bad)?;
        let plan = EvalPlan {
            path: path.to_path_buf(),
            cfg,
            names,
            origins,
            dataset,
            ids,
            episode,
            prior_note,
            belief_note,
            motes,
            methods,
            roles,
            references,
        };
        plan.check_figures()?;
        Ok(plan)
    }

    /// The figure and comparison settings, checked against the methods and
    /// the fields before anything runs.
    fn check_figures(&self) -> Result<()> {
        let budget = self.cfg.budget;
        if let Some(f) = self.cfg.figure_field
            && !self.ids.contains(&f)
        {
            return Err(ExperimentError::input(
                &self.path,
                format!("figure_field = {f} is not among the evaluated fields"),
            ));
        }
        if let Some(f1) = &self.cfg.figure1 {
            let bad = |msg: String| ExperimentError::input(&self.path, format!("figure1: {msg}"));
            if self.index(&f1.method).is_none() {
                return Err(bad(format!("no method named {:?}", f1.method)));
            }
            if !self.ids.contains(&f1.field) {
                return Err(bad(format!(
                    "field {} is not among the evaluated fields",
                    f1.field
                )));
            }
            if let Some(s) = f1.samples.iter().find(|&&s| s == 0 || s > budget) {
                return Err(bad(format!("sample {s} outside 1..={budget}")));
            }
        }
        if let Some(h) = &self.cfg.headroom {
            let bad = |msg: String| ExperimentError::input(&self.path, format!("headroom: {msg}"));
            if self.index(&h.reference).is_none() {
                return Err(bad(format!("no method named {:?}", h.reference)));
            }
            if self.frontier_of(&h.frontier).len() < 2 {
                return Err(bad(format!(
                    "frontier = {:?}: expected a cf-frontier method with at least two points",
                    h.frontier
                )));
            }
            for (k, g) in h.groups.iter().enumerate() {
                let bad = |msg: String| bad(format!("group {} ({:?}): {msg}", k + 1, g.name));
                if g.members.is_empty() {
                    return Err(bad("members = []: expected at least one method".into()));
                }
                if let Some(m) = g.members.iter().find(|m| self.index(m).is_none()) {
                    return Err(bad(format!("members: no method named {m:?}")));
                }
                if self.index(&g.name).is_some() || h.groups[..k].iter().any(|o| o.name == g.name) {
                    return Err(bad("name: already a method's or another group's".into()));
                }
            }
        }
        if let Some(cmp) = &self.cfg.cf_comparison {
            let bad =
                |msg: String| ExperimentError::input(&self.path, format!("cf_comparison: {msg}"));
            for name in [&cmp.policy, &cmp.baseline] {
                let learned = self
                    .index(name)
                    .is_some_and(|i| self.roles[i] != Role::Baseline);
                if !learned {
                    return Err(bad(format!("no rl or cf method named {name:?}")));
                }
            }
            if cmp.runs < 2 {
                return Err(bad(format!("runs = {}, expected at least 2", cmp.runs)));
            }
            if let Some(s) = cmp.samples.iter().find(|&&s| s == 0 || s > budget) {
                return Err(bad(format!("sample {s} outside 1..={budget}")));
            }
        }
        Ok(())
    }

    /// The method indices of the `cf-frontier` method `name`.
    fn frontier_of(&self, name: &str) -> Vec<usize> {
        let Some(origin) = self
            .cfg
            .method
            .iter()
            .position(|m| matches!(m, MethodConfig::CfFrontier(f) if f.name == name))
        else {
            return Vec::new();
        };
        (0..self.names.len())
            .filter(|&i| self.origins[i] == origin)
            .collect()
    }

    fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|m| m == name)
    }

    /// The config.
    pub fn config(&self) -> &EvalConfig {
        &self.cfg
    }

    /// The dataset's grid, (nx, ny).
    pub(crate) fn grid_shape(&self) -> (usize, usize) {
        (self.dataset.nx(), self.dataset.ny())
    }

    /// The dataset instances evaluated.
    pub fn field_ids(&self) -> &[usize] {
        &self.ids
    }

    /// The config file's path, as given to [`EvalPlan::load`].
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Each method's role, in config order.
    pub fn roles(&self) -> &[Role] {
        &self.roles
    }

    /// Episodes [`EvalPlan::run`] runs (for a progress bar).
    pub fn episodes(&self) -> usize {
        self.names.len() * self.ids.len() * self.cfg.runs
    }

    /// Checks that `out` may be replaced by an evaluation's results (it is
    /// missing, empty, or an earlier evaluation's folder: it holds
    /// `summary.csv`), makes it and locks it for this evaluation (a second
    /// `ipp eval` into it is refused while this one runs; hold the lock
    /// until [`Evaluation::write`] returns).
    pub fn lock_output(out: &Path) -> Result<ipp_atomic::FolderLock> {
        check_results_folder(out)?;
        std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
        ipp_atomic::FolderLock::acquire(out, "ipp eval").map_err(as_input)
    }

    /// The default output folder of a config: `results/<config stem>/`.
    pub fn default_out(config: &Path) -> PathBuf {
        let stem = config
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "eval".into());
        PathBuf::from("results").join(stem)
    }
}

/// `runs` and the CF comparison's runs in 1..=[`MAX_RUNS`].
fn check_runs(cfg: &EvalConfig) -> std::result::Result<(), String> {
    if !(1..=MAX_RUNS).contains(&cfg.runs) {
        return Err(format!("runs = {}, expected 1 to {MAX_RUNS}", cfg.runs));
    }
    if let Some(c) = &cfg.cf_comparison
        && c.runs > MAX_RUNS
    {
        return Err(format!(
            "cf_comparison: runs = {}, expected at most {MAX_RUNS}",
            c.runs
        ));
    }
    Ok(())
}

/// The config's belief (its `belief`, or `prior` as a drift) learned from
/// the split's training fields `train` only, in `episode`, and the notes
/// to write beside the results (`prior.json`, `belief.json`).
#[allow(clippy::type_complexity)]
fn with_belief(
    cfg: &EvalConfig,
    episode: CheckedEpisode,
    dataset: &Dataset,
    train: &[usize],
) -> std::result::Result<
    (
        CheckedEpisode,
        Option<serde_json::Value>,
        Option<serde_json::Value>,
    ),
    String,
> {
    let Some(b) = crate::belief::resolve(cfg.belief.as_ref(), cfg.prior)? else {
        return Ok((episode, None, None));
    };
    if cfg.fields != FieldSet::Test {
        return Err(format!(
            "{}: it is learned from the training fields, so it evaluates on the test fields only (fields = \"test\")",
            if cfg.prior.is_some() {
                "prior"
            } else {
                "belief"
            }
        ));
    }
    let split = cfg.split.map(|k| k.name()).unwrap_or("default");
    let built = crate::belief::build(
        &b,
        cfg.belief.is_some(),
        dataset,
        train,
        split,
        &cfg.seeds,
        cfg.seed,
    )?;
    let episode = episode
        .with_belief(built.model)
        .map_err(|e| e.to_string())?;
    Ok((episode, built.prior_note, built.belief_note))
}

/// Refuses an `--out` that an evaluation must not replace: anything but a
/// folder, or a folder holding files and no `summary.csv` (an evaluation
/// replaces its output folder whole, so `--out ~` would lose it).
fn check_results_folder(out: &Path) -> Result<()> {
    ipp_atomic::check_replaceable(out, "summary.csv")
        .map_err(|e| ExperimentError::Input(format!("--out {e}")))
}
