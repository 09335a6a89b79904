//! Every solver against brute force on small random instances.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ipp_tsp::*;
use proptest::prelude::*;
use rand::{SeedableRng, rngs::StdRng};

fn brute(p: &Problem<'_>) -> f64 {
    fn rec(p: &Problem<'_>, path: &mut Vec<usize>, used: &mut [bool], best: &mut f64) {
        if path.len() == p.len() {
            if p.end().is_none_or(|e| path[path.len() - 1] == e) {
                *best = best.min(path_cost(p, path));
            }
            return;
        }
        for v in 0..p.len() {
            if !used[v] {
                used[v] = true;
                path.push(v);
                rec(p, path, used, best);
                path.pop();
                used[v] = false;
            }
        }
    }
    let mut used = vec![false; p.len()];
    used[p.start()] = true;
    let mut best = f64::INFINITY;
    rec(p, &mut vec![p.start()], &mut used, &mut best);
    best
}

fn points(n: usize) -> impl Strategy<Value = Vec<(f64, f64)>> {
    proptest::collection::vec((0.0f64..32.0, 0.0f64..32.0), n)
}

fn matrix(pts: &[(f64, f64)]) -> Vec<f64> {
    let n = pts.len();
    (0..n * n)
        .map(|k| {
            let (a, b) = (pts[k / n], pts[k % n]);
            ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn solvers_against_brute_force(
        pts in (2usize..=9).prop_flat_map(points), fixed_end in any::<bool>(), seed in 0u64..1000
    ) {
        let n = pts.len();
        let d = matrix(&pts);
        let end = (fixed_end && n > 2).then_some(n - 1);
        let p = Problem::new(&d, n, 0, end).unwrap();
        let opt = brute(&p);
        let exact = held_karp(&p).unwrap();
        prop_assert!(is_valid(&p, &exact));
        prop_assert!((path_cost(&p, &exact) - opt).abs() <= 1e-9 * opt.max(1.0));
        let mut rng = StdRng::seed_from_u64(seed);
        for solver in [Solver::NearestNeighbor, Solver::TwoOpt, Solver::OrOpt,
                       Solver::Annealing(Annealing::default()), Solver::Exact] {
            let path = solver.solve(&p, &mut rng);
            prop_assert!(is_valid(&p, &path), "{solver:?}: {path:?}");
            prop_assert!(path_cost(&p, &path) >= opt - 1e-9);
        }
        // Local search never makes a path longer.
        let start = random_path(&p, &mut rng);
        prop_assert!(path_cost(&p, &two_opt(&p, start.clone())) <= path_cost(&p, &start) + 1e-12);
        prop_assert!(path_cost(&p, &or_opt(&p, start.clone())) <= path_cost(&p, &start) + 1e-12);
    }
}

#[test]
fn same_seed_same_path_and_bad_inputs_are_errors() {
    let pts: Vec<(f64, f64)> = (0..12)
        .map(|i| ((i * 7 % 12) as f64, (i * 5 % 12) as f64))
        .collect();
    let d = matrix(&pts);
    let p = Problem::new(&d, 12, 0, None).unwrap();
    let a = Solver::TwoOpt.solve(&p, &mut StdRng::seed_from_u64(3));
    let b = Solver::TwoOpt.solve(&p, &mut StdRng::seed_from_u64(3));
    assert_eq!(a, b);
    assert!(Problem::new(&d[..10], 12, 0, None).is_err());
    assert!(Problem::new(&d, 12, 12, None).is_err());
    assert!(Problem::new(&d, 12, 0, Some(0)).is_err());
    let mut bad = d.clone();
    bad[5] = f64::NAN;
    assert!(matches!(
        Problem::new(&bad, 12, 0, None),
        Err(TspError::BadDistance { i: 0, j: 5, .. })
    ));
    let big = vec![1.0; 17 * 17];
    assert!(held_karp(&Problem::new(&big, 17, 0, None).unwrap()).is_err());
}
