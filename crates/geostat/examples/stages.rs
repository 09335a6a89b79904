//! Each stage of "fit a spherical variogram, predict the grid" timed on
//! its own, for the roofline table of docs/benchmarks.md
//! (`scripts/roofline.sh` runs it and divides by the machine's bounds).
//!
//! `cargo run --release -p ipp-geostat --example stages -- N GRID REPS`
//! prints one JSON object per stage: its median time (microseconds) and
//! its operation count. Samples at distinct nodes of a `GRID x GRID` grid
//! (seeded), a smooth field. The prediction is timed on this thread
//! (`sequential`), split over rayon's pool whatever its size (`split`:
//! set `RAYON_NUM_THREADS`), and as the model decides (`auto`).

use std::hint::black_box;
use std::time::Instant;

use ipp_geostat::{
    ExperimentalVariogram, FitOptions, Grid, GridPrediction, ModelKind, OrdinaryKriging,
    Parallelism, fit_variogram,
};
use rand::{SeedableRng, rngs::StdRng, seq::SliceRandom};

fn samples(n: usize, side: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut cells: Vec<usize> = (0..side * side).collect();
    cells.shuffle(&mut StdRng::seed_from_u64(0));
    let xs: Vec<f64> = cells[..n].iter().map(|c| (c % side) as f64).collect();
    let ys: Vec<f64> = cells[..n].iter().map(|c| (c / side) as f64).collect();
    let s = side as f64 / 32.0;
    let zs = xs
        .iter()
        .zip(&ys)
        .map(|(&x, &y)| 20.0 + 2.0 * (x / (6.0 * s)).sin() * (y / (7.0 * s)).cos() + 0.05 * x / s)
        .collect();
    (xs, ys, zs)
}

/// Median seconds of `reps` calls (after `reps / 10 + 1` warm-up calls).
fn median<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    for _ in 0..reps / 10 + 1 {
        black_box(f());
    }
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            black_box(f());
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn print(n: usize, side: usize, stage: &str, secs: f64, ops: f64, unit: &str) {
    println!(
        "{{\"n\": {n}, \"grid\": {side}, \"stage\": \"{stage}\", \"median_us\": {:.3}, \"ops\": {ops:.0}, \"unit\": \"{unit}\"}}",
        secs * 1e6
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let [n, side, reps] = args[..] else {
        return Err("usage: stages N GRID REPS".into());
    };
    if n < 3 || n > side * side || reps == 0 {
        return Err("need 3 <= N <= GRID^2 and REPS >= 1".into());
    }
    let (xs, ys, zs) = samples(n, side);
    let grid = Grid::cells(side, side);
    let opts = FitOptions::new(ModelKind::Spherical);
    let pairs = (n * (n - 1) / 2) as f64;
    let t = median(reps, || ExperimentalVariogram::new(&xs, &ys, &zs, 6));
    print(n, side, "pair binning", t, pairs, "pairs");
    let ev = ExperimentalVariogram::new(&xs, &ys, &zs, 6)?;
    let fit = fit_variogram(&ev, &opts)?;
    let t = median(reps, || fit_variogram(&ev, &opts));
    // Each iteration evaluates the model at every lag for the residuals
    // and once more per parameter for the 2-point Jacobian.
    let evals = (fit.iterations.max(1) * ev.lags.len() * (1 + 3)) as f64;
    print(n, side, "variogram fit", t, evals, "model evaluations");
    let given = fit.variogram;
    let t = median(reps, || OrdinaryKriging::new(&xs, &ys, &zs, given));
    let q = (n + 1) as f64;
    // The system's n(n-1)/2 variogram values, then LBL^T: q^3/6
    // multiply-adds.
    print(
        n,
        side,
        "factorisation",
        t,
        q * q * q / 6.0,
        "multiply-adds",
    );
    let ok = OrdinaryKriging::new(&xs, &ys, &zs, given)?;
    let m = (side * side) as f64;
    // Per target: the unit-triangular solve (q (q - 1) / 2) and the mean
    // and variance reductions (3 q).
    let per = q * (q - 1.0) / 2.0 + 3.0 * q;
    let mut out = GridPrediction::default();
    for (name, p) in [
        ("grid prediction (sequential)", Parallelism::Sequential),
        ("grid prediction (split)", Parallelism::Split),
        ("grid prediction (auto)", Parallelism::Rayon),
    ] {
        let model = ok.clone().with_parallelism(p);
        let t = median(reps, || {
            model.predict_grid_into(&grid, &mut out);
            out.variance[0]
        });
        print(n, side, name, t, m * per, "multiply-adds");
    }
    let t = median(reps, || {
        let ok = OrdinaryKriging::new(&xs, &ys, &zs, opts.clone())?;
        ok.predict_grid_into(&grid, &mut out);
        Ok::<f64, ipp_geostat::GeostatError>(out.variance[0])
    });
    print(n, side, "fit + grid (auto)", t, 0.0, "-");
    Ok(())
}
