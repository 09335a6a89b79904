//! `ipp eval` configs (`configs/baselines.toml`, `configs/paper.toml`).

use std::path::PathBuf;

use ipp_planners::{Cell, QueuePolicy};
use serde::Deserialize;

/// An evaluation: the dataset, the fields, the runs and the methods.
/// Unknown keys are errors; so is a key that does not apply to a method's
/// `kind`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Dataset folder.
    pub dataset: PathBuf,
    /// Which instances of the split (default `test`).
    #[serde(default)]
    pub fields: FieldSet,
    /// The split `fields` refers to: `"random"` or `"blocked"` (default: the
    /// dataset's default split, `meta.json`'s `split`).
    pub split: Option<ipp_fields::split::SplitKind>,
    /// The attribute mapped: `"temperature"` (default) or `"humidity"`.
    /// Trained policies apply unchanged: their observation is standardised
    /// per map (an assumption about transfer, not a guarantee).
    #[serde(default)]
    pub attribute: ipp_fields::Attribute,
    /// Standard deviation of Gaussian sensor noise on every sampled value,
    /// in the attribute's units (default 0: exact readings). The noise of
    /// (field, run) is the same for every method.
    #[serde(default)]
    pub sensor_noise: f64,
    /// A prior learned from the split's training fields (never its test
    /// fields): `{ components = P }` krigs every episode with the training
    /// fields' mean map and first `P` principal components as external
    /// drift (see `ipp_planners::prior`). Absent (the default): ordinary
    /// kriging, as in the paper.
    pub prior: Option<PriorConfig>,
    /// The belief every episode maps with, learned from the split's
    /// training fields only: `{ kind = "ordinary" }` (the default),
    /// `{ kind = "drift", components = P }` (what `prior` gives) or
    /// `{ kind = "learned" }` (keys `psill`, `range`, `nugget`,
    /// `shrinkage` override the chosen settings); see
    /// `ipp_planners::belief`. Not with `prior`.
    pub belief: Option<ipp_planners::BeliefConfig>,
    /// Use only the first `limit` of those fields (all when absent).
    pub limit: Option<usize>,
    /// Runs (seeds) per field.
    pub runs: usize,
    /// Base seed of every random stream.
    pub seed: u64,
    /// Reference methods for the p-values (default `["GS"]`).
    #[serde(default = "default_refs")]
    pub references: Vec<String>,
    /// The t-test (default paired).
    #[serde(default)]
    pub test: TestKind,
    /// Samples per episode, seeds included (default: [`ipp_planners::EpisodeConfig`]'s).
    #[serde(default = "crate::default_budget")]
    pub budget: usize,
    /// Seed cells (default: [`ipp_planners::EpisodeConfig`]'s).
    #[serde(
        default = "crate::default_seeds",
        deserialize_with = "ipp_planners::deserialize_cells"
    )]
    pub seeds: Vec<Cell>,
    /// The field drawn in fig2_paths.png (a dataset instance; default the
    /// first evaluated field).
    pub figure_field: Option<usize>,
    /// The paper's RL-vs-CF comparison (optional).
    pub cf_comparison: Option<CfComparisonConfig>,
    /// The paper's Fig. 1 (optional): `{ method = "RL-21", field = 30 }`.
    pub figure1: Option<Figure1Config>,
    /// The headroom table and figure (optional).
    pub headroom: Option<HeadroomConfig>,
    /// The methods.
    pub method: Vec<MethodConfig>,
}

/// `prior`: how many principal components beside the mean map.
#[derive(Copy, Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorConfig {
    /// Principal components (0: the mean map alone as drift).
    pub components: usize,
}

impl PriorConfig {
    /// The prior of `fields` (a split's training fields) with these
    /// components; an error message (for the config's `prior` key) when
    /// the fields cannot give them.
    pub fn learn(&self, fields: &[&[f64]]) -> std::result::Result<ipp_planners::Prior, String> {
        ipp_planners::learn_prior(fields, self.components).map_err(|e| e.to_string())
    }
}

fn default_refs() -> Vec<String> {
    vec!["GS".into()]
}

/// `fields`: which instances of the dataset's default split.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldSet {
    /// The test split.
    #[default]
    Test,
    /// The train split.
    Train,
    /// Every instance.
    All,
}

/// `test`: the t-test of the p-values.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TestKind {
    /// Paired over fields.
    #[default]
    Paired,
    /// Welch's unequal-variance test.
    Welch,
}

impl From<TestKind> for ipp_eval::stats::TTest {
    fn from(t: TestKind) -> Self {
        match t {
            TestKind::Paired => ipp_eval::stats::TTest::Paired,
            TestKind::Welch => ipp_eval::stats::TTest::Welch,
        }
    }
}

/// `[cf_comparison]`: `runs` runs of a policy and its context-free
/// baseline over the fields; per-run mean RMSE, Welch's t-test across runs.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CfComparisonConfig {
    /// The RL method (e.g. "RL-21").
    pub policy: String,
    /// Its CF method (e.g. "CF-21").
    pub baseline: String,
    /// Runs (the paper: 10; at least 2).
    pub runs: usize,
    /// Samples at which to compare (default 13, 14, 15).
    #[serde(default = "default_cf_samples")]
    pub samples: Vec<usize>,
}

fn default_cf_samples() -> Vec<usize> {
    vec![13, 14, 15]
}

/// `figure1`: which method and field (a dataset instance among those
/// evaluated) Fig. 1 shows, run 0; the variance after `samples`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Figure1Config {
    /// Method name.
    pub method: String,
    /// Dataset instance.
    pub field: usize,
    /// Samples after which the variance is drawn (default 6, 9, 12, 15).
    #[serde(default = "default_fig1_samples")]
    pub samples: Vec<usize>,
}

fn default_fig1_samples() -> Vec<usize> {
    vec![6, 9, 12, 15]
}

/// One `[[method]]`, tagged by `kind`. Each kind takes its own keys and
/// no other (every variant is a struct, so unknown keys are refused for
/// all of them).
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum MethodConfig {
    /// Uniform random cells.
    Rand(Named),
    /// Global search.
    Gs(Named),
    /// Local search with radius `10 r`.
    Ls(LsConfig),
    /// GS with a TSP route.
    GsTsp(GsTspConfig),
    /// A trained policy choosing among LS planners.
    Rl(RlConfig),
    /// A context-free mixture of LS planners: the baseline of an `rl`
    /// method of the same config, or explicit probabilities.
    Cf(CfConfig),
    /// Context-free mixtures of two LS planners at several probabilities,
    /// one method each (`<name> p=<p>`).
    CfFrontier(CfFrontierConfig),
    /// A truth oracle over LS planners (a bound: it reads the truth).
    Oracle(OracleConfig),
    /// The belief rollout over LS planners (no truth: conditional
    /// simulations of the field play it).
    BeliefRollout(BeliefRolloutConfig),
    /// The plan fixed before the episode on the belief (greedy variance
    /// reduction, a short path, a local search).
    Design(DesignConfig),
    /// Adaptive: each step the cell of most variance removed per cell of
    /// travel on the refitted belief.
    ExpectedError(ExpectedErrorConfig),
}

impl MethodConfig {
    /// The name in tables.
    pub fn name(&self) -> &str {
        match self {
            MethodConfig::Rand(m) | MethodConfig::Gs(m) => &m.name,
            MethodConfig::Ls(m) => &m.name,
            MethodConfig::GsTsp(m) => &m.name,
            MethodConfig::Rl(m) => &m.name,
            MethodConfig::Cf(m) => &m.name,
            MethodConfig::CfFrontier(m) => &m.name,
            MethodConfig::Oracle(m) => &m.name,
            MethodConfig::BeliefRollout(m) => &m.name,
            MethodConfig::Design(m) => &m.name,
            MethodConfig::ExpectedError(m) => &m.name,
        }
    }
}

/// A method that takes only a name.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Named {
    /// Name in tables.
    pub name: String,
}

/// `kind = "ls"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LsConfig {
    /// Name in tables.
    pub name: String,
    /// R (radius 10 R cells), positive.
    pub r: f64,
}

/// `kind = "gs-tsp"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GsTspConfig {
    /// Name in tables.
    pub name: String,
    /// Initial random cells (default 4).
    #[serde(default = "default_initial")]
    pub initial: usize,
    /// Queue policy (default grow).
    #[serde(default)]
    pub queue: QueuePolicy,
    /// TSP solver (default two-opt).
    #[serde(default)]
    pub solver: SolverName,
}

fn default_initial() -> usize {
    4
}

/// A TSP solver by name.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverName {
    /// 2-opt from a random start.
    #[default]
    TwoOpt,
    /// Held-Karp.
    Exact,
    /// Nearest neighbour.
    Nearest,
    /// Or-opt.
    OrOpt,
    /// Simulated annealing with its default schedule.
    Annealing,
}

impl From<SolverName> for ipp_tsp::Solver {
    fn from(s: SolverName) -> Self {
        match s {
            SolverName::TwoOpt => ipp_tsp::Solver::TwoOpt,
            SolverName::Exact => ipp_tsp::Solver::Exact,
            SolverName::Nearest => ipp_tsp::Solver::NearestNeighbor,
            SolverName::OrOpt => ipp_tsp::Solver::OrOpt,
            SolverName::Annealing => ipp_tsp::Solver::Annealing(ipp_tsp::Annealing::default()),
        }
    }
}

/// `kind = "rl"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RlConfig {
    /// Name in tables.
    pub name: String,
    /// The weights written by `ipp train` (`model.bpk`, or a copy under
    /// `models/`); its model card is the same path with extension `.json`.
    pub weights: PathBuf,
    /// Probability of a uniformly random action (default 0: greedy).
    #[serde(default)]
    pub epsilon: f64,
}

/// `kind = "cf"`: either `policy` or `actions` with `probabilities`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CfConfig {
    /// Name in tables.
    pub name: String,
    /// The `rl` method whose pooled action frequencies (on these fields,
    /// in this evaluation) the context-free baseline draws from.
    pub policy: Option<String>,
    /// LS radii (with `probabilities`, instead of `policy`).
    pub actions: Option<Vec<f64>>,
    /// One probability per action, summing to 1.
    pub probabilities: Option<Vec<f64>>,
}

/// `kind = "cf-frontier"`: `p` is the probability of the first action.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CfFrontierConfig {
    /// Name prefix in tables (`<name> p=<p>`).
    pub name: String,
    /// Two LS radii.
    pub actions: Vec<f64>,
    /// Probabilities of the first action, each in [0, 1].
    pub p: Vec<f64>,
}

fn default_base() -> f64 {
    2.0
}

/// `kind = "oracle"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OracleConfig {
    /// Name in tables.
    pub name: String,
    /// LS radii.
    pub actions: Vec<f64>,
    /// `myopic` or `rollout`.
    pub lookahead: ipp_planners::Lookahead,
    /// The LS radius that finishes a rollout (default 2).
    #[serde(default = "default_base")]
    pub base: f64,
    /// Weight of distance in a candidate's score (default 0).
    #[serde(default)]
    pub lambda: f64,
}

fn default_k() -> usize {
    16
}

/// `kind = "belief-rollout"`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeliefRolloutConfig {
    /// Name in tables.
    pub name: String,
    /// LS radii.
    pub actions: Vec<f64>,
    /// Conditional simulations per decision (K, default 16).
    #[serde(default = "default_k")]
    pub samples: usize,
    /// The LS radius that finishes a rollout (default 2).
    #[serde(default = "default_base")]
    pub base: f64,
    /// Weight of distance in a candidate's score (default 0).
    #[serde(default)]
    pub lambda: f64,
}

/// `kind = "design"` (see `ipp_planners::Design`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignConfig {
    /// Name in tables.
    pub name: String,
    /// Travel price: total variance per cell of path (default 0).
    #[serde(default)]
    pub price: f64,
    /// The most path the design may plan, in cells (default: no limit).
    pub distance: Option<f64>,
    /// Improve greedy's set and order by swaps (default true; false:
    /// plain greedy).
    #[serde(default = "drawn")]
    pub local_search: bool,
}

/// `kind = "expected-error"` (see `ipp_planners::ExpectedError`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpectedErrorConfig {
    /// Name in tables.
    pub name: String,
    /// Score a cell by its variance reduction less `price` times the
    /// travel to it (default: the reduction per cell of travel).
    pub price: Option<f64>,
}

/// `[headroom]`: `headroom.csv` and `fig_headroom.png`, every method's
/// final RMSE and distance with standard errors, paired t-tests against
/// `reference` and against the `frontier` (a `cf-frontier` method)
/// interpolated at the method's distance.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadroomConfig {
    /// The reference method (e.g. "LS-2").
    pub reference: String,
    /// The name of a `cf-frontier` method.
    pub frontier: String,
    /// Methods reported together as one row, e.g. one policy's training
    /// seeds (default none).
    #[serde(default, rename = "group")]
    pub groups: Vec<HeadroomGroup>,
}

/// `[[headroom.group]]`: a row whose per-field RMSE and distance are the
/// means over its `members` (e.g. a policy's training seeds), so its paired
/// tests are those of the members' mean; the row also gives the standard
/// deviation across members of their mean RMSE and distance. Members keep
/// their own table rows; the figure draws the group in their place, or,
/// with `figure = false` (a control), neither the group nor its members.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadroomGroup {
    /// The row's name (not a method's).
    pub name: String,
    /// The methods it averages (at least one).
    pub members: Vec<String>,
    /// Draw the group in the figure (default true; false for a control).
    #[serde(default = "drawn")]
    pub figure: bool,
}

fn drawn() -> bool {
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<EvalConfig, String> {
        toml::from_str(&format!("dataset = \"d\"\nruns = 1\nseed = 0\n{text}"))
            .map_err(|e| e.to_string())
    }

    #[test]
    fn each_kind_takes_its_own_keys_and_defaults() {
        let c = parse(
            "[[method]]\nname = \"R\"\nkind = \"rand\"\n\
             [[method]]\nname = \"T\"\nkind = \"gs-tsp\"\n\
             [[method]]\nname = \"C\"\nkind = \"cf\"\npolicy = \"P\"\n",
        )
        .unwrap();
        assert_eq!(c.fields, FieldSet::Test);
        assert_eq!(c.test, TestKind::Paired);
        assert_eq!(c.budget, ipp_planners::EpisodeConfig::default().budget);
        assert_eq!(c.seeds, ipp_planners::EpisodeConfig::default().seeds);
        let MethodConfig::GsTsp(t) = &c.method[1] else {
            panic!("{:?}", c.method[1]);
        };
        assert_eq!(
            (t.initial, t.queue, t.solver),
            (4, QueuePolicy::Grow, SolverName::TwoOpt)
        );
        assert_eq!(c.method[2].name(), "C");
    }

    #[test]
    fn keys_of_other_kinds_and_unknown_names_are_refused() {
        for (text, want) in [
            // A kind without settings still refuses keys.
            (
                "name = \"R\"\nkind = \"rand\"\nr = 1\n",
                "unknown field `r`",
            ),
            (
                "name = \"C\"\nkind = \"cf\"\npolicy = \"P\"\nsolver = \"exact\"\n",
                "unknown field `solver`",
            ),
            ("name = \"L\"\nkind = \"ls\"\n", "missing field `r`"),
            (
                "name = \"T\"\nkind = \"gs-tsp\"\nqueue = \"shrink\"\n",
                "unknown variant `shrink`",
            ),
            (
                "name = \"X\"\nkind = \"magic\"\n",
                "unknown variant `magic`",
            ),
        ] {
            let e = parse(&format!("[[method]]\n{text}")).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
        assert!(
            parse("test = \"student\"\n")
                .unwrap_err()
                .contains("unknown variant")
        );
    }

    #[test]
    fn the_headroom_kinds_parse_with_their_defaults() {
        let c = parse(
            "[[method]]\nname = \"O\"\nkind = \"oracle\"\nactions = [2, 1]\nlookahead = \"rollout\"\n\
             [[method]]\nname = \"B\"\nkind = \"belief-rollout\"\nactions = [2, 1]\n\
             [[method]]\nname = \"F\"\nkind = \"cf-frontier\"\nactions = [2, 1]\np = [0, 1]\n",
        )
        .unwrap();
        let MethodConfig::Oracle(o) = &c.method[0] else {
            panic!("{:?}", c.method[0]);
        };
        assert_eq!(
            (o.lookahead, o.base, o.lambda),
            (ipp_planners::Lookahead::Rollout, 2.0, 0.0)
        );
        let MethodConfig::BeliefRollout(b) = &c.method[1] else {
            panic!("{:?}", c.method[1]);
        };
        assert_eq!((b.samples, b.base, b.lambda), (16, 2.0, 0.0));
        assert!(matches!(&c.method[2], MethodConfig::CfFrontier(f) if f.p == [0.0, 1.0]));
        let g = parse(
            "[headroom]\nreference = \"O\"\nfrontier = \"F\"\n\
             [[headroom.group]]\nname = \"G\"\nmembers = [\"O\"]\n\
             [[method]]\nname = \"O\"\nkind = \"ls\"\nr = 1\n",
        )
        .unwrap();
        let h = g.headroom.unwrap();
        assert_eq!((h.groups.len(), h.groups[0].figure), (1, true));
        let e = parse(
            "[[method]]\nname = \"O\"\nkind = \"oracle\"\nactions = [2]\nlookahead = \"far\"\n",
        )
        .unwrap_err();
        assert!(e.contains("unknown variant `far`"), "{e}");
    }
}
