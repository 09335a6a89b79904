//! Statistics over fields: per-field means, summaries, t-tests.

use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::EpisodeResult;

/// Which t-test compares two methods.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub enum TTest {
    /// Paired over fields (the same fields for both methods).
    #[default]
    Paired,
    /// Welch's unequal-variance test on the two samples of per-field means.
    Welch,
}

/// Mean of `v` (0 for empty).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Sample standard deviation (divisor n - 1; 0 below two values).
pub fn sample_std(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

fn two_sided(t: f64, df: f64) -> f64 {
    if !t.is_finite() {
        return if t.is_nan() { 1.0 } else { 0.0 };
    }
    match StudentsT::new(0.0, 1.0, df) {
        Ok(d) => (2.0 * (1.0 - d.cdf(t.abs()))).clamp(0.0, 1.0),
        Err(_) => 1.0,
    }
}

/// Two-sided p-value of `a` against `b` (per-field means, same order).
/// Identical samples give p = 1.
///
/// ```
/// use ipp_eval::stats::{p_value, TTest};
/// let a = [1.0, 2.0, 3.0, 4.0];
/// let b = [1.1, 2.2, 3.1, 4.3];
/// assert!(p_value(&a, &b, TTest::Paired) < 0.05);
/// assert_eq!(p_value(&a, &a, TTest::Paired), 1.0);
/// ```
pub fn p_value(a: &[f64], b: &[f64], test: TTest) -> f64 {
    match test {
        TTest::Paired => {
            let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
            let n = d.len();
            if n < 2 {
                return 1.0;
            }
            let (m, s) = (mean(&d), sample_std(&d));
            if s == 0.0 {
                return if m == 0.0 { 1.0 } else { 0.0 };
            }
            two_sided(m / (s / (n as f64).sqrt()), (n - 1) as f64)
        }
        TTest::Welch => {
            let (na, nb) = (a.len() as f64, b.len() as f64);
            if na < 2.0 || nb < 2.0 {
                return 1.0;
            }
            let (va, vb) = (sample_std(a).powi(2) / na, sample_std(b).powi(2) / nb);
            let diff = mean(a) - mean(b);
            if va + vb == 0.0 {
                return if diff == 0.0 { 1.0 } else { 0.0 };
            }
            let df = (va + vb).powi(2) / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
            two_sided(diff / (va + vb).sqrt(), df)
        }
    }
}

/// A t-test's statistic, degrees of freedom and two-sided p.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct TTestResult {
    /// t.
    pub t: f64,
    /// Degrees of freedom.
    pub df: f64,
    /// Two-sided p.
    pub p: f64,
}

/// Welch's t-test of `a` against `b`; `None` with fewer than two values
/// on a side or no variance.
///
/// ```
/// use ipp_eval::stats::welch;
/// let w = welch(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]).unwrap();
/// assert!((w.t + 3.674).abs() < 1e-3 && (w.df - 4.0).abs() < 1e-9 && w.p < 0.05);
/// ```
pub fn welch(a: &[f64], b: &[f64]) -> Option<TTestResult> {
    let (na, nb) = (a.len() as f64, b.len() as f64);
    if na < 2.0 || nb < 2.0 {
        return None;
    }
    let (va, vb) = (sample_std(a).powi(2) / na, sample_std(b).powi(2) / nb);
    if va + vb == 0.0 {
        return None;
    }
    let df = (va + vb).powi(2) / (va * va / (na - 1.0) + vb * vb / (nb - 1.0));
    let t = (mean(a) - mean(b)) / (va + vb).sqrt();
    Some(TTestResult {
        t,
        df,
        p: two_sided(t, df),
    })
}

/// Per-method, per-field means over runs of a record quantity at sample
/// `step` (1-based): `out[method][field]`.
pub fn per_field_means(
    results: &[EpisodeResult],
    n_methods: usize,
    n_fields: usize,
    step: usize,
    quantity: impl Fn(&ipp_planners::StepRecord) -> f64,
) -> Vec<Vec<f64>> {
    let mut sum = vec![vec![0.0; n_fields]; n_methods];
    let mut count = vec![vec![0usize; n_fields]; n_methods];
    for r in results {
        if let Some(rec) = r.records.get(step - 1) {
            sum[r.method][r.field] += quantity(rec);
            count[r.method][r.field] += 1;
        }
    }
    for (s, c) in sum.iter_mut().zip(&count) {
        for (v, &k) in s.iter_mut().zip(c) {
            *v = if k > 0 { *v / k as f64 } else { f64::NAN };
        }
    }
    sum
}
