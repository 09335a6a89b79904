//! `ipp bench belief`: how well each belief's uncertainty matches its
//! error on a dataset's test fields (the belief issue's first table).
//!
//! Per test field, `designs` random designs of the paper's three seeds
//! plus 12 random cells (15 readings); each belief maps the field from
//! them: ordinary kriging (the spherical model fitted as PyKrige fits it,
//! what every planner steers by today), the drift prior (the training
//! fields' mean map and first P principal components as external drift)
//! and the learned Gaussian process (`ipp_geostat::LearnedGp`, its settings
//! chosen on held-back training fields, [`LearnedGp::select`]). Reported:
//! the final RMSE over every cell (mean over fields and its SE), and, pooled
//! over the unread cells of every episode, `z^2 = error^2 / variance`
//! (mean and median: 1 and 0.455 when calibrated), the share inside the
//! 90% interval and the correlation of the predicted sd with the absolute
//! error.

use std::path::Path;

use ipp_fields::split::SplitKind;
use ipp_geostat::{LearnedGp, LearnedOptions, Selection};
use ipp_planners::{Cell, Episode, EpisodeConfig, VisitOrigin};
use rand::rngs::StdRng;
use rand::{SeedableRng, seq::SliceRandom};

use crate::error::{ExperimentError, Result, as_input};

/// What one belief's maps came to.
#[derive(Default)]
struct Tally {
    /// Per field, the mean over its designs of the final RMSE.
    rmse: Vec<f64>,
    /// Pooled over unread cells: z^2, and (sd, |error|).
    z2: Vec<f64>,
    sd_err: Vec<(f64, f64)>,
}

impl Tally {
    fn add(&mut self, truth: &[f64], mean: &[f64], var: &[f64], read: &[usize]) -> f64 {
        let n = truth.len();
        let se: f64 = truth.iter().zip(mean).map(|(t, m)| (t - m).powi(2)).sum();
        for i in (0..n).filter(|i| !read.contains(i)) {
            let e = truth[i] - mean[i];
            let v = var[i].max(1e-300);
            self.z2.push(e * e / v);
            self.sd_err.push((v.sqrt(), e.abs()));
        }
        (se / n as f64).sqrt()
    }

    fn row(&self, name: &str) -> (String, serde_json::Value) {
        let f = self.rmse.len() as f64;
        let rmse = self.rmse.iter().sum::<f64>() / f;
        let sd =
            (self.rmse.iter().map(|r| (r - rmse).powi(2)).sum::<f64>() / (f - 1.0).max(1.0)).sqrt();
        let se = sd / f.sqrt();
        let mut z2 = self.z2.clone();
        z2.sort_by(f64::total_cmp);
        // NaN where no cell was left unread (a grid of 15 cells).
        let mean_z2 = z2.iter().sum::<f64>() / z2.len() as f64;
        let median = z2.get(z2.len() / 2).copied().unwrap_or(f64::NAN);
        let cover = z2.iter().filter(|&&z| z <= 1.6449f64.powi(2)).count() as f64 / z2.len() as f64;
        let corr = pearson(&self.sd_err);
        (
            format!(
                "| {name} | {rmse:.3} ({se:.3}) | {mean_z2:.2} | {median:.3} | {cover:.2} | {corr:.2} |"
            ),
            serde_json::json!({"belief": name, "rmse": rmse, "rmse_se": se, "z2_mean": mean_z2,
                "z2_median": median, "coverage90": cover, "corr_sd_error": corr}),
        )
    }
}

fn pearson(p: &[(f64, f64)]) -> f64 {
    let n = p.len() as f64;
    let (mx, my) = (
        p.iter().map(|q| q.0).sum::<f64>() / n,
        p.iter().map(|q| q.1).sum::<f64>() / n,
    );
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in p {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx).powi(2);
        syy += (y - my).powi(2);
    }
    sxy / (sxx * syy).sqrt().max(1e-300)
}

/// `ipp bench belief`: the calibration table of the ordinary, drift
/// (`components` principal components) and learned beliefs on the test
/// fields of `split` (`random` or `blocked`; `None`: the dataset's default), `designs` random designs per field from `seed`.
pub fn belief(
    dataset: &Path,
    split: Option<&str>,
    components: usize,
    designs: usize,
    all_random: bool,
    seed: u64,
) -> Result<Vec<String>> {
    let split = split
        .map(str::parse::<SplitKind>)
        .transpose()
        .map_err(|e| ExperimentError::Input(format!("--split: {e}")))?;
    if !(1..=100).contains(&designs) {
        return Err(ExperimentError::Input(format!(
            "--designs {designs}: expected 1 to 100"
        )));
    }
    let (ds, meta) = ipp_fields::Dataset::load(dataset).map_err(as_input)?;
    let (train, test) = meta.split_ids(split);
    let (nx, ny) = (ds.nx(), ds.ny());
    let fields =
        |ids: &[usize]| -> Vec<&[f64]> { ids.iter().filter_map(|&k| ds.field(k)).collect() };
    let (train_f, test_f) = (fields(train), fields(test));
    let locations = ipp_planners::grid_locations(nx, ny);
    let seeds = EpisodeConfig::default().seeds;
    let start: Vec<usize> = if all_random {
        Vec::new()
    } else {
        seeds.iter().map(|&(x, y)| y * nx + x).collect()
    };
    let (gp, learned) = Learned::choose(&train_f, &locations, &start, seed)?;
    let prior = std::sync::Arc::new(
        crate::eval::PriorConfig { components }
            .learn(&train_f)
            .map_err(ExperimentError::Input)?,
    );
    let ordinary = EpisodeConfig {
        budget: 15,
        ..EpisodeConfig::default()
    }
    .check(nx, ny)?;
    let mut tallies: [Tally; 3] = Default::default();
    for (&k, truth) in test.iter().zip(&test_f) {
        let mut per = [0.0; 3];
        for d in 0..designs {
            let stream = ipp_planners::stream_seed(seed, "belief design", k, d);
            let cells = random_design(&ordinary, (nx, ny), all_random, stream);
            let rmse = map_design(truth, &cells, (nx, ny), &prior, &gp, &mut tallies)?;
            for (p, r) in per.iter_mut().zip(rmse) {
                *p += r;
            }
        }
        for (t, p) in tallies.iter_mut().zip(per) {
            t.rmse.push(p / designs as f64);
        }
    }
    let what = format!(
        "{} test fields of {} ({} split), {designs} random design(s) of {} each",
        test.len(),
        dataset.display(),
        split.map_or("default", SplitKind::name),
        if all_random {
            "15 random cells"
        } else {
            "the 3 seeds + 12 random cells"
        },
    );
    Ok(table(&what, &learned, components, &tallies))
}

/// The lines of `ipp bench belief`: what was measured, the learned
/// model's choice, a Markdown row per belief, and the rows as JSON.
fn table(what: &str, learned: &Learned, components: usize, tallies: &[Tally; 3]) -> Vec<String> {
    let names = [
        "ordinary kriging (fitted spherical)".to_string(),
        format!("drift prior, mean + {components} PC"),
        "learned GP".to_string(),
    ];
    let mut out = vec![
        format!(
            "{what}; learned GP settings chosen on {} held-back training fields from {} candidates by {}: psill {:.4}, range {}, nugget {:.5} (held-back score {:.4}; worst candidate {:.4})",
            learned.selection.held_back,
            learned.candidates,
            learned.selection.criterion.name(),
            learned.chosen.psill,
            learned.chosen.range,
            learned.chosen.nugget,
            learned.scores.iter().copied().fold(f64::INFINITY, f64::min),
            learned.scores.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ),
        "| belief | RMSE (SE) | mean z^2 (calibrated: 1) | median z^2 (0.455) | 90% coverage | corr(sd, abs error) |".into(),
        "| --- | --- | --- | --- | --- | --- |".into(),
    ];
    let mut json = Vec::new();
    for (t, name) in tallies.iter().zip(&names) {
        let (line, j) = t.row(name);
        out.push(line);
        json.push(j);
    }
    out.push(serde_json::Value::Array(json).to_string());
    out
}

/// The learned model's settings as chosen, and how.
struct Learned {
    chosen: LearnedOptions,
    scores: Vec<f64>,
    selection: Selection,
    candidates: usize,
}

impl Learned {
    /// The model [`LearnedGp::learn`] makes of the training fields (its
    /// documented default choice, its designs from `start`, drawn from
    /// `seed`), and how it chose.
    fn choose(
        train: &[&[f64]],
        locations: &[(f64, f64)],
        start: &[usize],
        seed: u64,
    ) -> Result<(LearnedGp, Learned)> {
        let mut rng = StdRng::seed_from_u64(seed);
        let (gp, choice) = LearnedGp::learn(train, locations, start, &mut rng)?;
        let learned = Learned {
            chosen: *gp.options(),
            scores: choice.scores,
            selection: choice.selection,
            candidates: choice.candidates.len(),
        };
        Ok((gp, learned))
    }
}

/// Maps `truth` from the readings at `cells` with each belief (ordinary
/// kriging and the drift `prior` through an episode whose seeds are the
/// first three cells; the learned `gp`), tallied; gives each one's RMSE.
fn map_design(
    truth: &[f64],
    cells: &[Cell],
    (nx, ny): (usize, usize),
    prior: &ipp_planners::SharedPrior,
    gp: &LearnedGp,
    tallies: &mut [Tally; 3],
) -> Result<[f64; 3]> {
    let read: Vec<usize> = cells.iter().map(|&(x, y)| y * nx + x).collect();
    let base = EpisodeConfig {
        budget: cells.len(),
        seeds: cells[..3].to_vec(),
        ..EpisodeConfig::default()
    }
    .check(nx, ny)?;
    let mut rmse = [0.0; 3];
    for (b, prior) in [None, Some(prior)].into_iter().enumerate() {
        let cfg = match prior {
            Some(p) => base.clone().with_prior(p.clone())?,
            None => base.clone(),
        };
        let mut ep = Episode::new(truth, &cfg)?;
        for &c in &cells[3..] {
            ep.sample(c, VisitOrigin::Planned)?;
        }
        rmse[b] = tallies[b].add(truth, ep.mean(), ep.variance(), &read);
    }
    let mut belief = gp.belief();
    for &j in &read {
        belief.sample(j, truth[j])?;
    }
    rmse[2] = tallies[2].add(truth, &belief.mean(), &belief.variance(), &read);
    Ok(rmse)
}

/// The paper's seeds (or, `all_random`, none), then distinct random other
/// cells from `seed` up to the budget.
fn random_design(
    episode: &ipp_planners::CheckedEpisode,
    (nx, ny): (usize, usize),
    all_random: bool,
    seed: u64,
) -> Vec<Cell> {
    let mut cells = if all_random {
        Vec::new()
    } else {
        episode.seeds.clone()
    };
    let mut rest: Vec<Cell> = (0..nx * ny)
        .map(|k| (k % nx, k / nx))
        .filter(|c| !cells.contains(c))
        .collect();
    rest.shuffle(&mut StdRng::seed_from_u64(seed));
    cells.extend_from_slice(&rest[..episode.budget - cells.len()]);
    cells
}

/// `ipp bench design`: on a dataset's `split`, the learned belief's build
/// from the training fields (settings chosen by [`LearnedGp::learn`];
/// `storage` `dense` or `low-rank`, default by the grid's size), one
/// design's plan from the paper's seeds (greedy, then the local search;
/// no plan cached) and the episode that visits it (its final map), each
/// timed on the calling thread: the first plan (which also makes the
/// model's one-off products) and the best of `reps`, with the design's
/// RMSE on the first test field and the peak resident memory since its run began (Linux; what an earlier dataset's run still holds included).
/// Lines: what, then a JSON line.
pub fn design(
    dataset: &Path,
    split: Option<&str>,
    storage: Option<&str>,
    reps: usize,
) -> Result<Vec<String>> {
    use ipp_planners::{BeliefConfig, LearnedConfig};
    let storage = storage
        .map(|s| {
            ipp_geostat::Storage::from_name(s).ok_or_else(|| {
                ExperimentError::Input(format!("--storage {s}: expected dense or low-rank"))
            })
        })
        .transpose()?;
    let split = split
        .map(str::parse::<SplitKind>)
        .transpose()
        .map_err(|e| ExperimentError::Input(format!("--split: {e}")))?;
    if !(1..=100).contains(&reps) {
        return Err(ExperimentError::Input(format!(
            "--reps {reps}: expected 1 to 100"
        )));
    }
    reset_peak_resident();
    let (ds, meta) = ipp_fields::Dataset::load(dataset).map_err(as_input)?;
    let (train, test) = meta.split_ids(split);
    let (nx, ny) = (ds.nx(), ds.ny());
    let train_f: Vec<&[f64]> = train.iter().filter_map(|&k| ds.field(k)).collect();
    let truth = test
        .first()
        .and_then(|&k| ds.field(k))
        .ok_or_else(|| ExperimentError::Input("the split has no test field".into()))?;
    let seeds = EpisodeConfig::default().seeds;
    let t = std::time::Instant::now();
    let learned = LearnedConfig {
        storage,
        ..LearnedConfig::default()
    };
    let built = BeliefConfig::Learned(learned).build(&train_f, nx, ny, &seeds, 0)?;
    let build_s = t.elapsed().as_secs_f64();
    let storage = match &built.model {
        ipp_planners::BeliefModel::Learned(gp) => gp.storage(),
        _ => learned.storage_for(nx * ny),
    };
    let cfg = EpisodeConfig::default()
        .check(nx, ny)?
        .with_belief(built.model)?;
    let (first_plan_s, plan_s, map_s, rec) = time_design(truth, &cfg, reps)?;
    let peak_mb = peak_resident_mb();
    let storage_name = storage.name();
    Ok(vec![
        format!(
            "{}: {nx} x {ny} cells, {} training fields, {storage_name} storage; learned belief built in {build_s:.2} s; one design (greedy + local search, from the seeds) planned in {first_plan_s:.3} s the first time, {plan_s:.3} s at best, its episode's maps in {map_s:.3} s (best of {reps}, one thread); peak memory {}; on test field {}: RMSE {:.4} at {:.1} cells",
            dataset.display(),
            train_f.len(),
            peak_mb.map_or("unknown".to_string(), |m| format!("{m:.0} MB")),
            test[0],
            rec.rmse,
            rec.distance
        ),
        serde_json::json!({"nx": nx, "ny": ny, "training_fields": train_f.len(), "storage": storage_name,
            "build_s": build_s, "first_plan_s": first_plan_s, "plan_s": plan_s, "map_s": map_s,
            "peak_rss_mb": peak_mb, "rmse": rec.rmse, "distance": rec.distance})
        .to_string(),
    ])
}

/// `reps` times: one design planned on `cfg` from its seeds, then its
/// episode on `truth`; the first plan's time, the best plan's, the best
/// episode's, and the last episode's final record.
fn time_design(
    truth: &[f64],
    cfg: &ipp_planners::CheckedEpisode,
    reps: usize,
) -> Result<(f64, f64, f64, ipp_planners::StepRecord)> {
    use ipp_planners::{Design, Planner};
    let (mut plan_s, mut map_s) = (f64::INFINITY, f64::INFINITY);
    let mut first_plan_s = None;
    let mut last = None;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        let ep = Episode::new(truth, cfg)?;
        let mut d = Design::new(0.0, None, true)?;
        d.reset(&ep, &mut StdRng::seed_from_u64(0))?;
        let took = t.elapsed().as_secs_f64();
        first_plan_s.get_or_insert(took);
        plan_s = plan_s.min(took);
        let t = std::time::Instant::now();
        let mut ep = ep;
        for &c in d.plan() {
            ep.sample(c, VisitOrigin::Planned)?;
        }
        map_s = map_s.min(t.elapsed().as_secs_f64());
        last = ep.records().last().copied();
    }
    let rec = last.ok_or_else(|| ExperimentError::Input("no episode ran".into()))?;
    Ok((first_plan_s.unwrap_or(plan_s), plan_s, map_s, rec))
}

/// Resets the process's peak resident memory to what it holds now (Linux:
/// `5` into `/proc/self/clear_refs`; elsewhere nothing), so that
/// [`peak_resident_mb`] tells the peak of what follows.
fn reset_peak_resident() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The process's peak resident memory in MB (`VmHWM`; `None` where
/// `/proc` does not tell).
fn peak_resident_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
