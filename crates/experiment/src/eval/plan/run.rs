//! Running a plan's episodes: phase 1 (every method but the CF
//! baselines), phase 2 (each CF baseline built from its policy's pooled
//! action frequencies), and the single episodes the figures draw.

use ipp_eval::{EpisodeResult, Fields, Method};
use ipp_planners::Episode;
use rand::{SeedableRng, rngs::StdRng};

use super::{EvalPlan, Evaluation, Role};
use crate::error::{ExperimentError, Result};

impl EvalPlan {
    pub(super) fn truths(&self) -> Vec<&[f64]> {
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
            let selector = ipp_planners::ContextFree::new(actions, &freq).map_err(|e| {
                ExperimentError::input(&self.path, format!("method {:?}: {e}", self.names[i]))
            })?;
            phase2.push(Method {
                name: self.names[i].clone(),
                kind: super::methods::custom(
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

    pub(super) fn fields<'a>(&'a self, truths: &'a [&'a [f64]]) -> Fields<'a> {
        Fields {
            ids: &self.ids,
            truths,
            motes: self.motes.as_ref().map(|m| ipp_eval::Motes {
                positions: &m.positions,
                readings: &m.readings,
            }),
        }
    }

    /// Per field, the truth grid read at the held-out sensors (as every
    /// map is) against their readings: the floor of the mote RMSE.
    pub(super) fn floor(&self) -> Option<Vec<f64>> {
        let m = self.motes.as_ref()?;
        let motes = ipp_eval::Motes {
            positions: &m.positions,
            readings: &m.readings,
        };
        let (nx, ny) = (self.dataset.nx(), self.dataset.ny());
        Some(
            self.ids
                .iter()
                .enumerate()
                .map(|(f, &k)| motes.rmse(self.dataset.field(k).unwrap_or_default(), nx, ny, f))
                .collect(),
        )
    }

    /// Run 0 of `method` on dataset instance `field`, with `observe` seeing
    /// the episode after the seeds and after every sample; the planner's
    /// choices at the end.
    pub(super) fn figure_episode(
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
            &episode,
            planner.as_mut(),
            &mut rng,
            observe,
        )?;
        Ok((records, planner.choices().to_vec()))
    }
}
