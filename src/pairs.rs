//! Pair geometry computed once per step and reused by every pass of the step:
//! for each CSR entry (a, b) the minimum-image separation x_ab = x_a − x_b,
//! the kernel value W_ab and the kernel gradient factor
//! F_ab = W'(r_ab, h_ab)/r_ab, so that ∇_a W_ab = F_ab x_ab (seed eq. 16),
//! with h_ab = (h_a + h_b)/2. r_ab² and h_ab are recomputed where used
//! ([`Pairs::r2`], [`Pairs::h_ab`]), bit for bit the values the kernel took:
//! four arrays per entry instead of six (a third less to store and stream;
//! 28–40 entries per particle).

use crate::kernel;
use crate::neighbours::{Domain, NeighbourList};
use rayon::prelude::*;

/// The entries of one row: (particle, dx, dy, F, W).
type PairRow<'a> = (usize, &'a mut [f64], &'a mut [f64], &'a mut [f64], &'a mut [f64]);

#[derive(Clone, Debug, Default)]
pub struct Pairs {
    pub dx: Vec<f64>,
    pub dy: Vec<f64>,
    /// F_ab = W'(r, h_ab)/r (1/m⁴), ≤ 0.
    pub f: Vec<f64>,
    /// W_ab = W(r_ab, h_ab) (1/m²).
    pub w: Vec<f64>,
    /// h per particle, as the entries were computed with.
    pub h: Vec<f64>,
}

impl Pairs {
    /// Fills the cache for every entry of `nl` (rows computed in parallel,
    /// each writing only its own entries).
    pub fn compute(&mut self, nl: &NeighbourList, x: &[f64], y: &[f64], h: &[f64], domain: &Domain) {
        let m = nl.indices.len();
        for v in [&mut self.dx, &mut self.dy, &mut self.f, &mut self.w] {
            v.resize(m, 0.0);
        }
        let n = nl.len();
        self.h.clear();
        self.h.extend_from_slice(&h[..n]);
        // Split the entry arrays into one mutable slice per row.
        let mut rows: Vec<PairRow> = Vec::with_capacity(n);
        let (mut dx, mut dy, mut f, mut ww) = (&mut self.dx[..], &mut self.dy[..], &mut self.f[..], &mut self.w[..]);
        for a in 0..n {
            let len = (nl.offsets[a + 1] - nl.offsets[a]) as usize;
            let (d0, d1) = dx.split_at_mut(len);
            let (e0, e1) = dy.split_at_mut(len);
            let (f0, f1) = f.split_at_mut(len);
            let (w0, w1) = ww.split_at_mut(len);
            rows.push((a, d0, e0, f0, w0));
            (dx, dy, f, ww) = (d1, e1, f1, w1);
        }
        rows.par_iter_mut().with_min_len(256).for_each(|(a, dx, dy, f, ww)| {
            let a = *a;
            let mut scales = kernel::Scales::new(h[a]);
            for (k, &b) in nl.neighbours(a).iter().enumerate() {
                let b = b as usize;
                let sx = domain.min_image(0, x[a] - x[b]);
                let sy = domain.min_image(1, y[a] - y[b]);
                let rr = sx * sx + sy * sy;
                let hab = 0.5 * (h[a] + h[b]);
                dx[k] = sx;
                dy[k] = sy;
                if hab.to_bits() != scales.h.to_bits() {
                    scales = kernel::Scales::new(hab);
                }
                (ww[k], f[k]) = scales.w_and_grad_factor(rr.sqrt());
            }
        });
    }
}

impl Pairs {
    /// r_ab² of entry `k` (the value its kernel was evaluated at).
    #[inline]
    pub fn r2(&self, k: usize) -> f64 {
        self.dx[k] * self.dx[k] + self.dy[k] * self.dy[k]
    }

    /// h_ab = (h_a + h_b)/2 of the pair (a, b) (either order: the sum commutes exactly).
    #[inline]
    pub fn h_ab(&self, a: usize, b: usize) -> f64 {
        0.5 * (self.h[a] + self.h[b])
    }
}

/// Runs `f(a, range)` for every particle `a` in parallel, writing `out[a]`:
/// the per-particle gather used by every physics pass.
pub fn gather<T: Send, F>(nl: &NeighbourList, out: &mut [T], f: F)
where
    F: Fn(usize, std::ops::Range<usize>) -> T + Sync,
{
    out.par_iter_mut().enumerate().with_min_len(256).for_each(|(a, o)| {
        let r = nl.offsets[a] as usize..nl.offsets[a + 1] as usize;
        *o = f(a, r);
    });
}
