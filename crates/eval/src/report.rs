//! Tables: `steps.csv`, `summary.csv`, `summary.md`, `curves.csv`,
//! `ls_wins.csv`, `gstsp.csv`, and for methods that report choices (RL
//! selectors, CF baselines) `choices.csv`, `actions.csv` (the paper's
//! Fig. 5 data) and `first_decision.csv`; `calibration.csv` and
//! `calibration.md` (how each method's final belief matched its error).

use std::fmt::Write as _;
use std::path::Path;

use ipp_planners::VisitOrigin;

use crate::stats::{TTest, mean, p_value, per_field_means, sample_std};
use crate::{Calibration, EpisodeResult, EvalError, Method};

/// One method's calibration, pooled over the unsampled cells of its
/// episodes at their end: `z2_mean` (calibrated: 1), `z2_median` (0.455),
/// `coverage90` (the share of cells inside the central 90% interval;
/// 0.90) and `corr_sd_error` (the correlation of the predicted sd with the
/// absolute error).
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationRow {
    /// Method name.
    pub method: String,
    /// Episodes pooled.
    pub episodes: usize,
    /// Cells pooled.
    pub cells: usize,
    /// Mean of `z^2`.
    pub z2_mean: f64,
    /// Median of `z^2`.
    pub z2_median: f64,
    /// Share of cells inside the 90% interval.
    pub coverage90: f64,
    /// Pearson correlation of sd and absolute error.
    pub corr_sd_error: f64,
}

impl CalibrationRow {
    /// The row of `method` from its pooled calibration over `episodes`.
    pub fn of(method: &str, episodes: usize, c: &Calibration) -> Self {
        let n = c.z2.len();
        let mut z: Vec<f32> = c.z2.clone();
        z.sort_by(f32::total_cmp);
        let median = match n {
            0 => f64::NAN,
            _ if n % 2 == 1 => f64::from(z[n / 2]),
            _ => (f64::from(z[n / 2 - 1]) + f64::from(z[n / 2])) / 2.0,
        };
        let [k, sx, sy, sxx, syy, sxy] = c.sums;
        let cov = sxy - sx * sy / k;
        let (vx, vy) = (sxx - sx * sx / k, syy - sy * sy / k);
        CalibrationRow {
            method: method.to_string(),
            episodes,
            cells: n,
            z2_mean: c.z2_sum / n as f64,
            z2_median: median,
            coverage90: c.inside90 as f64 / n as f64,
            corr_sd_error: cov / (vx * vy).sqrt(),
        }
    }
}

/// One row of the summary.
#[derive(Clone, Debug, PartialEq)]
pub struct SummaryRow {
    /// Method name.
    pub method: String,
    /// Whether the method reads the ground truth (an oracle: a bound, not
    /// a method).
    pub bound: bool,
    /// Fields.
    pub fields: usize,
    /// Runs per field.
    pub runs: usize,
    /// Mean over fields of the per-field mean final RMSE.
    pub rmse_mean: f64,
    /// Sample standard deviation of the per-field mean final RMSE.
    pub rmse_std: f64,
    /// Mean over fields of the per-field mean final distance.
    pub distance_mean: f64,
    /// Sample standard deviation of the per-field mean final distance.
    pub distance_std: f64,
    /// The p-values against each reference method.
    pub p: Vec<PValues>,
}

/// Per-method, per-field means over runs at one sample:
/// `rmse[method][field]`, `distance[method][field]`.
#[derive(Clone, Debug, PartialEq)]
pub struct PerField {
    /// Mean RMSE.
    pub rmse: Vec<Vec<f64>>,
    /// Mean distance travelled.
    pub distance: Vec<Vec<f64>>,
}

/// A method's p-values against one reference method.
#[derive(Clone, Debug, PartialEq)]
pub struct PValues {
    /// The reference method's name.
    pub reference: String,
    /// p for the per-field mean final RMSE.
    pub rmse: f64,
    /// p for the per-field mean final distance.
    pub distance: f64,
}

/// On how many fields an LS-R method's per-field mean final RMSE is
/// strictly below GS's.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LsWins {
    /// The LS method.
    pub method: String,
    /// Fields won.
    pub wins: usize,
}

/// Diagnostics of a GS-TSP method.
#[derive(Clone, Debug, PartialEq)]
pub struct GsTspDiagnostics {
    /// The method.
    pub method: String,
    /// Mean visits per episode from the initial random set.
    pub random_visits: f64,
    /// Planned visits per episode.
    pub planned_visits: usize,
    /// Mean KV rank percentile of the max-KV visits.
    pub kv_rank_percentile: f64,
}

/// Everything the tables and plots are made from.
#[derive(Clone, Debug)]
pub struct Report<'a> {
    /// The methods.
    pub methods: &'a [Method],
    /// Dataset instance of each field.
    pub field_ids: &'a [usize],
    /// Runs per field.
    pub runs: usize,
    /// Samples per episode.
    pub budget: usize,
    /// Seeds per episode.
    pub seeds: usize,
    /// Reference methods (indices) for the p-values.
    pub references: Vec<usize>,
    /// The t-test.
    pub test: TTest,
    /// The episodes.
    pub results: &'a [EpisodeResult],
    /// Per field, the truth grid's own RMSE at the held-out sensors'
    /// readings (the floor no map of the grid passes; `None`: no held-out
    /// sensors).
    pub floor: Option<Vec<f64>>,
}

/// One row of `motes.csv`: a method's final maps scored at the held-out
/// sensors' real readings beside the grid RMSE.
#[derive(Clone, Debug, PartialEq)]
pub struct MoteRow {
    /// Method name (or the floor's).
    pub method: String,
    /// Fields.
    pub fields: usize,
    /// Mean over fields of the per-field mean final grid RMSE (0 for the
    /// floor).
    pub rmse_mean: f64,
    /// Its standard error over fields.
    pub rmse_se: f64,
    /// Mean over fields of the per-field mean RMSE at the held-out
    /// readings.
    pub mote_rmse_mean: f64,
    /// Its standard error over fields.
    pub mote_rmse_se: f64,
    /// Per reference method, the p-value of the per-field mote RMSE
    /// (empty for the floor).
    pub p: Vec<(String, f64)>,
}

/// The name of the floor's row in `motes.csv`.
pub const FLOOR: &str = "Truth grid (floor)";

impl Report<'_> {
    /// Per-field means at sample `step` of RMSE and distance.
    pub fn per_field(&self, step: usize) -> PerField {
        let (m, f) = (self.methods.len(), self.field_ids.len());
        PerField {
            rmse: per_field_means(self.results, m, f, step, |r| r.rmse),
            distance: per_field_means(self.results, m, f, step, |r| r.distance),
        }
    }

    /// The summary at the final sample.
    pub fn summary(&self) -> Vec<SummaryRow> {
        let PerField {
            rmse,
            distance: dist,
        } = self.per_field(self.budget);
        self.methods
            .iter()
            .enumerate()
            .map(|(i, m)| SummaryRow {
                method: m.name.clone(),
                bound: m.is_bound(),
                fields: self.field_ids.len(),
                runs: self.runs,
                rmse_mean: mean(&rmse[i]),
                rmse_std: sample_std(&rmse[i]),
                distance_mean: mean(&dist[i]),
                distance_std: sample_std(&dist[i]),
                p: self
                    .references
                    .iter()
                    .map(|&r| PValues {
                        reference: self.methods[r].name.clone(),
                        rmse: p_value(&rmse[i], &rmse[r], self.test),
                        distance: p_value(&dist[i], &dist[r], self.test),
                    })
                    .collect(),
            })
            .collect()
    }

    fn gs_index(&self) -> Option<usize> {
        self.methods
            .iter()
            .position(|m| m.kind == crate::MethodKind::Gs)
    }

    /// For each LS-R method, on how many fields its per-field mean final
    /// RMSE is strictly below GS's (`None` without a GS method).
    pub fn ls_wins(&self) -> Option<Vec<LsWins>> {
        let gs = self.gs_index()?;
        let rmse = self.per_field(self.budget).rmse;
        Some(
            self.methods
                .iter()
                .enumerate()
                .filter(|(_, m)| m.is_local())
                .map(|(i, m)| LsWins {
                    method: m.name.clone(),
                    wins: rmse[i].iter().zip(&rmse[gs]).filter(|(a, b)| a < b).count(),
                })
                .collect(),
        )
    }

    /// Diagnostics of each GS-TSP method.
    pub fn gstsp(&self) -> Vec<GsTspDiagnostics> {
        self.methods
            .iter()
            .enumerate()
            .filter(|(_, m)| m.is_tsp())
            .map(|(i, m)| {
                let eps: Vec<&EpisodeResult> =
                    self.results.iter().filter(|r| r.method == i).collect();
                let random: Vec<f64> = eps
                    .iter()
                    .map(|e| {
                        e.records
                            .iter()
                            .filter(|r| r.origin == VisitOrigin::InitialRandom)
                            .count() as f64
                    })
                    .collect();
                let ranks: Vec<f64> = eps
                    .iter()
                    .flat_map(|e| e.records.iter())
                    .filter_map(|r| match r.origin {
                        VisitOrigin::MaxKv { rank_percentile } => Some(rank_percentile),
                        _ => None,
                    })
                    .collect();
                GsTspDiagnostics {
                    method: m.name.clone(),
                    random_visits: mean(&random),
                    planned_visits: self.budget - self.seeds,
                    kv_rank_percentile: mean(&ranks),
                }
            })
            .collect()
    }

    /// Labels of a method's choices (empty for methods without choices).
    pub fn choice_labels(&self, method: usize) -> &[String] {
        match &self.methods[method].kind {
            crate::MethodKind::Custom(f) => &f.choice_labels,
            _ => &[],
        }
    }

    /// For a method with choices: `share[field][decision][action]`, the
    /// share of runs that chose `action` at `decision` (0-based; sample
    /// `seeds + 1 + decision`) on each field.
    pub fn choice_shares(&self, method: usize) -> Vec<Vec<Vec<f64>>> {
        let na = self.choice_labels(method).len();
        let nd = self.budget.saturating_sub(self.seeds);
        let mut share = vec![vec![vec![0.0; na]; nd]; self.field_ids.len()];
        let mut runs = vec![0usize; self.field_ids.len()];
        for r in self.results.iter().filter(|r| r.method == method) {
            runs[r.field] += 1;
            for (d, &a) in r.choices.iter().enumerate().take(nd) {
                if a < na {
                    share[r.field][d][a] += 1.0;
                }
            }
        }
        for (f, rows) in share.iter_mut().enumerate() {
            for v in rows.iter_mut().flatten() {
                *v /= runs[f].max(1) as f64;
            }
        }
        share
    }

    /// Pooled frequency of each choice of `method` over all its episodes
    /// and decisions (what a context-free baseline draws from).
    pub fn choice_frequencies(&self, method: usize) -> Vec<f64> {
        pooled_frequencies(self.results, method, self.choice_labels(method).len())
    }

    fn write_choice_tables(&self, dir: &Path) -> Result<(), EvalError> {
        let mut c = String::from("method,field,run,sample,action\n");
        let mut a = String::from("method,field,sample,action,share\n");
        let mut first = String::from("method,action,share_first_decision,share_all_decisions\n");
        for (m, method) in self.methods.iter().enumerate() {
            let labels = self.choice_labels(m);
            if labels.is_empty() {
                continue;
            }
            for r in self.results.iter().filter(|r| r.method == m) {
                for (d, &k) in r.choices.iter().enumerate() {
                    let _ = writeln!(
                        c,
                        "{},{},{},{},{}",
                        method.name,
                        self.field_ids[r.field],
                        r.run,
                        self.seeds + 1 + d,
                        labels.get(k).map_or("?", |s| s.as_str())
                    );
                }
            }
            let shares = self.choice_shares(m);
            for (f, rows) in shares.iter().enumerate() {
                for (d, row) in rows.iter().enumerate() {
                    for (k, v) in row.iter().enumerate() {
                        let _ = writeln!(
                            a,
                            "{},{},{},{},{v}",
                            method.name,
                            self.field_ids[f],
                            self.seeds + 1 + d,
                            labels[k]
                        );
                    }
                }
            }
            let pooled = self.choice_frequencies(m);
            for (k, label) in labels.iter().enumerate() {
                let at_first = mean(
                    &shares
                        .iter()
                        .filter_map(|rows| rows.first().map(|r| r[k]))
                        .collect::<Vec<_>>(),
                );
                let _ = writeln!(first, "{},{label},{at_first},{}", method.name, pooled[k]);
            }
        }
        write(dir, "choices.csv", &c)?;
        write(dir, "actions.csv", &a)?;
        write(dir, "first_decision.csv", &first)
    }

    /// Writes every table into `dir`.
    pub fn write_tables(&self, dir: &Path) -> Result<(), EvalError> {
        self.write_choice_tables(dir)?;
        self.write_steps(dir)?;
        let refs: Vec<String> = self
            .references
            .iter()
            .map(|&r| self.methods[r].name.clone())
            .collect();
        self.write_summary(dir, &refs)?;
        self.write_curves(dir, &refs)?;
        self.write_planner_tables(dir)?;
        self.write_calibration(dir)?;
        self.write_motes(dir, &refs)
    }

    /// Per method, the scores at the held-out sensors, then the floor
    /// (`None` without held-out sensors, or when an episode did not keep
    /// its score).
    pub fn motes(&self) -> Option<Vec<MoteRow>> {
        let floor = self.floor.as_ref()?;
        let (m, f) = (self.methods.len(), self.field_ids.len());
        let mut sum = vec![vec![0.0; f]; m];
        let mut count = vec![vec![0usize; f]; m];
        for r in self.results {
            sum[r.method][r.field] += r.mote_rmse?;
            count[r.method][r.field] += 1;
        }
        let per_field: Vec<Vec<f64>> = sum
            .iter()
            .zip(&count)
            .map(|(s, c)| s.iter().zip(c).map(|(a, &k)| a / k.max(1) as f64).collect())
            .collect();
        let grid = self.per_field(self.budget).rmse;
        let se = |v: &[f64]| sample_std(v) / (v.len().max(1) as f64).sqrt();
        let mut rows: Vec<MoteRow> = self
            .methods
            .iter()
            .enumerate()
            .map(|(i, meth)| MoteRow {
                method: meth.name.clone(),
                fields: f,
                rmse_mean: mean(&grid[i]),
                rmse_se: se(&grid[i]),
                mote_rmse_mean: mean(&per_field[i]),
                mote_rmse_se: se(&per_field[i]),
                p: self
                    .references
                    .iter()
                    .map(|&r| {
                        (
                            self.methods[r].name.clone(),
                            p_value(&per_field[i], &per_field[r], self.test),
                        )
                    })
                    .collect(),
            })
            .collect();
        rows.push(MoteRow {
            method: FLOOR.to_string(),
            fields: f,
            rmse_mean: 0.0,
            rmse_se: 0.0,
            mote_rmse_mean: mean(floor),
            mote_rmse_se: se(floor),
            p: Vec::new(),
        });
        Some(rows)
    }

    /// `motes.csv`, `motes.md` and `motes_episodes.csv` (each episode's
    /// score; only with held-out sensors): grid RMSE
    /// and RMSE at the held-out readings per method, with their standard
    /// errors, the p-values of the latter against the references, and the
    /// floor's row.
    fn write_motes(&self, dir: &Path, refs: &[String]) -> Result<(), EvalError> {
        let Some(rows) = self.motes() else {
            return Ok(());
        };
        let mut head: Vec<String> = [
            "method",
            "fields",
            "rmse_mean",
            "rmse_se",
            "mote_rmse_mean",
            "mote_rmse_se",
        ]
        .into_iter()
        .map(String::from)
        .collect();
        head.extend(refs.iter().map(|r| format!("p_mote_rmse_vs_{r}")));
        let mut csv = head.join(",") + "\n";
        let mut md = format!(
            "| {} |\n|{}\n",
            head.join(" | "),
            " --- |".repeat(head.len())
        );
        for r in &rows {
            // The floor has no p-values: empty cells.
            let p = |fmt: fn(f64) -> String| -> Vec<String> {
                if r.p.is_empty() {
                    vec![String::new(); refs.len()]
                } else {
                    r.p.iter().map(|(_, v)| fmt(*v)).collect()
                }
            };
            let (name, fields) = (r.method.clone(), r.fields.to_string());
            let values = [r.rmse_mean, r.rmse_se, r.mote_rmse_mean, r.mote_rmse_se];
            let mut raw = vec![name.clone(), fields.clone()];
            raw.extend(values.iter().map(f64::to_string));
            raw.extend(p(|v| v.to_string()));
            let _ = writeln!(csv, "{}", raw.join(","));
            let mut cells = vec![name, fields];
            cells.extend(values.iter().map(|v| format!("{v:.4}")));
            cells.extend(p(|v| format!("{v:.3}")));
            let _ = writeln!(md, "| {} |", cells.join(" | "));
        }
        write(dir, "motes.csv", &csv)?;
        write(dir, "motes.md", &md)?;
        // Per episode, for paired comparisons across evaluations (`ipp
        // compare`).
        let mut ep = String::from("method,field,run,mote_rmse\n");
        for r in self.results {
            if let Some(v) = r.mote_rmse {
                let name = &self.methods[r.method].name;
                let _ = writeln!(ep, "{name},{},{},{v}", self.field_ids[r.field], r.run);
            }
        }
        write(dir, "motes_episodes.csv", &ep)
    }

    /// Per method, its calibration pooled over its episodes ([`None`] when
    /// an episode did not keep it: results read back from shards).
    pub fn calibration(&self) -> Option<Vec<CalibrationRow>> {
        let mut pooled = vec![(0usize, Calibration::default()); self.methods.len()];
        for r in self.results {
            let c = r.calibration.as_ref()?;
            pooled[r.method].0 += 1;
            pooled[r.method].1.merge(c);
        }
        Some(
            self.methods
                .iter()
                .zip(&pooled)
                .map(|(m, (e, c))| CalibrationRow::of(&m.name, *e, c))
                .collect(),
        )
    }

    /// `calibration.csv` and `calibration.md` (when every episode kept its
    /// calibration).
    fn write_calibration(&self, dir: &Path) -> Result<(), EvalError> {
        let Some(rows) = self.calibration() else {
            return Ok(());
        };
        let mut csv =
            String::from("method,episodes,cells,z2_mean,z2_median,coverage90,corr_sd_error\n");
        let mut md = String::from(
            "| method | episodes | cells | mean z^2 (calibrated: 1) | median z^2 (0.455) | 90% coverage (0.90) | corr(sd, abs error) |\n| --- | --- | --- | --- | --- | --- | --- |\n",
        );
        for r in &rows {
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{}",
                r.method,
                r.episodes,
                r.cells,
                r.z2_mean,
                r.z2_median,
                r.coverage90,
                r.corr_sd_error
            );
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                r.method,
                r.episodes,
                r.cells,
                r.z2_mean,
                r.z2_median,
                r.coverage90,
                r.corr_sd_error
            );
        }
        write(dir, "calibration.csv", &csv)?;
        write(dir, "calibration.md", &md)
    }

    /// `steps.csv`: every record of every episode.
    fn write_steps(&self, dir: &Path) -> Result<(), EvalError> {
        let mut s = String::from("method,field,run,step,x,y,rmse,distance\n");
        for r in self.results {
            for rec in &r.records {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{},{}",
                    self.methods[r.method].name,
                    self.field_ids[r.field],
                    r.run,
                    rec.step,
                    rec.cell.0,
                    rec.cell.1,
                    rec.rmse,
                    rec.distance
                );
            }
        }
        write(dir, "steps.csv", &s)
    }

    /// `summary.csv` and `summary.md`: per method, the means, sds and p
    /// against each reference (named `refs`).
    fn write_summary(&self, dir: &Path, refs: &[String]) -> Result<(), EvalError> {
        let rows = self.summary();
        let mut head = vec![
            "method",
            "fields",
            "runs",
            "rmse_mean",
            "rmse_std",
            "distance_mean",
            "distance_std",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        for r in refs {
            head.push(format!("p_rmse_vs_{r}"));
            head.push(format!("p_distance_vs_{r}"));
        }
        // Bounds (oracles that read the truth): a last CSV column, and the
        // name marked in the Markdown table.
        // Only an evaluation with bounds gets the column, so tables without
        // oracles keep their format.
        let any_bound = rows.iter().any(|r| r.bound);
        let mut csv = head.join(",") + if any_bound { ",bound\n" } else { "\n" };
        let mut md = format!(
            "| {} |\n|{}\n",
            head.join(" | "),
            " --- |".repeat(head.len())
        );
        for row in &rows {
            let mut cells = vec![
                if row.bound {
                    format!("{} (bound: reads the truth)", row.method)
                } else {
                    row.method.clone()
                },
                row.fields.to_string(),
                row.runs.to_string(),
                format!("{:.4}", row.rmse_mean),
                format!("{:.4}", row.rmse_std),
                format!("{:.2}", row.distance_mean),
                format!("{:.2}", row.distance_std),
            ];
            let mut raw = vec![
                row.method.clone(),
                row.fields.to_string(),
                row.runs.to_string(),
                row.rmse_mean.to_string(),
                row.rmse_std.to_string(),
                row.distance_mean.to_string(),
                row.distance_std.to_string(),
            ];
            for PValues {
                rmse: pr,
                distance: pd,
                ..
            } in &row.p
            {
                cells.push(format!("{pr:.3}"));
                cells.push(format!("{pd:.3}"));
                raw.push(pr.to_string());
                raw.push(pd.to_string());
            }
            if any_bound {
                raw.push(row.bound.to_string());
            }
            csv += &(raw.join(",") + "\n");
            md += &format!("| {} |\n", cells.join(" | "));
        }
        write(dir, "summary.csv", &csv)?;
        write(dir, "summary.md", &md)
    }

    /// `curves.csv`: per method and sample count, the means and p against
    /// each reference (named `refs`).
    fn write_curves(&self, dir: &Path, refs: &[String]) -> Result<(), EvalError> {
        let mut c = String::from("method,samples,rmse_mean,distance_mean");
        for r in refs {
            let _ = write!(c, ",p_rmse_vs_{r},p_distance_vs_{r}");
        }
        c.push('\n');
        for step in self.seeds.max(1)..=self.budget {
            let PerField {
                rmse,
                distance: dist,
            } = self.per_field(step);
            for (i, m) in self.methods.iter().enumerate() {
                let _ = write!(
                    c,
                    "{},{},{},{}",
                    m.name,
                    step,
                    mean(&rmse[i]),
                    mean(&dist[i])
                );
                for &r in &self.references {
                    let _ = write!(
                        c,
                        ",{},{}",
                        p_value(&rmse[i], &rmse[r], self.test),
                        p_value(&dist[i], &dist[r], self.test)
                    );
                }
                c.push('\n');
            }
        }
        write(dir, "curves.csv", &c)
    }

    /// `ls_wins.csv` and `gstsp.csv`: the LS and GS-TSP diagnostics.
    fn write_planner_tables(&self, dir: &Path) -> Result<(), EvalError> {
        // ls_wins.csv
        let mut w = String::from("method,fields,wins_vs_GS\n");
        for LsWins { method, wins } in self.ls_wins().unwrap_or_default() {
            let _ = writeln!(w, "{method},{},{wins}", self.field_ids.len());
        }
        write(dir, "ls_wins.csv", &w)?;
        // gstsp.csv
        let mut g = String::from(
            "method,planned_visits,mean_visits_from_random_set,mean_rank_percentile\n",
        );
        for d in self.gstsp() {
            let _ = writeln!(
                g,
                "{},{},{},{}",
                d.method, d.planned_visits, d.random_visits, d.kv_rank_percentile
            );
        }
        write(dir, "gstsp.csv", &g)
    }
}

/// Pooled frequency of each of `n` choices of `method` over its episodes.
pub fn pooled_frequencies(results: &[EpisodeResult], method: usize, n: usize) -> Vec<f64> {
    let mut counts = vec![0.0; n];
    for r in results.iter().filter(|r| r.method == method) {
        for &k in &r.choices {
            if k < n {
                counts[k] += 1.0;
            }
        }
    }
    let total: f64 = counts.iter().sum();
    counts.iter().map(|c| c / total.max(1.0)).collect()
}

/// Writes `name` in `dir` atomically and durably ([`ipp_atomic::write`]).
pub fn write(dir: &Path, name: &str, text: &str) -> Result<(), EvalError> {
    ipp_atomic::write(&dir.join(name), text.as_bytes()).map_err(|e| EvalError::Io {
        path: e.path,
        source: e.source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pooled statistics by hand: z^2 of 0.25, 1, 4 and 9 (errors 0.5, 1,
    /// 2, 3 at sd 1) in two episodes.
    #[test]
    fn calibration_rows_pool_their_cells() {
        let cell = |e: f64, sd: f64| {
            let mut c = Calibration::default();
            let z2 = e * e / (sd * sd);
            c.z2.push(z2 as f32);
            c.z2_sum = z2;
            c.inside90 = usize::from(z2 <= crate::Z90 * crate::Z90);
            c.sums = [1.0, sd, e, sd * sd, e * e, sd * e];
            c
        };
        let mut a = cell(0.5, 1.0);
        a.merge(&cell(3.0, 1.0));
        let mut b = cell(1.0, 1.0);
        b.merge(&cell(2.0, 2.0));
        a.merge(&b);
        let r = CalibrationRow::of("M", 2, &a);
        assert_eq!((r.episodes, r.cells), (2, 4));
        // z^2: 0.25, 9, 1, 1.
        assert!((r.z2_mean - (0.25 + 9.0 + 1.0 + 1.0) / 4.0).abs() < 1e-12);
        assert!((r.z2_median - 1.0).abs() < 1e-12);
        assert!((r.coverage90 - 0.75).abs() < 1e-12);
        // sd (1, 1, 1, 2) against |e| (0.5, 3, 1, 2): Pearson by hand.
        let (x, y) = ([1.0, 1.0, 1.0, 2.0], [0.5, 3.0, 1.0, 2.0]);
        let (mx, my) = (1.25, 1.625);
        let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
        let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
        let syy: f64 = y.iter().map(|b| (b - my) * (b - my)).sum();
        assert!((r.corr_sd_error - sxy / (sxx * syy).sqrt()).abs() < 1e-12);
    }
}
