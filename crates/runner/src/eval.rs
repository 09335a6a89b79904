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
    /// The paper's RL-vs-CF comparison (optional).
    pub cf_comparison: Option<CfComparison>,
    /// The paper's Fig. 1 (optional): `{ method = "RL-21", field = 30 }`.
    pub figure1: Option<Figure1>,
    /// The methods.
    pub method: Vec<MethodConfig>,
}

/// `[cf_comparison]`: `runs` runs of a policy and its context-free
/// baseline over the fields; per-run mean RMSE, Welch's t-test across runs.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CfComparison {
    /// The RL method (e.g. "RL-21").
    pub policy: String,
    /// Its CF method (e.g. "CF-21").
    pub baseline: String,
    /// Runs (the paper: 10).
    pub runs: usize,
    /// Samples at which to compare (default [13, 14, 15]).
    #[serde(default = "default_cf_samples")]
    pub samples: Vec<usize>,
}

/// `figure1`: which method and field (a dataset instance among those
/// evaluated) Fig. 1 shows, run 0; the variance after `samples`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Figure1 {
    /// Method name.
    pub method: String,
    /// Dataset instance.
    pub field: usize,
    /// Samples after which the variance is drawn (default [6, 9, 12, 15]).
    #[serde(default = "default_fig1_samples")]
    pub samples: Vec<usize>,
}

fn default_fig1_samples() -> Vec<usize> {
    vec![6, 9, 12, 15]
}

fn default_cf_samples() -> Vec<usize> {
    vec![13, 14, 15]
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
    /// CF: the RL method whose pooled action frequencies (on these fields,
    /// in this evaluation) the context-free baseline draws from.
    pub policy: Option<String>,
}

fn ls_labels(radii: &[f64]) -> Vec<String> {
    radii.iter().map(|r| format!("LS-{r}")).collect()
}

/// One [`ipp_env::Selector`] per episode, cloned from a prototype.
struct SelectorFactory(ipp_env::Selector);

impl PlannerFactory for SelectorFactory {
    fn planner(&self) -> Box<dyn ipp_planners::Planner> {
        Box::new(self.0.clone())
    }
}

/// A method from its config, with the LS radii it chooses among (`rl`
/// methods; empty otherwise).
fn method(m: &MethodConfig, path: &Path, budget: usize) -> anyhow::Result<(Method, Vec<f64>)> {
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
            ("policy", m.policy.is_some()),
        ] {
            if set && !allowed.contains(&key) {
                return Err(bad(format!("`{key}` does not apply to kind {:?}", m.kind)));
            }
        }
        Ok(())
    };
    let mut radii = Vec::new();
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
            radii = card.actions.clone();
            MethodKind::Custom(Factory {
                description: format!("policy {} over LS {:?}", weights.display(), card.actions),
                choice_labels: ls_labels(&card.actions),
                factory: Arc::new(SelectorFactory(selector)),
            })
        }
        "cf" => {
            // Built after the policy has run (see `run`).
            only(&["policy"])?;
            return Err(bad("internal: cf methods are built in two phases".into()));
        }
        k => {
            return Err(bad(format!(
                "kind {k:?}, expected rand, gs, ls, gs-tsp or rl"
            )));
        }
    };
    Ok((
        Method {
            name: m.name.clone(),
            kind,
        },
        radii,
    ))
}

/// Runs `ipp eval`.
pub fn run(config: &Path, out: Option<&Path>) -> anyhow::Result<()> {
    let cfg: EvalConfig = read_config(config)?;
    let bad = |msg: String| -> anyhow::Error {
        InputError(format!("{}: {msg}", config.display())).into()
    };
    if cfg.method.is_empty() {
        return Err(bad("no [[method]]".into()));
    }
    for (i, m) in cfg.method.iter().enumerate() {
        if cfg.method[..i].iter().any(|o| o.name == m.name) {
            return Err(bad(format!("method name {:?} used twice", m.name)));
        }
    }
    // Phase 1: every method but the context-free ones, which draw from a
    // policy's action frequencies measured in phase 1.
    let is_cf = |m: &MethodConfig| m.kind == "cf";
    let (phase1, radii): (Vec<Method>, Vec<Vec<f64>>) = cfg
        .method
        .iter()
        .filter(|m| !is_cf(m))
        .map(|m| method(m, config, cfg.budget))
        .collect::<anyhow::Result<Vec<_>>>()?
        .into_iter()
        .unzip();
    for m in cfg.method.iter().filter(|m| is_cf(m)) {
        let p = m
            .policy
            .as_deref()
            .ok_or_else(|| bad(format!("method {:?}: kind \"cf\" needs `policy`", m.name)))?;
        if m.r.is_some() || m.weights.is_some() || m.epsilon.is_some() || m.initial.is_some() {
            return Err(bad(format!(
                "method {:?}: kind \"cf\" takes only `policy`",
                m.name
            )));
        }
        if !cfg.method.iter().any(|o| o.name == p && o.kind == "rl") {
            return Err(bad(format!(
                "method {:?}: policy {p:?} is not an rl method of this config",
                m.name
            )));
        }
    }
    let references = cfg
        .references
        .iter()
        .map(|r| {
            cfg.method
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
    let total = cfg.method.len() * ids.len() * cfg.runs;
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} episodes ({elapsed}, eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix("ipp eval");
    let t0 = std::time::Instant::now();
    let first = ipp_eval::run_suite(&phase1, fields, cfg.runs, cfg.seed, &episode, &|| {
        bar.inc(1)
    })?;
    // Phase 2: the CF baselines, from the pooled frequencies of phase 1.
    let mut phase2 = Vec::new();
    for m in cfg.method.iter().filter(|m| is_cf(m)) {
        // Checked above: `policy` names an rl method of phase 1.
        let p = m.policy.as_deref().unwrap_or_default();
        let pi = phase1.iter().position(|o| o.name == p).unwrap_or(0);
        let actions = &radii[pi];
        let freq = ipp_eval::report::pooled_frequencies(&first, pi, actions.len());
        let selector = ipp_env::Selector::context_free(actions, cfg.budget, &freq)
            .map_err(|e| bad(format!("method {:?}: {e}", m.name)))?;
        phase2.push(Method {
            name: m.name.clone(),
            kind: MethodKind::Custom(Factory {
                description: format!("context-free over LS {actions:?} with P = {freq:?}"),
                choice_labels: ls_labels(actions),
                factory: Arc::new(SelectorFactory(selector)),
            }),
        });
    }
    let second = ipp_eval::run_suite(&phase2, fields, cfg.runs, cfg.seed, &episode, &|| {
        bar.inc(1)
    })?;
    // Back into config order.
    let mut methods = Vec::with_capacity(cfg.method.len());
    let (mut map1, mut map2) = (Vec::new(), Vec::new());
    let (mut it1, mut it2) = (phase1.iter(), phase2.iter());
    for m in &cfg.method {
        let next = if is_cf(m) {
            map2.push(methods.len());
            it2.next()
        } else {
            map1.push(methods.len());
            it1.next()
        };
        methods.extend(next.cloned());
    }
    let mut results = first;
    for r in &mut results {
        r.method = map1[r.method];
    }
    results.extend(second.into_iter().map(|mut r| {
        r.method = map2[r.method];
        r
    }));
    results.sort_by_key(|r| (r.method, r.field, r.run));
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
    for (i, m) in methods.iter().enumerate() {
        if !report.choice_labels(i).is_empty() && !m.name.starts_with("CF") {
            let file = format!(
                "fig5_actions_{}.png",
                m.name.to_lowercase().replace(' ', "_")
            );
            ipp_eval::plots::choices(&report, i, &out.join(file))?;
        }
    }
    if let Some(f1) = &cfg.figure1 {
        let bad1 = |msg: String| -> anyhow::Error {
            InputError(format!("{}: figure1: {msg}", config.display())).into()
        };
        let m = methods
            .iter()
            .find(|m| m.name == f1.method)
            .ok_or_else(|| bad1(format!("no method named {:?}", f1.method)))?;
        let fi = ids.iter().position(|&k| k == f1.field).ok_or_else(|| {
            bad1(format!(
                "field {} is not among the evaluated fields",
                f1.field
            ))
        })?;
        if let Some(s) = f1.samples.iter().find(|&&s| s == 0 || s > cfg.budget) {
            return Err(bad1(format!("sample {s} outside 1..={}", cfg.budget)));
        }
        let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(
            ipp_planners::stream_seed(cfg.seed, &m.name, f1.field, 0),
        );
        let mut planner = m.planner();
        let mut ep = ipp_planners::Episode::new(truths[fi], ds.nx(), ds.ny(), &episode)?;
        planner.reset(&ep, &mut rng)?;
        let mut snaps = Vec::new();
        loop {
            if f1.samples.contains(&ep.samples()) {
                snaps.push((ep.samples(), ep.variance().to_vec()));
            }
            if ep.done() {
                break;
            }
            let (c, o) = planner.next(&ep, &mut rng)?;
            ep.sample(c, o)?;
        }
        let names = match &m.kind {
            MethodKind::Custom(f) => f.choice_labels.clone(),
            _ => Vec::new(),
        };
        let labels: Vec<String> = if names.is_empty() {
            vec![m.name.clone(); cfg.budget]
        } else {
            planner
                .choices()
                .iter()
                .map(|&k| names.get(k).cloned().unwrap_or_default())
                .collect()
        };
        let visits: Vec<_> = ep.records().iter().map(|r| r.cell).collect();
        ipp_eval::plots::figure1(
            &out.join("fig1_episode.png"),
            &format!(
                "{} on field {} (run 0): ground truth, prediction and path; kriging variance",
                m.name, f1.field
            ),
            truths[fi],
            ds.nx(),
            ds.ny(),
            ep.mean(),
            &visits,
            episode.seeds.len(),
            &labels,
            &snaps,
        )?;
    }
    if let Some(cmp) = &cfg.cf_comparison {
        cf_comparison(
            cmp, &methods, fields, &ids, cfg.seed, &episode, &out, config,
        )?;
    }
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

/// `[cf_comparison]`: `runs` runs of the policy and of its CF baseline on
/// every field; per-run mean RMSE at the given samples and Welch's t-test
/// across runs (the paper's t(18) for 10 runs each). Writes
/// `cf_comparison.csv` (per run) and `cf_test.csv` (per sample), and the
/// pair's full tables over those runs in `cf_comparison/` (its
/// `actions.csv` and `first_decision.csv`: the paper's Fig. 5, 10 runs)
/// with the policy's `fig5_actions_<policy>_<runs>runs.png`.
#[allow(clippy::too_many_arguments)]
fn cf_comparison(
    cmp: &CfComparison,
    methods: &[Method],
    fields: Fields<'_>,
    ids: &[usize],
    seed: u64,
    episode: &EpisodeConfig,
    out: &Path,
    config: &Path,
) -> anyhow::Result<()> {
    let bad = |msg: String| -> anyhow::Error {
        InputError(format!("{}: cf_comparison: {msg}", config.display())).into()
    };
    let pick = |name: &str| {
        methods
            .iter()
            .find(|m| m.name == name && matches!(m.kind, MethodKind::Custom(_)))
            .cloned()
            .ok_or_else(|| bad(format!("no rl or cf method named {name:?}")))
    };
    let pair = vec![pick(&cmp.policy)?, pick(&cmp.baseline)?];
    if cmp.runs < 2 {
        return Err(bad(format!("runs = {}, expected at least 2", cmp.runs)));
    }
    if let Some(s) = cmp.samples.iter().find(|&&s| s == 0 || s > episode.budget) {
        return Err(bad(format!("sample {s} outside 1..={}", episode.budget)));
    }
    let results = ipp_eval::run_suite(&pair, fields, cmp.runs, seed, episode, &|| {})?;
    let mut per_run = String::from("method,run");
    for s in &cmp.samples {
        per_run.push_str(&format!(",mean_rmse_at_{s}"));
    }
    per_run.push('\n');
    let mut table = String::from(
        "sample,policy,policy_mean,policy_sd,baseline,baseline_mean,baseline_sd,t,df,p\n",
    );
    let mut means = vec![vec![vec![0.0; cmp.runs]; 2]; cmp.samples.len()];
    for (si, &s) in cmp.samples.iter().enumerate() {
        for (m, row) in means[si].iter_mut().enumerate() {
            for (run, v) in row.iter_mut().enumerate() {
                let rs: Vec<f64> = results
                    .iter()
                    .filter(|r| r.method == m && r.run == run)
                    .filter_map(|r| r.records.get(s - 1).map(|x| x.rmse))
                    .collect();
                *v = ipp_eval::stats::mean(&rs);
            }
        }
    }
    for (m, method) in pair.iter().enumerate() {
        for run in 0..cmp.runs {
            per_run.push_str(&format!("{},{run}", method.name));
            for row in &means {
                per_run.push_str(&format!(",{}", row[m][run]));
            }
            per_run.push('\n');
        }
    }
    for (si, &s) in cmp.samples.iter().enumerate() {
        let (a, b) = (&means[si][0], &means[si][1]);
        let (t, df, p) = ipp_eval::stats::welch(a, b).unwrap_or((0.0, 0.0, 1.0));
        table.push_str(&format!(
            "{s},{},{},{},{},{},{},{t},{df},{p}\n",
            pair[0].name,
            ipp_eval::stats::mean(a),
            ipp_eval::stats::sample_std(a),
            pair[1].name,
            ipp_eval::stats::mean(b),
            ipp_eval::stats::sample_std(b),
        ));
    }
    ipp_eval::report::write(out, "cf_comparison.csv", &per_run)?;
    ipp_eval::report::write(out, "cf_test.csv", &table)?;
    let report = Report {
        methods: &pair,
        field_ids: ids,
        runs: cmp.runs,
        budget: episode.budget,
        seeds: episode.seeds.len(),
        references: vec![1],
        test: TTest::Paired,
        results: &results,
    };
    let dir = out.join("cf_comparison");
    std::fs::create_dir_all(&dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
    report.write_tables(&dir)?;
    let file = format!(
        "fig5_actions_{}_{}runs.png",
        pair[0].name.to_lowercase().replace(' ', "_"),
        cmp.runs
    );
    ipp_eval::plots::choices(&report, 0, &out.join(file))?;
    Ok(())
}
