//! The quintic spline kernel of Morris et al. (1997), seed eq. 12, in 2-D.
//!
//! W(r, h) = 7/(478 π h²) f(s), s = r/h, with
//! f = (3−s)⁵ − 6(2−s)⁵ + 15(1−s)⁵ on [0,1), (3−s)⁵ − 6(2−s)⁵ on [1,2),
//! (3−s)⁵ on [2,3), 0 beyond. The seed prints the normalisation without the
//! 1/h² (DESIGN.md erratum). Support radius 3h.
//! Gradient (seed eq. 16, same index in both terms): ∇_a W_ab = W'(r) x_ab / r.

/// Support radius in units of h.
pub const SUPPORT: f64 = 3.0;

const SIGMA_2D: f64 = 7.0 / (478.0 * std::f64::consts::PI);

#[inline]
fn p5(t: f64) -> f64 {
    let t2 = t * t;
    t2 * t2 * t
}
#[inline]
fn p4(t: f64) -> f64 {
    let t2 = t * t;
    t2 * t2
}

/// Kernel value W(r, h) (1/m²).
#[inline]
pub fn w(r: f64, h: f64) -> f64 {
    let s = r / h;
    let f = if s < 1.0 {
        p5(3.0 - s) - 6.0 * p5(2.0 - s) + 15.0 * p5(1.0 - s)
    } else if s < 2.0 {
        p5(3.0 - s) - 6.0 * p5(2.0 - s)
    } else if s < 3.0 {
        p5(3.0 - s)
    } else {
        0.0
    };
    SIGMA_2D / (h * h) * f
}

/// dW/dr (1/m³), ≤ 0.
#[inline]
pub fn dw_dr(r: f64, h: f64) -> f64 {
    let s = r / h;
    let g = if s < 1.0 {
        p4(3.0 - s) - 6.0 * p4(2.0 - s) + 15.0 * p4(1.0 - s)
    } else if s < 2.0 {
        p4(3.0 - s) - 6.0 * p4(2.0 - s)
    } else if s < 3.0 {
        p4(3.0 - s)
    } else {
        0.0
    };
    -5.0 * SIGMA_2D / (h * h * h) * g
}

/// W(r, h) and F(r, h) = W'(r)/r together, from one set of powers: bit for bit
/// `(w(r, h), grad_factor(r, h))` (the same operations in the same order).
///
/// Branch-free: each of (3−s), (2−s), (1−s) is clamped at 0, so a term whose
/// piece does not apply contributes an exact +0 (x − 0·0 and x + 0 are x).
/// The neighbours of a particle fall in all three pieces, so the branches of
/// `w` mispredicted about once per pair (the pair geometry is ~20 % of a
/// Taylor–Green step).
#[inline]
pub fn w_and_grad_factor(r: f64, h: f64) -> (f64, f64) {
    Scales::new(h).w_and_grad_factor(r)
}

/// The h-dependent factors of W and F, σ/h² and −5σ/h³, for a run of
/// pairs with the same h_ab (one material): two divisions per row instead
/// of per pair. `Scales::new(h).w_and_grad_factor(r)` is bit for bit
/// `w_and_grad_factor(r, h)`.
#[derive(Clone, Copy, Debug)]
pub struct Scales {
    pub h: f64,
    w: f64,
    f: f64,
}

impl Scales {
    #[inline]
    pub fn new(h: f64) -> Self {
        Scales { h, w: SIGMA_2D / (h * h), f: -5.0 * SIGMA_2D / (h * h * h) }
    }

    /// (W(r, h), F(r, h)) for this h.
    #[inline]
    pub fn w_and_grad_factor(&self, r: f64) -> (f64, f64) {
        let s = r / self.h;
        let (t3, t2, t1) = (pos(3.0 - s), pos(2.0 - s), pos(1.0 - s));
        let (q3, q2, q1) = (p4(t3), p4(t2), p4(t1));
        let f = q3 * t3 - 6.0 * (q2 * t2) + 15.0 * (q1 * t1);
        let g = q3 - 6.0 * q2 + 15.0 * q1;
        let w = self.w * f;
        let fr = if r > 0.0 { self.f * g / r } else { 0.0 };
        (w, fr)
    }
}

/// max(t, 0), and 0 for NaN (as the comparisons of `w` give), without a branch.
#[inline]
fn pos(t: f64) -> f64 {
    if t > 0.0 { t } else { 0.0 }
}

/// F(r, h) = W'(r)/r (1/m⁴), so that ∇_a W_ab = F x_ab. Zero at r = 0 (x_ab = 0 there).
#[inline]
pub fn grad_factor(r: f64, h: f64) -> f64 {
    if r > 0.0 { dw_dr(r, h) / r } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalised_in_2d() {
        // ∫ W dA = 2π ∫ W(r) r dr = 1.
        let h = 0.37;
        let n = 200_000;
        let dr = SUPPORT * h / n as f64;
        let s: f64 = (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                2.0 * std::f64::consts::PI * w(r, h) * r * dr
            })
            .sum();
        assert!((s - 1.0).abs() < 1e-9, "integral {s}");
    }

    #[test]
    fn derivative_matches_finite_difference_and_is_non_positive() {
        let h = 1.3;
        for i in 1..300 {
            let r = i as f64 * 0.01 * h;
            let e = 1e-6 * h;
            let fd = (w(r + e, h) - w(r - e, h)) / (2.0 * e);
            assert!((dw_dr(r, h) - fd).abs() < 1e-6 * (1.0 + fd.abs()), "r={r}");
            assert!(dw_dr(r, h) <= 0.0);
        }
        assert_eq!(w(3.0 * h, h), 0.0);
        assert_eq!(dw_dr(3.0 * h, h), 0.0);
    }

    #[test]
    fn value_and_gradient_together_are_bit_identical() {
        for h in [1e-3, 0.37, 1.3] {
            for i in 0..=700 {
                let r = i as f64 * 0.005 * h;
                let (wv, f) = w_and_grad_factor(r, h);
                assert_eq!(wv.to_bits(), w(r, h).to_bits(), "w at r = {r}, h = {h}");
                assert_eq!(f.to_bits(), grad_factor(r, h).to_bits(), "F at r = {r}, h = {h}");
            }
        }
    }

    #[test]
    fn lattice_sum_is_close_to_one() {
        // Σ_b V_b W_ab on a square lattice with h = dx is a partition of unity to < 1e-3.
        let dx = 0.01;
        let h = dx;
        let mut s = 0.0;
        for i in -5..=5 {
            for j in -5..=5 {
                let r = ((i * i + j * j) as f64).sqrt() * dx;
                s += dx * dx * w(r, h);
            }
        }
        assert!((s - 1.0).abs() < 1e-3, "{s}");
    }
}
