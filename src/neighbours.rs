//! Neighbour search: cell-linked list with cells of the kernel support, Morton-ordered sort, CSR neighbour list.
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

use rayon::prelude::*;
use std::fmt;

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

/// Axis-aligned domain description for neighbour search.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Domain {
    /// For each axis (0 = x, 1 = y): Some((lo, hi)) when the axis is periodic with period hi - lo.
    pub periodic: [Option<(f64, f64)>; 2],
}

impl Domain {
    /// Minimum-image displacement component along `axis`: returns d wrapped into [-L/2, L/2) when periodic, else d.
    ///
    /// For `|d| < 1.5 L` (in particular for the difference of two coordinates
    /// inside the box) the result is exact and `min_image(-d) == -min_image(d)`
    /// except at `d = ±L/2`, which both map to `-L/2`. Non-finite `d` is returned
    /// unchanged.
    #[inline]
    pub fn min_image(&self, axis: usize, d: f64) -> f64 {
        match self.periodic[axis] {
            None => d,
            Some((lo, hi)) => {
                let l = hi - lo;
                let half = 0.5 * l;
                if d >= -half && d < half {
                    d
                } else if d >= half && d < 1.5 * l {
                    d - l
                } else if d < -half && d > -1.5 * l {
                    d + l
                } else {
                    min_image_far(d, l, half)
                }
            }
        }
    }

    /// Wrap a coordinate into [lo, hi) when the axis is periodic; identity otherwise.
    ///
    /// Coordinates already inside `[lo, hi)` and non-finite coordinates are
    /// returned unchanged.
    #[inline]
    pub fn wrap(&self, axis: usize, x: f64) -> f64 {
        match self.periodic[axis] {
            None => x,
            Some((lo, hi)) => {
                if (x >= lo && x < hi) || !x.is_finite() {
                    return x;
                }
                let l = hi - lo;
                if !(l > 0.0 && l.is_finite()) {
                    return x;
                }
                let mut r = x - l * ((x - lo) / l).floor();
                if r >= hi {
                    r -= l;
                }
                if r < lo {
                    r += l;
                }
                if r >= lo && r < hi {
                    r
                } else {
                    // Only reachable through rounding at the seam, where hi ≡ lo.
                    lo
                }
            }
        }
    }
}

/// Slow path of [`Domain::min_image`] for displacements of more than 1.5 periods.
#[cold]
fn min_image_far(d: f64, l: f64, half: f64) -> f64 {
    if !(d.is_finite() && l > 0.0 && l.is_finite()) {
        return d;
    }
    let mut r = d - l * ((d + half) / l).floor();
    if r >= half {
        r -= l;
    }
    if r < -half {
        r += l;
    }
    if r >= -half && r < half { r } else { -half }
}

/// Why a neighbour search was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NeighbourError {
    /// A periodic axis shorter than 2 * the largest support radius (minimum image would be ambiguous).
    /// Also returned when the periodic bounds are not finite or `hi <= lo`.
    PeriodTooShort { axis: usize, period: f64, support: f64 },
    /// A non-finite coordinate or smoothing length, with the particle index.
    NonFinite { particle: usize },
    /// A particle outside [lo, hi) on a periodic axis.
    OutsidePeriodicBox { particle: usize, axis: usize, value: f64 },
    /// The neighbour list would hold more entries than a `u32` offset can address.
    TooManyPairs { pairs: u64 },
}

fn axis_name(axis: usize) -> &'static str {
    match axis {
        0 => "x",
        1 => "y",
        _ => "?",
    }
}

impl fmt::Display for NeighbourError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            NeighbourError::PeriodTooShort { axis, period, support } => write!(
                f,
                "the periodic {} axis has period {period}, but it must be finite and at least twice \
                 the kernel support radius kappa*max(h) = {support} (otherwise the minimum image is \
                 ambiguous); enlarge the periodic box or reduce the smoothing length",
                axis_name(axis)
            ),
            NeighbourError::NonFinite { particle } => {
                write!(f, "particle {particle} has a non-finite position or smoothing length (NaN or infinity)")
            }
            NeighbourError::OutsidePeriodicBox { particle, axis, value } => write!(
                f,
                "particle {particle} has {} = {value}, outside the periodic range [lo, hi) of that \
                 axis; wrap positions into the box (Domain::wrap) before the neighbour search",
                axis_name(axis)
            ),
            NeighbourError::TooManyPairs { pairs } => write!(
                f,
                "the neighbour list would hold {pairs} entries, more than the limit of {}; the \
                 support radius kappa*h is far too large for this many particles",
                u32::MAX
            ),
        }
    }
}

impl std::error::Error for NeighbourError {}

/// Compressed (CSR) neighbour list: the neighbours of particle i are indices[offsets[i]..offsets[i+1]],
/// excluding i itself, in ascending index order (so every loop over them is deterministic).
#[derive(Clone, Debug, Default)]
pub struct NeighbourList {
    pub offsets: Vec<u32>, // len n+1
    pub indices: Vec<u32>,
}

impl NeighbourList {
    /// Neighbours of particle `i`, ascending, without `i` itself.
    #[inline]
    pub fn neighbours(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Number of particles (rows).
    #[inline]
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// True when the list has no rows.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of stored (ordered) pairs: each unordered pair appears twice.
    #[inline]
    pub fn total_pairs(&self) -> usize {
        self.indices.len()
    }

    /// Empties the list to zero rows (used after a refused search).
    fn reset(&mut self) {
        self.offsets.clear();
        self.offsets.push(0);
        self.indices.clear();
    }
}

/// The pair test, shared by the cell search and the brute force so that both
/// evaluate exactly the same expression (`a` is the particle whose row is built).
#[inline]
pub(crate) fn is_pair(
    domain: &Domain,
    kappa: f64,
    (xa, ya, ha): (f64, f64, f64),
    (xb, yb, hb): (f64, f64, f64),
) -> bool {
    let dx = domain.min_image(0, xa - xb);
    let dy = domain.min_image(1, ya - yb);
    let rc = kappa * (0.5 * ha + 0.5 * hb);
    if rc.is_nan() || rc <= 0.0 {
        return false;
    }
    let rc2 = rc * rc;
    if rc2.is_finite() && rc2 >= f64::MIN_POSITIVE {
        dx * dx + dy * dy < rc2
    } else {
        // rc² overflows or underflows: compare the lengths themselves.
        dx.hypot(dy) < rc
    }
}

/// When every particle has the same h, the threshold (κ h_ab)² of
/// [`is_pair`], for which its test reduces to `dx² + dy² < rc²` (the same
/// expression, evaluated once instead of per candidate); `None` otherwise,
/// or where `is_pair` would take another branch (a non-positive, NaN,
/// overflowing or underflowing threshold).
pub(crate) fn uniform_threshold(h: &[f64], kappa: f64) -> Option<f64> {
    let h0 = *h.first()?;
    if !h.iter().all(|v| v.to_bits() == h0.to_bits()) {
        return None;
    }
    let rc = kappa * (0.5 * h0 + 0.5 * h0);
    let rc2 = rc * rc;
    (!rc.is_nan() && rc > 0.0 && rc2.is_finite() && rc2 >= f64::MIN_POSITIVE).then_some(rc2)
}

/// [`is_pair`] with the threshold of [`uniform_threshold`].
#[inline]
pub(crate) fn is_pair_within(domain: &Domain, rc2: f64, (xa, ya): (f64, f64), (xb, yb): (f64, f64)) -> bool {
    let dx = domain.min_image(0, xa - xb);
    let dy = domain.min_image(1, ya - yb);
    dx * dx + dy * dy < rc2
}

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
    /// inclusive runs (ascending; a periodic axis wraps).
    #[inline]
    fn around(&self, c: u32) -> ([(u32, u32); 2], usize) {
        let (n, r) = (self.cells, self.reach);
        if self.periodic {
            if n < 2 * r + 1 {
                ([(0, n - 1), (0, 0)], 1)
            } else if c < r {
                ([(0, c + r), (n - (r - c), n - 1)], 2)
            } else if c + r > n - 1 {
                ([(0, c + r - n), (c - r, n - 1)], 2)
            } else {
                ([(c - r, c + r), (0, 0)], 1)
            }
        } else {
            ([(c.saturating_sub(r), (c + r).min(n - 1)), (0, 0)], 1)
        }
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

    let mut min = [f64::INFINITY; 2];
    let mut max = [f64::NEG_INFINITY; 2];
    let mut hmax = f64::NEG_INFINITY;
    let mut outside: Option<NeighbourError> = None;
    for i in 0..n {
        let p = [x[i], y[i]];
        if !(p[0].is_finite() && p[1].is_finite() && h[i].is_finite()) {
            return Err(NeighbourError::NonFinite { particle: i });
        }
        hmax = hmax.max(h[i]);
        for axis in 0..2 {
            min[axis] = min[axis].min(p[axis]);
            max[axis] = max[axis].max(p[axis]);
            if let Some((lo, hi)) = domain.periodic[axis] {
                if outside.is_none() && !(p[axis] >= lo && p[axis] < hi) {
                    outside = Some(NeighbourError::OutsidePeriodicBox { particle: i, axis, value: p[axis] });
                }
            }
        }
    }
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
/// entries), which are then copied into the list.
#[derive(Default)]
pub struct NeighbourSearch {
    /// Cell id of every particle.
    cell: Vec<u32>,
    /// Start of every cell in `order` (len cells + 1).
    cell_start: Vec<u32>,
    /// Particle indices sorted by cell, ascending within a cell.
    order: Vec<u32>,
    /// Particle data in `order` (for memory locality of the gather).
    sorted: Vec<(f64, f64, f64)>,
    /// Morton radix sort buffers.
    keys: Vec<u64>,
    keys_tmp: Vec<u64>,
    perm_tmp: Vec<u32>,
    /// Neighbour rows of the chunks of `CHUNK_ROWS` particles of one wave, before the copy into the CSR list.
    chunks: Vec<Vec<u32>>,
}

/// Read-only state of one gather.
struct Gather<'a> {
    x: &'a [f64],
    y: &'a [f64],
    h: &'a [f64],
    kappa: f64,
    /// `uniform_threshold`: one h for all.
    rc2: Option<f64>,
    domain: Domain,
    grid: Grid,
    cell: &'a [u32],
    cell_start: &'a [u32],
    order: &'a [u32],
    sorted: &'a [(f64, f64, f64)],
}

impl Gather<'_> {
    /// Appends every neighbour of `i` to `buf` (in cell order, not sorted).
    ///
    /// Each candidate is written, and the end moves on only for a hit: no
    /// branch on the outcome of the pair test, which a third of the
    /// candidates pass in no predictable pattern.
    #[inline]
    fn append(&self, i: usize, buf: &mut Vec<u32>) {
        let nx = self.grid.ax.cells;
        let c = self.cell[i];
        let (cx, cy) = (c % nx, c / nx);
        let me = (self.x[i], self.y[i], self.h[i]);
        let (rows, nrows) = self.grid.ay.around(cy);
        let (cols, ncols) = self.grid.ax.around(cx);
        // Room for every candidate at once, then one truncation.
        let mut room = 0;
        for &(r0, r1) in &rows[..nrows] {
            for r in r0..=r1 {
                for &(c0, c1) in &cols[..ncols] {
                    room += (self.cell_start[(r * nx + c1) as usize + 1] - self.cell_start[(r * nx + c0) as usize])
                        as usize;
                }
            }
        }
        let start = buf.len();
        buf.resize(start + room, 0);
        let out = &mut buf[start..];
        let mut m = 0;
        for &(r0, r1) in &rows[..nrows] {
            for r in r0..=r1 {
                for &(c0, c1) in &cols[..ncols] {
                    let s = self.cell_start[(r * nx + c0) as usize] as usize;
                    let e = self.cell_start[(r * nx + c1) as usize + 1] as usize;
                    let cands = self.order[s..e].iter().zip(&self.sorted[s..e]);
                    if let Some(rc2) = self.rc2 {
                        for (&j, &(xb, yb, _)) in cands {
                            let hit = j as usize != i && is_pair_within(&self.domain, rc2, (me.0, me.1), (xb, yb));
                            out[m] = j;
                            m += usize::from(hit);
                        }
                    } else {
                        for (&j, &other) in cands {
                            let hit = j as usize != i && is_pair(&self.domain, self.kappa, me, other);
                            out[m] = j;
                            m += usize::from(hit);
                        }
                    }
                }
            }
        }
        buf.truncate(start + m);
    }

    /// Appends the sorted rows `r0..r0 + counts.len()` to `buf` and their lengths to `counts`.
    fn gather_rows(&self, r0: usize, counts: &mut [u32], buf: &mut Vec<u32>) {
        buf.clear();
        for (k, c) in counts.iter_mut().enumerate() {
            let start = buf.len();
            self.append(r0 + k, buf);
            buf[start..].sort_unstable();
            *c = (buf.len() - start) as u32;
        }
    }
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
    /// identical (bit for bit, same order) whatever the rayon thread count, and identical to [`brute_force`].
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
        let r = self.build_inner(x, y, h, kappa, domain, out);
        if r.is_err() {
            out.reset();
        }
        r
    }

    fn build_inner(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        kappa: f64,
        domain: &Domain,
        out: &mut NeighbourList,
    ) -> Result<(), NeighbourError> {
        let n = x.len();
        let grid = prepare(x, y, h, kappa, domain, GATHER_REACH)?;
        out.offsets.clear();
        out.offsets.resize(n + 1, 0);
        out.indices.clear();
        let Some(grid) = grid else {
            return Ok(());
        };
        self.bin(x, y, h, &grid);
        let g = Gather {
            x,
            y,
            h,
            kappa,
            rc2: uniform_threshold(h, kappa),
            domain: *domain,
            grid,
            cell: &self.cell,
            cell_start: &self.cell_start,
            order: &self.order,
            sorted: &self.sorted,
        };
        // One gather per particle, into per-chunk buffers (fixed chunks of rows,
        // so the result does not depend on the scheduling), a wave of chunks at
        // a time, each wave then copied in chunk order.
        self.chunks.resize_with(WAVE_CHUNKS.min(n.div_ceil(CHUNK_ROWS)), Vec::new);
        let chunks = &mut self.chunks;
        for (w, counts) in out.offsets[1..].chunks_mut(WAVE_CHUNKS * CHUNK_ROWS).enumerate() {
            let first = w * WAVE_CHUNKS * CHUNK_ROWS;
            counts
                .par_chunks_mut(CHUNK_ROWS)
                .zip(chunks.par_iter_mut())
                .enumerate()
                .for_each(|(c, (counts, buf))| g.gather_rows(first + c * CHUNK_ROWS, counts, buf));
            let wave = counts.len().div_ceil(CHUNK_ROWS);
            for c in &chunks[..wave] {
                out.indices.extend_from_slice(c);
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
        Ok(())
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
        self.sorted.resize(n, (0.0, 0.0, 0.0));
        let order = &self.order;
        self.sorted.par_iter_mut().zip(order.par_iter()).for_each(|(s, &j)| {
            let j = j as usize;
            *s = (x[j], y[j], h[j]);
        });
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

/// Reference O(N^2) search with the same rule, for tests (keep it public: integration tests use it).
///
/// Applies the pair rule of [`NeighbourSearch::build`] to every pair, without any input check; on valid input
/// the two results are identical.
pub fn brute_force(x: &[f64], y: &[f64], h: &[f64], kappa: f64, domain: &Domain) -> NeighbourList {
    let n = x.len();
    assert!(y.len() == n && h.len() == n, "brute_force: x, y, h lengths differ");
    let mut out = NeighbourList { offsets: Vec::with_capacity(n + 1), indices: Vec::new() };
    out.offsets.push(0);
    for a in 0..n {
        let pa = (x[a], y[a], h[a]);
        for b in 0..n {
            let pb = (x[b], y[b], h[b]);
            let hit = b != a && is_pair(domain, kappa, pa, pb);
            if hit {
                out.indices.push(b as u32);
            }
        }
        let len = u32::try_from(out.indices.len()).expect("brute_force: more than u32::MAX pairs");
        out.offsets.push(len);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const OPEN: Domain = Domain { periodic: [None, None] };

    /// The CSR arrays, for comparisons.
    fn csr(nl: &NeighbourList) -> (&[u32], &[u32]) {
        (&nl.offsets, &nl.indices)
    }

    fn fast(x: &[f64], y: &[f64], h: &[f64], kappa: f64, d: &Domain) -> NeighbourList {
        let mut s = NeighbourSearch::new();
        let mut nl = NeighbourList::default();
        s.build(x, y, h, kappa, d, &mut nl).expect("valid input");
        nl
    }

    fn check_same(x: &[f64], y: &[f64], h: &[f64], kappa: f64, d: &Domain) -> Result<(), TestCaseError> {
        let a = fast(x, y, h, kappa, d);
        let b = brute_force(x, y, h, kappa, d);
        prop_assert_eq!(&a.offsets, &b.offsets);
        prop_assert_eq!(&a.indices, &b.indices);
        prop_assert_eq!(a.len(), x.len());
        // Symmetric, sorted, no self.
        for i in 0..a.len() {
            let row = a.neighbours(i);
            prop_assert!(row.windows(2).all(|w| w[0] < w[1]));
            for &j in row {
                prop_assert!(j as usize != i);
                prop_assert!(a.neighbours(j as usize).binary_search(&(i as u32)).is_ok());
            }
        }
        Ok(())
    }

    /// Cell of every particle in the grid that `morton_permutation` uses.
    fn cells_of(x: &[f64], y: &[f64], h: &[f64], kappa: f64, d: &Domain) -> Vec<u32> {
        let g = prepare(x, y, h, kappa, d, 1).unwrap().unwrap();
        x.iter().zip(y).map(|(&a, &b)| g.cell_id(a, b)).collect()
    }

    /// Points around a few centres: sums of three uniforms (Gaussian-ish), some exactly coincident.
    fn clustered() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
        let centres = prop::collection::vec((-5.0..5.0f64, -5.0..5.0f64), 1..5);
        let sigma = prop::sample::select(vec![0.0, 1e-12, 1e-7, 1e-3, 0.05, 0.3]);
        (centres, sigma).prop_flat_map(|(c, sigma)| {
            let k = c.len();
            let pt = (0..k, 0u8..8, prop::array::uniform6(-1.0..1.0f64));
            prop::collection::vec(pt, 0..500).prop_map(move |pts| {
                let mut x = Vec::with_capacity(pts.len());
                let mut y = Vec::with_capacity(pts.len());
                for (ci, sel, u) in pts {
                    let (cx, cy) = c[ci];
                    if sel < 2 {
                        x.push(cx);
                        y.push(cy);
                    } else {
                        x.push(cx + sigma * (u[0] + u[1] + u[2]));
                        y.push(cy + sigma * (u[3] + u[4] + u[5]));
                    }
                }
                (x, y)
            })
        })
    }

    /// The largest f64 below a finite `v` (`f64::next_down` needs Rust 1.86).
    fn below(v: f64) -> f64 {
        assert!(v.is_finite());
        if v > 0.0 {
            f64::from_bits(v.to_bits() - 1)
        } else if v < 0.0 {
            f64::from_bits(v.to_bits() + 1)
        } else {
            -f64::from_bits(1)
        }
    }

    /// Coordinate on a periodic axis, biased towards the seam.
    fn periodic_coord(d: &Domain, axis: usize, sel: u8, u: f64) -> f64 {
        let (lo, hi) = d.periodic[axis].unwrap();
        let l = hi - lo;
        let v = match sel {
            0 => lo,
            1 => below(hi),
            2 => lo + 1e-9 * l * u,
            3 => hi - 1e-9 * l * u - 1e-12,
            4 => lo + 0.05 * l * u,
            5 => hi - 0.05 * l * u,
            _ => lo + l * u,
        };
        d.wrap(axis, v)
    }

    fn periodic_case() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>, Domain)> {
        (
            0u8..3,
            -5.0..5.0f64,
            -5.0..5.0f64,
            2.01..12.0f64,
            2.01..12.0f64,
            0.05..0.5f64,
            any::<bool>(),
            prop::collection::vec((0u8..12, 0u8..12, 0.0..1.0f64, 0.0..1.0f64, any::<bool>()), 0..500),
        )
            .prop_map(|(which, lox, loy, fx, fy, h0, mixed, pts)| {
                let kappa = 2.0;
                let hmax = if mixed { 2.0 * h0 } else { h0 };
                let s = kappa * hmax;
                let px = Some((lox, lox + fx * s));
                let py = Some((loy, loy + fy * s));
                let d = match which {
                    0 => Domain { periodic: [px, None] },
                    1 => Domain { periodic: [None, py] },
                    _ => Domain { periodic: [px, py] },
                };
                let (mut x, mut y, mut h) = (vec![], vec![], vec![]);
                for (sx, sy, ux, uy, big) in pts {
                    x.push(if d.periodic[0].is_some() { periodic_coord(&d, 0, sx, ux) } else { 6.0 * ux - 3.0 });
                    y.push(if d.periodic[1].is_some() { periodic_coord(&d, 1, sy, uy) } else { 6.0 * uy - 3.0 });
                    h.push(if mixed && big { 2.0 * h0 } else { h0 });
                }
                (x, y, h, d)
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn uniform_matches_brute_force(
            pts in prop::collection::vec((0.0..10.0f64, 0.0..10.0f64), 0..500),
            h0 in 0.02..1.5f64,
        ) {
            let (x, y): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
            let h = vec![h0; x.len()];
            check_same(&x, &y, &h, 2.0, &OPEN)?;
        }

        #[test]
        fn clustered_matches_brute_force((x, y) in clustered(), h0 in 1e-4..0.5f64) {
            let h = vec![h0; x.len()];
            check_same(&x, &y, &h, 2.0, &OPEN)?;
        }

        #[test]
        fn periodic_matches_brute_force((x, y, h, d) in periodic_case()) {
            check_same(&x, &y, &h, 2.0, &d)?;
        }

        #[test]
        fn mixed_h_matches_brute_force(
            pts in prop::collection::vec((0.0..6.0f64, 0.0..4.0f64, any::<bool>()), 0..500),
            h0 in 0.02..0.6f64,
            kappa in prop::sample::select(vec![2.0, 3.0]),
            periodic_x in any::<bool>(),
        ) {
            let x: Vec<f64> = pts.iter().map(|p| p.0).collect();
            let y: Vec<f64> = pts.iter().map(|p| p.1).collect();
            let h: Vec<f64> = pts.iter().map(|p| if p.2 { 2.0 * h0 } else { h0 }).collect();
            let d = if periodic_x && 6.0 >= 2.0 * kappa * 2.0 * h0 {
                Domain { periodic: [Some((0.0, 6.0)), None] }
            } else {
                OPEN
            };
            check_same(&x, &y, &h, kappa, &d)?;
        }

        #[test]
        fn min_image_and_wrap_ranges(d in -100.0..100.0f64, lo in -10.0..10.0f64, l in 0.1..10.0f64) {
            let dom = Domain { periodic: [Some((lo, lo + l)), None] };
            let hi = lo + l;
            let per = hi - lo;
            let m = dom.min_image(0, d);
            prop_assert!(m >= -0.5 * per && m < 0.5 * per, "min_image {} -> {}", d, m);
            let w = dom.wrap(0, d);
            prop_assert!(w >= lo && w < hi, "wrap {} -> {}", d, w);
            prop_assert_eq!(dom.min_image(1, d), d);
            prop_assert_eq!(dom.wrap(1, d), d);
        }
    }

    #[test]
    fn zero_and_one_particle() {
        let nl = fast(&[], &[], &[], 2.0, &OPEN);
        assert_eq!(nl.offsets, vec![0]);
        assert!(nl.is_empty());
        assert_eq!(nl.total_pairs(), 0);
        let nl = fast(&[1.0], &[2.0], &[0.1], 2.0, &OPEN);
        assert_eq!(nl.offsets, vec![0, 0]);
        assert_eq!(nl.len(), 1);
        assert!(nl.neighbours(0).is_empty());
        let mut s = NeighbourSearch::new();
        assert_eq!(s.morton_permutation(&[], &[], &[], 2.0, &OPEN).unwrap(), Vec::<u32>::new());
        assert_eq!(s.morton_permutation(&[1.0], &[2.0], &[0.1], 2.0, &OPEN).unwrap(), vec![0]);
    }

    #[test]
    fn cut_off_is_strict() {
        // kappa * h_ab = 2 * 0.5 = 1 exactly; distance 1 exactly is out, just below is in.
        let x = [0.0, 1.0, 0.0];
        let y = [0.0, 0.0, below(1.0)];
        let h = [0.5; 3];
        let nl = fast(&x, &y, &h, 2.0, &OPEN);
        assert_eq!(nl.neighbours(0), &[2]);
        assert_eq!(nl.neighbours(1), &[] as &[u32]);
        assert_eq!(nl.neighbours(2), &[0]);
        // Mixed h: h_ab = (0.25 + 0.75)/2 = 0.5.
        let nl = fast(&[0.0, 0.999], &[0.0, 0.0], &[0.25, 0.75], 2.0, &OPEN);
        assert_eq!(nl.neighbours(0), &[1]);
    }

    #[test]
    fn periodic_pair_across_the_seam() {
        let d = Domain { periodic: [Some((0.0, 10.0)), Some((-1.0, 1.0))] };
        let x = [0.1, 9.95, 5.0];
        let y = [-0.99, 0.95, 0.0];
        let h = [0.2; 3];
        let nl = fast(&x, &y, &h, 2.0, &d);
        assert_eq!(nl.neighbours(0), &[1]);
        assert_eq!(nl.neighbours(1), &[0]);
        assert_eq!(csr(&nl), csr(&brute_force(&x, &y, &h, 2.0, &d)));
    }

    #[test]
    fn errors() {
        let mut s = NeighbourSearch::new();
        let mut nl = NeighbourList::default();
        // Period 1.5 < 2 * 2 * 0.5.
        let d = Domain { periodic: [None, Some((0.0, 1.5))] };
        let e = s.build(&[0.0, 0.1], &[0.0, 0.1], &[0.5, 0.5], 2.0, &d, &mut nl).unwrap_err();
        assert_eq!(e, NeighbourError::PeriodTooShort { axis: 1, period: 1.5, support: 1.0 });
        assert!(e.to_string().contains("periodic y axis"));
        assert!(nl.is_empty());
        assert!(s.morton_permutation(&[0.0], &[0.0], &[0.5], 2.0, &d).is_err());
        // Exactly twice the support is allowed.
        let d2 = Domain { periodic: [None, Some((0.0, 2.0))] };
        s.build(&[0.0, 0.1], &[0.0, 1.0], &[0.5, 0.5], 2.0, &d2, &mut nl).unwrap();
        assert_eq!(csr(&nl), csr(&brute_force(&[0.0, 0.1], &[0.0, 1.0], &[0.5, 0.5], 2.0, &d2)));
        // Reversed bounds.
        let d3 = Domain { periodic: [Some((1.0, 0.0)), None] };
        assert!(matches!(
            s.build(&[0.5], &[0.0], &[0.1], 2.0, &d3, &mut nl),
            Err(NeighbourError::PeriodTooShort { axis: 0, .. })
        ));
        // Non-finite.
        let e = s.build(&[0.0, 1.0, f64::NAN], &[0.0; 3], &[0.1; 3], 2.0, &OPEN, &mut nl).unwrap_err();
        assert_eq!(e, NeighbourError::NonFinite { particle: 2 });
        let e = s.build(&[0.0, 1.0], &[0.0; 2], &[0.1, f64::INFINITY], 2.0, &OPEN, &mut nl).unwrap_err();
        assert_eq!(e, NeighbourError::NonFinite { particle: 1 });
        // Outside the periodic box (hi itself is outside).
        let d4 = Domain { periodic: [Some((0.0, 4.0)), None] };
        let e = s.build(&[1.0, 4.0], &[0.0; 2], &[0.1; 2], 2.0, &d4, &mut nl).unwrap_err();
        assert_eq!(e, NeighbourError::OutsidePeriodicBox { particle: 1, axis: 0, value: 4.0 });
        assert!(!e.to_string().is_empty());
    }

    #[test]
    fn morton_permutation_groups_cells() {
        let n = 3000;
        let mut x = Vec::with_capacity(n);
        let mut y = Vec::with_capacity(n);
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut rnd = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..n {
            x.push(10.0 * rnd());
            y.push(if rnd() < 0.1 { 0.5 } else { 7.0 * rnd() });
        }
        let h: Vec<f64> = (0..n).map(|i| if i % 3 == 0 { 0.2 } else { 0.1 }).collect();
        for d in [OPEN, Domain { periodic: [Some((0.0, 10.0)), Some((0.0, 7.0))] }] {
            let mut s = NeighbourSearch::new();
            let perm = s.morton_permutation(&x, &y, &h, 2.0, &d).unwrap();
            // A permutation.
            let mut seen = vec![false; n];
            for &p in &perm {
                assert!(!seen[p as usize]);
                seen[p as usize] = true;
            }
            assert_eq!(perm.len(), n);
            // Contiguous cells, Morton order between cells, stable inside.
            let cells = cells_of(&x, &y, &h, 2.0, &d);
            let g = prepare(&x, &y, &h, 2.0, &d, 1).unwrap().unwrap();
            let mut done = std::collections::HashSet::new();
            for k in 1..n {
                let (a, b) = (perm[k - 1] as usize, perm[k] as usize);
                let (ca, cb) = (cells[a], cells[b]);
                if ca == cb {
                    assert!(a < b, "not stable within a cell");
                } else {
                    assert!(done.insert(ca), "cell {ca} split");
                    assert!(g.morton(x[a], y[a]) < g.morton(x[b], y[b]));
                }
            }
            assert!(!done.contains(&cells[perm[n - 1] as usize]));
            // Searching the permuted set gives the permuted list.
            let px: Vec<f64> = perm.iter().map(|&p| x[p as usize]).collect();
            let py: Vec<f64> = perm.iter().map(|&p| y[p as usize]).collect();
            let ph: Vec<f64> = perm.iter().map(|&p| h[p as usize]).collect();
            let a = fast(&x, &y, &h, 2.0, &d);
            let b = fast(&px, &py, &ph, 2.0, &d);
            let mut inv = vec![0u32; n];
            for (k, &p) in perm.iter().enumerate() {
                inv[p as usize] = k as u32;
            }
            for (k, &p) in perm.iter().enumerate() {
                let mut row: Vec<u32> = a.neighbours(p as usize).iter().map(|&j| inv[j as usize]).collect();
                row.sort_unstable();
                assert_eq!(row, b.neighbours(k));
            }
        }
    }

    #[test]
    fn bit_helpers() {
        assert_eq!(below(1.0), 1.0 - f64::EPSILON / 2.0);
        assert_eq!(below(-1.0), -1.0 - f64::EPSILON);
        assert!(below(0.0) < 0.0);
        assert_eq!(spread_bits(0b1011), 0b100_0101);
        assert_eq!(spread_bits(u32::MAX), 0x5555_5555_5555_5555);
    }

    fn sample(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let m = (n as f64).sqrt() as usize;
        let dp = 0.01;
        let (mut x, mut y, mut h) = (vec![], vec![], vec![]);
        for i in 0..n {
            let (a, b) = ((i % m) as f64, (i / m) as f64);
            // Slightly jittered lattice, periodic in x.
            x.push((a * dp + 0.3 * dp * ((i * 7919) % 101) as f64 / 101.0) % (m as f64 * dp));
            y.push(b * dp + 0.3 * dp * ((i * 104_729) % 97) as f64 / 97.0);
            h.push(if i % 5 == 0 { 2.6 * dp } else { 1.3 * dp });
        }
        (x, y, h)
    }

    #[test]
    fn identical_across_thread_counts() {
        let n = 40_000;
        let (x, y, h) = sample(n);
        let m = (n as f64).sqrt() as usize;
        let d = Domain { periodic: [Some((0.0, m as f64 * 0.01)), None] };
        let run = |k: usize| {
            rayon::ThreadPoolBuilder::new().num_threads(k).build().unwrap().install(|| {
                let mut s = NeighbourSearch::new();
                let mut nl = NeighbourList::default();
                s.build(&x, &y, &h, 2.0, &d, &mut nl).unwrap();
                let perm = s.morton_permutation(&x, &y, &h, 2.0, &d).unwrap();
                (nl, perm)
            })
        };
        let (a, pa) = run(1);
        let (b, pb) = run(2);
        assert!(a.total_pairs() > 10 * n);
        assert_eq!(a.offsets, b.offsets);
        assert_eq!(a.indices, b.indices);
        assert_eq!(pa, pb);
    }

    #[test]
    fn buffers_are_reused() {
        let (x, y, h) = sample(5000);
        let mut s = NeighbourSearch::new();
        let mut nl = NeighbourList::default();
        s.build(&x, &y, &h, 2.0, &OPEN, &mut nl).unwrap();
        let (po, pi) = (nl.offsets.as_ptr(), nl.indices.as_ptr());
        let first = nl.clone();
        s.build(&x, &y, &h, 2.0, &OPEN, &mut nl).unwrap();
        assert_eq!((po, pi), (nl.offsets.as_ptr(), nl.indices.as_ptr()));
        assert_eq!(csr(&first), csr(&nl));
    }

    #[test]
    fn huge_and_sparse_coordinates() {
        // Far-apart groups force a coarsened grid; a span beyond f64::MAX collapses it.
        let x = [0.0, 0.5, 1e12, 1e12 + 0.5, -3e9, 1e300, 1e300, -1.7e308, 1.7e308, 0.2];
        let y = [0.0, 0.0, 5.0, 5.0, 1e10, -1e300, -1e300, 0.0, 0.0, 0.3];
        let h = [0.4; 10];
        for d in [OPEN, Domain { periodic: [None, Some((-2e300, 2e300))] }] {
            let a = fast(&x, &y, &h, 2.0, &d);
            assert_eq!(csr(&a), csr(&brute_force(&x, &y, &h, 2.0, &d)));
            assert!(a.neighbours(0).contains(&1));
            assert!(a.neighbours(5).contains(&6));
        }
        // Cell counts stay bounded.
        let g = prepare(&x, &y, &h, 2.0, &OPEN, 1).unwrap().unwrap();
        assert!(g.cells() <= 4096);
        let mut s = NeighbourSearch::new();
        let perm = s.morton_permutation(&x, &y, &h, 2.0, &OPEN).unwrap();
        assert_eq!(perm.len(), x.len());
    }

    #[test]
    fn zero_smoothing_lengths_have_no_pairs() {
        let nl = fast(&[0.0, 0.0, 1.0], &[0.0; 3], &[0.0; 3], 2.0, &OPEN);
        assert_eq!(nl.offsets, vec![0, 0, 0, 0]);
        assert_eq!(csr(&nl), csr(&brute_force(&[0.0, 0.0, 1.0], &[0.0; 3], &[0.0; 3], 2.0, &OPEN)));
    }
}
