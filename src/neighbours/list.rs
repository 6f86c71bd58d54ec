//! The CSR neighbour list, the pair rule shared by the cell search and the brute force, and the brute force.

use super::{Domain, MinImage};
use rayon::prelude::*;

/// Compressed (CSR) neighbour list: the neighbours of particle i are indices[offsets[i]..offsets[i+1]],
/// excluding i itself, in ascending index order, or in the gather's order if so built (`RowOrder`); either
/// way fixed by the positions, so every loop over them is deterministic.
#[derive(Clone, Debug, Default)]
pub struct NeighbourList {
    pub offsets: Vec<u32>, // len n+1
    pub indices: Vec<u32>,
}

impl NeighbourList {
    /// Neighbours of particle `i` (in the list's row order), without `i` itself.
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
    pub fn reset(&mut self) {
        self.offsets.clear();
        self.offsets.push(0);
        self.indices.clear();
    }
}

/// The pair test, shared by the cell search and the brute force so that both
/// evaluate exactly the same expression (`a` is the particle whose row is built).
#[inline]
pub(crate) fn is_pair(
    img: &MinImage,
    kappa: f64,
    (xa, ya, ha): (f64, f64, f64),
    (xb, yb, hb): (f64, f64, f64),
) -> bool {
    let (dx, dy) = img.sep((xa - xb, ya - yb));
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
    if !h.par_iter().all(|v| v.to_bits() == h0.to_bits()) {
        return None;
    }
    let rc = kappa * (0.5 * h0 + 0.5 * h0);
    let rc2 = rc * rc;
    (!rc.is_nan() && rc > 0.0 && rc2.is_finite() && rc2 >= f64::MIN_POSITIVE).then_some(rc2)
}

/// [`is_pair`] with the threshold of [`uniform_threshold`].
#[inline]
pub(crate) fn is_pair_within(img: &MinImage, rc2: f64, (xa, ya): (f64, f64), (xb, yb): (f64, f64)) -> bool {
    let (dx, dy) = img.sep((xa - xb, ya - yb));
    dx * dx + dy * dy < rc2
}

/// Reference O(N^2) search with the same rule, for tests (keep it public: integration tests use it).
///
/// Applies the pair rule of [`NeighbourSearch::build`] to every pair, without any input check; on valid input
/// the two results are identical.
pub fn brute_force(x: &[f64], y: &[f64], h: &[f64], kappa: f64, domain: &Domain) -> NeighbourList {
    let n = x.len();
    let img = MinImage::new(*domain);
    assert!(y.len() == n && h.len() == n, "brute_force: x, y, h lengths differ");
    let mut out = NeighbourList { offsets: Vec::with_capacity(n + 1), indices: Vec::new() };
    out.offsets.push(0);
    for a in 0..n {
        let pa = (x[a], y[a], h[a]);
        for b in 0..n {
            let pb = (x[b], y[b], h[b]);
            let hit = b != a && is_pair(&img, kappa, pa, pb);
            if hit {
                out.indices.push(b as u32);
            }
        }
        let len = u32::try_from(out.indices.len()).expect("brute_force: more than u32::MAX pairs");
        out.offsets.push(len);
    }
    out
}
