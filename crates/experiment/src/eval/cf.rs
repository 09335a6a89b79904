//! The paper's RL-vs-CF comparison as a report.

use std::path::Path;

use ipp_eval::report::Report;
use ipp_eval::stats::{TTest, TTestResult, mean, sample_std, welch};
use ipp_eval::{EpisodeResult, Fields, Method};
use ipp_planners::CheckedEpisode;

use super::config::CfComparisonConfig;
use super::method::file_stem;
use crate::error::{ExperimentError, Result};

/// One sample of the comparison: the two methods' per-run mean RMSE
/// (mean and sample SD over runs) and Welch's t-test across runs.
#[derive(Clone, Debug, PartialEq)]
pub struct CfRow {
    /// The sample (1-based, seeds included).
    pub sample: usize,
    /// Mean over runs of the policy's per-run mean RMSE.
    pub policy_mean: f64,
    /// Their sample standard deviation.
    pub policy_sd: f64,
    /// The same for the baseline.
    pub baseline_mean: f64,
    /// Its sample standard deviation.
    pub baseline_sd: f64,
    /// Welch's t.
    pub t: f64,
    /// Its degrees of freedom.
    pub df: f64,
    /// Two-sided p.
    pub p: f64,
}

/// `[cf_comparison]`: `runs` runs of a policy and its context-free
/// baseline on every field, compared at some samples.
pub struct CfReport<'a> {
    pair: &'a [Method; 2],
    fields: Fields<'a>,
    cfg: &'a CfComparisonConfig,
    episode: &'a CheckedEpisode,
    results: Vec<EpisodeResult>,
    /// `means[sample][method][run]`: per-run mean RMSE over the fields.
    means: Vec<[Vec<f64>; 2]>,
    /// One row per sample.
    pub rows: Vec<CfRow>,
}

impl<'a> CfReport<'a> {
    /// Runs the pair (`[policy, baseline]`) and computes the rows.
    pub fn run(
        pair: &'a [Method; 2],
        fields: Fields<'a>,
        cfg: &'a CfComparisonConfig,
        seed: u64,
        episode: &'a CheckedEpisode,
    ) -> Result<Self> {
        let results = ipp_eval::run_suite(pair, fields, cfg.runs, seed, episode, &|| {})?;
        let per_run = |m: usize, run: usize, s: usize| {
            let rs: Vec<f64> = results
                .iter()
                .filter(|r| r.method == m && r.run == run)
                .filter_map(|r| r.records.get(s - 1).map(|x| x.rmse))
                .collect();
            mean(&rs)
        };
        let means: Vec<[Vec<f64>; 2]> = cfg
            .samples
            .iter()
            .map(|&s| [0, 1].map(|m| (0..cfg.runs).map(|run| per_run(m, run, s)).collect()))
            .collect();
        let rows = cfg
            .samples
            .iter()
            .zip(&means)
            .map(|(&sample, [a, b])| {
                let TTestResult { t, df, p } = welch(a, b).unwrap_or(TTestResult {
                    t: 0.0,
                    df: 0.0,
                    p: 1.0,
                });
                CfRow {
                    sample,
                    policy_mean: mean(a),
                    policy_sd: sample_std(a),
                    baseline_mean: mean(b),
                    baseline_sd: sample_std(b),
                    t,
                    df,
                    p,
                }
            })
            .collect();
        Ok(CfReport {
            pair,
            fields,
            cfg,
            episode,
            results,
            means,
            rows,
        })
    }

    /// `cf_comparison.csv`: per method and run, the mean RMSE at each sample.
    pub fn per_run_csv(&self) -> String {
        let mut s = String::from("method,run");
        for k in &self.cfg.samples {
            s.push_str(&format!(",mean_rmse_at_{k}"));
        }
        s.push('\n');
        for (m, method) in self.pair.iter().enumerate() {
            for run in 0..self.cfg.runs {
                s.push_str(&format!("{},{run}", method.name));
                for row in &self.means {
                    s.push_str(&format!(",{}", row[m][run]));
                }
                s.push('\n');
            }
        }
        s
    }

    /// `cf_test.csv`: one line per [`CfRow`].
    pub fn test_csv(&self) -> String {
        let (a, b) = (&self.pair[0].name, &self.pair[1].name);
        let mut s = String::from(
            "sample,policy,policy_mean,policy_sd,baseline,baseline_mean,baseline_sd,t,df,p\n",
        );
        for r in &self.rows {
            s.push_str(&format!(
                "{},{a},{},{},{b},{},{},{},{},{}\n",
                r.sample,
                r.policy_mean,
                r.policy_sd,
                r.baseline_mean,
                r.baseline_sd,
                r.t,
                r.df,
                r.p
            ));
        }
        s
    }

    /// Writes `cf_comparison.csv`, `cf_test.csv`, the pair's full tables
    /// over these runs in `cf_comparison/` (its `actions.csv` and
    /// `first_decision.csv`: the paper's Fig. 5 over 10 runs) and the
    /// policy's `fig5_actions_<policy>_<runs>runs.png`, into `out`.
    pub fn write(&self, out: &Path) -> Result<()> {
        ipp_eval::report::write(out, "cf_comparison.csv", &self.per_run_csv())?;
        ipp_eval::report::write(out, "cf_test.csv", &self.test_csv())?;
        let report = Report {
            methods: self.pair,
            field_ids: self.fields.ids,
            runs: self.cfg.runs,
            budget: self.episode.budget,
            seeds: self.episode.seeds.len(),
            references: vec![1],
            test: TTest::Paired,
            results: &self.results,
            floor: None,
        };
        let dir = out.join("cf_comparison");
        std::fs::create_dir_all(&dir).map_err(|e| ExperimentError::io(&dir, e))?;
        ipp_atomic::remove_stale(&dir)?;
        report.write_tables(&dir)?;
        let file = format!(
            "fig5_actions_{}_{}runs.png",
            file_stem(&self.pair[0].name),
            self.cfg.runs
        );
        ipp_eval::plots::choices(&report, 0, &out.join(file))?;
        Ok(())
    }
}
