//! The per-target kernel of a kriging prediction: forward substitution with
//! the unit lower factor, then the mean and variance reductions over the
//! solved rows of each vector block, over targets stored row-major
//! (`y[r * ld + t]` is pivot row `r` of target `t`'s right-hand side).
//! Vectorised across targets with `pulp` (runtime dispatch to AVX2/FMA where
//! the CPU has it), so no reduction is bound by add latency. Rows are
//! solved six at a time where they follow at least 16 solved rows (12
//! accumulators hide the FMA latency; the factor's entries left of each
//! group are stored column by column for it), else two at a time. Up to
//! 126 rows (every n <= 125) a block of targets is solved in one pass and
//! stays in L1; above, the substitution is tiled (panels of rows take the
//! rows solved before them a tile at a time, for every block), so a slab
//! of the factor read from L2 serves every block of the chunk instead of
//! the whole factor streaming from memory once per block. Every tiling
//! gives the same bits.

use pulp::{Arch, Simd, WithSimd};

/// The factor data the kernel needs.
pub(crate) struct Kernel<'a> {
    /// Strict lower part of `-L`, row-major packed: row `r` at `r (r - 1) / 2`.
    pub lpack: &'a [f64],
    /// The same entries left of each whole group of [`GROUP`] rows,
    /// column-major within the group (the layout of [`group_offset`]).
    pub lg: &'a [f64],
    /// `B^-1 L^-1 P [z; 0]`.
    pub w: &'a [f64],
    /// Diagonal and superdiagonal of `B^-1`.
    pub bd: &'a [f64],
    pub bo: &'a [f64],
}

struct Run<'a, 'b> {
    k: &'b Kernel<'a>,
    y: &'b mut [f64],
    ld: usize,
    cols: usize,
    mean: &'b mut [f64],
    variance: &'b mut [f64],
}

/// The row stride for blocks of up to `cols` targets: room for the last
/// vector block to run whole (every target then takes the same arithmetic,
/// whatever its position in a block), and off a multiple of 4 KiB so that
/// the rows do not all fall into the same cache sets.
pub(crate) fn stride(cols: usize) -> usize {
    cols.next_multiple_of(MAX_WIDTH) + 8
}

/// The widest vector block (8 vectors of 8 lanes, AVX-512).
const MAX_WIDTH: usize = 64;

/// Solves and reduces `cols` targets of `y` (row stride `ld`, at least
/// [`stride`]`(cols)`), writing `mean[..cols]` and `variance[..cols]`. The
/// columns of `y` past `cols` are scratch (finite values, overwritten).
pub(crate) fn solve_reduce(
    k: &Kernel<'_>,
    y: &mut [f64],
    ld: usize,
    cols: usize,
    mean: &mut [f64],
    variance: &mut [f64],
) {
    Arch::new().dispatch(Run {
        k,
        y,
        ld,
        cols,
        mean,
        variance,
    });
}

impl WithSimd for Run<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        // Two rows of V vectors of accumulators, two broadcasts and a load
        // must fit the register file: 32 vector registers with AVX-512 (8
        // lanes), 16 with AVX2. With V = 8 on AVX2 the inner loop spilled
        // its accumulators to the stack (measured on a Zen 1 VM, one core,
        // 32 x 32 lattice: n = 15 52 -> 42 us, n = 50 297 -> 227 us with
        // V = 4; 2, 3 and 6 were slower). The arithmetic of each target is
        // the same at every V.
        if lanes::<S>() >= 8 {
            let tile = tile(8 * lanes::<S>(), self.ld);
            block::<S, 8>(self, simd, PANEL, tile)
        } else {
            let tile = tile(4 * lanes::<S>(), self.ld);
            block::<S, 4>(self, simd, PANEL, tile)
        }
    }
}

/// The lanes of `S`'s vector of `f64`.
#[inline(always)]
pub(crate) fn lanes<S: Simd>() -> usize {
    core::mem::size_of::<S::f64s>() / core::mem::size_of::<f64>()
}

/// Rows per panel of the tiled forward substitution (whole groups).
const PANEL: usize = 21 * GROUP;

/// Rows solved together by [`group`]: `GROUP` rows of two vectors are 12
/// accumulators, enough to keep both FMA pipes busy through the FMA's
/// latency (two rows of four, 8 chains, ran at 76% of the peak in L1).
pub(crate) const GROUP: usize = 6;

/// The fewest solved rows a group takes: below, the group's set-up (12
/// accumulators loaded and stored, two halves) and its own triangle cost
/// more than two rows of four vectors (n = 5 and 15 on 32 x 32 were 10-18%
/// slower with groups everywhere).
const GROUP_MIN: usize = 16;

/// Where group `g` starts in the grouped layout of the factor
/// ([`Kernel::lg`], built by `Parts::negated_groups`): for each whole group
/// of [`GROUP`] rows (rows `GROUP g..GROUP (g + 1)`), its entries in
/// columns `0..GROUP g`, column by column, so that column `c` of group `g`
/// is at `group_offset(g) + GROUP c` and [`group`] reads one stream.
/// `group_offset(n1 / GROUP)` is the layout's length.
#[inline(always)]
pub(crate) fn group_offset(g: usize) -> usize {
    GROUP * GROUP * g * g.saturating_sub(1) / 2
}

/// The grouped layout ([`group_offset`]) of `lpack`'s `n1` rows: the
/// factor builds it from `L` directly (`Parts::negated_groups`); this is
/// the definition the tests hold it to.
#[cfg(test)]
pub(crate) fn group_rows(lpack: &[f64], n1: usize) -> Vec<f64> {
    let groups = n1 / GROUP;
    let mut lg = Vec::with_capacity(group_offset(groups));
    for g in 0..groups {
        let r0 = g * GROUP;
        let rows: [&[f64]; GROUP] = core::array::from_fn(|i| {
            let r = r0 + i;
            &lpack[r * r.saturating_sub(1) / 2..][..r0]
        });
        for c in 0..r0 {
            lg.extend(rows.iter().map(|row| row[c]));
        }
    }
    lg
}

/// A tile of one block's solved rows: at most this many bytes (so it stays
/// in L1) and rows spanning at most `TILE_SPAN` bytes of `y` (32 pages,
/// so its pages stay in the first-level TLB).
const TILE_BYTES: usize = 8 << 10;
const TILE_SPAN: usize = 128 << 10;

/// The fewest rows a tile takes. With AVX-512 a block is 64 targets wide
/// and [`TILE_BYTES`] would hold 16 of its rows: each [`group`] call then
/// loads and stores its 12 accumulators for 16 rows' FMAs (measured on a
/// Zen 5 VM, n = 1000 on 64 x 64, best of four alternating rounds: tiles
/// of 16 rows 54.1 / 34.7 ms sequential / split, 32 rows 51.9 / 27.2, 64
/// rows 52.5 / 26.9). AVX2's blocks are 16 wide (64 rows), so it is not
/// affected.
const TILE_MIN_ROWS: usize = 32;

/// The rows per tile for blocks `width` targets wide in rows of `ld`.
fn tile(width: usize, ld: usize) -> usize {
    (TILE_BYTES / (8 * width))
        .min(TILE_SPAN / (8 * ld.max(1)))
        .max(TILE_MIN_ROWS)
}

/// Rows `r` and `r + 1` (if `r + 1 < end`) of the block of `V` vectors at
/// column `c0` take the solved rows `js` (`y` viewed as vectors, row
/// stride `stride`): two rows at a time, so each solved row, loaded once,
/// feeds both rows' accumulators (half the loads per FMA). With `last`
/// (`js` then ends at `r`), row `r + 1` also takes row `r`, then solved.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rows<S: Simd, const V: usize>(
    simd: S,
    lpack: &[f64],
    y: &mut [f64],
    stride: usize,
    c0: usize,
    r: usize,
    end: usize,
    js: core::ops::Range<usize>,
    last: bool,
) {
    let lanes = lanes::<S>();
    let pair = r + 1 < end;
    let zero = simd.splat_f64s(0.0);
    let (all, _) = S::as_simd_f64s(&y[c0..]);
    let mut a0 = [zero; V];
    let mut a1 = [zero; V];
    a0.copy_from_slice(&all[r * stride..r * stride + V]);
    let l0 = &lpack[r * r.saturating_sub(1) / 2..][..r][js.clone()];
    // Whole rows of vectors (the rows before `r`), each at least V long (a
    // block runs only where `ld` holds its width), so the loops below index
    // without checks.
    assert!(stride >= V);
    let solved = all[js.start * stride..js.end * stride].chunks_exact(stride);
    if pair {
        a1.copy_from_slice(&all[(r + 1) * stride..(r + 1) * stride + V]);
        let l1 = &lpack[(r + 1) * r / 2..][..r + 1];
        for ((yc, &x0), &x1) in solved.zip(l0).zip(&l1[js]) {
            let (n0, n1) = (simd.splat_f64s(x0), simd.splat_f64s(x1));
            for v in 0..V {
                a0[v] = simd.mul_add_f64s(n0, yc[v], a0[v]);
                a1[v] = simd.mul_add_f64s(n1, yc[v], a1[v]);
            }
        }
        if last {
            let nl = simd.splat_f64s(l1[r]);
            for v in 0..V {
                a1[v] = simd.mul_add_f64s(nl, a0[v], a1[v]);
            }
        }
    } else {
        for (yc, &x0) in solved.zip(l0) {
            let n0 = simd.splat_f64s(x0);
            for v in 0..V {
                a0[v] = simd.mul_add_f64s(n0, yc[v], a0[v]);
            }
        }
    }
    let ld = stride * lanes;
    for (i, acc) in [a0, a1].iter().take(if pair { 2 } else { 1 }).enumerate() {
        let ri = r + i;
        let (row, _) = S::as_mut_simd_f64s(&mut y[ri * ld + c0..ri * ld + c0 + V * lanes]);
        row[..V].copy_from_slice(acc);
    }
}

/// Rows `r..r + GROUP` (a whole group, `r` a multiple of [`GROUP`]) of the
/// `W` vectors at column `c0` take the solved rows `js` (`lg` holds the
/// group's columns `js` in [`group_offset`]'s layout): each solved row loaded
/// once feeds 12 accumulators. With `last` (`js` then ends at `r`), the
/// group's own rows follow in order, each taking the rows above it in the
/// group. Every row takes the same FMAs in the same order as in [`rows`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn group<S: Simd, const W: usize>(
    simd: S,
    lg: &[f64],
    lpack: &[f64],
    y: &mut [f64],
    stride: usize,
    c0: usize,
    r: usize,
    js: core::ops::Range<usize>,
    last: bool,
) {
    let lanes = lanes::<S>();
    let zero = simd.splat_f64s(0.0);
    let (all, _) = S::as_simd_f64s(&y[c0..]);
    let mut a = [[zero; W]; GROUP];
    for (i, acc) in a.iter_mut().enumerate() {
        acc.copy_from_slice(&all[(r + i) * stride..(r + i) * stride + W]);
    }
    assert!(stride >= W);
    let solved = all[js.start * stride..js.end * stride].chunks_exact(stride);
    for (lk, yc) in lg.chunks_exact(GROUP).zip(solved) {
        let yv: [S::f64s; W] = core::array::from_fn(|v| yc[v]);
        for i in 0..GROUP {
            let b = simd.splat_f64s(lk[i]);
            for v in 0..W {
                a[i][v] = simd.mul_add_f64s(b, yv[v], a[i][v]);
            }
        }
    }
    if last {
        for i in 1..GROUP {
            let ri = r + i;
            let l = &lpack[ri * (ri - 1) / 2 + r..][..i];
            for m in 0..i {
                let b = simd.splat_f64s(l[m]);
                for v in 0..W {
                    a[i][v] = simd.mul_add_f64s(b, a[m][v], a[i][v]);
                }
            }
        }
    }
    let ld = stride * lanes;
    for (i, acc) in a.iter().enumerate() {
        let ri = r + i;
        let (row, _) = S::as_mut_simd_f64s(&mut y[ri * ld + c0..ri * ld + c0 + W * lanes]);
        row[..W].copy_from_slice(acc);
    }
}

/// Rows `r..end` of a panel, block of `V` vectors at column `c0`, take the solved rows
/// `js` (with `last`, `js.start` up to each row): whole groups by [`group`]
/// (in halves of two vectors) where a group starts, other rows two at a
/// time by [`rows`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn panel_rows<S: Simd, const V: usize>(
    simd: S,
    k: &Kernel<'_>,
    y: &mut [f64],
    stride: usize,
    c0: usize,
    mut r: usize,
    end: usize,
    js: core::ops::Range<usize>,
    last: bool,
) {
    let lanes = lanes::<S>();
    while r < end {
        let js = if last { js.start..r } else { js.clone() };
        if V.is_multiple_of(2)
            && r.is_multiple_of(GROUP)
            && r + GROUP <= end
            && js.len() >= GROUP_MIN
        {
            let g = r / GROUP;
            let lg = &k.lg[group_offset(g)..][..GROUP * r][GROUP * js.start..GROUP * js.end];
            for h in 0..V / 2 {
                group::<S, 2>(
                    simd,
                    lg,
                    k.lpack,
                    y,
                    stride,
                    c0 + 2 * h * lanes,
                    r,
                    js.clone(),
                    last,
                );
            }
            r += GROUP;
        } else {
            rows::<S, V>(simd, k.lpack, y, stride, c0, r, end, js, last);
            r += 2;
        }
    }
}

/// The mean and variance of the block of `V` vectors at column `c0`, its
/// rows solved: sums over the rows in row order (the same sums as when
/// they were fused into the substitution, which kept 3 V more vectors live
/// and spilled them on AVX2): the mean and `y^T B^-1 y` from B's diagonal,
/// then the 2x2 blocks' off-diagonal terms (few rows). Writes the block's
/// targets below `cols`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn reduce<S: Simd, const V: usize>(
    simd: S,
    k: &Kernel<'_>,
    y: &[f64],
    stride: usize,
    c0: usize,
    cols: usize,
    mean: &mut [f64],
    variance: &mut [f64],
) {
    let width = V * lanes::<S>();
    let n1 = k.w.len();
    let zero = simd.splat_f64s(0.0);
    let (all, _) = S::as_simd_f64s(&y[c0..]);
    let mut m = [zero; V];
    let mut q = [zero; V];
    for ((row, &w), &bd) in all.chunks(stride).zip(k.w).zip(k.bd) {
        let (wr, bd) = (simd.splat_f64s(w), simd.splat_f64s(bd));
        for v in 0..V {
            m[v] = simd.mul_add_f64s(wr, row[v], m[v]);
            q[v] = simd.mul_add_f64s(simd.mul_f64s(bd, row[v]), row[v], q[v]);
        }
    }
    let mut x = [zero; V];
    for ri in 1..n1 {
        if k.bo[ri - 1] != 0.0 {
            let bo = simd.splat_f64s(k.bo[ri - 1]);
            let (prev, acc) = (&all[(ri - 1) * stride..], &all[ri * stride..]);
            for v in 0..V {
                x[v] = simd.mul_add_f64s(simd.mul_f64s(bo, prev[v]), acc[v], x[v]);
            }
        }
    }
    let two = simd.splat_f64s(-2.0);
    let neg = simd.splat_f64s(-1.0);
    let mut var = [zero; V];
    for v in 0..V {
        var[v] = simd.mul_add_f64s(two, x[v], simd.mul_f64s(neg, q[v]));
    }
    if c0 + width <= cols {
        S::as_mut_simd_f64s(&mut mean[c0..c0 + width]).0[..V].copy_from_slice(&m);
        S::as_mut_simd_f64s(&mut variance[c0..c0 + width]).0[..V].copy_from_slice(&var);
    } else {
        let k = cols - c0;
        mean[c0..cols].copy_from_slice(&pulp::bytemuck::cast_slice::<_, f64>(&m)[..k]);
        variance[c0..cols].copy_from_slice(&pulp::bytemuck::cast_slice::<_, f64>(&var)[..k]);
    }
}

/// [`solve_reduce`] in blocks of `V` vectors of targets.
// Long: a numeric kernel, the forward substitution and the mean and variance sums of each block, one body for every vector width.
#[inline(always)]
fn block<S: Simd, const V: usize>(run: Run<'_, '_>, simd: S, panel: usize, tile: usize) {
    let lanes = lanes::<S>();
    let Run {
        k,
        y,
        ld,
        cols,
        mean,
        variance,
    } = run;
    let n1 = k.w.len();
    let width = V * lanes;
    // Whole vectors need rows that start on a vector boundary; the last
    // partial block runs whole when the stride leaves room for it (its
    // extra columns are scratch), so no target takes the scalar path.
    let vector = ld % lanes == 0;
    let full = if !vector {
        0
    } else if ld >= cols.next_multiple_of(width) {
        cols.next_multiple_of(width)
    } else {
        cols - cols % width
    };
    // The forward substitution, tiled for the cache: panels of `panel`
    // rows; each panel first takes the rows solved before it in tiles of
    // `tile` rows (a tile of every block's solved rows is read from L1 by
    // each of the panel's rows, and a panel-by-tile slab of the factor from
    // L2 by every block), then its own rows. Each row's accumulator takes
    // the same operations in the same order as in one pass (it is stored
    // between tiles, which is exact), so the results are bit-identical
    // whatever `panel` and `tile` are. After its last panel, each block's
    // mean and variance, its rows still in cache (with one panel, as
    // every n up to `panel`, in L1).
    let stride = ld / lanes;
    let mut p0: usize = 0;
    loop {
        let p1 = p0.saturating_add(panel).min(n1);
        let mut j0: usize = 0;
        while j0 < p0 {
            let j1 = j0.saturating_add(tile).min(p0);
            let mut c0 = 0;
            while c0 < full {
                panel_rows::<S, V>(simd, k, y, stride, c0, p0, p1, j0..j1, false);
                c0 += width;
            }
            j0 = j1;
        }
        let mut c0 = 0;
        while c0 < full {
            panel_rows::<S, V>(simd, k, y, stride, c0, p0, p1, p0..p0, true);
            if p1 == n1 {
                reduce::<S, V>(simd, k, y, stride, c0, cols, mean, variance);
            }
            c0 += width;
        }
        if p1 == n1 {
            break;
        }
        p0 = p1;
    }
    // Remaining targets (only without room for a whole last block), one
    // at a time.
    for t in full.min(cols)..cols {
        let (mut m, mut q, mut x, mut prev) = (0.0, 0.0, 0.0, 0.0);
        for r in 0..n1 {
            let lr = &k.lpack[r * r.saturating_sub(1) / 2..][..r];
            let mut acc = y[r * ld + t];
            for (c, &l) in lr.iter().enumerate() {
                acc += l * y[c * ld + t];
            }
            y[r * ld + t] = acc;
            m += k.w[r] * acc;
            q += k.bd[r] * acc * acc;
            if r > 0 {
                x += k.bo[r - 1] * prev * acc;
            }
            prev = acc;
        }
        mean[t] = m;
        variance[t] = -(q + 2.0 * x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng, rngs::StdRng};

    /// Runs [`block`] with `V` vectors on this CPU's widest vectors, in
    /// panels of `.1` rows and tiles of `.2`.
    struct Width<'a, 'b, const V: usize>(Run<'a, 'b>, usize, usize);

    impl<const V: usize> WithSimd for Width<'_, '_, V> {
        type Output = ();
        fn with_simd<S: Simd>(self, simd: S) {
            block::<S, V>(self.0, simd, self.1, self.2);
        }
    }

    fn run<const V: usize>(
        k: &Kernel<'_>,
        y: &[f64],
        ld: usize,
        cols: usize,
        (panel, tile): (usize, usize),
    ) -> Vec<u64> {
        let (mut y, mut mean, mut variance) = (y.to_vec(), vec![0.0; cols], vec![0.0; cols]);
        Arch::new().dispatch(Width::<V>(
            Run {
                k,
                y: &mut y,
                ld,
                cols,
                mean: &mut mean,
                variance: &mut variance,
            },
            panel,
            tile,
        ));
        mean.iter().chain(&variance).map(|v| v.to_bits()).collect()
    }

    /// One target at a time in scalar FMAs, each sum in row order: the
    /// arithmetic every kernel path must match bit for bit.
    fn reference(k: &Kernel<'_>, y: &[f64], ld: usize, cols: usize) -> Vec<u64> {
        let n1 = k.w.len();
        let (mut mean, mut variance) = (vec![0.0; cols], vec![0.0; cols]);
        for t in 0..cols {
            let mut s = vec![0.0; n1];
            for r in 0..n1 {
                let row = &k.lpack[r * r.saturating_sub(1) / 2..][..r];
                s[r] = row
                    .iter()
                    .zip(&s)
                    .fold(y[r * ld + t], |acc, (l, v)| l.mul_add(*v, acc));
            }
            let (mut m, mut q, mut x) = (0.0f64, 0.0f64, 0.0f64);
            for r in 0..n1 {
                m = k.w[r].mul_add(s[r], m);
                q = (k.bd[r] * s[r]).mul_add(s[r], q);
            }
            for r in 1..n1 {
                if k.bo[r - 1] != 0.0 {
                    x = (k.bo[r - 1] * s[r - 1]).mul_add(s[r], x);
                }
            }
            mean[t] = m;
            variance[t] = (-2.0f64).mul_add(x, -q);
        }
        mean.iter().chain(&variance).map(|v| v.to_bits()).collect()
    }

    /// The block width is chosen by the CPU's register file and the
    /// tiling by its caches; every width and tiling gives every target the
    /// same bits as one untiled pass (odd sizes, 2x2 pivots, tails, panels
    /// and tiles that do and do not divide the rows).
    #[test]
    fn every_width_and_tiling_same_bits() {
        let mut rng = StdRng::seed_from_u64(3);
        for (n1, cols) in [
            (1, 1),
            (2, 7),
            (6, 33),
            (16, 256),
            (17, 100),
            (51, 129),
            (150, 40),
            (253, 9),
            (301, 17),
        ] {
            let lpack: Vec<f64> = (0..n1 * (n1 - 1) / 2)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let w: Vec<f64> = (0..n1).map(|_| rng.random_range(-1.0..1.0)).collect();
            let bd: Vec<f64> = (0..n1).map(|_| rng.random_range(-1.0..1.0)).collect();
            let bo: Vec<f64> = (0..n1)
                .map(|i| {
                    if i % 3 == 1 {
                        rng.random_range(-1.0..1.0)
                    } else {
                        0.0
                    }
                })
                .collect();
            let lg = group_rows(&lpack, n1);
            let k = Kernel {
                lpack: &lpack,
                lg: &lg,
                w: &w,
                bd: &bd,
                bo: &bo,
            };
            let ld = stride(cols);
            let y: Vec<f64> = (0..n1 * ld).map(|_| rng.random_range(-1.0..1.0)).collect();
            let one = (usize::MAX, usize::MAX);
            let a = run::<4>(&k, &y, ld, cols, one);
            assert_eq!(a, reference(&k, &y, ld, cols), "{n1} rows, {cols} targets");
            for (panel, tile) in [
                one,
                (PANEL, tile(16, ld)),
                (2, 1),
                (3, 2),
                (6, 1),
                (7, 5),
                (12, 5),
                (64, 16),
                (126, 62),
            ] {
                let at =
                    |b: Vec<u64>| assert_eq!(a, b, "{n1} rows, {cols} targets, {panel} / {tile}");
                at(run::<8>(&k, &y, ld, cols, (panel, tile)));
                at(run::<4>(&k, &y, ld, cols, (panel, tile)));
                at(run::<2>(&k, &y, ld, cols, (panel, tile)));
            }
        }
    }
}
