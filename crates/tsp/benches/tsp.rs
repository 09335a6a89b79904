//! Solvers side by side on random open paths of 8 and 14 nodes (GS-TSP's
//! queue sizes). `cargo bench -p ipp-tsp`

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use ipp_tsp::{Annealing, Problem, Solver};
use rand::{RngExt, SeedableRng, rngs::StdRng};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("open_path");
    for n in [8usize, 14] {
        let mut rng = StdRng::seed_from_u64(1);
        let pts: Vec<(f64, f64)> = (0..n)
            .map(|_| (rng.random_range(0.0..32.0), rng.random_range(0.0..32.0)))
            .collect();
        let d: Vec<f64> = (0..n * n)
            .map(|k| {
                let (a, b) = (pts[k / n], pts[k % n]);
                ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
            })
            .collect();
        let p = Problem::new(&d, n, 0, None).unwrap();
        for (name, s) in [
            ("exact", Solver::Exact),
            ("nearest", Solver::NearestNeighbor),
            ("two_opt", Solver::TwoOpt),
            ("or_opt", Solver::OrOpt),
            ("annealing", Solver::Annealing(Annealing::default())),
        ] {
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                let mut rng = StdRng::seed_from_u64(2);
                b.iter(|| black_box(s.solve(&p, &mut rng)))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
