//! Each stage of "fit a spherical variogram, predict the grid" timed on
//! its own, for the roofline table of docs/benchmarks.md
//! (`scripts/roofline.sh` runs it and divides by the machine's bounds).
//!
//! `cargo run --release -p ipp-geostat --example stages -- N GRID REPS`
//! prints one JSON object per stage: its median and minimum time
//! (microseconds; 20 interleaved rounds of REPS / 20 calls) and its
//! operation count. Samples at distinct nodes of a `GRID x GRID` grid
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

/// A stage: its name, operation count, unit and the call to time.
type Stage<'a> = (&'static str, f64, &'static str, Box<dyn FnMut() + 'a>);

/// Times the stages interleaved (this VM's speed drifts by tens of
/// percent between seconds): `rounds` rounds, each running every stage's
/// batch of `batch` calls; per stage, the median and the minimum over the
/// rounds of the batch's mean, in seconds.
fn time_stages(stages: &mut [Stage<'_>], rounds: usize, batch: usize) -> Vec<(f64, f64)> {
    let mut means: Vec<Vec<f64>> = vec![Vec::with_capacity(rounds); stages.len()];
    for (_, _, _, f) in stages.iter_mut() {
        for _ in 0..batch {
            f();
        }
    }
    for _ in 0..rounds {
        for (k, (_, _, _, f)) in stages.iter_mut().enumerate() {
            let s = Instant::now();
            for _ in 0..batch {
                f();
            }
            means[k].push(s.elapsed().as_secs_f64() / batch as f64);
        }
    }
    means
        .into_iter()
        .map(|mut m| {
            m.sort_by(f64::total_cmp);
            (m[m.len() / 2], m[0])
        })
        .collect()
}

fn print(n: usize, side: usize, stage: &str, (median, min): (f64, f64), ops: f64, unit: &str) {
    println!(
        "{{\"n\": {n}, \"grid\": {side}, \"stage\": \"{stage}\", \"median_us\": {:.3}, \"min_us\": {:.3}, \"ops\": {ops:.0}, \"unit\": \"{unit}\"}}",
        median * 1e6,
        min * 1e6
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
    let ev = ExperimentalVariogram::new(&xs, &ys, &zs, 6)?;
    let fit = fit_variogram(&ev, &opts)?;
    // Each iteration evaluates the model at every lag for the residuals
    // and once more per parameter for the 2-point Jacobian.
    let evals = (fit.iterations.max(1) * ev.lags.len() * (1 + 3)) as f64;
    let given = fit.variogram;
    let ok = OrdinaryKriging::new(&xs, &ys, &zs, given)?;
    let q = (n + 1) as f64;
    let m = (side * side) as f64;
    // Per target: the unit-triangular solve (q (q - 1) / 2) and the mean
    // and variance reductions (3 q).
    let per = m * (q * (q - 1.0) / 2.0 + 3.0 * q);
    let models: Vec<OrdinaryKriging> = [
        Parallelism::Sequential,
        Parallelism::Split,
        Parallelism::Rayon,
    ]
    .into_iter()
    .map(|p| ok.clone().with_parallelism(p))
    .collect();
    let mut outs: Vec<GridPrediction> = (0..4).map(|_| GridPrediction::default()).collect();
    let (o, rest) = outs.split_at_mut(1);
    let (o1, rest) = rest.split_at_mut(1);
    let (o2, o3) = rest.split_at_mut(1);
    let (xs_, ys_, zs_) = (&xs, &ys, &zs);
    let mut stages: Vec<Stage<'_>> = vec![
        (
            "pair binning",
            pairs,
            "pairs",
            Box::new(|| {
                black_box(ExperimentalVariogram::new(xs_, ys_, zs_, 6).ok());
            }),
        ),
        (
            "variogram fit",
            evals,
            "model evaluations",
            Box::new(|| {
                black_box(fit_variogram(&ev, &opts).ok());
            }),
        ),
        // The system's variogram values, then LBL^T: q^3/6 multiply-adds.
        (
            "factorisation",
            q * q * q / 6.0,
            "multiply-adds",
            Box::new(|| {
                black_box(OrdinaryKriging::new(xs_, ys_, zs_, given).ok());
            }),
        ),
        (
            "grid prediction (sequential)",
            per,
            "multiply-adds",
            Box::new(|| {
                models[0].predict_grid_into(&grid, &mut o[0]);
                black_box(o[0].variance[0]);
            }),
        ),
        (
            "grid prediction (split)",
            per,
            "multiply-adds",
            Box::new(|| {
                models[1].predict_grid_into(&grid, &mut o1[0]);
                black_box(o1[0].variance[0]);
            }),
        ),
        (
            "grid prediction (auto)",
            per,
            "multiply-adds",
            Box::new(|| {
                models[2].predict_grid_into(&grid, &mut o2[0]);
                black_box(o2[0].variance[0]);
            }),
        ),
        (
            "fit + grid (auto)",
            0.0,
            "-",
            Box::new(|| {
                if let Ok(ok) = OrdinaryKriging::new(xs_, ys_, zs_, opts.clone()) {
                    ok.predict_grid_into(&grid, &mut o3[0]);
                    black_box(o3[0].variance[0]);
                }
            }),
        ),
    ];
    let batch = reps.div_ceil(20).max(1);
    let times = time_stages(&mut stages, 20, batch);
    for ((name, ops, unit, _), t) in stages.iter().zip(times) {
        print(n, side, name, t, *ops, unit);
    }
    Ok(())
}
