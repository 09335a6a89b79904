//! Property tests: exactness at samples, non-negative variance, order
//! independence, weights summing to 1, and the degenerate inputs
//! (duplicates, collinear points, constant values).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ipp_geostat::{
    FitOptions, GeostatError, Grid, GridPrediction, ModelKind, OrdinaryKriging, Variogram,
};
use proptest::prelude::*;

/// Distinct integer cells of a 32 x 32 grid with values.
fn samples(max: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>)> {
    proptest::sample::subsequence((0..1024usize).collect::<Vec<_>>(), 3..=max)
        .prop_flat_map(|cells| {
            let n = cells.len();
            (Just(cells), proptest::collection::vec(15.0f64..25.0, n))
        })
        .prop_map(|(cells, zs)| {
            let xs = cells.iter().map(|c| (c % 32) as f64).collect();
            let ys = cells.iter().map(|c| (c / 32) as f64).collect();
            (xs, ys, zs)
        })
}

/// The grid prediction `g` on `grid` equals `ok`'s point by point
/// predictions at its nodes (mean relative 1e-9, variance 1e-9 of `scale`).
fn grid_matches_points(
    ok: &OrdinaryKriging,
    grid: &Grid,
    g: &GridPrediction,
    scale: f64,
) -> Result<(), TestCaseError> {
    let (nx, ny) = (grid.nx(), grid.ny());
    let px: Vec<f64> = (0..nx * ny).map(|t| grid.x(t % nx)).collect();
    let py: Vec<f64> = (0..nx * ny).map(|t| grid.y(t / nx)).collect();
    let mut m = vec![0.0; nx * ny];
    let mut s = vec![0.0; nx * ny];
    ok.predict_points_into(&px, &py, &mut m, &mut s).unwrap();
    for t in 0..nx * ny {
        prop_assert!(
            (g.mean[t] - m[t]).abs() <= 1e-9 * m[t].abs().max(1.0),
            "mean at {t}"
        );
        prop_assert!(
            (g.variance[t] - s[t]).abs() <= 1e-9 * scale,
            "variance at {t}"
        );
    }
    Ok(())
}

fn models() -> impl Strategy<Value = Variogram> {
    prop_oneof![
        (0.1f64..3.0, 2.0f64..30.0, 0.0f64..0.5).prop_map(|(psill, range, nugget)| {
            Variogram::Spherical {
                psill,
                range,
                nugget,
            }
        }),
        (0.1f64..3.0, 2.0f64..30.0, 0.0f64..0.5).prop_map(|(psill, range, nugget)| {
            Variogram::Exponential {
                psill,
                range,
                nugget,
            }
        }),
        (0.1f64..3.0, 2.0f64..30.0, 0.05f64..0.5).prop_map(|(psill, range, nugget)| {
            Variogram::Gaussian {
                psill,
                range,
                nugget,
            }
        }),
        (0.01f64..1.0, 0.0f64..0.5).prop_map(|(slope, nugget)| Variogram::Linear { slope, nugget }),
        (0.01f64..1.0, 0.2f64..1.8, 0.0f64..0.5).prop_map(|(scale, exponent, nugget)| {
            Variogram::Power {
                scale,
                exponent,
                nugget,
            }
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn given_variogram_is_exact_nonnegative_and_order_free(
        (xs, ys, zs) in samples(40), v in models(), rot in 0usize..40
    ) {
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap();
        let grid = Grid::cells(32, 32);
        let p = ok.predict_grid(&grid);
        let scale = v.gamma(45.0).max(1.0);
        prop_assert!(p.variance.iter().all(|&s| s >= -1e-9 * scale));
        for i in 0..xs.len() {
            let k = ys[i] as usize * 32 + xs[i] as usize;
            prop_assert!((p.mean[k] - zs[i]).abs() <= 1e-9 * zs[i].abs());
            prop_assert!(p.variance[k].abs() <= 1e-9 * scale);
        }
        // The same samples in another order give the same map.
        let n = xs.len();
        let r = rot % n;
        let rotate = |a: &[f64]| a[r..].iter().chain(&a[..r]).copied().collect::<Vec<_>>();
        let ok2 = OrdinaryKriging::new(&rotate(&xs), &rotate(&ys), &rotate(&zs), v).unwrap();
        let p2 = ok2.predict_grid(&grid);
        for k in 0..1024 {
            prop_assert!((p.mean[k] - p2.mean[k]).abs() <= 1e-8);
            prop_assert!((p.variance[k] - p2.variance[k]).abs() <= 1e-8 * scale);
        }
        // Grid and point paths agree; weights sum to 1 and reproduce the mean.
        let (tx, ty) = (7.5, 11.25);
        let pt = ok.predict(tx, ty).unwrap();
        let w = ok.weights(tx, ty).unwrap();
        let sum: f64 = w.weights.iter().sum();
        prop_assert!((sum - 1.0).abs() <= 1e-9);
        let m: f64 = w.weights.iter().zip(&zs).map(|(a, b)| a * b).sum();
        prop_assert!((m - pt.mean).abs() <= 1e-8);
        let q = ok.predict(14.0, 3.0).unwrap();
        prop_assert!((q.mean - p.mean[3 * 32 + 14]).abs() <= 1e-9);
        prop_assert!((q.variance - p.variance[3 * 32 + 14]).abs() <= 1e-9 * scale);
    }

    #[test]
    fn fitted_model_is_exact_and_nonnegative((xs, ys, zs) in samples(30)) {
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::new(ModelKind::Spherical)).unwrap();
        let p = ok.predict_grid(&Grid::cells(32, 32));
        let scale = ok.variogram().sill().unwrap().max(1.0);
        prop_assert!(p.variance.iter().all(|&s| s >= -1e-9 * scale));
        for i in 0..xs.len() {
            let k = ys[i] as usize * 32 + xs[i] as usize;
            prop_assert!((p.mean[k] - zs[i]).abs() <= 1e-9 * zs[i].abs());
        }
    }

    #[test]
    fn constant_values_give_a_constant_model((xs, ys, _) in samples(20), c in 10.0f64..30.0) {
        let zs = vec![c; xs.len()];
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::default()).unwrap();
        prop_assert!(ok.is_constant());
        prop_assert_eq!(ok.variogram().sill(), Some(0.0));
        let p = ok.predict_grid(&Grid::cells(32, 32));
        prop_assert!(p.mean.iter().all(|&m| m == c));
        prop_assert!(p.variance.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn duplicates_are_an_error((xs, ys, zs) in samples(10), v in models()) {
        let mut xs = xs; let mut ys = ys; let mut zs = zs;
        xs.push(xs[0]); ys.push(ys[0]); zs.push(zs[0] + 1.0);
        let e = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap_err();
        let is_duplicate = matches!(e, GeostatError::DuplicatePoint { first: 0, .. });
        prop_assert!(is_duplicate);
    }

    #[test]
    fn collinear_points_krige(n in 3usize..20, slope in -2i32..3, v in models()) {
        let xs: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let ys: Vec<f64> = (0..n).map(|i| (5 + slope * i as i32) as f64).collect();
        let zs: Vec<f64> = (0..n).map(|i| 20.0 + (i as f64 * 0.7).sin()).collect();
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap();
        let p = ok.predict(3.5, 9.0).unwrap();
        prop_assert!(p.mean.is_finite() && p.variance >= -1e-9);
        let fit = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::default()).unwrap();
        prop_assert!(fit.predict(0.0, 5.0).unwrap().mean.is_finite());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Grids of any shape and spacing (vector body and scalar tail of the
    /// kernel, the on-grid table and the generic path) agree with
    /// predictions point by point.
    #[test]
    fn grid_and_point_paths_agree(
        (xs, ys, zs) in samples(25), v in models(),
        nx in 1usize..40, ny in 1usize..12, spacing in prop_oneof![Just(1.0), 0.5f64..3.0]
    ) {
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap();
        let grid = Grid::new(0.0, spacing, nx, 0.0, spacing, ny).unwrap();
        let g = ok.predict_grid(&grid);
        grid_matches_points(&ok, &grid, &g, v.gamma(45.0).max(1.0))?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Samples on the nodes of a grid of any shape (the on-grid path, whose
    /// right-hand sides come from a table by cell offset) agree with
    /// predictions point by point.
    #[test]
    fn on_grid_samples_agree_with_points(
        nx in 2usize..41, ny in 2usize..14, pick in proptest::collection::vec(any::<proptest::sample::Index>(), 3..30),
        v in models(), seed in 0u64..1000
    ) {
        let mut cells: Vec<usize> = pick.iter().map(|i| i.index(nx * ny)).collect();
        cells.sort_unstable();
        cells.dedup();
        prop_assume!(cells.len() >= 2);
        let xs: Vec<f64> = cells.iter().map(|c| (c % nx) as f64).collect();
        let ys: Vec<f64> = cells.iter().map(|c| (c / nx) as f64).collect();
        let zs: Vec<f64> = cells.iter().map(|&c| 20.0 + ((c as u64 * 7919 + seed) % 97) as f64 / 20.0).collect();
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap();
        let grid = Grid::cells(nx, ny);
        let g = ok.predict_grid(&grid);
        grid_matches_points(&ok, &grid, &g, v.gamma(60.0).max(1.0))?;
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let v = Variogram::Spherical {
        psill: 1.0,
        range: 5.0,
        nugget: 0.0,
    };
    let e = OrdinaryKriging::new(&[0.0, 1.0], &[0.0], &[1.0, 2.0], v).unwrap_err();
    assert!(matches!(e, GeostatError::LengthMismatch { .. }));
    let e = OrdinaryKriging::new(&[0.0, f64::NAN], &[0.0, 1.0], &[1.0, 2.0], v).unwrap_err();
    assert!(matches!(
        e,
        GeostatError::NonFinite {
            field: "xs",
            index: 1,
            ..
        }
    ));
    let e = OrdinaryKriging::new(&[], &[], &[], v).unwrap_err();
    assert!(matches!(e, GeostatError::TooFewPoints { .. }));
    let e = OrdinaryKriging::new(&[0.0], &[0.0], &[1.0], FitOptions::default()).unwrap_err();
    assert!(matches!(e, GeostatError::TooFewPoints { needed: 2, .. }));
    let zero = Variogram::Spherical {
        psill: 0.0,
        range: 5.0,
        nugget: 0.0,
    };
    let e = OrdinaryKriging::new(&[0.0, 1.0, 2.0], &[0.0; 3], &[1.0, 2.0, 3.0], zero).unwrap_err();
    assert!(matches!(e, GeostatError::SingularSystem { .. }));
    let bad = Variogram::Power {
        scale: 1.0,
        exponent: 2.5,
        nugget: 0.0,
    };
    assert!(OrdinaryKriging::new(&[0.0, 1.0], &[0.0; 2], &[1.0, 2.0], bad).is_err());
    let ok = OrdinaryKriging::new(&[0.0, 1.0], &[0.0; 2], &[1.0, 2.0], v).unwrap();
    assert!(ok.predict(f64::INFINITY, 0.0).is_err());
    let mut m = [0.0; 2];
    let mut s = [0.0; 1];
    assert!(
        ok.predict_points_into(&[0.0, 1.0], &[0.0, 1.0], &mut m, &mut s)
            .is_err()
    );
}

/// Reliability issue, "misleading messages": huge coordinates, points
/// 1e-300 apart and a singular system each get a message that says what
/// is wrong and what to do.
#[test]
fn messages_name_the_cause_in_few_characters() {
    // 15 points at 1e300: distances overflow; before, "a variogram fit needs
    // at least 2, got 0".
    let xs: Vec<f64> = (0..15).map(|i| 1e300 * (i + 1) as f64 / 15.0).collect();
    let ys: Vec<f64> = (0..15).map(|i| ((i * 7) % 15) as f64).collect();
    let zs: Vec<f64> = (0..15).map(|i| i as f64).collect();
    let e = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::default()).unwrap_err();
    assert!(matches!(
        e,
        GeostatError::CoordinateRange {
            field: "xs",
            index: 0,
            ..
        }
    ));
    assert!(e.to_string().contains("rescale"), "{e}");
    // Points 1e-300 apart: a short message, not 300 digits.
    let xs: Vec<f64> = (0..15).map(|i| 1e-300 * i as f64).collect();
    let e = OrdinaryKriging::new(&xs, &[0.0; 15], &zs, FitOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(msg.len() < 200 && msg.contains("1e-300 apart"), "{msg}");
    // Far targets are refused too.
    let ok = OrdinaryKriging::new(
        &[0.0, 1.0, 2.0],
        &[0.0; 3],
        &[1.0, 2.0, 4.0],
        FitOptions::default(),
    )
    .unwrap();
    assert!(matches!(
        ok.predict(1e200, 0.0),
        Err(GeostatError::CoordinateRange { field: "x", .. })
    ));
    // A singular system names the variogram, whether given or fitted.
    let zero = Variogram::Spherical {
        psill: 0.0,
        range: 5.0,
        nugget: 0.0,
    };
    let e = OrdinaryKriging::new(&[0.0, 1.0, 2.0], &[0.0; 3], &[1.0, 2.0, 3.0], zero).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("given variogram spherical (psill 0, range 5, nugget 0)")
            && msg.contains("4 equations"),
        "{msg}"
    );
}

/// Models built on a pool's threads wake the pool for the prediction that
/// follows (a job that waits for work): built and predicted many times in a
/// row there, as the evaluation's episodes do, and on a pool of one
/// thread, nothing hangs and every prediction is the one-thread one.
#[test]
fn models_built_in_a_pool_predict_as_one_thread() {
    use ipp_geostat::Parallelism;
    let n = 40;
    let xs: Vec<f64> = (0..n).map(|i| ((i * 7) % 32) as f64).collect();
    let ys: Vec<f64> = (0..n).map(|i| ((i * 11 + i / 32) % 32) as f64).collect();
    let zs: Vec<f64> = (0..n).map(|i| 20.0 + (i as f64 * 0.37).sin()).collect();
    let v = Variogram::Spherical {
        psill: 1.0,
        range: 12.0,
        nugget: 0.01,
    };
    let grid = Grid::cells(32, 32);
    let want = OrdinaryKriging::new(&xs, &ys, &zs, v)
        .unwrap()
        .with_parallelism(Parallelism::Sequential)
        .predict_grid(&grid);
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let got: Vec<_> = pool.install(|| {
            use rayon::prelude::*;
            (0..24)
                .into_par_iter()
                .map(|_| {
                    OrdinaryKriging::new(&xs, &ys, &zs, v)
                        .unwrap()
                        .predict_grid(&grid)
                })
                .collect()
        });
        for p in got {
            assert_eq!(p, want);
        }
    }
    // Built back to back without predicting (a cross-validation's loop):
    // each model's wake-up finds the last one's still waiting and does not
    // pile up behind it (an earlier version nested each waiting job in the
    // previous one and overflowed the helper's stack).
    let small = (&xs[..16], &ys[..16], &zs[..16]);
    for threads in [2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            for _ in 0..30_000 {
                assert!(OrdinaryKriging::new(small.0, small.1, small.2, v).is_ok());
            }
        });
    }
}

/// The kriging issue, "both cores": predictions are bit-identical whatever
/// the thread count and whichever block a target falls in (the last
/// partial block takes the vector path, not a scalar tail), for scattered
/// samples and samples on grid nodes, on grids whose width is no multiple
/// of the vector block.
#[test]
fn predictions_are_bit_identical_across_threads_and_blocks() {
    use ipp_geostat::Parallelism;
    let n = 300;
    let xs: Vec<f64> = (0..n).map(|i| ((i * 37) % 97) as f64 + 0.5).collect();
    let ys: Vec<f64> = (0..n).map(|i| ((i * 53) % 89) as f64 + 0.25).collect();
    let zs: Vec<f64> = (0..n).map(|i| 20.0 + (i as f64 * 0.37).sin()).collect();
    // The same samples moved onto grid nodes (the planners' case).
    let mut seen = std::collections::HashSet::new();
    let (mut nxs, mut nys, mut nzs) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let c = (xs[i].floor(), ys[i].floor());
        if seen.insert((c.0 as i64, c.1 as i64)) {
            nxs.push(c.0);
            nys.push(c.1);
            nzs.push(zs[i]);
        }
    }
    let v = Variogram::Spherical {
        psill: 1.0,
        range: 30.0,
        nugget: 0.01,
    };
    let grid = Grid::cells(100, 90);
    for (xs, ys, zs) in [(&xs, &ys, &zs), (&nxs, &nys, &nzs)] {
        let ok = OrdinaryKriging::new(xs, ys, zs, v).unwrap();
        let seq = ok.clone().with_parallelism(Parallelism::Sequential);
        let want = seq.predict_grid(&grid);
        // From outside any pool (this thread takes blocks with the global
        // pool's threads), whatever the size.
        let outside = ok.clone().with_parallelism(Parallelism::Split);
        for g in [&grid, &Grid::cells(20, 15)] {
            let (a, b) = (seq.predict_grid(g), outside.predict_grid(g));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.mean), bits(&b.mean));
            assert_eq!(bits(&a.variance), bits(&b.variance));
        }
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let split = ok.clone().with_parallelism(Parallelism::Split);
            let got = pool.install(|| ok.predict_grid(&grid));
            // Split whatever the size, on a small grid too.
            let small = Grid::cells(20, 15);
            let (a, b) = (
                seq.predict_grid(&small),
                pool.install(|| split.predict_grid(&small)),
            );
            assert!(
                a.mean
                    .iter()
                    .zip(&b.mean)
                    .all(|(x, y)| x.to_bits() == y.to_bits())
            );
            assert!(
                a.variance
                    .iter()
                    .zip(&b.variance)
                    .all(|(x, y)| x.to_bits() == y.to_bits())
            );
            assert!(
                want.mean
                    .iter()
                    .zip(&got.mean)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
            assert!(
                want.variance
                    .iter()
                    .zip(&got.variance)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
        // A target alone (a tail of one) and inside a batch: same bits.
        let tx: Vec<f64> = (0..77).map(|k| k as f64 * 1.3 + 0.1).collect();
        let ty: Vec<f64> = (0..77).map(|k| 88.0 - k as f64).collect();
        let (mut m, mut s) = (vec![0.0; 77], vec![0.0; 77]);
        ok.predict_points_into(&tx, &ty, &mut m, &mut s).unwrap();
        for k in [0, 31, 32, 76] {
            let p = ok.predict(tx[k], ty[k]).unwrap();
            assert_eq!(p.mean.to_bits(), m[k].to_bits(), "target {k}");
            assert_eq!(p.variance.to_bits(), s[k].to_bits(), "target {k}");
        }
    }
}

/// The kriging issue, item 5: the `serde` feature reads and writes the
/// value types with PyKrige's names, and a grid read from JSON is checked.
#[cfg(feature = "serde")]
#[test]
fn value_types_round_trip_through_serde() {
    use ipp_geostat::{Anisotropy, KrigingOptions};
    let v: Variogram =
        serde_json::from_str(r#"{"model": "spherical", "psill": 1.5, "range": 12, "nugget": 0}"#)
            .unwrap();
    assert_eq!(
        v,
        Variogram::Spherical {
            psill: 1.5,
            range: 12.0,
            nugget: 0.0
        }
    );
    let text = serde_json::to_string(&Variogram::Linear {
        slope: 2.0,
        nugget: 0.5,
    })
    .unwrap();
    assert_eq!(text, r#"{"model":"linear","slope":2.0,"nugget":0.5}"#);
    assert!(
        serde_json::from_str::<Variogram>(r#"{"model": "linear", "slope": 1, "range": 2}"#)
            .is_err()
    );
    let g = Grid::new(0.0, 0.5, 4, 10.0, 1.0, 3).unwrap();
    let back: Grid = serde_json::from_str(&serde_json::to_string(&g).unwrap()).unwrap();
    assert_eq!(back, g);
    let bad = r#"{"x0": 0, "dx": 0, "nx": 4, "y0": 0, "dy": 1, "ny": 3}"#;
    assert!(
        serde_json::from_str::<Grid>(bad)
            .unwrap_err()
            .to_string()
            .contains("spacing")
    );
    let o: KrigingOptions =
        serde_json::from_str(r#"{"anisotropy": {"scaling": 2, "angle": 30}}"#).unwrap();
    assert_eq!(
        o.anisotropy,
        Some(Anisotropy {
            scaling: 2.0,
            angle: 30.0
        })
    );
    assert!(o.exact_values);
    let xs = [1.0, 5.0, 9.0, 3.0, 7.0];
    let ys = [2.0, 8.0, 3.0, 6.0, 1.0];
    let zs = [20.1, 21.4, 19.8, 20.9, 20.0];
    let ok = OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::default()).unwrap();
    let report = ok.fit_report().unwrap();
    let json = serde_json::to_value(report).unwrap();
    assert!(json["variogram"]["model"] == "spherical" && json["cost"].is_number());
}

/// The kriging issue, item 4: a singular system is an error naming the
/// variogram, unless the opt-in nugget floor is set; then the nugget is
/// raised, the model reports it, and predictions are finite.
#[test]
fn a_nugget_floor_rescues_a_singular_system_and_is_reported() {
    use ipp_geostat::KrigingOptions;
    // A smooth gaussian model with no nugget over dense samples: the
    // system is numerically singular.
    let xs: Vec<f64> = (0..120).map(|i| (i % 12) as f64 * 0.1).collect();
    let ys: Vec<f64> = (0..120).map(|i| (i / 12) as f64 * 0.1).collect();
    let zs: Vec<f64> = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x * 3.0).sin() + y)
        .collect();
    let v = Variogram::Gaussian {
        psill: 1.0,
        range: 50.0,
        nugget: 0.0,
    };
    let e = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap_err();
    assert!(matches!(e, GeostatError::SingularSystem { .. }), "{e}");
    assert!(
        e.to_string()
            .contains("gaussian (psill 1, range 50, nugget 0)"),
        "{e}"
    );
    let opts = KrigingOptions {
        nugget_floor: Some(1e-3),
        ..KrigingOptions::default()
    };
    let ok = OrdinaryKriging::with_options(&xs, &ys, &zs, v, &opts).unwrap();
    assert_eq!(ok.nugget_raised(), Some(0.0));
    assert_eq!(ok.variogram().nugget(), 1e-3);
    let p = ok.predict(0.55, 0.45).unwrap();
    assert!(p.mean.is_finite() && p.variance.is_finite());
    // A system that factors keeps its variogram: the floor is a fallback.
    let fine = Variogram::Spherical {
        psill: 1.0,
        range: 0.5,
        nugget: 0.0,
    };
    let ok = OrdinaryKriging::with_options(&xs, &ys, &zs, fine, &opts).unwrap();
    assert_eq!((ok.nugget_raised(), ok.variogram().nugget()), (None, 0.0));
}

fn local_options(k: usize) -> ipp_geostat::KrigingOptions {
    ipp_geostat::KrigingOptions {
        neighbors: Some(k),
        ..ipp_geostat::KrigingOptions::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Local kriging (the kriging issue, item 2): exact at the samples,
    /// variance not negative, the weights sum to 1 and vanish outside the
    /// k nearest, grid = points; and k at or above n is global kriging, to
    /// the bit.
    #[test]
    fn local_kriging_is_exact_and_k_at_least_n_is_global(
        (xs, ys, zs) in samples(40), v in models(), k in 1usize..12,
    ) {
        let n = xs.len();
        let local = OrdinaryKriging::with_options(&xs, &ys, &zs, v, &local_options(k)).unwrap();
        prop_assert_eq!(local.neighbors(), (k < n).then_some(k));
        for i in 0..n {
            let p = local.predict(xs[i], ys[i]).unwrap();
            prop_assert!((p.mean - zs[i]).abs() <= 1e-9 * zs[i].abs(), "sample {i}");
            prop_assert!(p.variance.abs() <= 1e-9, "sample {i}");
        }
        let grid = Grid::cells(12, 10);
        let g = local.predict_grid(&grid);
        prop_assert!(g.variance.iter().all(|&s| s >= -1e-9));
        grid_matches_points(&local, &grid, &g, 100.0)?;
        let w = local.weights(5.5, 4.25).unwrap();
        prop_assert!((w.weights.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        prop_assert!(w.weights.iter().filter(|&&x| x != 0.0).count() <= k);
        let global = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap();
        let big = OrdinaryKriging::with_options(&xs, &ys, &zs, v, &local_options(n + k)).unwrap();
        prop_assert_eq!(big.predict_grid(&grid), global.predict_grid(&grid));
    }
}

/// Local predictions are bit-identical whatever the thread count, block
/// and the targets solved before (a reused factorization or variogram
/// value is the one computing it again gives).
#[test]
fn local_predictions_are_bit_identical_across_threads_and_order() {
    use ipp_geostat::Parallelism;
    let n = 2000;
    let xs: Vec<f64> = (0..n)
        .map(|i| ((i * 37) % 997) as f64 * 0.1 + 0.05)
        .collect();
    let ys: Vec<f64> = (0..n)
        .map(|i| ((i * 53) % 991) as f64 * 0.09 + 0.02)
        .collect();
    let zs: Vec<f64> = (0..n).map(|i| 20.0 + (i as f64 * 0.37).sin()).collect();
    let v = Variogram::Exponential {
        psill: 1.0,
        range: 20.0,
        nugget: 0.01,
    };
    let ok = OrdinaryKriging::with_options(&xs, &ys, &zs, v, &local_options(16)).unwrap();
    let grid = Grid::cells(100, 90);
    let want = ok
        .clone()
        .with_parallelism(Parallelism::Sequential)
        .predict_grid(&grid);
    let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let got = pool.install(|| ok.predict_grid(&grid));
        assert!(same(&want.mean, &got.mean) && same(&want.variance, &got.variance));
    }
    // Each node alone, in reverse order: the same bits.
    for t in (0..grid.len()).rev().step_by(97) {
        let p = ok.predict(grid.x(t % 100), grid.y(t / 100)).unwrap();
        assert_eq!(p.mean.to_bits(), want.mean[t].to_bits(), "node {t}");
        assert_eq!(p.variance.to_bits(), want.variance[t].to_bits(), "node {t}");
    }
}

/// Local kriging's own errors: k = 0, duplicates found by the tree (the
/// pair the global check names).
#[test]
fn local_kriging_rejects_bad_input() {
    let v = Variogram::Linear {
        slope: 1.0,
        nugget: 0.0,
    };
    let (xs, ys, zs) = (
        [0.0, 1.0, 2.0, 1.0],
        [0.0, 1.0, 0.0, 1.0],
        [1.0, 2.0, 3.0, 4.0],
    );
    let e = OrdinaryKriging::with_options(&xs, &ys, &zs, v, &local_options(0)).unwrap_err();
    assert!(e.to_string().contains("neighbors = 0"), "{e}");
    let e = OrdinaryKriging::with_options(&xs, &ys, &zs, v, &local_options(2)).unwrap_err();
    assert!(
        matches!(
            e,
            GeostatError::DuplicatePoint {
                first: 1,
                second: 3,
                ..
            }
        ),
        "{e:?}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Universal kriging without drift terms is ordinary kriging; with a
    /// drift it is exact at the samples and its variance is not negative
    /// and not below the ordinary model's (the drift's coefficients are
    /// estimated too).
    #[test]
    fn universal_kriging_extends_ordinary_kriging((xs, ys, zs) in samples(30), v in models()) {
        use ipp_geostat::{UniversalKriging, UniversalOptions};
        let grid = Grid::cells(8, 8);
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, v).unwrap().predict_grid(&grid);
        let uk = UniversalKriging::new(&xs, &ys, &zs, &[], v, &UniversalOptions::default()).unwrap();
        let p = uk.predict_grid(&grid, &[]).unwrap();
        for t in 0..grid.len() {
            prop_assert!((p.mean[t] - ok.mean[t]).abs() <= 1e-9 * ok.mean[t].abs().max(1.0));
            prop_assert!((p.variance[t] - ok.variance[t]).abs() <= 1e-8 * ok.variance[t].abs().max(1.0));
        }
        let cov: Vec<f64> = xs.iter().zip(&ys).map(|(x, y)| (x * 0.2).sin() + 0.05 * y).collect();
        if let Ok(uk) = UniversalKriging::new(&xs, &ys, &zs, &[&cov], v, &UniversalOptions::default()) {
            let (m, s) = uk.predict_points(&xs, &ys, &[&cov]).unwrap();
            for i in 0..xs.len() {
                prop_assert!((m[i] - zs[i]).abs() <= 1e-8 * zs[i].abs(), "sample {i}");
                prop_assert!(s[i].abs() <= 1e-8);
            }
            // Samples on the nodes of a 32 x 32 grid (the by-offset path)
            // agree with the same targets as points.
            let full = Grid::cells(32, 32);
            let fcov: Vec<f64> = (0..1024).map(|t| ((t % 32) as f64 * 0.2).sin() + 0.05 * (t / 32) as f64).collect();
            let g = uk.predict_grid(&full, &[&fcov]).unwrap();
            let px: Vec<f64> = (0..1024).map(|t| (t % 32) as f64).collect();
            let py: Vec<f64> = (0..1024).map(|t| (t / 32) as f64).collect();
            let (pm, pv) = uk.predict_points(&px, &py, &[&fcov]).unwrap();
            for t in 0..1024 {
                prop_assert!((g.mean[t] - pm[t]).abs() <= 1e-9 * pm[t].abs().max(1.0), "node {t}");
                prop_assert!((g.variance[t] - pv[t]).abs() <= 1e-9 * pv[t].abs().max(1.0), "node {t}");
            }
            let gcov: Vec<f64> = (0..64).map(|t| ((t % 8) as f64 * 0.2).sin() + 0.05 * (t / 8) as f64).collect();
            let q = uk.predict_grid(&grid, &[&gcov]).unwrap();
            for t in 0..grid.len() {
                prop_assert!(q.variance[t] >= ok.variance[t] - 1e-8 * ok.variance[t].abs().max(1.0), "node {t}");
            }
        }
    }
}

/// Universal kriging's input errors name the drift: wrong counts and
/// lengths, dependent terms, too few samples.
#[test]
fn universal_kriging_rejects_bad_drift() {
    use ipp_geostat::{UniversalKriging, UniversalOptions};
    let v = Variogram::Linear {
        slope: 1.0,
        nugget: 0.1,
    };
    let o = UniversalOptions::default();
    let (xs, ys, zs) = (
        [0.0, 1.0, 2.0, 3.0],
        [0.0, 2.0, 1.0, 3.0],
        [1.0, 2.0, 3.0, 4.0],
    );
    let d = [0.5, 0.1, 0.9, 0.3];
    let msg = |r: Result<UniversalKriging, GeostatError>| r.unwrap_err().to_string();
    assert!(msg(UniversalKriging::new(&xs, &ys, &zs, &[&d[..3]], v, &o)).contains("has 3 values"));
    assert!(
        msg(UniversalKriging::new(&xs, &ys, &zs, &[&[2.0; 4]], v, &o))
            .contains("linearly dependent")
    );
    let e = msg(UniversalKriging::new(
        &xs,
        &ys,
        &zs,
        &[&d, &[1.0, f64::NAN, 0.0, 1.0]],
        v,
        &o,
    ));
    assert!(e.contains("term 1[1]"), "{e}");
    let e = msg(UniversalKriging::new(
        &xs[..2],
        &ys[..2],
        &zs[..2],
        &[&d[..2], &[3.0, 1.0]],
        v,
        &o,
    ));
    assert!(e.contains("at least 3"), "{e}");
    let uk = UniversalKriging::new(&xs, &ys, &zs, &[&d], v, &o).unwrap();
    let e = uk
        .predict_points(&[0.5], &[0.5], &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("0 drift terms given, the model has 1"), "{e}");
    let e = uk
        .predict_grid(&Grid::cells(3, 3), &[&[0.0; 8]])
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected 9"), "{e}");
}

/// Values the drift explains exactly: the map is the fitted drift, with
/// variance 0 (the drift's all-values-equal rule), not a singular system.
#[test]
fn universal_kriging_of_values_the_drift_explains() {
    use ipp_geostat::{UniversalKriging, UniversalOptions};
    let xs = [0.0, 3.0, 7.0, 2.0, 9.0, 5.0];
    let ys = [1.0, 4.0, 2.0, 8.0, 6.0, 0.0];
    let d: Vec<f64> = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x * 0.3_f64).sin() + y)
        .collect();
    let zs: Vec<f64> = d.iter().map(|v| 2.0 + 3.0 * v).collect();
    let o = UniversalOptions::default();
    let uk = UniversalKriging::new(&xs, &ys, &zs, &[&d], FitOptions::default(), &o).unwrap();
    assert!(uk.is_exact_drift());
    let (m, s) = uk.predict_points(&[4.0], &[4.0], &[&[7.5]]).unwrap();
    assert!((m[0] - (2.0 + 3.0 * 7.5)).abs() < 1e-9, "{}", m[0]);
    assert_eq!(s[0], 0.0);
}

/// `predict_grid` reuses the thread's scratch space from its previous
/// call: across models of other sizes (with and without the split), grids
/// of other shapes and spacings (samples on their nodes or not), and a grid
/// too large for the scratch to be kept, every prediction equals one made
/// with fresh scratch space.
#[test]
fn predict_grid_reusing_scratch_matches_fresh() {
    let model = |n: usize, seed: usize| {
        let xs: Vec<f64> = (0..n).map(|i| ((i * 7 + seed) % 32) as f64).collect();
        let ys: Vec<f64> = (0..n)
            .map(|i| ((i * 11 + i / 32 + 3 * seed) % 32) as f64)
            .collect();
        let zs: Vec<f64> = (0..n)
            .map(|i| 20.0 + (i as f64 * 0.37 + seed as f64).sin())
            .collect();
        OrdinaryKriging::new(&xs, &ys, &zs, FitOptions::default()).unwrap()
    };
    let grids = [
        Grid::cells(32, 32),
        Grid::cells(20, 17),
        Grid::new(0.0, 0.5, 80, 0.0, 0.5, 70).unwrap(),
        Grid::cells(400, 400),
        Grid::cells(32, 32),
        Grid::cells(5, 1),
    ];
    for (k, grid) in grids.iter().enumerate() {
        for (n, seed) in [(15, k), (50, k + 1), (6, k + 2)] {
            let ok = model(n, seed);
            let mut fresh = GridPrediction::default();
            ok.predict_grid_into(grid, &mut fresh);
            assert_eq!(ok.predict_grid(grid), fresh, "n = {n} on grid {k}");
        }
    }
}
