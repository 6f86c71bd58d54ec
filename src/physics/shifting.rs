//! Particle shifting for projection SPH, the Fickian form of Lind et al.
//! (2012, J. Comput. Phys. 231:1499, eqs. 17–22):
//!
//! δr_a = −D ∇C_a,  D = A h_a²  (A ≤ 0.5 for stability; Lind et al. use 0.5),
//! ∇C_a = Σ_b (m_b/ρ_b) (1 + R (W_ab/W(Δp))ⁿ) ∇_a W_ab,
//!
//! where the bracket is their anti-clumping term (R = 0.2, n = 4, Δp the
//! initial particle spacing), which pushes apart the close pairs that a
//! flow with hyperbolic points (Taylor–Green) lines up. The shift is capped
//! at |δr_a| ≤ 0.1 h_a and the velocity is corrected to the shifted position
//! by a first-order Taylor step u_a ← u_a + (δr_a·∇)u_a, with
//! ∇u_a = Σ_b (m_b/ρ_b)(u_b − u_a) ⊗ ∇_a W_ab (Lind et al. 2012, eq. 27).
//! Only fluid particles are shifted; walls and solids count in ∇C (they fill
//! space as fluid does; a solid left out was a hole that drew the fluid into
//! it). Lind et al.'s D is per step, for a step at the fluid's own limit; when
//! the solids' elastic-wave limit sets Δt (the seed's wall: 4.9e-7 s against
//! the fluid's 3.7e-3 s) the shift is scaled by Δt_elastic/Δt_fluid < 1, so
//! that the particles are shifted as much per unit time as the fluid alone
//! would be (unscaled, the seed's fluid flooded its walls within a few
//! hundred steps). Fluid-only cases are unchanged.
//!
//! `form = "velocity"` takes instead the diffusion coefficient of Skillen et
//! al. (2013, Comput. Methods Appl. Mech. Engrg. 265:163, "generalised
//! Fickian smoothing"), D = A h |u_a| Δt: the shift then scales with the
//! distance the particle travels in the step, so the particles are shifted
//! as much per unit time whatever Δt is, and not at all where the fluid is
//! at rest (Lind et al.'s D = A h² is per step: halving Δt doubles the
//! shifting per unit time). The elastic-limit fraction does not apply to it.

use super::Ctx;
use crate::kernel;

/// Parameters of the shift (case file `[shifting]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShiftParams {
    /// A in D = A h².
    pub coefficient: f64,
    /// R of the anti-clumping term.
    pub clump_r: f64,
    /// n of the anti-clumping term.
    pub clump_n: i32,
    /// Shift particles that have an inlet or outlet buffer particle among
    /// their neighbours (`[shifting] near_buffers`).
    pub near_buffers: bool,
    /// Taylor-correct the velocity to the shifted position (`[shifting] velocity_correction`).
    pub velocity_correction: bool,
    /// D = A h² per step (Lind et al.) or D = A h |u| Δt (Skillen et al.).
    pub form: ShiftForm,
}

/// The diffusion coefficient D of the shift (`[shifting] form`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ShiftForm {
    /// D = A h² (Lind et al. 2012), scaled by the elastic-limit fraction.
    #[default]
    PerStep,
    /// D = A h |u_a| Δt (Skillen et al. 2013).
    Velocity,
}

/// The shift δr of fluid particle `a` and its Taylor-corrected velocity change,
/// with D = A h² · `fraction` (Δt_elastic/Δt_fluid, at most 1), or D = A h |u_a| Δt
/// for [`ShiftForm::Velocity`]. `vol` is m/ρ0 per particle
/// (`continuity::volumes`). Returns [δx, δy, δu, δv].
pub fn shift(
    c: &Ctx,
    sp: &ShiftParams,
    (fraction, dt): (f64, f64),
    vol: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 4] {
    let p = c.p;
    if !p.is_fluid(a) {
        return [0.0; 4];
    }
    let h = p.h[a];
    // Δp from the particle's own area m/ρ0 = Δp².
    let w_dp = kernel::w((p.mass[a] / p.rho0[a]).sqrt(), h);
    let Some([gx, gy, gux, guy, gvx, gvy]) = (match sp.clump_n {
        // x⁴ as `powi` forms it, (x·x)·(x·x) (its 1·y is exact), unrolled.
        4 => row_sums(c, sp, vol, a, row, w_dp, |x| (x * x) * (x * x)),
        n => row_sums(c, sp, vol, a, row, w_dp, |x| powi(x, n)),
    }) else {
        return [0.0; 4];
    };
    let d = match sp.form {
        ShiftForm::PerStep => sp.coefficient * h * h * fraction.min(1.0),
        ShiftForm::Velocity => sp.coefficient * h * p.u[a].hypot(p.v[a]) * dt,
    };
    let (mut sx, mut sy) = (-d * gx, -d * gy);
    let cap = 0.1 * h;
    // |δr| ≤ cap. `hypot` (a library call, 4 % of a Taylor–Green step when
    // made for every particle) only where the squares come within 1e-3 of
    // the cap or fail to compare (overflow, NaN): the same outcome, since
    // the squares' sum is within a few ulp of hypot².
    let l2 = sx * sx + sy * sy;
    if l2.is_nan() || l2 >= 0.999 * cap * cap {
        let len = sx.hypot(sy);
        if len > cap {
            sx *= cap / len;
            sy *= cap / len;
        }
    }
    if !sp.velocity_correction {
        return [sx, sy, 0.0, 0.0];
    }
    [sx, sy, sx * gux + sy * guy, sx * gvx + sy * gvy]
}

/// [`sums`] of row `a`, specialised for its kind (`Pairs::is_plain`,
/// `Pairs::is_direct`).
#[inline(always)]
#[allow(clippy::too_many_arguments)] // as `sums`
fn row_sums(
    c: &Ctx,
    sp: &ShiftParams,
    vol: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
    w_dp: f64,
    pow: impl Fn(f64) -> f64,
) -> Option<[f64; 6]> {
    match (c.pairs.is_plain(a), c.pairs.is_direct(a)) {
        (true, true) => sums::<true, true>(c, sp, vol, a, row, w_dp, pow),
        (true, false) => sums::<true, false>(c, sp, vol, a, row, w_dp, pow),
        (false, true) => sums::<false, true>(c, sp, vol, a, row, w_dp, pow),
        (false, false) => sums::<false, false>(c, sp, vol, a, row, w_dp, pow),
    }
}

/// The sums of row `a`: ∇C_a (x, y) and ∇u_a (∂u/∂x, ∂u/∂y, ∂v/∂x, ∂v/∂y);
/// None when a buffer neighbour excludes the row (unless `near_buffers`).
/// `PLAIN`: the row is marked by `Pairs::mark_plain` (no buffer neighbour,
/// and every neighbour's m/ρ0 is a's), so those reads are skipped; `pow` is
/// x ↦ x^clump_n. `DIRECT`: separations by `Pairs::sep_in::<true>`.
#[inline(always)]
#[allow(clippy::too_many_arguments)] // the row, its weights and the two specialisations
fn sums<const PLAIN: bool, const DIRECT: bool>(
    c: &Ctx,
    sp: &ShiftParams,
    vol: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
    w_dp: f64,
    pow: impl Fn(f64) -> f64,
) -> Option<[f64; 6]> {
    let p = c.p;
    let (mut gx, mut gy) = (0.0, 0.0);
    let (mut gux, mut guy, mut gvx, mut gvy) = (0.0, 0.0, 0.0, 0.0);
    let (xa, ua, va, vol_a) = (c.pairs.pos(a), p.u[a], p.v[a], vol[a]);
    let entries = c.nl.indices[row.clone()].iter().zip(&c.pairs.f[row.clone()]).zip(&c.pairs.w[row]);
    for ((&b, &f), &w) in entries {
        let b = b as usize;
        if !PLAIN && !sp.near_buffers && p.is_buffer(b) {
            return None;
        }
        let vol = if PLAIN { vol_a } else { vol[b] };
        let (dx, dy) = c.pairs.sep_in::<DIRECT>(xa, b);
        let (wx, wy) = (f * dx, f * dy);
        let ratio = w / w_dp;
        let clump = 1.0 + sp.clump_r * pow(ratio);
        gx += vol * clump * wx;
        gy += vol * clump * wy;
        let (du, dv) = (p.u[b] - ua, p.v[b] - va);
        gux += vol * du * wx;
        guy += vol * du * wy;
        gvx += vol * dv * wx;
        gvy += vol * dv * wy;
    }
    Some([gx, gy, gux, guy, gvx, gvy])
}

/// xⁿ by binary powering, inlined: the operations of `f64::powi` with a
/// run-time exponent (the `__powidf2` of compiler-rt and libgcc), so bit for
/// bit its value, without a library call per pair (2 % of a Taylor–Green
/// step went to that call). `n` ≥ 0 (`clump_n` is 1 to 8).
#[inline]
fn powi(mut x: f64, n: i32) -> f64 {
    let mut n = n.unsigned_abs();
    let mut y = if n % 2 == 1 { x } else { 1.0 };
    loop {
        n >>= 1;
        if n == 0 {
            return y;
        }
        x *= x;
        if n % 2 == 1 {
            y *= x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::powi;

    #[test]
    fn powi_is_f64_powi_bit_for_bit() {
        for n in 0..=8 {
            for i in 0..500 {
                let x = 0.003 + 0.0137 * i as f64;
                // black_box keeps the exponent a run-time value, as in `shift`.
                let want = x.powi(std::hint::black_box(n));
                assert_eq!(powi(x, n).to_bits(), want.to_bits(), "x = {x}, n = {n}");
            }
        }
    }
}
