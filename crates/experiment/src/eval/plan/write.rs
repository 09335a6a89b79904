//! Writing a finished evaluation: the tables, the figures, the headroom
//! and CF reports, all swapped in as one folder.

use std::path::{Path, PathBuf};

use ipp_eval::report::Report;
use ipp_eval::{EpisodeResult, Method, MethodKind};

use super::super::cf::CfReport;
use super::{EvalPlan, Role, check_results_folder, file_stem};
use crate::error::{ExperimentError, Result};

/// A finished evaluation: the methods (in config order) and every episode.
pub struct Evaluation<'p> {
    pub(super) plan: &'p EvalPlan,
    /// The methods, in config order (CF baselines built).
    pub methods: Vec<Method>,
    /// Every (method, field, run) episode, in that order.
    pub results: Vec<EpisodeResult>,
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
            floor: plan.floor(),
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
        for (note, file) in [
            (&self.plan.prior_note, "prior.json"),
            (&self.plan.belief_note, "belief.json"),
        ] {
            if let Some(note) = note {
                let bytes = serde_json::to_vec_pretty(note)
                    .map_err(|e| ExperimentError::Input(e.to_string()))?;
                ipp_atomic::write(&out.join(file), &bytes)
                    .map_err(|e| ExperimentError::Input(e.to_string()))?;
            }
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
            let rows = super::super::headroom::rows(
                &report,
                &self.plan.roles,
                reference,
                &frontier,
                &groups,
            );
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
            super::super::headroom::write(out, &rows, &h.reference, &hidden)?;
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
    fn figure1(&self, f1: &super::super::Figure1Config, path: &Path) -> Result<()> {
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
