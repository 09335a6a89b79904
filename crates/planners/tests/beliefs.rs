//! The belief as a swappable part of an episode, and the planners that
//! minimise the expected error on it (the belief issue, items 2 and 4).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ipp_planners::*;
use rand::{SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, StandardNormal};

const N: usize = 16;

/// `m` fields of an N x N grid: a smooth family of two patterns with
/// random coefficients, plus a little noise.
fn fields(m: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..m)
        .map(|_| {
            let (a, b): (f64, f64) = (
                StandardNormal.sample(&mut rng),
                StandardNormal.sample(&mut rng),
            );
            (0..N * N)
                .map(|k| {
                    let (x, y) = ((k % N) as f64, (k / N) as f64);
                    let e: f64 = StandardNormal.sample(&mut rng);
                    20.0 + a * (x / 4.0).sin() + b * (y / 5.0).cos() + 0.02 * e
                })
                .collect()
        })
        .collect()
}

fn learned(train: &[Vec<f64>]) -> BeliefModel {
    let refs: Vec<&[f64]> = train.iter().map(Vec::as_slice).collect();
    BeliefConfig::Learned(LearnedConfig::default())
        .build(&refs, N, N, &[(1, 1)], 0)
        .unwrap()
        .model
}

fn config(belief: BeliefModel) -> CheckedEpisode {
    EpisodeConfig {
        belief,
        ..EpisodeConfig::default()
    }
    .check(N, N)
    .unwrap()
}

#[test]
fn the_learned_belief_is_the_models_posterior_at_every_step() {
    let train = fields(40, 1);
    let truth = &fields(1, 2)[0];
    let model = learned(&train);
    let BeliefModel::Learned(gp) = &model else {
        panic!()
    };
    let cfg = config(model.clone());
    let mut ep = Episode::new(truth, &cfg).unwrap();
    let mut direct = gp.belief();
    for &(x, y) in &cfg.seeds {
        direct.sample(y * N + x, truth[y * N + x]).unwrap();
    }
    for c in [(10, 3), (5, 12), (14, 14)] {
        ep.sample(c, VisitOrigin::Planned).unwrap();
        direct.sample(c.1 * N + c.0, truth[c.1 * N + c.0]).unwrap();
        assert_eq!(ep.mean(), direct.mean().as_slice());
        assert_eq!(ep.variance(), direct.variance().as_slice());
    }
    // A family the model has seen: the map is far better than kriging's.
    let mut ok = Episode::new(truth, &config(BeliefModel::Ordinary)).unwrap();
    for c in [(10, 3), (5, 12), (14, 14)] {
        ok.sample(c, VisitOrigin::Planned).unwrap();
    }
    let (l, o) = (
        ep.records().last().unwrap().rmse,
        ok.records().last().unwrap().rmse,
    );
    assert!(l < 0.5 * o, "learned {l} vs ordinary {o}");
    // Simulations honour the samples; clones keep the belief.
    let sims = ep.simulate(4, &mut StdRng::seed_from_u64(5)).unwrap();
    for s in &sims {
        for &(x, y) in &[(10, 3), (1, 1)] {
            assert!((s[y * N + x] - truth[y * N + x]).abs() < 1e-9);
        }
    }
    let copy = ep.clone();
    assert_eq!(copy.mean(), ep.mean());
    // A model of another grid is refused.
    let small: Vec<Vec<f64>> = fields(5, 3).iter().map(|f| f[..N * 8].to_vec()).collect();
    let refs: Vec<&[f64]> = small.iter().map(Vec::as_slice).collect();
    let other = BeliefConfig::Learned(LearnedConfig {
        psill: Some(0.0),
        range: Some(1.0),
        nugget: Some(1e-3),
        shrinkage: None,
        storage: None,
    })
    .build(&refs, N, 8, &[], 0)
    .unwrap();
    let e = EpisodeConfig {
        belief: other.model,
        ..EpisodeConfig::default()
    }
    .check(N, N)
    .unwrap_err();
    assert!(e.to_string().starts_with("belief: "), "{e}");
}

#[cfg(feature = "serde")]
#[test]
fn belief_configs_parse_and_check_their_keys() {
    let parse = |s: &str| toml::from_str::<BeliefConfig>(s).map_err(|e| e.to_string());
    assert_eq!(
        parse("kind = \"ordinary\"").unwrap(),
        BeliefConfig::Ordinary
    );
    assert_eq!(
        parse("kind = \"drift\"\ncomponents = 3").unwrap(),
        BeliefConfig::Drift { components: 3 }
    );
    assert_eq!(
        parse("kind = \"learned\"\nnugget = 0.01").unwrap(),
        BeliefConfig::Learned(LearnedConfig {
            nugget: Some(0.01),
            ..LearnedConfig::default()
        })
    );
    assert_eq!(
        parse("kind = \"learned\"\nstorage = \"low-rank\"").unwrap(),
        BeliefConfig::Learned(LearnedConfig {
            storage: Some(ipp_geostat::Storage::LowRank),
            ..LearnedConfig::default()
        })
    );
    for (bad, want) in [
        (
            "kind = \"learned\"\nstorage = \"sparse\"",
            "unknown variant `sparse`",
        ),
        ("kind = \"learned\"\nsill = 1", "unknown field `sill`"),
        ("kind = \"drift\"", "missing field `components`"),
        ("kind = \"magic\"", "unknown variant `magic`"),
    ] {
        let e = parse(bad).unwrap_err();
        assert!(e.contains(want), "{bad}: {e}");
    }
    // Bad values: refused by the build, naming the belief.
    let train = fields(20, 4);
    let refs: Vec<&[f64]> = train.iter().map(Vec::as_slice).collect();
    let e = BeliefConfig::Learned(LearnedConfig {
        nugget: Some(-1.0),
        ..LearnedConfig::default()
    })
    .build(&refs, N, N, &[], 0)
    .unwrap_err();
    assert!(e.to_string().contains("nugget"), "{e}");
    let e = BeliefConfig::Drift { components: 30 }
        .build(&refs, N, N, &[], 0)
        .unwrap_err();
    assert!(e.to_string().starts_with("prior: components = 30"), "{e}");
}

#[test]
fn the_design_plans_distinct_cells_and_local_search_only_lowers_the_variance() {
    let train = fields(40, 1);
    let truth = &fields(1, 2)[0];
    let cfg = config(learned(&train));
    let mut rng = StdRng::seed_from_u64(0);
    let total = |plan: &[Cell]| {
        let mut ep = Episode::new(truth, &cfg).unwrap();
        for &c in plan {
            ep.sample(c, VisitOrigin::Planned).unwrap();
        }
        ep.learned().unwrap().unscaled_total_variance()
    };
    let ep = Episode::new(truth, &cfg).unwrap();
    let mut greedy = Design::new(0.0, None, false).unwrap();
    greedy.reset(&ep, &mut rng).unwrap();
    let mut better = Design::new(0.0, None, true).unwrap();
    better.reset(&ep, &mut rng).unwrap();
    for p in [greedy.plan(), better.plan()] {
        assert_eq!(p.len(), cfg.budget - cfg.seeds.len());
        let mut seen: Vec<Cell> = cfg.seeds.clone();
        for c in p {
            assert!(!seen.contains(c), "{c:?} twice");
            seen.push(*c);
        }
    }
    assert!(total(better.plan()) <= total(greedy.plan()) + 1e-12);
    // The plan does not depend on the field's values: another field, the
    // same plan.
    let other = &fields(1, 9)[0];
    let mut again = Design::new(0.0, None, true).unwrap();
    again
        .reset(&Episode::new(other, &cfg).unwrap(), &mut rng)
        .unwrap();
    assert_eq!(again.plan(), better.plan());
    // A travel price shortens the path; a distance bounds it, or the
    // design says it cannot plan the budget.
    let path = |p: &[Cell]| {
        let mut at = *cfg.seeds.last().unwrap();
        p.iter()
            .map(|&c| {
                let d = dist(at, c);
                at = c;
                d
            })
            .sum::<f64>()
    };
    let mut cheap = Design::new(0.05, None, true).unwrap();
    cheap.reset(&ep, &mut rng).unwrap();
    assert!(path(cheap.plan()) < path(better.plan()));
    let mut within = Design::new(0.0, Some(30.0), true).unwrap();
    within.reset(&ep, &mut rng).unwrap();
    assert!(path(within.plan()) <= 30.0 + 1e-9);
    let mut short = Design::new(0.0, Some(5.0), true).unwrap();
    let e = short.reset(&ep, &mut rng).unwrap_err();
    assert!(e.to_string().starts_with("distance = 5"), "{e}");
    // The whole episode runs on kriging beliefs too.
    for belief in [BeliefModel::Ordinary, learned(&train)] {
        let cfg = config(belief);
        let recs = run_episode(
            truth,
            &cfg,
            &mut Design::new(0.0, None, true).unwrap(),
            &mut rng,
        )
        .unwrap();
        assert_eq!(recs.len(), cfg.budget);
        let recs = run_episode(
            truth,
            &cfg,
            &mut ExpectedError::new(Some(0.01)).unwrap(),
            &mut rng,
        )
        .unwrap();
        assert_eq!(recs.len(), cfg.budget);
    }
}

#[test]
fn variance_reduction_is_the_drop_of_total_variance() {
    let train = fields(40, 1);
    let truth = &fields(1, 2)[0];
    for belief in [BeliefModel::Ordinary, learned(&train)] {
        let cfg = config(belief);
        let ep = Episode::new(truth, &cfg).unwrap();
        let g = ep.gaussian().unwrap();
        let red = g.unscaled_variance_reduction();
        let before = g.unscaled_total_variance();
        for j in [40, 100, 200] {
            let mut after = g.clone();
            after.sample(j, 0.0).unwrap();
            let drop = before - after.unscaled_total_variance();
            assert!(
                (drop - red[j]).abs() <= 1e-8 * before,
                "{j}: {drop} vs {}",
                red[j]
            );
        }
    }
}

/// The low-rank storage (the belief issue's scale item) is the same belief
/// as the dense one: the same settings chosen, the same design planned,
/// the same maps to rounding.
#[test]
fn the_low_rank_belief_plans_as_the_dense_one() {
    let train = fields(40, 1);
    let truth = &fields(1, 2)[0];
    let refs: Vec<&[f64]> = train.iter().map(Vec::as_slice).collect();
    let build = |storage| {
        let b = BeliefConfig::Learned(LearnedConfig {
            storage: Some(storage),
            ..LearnedConfig::default()
        })
        .build(&refs, N, N, &[(1, 1)], 0)
        .unwrap();
        let BeliefModel::Learned(gp) = &b.model else {
            panic!("a learned model")
        };
        assert_eq!(gp.storage(), storage);
        (*gp.options(), b.model)
    };
    let (od, dense) = build(ipp_geostat::Storage::Dense);
    let (ol, low) = build(ipp_geostat::Storage::LowRank);
    // The same settings chosen (scaled by the fields' variance, to rounding).
    for (x, y) in [
        (od.psill, ol.psill),
        (od.range, ol.range),
        (od.nugget, ol.nugget),
        (od.shrinkage, ol.shrinkage),
    ] {
        assert!(
            (x - y).abs() <= 1e-12 * x.abs().max(1e-12),
            "{od:?} vs {ol:?}"
        );
    }
    let mut rng = StdRng::seed_from_u64(0);
    let (cd, cl) = (config(dense), config(low));
    let (mut a, mut b) = (
        Design::new(0.0, None, true).unwrap(),
        Design::new(0.0, None, true).unwrap(),
    );
    a.reset(&Episode::new(truth, &cd).unwrap(), &mut rng)
        .unwrap();
    b.reset(&Episode::new(truth, &cl).unwrap(), &mut rng)
        .unwrap();
    assert_eq!(a.plan(), b.plan());
    let ra = run_episode(truth, &cd, &mut a, &mut rng).unwrap();
    let rb = run_episode(truth, &cl, &mut b, &mut rng).unwrap();
    for (x, y) in ra.iter().zip(&rb) {
        assert_eq!(x.cell, y.cell);
        assert!((x.rmse - y.rmse).abs() < 1e-10, "{} vs {}", x.rmse, y.rmse);
    }
}
