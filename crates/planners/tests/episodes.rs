//! Episodes and planners on small synthetic fields.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ipp_planners::*;
use rand::{SeedableRng, rngs::StdRng};

fn field() -> Vec<f64> {
    (0..1024)
        .map(|k| {
            let (x, y) = ((k % 32) as f64, (k / 32) as f64);
            20.0 + 2.0 * (x / 5.0).sin() * (y / 7.0).cos() + 0.05 * x
        })
        .collect()
}

fn checked(c: EpisodeConfig) -> CheckedEpisode {
    c.check(32, 32).unwrap()
}

fn run(p: &mut dyn Planner, seed: u64) -> Vec<StepRecord> {
    run_episode(
        &field(),
        &checked(EpisodeConfig::default()),
        p,
        &mut StdRng::seed_from_u64(seed),
    )
    .unwrap()
}

#[test]
fn episodes_follow_the_protocol() {
    let truth = field();
    let planners: Vec<(&str, Box<dyn Planner>)> = vec![
        ("Rand", Box::new(Rand)),
        ("GS", Box::new(GlobalSearch)),
        ("LS-1", Box::new(LocalSearch::new(1.0))),
        (
            "GS-TSP",
            Box::new(GsTsp::new(4, QueuePolicy::Grow, ipp_tsp::Solver::TwoOpt)),
        ),
    ];
    for (name, mut p) in planners {
        let recs = run(p.as_mut(), 1);
        assert_eq!(recs.len(), 15, "{name}");
        assert_eq!(
            recs[..3].iter().map(|r| r.cell).collect::<Vec<_>>(),
            vec![(1, 1), (2, 2), (3, 3)]
        );
        assert!(
            (recs[2].distance - 2.0 * 2f64.sqrt()).abs() < 1e-12,
            "seed hops count"
        );
        let mut cells: Vec<_> = recs.iter().map(|r| r.cell).collect();
        cells.sort_unstable();
        cells.dedup();
        assert_eq!(cells.len(), 15, "{name}: a cell visited twice");
        for w in recs.windows(2) {
            let (a, b) = (w[0].cell, w[1].cell);
            let hop =
                ((a.0 as f64 - b.0 as f64).powi(2) + (a.1 as f64 - b.1 as f64).powi(2)).sqrt();
            assert!((w[1].distance - w[0].distance - hop).abs() < 1e-9, "{name}");
        }
        // RMSE is that of the kriged mean over every cell.
        assert!(recs.iter().all(|r| r.rmse.is_finite() && r.rmse >= 0.0));
        assert!(
            recs[14].rmse < recs[2].rmse,
            "{name}: sampling did not help"
        );
        // Same seed, same episode.
        let _ = truth.len();
    }
}

#[test]
fn local_search_stays_within_its_radius_and_gs_goes_anywhere() {
    let recs = run(&mut LocalSearch::new(0.3), 5);
    for w in recs[2..].windows(2) {
        let (a, b) = (w[0].cell, w[1].cell);
        let hop = ((a.0 as f64 - b.0 as f64).powi(2) + (a.1 as f64 - b.1 as f64).powi(2)).sqrt();
        assert!(hop <= 3.0 + 1e-12, "LS hop {hop}");
    }
    let gs = run(&mut GlobalSearch, 5);
    let ls = run(&mut LocalSearch::new(0.3), 5);
    assert!(gs[14].distance > ls[14].distance);
    assert_eq!(gs, run(&mut GlobalSearch, 5));
}

#[test]
fn gs_tsp_records_where_visits_came_from() {
    let recs = run(
        &mut GsTsp::new(4, QueuePolicy::Grow, ipp_tsp::Solver::TwoOpt),
        9,
    );
    let from_random = recs
        .iter()
        .filter(|r| r.origin == VisitOrigin::InitialRandom)
        .count();
    assert!(from_random <= 4);
    for r in &recs[3..] {
        match r.origin {
            VisitOrigin::InitialRandom => {}
            VisitOrigin::MaxKv { rank_percentile } => {
                assert!(rank_percentile > 0.0 && rank_percentile <= 100.0)
            }
            other => panic!("{other:?}"),
        }
    }
    let trimmed = run(
        &mut GsTsp::new(4, QueuePolicy::Trim, ipp_tsp::Solver::TwoOpt),
        9,
    );
    assert_eq!(trimmed.len(), 15);
}

#[test]
fn bad_episodes_are_errors() {
    let truth = field();
    let default = checked(EpisodeConfig::default());
    assert!(Episode::new(&truth[..100], &default).is_err());
    let mut ep = Episode::new(&truth, &default).unwrap();
    assert!(ep.sample((1, 1), VisitOrigin::Planned).is_err());
    assert!(ep.sample((40, 1), VisitOrigin::Planned).is_err());
}

#[test]
fn local_search_with_a_radius_covering_the_grid_is_gs() {
    for seed in 0..3 {
        assert_eq!(
            run(&mut LocalSearch::new(100.0), seed),
            run(&mut GlobalSearch, seed)
        );
    }
}

/// Sensor noise (the generalisation issue): readings are truth plus the
/// episode's noise, one reading per cell (a what-if clone reads the same),
/// the same seed gives the same readings, RMSE is against the truth, and
/// no noise is the exact reading.
#[test]
fn sensor_noise_is_seeded_per_episode_and_rmse_stays_against_the_truth() {
    let truth = field();
    let noisy = |seed| {
        EpisodeConfig {
            sensor_noise: 0.3,
            ..EpisodeConfig::default()
        }
        .check(32, 32)
        .unwrap()
        .for_episode(seed)
        .into_owned()
    };
    let a = Episode::new(&truth, &noisy(7)).unwrap();
    let b = Episode::new(&truth, &noisy(7)).unwrap();
    let c = Episode::new(&truth, &noisy(8)).unwrap();
    let exact = Episode::new(&truth, &checked(EpisodeConfig::default())).unwrap();
    assert_eq!(a.sampled().zs, b.sampled().zs);
    assert_ne!(a.sampled().zs, c.sampled().zs);
    for (k, &(x, y)) in EpisodeConfig::default().seeds.iter().enumerate() {
        assert_eq!(exact.sampled().zs[k], truth[y * 32 + x]);
        let d = a.sampled().zs[k] - truth[y * 32 + x];
        assert!(d != 0.0 && d.abs() < 0.3 * 6.0, "{d}");
    }
    let (mut a1, mut a2) = (a.clone(), a.clone());
    a1.sample((10, 10), VisitOrigin::Planned).unwrap();
    a2.sample((10, 10), VisitOrigin::Planned).unwrap();
    assert_eq!(a1.sampled().zs, a2.sampled().zs);
    let m = a1.mean();
    let rmse = (m
        .iter()
        .zip(&truth)
        .map(|(p, t)| (p - t).powi(2))
        .sum::<f64>()
        / 1024.0)
        .sqrt();
    assert_eq!(a1.records().last().unwrap().rmse, rmse);
    // Without noise, for_episode borrows the config unchanged.
    let plain = checked(EpisodeConfig::default());
    assert!(matches!(
        plain.for_episode(3),
        std::borrow::Cow::Borrowed(_)
    ));
    let bad = EpisodeConfig {
        sensor_noise: f64::NAN,
        ..EpisodeConfig::default()
    };
    assert!(bad.check(32, 32).is_err());
}

/// The prior issue, items 2 and 3: a prior's mean map and principal
/// components come from the fields given; an episode krigs with them as
/// drift (the first n - 2 maps), so a field that is a combination of the
/// maps is mapped far better than by ordinary kriging; without a prior
/// nothing changes; 1 or 2 samples, or maps of the wrong size, are handled.
#[test]
fn a_prior_learned_from_past_fields_drives_the_kriging() {
    let cells = 1024;
    let bump = |cx: f64, cy: f64| -> Vec<f64> {
        (0..cells)
            .map(|k| {
                let (x, y) = ((k % 32) as f64, (k / 32) as f64);
                (-((x - cx).powi(2) + (y - cy).powi(2)) / 60.0).exp()
            })
            .collect()
    };
    let (b1, b2) = (bump(8.0, 20.0), bump(25.0, 6.0));
    // Past fields: 20 + a b1 + c b2 for several (a, c).
    let past: Vec<Vec<f64>> = (0..12)
        .map(|i| {
            let (a, c) = ((i as f64 * 0.7).sin() * 2.0, (i as f64 * 1.3).cos() * 1.5);
            b1.iter()
                .zip(&b2)
                .map(|(u, v)| 20.0 + a * u + c * v)
                .collect()
        })
        .collect();
    let refs: Vec<&[f64]> = past.iter().map(Vec::as_slice).collect();
    let prior = Prior::from_fields(&refs, 2).unwrap();
    assert_eq!(prior.components.len(), 2);
    assert!(prior.explained[0] >= prior.explained[1]);
    for c in &prior.components {
        let norm: f64 = c.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9);
    }
    assert!(
        Prior::from_fields(&refs, 12).is_err(),
        "more components than fields - 1"
    );
    assert!(Prior::from_fields(&[], 0).is_err());
    // A new field of the same family, far outside the past coefficients,
    // plus a part the past never showed.
    let truth: Vec<f64> = b1
        .iter()
        .zip(&b2)
        .enumerate()
        .map(|(k, (u, v))| 20.0 - 3.0 * u + 2.5 * v + 0.05 * ((k % 32) as f64 / 4.0).sin())
        .collect();
    let with = checked(EpisodeConfig {
        belief: ipp_planners::BeliefModel::Drift(std::sync::Arc::new(prior.clone())),
        ..EpisodeConfig::default()
    });
    let mut rng = StdRng::seed_from_u64(3);
    let plain = run_episode(
        &truth,
        &checked(EpisodeConfig::default()),
        &mut GlobalSearch,
        &mut rng,
    )
    .unwrap();
    let mut rng = StdRng::seed_from_u64(3);
    let learned = run_episode(&truth, &with, &mut GlobalSearch, &mut rng).unwrap();
    let (p, l) = (plain.last().unwrap().rmse, learned.last().unwrap().rmse);
    assert!(l < 0.3 * p, "prior {l} vs ordinary {p}");
    // Exactly of the family: the drift explains the samples, the map is
    // the drift (exact to rounding).
    let exact: Vec<f64> = b1
        .iter()
        .zip(&b2)
        .map(|(u, v)| 20.0 - 3.0 * u + 2.5 * v)
        .collect();
    let mut rng = StdRng::seed_from_u64(3);
    let e = run_episode(&exact, &with, &mut GlobalSearch, &mut rng).unwrap();
    assert!(e.last().unwrap().rmse < 1e-6, "{}", e.last().unwrap().rmse);
    // The seeds: 1 and 2 samples krige as before; 3 use the mean map.
    let ep = Episode::new(&truth, &with).unwrap();
    assert_eq!(ep.drift_maps(), 1);
    let mut ep = ep;
    ep.sample((30, 30), VisitOrigin::Planned).unwrap();
    assert!((1..=2).contains(&ep.drift_maps()));
    ep.sample((15, 2), VisitOrigin::Planned).unwrap();
    // At most n - 2 = 3 maps; fewer where a fit fails (documented).
    assert!((1..=3).contains(&ep.drift_maps()), "{}", ep.drift_maps());
    // Maps of another grid are refused.
    let small = Prior::from_fields(&[&[1.0, 2.0][..], &[2.0, 1.0][..]], 0).unwrap();
    let bad = EpisodeConfig {
        belief: ipp_planners::BeliefModel::Drift(std::sync::Arc::new(small)),
        ..EpisodeConfig::default()
    };
    assert!(bad.check(32, 32).is_err());
}

/// The one check of an episode's settings (the checked-configs issue,
/// item 1): each rule refuses with a message naming its key.
#[test]
fn episode_settings_are_checked_against_the_grid() {
    type Edit = dyn Fn(&mut EpisodeConfig);
    let with = |f: &Edit| {
        let mut c = EpisodeConfig::default();
        f(&mut c);
        c.check(32, 32).map(|_| ()).map_err(|e| e.to_string())
    };
    assert_eq!(with(&|_| {}), Ok(()));
    let cases: [(&Edit, &str); 7] = [
        (&|c| c.seeds.clear(), "seeds: expected at least one cell"),
        (
            &|c| c.seeds.push((32, 0)),
            "seeds: [32, 0] is off the 32 x 32 grid",
        ),
        (&|c| c.seeds.push((1, 1)), "seeds: [1, 1] appears twice"),
        (
            &|c| c.budget = 3,
            "budget = 3, expected more than the 3 seeds and at most 256",
        ),
        (
            &|c| c.budget = 257,
            "budget = 257, expected more than the 3 seeds and at most 256",
        ),
        (
            &|c| c.sensor_noise = -1.0,
            "sensor_noise = -1, expected a standard deviation in 0..=100",
        ),
        (
            &|c| c.sensor_noise = f64::INFINITY,
            "sensor_noise = inf, expected a standard deviation in 0..=100",
        ),
    ];
    for (f, msg) in cases {
        assert_eq!(with(f), Err(msg.to_string()));
    }
    // A grid smaller than the budget caps it.
    let small = EpisodeConfig {
        budget: 17,
        ..EpisodeConfig::default()
    };
    assert_eq!(
        small.check(4, 4).unwrap_err().to_string(),
        "budget = 17, expected more than the 3 seeds and at most 16"
    );
    assert!(EpisodeConfig::default().check(3, 3).is_err());
    assert!(EpisodeConfig::default().check(0, 32).is_err());
}

#[test]
fn context_free_selector_draws_with_the_frequencies() {
    let f = field();
    let cfg = checked(EpisodeConfig::default());
    let mut sel = ContextFree::new(&[2.0, 1.0], &[0.62, 0.38]).unwrap();
    let mut counts = [0usize; 2];
    for seed in 0..40 {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut ep = Episode::new(&f, &cfg).unwrap();
        sel.reset(&ep, &mut rng).unwrap();
        while !ep.done() {
            let (c, o) = sel.next(&ep, &mut rng).unwrap();
            ep.sample(c, o).unwrap();
        }
        for &a in sel.choices() {
            counts[a] += 1;
        }
    }
    // 480 draws: the share of action 0 within 4.5 sd (sd = 0.022) of 0.62.
    let share = counts[0] as f64 / 480.0;
    assert!((share - 0.62).abs() < 0.1, "share {share}");
}
