//! `ipp_geostat::matrix` against the crate's own models: on Euclidean
//! distances and a built-in variogram, the given-matrix system gives
//! `OrdinaryKriging`'s and `UniversalKriging`'s answers, its pseudo-inverses
//! the factor's on a regular system, its statistics `OrdinaryKriging`'s,
//! and its moving window the global answer on each target's subset.

use ipp_geostat::matrix::{Inverse, MatrixKriging, predict_local, sequential_statistics};
use ipp_geostat::{KrigingOptions, OrdinaryKriging, UniversalKriging, UniversalOptions, Variogram};

fn samples() -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let xs: Vec<f64> = (0..14)
        .map(|i| ((i * 37) % 23) as f64 + 0.3 * i as f64)
        .collect();
    let ys: Vec<f64> = (0..14).map(|i| ((i * 11) % 17) as f64 * 1.2).collect();
    let zs: Vec<f64> = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| 2.0 + (x / 5.0).sin() + 0.1 * y)
        .collect();
    (xs, ys, zs)
}

fn gamma(v: &Variogram, ax: &[f64], ay: &[f64], bx: &[f64], by: &[f64], exact: bool) -> Vec<f64> {
    let mut g = Vec::with_capacity(ax.len() * bx.len());
    for (xa, ya) in ax.iter().zip(ay) {
        for (xb, yb) in bx.iter().zip(by) {
            let d = ((xa - xb).powi(2) + (ya - yb).powi(2)).sqrt();
            g.push(if exact && d <= 1e-10 { 0.0 } else { v.gamma(d) });
        }
    }
    g
}

fn targets() -> (Vec<f64>, Vec<f64>) {
    let tx: Vec<f64> = (0..30)
        .map(|i| (i % 6) as f64 * 4.1 + 0.013 * i as f64)
        .collect();
    let ty: Vec<f64> = (0..30).map(|i| (i / 6) as f64 * 3.7).collect();
    (tx, ty)
}

fn close(a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol * y.abs().max(1.0), "{i}: {x} vs {y}");
    }
}

#[test]
fn ordinary_kriging_on_given_matrices_is_the_models() {
    let (xs, ys, zs) = samples();
    let (mut tx, mut ty) = targets();
    // Two targets on samples (exact values).
    tx.extend([xs[3], xs[7]]);
    ty.extend([ys[3], ys[7]]);
    let v = Variogram::Exponential {
        psill: 1.3,
        range: 9.0,
        nugget: 0.05,
    };
    let ok = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap();
    let (want_m, want_v) = ok.predict_points(&tx, &ty).unwrap();
    for inverse in [Inverse::Factor, Inverse::Pinv, Inverse::Pinvh] {
        let m = MatrixKriging::new(&gamma(&v, &xs, &ys, &xs, &ys, false), &[], 0, &zs, inverse)
            .unwrap();
        let (mean, var) = m
            .predict(&gamma(&v, &tx, &ty, &xs, &ys, true), &[])
            .unwrap();
        close(&mean, &want_m, 1e-9);
        close(&var, &want_v, 1e-9);
    }
}

#[test]
fn universal_kriging_on_given_matrices_is_the_models() {
    let (xs, ys, zs) = samples();
    let (tx, ty) = targets();
    let v = Variogram::Spherical {
        psill: 1.0,
        range: 12.0,
        nugget: 0.1,
    };
    let cov: Vec<f64> = xs.iter().map(|x| (x / 7.0).cos()).collect();
    let cov_t: Vec<f64> = tx.iter().map(|x| (x / 7.0).cos()).collect();
    let options = UniversalOptions {
        regional_linear: true,
        ..UniversalOptions::default()
    };
    let uk = UniversalKriging::new(&xs, &ys, &zs, &[&cov], v, &options).unwrap();
    let (want_m, want_v) = uk.predict_points(&tx, &ty, &[&cov_t]).unwrap();
    // Drift columns in another order (the map does not depend on it).
    let drift: Vec<f64> = (0..xs.len()).flat_map(|i| [xs[i], cov[i], ys[i]]).collect();
    let drift_t: Vec<f64> = (0..tx.len())
        .flat_map(|i| [tx[i], cov_t[i], ty[i]])
        .collect();
    let m = MatrixKriging::new(
        &gamma(&v, &xs, &ys, &xs, &ys, false),
        &drift,
        3,
        &zs,
        Inverse::Factor,
    )
    .unwrap();
    let (mean, var) = m
        .predict(&gamma(&v, &tx, &ty, &xs, &ys, true), &drift_t)
        .unwrap();
    close(&mean, &want_m, 1e-9);
    close(&var, &want_v, 1e-9);
}

#[test]
fn redundant_samples_need_the_pseudo_inverse() {
    // Two values at one place: singular when factored, their mean by
    // either pseudo-inverse (PyKrige's test_pseudo_2d).
    let v = Variogram::Linear {
        slope: 1.0,
        nugget: 0.0,
    };
    let (xs, ys, zs) = ([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [1.0, 3.0, 6.0]);
    let g = gamma(&v, &xs, &ys, &xs, &ys, false);
    let err = MatrixKriging::new(&g, &[], 0, &zs, Inverse::Factor).unwrap_err();
    assert!(err.to_string().contains("singular"), "{err}");
    for inverse in [Inverse::Pinv, Inverse::Pinvh] {
        let m = MatrixKriging::new(&g, &[], 0, &zs, inverse).unwrap();
        let (mean, _) = m
            .predict(&gamma(&v, &[0.0], &[0.0], &xs, &ys, true), &[])
            .unwrap();
        assert!((mean[0] - 2.0).abs() < 1e-9, "{inverse:?}: {}", mean[0]);
    }
}

#[test]
fn statistics_on_given_matrices_are_the_models() {
    let (xs, ys, zs) = samples();
    let v = Variogram::Gaussian {
        psill: 1.0,
        range: 10.0,
        nugget: 0.2,
    };
    let want = OrdinaryKriging::new(&xs, &ys, &zs, v)
        .unwrap()
        .statistics()
        .unwrap();
    let g = gamma(&v, &xs, &ys, &xs, &ys, false);
    let d = gamma(
        &Variogram::Linear {
            slope: 1.0,
            nugget: 0.0,
        },
        &xs,
        &ys,
        &xs,
        &ys,
        false,
    );
    for pseudo in [false, true] {
        let (delta, sigma) = sequential_statistics(&g, &d, &zs, pseudo).unwrap();
        close(&delta, &want.delta, 1e-9);
        close(&sigma, &want.sigma, 1e-9);
    }
}

#[test]
fn the_moving_window_krigs_each_target_from_its_neighbours() {
    let (xs, ys, zs) = samples();
    let (tx, ty) = targets();
    let v = Variogram::Exponential {
        psill: 1.0,
        range: 6.0,
        nugget: 0.0,
    };
    let k = 5;
    let local = OrdinaryKriging::with_options(
        &xs,
        &ys,
        &zs,
        v,
        &KrigingOptions {
            neighbors: Some(k),
            ..KrigingOptions::default()
        },
    )
    .unwrap();
    let (want_m, want_v) = local.predict_points(&tx, &ty).unwrap();
    // The k nearest of each target (no ties on these points).
    let mut idx = Vec::new();
    let mut gt = Vec::new();
    for (x, y) in tx.iter().zip(&ty) {
        let mut order: Vec<usize> = (0..xs.len()).collect();
        let d = |i: usize| ((xs[i] - x).powi(2) + (ys[i] - y).powi(2)).sqrt();
        order.sort_by(|&a, &b| d(a).total_cmp(&d(b)));
        for &i in &order[..k] {
            idx.push(i);
            gt.push(v.gamma(d(i)));
        }
    }
    let g = gamma(&v, &xs, &ys, &xs, &ys, false);
    let (mean, var) = predict_local(&g, &zs, &idx, k, &gt, false).unwrap();
    close(&mean, &want_m, 1e-9);
    close(&var, &want_v, 1e-9);
}

#[test]
fn bad_matrices_are_refused_with_a_reason() {
    let zs = [1.0, 2.0];
    let g = [0.0, 1.0, 1.0, 0.0];
    let msg = |r: Result<MatrixKriging, ipp_geostat::GeostatError>| r.unwrap_err().to_string();
    assert!(msg(MatrixKriging::new(&g[..3], &[], 0, &zs, Inverse::Factor)).contains("2 x 2"));
    assert!(msg(MatrixKriging::new(&g, &[1.0], 1, &zs, Inverse::Factor)).contains("drift"));
    assert!(
        msg(MatrixKriging::new(
            &[0.0, f64::NAN, 1.0, 0.0],
            &[],
            0,
            &zs,
            Inverse::Factor
        ))
        .contains("finite")
    );
    assert!(msg(MatrixKriging::new(&[], &[], 0, &[], Inverse::Factor)).contains("kriging"));
    let m = MatrixKriging::new(&g, &[], 0, &zs, Inverse::Factor).unwrap();
    assert!(m.predict(&[1.0, 2.0, 3.0], &[]).is_err());
    assert!(m.predict(&[1.0, f64::INFINITY], &[]).is_err());
    assert!(predict_local(&g, &zs, &[0, 5], 2, &[0.0, 1.0], false).is_err());
    assert!("svd".parse::<Inverse>().is_err());
    assert_eq!("pinvh".parse::<Inverse>().unwrap(), Inverse::Pinvh);
}
