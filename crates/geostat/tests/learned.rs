//! The learned Gaussian process (the belief issue, item 1): equal to a
//! dense NumPy computation of every posterior (scripts/fixtures/
//! learned_gp.py), its updates equal to a dense refit, calibrated on
//! fields drawn from a known Gaussian process, and its conditional draws
//! honouring the readings with the posterior's mean and variance.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use faer::Mat;
use faer::linalg::solvers::Solve;
use ipp_geostat::{LearnedGp, LearnedOptions, Storage, Variogram};
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use serde_json::Value;

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

#[test]
fn every_posterior_matches_the_dense_numpy_reference() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/learned_gp.json"),
    )
    .unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    for case in doc["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let locations: Vec<(f64, f64)> = case["locations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
            .collect();
        let fields: Vec<Vec<f64>> = case["fields"]
            .as_array()
            .unwrap()
            .iter()
            .map(floats)
            .collect();
        let refs: Vec<&[f64]> = fields.iter().map(Vec::as_slice).collect();
        let o = &case["options"];
        let options = LearnedOptions {
            psill: o["psill"].as_f64().unwrap(),
            range: o["range"].as_f64().unwrap(),
            nugget: o["nugget"].as_f64().unwrap(),
            shrinkage: o["shrinkage"].as_f64().unwrap(),
        };
        // Both storages: the dense matrix, and the low-rank parts (these
        // locations off a lattice: the stationary part entry by entry).
        for storage in [Storage::Dense, Storage::LowRank] {
            let gp = LearnedGp::new_in(&refs, &locations, &options, storage).unwrap();
            assert_eq!(gp.storage(), storage);
            for (a, b) in gp.prior_mean().iter().zip(floats(&case["prior_mean"])) {
                assert!(close(*a, b, 1e-12), "{name}: prior mean {a} vs {b}");
            }
            for (i, b) in floats(&case["prior_cov_diag"]).into_iter().enumerate() {
                assert!(
                    close(gp.prior_cov(i, i), b, 1e-12),
                    "{name}: prior variance {i}"
                );
            }
            let mut belief = gp.belief();
            let readings = case["readings"].as_array().unwrap();
            for (r, step) in readings.iter().zip(case["steps"].as_array().unwrap()) {
                belief
                    .sample(r[0].as_u64().unwrap() as usize, r[1].as_f64().unwrap())
                    .unwrap();
                let k = belief.sampled().len();
                let alpha = step["alpha"].as_f64().unwrap();
                assert!(
                    close(belief.scale(), alpha, 1e-9),
                    "{name}, {k} readings: scale"
                );
                for (what, got, want) in [
                    ("mean", belief.mean(), floats(&step["mean"])),
                    ("variance", belief.variance(), floats(&step["variance"])),
                    (
                        "reduction",
                        belief.variance_reduction(),
                        floats(&step["reduction"]),
                    ),
                ] {
                    for (i, (a, b)) in got.iter().zip(&want).enumerate() {
                        assert!(
                            close(*a, *b, 1e-9),
                            "{name} ({storage:?}), {k} readings: {what}[{i}] {a} vs NumPy's {b}"
                        );
                    }
                }
            }
        }
    }
}

/// The low-rank storage on a lattice (its stationary part by the fast
/// transform) against the dense matrix: every prior covariance, and
/// after each reading the mean, variance and variance reduction, to
/// 1e-10; draws of both honour the readings.
#[test]
fn the_low_rank_model_on_a_lattice_equals_the_dense_one() {
    let mut rng = StdRng::seed_from_u64(11);
    let (locations, fields) = gp_fields(9, 7, 12, |k| 1.0 + 0.1 * k as f64, &mut rng);
    let refs: Vec<&[f64]> = fields.iter().map(Vec::as_slice).collect();
    let n = locations.len();
    let options = LearnedOptions {
        psill: 0.3,
        range: 3.5,
        nugget: 1e-3,
        shrinkage: 0.2,
    };
    let dense = LearnedGp::new_in(&refs, &locations, &options, Storage::Dense).unwrap();
    let low = LearnedGp::new_in(&refs, &locations, &options, Storage::LowRank).unwrap();
    for i in 0..n {
        for j in 0..n {
            let (a, b) = (dense.prior_cov(i, j), low.prior_cov(i, j));
            assert!(close(a, b, 1e-12), "C({i}, {j}): {a} vs {b}");
        }
    }
    let (mut bd, mut bl) = (dense.belief(), low.belief());
    let truth = &fields[3];
    for (step, &j) in [5usize, 40, 17, 60, 29, 2, 33].iter().enumerate() {
        bd.sample(j, truth[j]).unwrap();
        bl.sample(j, truth[j]).unwrap();
        for (what, a, b) in [
            ("mean", bd.mean(), bl.mean()),
            ("variance", bd.variance(), bl.variance()),
            (
                "reduction",
                bd.unscaled_variance_reduction(),
                bl.unscaled_variance_reduction(),
            ),
        ] {
            for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                assert!(close(*x, *y, 1e-10), "step {step}: {what}[{i}] {x} vs {y}");
            }
        }
        let (td, tl) = (bd.unscaled_total_variance(), bl.unscaled_total_variance());
        assert!(close(td, tl, 1e-10));
    }
    for b in [&bd, &bl] {
        let draws = b.simulate(3, &mut rng).unwrap();
        for f in &draws {
            for &j in b.sampled() {
                assert_eq!(f[j], truth[j]);
            }
        }
    }
}

/// Low-rank draws have the posterior's moments (the stationary part drawn
/// by circulant embedding).
#[test]
fn low_rank_draws_have_the_posterior_moments() {
    let mut rng = StdRng::seed_from_u64(5);
    let (locations, fields) = gp_fields(8, 8, 10, |_| 1.0, &mut rng);
    let refs: Vec<&[f64]> = fields.iter().map(Vec::as_slice).collect();
    let options = LearnedOptions {
        psill: 0.5,
        range: 4.0,
        nugget: 1e-2,
        shrinkage: 0.0,
    };
    let gp = LearnedGp::new_in(&refs, &locations, &options, Storage::LowRank).unwrap();
    let mut b = gp.belief();
    for j in [0usize, 27, 63] {
        b.sample(j, fields[0][j]).unwrap();
    }
    let draws = b.simulate(6000, &mut rng).unwrap();
    let (mean, var) = (b.mean(), b.variance());
    for i in [9usize, 30, 50] {
        let m = draws.iter().map(|f| f[i]).sum::<f64>() / draws.len() as f64;
        let v = draws.iter().map(|f| (f[i] - m).powi(2)).sum::<f64>() / draws.len() as f64;
        assert!(
            (m - mean[i]).abs() < 4.0 * (var[i] / 6000.0).sqrt() + 1e-9,
            "mean at {i}"
        );
        assert!(
            (v / var[i] - 1.0).abs() < 0.1,
            "variance at {i}: {v} vs {}",
            var[i]
        );
    }
}

/// Fields of a known Gaussian process on an `nx` x `ny` grid: a spherical
/// covariance of sill 1 and range 4 plus a nugget of 0.01 around a mean
/// that varies in space, each field's deviation scaled by `scale(k)`.
fn gp_fields(
    nx: usize,
    ny: usize,
    count: usize,
    scale: impl Fn(usize) -> f64,
    rng: &mut StdRng,
) -> (Vec<(f64, f64)>, Vec<Vec<f64>>) {
    let locations: Vec<(f64, f64)> = (0..nx * ny)
        .map(|k| ((k % nx) as f64, (k / nx) as f64))
        .collect();
    let n = locations.len();
    let v = Variogram::Spherical {
        psill: 1.0,
        range: 4.0,
        nugget: 0.0,
    };
    let c = Mat::<f64>::from_fn(n, n, |i, j| {
        let h = (locations[i].0 - locations[j].0).hypot(locations[i].1 - locations[j].1);
        1.0 - v.gamma(h) + if i == j { 0.01 } else { 0.0 }
    });
    let l = c.llt(faer::Side::Lower).unwrap();
    let l = l.L();
    let fields = (0..count)
        .map(|k| {
            let e: Vec<f64> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
            (0..n)
                .map(|i| {
                    let x: f64 = (0..=i).map(|q| l[(i, q)] * e[q]).sum();
                    20.0 + 0.1 * locations[i].0 + scale(k) * x
                })
                .collect()
        })
        .collect();
    (locations, fields)
}

#[test]
fn updates_equal_a_dense_refit_on_a_larger_model() {
    let mut rng = StdRng::seed_from_u64(5);
    let (locations, fields) = gp_fields(16, 16, 40, |_| 1.0, &mut rng);
    let refs: Vec<&[f64]> = fields[1..].iter().map(Vec::as_slice).collect();
    let options = LearnedOptions {
        psill: 0.3,
        range: 5.0,
        nugget: 0.02,
        shrinkage: 0.2,
    };
    let gp = LearnedGp::new(&refs, &locations, &options).unwrap();
    let n = gp.len();
    let truth = &fields[0];
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng);
    let mut belief = gp.belief();
    for k in 1..=20 {
        belief.sample(order[k - 1], truth[order[k - 1]]).unwrap();
        if k % 5 != 0 {
            continue;
        }
        // The refit: C_ss solved densely (LU) for the mean and variance.
        let idx = &order[..k];
        let css = Mat::<f64>::from_fn(k, k, |a, b| gp.prior_cov(idx[a], idx[b]));
        let csa = Mat::<f64>::from_fn(k, n, |a, i| gp.prior_cov(idx[a], i));
        let r = Mat::<f64>::from_fn(k, 1, |a, _| truth[idx[a]] - gp.prior_mean()[idx[a]]);
        let lu = css.partial_piv_lu();
        let x = lu.solve(&r);
        let alpha = (0..k).map(|a| r[(a, 0)] * x[(a, 0)]).sum::<f64>() / k as f64;
        let y = lu.solve(&csa);
        let (mean, var) = (belief.mean(), belief.variance());
        assert!(close(belief.scale(), alpha, 1e-10), "scale after {k}");
        for i in (0..n).filter(|i| !idx.contains(i)) {
            let m: f64 = gp.prior_mean()[i] + (0..k).map(|a| csa[(a, i)] * x[(a, 0)]).sum::<f64>();
            let p = gp.prior_cov(i, i) - (0..k).map(|a| csa[(a, i)] * y[(a, i)]).sum::<f64>();
            assert!(
                close(mean[i], m, 1e-10),
                "mean[{i}] after {k}: {} vs {m}",
                mean[i]
            );
            assert!(close(var[i], alpha * p, 1e-10), "variance[{i}] after {k}");
        }
    }
}

/// Calibration on fields of a known Gaussian process (the belief issue's
/// item 1: mean z^2 within 10% of 1, 90% coverage within 3 points),
/// pooled over the unread cells of 400 test fields, each of its own scale
/// (0.5 to 2), 40 random readings each. Two effects lift z^2 above 1, both
/// measured here: the plug-in scale (`alpha` from k readings: E[alpha /
/// alpha_hat] = k / (k - 2), 1.05 at k = 40, 1.15 at the paper's 15) and
/// the covariance estimated from m fields (about 1 + 0.4 n / m for n
/// cells: with the true scale, z^2 was 1.12 at n = 144, m = 400 and 1.045
/// at m = 1500). Here n = 100 and m = 2000.
#[test]
fn the_belief_is_calibrated_on_fields_of_a_known_gp() {
    let (train, test, readings) = (2000, 400, 40);
    let mut rng = StdRng::seed_from_u64(11);
    let scales: Vec<f64> = (0..train + test)
        .map(|_| rng.random_range(0.5..2.0))
        .collect();
    let (locations, fields) = gp_fields(
        10,
        10,
        train + test,
        |k| if k < train { 1.0 } else { scales[k] },
        &mut rng,
    );
    let refs: Vec<&[f64]> = fields[..train].iter().map(Vec::as_slice).collect();
    let options = LearnedOptions {
        nugget: 0.01,
        ..LearnedOptions::default()
    };
    let gp = LearnedGp::new(&refs, &locations, &options).unwrap();
    let n = gp.len();
    let (mut z2, mut z2_known, mut inside) = (Vec::new(), Vec::new(), 0usize);
    for (t, truth) in fields[train..].iter().enumerate() {
        let mut cells: Vec<usize> = (0..n).collect();
        cells.shuffle(&mut rng);
        let mut belief = gp.belief();
        for &j in &cells[..readings] {
            belief.sample(j, truth[j]).unwrap();
        }
        let (mean, var) = (belief.mean(), belief.variance());
        for &i in &cells[readings..] {
            let e2 = (truth[i] - mean[i]).powi(2);
            z2.push(e2 / var[i]);
            inside += usize::from(e2 <= 1.6449f64.powi(2) * var[i]);
            let known = var[i] / belief.scale() * scales[train + t].powi(2);
            z2_known.push(e2 / known);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (mean_z2, known_z2) = (mean(&z2), mean(&z2_known));
    let coverage = inside as f64 / z2.len() as f64;
    eprintln!(
        "mean z^2 {mean_z2:.3} (with the true scale {known_z2:.3}), 90% coverage {coverage:.3}"
    );
    assert!((0.9..=1.1).contains(&mean_z2), "mean z^2 {mean_z2}");
    assert!(
        (0.95..=1.06).contains(&known_z2),
        "mean z^2 with the true scale {known_z2}"
    );
    assert!((0.87..=0.93).contains(&coverage), "90% coverage {coverage}");
}

#[test]
fn conditional_draws_honour_the_readings_with_the_posterior_moments() {
    let mut rng = StdRng::seed_from_u64(3);
    let (locations, fields) = gp_fields(8, 8, 60, |_| 1.0, &mut rng);
    let refs: Vec<&[f64]> = fields[1..].iter().map(Vec::as_slice).collect();
    let gp = LearnedGp::new(
        &refs,
        &locations,
        &LearnedOptions {
            nugget: 0.01,
            ..LearnedOptions::default()
        },
    )
    .unwrap();
    let mut belief = gp.belief();
    for j in [0, 9, 27, 40, 63] {
        belief.sample(j, fields[0][j]).unwrap();
    }
    let draws = belief
        .simulate(4000, &mut StdRng::seed_from_u64(8))
        .unwrap();
    let again = belief.simulate(2, &mut StdRng::seed_from_u64(8)).unwrap();
    assert_eq!(draws[..2], again[..], "a seed repeats its draws");
    let (mean, var) = (belief.mean(), belief.variance());
    for i in 0..gp.len() {
        let m = draws.iter().map(|d| d[i]).sum::<f64>() / draws.len() as f64;
        let v = draws.iter().map(|d| (d[i] - m).powi(2)).sum::<f64>() / (draws.len() - 1) as f64;
        if belief.sampled().contains(&i) {
            assert!(
                draws.iter().all(|d| d[i] == fields[0][i]),
                "reading {i} honoured"
            );
            continue;
        }
        // 4000 draws: the mean within 5 standard errors, the variance
        // within 15%.
        assert!(
            (m - mean[i]).abs() < 5.0 * (var[i] / 4000.0).sqrt(),
            "mean {i}: {m} vs {}",
            mean[i]
        );
        assert!(
            (v / var[i] - 1.0).abs() < 0.15,
            "variance {i}: {v} vs {}",
            var[i]
        );
    }
}

#[test]
fn bad_inputs_are_errors() {
    let locations = [(0.0, 0.0), (1.0, 0.0)];
    let f: [&[f64]; 2] = [&[1.0, 2.0], &[2.0, 2.5]];
    let ok = LearnedOptions::default();
    assert!(
        LearnedGp::new(&f[..1], &locations, &ok).is_err(),
        "one field"
    );
    assert!(
        LearnedGp::new(&[&[1.0][..], &[2.0][..]], &locations, &ok).is_err(),
        "lengths"
    );
    assert!(LearnedGp::new(&[&[1.0, f64::NAN][..], &[2.0, 1.0][..]], &locations, &ok).is_err());
    for bad in [
        LearnedOptions { nugget: 0.0, ..ok },
        LearnedOptions { psill: -1.0, ..ok },
        LearnedOptions { range: 0.0, ..ok },
        LearnedOptions {
            shrinkage: 1.5,
            ..ok
        },
    ] {
        assert!(LearnedGp::new(&f, &locations, &bad).is_err(), "{bad:?}");
    }
    let gp = LearnedGp::new(&f, &locations, &ok).unwrap();
    let mut b = gp.belief();
    assert!(b.sample(2, 1.0).is_err(), "off the model");
    assert!(b.sample(0, f64::INFINITY).is_err());
    b.sample(0, 1.5).unwrap();
    assert!(b.sample(0, 1.5).is_err(), "read twice");
    assert_eq!(b.variance_reduction()[0], 0.0);
}

/// Settings chosen from training fields alone: on fields of a known
/// process with a nugget of 0.01, a nugget near it beats one 100x off
/// either way, and a bad selection is an error.
#[test]
fn settings_are_chosen_on_held_back_training_fields() {
    let mut rng = StdRng::seed_from_u64(21);
    let (locations, fields) = gp_fields(8, 8, 200, |_| 1.0, &mut rng);
    let refs: Vec<&[f64]> = fields.iter().map(Vec::as_slice).collect();
    let candidates: Vec<LearnedOptions> = [1e-4, 1e-2, 1.0]
        .iter()
        .map(|&nugget| LearnedOptions {
            nugget,
            ..LearnedOptions::default()
        })
        .collect();
    let selection = ipp_geostat::Selection {
        held_back: 20,
        readings: 10,
        designs: 3,
        criterion: ipp_geostat::Criterion::Rmse,
        start: vec![0, 1],
    };
    let (best, scores) =
        LearnedGp::select(&refs, &locations, &candidates, &selection, &mut rng).unwrap();
    assert_eq!(scores.len(), 3);
    assert_eq!(best.nugget, 1e-2, "scores {scores:?}");
    let too_many = ipp_geostat::Selection {
        held_back: 199,
        ..selection.clone()
    };
    assert!(LearnedGp::select(&refs, &locations, &candidates, &too_many, &mut rng).is_err());
    let twice = ipp_geostat::Selection {
        start: vec![3, 3],
        ..selection.clone()
    };
    assert!(LearnedGp::select(&refs, &locations, &candidates, &twice, &mut rng).is_err());
    assert!(LearnedGp::select(&refs, &locations, &[], &selection, &mut rng).is_err());
    // The log score ranks the same candidates by how well their variance
    // matches their error as well: finite scores, one per candidate.
    let log = ipp_geostat::Selection {
        criterion: ipp_geostat::Criterion::LogScore,
        ..selection
    };
    let (_, scores) = LearnedGp::select(&refs, &locations, &candidates, &log, &mut rng).unwrap();
    assert_eq!(scores.len(), 3);
    assert!(scores.iter().all(|s| s.is_finite()), "{scores:?}");
}
