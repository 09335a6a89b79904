//! The prediction kernels of [`OrdinaryKriging`](crate::OrdinaryKriging):
//! the factored system ([`Factor`]), the grid buffers kept between calls
//! ([`Scratch`]), and the per-target solves, blocks of targets fused with
//! the mean and variance sums (scattered targets, or grid rows whose
//! right-hand sides come from a table of `gamma` by cell offset).

use pulp::{Arch, Simd, WithSimd};

use crate::options::EXACT_EPS;
use crate::variogram::Variogram;

/// Number of targets solved per triangular-solve block.
pub(crate) const BLOCK: usize = 256;

/// Buffers of a grid prediction, kept between calls.
#[derive(Clone, Default)]
pub(crate) struct Scratch {
    /// The offset distances of [`Scratch::table`]'s entries (its layout).
    pub(crate) dist: Vec<f64>,
    pub(crate) dist_key: Option<(usize, usize, u64, u64)>,
    /// `-gamma` by cell offset, each grid row of offsets mirrored about
    /// offset 0: row `dy` holds offsets `dx = -(nx - 1)..=nx - 1` (`2 nx - 1`
    /// entries), so a sample's right-hand side on a grid row is one
    /// contiguous run of it.
    pub(crate) table: Vec<f64>,
    pub(crate) node_r: Vec<(usize, usize)>,
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Scratch")
    }
}

/// The factored kriging system and what each target's solve reads.
#[derive(Clone)]
pub(crate) struct Factor {
    /// Sample coordinates in pivot order; the row `constraint` is the border.
    pub(crate) px: Vec<f64>,
    pub(crate) py: Vec<f64>,
    pub(crate) constraint: usize,
    /// Original sample index of each pivot row (`usize::MAX` for the border).
    pub(crate) orig: Vec<usize>,
    /// `B^-1` as its diagonal and first superdiagonal.
    pub(crate) binv_diag: Vec<f64>,
    pub(crate) binv_off: Vec<f64>,
    /// `B^-1 L^-1 P [z; 0]`.
    pub(crate) w: Vec<f64>,
    /// Strict lower part of `-L`, row-major packed (row `r` at `r (r-1) / 2`).
    pub(crate) lpack: Vec<f64>,
    /// The same in the kernel's grouped layout
    /// ([`crate::simd::group_offset`]).
    pub(crate) lgroups: Vec<f64>,
}

impl std::fmt::Debug for Factor {
    /// The size only: the factorization itself is n^2 numbers (102 MB of
    /// text at n = 2000).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Factor {{ equations: {} }}", self.px.len())
    }
}

impl Factor {
    /// `A^-1 b` for the right-hand side `col` in pivot order (as
    /// [`rhs_column`] writes it), in place, in pivot order: `L^-1`, `B^-1`,
    /// then `L^-T` (a forward and a backward substitution with `lpack`).
    pub(crate) fn solve(&self, col: &mut [f64]) {
        let n1 = col.len();
        let row = |r: usize| &self.lpack[r * r.saturating_sub(1) / 2..][..r];
        for r in 1..n1 {
            let s: f64 = row(r).iter().zip(&col[..r]).map(|(l, y)| l * y).sum();
            col[r] += s;
        }
        // B^-1 in place: `prev` keeps the row above's y.
        let mut prev = 0.0;
        for r in 0..n1 {
            let y = col[r];
            let mut z = self.binv_diag[r] * y;
            if r + 1 < n1 {
                z += self.binv_off[r] * col[r + 1];
            }
            if r > 0 {
                z += self.binv_off[r - 1] * prev;
            }
            col[r] = z;
            prev = y;
        }
        for r in (1..n1).rev() {
            let x = col[r];
            for (c, l) in row(r).iter().enumerate() {
                col[c] += l * x;
            }
        }
    }

    pub(crate) fn kernel(&self) -> crate::simd::Kernel<'_> {
        crate::simd::Kernel {
            lpack: &self.lpack,
            lg: &self.lgroups,
            w: &self.w,
            bd: &self.binv_diag,
            bo: &self.binv_off,
        }
    }
}

/// Distances of every pair `i < j` (PyKrige's pdist order); `Err((i, j))`
/// for the first pair within [`EXACT_EPS`] (a duplicate sample).
pub(crate) fn pair_distances(xs: &[f64], ys: &[f64]) -> Result<Vec<f64>, (usize, usize)> {
    let n = xs.len();
    let mut d = vec![0.0; n * n.saturating_sub(1) / 2];
    // The squares row by row into slices, then the square roots in one
    // pass (whole vectors: rows are short), then the duplicates' test.
    let mut k = 0;
    for i in 0..n {
        let (xi, yi) = (xs[i], ys[i]);
        let row = &mut d[k..k + n - 1 - i];
        for ((dv, &xj), &yj) in row.iter_mut().zip(&xs[i + 1..]).zip(&ys[i + 1..]) {
            *dv = (xi - xj).powi(2) + (yi - yj).powi(2);
        }
        k += n - 1 - i;
    }
    sqrt_in_place(&mut d);
    if let Some(k) = d.iter().position(|&v| v <= EXACT_EPS) {
        // Row i holds pairs (i, i + 1..n): find the row of entry k.
        let (mut i, mut start) = (0, 0);
        while start + (n - 1 - i) <= k {
            start += n - 1 - i;
            i += 1;
        }
        return Err((i, i + 1 + k - start));
    }
    Ok(d)
}

/// Replaces every entry of `v` by its square root, in the CPU's widest
/// vectors (a vector square root is correctly rounded, as `f64::sqrt`: the
/// same bits in every width).
pub(crate) fn sqrt_in_place(v: &mut [f64]) {
    struct Roots<'a>(&'a mut [f64]);
    impl WithSimd for Roots<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: Simd>(self, simd: S) {
            let (head, tail) = S::as_mut_simd_f64s(self.0);
            for x in head {
                *x = simd.sqrt_f64s(*x);
            }
            for x in tail {
                *x = x.sqrt();
            }
        }
    }
    Arch::new().dispatch(Roots(v));
}

/// `B^-1` of an `LBL^T` factorization (`B` as its diagonal and
/// subdiagonal) as its diagonal and first superdiagonal; `Err(pivot)` where
/// a 1x1 pivot or a 2x2 block's determinant is at rounding level of the
/// matrix's largest entry `scale` (the system is singular there).
pub(crate) fn invert_b(
    diag: &[f64],
    sub: &[f64],
    scale: f64,
) -> Result<(Vec<f64>, Vec<f64>), usize> {
    let n1 = diag.len();
    let mut binv_diag = vec![0.0; n1];
    let mut binv_off = vec![0.0; n1];
    let tol = n1 as f64 * f64::EPSILON * scale;
    let mut i = 0;
    while i < n1 {
        let s = if i + 1 < n1 { sub[i] } else { 0.0 };
        if s == 0.0 {
            let di = diag[i];
            if di.is_nan() || di.abs() <= tol {
                return Err(i);
            }
            binv_diag[i] = 1.0 / di;
            i += 1;
        } else {
            let (d0, d1) = (diag[i], diag[i + 1]);
            let det = d0 * d1 - s * s;
            if det.is_nan() || det.abs() <= tol * tol {
                return Err(i);
            }
            binv_diag[i] = d1 / det;
            binv_diag[i + 1] = d0 / det;
            binv_off[i] = -s / det;
            i += 2;
        }
    }
    Ok((binv_diag, binv_off))
}

/// The permuted right-hand side of the target `(tx, ty)` (in the
/// factored samples' space) into `col`: `-gamma` of each distance, 0 at a
/// sample when `exact`, 1 in the constraint row. Two loops keep the
/// `exact` test out of the inner loop.
#[inline(always)]
pub(crate) fn rhs_column(f: &Factor, v: Variogram, exact: bool, tx: f64, ty: f64, col: &mut [f64]) {
    if exact {
        for r in 0..col.len() {
            let d = ((tx - f.px[r]).powi(2) + (ty - f.py[r]).powi(2)).sqrt();
            col[r] = if d <= EXACT_EPS { 0.0 } else { -v.gamma(d) };
        }
    } else {
        for r in 0..col.len() {
            let d = ((tx - f.px[r]).powi(2) + (ty - f.py[r]).powi(2)).sqrt();
            col[r] = -v.gamma(d);
        }
    }
    col[f.constraint] = 1.0;
}

thread_local! {
    /// Each pool thread's block buffer, kept between blocks and calls: a
    /// buffer made per block (or per rayon split) was a fresh allocation,
    /// page faults and cold cache each time (at n = 300 on 200 x 200, the
    /// split path on one thread was 10% slower than the sequential one).
    static BUFFER: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

thread_local! {
    /// The scratch space of this thread's last
    /// [`OrdinaryKriging::predict_grid`](crate::OrdinaryKriging::predict_grid):
    /// its offset distances (kept by grid) and offset table serve the next
    /// call instead of being computed and allocated again.
    static SCRATCH: std::cell::Cell<Scratch> = const {
        std::cell::Cell::new(Scratch {
            dist: Vec::new(),
            dist_key: None,
            table: Vec::new(),
            node_r: Vec::new(),
        })
    };
}

/// Scratch space kept for a thread's next grid prediction at most: 128k
/// values (1 MB; a 32 x 32 grid uses about 4k: distances and table
/// 2,016 each). A larger grid's
/// is dropped with its prediction, not held by the thread.
const KEEP_SCRATCH: usize = 1 << 17;

/// This thread's scratch space from its last grid prediction (empty if
/// none, or if it is in use).
pub(crate) fn take_scratch() -> Scratch {
    SCRATCH.with(std::cell::Cell::take)
}

/// Keeps `s` for this thread's next grid prediction, if it is small enough.
pub(crate) fn keep_scratch(s: Scratch) {
    let values = s.dist.capacity() + s.table.capacity() + 2 * s.node_r.capacity();
    if values <= KEEP_SCRATCH {
        SCRATCH.with(|c| c.set(s));
    }
}

/// Runs `f` on this thread's buffer of at least `len` values (their
/// contents left from earlier use; callers write what they read), or on a
/// fresh one if the buffer is in use (never, as the solves do not nest).
pub(crate) fn with_buffer<R>(len: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    BUFFER.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            if buf.len() < len {
                buf.resize(len, 0.0);
            }
            f(&mut buf[..len])
        }
        Err(_) => f(&mut vec![0.0; len]),
    })
}

/// Runs `solve(b, mean_chunk, variance_chunk)` on every chunk of `chunk`
/// targets, split over rayon's pool. On one of the pool's threads, by
/// rayon's work stealing. From outside the pool (a program's main thread,
/// Python's) the calling thread works too: it takes chunks from a shared
/// counter from the start, as do the pool threads it wakes (in an
/// `in_place_scope`), so a thread that wakes late takes fewer chunks
/// instead of holding the others up; a plain parallel iterator would hand
/// every chunk to the pool and sleep until it finished. Each chunk's
/// arithmetic is the same whichever thread runs it.
fn split_chunks(
    mean: &mut [f64],
    variance: &mut [f64],
    chunk: usize,
    solve: impl Fn(usize, &mut [f64], &mut [f64]) + Sync,
) {
    use rayon::prelude::*;
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    if rayon::current_thread_index().is_some() {
        mean.par_chunks_mut(chunk)
            .zip(variance.par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(b, (mc, vc))| solve(b, mc, vc));
        return;
    }
    // Each chunk behind its own lock, taken once by the thread that
    // claims its index (never contended).
    let chunks: Vec<Mutex<(&mut [f64], &mut [f64])>> = mean
        .chunks_mut(chunk)
        .zip(variance.chunks_mut(chunk))
        .map(Mutex::new)
        .collect();
    let next = AtomicUsize::new(0);
    let work = || {
        loop {
            let b = next.fetch_add(1, Ordering::Relaxed);
            let Some(c) = chunks.get(b) else { break };
            let mut guard = c.lock().unwrap_or_else(|e| e.into_inner());
            let (mc, vc) = &mut *guard;
            solve(b, mc, vc);
        }
    };
    let helpers = rayon::current_num_threads()
        .min(chunks.len())
        .saturating_sub(1);
    rayon::in_place_scope(|s| {
        for _ in 0..helpers {
            s.spawn(|_| work());
        }
        work();
    });
}

/// How long [`warm_pool`]'s helpers wait for work.
const WARM: std::time::Duration = std::time::Duration::from_micros(200);

/// [`warm_pool`]'s jobs now waiting for work, in every pool.
static WAITING: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// Wakes the pool's other threads ahead of a split that is likely to
/// follow (a global model's fit and factorisation, then its prediction):
/// up to one job per other thread waits up to [`WARM`] for work, polling
/// about once a microsecond ([`rayon::yield_now`]), runs the first job it
/// finds and returns; while as many wait, nothing more is spawned. A
/// sleeping pool thread takes tens of microseconds to wake on a VM
/// (measured on a Zen 5 VM, n = 50 on 32 x 32: the split's helper started
/// its first chunk 20-31 us after the split began, median of 2,000 calls,
/// about the time the calling thread needed for the whole prediction
/// alone); woken during the fit, it starts within microseconds. A job run
/// by the thread that spawned it (a busy pool's own deque) returns at once.
pub(crate) fn warm_pool() {
    use std::sync::atomic::Ordering::{AcqRel, Relaxed};
    let helpers = rayon::current_num_threads().saturating_sub(1);
    if WAITING
        .fetch_update(AcqRel, Relaxed, |w| (w < helpers).then_some(w + 1))
        .is_err()
    {
        return;
    }
    struct Done;
    impl Drop for Done {
        fn drop(&mut self) {
            WAITING.fetch_sub(1, AcqRel);
        }
    }
    let me = rayon::current_thread_index();
    rayon::spawn(move || {
        let _done = Done;
        if rayon::current_thread_index() == me {
            return;
        }
        let start = std::time::Instant::now();
        while start.elapsed() < WARM {
            match rayon::yield_now() {
                Some(rayon::Yield::Executed) | None => return,
                Some(rayon::Yield::Idle) => {
                    for _ in 0..64 {
                        std::hint::spin_loop();
                    }
                }
            }
        }
    });
}

/// Solves `m` targets in blocks: `fill(t, col)` writes target `t`'s
/// permuted right-hand side into `col`; mean and variance come out. With
/// `parallel`, the blocks are shared out on rayon's pool.
pub(crate) fn solve_blocks(
    f: &Factor,
    m: usize,
    mean: &mut [f64],
    variance: &mut [f64],
    parallel: bool,
    fill: impl Fn(usize, &mut [f64]) + Sync,
) {
    let n1 = f.px.len();
    let block = BLOCK.min(m.max(1));
    let ld = crate::simd::stride(block);
    let kernel = f.kernel();
    if parallel {
        split_chunks(&mut mean[..m], &mut variance[..m], BLOCK, |b, mc, vc| {
            with_buffer(ld * n1 + n1, |buf| {
                let (y, col) = buf.split_at_mut(ld * n1);
                solve_block(&kernel, ld, b * BLOCK, mc, vc, y, col, &fill);
            })
        });
    } else {
        let mut y = vec![0.0; ld * n1];
        let mut col = vec![0.0; n1];
        let mut start = 0;
        while start < m {
            let cols = BLOCK.min(m - start);
            let (mc, vc) = (
                &mut mean[start..start + cols],
                &mut variance[start..start + cols],
            );
            solve_block(&kernel, ld, start, mc, vc, &mut y, &mut col, &fill);
            start += cols;
        }
    }
}

/// One block of [`solve_blocks`]: targets `start..start + mean.len()`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn solve_block<F: Fn(usize, &mut [f64])>(
    kernel: &crate::simd::Kernel<'_>,
    ld: usize,
    start: usize,
    mean: &mut [f64],
    variance: &mut [f64],
    y: &mut [f64],
    col: &mut [f64],
    fill: &F,
) {
    let cols = mean.len();
    for c in 0..cols {
        fill(start + c, col);
        for (r, &v) in col.iter().enumerate() {
            y[r * ld + c] = v;
        }
    }
    crate::simd::solve_reduce(kernel, y, ld, cols, mean, variance);
}

/// Grid targets, samples on grid nodes: the right-hand sides are stored
/// row-major (one row per pivot row, one column per target) so that filling
/// them is one slice copy per sample and grid row (the mirrored table
/// row of the offset, from the sample's column), and the mean and variance
/// are sums over rows of contiguous, vectorisable loops. With `parallel`,
/// the blocks of grid rows are shared out on rayon's pool.
pub(crate) fn solve_grid_rows(
    f: &Factor,
    nx: usize,
    ny: usize,
    sc: &Scratch,
    parallel: bool,
    mean: &mut [f64],
    variance: &mut [f64],
) {
    // A block of targets small enough to stay in L2 and below the size
    // at which the allocator maps fresh pages, a whole number of the
    // widest vector blocks (64 targets), so that every block runs full
    // whatever the grid's width (chunks of whole grid rows, 200 targets on
    // a 200-wide grid, computed 208 and wasted 4%).
    const TARGETS: usize = 256;
    let (table, node_r) = (&sc.table, &sc.node_r);
    let n1 = node_r.len();
    let len = nx * ny;
    let cap = TARGETS.min(len.max(1));
    let ld = crate::simd::stride(cap);
    let kernel = f.kernel();
    // rhs[r * ld..][..cols] is pivot row r of the right-hand sides of the
    // chunk's targets t0..t0 + cols (row-major over the grid): a run of
    // the table for each grid row the chunk spans.
    let solve = |t0: usize, mean: &mut [f64], variance: &mut [f64], rhs: &mut [f64]| {
        let cols = mean.len();
        pulp::Arch::new().dispatch(FillRuns {
            table,
            node_r,
            constraint: f.constraint,
            rhs: &mut *rhs,
            ld,
            cols,
            nx,
            t0,
        });
        crate::simd::solve_reduce(&kernel, rhs, ld, cols, mean, variance);
    };
    if parallel {
        split_chunks(&mut mean[..len], &mut variance[..len], cap, |b, mc, vc| {
            with_buffer(ld * n1, |rhs| solve(b * cap, mc, vc, rhs))
        });
    } else {
        with_buffer(ld * n1, |rhs| {
            for (b, (mc, vc)) in mean[..len]
                .chunks_mut(cap)
                .zip(variance[..len].chunks_mut(cap))
                .enumerate()
            {
                solve(b * cap, mc, vc, rhs);
            }
        });
    }
}

/// The right-hand sides of a chunk of grid targets from the offset table
/// ([`Scratch::table`]): pivot row `r` of targets `t0..t0 + cols` (row-major
/// over the grid) at `rhs[r * ld..]`, a run of the table for each grid row
/// the chunk spans, the border row all ones. The runs are copied in whole
/// vectors in the dispatched code instead of a `memcpy` call each (n = 50
/// on 32 x 32: 1,632 runs of 32 values per prediction; the sequential
/// prediction 46.3-48.7 us against 47.7-49.3 in the faster half of sixteen
/// alternations on a Zen 5 VM; n = 15 unchanged).
struct FillRuns<'a> {
    table: &'a [f64],
    node_r: &'a [(usize, usize)],
    constraint: usize,
    rhs: &'a mut [f64],
    ld: usize,
    cols: usize,
    nx: usize,
    t0: usize,
}

impl pulp::WithSimd for FillRuns<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let Self {
            table,
            node_r,
            constraint,
            rhs,
            ld,
            cols,
            nx,
            t0,
        } = self;
        let width = 2 * nx - 1;
        let (tj0, ti0) = (t0 / nx, t0 % nx);
        for (r, &(i, j)) in node_r.iter().enumerate() {
            let dst = &mut rhs[r * ld..r * ld + cols];
            if r == constraint {
                dst.fill(1.0);
                continue;
            }
            let (mut tj, mut ti, mut done) = (tj0, ti0, 0);
            while done < cols {
                let run = (nx - ti).min(cols - done);
                let start = tj.abs_diff(j) * width + (nx - 1 - i) + ti;
                let (dh, dt) = S::as_mut_simd_f64s(&mut dst[done..done + run]);
                let (sh, st) = S::as_simd_f64s(&table[start..start + run]);
                for (d, &s) in dh.iter_mut().zip(sh) {
                    *d = s;
                }
                for (d, &s) in dt.iter_mut().zip(st) {
                    *d = s;
                }
                (tj, ti, done) = (tj + 1, 0, done + run);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The distances are each pair's, in pdist order, and a duplicate is
    /// reported as the first pair within [`EXACT_EPS`] in that order.
    #[test]
    fn pair_distances_and_the_first_duplicate() {
        let xs: Vec<f64> = (0..23).map(|i| f64::from(i * 7 % 23)).collect();
        let ys: Vec<f64> = (0..23).map(|i| f64::from(i * i % 11) * 0.5).collect();
        let d = pair_distances(&xs, &ys).unwrap();
        let mut k = 0;
        for i in 0..23 {
            for j in i + 1..23 {
                let want = ((xs[i] - xs[j]).powi(2) + (ys[i] - ys[j]).powi(2)).sqrt();
                assert_eq!(d[k].to_bits(), want.to_bits());
                k += 1;
            }
        }
        for (a, b, c) in [(0, 1, 22), (3, 17, 20), (20, 21, 22), (5, 6, 7)] {
            let (mut x, mut y) = (xs.clone(), ys.clone());
            // Samples b and c both copy a: the first pair is (a, b).
            for t in [b, c] {
                x[t] = x[a];
                y[t] = y[a];
            }
            assert_eq!(pair_distances(&x, &y), Err((a, b)));
        }
    }
}
