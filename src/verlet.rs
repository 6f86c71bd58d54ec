//! A neighbour list with a skin (Verlet 1967): the cell search finds the
//! candidate pairs within κ(1 + s)·h_ab once, and every step keeps those
//! within κ·h_ab by the cell search's own pair test, until some particle has
//! moved more than 0.45·κ·s·h_min from where the candidates were found (then
//! any pair now within κ·h_ab was within κ(1 + s)·h_ab then: |Δr_ab| ≤ 0.9·κ·s·h_min).
//!
//! The kept rows are in ascending index order and pass the same test as a
//! fresh search, so the list is bit for bit the one `NeighbourSearch::build`
//! gives: results do not depend on when the candidates were last rebuilt, and
//! restarts stay exact. It pays where particles move little per step (a stiff
//! wall's elastic step of ~1 µs against the fluid's ~1 ms: candidates last
//! thousands of steps, or until the next re-sort).

use crate::neighbours::{
    Domain, MinImage, NeighbourError, NeighbourList, NeighbourSearch, RowOrder, is_pair, is_pair_within,
    uniform_threshold,
};
use rayon::prelude::*;

/// Rows per filter task (fixed: the split never depends on the thread count).
const CHUNK_ROWS: usize = 512;
/// Chunks filtered in parallel before their rows are appended to the list.
const WAVE_CHUNKS: usize = 16;

/// Fraction of the skin a particle may move before the candidates are rebuilt.
const MOVE_FRACTION: f64 = 0.45;

#[derive(Default)]
pub struct VerletList {
    /// s: the skin as a fraction of the support radius (0: a fresh search every step).
    pub skin: f64,
    /// Without a skin, the rows may be left in the gather's order
    /// ([`RowOrder::Gather`]). With a skin they are always ascending: the kept
    /// rows then equal a fresh search's whenever the candidates were found.
    pub order_rows: RowOrder,
    search: NeighbourSearch,
    candidates: NeighbourList,
    x_ref: Vec<f64>,
    y_ref: Vec<f64>,
    h_ref: Vec<f64>,
    valid: bool,
    chunks: Vec<ChunkBuf>,
    /// Candidate searches done and reused (filter only).
    pub builds: u64,
    pub reuses: u64,
}

impl VerletList {
    pub fn new(skin: f64) -> Self {
        VerletList { skin, ..Default::default() }
    }

    /// Forget the candidates (the particles were re-ordered, added or removed).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// The pairs with |min-image(x_a − x_b)| < κ (h_a + h_b)/2, as `NeighbourSearch::build`.
    pub fn build(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        kappa: f64,
        domain: &Domain,
        out: &mut NeighbourList,
    ) -> Result<(), NeighbourError> {
        if self.skin <= 0.0 {
            self.search.order_rows = self.order_rows;
            return self.search.build(x, y, h, kappa, domain, out);
        }
        self.search.order_rows = RowOrder::Ascending;
        if !self.reusable(x, y, h, kappa, domain) {
            match self.search.build(x, y, h, kappa * (1.0 + self.skin), domain, &mut self.candidates) {
                Ok(()) => {}
                // A period too short for the wider support: search without a skin.
                Err(NeighbourError::PeriodTooShort { .. }) => {
                    self.valid = false;
                    return self.search.build(x, y, h, kappa, domain, out);
                }
                Err(e) => {
                    self.valid = false;
                    out.reset();
                    return Err(e);
                }
            }
            for (dst, src) in [(&mut self.x_ref, x), (&mut self.y_ref, y), (&mut self.h_ref, h)] {
                dst.clear();
                dst.extend_from_slice(src);
            }
            self.valid = true;
            self.builds += 1;
        } else {
            self.reuses += 1;
        }
        self.filter(x, y, h, kappa, domain, out);
        Ok(())
    }

    /// [`build`](Self::build), and without a skin the pair geometry of
    /// `NeighbourSearch::build_with_geometry` too (returns whether `r2` and
    /// `direct` were filled; with a skin they never are).
    #[allow(clippy::too_many_arguments)] // build's inputs and the two outputs
    pub fn build_with_geometry(
        &mut self,
        x: &[f64],
        y: &[f64],
        h: &[f64],
        kappa: f64,
        domain: &Domain,
        out: &mut NeighbourList,
        (r2, direct): (&mut Vec<f64>, &mut Vec<bool>),
    ) -> Result<bool, NeighbourError> {
        if self.skin <= 0.0 {
            self.search.order_rows = self.order_rows;
            return self.search.build_with_geometry(x, y, h, kappa, domain, out, r2, direct);
        }
        self.build(x, y, h, kappa, domain, out).map(|()| false)
    }

    fn reusable(&self, x: &[f64], y: &[f64], h: &[f64], kappa: f64, domain: &Domain) -> bool {
        if !self.valid || self.x_ref.len() != x.len() || self.h_ref[..] != *h {
            return false;
        }
        let h_min = h.iter().copied().filter(|&v| v > 0.0).fold(f64::INFINITY, f64::min);
        let limit = MOVE_FRACTION * kappa * self.skin * h_min;
        let limit2 = limit * limit;
        (0..x.len()).into_par_iter().with_min_len(4096).all(|i| {
            let dx = domain.min_image(0, x[i] - self.x_ref[i]);
            let dy = domain.min_image(1, y[i] - self.y_ref[i]);
            dx * dx + dy * dy <= limit2
        })
    }

    /// Keeps the candidates that pass the exact pair test, rows in order.
    fn filter(&mut self, x: &[f64], y: &[f64], h: &[f64], kappa: f64, domain: &Domain, out: &mut NeighbourList) {
        let n = x.len();
        let cand = &self.candidates;
        let rc2 = uniform_threshold(h, kappa);
        let img = MinImage::new(*domain);
        out.offsets.clear();
        out.offsets.resize(n + 1, 0);
        out.indices.clear();
        // A wave of chunks at a time, each wave then appended in chunk order:
        // the chunk buffers hold one wave's rows, not a second copy of the
        // list (112 bytes per particle at 10⁶, as in `NeighbourSearch`).
        self.chunks.resize_with(WAVE_CHUNKS.min(n.div_ceil(CHUNK_ROWS)), ChunkBuf::default);
        let chunks = &mut self.chunks;
        for (wave, counts) in out.offsets[1..].chunks_mut(WAVE_CHUNKS * CHUNK_ROWS).enumerate() {
            let first = wave * WAVE_CHUNKS * CHUNK_ROWS;
            counts.par_chunks_mut(CHUNK_ROWS).zip(chunks.par_iter_mut()).enumerate().for_each(|(c, (counts, buf))| {
                let buf = &mut buf.0;
                buf.clear();
                for (k, count) in counts.iter_mut().enumerate() {
                    let a = first + c * CHUNK_ROWS + k;
                    let start = buf.len();
                    let cands = cand.neighbours(a);
                    // Room for every candidate, each written and the end moved
                    // on for a hit only (no branch on the test's outcome).
                    buf.resize(start + cands.len(), 0);
                    let out = &mut buf[start..];
                    let m = match rc2 {
                        Some(rc2) => keep_within(&img, rc2, (x[a], y[a]), cands, (x, y), out),
                        None => {
                            let me = (x[a], y[a], h[a]);
                            let mut m = 0;
                            for &b in cands {
                                let j = b as usize;
                                out[m] = b;
                                m += usize::from(is_pair(&img, kappa, me, (x[j], y[j], h[j])));
                            }
                            m
                        }
                    };
                    buf.truncate(start + m);
                    *count = m as u32;
                }
            });
            for c in &chunks[..counts.len().div_ceil(CHUNK_ROWS)] {
                out.indices.extend_from_slice(&c.0);
            }
        }
        let mut total = 0u32;
        for o in &mut out.offsets[1..] {
            total += *o;
            *o = total;
        }
    }
}

/// The kept rows of one chunk of a wave, on cache lines of its own: its
/// thread resizes the `Vec` row by row, and the headers of chunks side by
/// side shared a line (as `NeighbourSearch`'s chunks did).
#[derive(Default)]
#[repr(align(128))]
struct ChunkBuf(Vec<u32>);

/// The candidates `cands` of the row at `xa` that pass [`is_pair_within`],
/// written to the front of `out` in order; returns their number. A row whose
/// every difference is left as it is by the minimum image (`MinImage::halves`:
/// no candidate across a periodic seam) takes the test on the plain
/// differences, branch-free, so that it vectorises: the same expression as
/// `is_pair_within` there. Any other row takes `is_pair_within` itself.
fn keep_within(
    img: &MinImage,
    rc2: f64,
    (xa, ya): (f64, f64),
    cands: &[u32],
    (x, y): (&[f64], &[f64]),
    out: &mut [u32],
) -> usize {
    let (hx, hy) = img.halves();
    // The high bit is free below 2³¹ particles.
    let mut direct = x.len() <= 1 << 31;
    for (o, &b) in out.iter_mut().zip(cands) {
        let j = b as usize;
        let (dx, dy) = (xa - x[j], ya - y[j]);
        direct &= (dx >= -hx) & (dx < hx) & (dy >= -hy) & (dy < hy);
        // The test's outcome in the high bit, the index below it (u32 indices < 2³¹ here).
        *o = b | (u32::from(dx * dx + dy * dy < rc2) << 31);
    }
    let mut m = 0;
    if direct {
        for k in 0..cands.len() {
            let v = out[k];
            out[m] = v & !(1 << 31);
            m += (v >> 31) as usize;
        }
    } else {
        for &b in cands {
            let j = b as usize;
            out[m] = b;
            m += usize::from(is_pair_within(img, rc2, (xa, ya), (x[j], y[j])));
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice(n: usize, seed: u64, two_h: bool) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut s = seed;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut x, mut y, mut h) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            for j in 0..n {
                x.push((i as f64 + 0.5 + 0.2 * rnd()) / n as f64);
                y.push((j as f64 + 0.5 + 0.2 * rnd()) / n as f64);
                // Two smoothing lengths, as a fluid beside a finer solid.
                h.push(if two_h && j < n / 3 { 0.5 / n as f64 } else { 1.2 / n as f64 });
            }
        }
        (x, y, h)
    }

    /// Over steps of small random motion (periodic in x), the filtered list is
    /// the fresh search's, entry for entry, while the candidates are reused,
    /// and after they are rebuilt.
    #[test]
    fn filtered_list_equals_a_fresh_search() {
        for two_h in [true, false] {
            let (builds, reuses) = follow(30, 60, two_h);
            assert!(builds >= 2 && reuses >= 20, "builds {builds} reuses {reuses}");
        }
    }

    /// More rows than one wave of chunks (16 × 512).
    #[test]
    fn filtered_list_equals_a_fresh_search_over_several_waves() {
        let (builds, reuses) = follow(100, 8, false);
        assert!(builds >= 1 && reuses >= 4, "builds {builds} reuses {reuses}");
    }

    /// Steps an n × n lattice (with two smoothing lengths or one: the test
    /// of `keep_within` or `is_pair`) and compares the two lists each step; returns
    /// the candidate searches done and reused.
    fn follow(n: usize, steps: usize, two_h: bool) -> (u64, u64) {
        let (mut x, mut y, h) = lattice(n, 3, two_h);
        let domain = Domain { periodic: [Some((0.0, 1.0)), None] };
        // Asked for the gather's order, which a skin overrides: its rows stay ascending.
        let mut verlet = VerletList { order_rows: RowOrder::Gather, ..VerletList::new(0.1) };
        let mut fresh = NeighbourSearch::new();
        let (mut a, mut b) = (NeighbourList::default(), NeighbourList::default());
        let mut s = 7u64;
        for step in 0..steps {
            verlet.build(&x, &y, &h, 3.0, &domain, &mut a).unwrap();
            fresh.build(&x, &y, &h, 3.0, &domain, &mut b).unwrap();
            assert_eq!(a.offsets, b.offsets, "step {step}");
            assert_eq!(a.indices, b.indices, "step {step}");
            for (xi, yi) in x.iter_mut().zip(y.iter_mut()) {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let r = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                *xi = domain.wrap(0, *xi + 2e-4 * 30.0 / n as f64 * r);
                *yi += 2e-4 * 30.0 / n as f64 * (r + 0.5);
            }
        }
        (verlet.builds, verlet.reuses)
    }
}
