//! [`EvalPlan`]: a checked evaluation config with its dataset and methods.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ipp_eval::report::Report;
use ipp_eval::{EpisodeResult, Factory, Fields, Method, MethodKind};
use ipp_fields::Dataset;
use ipp_planners::{Episode, EpisodeConfig};
use rand::{SeedableRng, rngs::StdRng};

use super::cf::CfReport;
use super::config::{EvalConfig, FieldSet, MethodConfig};
use super::method::{Role, file_stem};
use crate::error::{ExperimentError, Result, as_input};
use crate::policy::{Prototype, TrainedPolicy, ls_labels};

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
    episode: EpisodeConfig,
    /// `prior.json`: what the prior was learned from (with a prior).
    prior_note: Option<serde_json::Value>,
    /// In config order; `None` for CF methods until phase 2.
    methods: Vec<Option<Method>>,
    roles: Vec<Role>,
    references: Vec<usize>,
}

/// A finished evaluation: the methods (in config order) and every episode.
pub struct Evaluation<'p> {
    plan: &'p EvalPlan,
    /// The methods, in config order (CF baselines built).
    pub methods: Vec<Method>,
    /// Every (method, field, run) episode, in that order.
    pub results: Vec<EpisodeResult>,
}

impl EvalPlan {
    /// Reads the config at `path` and checks it and its dataset; loads the
    /// trained policies. Every input error names `path` (and the method).
    pub fn load(path: &Path) -> Result<Self> {
        let cfg: EvalConfig = crate::read_toml(path)?;
        Self::new(cfg, path)
    }

    /// Checks `cfg` (read from `path`, named in errors).
    pub fn new(cfg: EvalConfig, path: &Path) -> Result<Self> {
        let bad = |msg: String| ExperimentError::input(path, msg);
        if cfg.method.is_empty() {
            return Err(bad("no [[method]]".into()));
        }
        for m in &cfg.method {
            if let MethodConfig::CfFrontier(f) = m
                && !(1..=MAX_FRONTIER_POINTS).contains(&f.p.len())
            {
                return Err(bad(format!(
                    "method {:?}: p has {} points, expected 1 to {MAX_FRONTIER_POINTS}",
                    f.name,
                    f.p.len()
                )));
            }
        }
        let entries = expand(&cfg.method);
        if entries.len() > MAX_METHODS {
            return Err(bad(format!(
                "{} methods (cf-frontier points included), at most {MAX_METHODS}",
                entries.len()
            )));
        }
        let names: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
        for (i, n) in names.iter().enumerate() {
            if n.is_empty()
                || n.starts_with('.')
                || n.contains([',', '"', '|', '/', '\\'])
                || n.chars().any(char::is_control)
            {
                return Err(bad(format!(
                    "method {n:?}: name must be non-empty, without commas, quotes, bars, slashes, control characters or a leading dot"
                )));
            }
            if n.len() > MAX_METHOD_NAME {
                return Err(bad(format!(
                    "method {n:?}: name of {} bytes, at most {MAX_METHOD_NAME} (it names figure files)",
                    n.len()
                )));
            }
            if names[..i].contains(n) {
                return Err(bad(format!("method name {n:?} used twice")));
            }
            if let Some(o) = names[..i].iter().find(|o| file_stem(o) == file_stem(n)) {
                return Err(bad(format!(
                    "methods {o:?} and {n:?} would share the figure file name {:?}; rename one",
                    file_stem(n)
                )));
            }
        }
        let references = cfg
            .references
            .iter()
            .map(|r| {
                names
                    .iter()
                    .position(|n| n == r)
                    .ok_or_else(|| bad(format!("references: no method named {r:?}")))
            })
            .collect::<Result<Vec<_>>>()?;
        if !(1..=MAX_RUNS).contains(&cfg.runs) {
            return Err(bad(format!(
                "runs = {}, expected 1 to {MAX_RUNS}",
                cfg.runs
            )));
        }
        if let Some(c) = &cfg.cf_comparison
            && c.runs > MAX_RUNS
        {
            return Err(bad(format!(
                "cf_comparison: runs = {}, expected at most {MAX_RUNS}",
                c.runs
            )));
        }
        let max_noise = ipp_planners::MAX_SENSOR_NOISE;
        if !(cfg.sensor_noise.is_finite() && (0.0..=max_noise).contains(&cfg.sensor_noise)) {
            return Err(bad(format!(
                "sensor_noise = {}, expected a standard deviation in 0..={max_noise}",
                cfg.sensor_noise
            )));
        }
        let mut episode = EpisodeConfig {
            budget: cfg.budget,
            seeds: cfg.seeds.clone(),
            sensor_noise: cfg.sensor_noise,
            noise_seed: 0,
            prior: None,
        };
        // Budget and seeds before the methods that depend on them (the
        // grid is checked again once the dataset is read).
        crate::check_episode(&episode, 1 << 16, 1 << 16).map_err(bad)?;
        let mut methods = Vec::with_capacity(entries.len());
        let mut roles = Vec::with_capacity(entries.len());
        for e in &entries {
            let (method, role) = build_method(e, &cfg, &entries)
                .map_err(|msg| bad(format!("method {:?}: {msg}", e.name)))?;
            methods.push(method);
            roles.push(role);
        }
        let names: Vec<String> = entries.iter().map(|e| e.name.clone()).collect();
        let origins: Vec<usize> = entries.iter().map(|e| e.origin).collect();
        let (dataset, train, test) =
            crate::load_dataset(&cfg.dataset, cfg.attribute, cfg.split, path)?;
        let mut prior_note = None;
        if let Some(p) = cfg.prior {
            if cfg.fields != FieldSet::Test {
                return Err(bad(
                    "prior: it is learned from the training fields, so it evaluates on the test fields only (fields = \"test\")".into(),
                ));
            }
            // The training fields of the split only: the test fields'
            // maps never enter the drift.
            let fields: Vec<&[f64]> = train.iter().filter_map(|&k| dataset.field(k)).collect();
            let prior = p.learn(&fields).map_err(bad)?;
            let bytes: Vec<u8> = prior
                .maps(prior.len())
                .flat_map(|m| m.iter().flat_map(|v| v.to_le_bytes()))
                .collect();
            prior_note = Some(serde_json::json!({
                "what": "external drift of every episode's kriging: the mean map and the first principal components of the split's training fields",
                "components": p.components,
                "split": cfg.split.map(|k| format!("{k:?}").to_lowercase()).unwrap_or_else(|| "default".into()),
                "training_fields": fields.len(),
                "training_ids": train,
                "explained_variance": prior.explained,
                "maps_sha256": ipp_fields::dataset::sha256_hex(&bytes),
            }));
            episode.prior = Some(std::sync::Arc::new(prior));
        }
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
        crate::check_episode(&episode, dataset.nx(), dataset.ny()).map_err(bad)?;
        let plan = EvalPlan {
            path: path.to_path_buf(),
            cfg,
            names,
            origins,
            dataset,
            ids,
            episode,
            prior_note,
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

    fn truths(&self) -> Vec<&[f64]> {
        self.ids
            .iter()
            .map(|&k| self.dataset.field(k).unwrap_or_default())
            .collect()
    }

    /// Runs every episode (rayon; `progress` once per episode). Phase 1
    /// runs every method but the CF baselines; phase 2 builds each CF
    /// baseline from its policy's pooled action frequencies in phase 1 and
    /// runs it.
    pub fn run(&self, progress: &(dyn Fn() + Sync)) -> Result<Evaluation<'_>> {
        let first = self.run_phase1(progress, &|_| true)?;
        self.complete(first, progress)
    }

    /// The methods of phase 1 (every method but the CF baselines), in
    /// config order.
    pub(crate) fn phase1(&self) -> Vec<Method> {
        self.methods.iter().flatten().cloned().collect()
    }

    /// The episodes of phase 1 (job `j`: the `j`-th (method, field, run)
    /// of [`EvalPlan::phase1`]'s methods) that `keep` accepts.
    pub(crate) fn run_phase1(
        &self,
        progress: &(dyn Fn() + Sync),
        keep: &(dyn Fn(usize) -> bool + Sync),
    ) -> Result<Vec<EpisodeResult>> {
        let truths = self.truths();
        let fields = self.fields(&truths);
        let (cfg, ep) = (&self.cfg, &self.episode);
        Ok(ipp_eval::run_jobs(
            &self.phase1(),
            fields,
            cfg.runs,
            cfg.seed,
            ep,
            progress,
            keep,
        )?)
    }

    /// Phase 2 on phase 1's complete results `first` (in job order): the
    /// CF baselines built and run, every result in config order.
    pub(crate) fn complete(
        &self,
        first: Vec<EpisodeResult>,
        progress: &(dyn Fn() + Sync),
    ) -> Result<Evaluation<'_>> {
        let truths = self.truths();
        let fields = self.fields(&truths);
        let (cfg, ep) = (&self.cfg, &self.episode);
        let phase1 = self.phase1();
        // Index in phase 1 of each method in config order.
        let mut in_phase1 = Vec::new();
        let mut n1 = 0;
        for m in &self.methods {
            in_phase1.push(m.as_ref().map(|_| n1));
            n1 += usize::from(m.is_some());
        }
        let mut phase2 = Vec::new();
        for (i, role) in self.roles.iter().enumerate() {
            let Role::ContextFree { policy } = role else {
                continue;
            };
            let Role::Policy { actions } = &self.roles[*policy] else {
                continue;
            };
            let pi = in_phase1[*policy].unwrap_or(0);
            let freq = ipp_eval::report::pooled_frequencies(&first, pi, actions.len());
            let selector =
                ipp_env::Selector::context_free(actions, cfg.budget, &freq).map_err(|e| {
                    ExperimentError::input(&self.path, format!("method {:?}: {e}", self.names[i]))
                })?;
            phase2.push(Method {
                name: self.names[i].clone(),
                kind: custom(
                    format!("context-free over LS {actions:?} with P = {freq:?}"),
                    actions,
                    false,
                    selector,
                ),
            });
        }
        let second = ipp_eval::run_suite(&phase2, fields, cfg.runs, cfg.seed, ep, progress)?;
        // Back into config order.
        let (mut it1, mut it2) = (phase1.into_iter(), phase2.into_iter());
        let (mut map1, mut map2) = (Vec::new(), Vec::new());
        let mut methods = Vec::with_capacity(self.methods.len());
        for m in &self.methods {
            let next = if m.is_some() {
                map1.push(methods.len());
                it1.next()
            } else {
                map2.push(methods.len());
                it2.next()
            };
            methods.extend(next);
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
        Ok(Evaluation {
            plan: self,
            methods,
            results,
        })
    }

    fn fields<'a>(&'a self, truths: &'a [&'a [f64]]) -> Fields<'a> {
        Fields {
            ids: &self.ids,
            truths,
            nx: self.dataset.nx(),
            ny: self.dataset.ny(),
        }
    }

    /// Run 0 of `method` on dataset instance `field`, with `observe` seeing
    /// the episode after the seeds and after every sample; the planner's
    /// choices at the end.
    fn figure_episode(
        &self,
        method: &Method,
        field: usize,
        observe: &mut dyn FnMut(&Episode<'_>),
    ) -> Result<(Vec<ipp_planners::StepRecord>, Vec<usize>)> {
        let truth = self.dataset.field(field).unwrap_or_default();
        let mut rng = StdRng::seed_from_u64(ipp_planners::stream_seed(
            self.cfg.seed,
            &method.name,
            field,
            0,
        ));
        let mut planner = method.planner();
        let episode = self
            .episode
            .for_episode(ipp_eval::noise_seed(self.cfg.seed, field, 0));
        let records = ipp_planners::run_episode_observed(
            truth,
            self.dataset.nx(),
            self.dataset.ny(),
            &episode,
            planner.as_mut(),
            &mut rng,
            observe,
        )?;
        Ok((records, planner.choices().to_vec()))
    }
}

impl Evaluation<'_> {
    /// The report over every method and episode.
    pub fn report(&self) -> Report<'_> {
        let plan = self.plan;
        Report {
            methods: &self.methods,
            field_ids: &plan.ids,
            runs: plan.cfg.runs,
            budget: plan.cfg.budget,
            seeds: plan.episode.seeds.len(),
            references: plan.references.clone(),
            test: plan.cfg.test.into(),
            results: &self.results,
        }
    }

    /// Writes the tables, Figs. 2, 3, 4a and 5 of every policy, Fig. 1
    /// and the CF comparison (when configured) as the folder `out`: all
    /// into a sibling temporary folder, then swapped in whole
    /// ([`ipp_atomic::replace_dir`]), so `out` holds this evaluation's
    /// results or the earlier ones, never a mix (files of an earlier run
    /// that this one does not write go). On error `out` is left as it was.
    pub fn write(&self, out: &Path) -> Result<()> {
        check_results_folder(out)?;
        let up = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&up).map_err(|e| ExperimentError::io(&up, e))?;
        // Only `out`'s own swap leftovers, provably ours (ipp_atomic's
        // markers); nothing else in the parent is touched.
        ipp_atomic::remove_stale_swaps(out)?;
        let tmp = ipp_atomic::tmp_dir(out)?;
        // Dropped on error: the temporary folder goes, `out` stays.
        self.write_into(&tmp)?;
        ipp_atomic::replace_dir(tmp, out)?;
        Ok(())
    }

    /// [`Evaluation::write`]'s files, into the fresh folder `out`.
    fn write_into(&self, out: &Path) -> Result<()> {
        let report = self.report();
        report.write_tables(out)?;
        if let Some(note) = &self.plan.prior_note {
            let bytes = serde_json::to_vec_pretty(note)
                .map_err(|e| ExperimentError::Input(e.to_string()))?;
            ipp_atomic::write(&out.join("prior.json"), &bytes)
                .map_err(|e| ExperimentError::Input(e.to_string()))?;
        }
        ipp_eval::plots::curves(&report, &out.join("fig3_curves.png"))?;
        ipp_eval::plots::finals(&report, &out.join("fig3_final.png"))?;
        ipp_eval::plots::tradeoff(&report, &out.join("fig4a_tradeoff.png"))?;
        self.figure2(&out.join("fig2_paths.png"))?;
        for (i, m) in self.methods.iter().enumerate() {
            if matches!(
                self.plan.roles[i],
                Role::Policy { .. } | Role::Oracle | Role::Adaptive
            ) {
                let file = format!("fig5_actions_{}.png", file_stem(&m.name));
                ipp_eval::plots::choices(&report, i, &out.join(file))?;
            }
        }
        if let Some(f1) = &self.plan.cfg.figure1 {
            self.figure1(f1, &out.join("fig1_episode.png"))?;
        }
        if let Some(h) = &self.plan.cfg.headroom {
            let reference = self.plan.index(&h.reference).unwrap_or(0);
            let frontier = self.plan.frontier_of(&h.frontier);
            let groups: Vec<(String, Vec<usize>)> = h
                .groups
                .iter()
                .map(|g| {
                    let idx = g.members.iter().filter_map(|m| self.plan.index(m));
                    (g.name.clone(), idx.collect())
                })
                .collect();
            let rows =
                super::headroom::rows(&report, &self.plan.roles, reference, &frontier, &groups);
            let hidden: Vec<&str> = h
                .groups
                .iter()
                .flat_map(|g| g.members.iter().map(String::as_str))
                .chain(
                    h.groups
                        .iter()
                        .filter(|g| !g.figure)
                        .map(|g| g.name.as_str()),
                )
                .collect();
            super::headroom::write(out, &rows, &h.reference, &hidden)?;
        }
        if let Some(cmp) = &self.plan.cfg.cf_comparison {
            let pick = |name: &str| {
                self.methods
                    .iter()
                    .find(|m| m.name == name)
                    .cloned()
                    .ok_or_else(|| ExperimentError::Input(format!("no method named {name:?}")))
            };
            let pair = [pick(&cmp.policy)?, pick(&cmp.baseline)?];
            let truths = self.plan.truths();
            let fields = self.plan.fields(&truths);
            let cf = CfReport::run(&pair, fields, cmp, self.plan.cfg.seed, &self.plan.episode)?;
            cf.write(out)?;
        }
        Ok(())
    }

    /// Fig. 2: one field, run 0 of every method, final prediction and path.
    fn figure2(&self, path: &Path) -> Result<()> {
        let plan = self.plan;
        let field = plan.cfg.figure_field.unwrap_or(plan.ids[0]);
        let mut panels = Vec::new();
        for m in &self.methods {
            let mut mean = Vec::new();
            let (records, _) = plan.figure_episode(m, field, &mut |ep| {
                if ep.done() {
                    mean = ep.mean().to_vec();
                }
            })?;
            let visits = records.iter().map(|r| r.cell).collect();
            panels.push((label(m), mean, visits));
        }
        ipp_eval::plots::paths(
            path,
            plan.dataset.field(field).unwrap_or_default(),
            plan.dataset.nx(),
            plan.dataset.ny(),
            &format!("field {field}: ground truth and final predictions with paths (red: seeds)"),
            &panels,
        )?;
        Ok(())
    }

    /// Fig. 1: a method's episode, its choices and the variance after the
    /// configured samples.
    fn figure1(&self, f1: &super::Figure1Config, path: &Path) -> Result<()> {
        let plan = self.plan;
        let Some(m) = self.methods.iter().find(|m| m.name == f1.method) else {
            return Err(ExperimentError::input(
                &plan.path,
                format!("figure1: no method named {:?}", f1.method),
            ));
        };
        let mut snaps = Vec::new();
        let mut mean = Vec::new();
        let (records, choices) = plan.figure_episode(m, f1.field, &mut |ep| {
            if f1.samples.contains(&ep.samples()) {
                snaps.push((ep.samples(), ep.variance().to_vec()));
            }
            if ep.done() {
                mean = ep.mean().to_vec();
            }
        })?;
        let names = match &m.kind {
            MethodKind::Custom(f) => f.choice_labels.clone(),
            _ => Vec::new(),
        };
        let labels: Vec<String> = if names.is_empty() {
            vec![m.name.clone(); plan.cfg.budget]
        } else {
            choices
                .iter()
                .map(|&k| names.get(k).cloned().unwrap_or_default())
                .collect()
        };
        let visits: Vec<_> = records.iter().map(|r| r.cell).collect();
        ipp_eval::plots::figure1(
            path,
            &format!(
                "{} on field {} (run 0): ground truth, prediction and path; kriging variance",
                label(m),
                f1.field
            ),
            plan.dataset.field(f1.field).unwrap_or_default(),
            plan.dataset.nx(),
            plan.dataset.ny(),
            &mean,
            &visits,
            plan.episode.seeds.len(),
            &labels,
            &snaps,
        )?;
        Ok(())
    }
}

/// A method's name in figures: bounds (oracles) marked.
fn label(m: &Method) -> String {
    if m.is_bound() {
        format!("{} (bound)", m.name)
    } else {
        m.name.clone()
    }
}

/// One method of the plan: a config entry, or one point of a
/// `cf-frontier` (its probability of the first action).
struct Entry<'c> {
    name: String,
    cfg: &'c MethodConfig,
    /// Its index in the config's methods.
    origin: usize,
    p: Option<f64>,
}

/// The config's methods with every `cf-frontier` expanded.
fn expand(methods: &[MethodConfig]) -> Vec<Entry<'_>> {
    let mut out = Vec::new();
    for (origin, m) in methods.iter().enumerate() {
        match m {
            MethodConfig::CfFrontier(f) => out.extend(f.p.iter().map(|&p| Entry {
                name: format!("{} p={p}", f.name),
                cfg: m,
                origin,
                p: Some(p),
            })),
            _ => out.push(Entry {
                name: m.name().to_string(),
                cfg: m,
                origin,
                p: None,
            }),
        }
    }
    out
}

/// A custom method of a planner prototype.
fn custom<P>(description: String, actions: &[f64], bound: bool, planner: P) -> MethodKind
where
    P: ipp_planners::Planner + Clone + Sync + 'static,
{
    MethodKind::Custom(Factory {
        description,
        choice_labels: ls_labels(actions),
        factory: Arc::new(Prototype(planner)),
        bound,
    })
}

/// A context-free mixture with the given probabilities.
fn mixture(actions: &[f64], probabilities: &[f64], budget: usize) -> Result<MethodKind, String> {
    let total: f64 = probabilities.iter().sum();
    if probabilities.iter().any(|p| !(0.0..=1.0).contains(p)) || (total - 1.0).abs() > 1e-9 {
        return Err(format!(
            "probabilities = {probabilities:?}, expected one per action in [0, 1] summing to 1"
        ));
    }
    let selector = ipp_env::Selector::context_free(actions, budget, probabilities)
        .map_err(|e| e.to_string())?;
    Ok(custom(
        format!("context-free over LS {actions:?} with P = {probabilities:?}"),
        actions,
        false,
        selector,
    ))
}

/// A method of the config and its role; `None` for CF baselines of a
/// policy (built in phase 2). Errors are the message after
/// `method "<name>": `.
fn build_method(
    e: &Entry<'_>,
    cfg: &EvalConfig,
    entries: &[Entry<'_>],
) -> std::result::Result<(Option<Method>, Role), String> {
    let method = |kind| {
        Some(Method {
            name: e.name.clone(),
            kind,
        })
    };
    Ok(match e.cfg {
        MethodConfig::Rand(_) => (method(MethodKind::Rand), Role::Baseline),
        MethodConfig::Gs(_) => (method(MethodKind::Gs), Role::Baseline),
        MethodConfig::Ls(c) => {
            if !(c.r.is_finite() && c.r > 0.0) {
                return Err(format!("r = {}, expected a positive number", c.r));
            }
            (method(MethodKind::Ls { r: c.r }), Role::Baseline)
        }
        MethodConfig::GsTsp(c) if c.initial > cfg.budget.saturating_sub(cfg.seeds.len()) => {
            return Err(format!(
                "initial = {}, expected at most the {} planned samples (budget less seeds)",
                c.initial,
                cfg.budget.saturating_sub(cfg.seeds.len())
            ));
        }
        MethodConfig::GsTsp(c) => (
            method(MethodKind::GsTsp {
                initial: c.initial,
                policy: c.queue,
                solver: c.solver.into(),
            }),
            Role::Baseline,
        ),
        MethodConfig::Rl(c) => {
            if !(0.0..=1.0).contains(&c.epsilon) {
                return Err(format!(
                    "epsilon = {}, expected a number in [0, 1]",
                    c.epsilon
                ));
            }
            let p = TrainedPolicy::load(&c.weights, cfg.budget, c.epsilon)
                .map_err(|e| e.to_string())?;
            let actions = p.card.actions.clone();
            let kind = custom(
                format!("policy {} over LS {actions:?}", c.weights.display()),
                &actions,
                false,
                p.selector,
            );
            (method(kind), Role::Policy { actions })
        }
        MethodConfig::Cf(c) => match (&c.policy, &c.actions, &c.probabilities) {
            (Some(policy), None, None) => {
                let policy = entries
                    .iter()
                    .position(|o| o.name == *policy)
                    .filter(|&i| matches!(entries[i].cfg, MethodConfig::Rl(_)))
                    .ok_or_else(|| {
                        format!("policy {policy:?} is not an rl method of this config")
                    })?;
                (None, Role::ContextFree { policy })
            }
            (None, Some(actions), Some(probabilities)) => (
                method(mixture(actions, probabilities, cfg.budget)?),
                Role::Mixture,
            ),
            _ => {
                return Err(
                    "kind \"cf\" takes either `policy` or `actions` with `probabilities`".into(),
                );
            }
        },
        MethodConfig::CfFrontier(c) => {
            if c.actions.len() != 2 {
                return Err(format!("actions = {:?}, expected two LS radii", c.actions));
            }
            let p = e.p.unwrap_or(0.0);
            (
                method(mixture(&c.actions, &[p, 1.0 - p], cfg.budget)?),
                Role::Mixture,
            )
        }
        MethodConfig::Oracle(c) => {
            let o = ipp_env::Oracle::new(&c.actions, c.lookahead, c.base, c.lambda)
                .map_err(|e| e.to_string())?;
            let what = format!(
                "{:?} truth oracle over LS {:?} (base LS-{}, lambda {})",
                c.lookahead, c.actions, c.base, c.lambda
            );
            (method(custom(what, &c.actions, true, o)), Role::Oracle)
        }
        MethodConfig::BeliefRollout(c) => {
            let b = ipp_env::BeliefRollout::new(&c.actions, c.samples, c.base, c.lambda)
                .map_err(|e| e.to_string())?;
            let what = format!(
                "belief rollout over LS {:?} (K = {}, base LS-{}, lambda {})",
                c.actions, c.samples, c.base, c.lambda
            );
            (method(custom(what, &c.actions, false, b)), Role::Adaptive)
        }
    })
}

/// Refuses an `--out` that an evaluation must not replace: anything but a
/// folder, or a folder holding files and no `summary.csv` (an evaluation
/// replaces its output folder whole, so `--out ~` would lose it).
fn check_results_folder(out: &Path) -> Result<()> {
    ipp_atomic::check_replaceable(out, "summary.csv")
        .map_err(|e| ExperimentError::Input(format!("--out {e}")))
}
