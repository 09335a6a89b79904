//! Fit + 32x32 prediction at n = 5, 15, 50 samples (the planners' sizes),
//! and the two halves separately, side by side in one run.
//!
//! `cargo bench -p ipp-geostat --bench kriging`

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use ipp_geostat::{
    ExperimentalVariogram, FitOptions, Grid, GridPrediction, ModelKind, OrdinaryKriging,
    fit_variogram,
};
use rand::{SeedableRng, rngs::StdRng, seq::SliceRandom};
use std::hint::black_box;

fn samples(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut cells: Vec<usize> = (0..1024).collect();
    cells.shuffle(&mut StdRng::seed_from_u64(0));
    let xs: Vec<f64> = cells[..n].iter().map(|c| (c % 32) as f64).collect();
    let ys: Vec<f64> = cells[..n].iter().map(|c| (c / 32) as f64).collect();
    let zs = xs
        .iter()
        .zip(&ys)
        .map(|(&x, &y)| 20.0 + 2.0 * (x / 6.0).sin() * (y / 7.0).cos() + 0.05 * x - 0.03 * y)
        .collect();
    (xs, ys, zs)
}

fn bench(c: &mut Criterion) {
    let grid = Grid::cells(32, 32);
    let opts = FitOptions::new(ModelKind::Spherical);
    let mut g = c.benchmark_group("krige_32x32");
    for n in [5usize, 15, 50] {
        let (xs, ys, zs) = samples(n);
        g.bench_with_input(BenchmarkId::new("fit_and_predict", n), &n, |b, _| {
            let mut out = GridPrediction::default();
            b.iter(|| {
                let ok = OrdinaryKriging::new(&xs, &ys, &zs, opts.clone()).unwrap();
                ok.predict_grid_into(&grid, &mut out);
                black_box(out.variance[517])
            })
        });
        g.bench_with_input(BenchmarkId::new("fit_only", n), &n, |b, _| {
            b.iter(|| black_box(OrdinaryKriging::new(&xs, &ys, &zs, opts.clone()).unwrap()))
        });
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, opts.clone()).unwrap();
        // The fit's parts: binning, the least-squares fit, the factorization.
        g.bench_with_input(BenchmarkId::new("experimental", n), &n, |b, _| {
            b.iter(|| black_box(ExperimentalVariogram::new(&xs, &ys, &zs, 6).unwrap()))
        });
        let ev = ExperimentalVariogram::new(&xs, &ys, &zs, 6).unwrap();
        g.bench_with_input(BenchmarkId::new("variogram_fit", n), &n, |b, _| {
            b.iter(|| black_box(fit_variogram(&ev, &opts).unwrap()))
        });
        let given = *ok.variogram();
        g.bench_with_input(BenchmarkId::new("factor_given", n), &n, |b, _| {
            b.iter(|| black_box(OrdinaryKriging::new(&xs, &ys, &zs, given).unwrap()))
        });
        g.bench_with_input(BenchmarkId::new("predict_only", n), &n, |b, _| {
            let mut out = GridPrediction::default();
            b.iter(|| {
                ok.predict_grid_into(&grid, &mut out);
                black_box(out.variance[517])
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
