//! `ipp eval --config C [--out DIR]`: methods x fields x runs, tables, figures.

use std::path::{Path, PathBuf};

use ipp_eval::report::Report;
use ipp_eval::stats::TTest;
use std::sync::Arc;

use ipp_eval::{Factory, Fields, Method, MethodKind, PlannerFactory};
use ipp_fields::Dataset;
use ipp_planners::{EpisodeConfig, QueuePolicy};
use serde::Deserialize;

use crate::InputError;
use crate::dataset::read_config;

/// `configs/baselines.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Dataset folder.
    pub dataset: PathBuf,
    /// `"test"` (default), `"train"` or `"all"` instances of the dataset's
    /// default split.
    #[serde(default = "default_split")]
    pub fields: String,
    /// Use only the first `limit` of those fields (all when absent).
    pub limit: Option<usize>,
    /// Runs (seeds) per field.
    pub runs: usize,
    /// Base seed of every random stream.
    pub seed: u64,
    /// Reference methods for the p-values (default ["GS"]).
    #[serde(default = "default_refs")]
    pub references: Vec<String>,
    /// `"paired"` (default) or `"welch"`.
    #[serde(default = "default_test")]
    pub test: String,
    /// Samples per episode, seeds included (default 15).
    #[serde(default = "default_budget")]
    pub budget: usize,
    /// Seed cells (default `[[1, 1], [2, 2], [3, 3]]`).
    #[serde(default = "default_seeds")]
    pub seeds: Vec<[usize; 2]>,
    /// The field drawn in fig2_paths.png (a dataset instance; default the
    /// first evaluated field).
    pub figure_field: Option<usize>,
    /// The methods.
    pub method: Vec<MethodConfig>,
}

fn default_split() -> String {
    "test".into()
}
fn default_refs() -> Vec<String> {
    vec!["GS".into()]
}
fn default_test() -> String {
    "paired".into()
}
fn default_budget() -> usize {
    15
}
fn default_seeds() -> Vec<[usize; 2]> {
    vec![[1, 1], [2, 2], [3, 3]]
}

/// One `[[method]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodConfig {
    /// Name in tables.
    pub name: String,
    /// `rand`, `gs`, `ls`, `gs-tsp`.
    pub kind: String,
    /// LS: R (radius 10 R cells).
    pub r: Option<f64>,
    /// GS-TSP: initial random cells (default 4).
    pub initial: Option<usize>,
    /// GS-TSP: `grow` (default) or `trim`.
    pub queue: Option<String>,
    /// GS-TSP: `two-opt` (default), `exact`, `nearest`, `or-opt`, `annealing`.
    pub solver: Option<String>,
    /// RL: the weights file written by `ipp train` (`model.bpk`, or a copy
    /// under `models/`); its model card is the same path with extension
    /// `.json`.
    pub weights: Option<PathBuf>,
    /// RL: probability of a uniformly random action (default 0: greedy).
    pub epsilon: Option<f64>,
}

/// One [`ipp_env::Selector`] per episode, cloned from a prototype.
struct SelectorFactory(ipp_env::Selector);

impl PlannerFactory for SelectorFactory {
    fn planner(&self) -> Box<dyn ipp_planners::Planner> {
        Box::new(self.0.clone())
    }
}

fn method(m: &MethodConfig, path: &Path, budget: usize) -> anyhow::Result<Method> {
    let bad = |msg: String| -> anyhow::Error {
        InputError(format!("{}: method {:?}: {msg}", path.display(), m.name)).into()
    };
    if m.name.is_empty() || m.name.contains([',', '"', '\n', '|']) {
        return Err(bad(
            "name must be non-empty without commas, quotes or bars".into()
        ));
    }
    let only = |allowed: &[&str]| -> anyhow::Result<()> {
        for (key, set) in [
            ("r", m.r.is_some()),
            ("initial", m.initial.is_some()),
            ("queue", m.queue.is_some()),
            ("solver", m.solver.is_some()),
            ("weights", m.weights.is_some()),
            ("epsilon", m.epsilon.is_some()),
        ] {
            if set && !allowed.contains(&key) {
                return Err(bad(format!("`{key}` does not apply to kind {:?}", m.kind)));
            }
        }
        Ok(())
    };
    let kind = match m.kind.as_str() {
        "rand" => {
            only(&[])?;
            MethodKind::Rand
        }
        "gs" => {
            only(&[])?;
            MethodKind::Gs
        }
        "ls" => {
            only(&["r"])?;
            let r = m.r.ok_or_else(|| bad("kind \"ls\" needs `r`".into()))?;
            if !(r.is_finite() && r > 0.0) {
                return Err(bad(format!("r = {r}, expected a positive number")));
            }
            MethodKind::Ls { r }
        }
        "gs-tsp" => {
            only(&["initial", "queue", "solver"])?;
            let policy = match m.queue.as_deref().unwrap_or("grow") {
                "grow" => QueuePolicy::Grow,
                "trim" => QueuePolicy::Trim,
                q => return Err(bad(format!("queue {q:?}, expected \"grow\" or \"trim\""))),
            };
            let solver = match m.solver.as_deref().unwrap_or("two-opt") {
                "two-opt" => ipp_tsp::Solver::TwoOpt,
                "exact" => ipp_tsp::Solver::Exact,
                "nearest" => ipp_tsp::Solver::NearestNeighbor,
                "or-opt" => ipp_tsp::Solver::OrOpt,
                "annealing" => ipp_tsp::Solver::Annealing(ipp_tsp::Annealing::default()),
                s => {
                    return Err(bad(format!(
                        "solver {s:?}, expected two-opt, exact, nearest, or-opt or annealing"
                    )));
                }
            };
            MethodKind::GsTsp {
                initial: m.initial.unwrap_or(4),
                policy,
                solver,
            }
        }
        "rl" => {
            only(&["weights", "epsilon"])?;
            let weights = m
                .weights
                .as_ref()
                .ok_or_else(|| bad("kind \"rl\" needs `weights`".into()))?;
            let epsilon = m.epsilon.unwrap_or(0.0);
            if !(0.0..=1.0).contains(&epsilon) {
                return Err(bad(format!(
                    "epsilon = {epsilon}, expected a number in [0, 1]"
                )));
            }
            let card = crate::train::ModelCard::read(&weights.with_extension("json"))?;
            if card.budget != budget {
                return Err(bad(format!(
                    "the policy was trained with budget {}, the evaluation uses {budget}",
                    card.budget
                )));
            }
            let policy = ipp_dqn::GreedyPolicy::load(
                card.net.clone(),
                weights,
                burn::prelude::Device::flex(),
            )
            .map_err(|e| bad(e.to_string()))?;
            let selector = ipp_env::Selector::new(&card.actions, budget, Arc::new(policy), epsilon)
                .map_err(|e| bad(e.to_string()))?;
            MethodKind::Custom(Factory {
                description: format!("policy {} over LS {:?}", weights.display(), card.actions),
                factory: Arc::new(SelectorFactory(selector)),
            })
        }
        k => {
            return Err(bad(format!(
                "kind {k:?}, expected rand, gs, ls, gs-tsp or rl"
            )));
        }
    };
    Ok(Method {
        name: m.name.clone(),
        kind,
    })
}

/// Runs `ipp eval`.
pub fn run(config: &Path, out: Option<&Path>) -> anyhow::Result<()> {
    let cfg: EvalConfig = read_config(config)?;
    let bad = |msg: String| -> anyhow::Error {
        InputError(format!("{}: {msg}", config.display())).into()
    };
    let methods = cfg
        .method
        .iter()
        .map(|m| method(m, config, cfg.budget))
        .collect::<anyhow::Result<Vec<_>>>()?;
    if methods.is_empty() {
        return Err(bad("no [[method]]".into()));
    }
    for (i, m) in methods.iter().enumerate() {
        if methods[..i].iter().any(|o| o.name == m.name) {
            return Err(bad(format!("method name {:?} used twice", m.name)));
        }
    }
    let references = cfg
        .references
        .iter()
        .map(|r| {
            methods
                .iter()
                .position(|m| &m.name == r)
                .ok_or_else(|| bad(format!("references: no method named {r:?}")))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let test = match cfg.test.as_str() {
        "paired" => TTest::Paired,
        "welch" => TTest::Welch,
        t => {
            return Err(bad(format!(
                "test = {t:?}, expected \"paired\" or \"welch\""
            )));
        }
    };
    if cfg.runs == 0 {
        return Err(bad("runs = 0, expected at least 1".into()));
    }
    let (ds, meta) = Dataset::load(&cfg.dataset).map_err(|e| InputError(e.to_string()))?;
    let mut ids: Vec<usize> = match cfg.fields.as_str() {
        "test" => meta.test.clone(),
        "train" => meta.train.clone(),
        "all" => (0..ds.len()).collect(),
        f => {
            return Err(bad(format!(
                "fields = {f:?}, expected \"test\", \"train\" or \"all\""
            )));
        }
    };
    if let Some(l) = cfg.limit {
        ids.truncate(l);
    }
    if ids.is_empty() {
        return Err(bad("no fields to evaluate".into()));
    }
    let truths: Vec<&[f64]> = ids
        .iter()
        .map(|&k| ds.field(k).unwrap_or_default())
        .collect();
    let episode = EpisodeConfig {
        budget: cfg.budget,
        seeds: cfg.seeds.iter().map(|s| (s[0], s[1])).collect(),
    };
    let out = match out {
        Some(o) => o.to_path_buf(),
        None => {
            let stem = config
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "eval".into());
            PathBuf::from("results").join(stem)
        }
    };
    let fields = Fields {
        ids: &ids,
        truths: &truths,
        nx: ds.nx(),
        ny: ds.ny(),
    };
    let total = methods.len() * ids.len() * cfg.runs;
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} episodes ({elapsed}, eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix("ipp eval");
    let t0 = std::time::Instant::now();
    let results = ipp_eval::run_suite(&methods, fields, cfg.runs, cfg.seed, &episode, &|| {
        bar.inc(1)
    })?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    std::fs::create_dir_all(&out).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    let report = Report {
        methods: &methods,
        field_ids: &ids,
        runs: cfg.runs,
        budget: cfg.budget,
        seeds: episode.seeds.len(),
        references,
        test,
        results: &results,
    };
    report.write_tables(&out)?;
    ipp_eval::plots::curves(&report, &out.join("fig3_curves.png"))?;
    ipp_eval::plots::finals(&report, &out.join("fig3_final.png"))?;
    ipp_eval::plots::tradeoff(&report, &out.join("fig4a_tradeoff.png"))?;
    // Fig. 2: one field, run 0 of every method, final prediction and path.
    let fig_field = cfg.figure_field.unwrap_or(ids[0]);
    let fi = ids.iter().position(|&k| k == fig_field).ok_or_else(|| {
        bad(format!(
            "figure_field = {fig_field} is not among the evaluated fields"
        ))
    })?;
    let mut panels = Vec::new();
    for m in &methods {
        let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(
            ipp_planners::stream_seed(cfg.seed, &m.name, fig_field, 0),
        );
        let mut planner = m.planner();
        let mut ep = ipp_planners::Episode::new(truths[fi], ds.nx(), ds.ny(), &episode)?;
        planner.reset(&ep, &mut rng)?;
        while !ep.done() {
            let (c, o) = planner.next(&ep, &mut rng)?;
            ep.sample(c, o)?;
        }
        let visits = ep.records().iter().map(|r| r.cell).collect();
        panels.push((m.name.clone(), ep.mean().to_vec(), visits));
    }
    ipp_eval::plots::paths(
        &out.join("fig2_paths.png"),
        truths[fi],
        ds.nx(),
        ds.ny(),
        &format!("field {fig_field}: ground truth and final predictions with paths (red: seeds)"),
        &panels,
    )?;
    say!(
        "{}",
        std::fs::read_to_string(out.join("summary.md")).unwrap_or_default()
    );
    say!(
        "{total} episodes in {wall:.2} s on {} threads; results in {}",
        rayon::current_num_threads(),
        out.display()
    );
    Ok(())
}
