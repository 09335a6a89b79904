//! Conditional simulation: draws honour the samples, their mean and
//! variance converge to the kriged mean and the kriging variance, and a
//! seed repeats a draw.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ipp_geostat::{ConditionalSimulator, Grid, OrdinaryKriging, Variogram};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn setup() -> (ConditionalSimulator, [f64; 5], [f64; 5], [f64; 5]) {
    let v = Variogram::Spherical {
        psill: 1.2,
        range: 7.0,
        nugget: 0.05,
    };
    let sim = ConditionalSimulator::new(v, &Grid::cells(12, 10)).unwrap();
    (
        sim,
        [1.0, 2.0, 3.0, 9.0, 6.0],
        [1.0, 2.0, 3.0, 8.0, 5.0],
        [20.1, 20.6, 21.0, 18.9, 19.7],
    )
}

#[test]
fn draws_honour_the_samples_and_a_seed_repeats_them() {
    let (sim, xs, ys, zs) = setup();
    let a = sim
        .conditional(&xs, &ys, &zs, 3, &mut StdRng::seed_from_u64(1))
        .unwrap();
    let b = sim
        .conditional(&xs, &ys, &zs, 3, &mut StdRng::seed_from_u64(1))
        .unwrap();
    let c = sim
        .conditional(&xs, &ys, &zs, 3, &mut StdRng::seed_from_u64(2))
        .unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    for d in &a {
        assert_eq!(d.len(), 120);
        for ((x, y), z) in xs.iter().zip(&ys).zip(&zs) {
            let k = *y as usize * 12 + *x as usize;
            assert!((d[k] - z).abs() < 1e-9, "{} vs {z}", d[k]);
        }
    }
}

#[test]
fn the_mean_and_variance_of_many_draws_are_the_kriged_ones() {
    let (sim, xs, ys, zs) = setup();
    let n = 4000;
    let draws = sim
        .conditional(&xs, &ys, &zs, n, &mut StdRng::seed_from_u64(3))
        .unwrap();
    let ok = OrdinaryKriging::new(&xs, &ys, &zs, *sim.variogram()).unwrap();
    let pred = ok.predict_grid(&Grid::cells(12, 10));
    let mut rel = Vec::new();
    for k in 0..120 {
        let m = draws.iter().map(|d| d[k]).sum::<f64>() / n as f64;
        let v = draws.iter().map(|d| (d[k] - m).powi(2)).sum::<f64>() / (n - 1) as f64;
        let kv = pred.variance[k].max(0.0);
        // 5 standard errors of a mean of n draws.
        assert!(
            (m - pred.mean[k]).abs() <= 5.0 * (kv / n as f64).sqrt() + 1e-9,
            "node {k}: mean {m} vs kriged {}",
            pred.mean[k]
        );
        if kv > 0.1 {
            rel.push((v - kv).abs() / kv);
        }
    }
    let mean_rel = rel.iter().sum::<f64>() / rel.len() as f64;
    // The sample variance of 4000 Gaussian draws is within about 2.2%
    // (one sd) of the true one.
    assert!(mean_rel < 0.05, "mean relative variance error {mean_rel}");
    assert!(rel.len() > 50);
}

#[test]
fn unbounded_models_and_off_grid_samples_are_refused() {
    let lin = Variogram::Linear {
        slope: 1.0,
        nugget: 0.0,
    };
    assert!(ConditionalSimulator::new(lin, &Grid::cells(4, 4)).is_err());
    let (sim, _, _, _) = setup();
    let e = sim.conditional(&[0.5], &[0.0], &[1.0], 1, &mut StdRng::seed_from_u64(0));
    assert!(e.is_err());
    // A zero sill: every draw is the kriged mean (the constant).
    let flat = Variogram::Spherical {
        psill: 0.0,
        range: 1.0,
        nugget: 0.0,
    };
    if let Ok(sim) = ConditionalSimulator::new(flat, &Grid::cells(4, 4)) {
        let d = sim
            .conditional(
                &[0.0, 3.0],
                &[0.0, 3.0],
                &[2.0, 2.0],
                2,
                &mut StdRng::seed_from_u64(0),
            )
            .unwrap();
        assert!(d.iter().flatten().all(|v| (v - 2.0).abs() < 1e-9));
    }
}
