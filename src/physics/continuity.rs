//! Continuity equation, seed eq. 20 (eq. 14 with Φ = 1):
//!
//! (dρ/dt)_a = ρ_a Σ_b (m_b/ρ_b) (u_a − u_b)·∇_a W_ab.
//!
//! The fluid is incompressible, so the densities on the right are the
//! reference densities ρ0 (the state at the start of a step is taken as
//! uncompressed: the divergence-free projection of Cummins & Rudman 1999).
//! Carrying ρ by this equation instead lets the constant mode of the density
//! drift (the PPE of a periodic box cannot remove it): measured, Taylor–Green
//! at 50² reached |ρ/ρ0 − 1| = 15 % after 50 steps and blew up.
//! Walls take part with their own (prescribed) velocity, so fluid approaching
//! a wall compresses the wall particles and the pressure step pushes it back.

use super::Ctx;
use rayon::prelude::*;

/// The volumes V_b = m_b/ρ_b of the pair terms, one division per particle
/// instead of one per pair (it was the slowest instruction of this pass).
pub fn volumes(mass: &[f64], rho: &[f64], out: &mut Vec<f64>) {
    out.resize(mass.len().min(rho.len()), 0.0);
    out.par_iter_mut().zip(mass).zip(rho).for_each(|((o, m), r)| *o = m / r);
}

/// (u_a − u_b)·∇_a W_ab of eq. 20's pair term, ∇_a W_ab = F_ab x_ab: the one
/// expression of every pass that forms the density rate (this one and the
/// fused passes of `density_diffusion` and `shifting`), so that they agree
/// bit for bit.
#[inline(always)]
pub fn pair_divergence((ua, va): (f64, f64), (ub, vb): (f64, f64), (dx, dy): (f64, f64), f: f64) -> f64 {
    (ua - ub) * dx * f + (va - vb) * dy * f
}

/// dρ/dt of particle `a` for the velocity field (u, v) and densities `rho`
/// (kg/m³/s): the reference densities for the projection step, the carried
/// densities for the weakly compressible one. `vol` is m/ρ of the same
/// densities (`volumes`).
pub fn density_rate(
    c: &Ctx,
    rho: &[f64],
    vol: &[f64],
    (u, v): (&[f64], &[f64]),
    a: usize,
    row: std::ops::Range<usize>,
) -> f64 {
    let p = c.p;
    let mut s = 0.0;
    let (xa, ua, va) = (c.pairs.pos(a), u[a], v[a]);
    if c.pairs.is_plain(a) {
        // Every neighbour of a plain row interacts with it (`Pairs::mark_plain`).
        let sum = if c.pairs.is_direct(a) { plain_sum::<true> } else { plain_sum::<false> };
        return rho[a] * sum(c, vol, (u, v), a, row);
    }
    let entries = c.nl.indices[row.clone()].iter().zip(&c.pairs.f[row]);
    for (&b, &f) in entries {
        let b = b as usize;
        if !super::interacts(p, a, b) {
            continue;
        }
        let div = pair_divergence((ua, va), (u[b], v[b]), c.pairs.sep_from(xa, b), f);
        s += vol[b] * div;
    }
    rho[a] * s
}

/// Σ_b V_b (u_a − u_b)·∇_a W_ab over a plain row (`Pairs::mark_plain`), with
/// the separations of `Pairs::sep_in::<DIRECT>`.
fn plain_sum<const DIRECT: bool>(
    c: &Ctx,
    vol: &[f64],
    (u, v): (&[f64], &[f64]),
    a: usize,
    row: std::ops::Range<usize>,
) -> f64 {
    let (xa, ua, va) = (c.pairs.pos(a), u[a], v[a]);
    let mut s = 0.0;
    for (&b, &f) in c.nl.indices[row.clone()].iter().zip(&c.pairs.f[row]) {
        let b = b as usize;
        let div = pair_divergence((ua, va), (u[b], v[b]), c.pairs.sep_in::<DIRECT>(xa, b), f);
        s += vol[b] * div;
    }
    s
}
