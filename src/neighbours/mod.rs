//! Neighbour search: cell-linked list with cells of the kernel support, Morton-ordered sort, CSR neighbour list
//! (rows ascending, or in the gather's order: [`RowOrder`]).
//!
//! # The rule
//!
//! Particles `a != b` are neighbours when
//! `|min-image(x_a - x_b)| < kappa * h_ab` with `h_ab = (h_a + h_b) / 2`
//! (strict `<`: a pair exactly at the support radius is *not* a neighbour pair).
//! The minimum image is taken on the periodic axes of the [`Domain`]. The test
//! is evaluated as `dx² + dy² < (kappa h_ab)²` (with a `hypot` fallback when
//! `(kappa h_ab)²` would overflow or underflow). [`NeighbourSearch::build`] and
//! [`brute_force`] evaluate the very same floating-point expression, so their
//! results are identical, not merely close; for positions inside the periodic
//! box the minimum image is exact and antisymmetric, so the relation is exactly
//! symmetric.
//!
//! # The grid
//!
//! The gather's cells have a side of at least half the largest support radius
//! `kappa * max(h)` (plus a relative safety margin of 1e-6 so that rounding can
//! never put a neighbour pair three cells apart), so only the 5 × 5 block of
//! cells around a particle is searched; the Morton order uses cells of the
//! support (a reach of one cell, 3 × 3). On a periodic axis of period `L` the
//! axis holds `floor(L / side)` cells and cell indices wrap; on an open axis
//! the grid spans the particles' bounding box. `L >= 2 kappa max(h)` is
//! required (else the minimum image would be ambiguous,
//! [`NeighbourError::PeriodTooShort`]); periods giving fewer cells than the
//! block are handled (the wrapped block is de-duplicated).
//!
//! The grid is capped at 2^21 cells per axis and at `max(8 n, 4096)` cells in
//! all: a bounding box that would need more (a few particles far away from the
//! rest) gets coarser cells. That keeps the result exact and the memory O(n);
//! only the search gets slower, in proportion to the coarsening.

mod domain;
mod list;
#[cfg(test)]
mod tests;

pub use domain::{Domain, MinImage, NeighbourError};
pub use list::{NeighbourList, brute_force};
pub(crate) use list::{is_pair, is_pair_within, uniform_threshold};

use rayon::prelude::*;

/// Relative enlargement of the cell side over the largest support radius.
const SIDE_MARGIN: f64 = 1.0 + 1e-6;

/// Cells of half the support for the gather, and the 5 × 5 block around a
/// particle's cell searched: 25/4 support² of candidates instead of the 3 × 3
/// block's 9 (the circle of the support is π of them), a third fewer pair
/// tests. The rows are sorted, so the list is the same whatever the cells.
const GATHER_REACH: u32 = 2;
/// Largest number of cells on one axis (Morton codes then fit in 42 bits).
const AXIS_CAP: u32 = 1 << 21;
/// Rows per gather task (fixed, so that the work split never depends on the thread count).
const CHUNK_ROWS: usize = 512;

/// Chunks gathered in parallel before their rows are appended to the list:
/// the chunk buffers hold this many chunks' rows, not a second copy of the
/// whole list (at 10⁶ particles that copy was 112 bytes per particle).
const WAVE_CHUNKS: usize = 16;
/// Bits per pass of the Morton radix sort.
const RADIX_BITS: u32 = 11;

/// One axis of the cell grid.
#[derive(Clone, Copy, Debug)]
struct Axis {
    origin: f64,
    side: f64,
    cells: u32,
    periodic: bool,
    /// Cells searched on each side of a particle's own (the support spans at most this many).
    reach: u32,
}

impl Axis {
    /// Open axis spanning `[min, max]` with cells of side >= `side`, at most `cap` cells.
    fn open(min: f64, max: f64, side: f64, cap: u32) -> Axis {
        let width = max - min;
        let need = width / side;
        let (cells, side) = if need < f64::from(cap - 1) {
            (need as u32 + 1, side)
        } else if cap == 1 {
            (1, f64::INFINITY)
        } else {
            (cap, (width / f64::from(cap - 1)).max(side))
        };
        if side.is_finite() {
            Axis { origin: min, side, cells, periodic: false, reach: 1 }
        } else {
            Axis { origin: min, side: f64::INFINITY, cells: 1, periodic: false, reach: 1 }
        }
    }

    /// Periodic axis `[lo, hi)`: `floor(L / side)` cells (at most `cap`, at least 1).
    fn periodic(lo: f64, hi: f64, side: f64, cap: u32) -> Axis {
        let l = hi - lo;
        let fit = (l / side).floor();
        let cells = if fit >= f64::from(cap) { cap } else { (fit as u32).max(1) };
        Axis { origin: lo, side: l / f64::from(cells), cells, periodic: true, reach: 1 }
    }

    /// Cell coordinate of `v` (monotone in `v`, clamped into the grid).
    #[inline]
    fn cell(&self, v: f64) -> u32 {
        let u = (v - self.origin) / self.side;
        if u >= f64::from(self.cells - 1) {
            self.cells - 1
        } else if u > 0.0 {
            u as u32
        } else {
            0 // also NaN
        }
    }

    /// The distinct cells within `reach` cells of `c`, as at most two
    /// inclusive runs (ascending; a periodic axis wraps), each with whether
    /// it is *direct*: its cells lie within `reach` of `c` without wrapping
    /// around a period, on an axis where that keeps every separation inside
    /// the minimum image's half period (`Axis::direct_ok`).
    #[inline]
    fn around(&self, c: u32) -> ([(u32, u32, bool); 2], usize) {
        let (n, r) = (self.cells, self.reach);
        if self.periodic {
            let ok = self.direct_ok();
            if n < 2 * r + 1 {
                ([(0, n - 1, false), (0, 0, false)], 1)
            } else if c < r {
                ([(0, c + r, ok), (n - (r - c), n - 1, false)], 2)
            } else if c + r > n - 1 {
                ([(0, c + r - n, false), (c - r, n - 1, ok)], 2)
            } else {
                ([(c - r, c + r, ok), (0, 0, false)], 1)
            }
        } else {
            ([(c.saturating_sub(r), (c + r).min(n - 1), true), (0, 0, false)], 1)
        }
    }

    /// On a periodic axis, whether two particles at most `reach` cells apart
    /// (without wrapping) are always nearer than half the period, so that the
    /// minimum image leaves their separation as it is: they are less than
    /// reach + 1 cells apart, and with at least 4 (reach + 1) cells that is
    /// at most a quarter of the period (a margin far beyond rounding).
    #[inline]
    fn direct_ok(&self) -> bool {
        self.cells >= 4 * (self.reach + 1)
    }
}

/// The cell grid of one search.
#[derive(Clone, Copy, Debug)]
struct Grid {
    ax: Axis,
    ay: Axis,
}

impl Grid {
    #[inline]
    fn cells(&self) -> usize {
        self.ax.cells as usize * self.ay.cells as usize
    }

    /// Row-major cell id.
    #[inline]
    fn cell_id(&self, x: f64, y: f64) -> u32 {
        self.ay.cell(y) * self.ax.cells + self.ax.cell(x)
    }

    #[inline]
    fn morton(&self, x: f64, y: f64) -> u64 {
        spread_bits(self.ax.cell(x)) | (spread_bits(self.ay.cell(y)) << 1)
    }
}

/// Spreads the bits of `v` to the even bit positions of a u64.
#[inline]
fn spread_bits(v: u32) -> u64 {
    let mut x = u64::from(v);
    x = (x | (x << 16)) & 0x0000_FFFF_0000_FFFF;
    x = (x | (x << 8)) & 0x00FF_00FF_00FF_00FF;
    x = (x | (x << 4)) & 0x0F0F_0F0F_0F0F_0F0F;
    x = (x | (x << 2)) & 0x3333_3333_3333_3333;
    x = (x | (x << 1)) & 0x5555_5555_5555_5555;
    x
}

/// Checks the input and sets up the grid. `Ok(None)` when no pair is possible
/// (fewer than two particles, or a non-positive support radius).
/// The grid for a search (`reach` cells of side ≥ support/`reach` on each
/// side of a particle's own: 1 for the Morton order, [`GATHER_REACH`] for the
/// gather), after the input checks.
fn prepare(
    x: &[f64],
    y: &[f64],
    h: &[f64],
    kappa: f64,
    domain: &Domain,
    reach: u32,
) -> Result<Option<Grid>, NeighbourError> {
    let n = x.len();
    assert_eq!(y.len(), n, "neighbour search: x and y lengths differ");
    assert_eq!(h.len(), n, "neighbour search: x and h lengths differ");
    assert!(n < u32::MAX as usize, "neighbour search: too many particles for u32 indices");
    assert!(kappa.is_finite() && kappa > 0.0, "neighbour search: kappa must be finite and > 0, got {kappa}");

    // In parallel, each answer independent of the split: the first
    // non-finite particle, the extremes (exact in any order once every value
    // is finite), the first particle outside a periodic box.
    let finite = |i: usize| x[i].is_finite() && y[i].is_finite() && h[i].is_finite();
    if let Some(i) = crate::par::first_where(n, |i| !finite(i)) {
        return Err(NeighbourError::NonFinite { particle: i });
    }
    let extremes = |v: &[f64]| {
        v.par_iter()
            .fold(|| (f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| (lo.min(a), hi.max(a)))
            .reduce(|| (f64::INFINITY, f64::NEG_INFINITY), |(a0, a1), (b0, b1)| (a0.min(b0), a1.max(b1)))
    };
    let ((x0, x1), (y0, y1)) = (extremes(x), extremes(y));
    let (min, max) = ([x0, y0], [x1, y1]);
    let hmax = h.par_iter().copied().reduce(|| f64::NEG_INFINITY, f64::max);
    let inside = |axis: usize, v: f64| domain.periodic[axis].is_none_or(|(lo, hi)| v >= lo && v < hi);
    let outside = crate::par::first_where(n, |i| !(inside(0, x[i]) && inside(1, y[i]))).map(|i| {
        let axis = if inside(0, x[i]) { 1 } else { 0 };
        NeighbourError::OutsidePeriodicBox { particle: i, axis, value: [x[i], y[i]][axis] }
    });
    let support = kappa * hmax;
    for axis in 0..2 {
        if let Some((lo, hi)) = domain.periodic[axis] {
            let period = hi - lo;
            if !(period.is_finite() && period > 0.0 && period >= 2.0 * support) {
                return Err(NeighbourError::PeriodTooShort { axis, period, support });
            }
        }
    }
    if let Some(e) = outside {
        return Err(e);
    }
    if n < 2 || support.is_nan() || support <= 0.0 {
        return Ok(None);
    }

    let side = support * SIDE_MARGIN / f64::from(reach);
    let budget = (8 * n as u64).clamp(4096, 1 << 31);
    let make = |axis: usize, cap: u32| match domain.periodic[axis] {
        Some((lo, hi)) => Axis::periodic(lo, hi, side, cap),
        None => Axis::open(min[axis], max[axis], side, cap),
    };
    let mut cap = [AXIS_CAP; 2];
    loop {
        let (mut ax, mut ay) = (make(0, cap[0]), make(1, cap[1]));
        (ax.reach, ay.reach) = (reach, reach);
        let grid = Grid { ax, ay };
        if grid.cells() as u64 <= budget {
            return Ok(Some(grid));
        }
        // Too many cells: halve the longer axis and retry.
        if grid.ax.cells >= grid.ay.cells {
            cap[0] = grid.ax.cells.div_ceil(2);
        } else {
            cap[1] = grid.ay.cells.div_ceil(2);
        }
    }
}

/// Cell-linked-list search with reusable buffers (no allocation after warm-up when n is unchanged).
///
/// Keep one instance alive across time steps: its buffers (and those of the
/// [`NeighbourList`] passed to [`build`](Self::build)) only grow. Scratch memory
/// is about 52 bytes per particle (20 of them the Morton sort's), 4 bytes per
/// grid cell, and the rows of one wave of chunks (16 × 512 particles'
/// candidates, with their r² for [`build_with_geometry`](Self::build_with_geometry)),
/// which are then copied into the list.
#[derive(Default)]
pub struct NeighbourSearch {
    /// Cell id of every particle.
    cell: Vec<u32>,
    /// Start of every cell in `order` (len cells + 1).
    cell_start: Vec<u32>,
    /// Particle indices sorted by cell, ascending within a cell.
    order: Vec<u32>,
    /// x, y and h in `order` (for memory locality of the gather; separate
    /// arrays, so that the test of a block of candidates vectorises).
    sorted: [Vec<f64>; 3],
    /// Morton radix sort buffers.
    keys: Vec<u64>,
    keys_tmp: Vec<u64>,
    perm_tmp: Vec<u32>,
    /// Neighbour rows of the chunks of `CHUNK_ROWS` particles of one wave, before the copy into the CSR list.
    chunks: Vec<ChunkRows>,
    /// Leave each row in the gather's order ([`RowOrder::Gather`]) instead
    /// of sorting it (the default, [`RowOrder::Ascending`]).
    pub order_rows: RowOrder,
}

/// The order of the entries in a row of the list [`NeighbourSearch::build`] gives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RowOrder {
    /// Ascending index: the list is the one [`brute_force`] gives, whatever
    /// the grid (so a Verlet list's kept rows equal a fresh search's).
    #[default]
    Ascending,
    /// The gather's own order: the 5 × 5 block of cells row by row, each
    /// cell's particles in ascending index. Fixed by the positions and the
    /// grid alone, so still the same on every thread count and on a restart,
    /// but not the order of another grid. It saves the sort of every row, a
    /// third of the search (Taylor–Green at 10⁵: 16.3–17.7 → 10.2–11.2 ms per
    /// step on one thread), and changes every sum over a row at round-off.
    Gather,
}

/// The rows of one chunk of a wave (`NeighbourSearch::build_inner`): the
/// entries, and with [`NeighbourSearch::build_with_geometry`] their r² and
/// each row's direct mark. Each on cache lines of its own (128 bytes, two
/// lines, for the adjacent-line prefetch): the threads of a wave update
/// their chunks' `Vec` headers row by row, and chunks side by side in
/// `NeighbourSearch::chunks` shared a line (Taylor–Green 10⁵, 2 threads,
/// six alternated best-of-5: neighbours 12.2–13.4 → 11.0–13.4 ms per step,
/// mean 12.8 → 11.9; session 36).
#[derive(Default)]
#[repr(align(128))]
struct ChunkRows {
    /// The rows' entries (and r²) up to `len`; beyond it, stale room that
    /// is only ever grown, so that no row pays for filling it.
    idx: Vec<u32>,
    r2: Vec<f64>,
    direct: Vec<bool>,
    len: usize,
}

/// Read-only state of one gather.
struct Gather<'a> {
    x: &'a [f64],
    y: &'a [f64],
    h: &'a [f64],
    kappa: f64,
    /// `uniform_threshold`: one h for all.
    rc2: Option<f64>,
    img: MinImage,
    grid: Grid,
    cell: &'a [u32],
    cell_start: &'a [u32],
    order: &'a [u32],
    sorted: [&'a [f64]; 3],
    /// Sort each row ([`RowOrder::Ascending`]).
    sort: bool,
}

impl Gather<'_> {
    /// Appends every neighbour of `i` to `buf` (in cell order, not sorted).
    ///
    /// Each candidate is written, and the end moves on only for a hit: no
    /// branch on the outcome of the pair test, which a third of the
    /// candidates pass in no predictable pattern.
    ///
    /// With `R2`, also the entries' r² into `r2` (the minimum image's, the
    /// very expression of `Pairs::compute`) and returns whether every
    /// neighbour's plain difference lies within the minimum image's half
    /// periods (the row is direct, `Pairs::is_direct`); otherwise true.
    #[inline]
    ///
    /// The row goes to `buf[start..]` (and `r2[start..]`), which grow as
    /// needed but are never filled or truncated here: `ChunkRows::len` marks
    /// the end. Returns the row's length and the direct mark.
    fn append<const R2: bool>(&self, i: usize, start: usize, buf: &mut Vec<u32>, r2: &mut Vec<f64>) -> (usize, bool) {
        let nx = self.grid.ax.cells;
        let c = self.cell[i];
        let (cx, cy) = (c % nx, c / nx);
        let me = (self.x[i], self.y[i], self.h[i]);
        let (rows, nrows) = self.grid.ay.around(cy);
        let (cols, ncols) = self.grid.ax.around(cx);
        // Room for every candidate at once, then one truncation.
        let mut room = 0;
        for &(r0, r1, _) in &rows[..nrows] {
            for r in r0..=r1 {
                for &(c0, c1, _) in &cols[..ncols] {
                    room += (self.cell_start[(r * nx + c1) as usize + 1] - self.cell_start[(r * nx + c0) as usize])
                        as usize;
                }
            }
        }
        if buf.len() < start + room {
            buf.resize(start + room, 0);
        }
        let out = &mut buf[start..];
        if R2 && r2.len() < start + room {
            r2.resize(start + room, 0.0);
        }
        let r2o: &mut [f64] = if R2 { &mut r2[start..] } else { &mut [] };
        let (hx, hy) = self.img.halves();
        let mut same = true;
        let mut m = 0;
        let [xs, ys, hs] = self.sorted;
        for &(r0, r1, row_direct) in &rows[..nrows] {
            for r in r0..=r1 {
                for &(c0, c1, col_direct) in &cols[..ncols] {
                    let s = self.cell_start[(r * nx + c0) as usize] as usize;
                    let e = self.cell_start[(r * nx + c1) as usize + 1] as usize;
                    let order = &self.order[s..e];
                    match self.rc2 {
                        // The minimum image leaves these separations as they
                        // are (`Axis::around`): the test is the plain one.
                        // Their plain differences lie within a quarter period:
                        // the row stays direct.
                        Some(rc2) if row_direct && col_direct => {
                            let (xs, ys) = (&xs[s..e], &ys[s..e]);
                            m = direct_block::<R2>(i as u32, (me.0, me.1), rc2, order, (xs, ys), (out, r2o), m);
                        }
                        Some(rc2) => {
                            for ((&j, &xb), &yb) in order.iter().zip(&xs[s..e]).zip(&ys[s..e]) {
                                // `is_pair_within`, with its r² kept.
                                let d = (me.0 - xb, me.1 - yb);
                                let (sx, sy) = self.img.sep(d);
                                let d2 = sx * sx + sy * sy;
                                let hit = j as usize != i && d2 < rc2;
                                out[m] = j;
                                if R2 {
                                    r2o[m] = d2;
                                    let within = (d.0 >= -hx) & (d.0 < hx) & (d.1 >= -hy) & (d.1 < hy);
                                    same &= !hit | within;
                                }
                                m += usize::from(hit);
                            }
                        }
                        None => {
                            let cands = order.iter().zip(&xs[s..e]).zip(&ys[s..e]).zip(&hs[s..e]);
                            for (((&j, &xb), &yb), &hb) in cands {
                                let hit = j as usize != i && is_pair(&self.img, self.kappa, me, (xb, yb, hb));
                                out[m] = j;
                                m += usize::from(hit);
                            }
                        }
                    }
                }
            }
        }
        (m, same)
    }

    /// Appends the rows `r0..r0 + counts.len()` (sorted, unless in the
    /// gather's order) to `buf` and their lengths to `counts`.
    /// With `R2` (gather order, one h) also their r² and direct marks.
    fn gather_rows<const R2: bool>(&self, r0: usize, counts: &mut [u32], chunk: &mut ChunkRows) {
        let ChunkRows { idx, r2, direct, len } = chunk;
        direct.clear();
        *len = 0;
        for (k, c) in counts.iter_mut().enumerate() {
            let (m, same) = self.append::<R2>(r0 + k, *len, idx, r2);
            if self.sort {
                idx[*len..*len + m].sort_unstable();
            }
            if R2 {
                direct.push(same);
            }
            *len += m;
            *c = m as u32;
        }
    }
}

/// Candidates per block of [`direct_block`]'s mask.
const MASK_BLOCK: usize = 64;

/// The pair test of [`is_pair_within`] for candidates whose minimum image is
/// their plain separation, written to `out` from `m` on as [`Gather::append`]
/// does (each candidate written, the end moved on for a hit); returns the new
/// end. The tests of a block go into a mask first, in a loop without a
/// dependence between candidates, which the compiler vectorises; the
/// compaction then reads the mask. The same expression as `is_pair_within`'s
/// (`sep` returns the difference itself here), so the same pairs.
/// With `R2` each candidate's r² goes to `r2` beside it.
#[inline]
fn direct_block<const R2: bool>(
    i: u32,
    (xa, ya): (f64, f64),
    rc2: f64,
    order: &[u32],
    (xs, ys): (&[f64], &[f64]),
    (out, r2): (&mut [u32], &mut [f64]),
    mut m: usize,
) -> usize {
    let mut mask = [false; MASK_BLOCK];
    let mut d2s = [0.0; MASK_BLOCK];
    for ((o, xs), ys) in order.chunks(MASK_BLOCK).zip(xs.chunks(MASK_BLOCK)).zip(ys.chunks(MASK_BLOCK)) {
        for ((((h, d2), &j), &xb), &yb) in mask.iter_mut().zip(d2s.iter_mut()).zip(o).zip(xs).zip(ys) {
            let (dx, dy) = (xa - xb, ya - yb);
            *d2 = dx * dx + dy * dy;
            *h = (*d2 < rc2) & (j != i);
        }
        for ((&j, &h), &d2) in o.iter().zip(&mask).zip(&d2s) {
            out[m] = j;
            if R2 {
                r2[m] = d2;
            }
            m += usize::from(h);
        }
    }
    m
}

impl NeighbourSearch {
    /// An empty search (buffers are allocated on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// Pairs (a, b), a != b, with |min-image(x_a - x_b)| < kappa * (h[a] + h[b]) / 2 (strict <).
    /// Cells have side >= kappa * max(h) / 2 (half the kernel support), so only the 5x5 surrounding cells are searched;
    /// on periodic axes the number of cells is floor(L / side) and the cell index wraps (one or two cells are
    /// allowed; the period must be at least 2 * kappa * max(h), else PeriodTooShort).
    /// On non-periodic axes the grid spans the particles' bounding box.
    /// Parallel with rayon as a per-particle gather (each particle writes only its own row); the result is
    /// identical (bit for bit, same order) whatever the rayon thread count, and identical to [`brute_force`]
    /// (with [`RowOrder::Gather`] in `order_rows`: the same rows, each in the gather's order).
    ///
    /// Checks, in this order: every x, y, h finite (`NonFinite`, first offending particle), every periodic
    /// axis long enough (`PeriodTooShort`), every particle inside `[lo, hi)` on the periodic axes
    /// (`OutsidePeriodicBox`). On error `out` is left with zero rows.
    ///
    /// # Panics
    /// If `x`, `y`, `h` differ in length, if there are `u32::MAX` particles or more, or if `kappa` is not
    /// finite and positive.
    pub fn build(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        kappa: f64,
        domain: &Domain,
        out: &mut NeighbourList,
    ) -> Result<(), NeighbourError> {
        let r = self.build_inner(x, y, h, kappa, domain, out, None);
        if r.is_err() {
            out.reset();
        }
        r.map(|_| ())
    }

    /// [`build`](Self::build), and where the rows are in the gather's order
    /// ([`RowOrder::Gather`]) and every particle has one h, also the pair
    /// geometry the search has formed anyway, for `Pairs::compute_given`:
    /// `r2` the minimum image's r² of every entry of `out` (the expression of
    /// `Pairs::compute`, so bit for bit its value), `direct` per row whether
    /// every plain difference lies within the half periods
    /// (`Pairs::is_direct`). Returns whether they were filled (else they are
    /// left as they were).
    #[allow(clippy::too_many_arguments)] // build's inputs and the two outputs
    pub fn build_with_geometry(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        kappa: f64,
        domain: &Domain,
        out: &mut NeighbourList,
        r2: &mut Vec<f64>,
        direct: &mut Vec<bool>,
    ) -> Result<bool, NeighbourError> {
        let r = self.build_inner(x, y, h, kappa, domain, out, Some((r2, direct)));
        if r.is_err() {
            out.reset();
        }
        r
    }

    #[allow(clippy::too_many_arguments)] // build's inputs and the geometry's outputs
    fn build_inner(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        kappa: f64,
        domain: &Domain,
        out: &mut NeighbourList,
        geometry: Option<(&mut Vec<f64>, &mut Vec<bool>)>,
    ) -> Result<bool, NeighbourError> {
        let n = x.len();
        let grid = prepare(x, y, h, kappa, domain, GATHER_REACH)?;
        out.offsets.clear();
        out.offsets.resize(n + 1, 0);
        out.indices.clear();
        let Some(grid) = grid else {
            return Ok(false);
        };
        self.bin(x, y, h, &grid);
        let g = Gather {
            x,
            y,
            h,
            kappa,
            rc2: uniform_threshold(h, kappa),
            img: MinImage::new(*domain),
            grid,
            cell: &self.cell,
            cell_start: &self.cell_start,
            order: &self.order,
            sorted: [&self.sorted[0], &self.sorted[1], &self.sorted[2]],
            sort: self.order_rows == RowOrder::Ascending,
        };
        // One gather per particle, into per-chunk buffers (fixed chunks of rows,
        // so the result does not depend on the scheduling), a wave of chunks at
        // a time, each wave then copied in chunk order.
        let mut geometry = geometry.filter(|_| !g.sort && g.rc2.is_some());
        if let Some((r2, direct)) = &mut geometry {
            r2.clear();
            direct.clear();
        }
        let with_r2 = geometry.is_some();
        self.chunks.resize_with(WAVE_CHUNKS.min(n.div_ceil(CHUNK_ROWS)), Default::default);
        let chunks = &mut self.chunks;
        for (w, counts) in out.offsets[1..].chunks_mut(WAVE_CHUNKS * CHUNK_ROWS).enumerate() {
            let first = w * WAVE_CHUNKS * CHUNK_ROWS;
            counts.par_chunks_mut(CHUNK_ROWS).zip(chunks.par_iter_mut()).enumerate().for_each(|(c, (counts, buf))| {
                if with_r2 {
                    g.gather_rows::<true>(first + c * CHUNK_ROWS, counts, buf);
                } else {
                    g.gather_rows::<false>(first + c * CHUNK_ROWS, counts, buf);
                }
            });
            let wave = counts.len().div_ceil(CHUNK_ROWS);
            for c in &chunks[..wave] {
                out.indices.extend_from_slice(&c.idx[..c.len]);
                if let Some((r2, direct)) = &mut geometry {
                    r2.extend_from_slice(&c.r2[..c.len]);
                    direct.extend_from_slice(&c.direct);
                }
            }
        }
        let mut total = 0u64;
        for o in &mut out.offsets[1..] {
            total += u64::from(*o);
            *o = total as u32;
        }
        if total > u64::from(u32::MAX) {
            return Err(NeighbourError::TooManyPairs { pairs: total });
        }
        Ok(with_r2)
    }

    /// Counting sort of the particles by row-major cell id (stable).
    fn bin(&mut self, x: &[f64], y: &[f64], h: &[f64], grid: &Grid) {
        let n = x.len();
        self.cell.resize(n, 0);
        self.cell.par_iter_mut().enumerate().for_each(|(i, c)| *c = grid.cell_id(x[i], y[i]));
        let nc = grid.cells();
        self.cell_start.clear();
        self.cell_start.resize(nc + 1, 0);
        for &c in &self.cell {
            self.cell_start[c as usize] += 1;
        }
        let mut acc = 0u32;
        for s in &mut self.cell_start[..nc] {
            acc += *s;
            *s = acc;
        }
        self.cell_start[nc] = n as u32;
        self.order.resize(n, 0);
        for i in (0..n).rev() {
            let c = self.cell[i] as usize;
            self.cell_start[c] -= 1;
            self.order[self.cell_start[c] as usize] = i as u32;
        }
        let order = &self.order;
        for (s, v) in self.sorted.iter_mut().zip([x, y, h]) {
            s.resize(n, 0.0);
            s.par_iter_mut().zip(order.par_iter()).for_each(|(s, &j)| *s = v[j as usize]);
        }
    }

    /// Permutation that sorts particles by cell in Morton (Z) order of the cell coordinates, stable within a cell
    /// (ties keep the original relative order), with cells of side kappa*max(h) as in [`build`](Self::build)
    /// (the same grid). perm[k] = old index of the particle that goes to new slot k. LSD radix sort on the
    /// Morton code (cy in the odd bits), O(n).
    ///
    /// Same checks, errors and panics as [`build`](Self::build). With fewer than two particles or a
    /// non-positive `max(h)` the identity is returned.
    pub fn morton_permutation(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        kappa: f64,
        domain: &Domain,
    ) -> Result<Vec<u32>, NeighbourError> {
        let mut perm = Vec::new();
        self.morton_permutation_into(x, y, h, kappa, domain, &mut perm)?;
        Ok(perm)
    }

    /// [`morton_permutation`](Self::morton_permutation) into `perm` (its
    /// buffer kept by the caller: a step that re-sorts then allocates and
    /// frees nothing of the particles' size).
    pub fn morton_permutation_into(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        kappa: f64,
        domain: &Domain,
        perm: &mut Vec<u32>,
    ) -> Result<(), NeighbourError> {
        let n = x.len();
        perm.clear();
        let Some(grid) = prepare(x, y, h, kappa, domain, 1)? else {
            perm.extend(0..n as u32);
            return Ok(());
        };
        self.keys.resize(n, 0);
        self.keys.par_iter_mut().enumerate().for_each(|(i, k)| *k = grid.morton(x[i], y[i]));
        let max_code = self.keys.iter().copied().max().unwrap_or(0);
        let bits = u64::BITS - max_code.leading_zeros();
        perm.extend(0..n as u32);
        self.keys_tmp.resize(n, 0);
        self.perm_tmp.resize(n, 0);
        let radix = 1usize << RADIX_BITS;
        let mask = (radix - 1) as u64;
        let mut counts = [0usize; 1 << RADIX_BITS];
        let mut shift = 0;
        while shift < bits {
            counts.fill(0);
            for &k in &self.keys {
                counts[((k >> shift) & mask) as usize] += 1;
            }
            let mut acc = 0;
            for c in &mut counts {
                let v = *c;
                *c = acc;
                acc += v;
            }
            for (&k, &p) in self.keys.iter().zip(perm.iter()) {
                let d = ((k >> shift) & mask) as usize;
                self.keys_tmp[counts[d]] = k;
                self.perm_tmp[counts[d]] = p;
                counts[d] += 1;
            }
            std::mem::swap(&mut self.keys, &mut self.keys_tmp);
            std::mem::swap(perm, &mut self.perm_tmp);
            shift += RADIX_BITS;
        }
        Ok(())
    }
}
