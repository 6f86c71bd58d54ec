//! The discrete pressure Poisson equation, seed eq. 23, as rows
//! Σ_b B_ab (P_a − P_b) = (ρ̃_a − ρ0_a)/(ρ0_a Δt²) (eq. 24 corrected, DESIGN.md), with
//!
//! B_ab = −8 m_b/(ρ̃_a + ρ̃_b)² · (x_ab·∇_a W_ab)/(r_ab² + η²) ≥ 0.
//!
//! Row a times m_a is symmetric in (a, b): the row weights handed to the solver.

use super::{Ctx, eta2};

/// Fills B_ab for the entries of row `a`, with the masses `mass` and
/// provisional densities `rho_t`. Solids coupled to a fluid (`fsi`) are rows
/// like fluid ones; solids alone (`coupled` false) take their pressure from
/// their own stress: no PPE coupling, Dirichlet rows. `share` is c of
/// multi-rate stepping (`multirate::pair_scale`; 1 single-rate).
#[allow(clippy::too_many_arguments)] // the fields of eq. 24, each a separate array
pub fn coefficients(
    c: &Ctx,
    coupled: bool,
    share: f64,
    mass: &[f64],
    rho_t: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
    out: &mut [f64],
) {
    let p = c.p;
    for (o, k) in out.iter_mut().zip(row) {
        let b = c.nl.indices[k] as usize;
        if ((p.is_solid(a) || p.is_solid(b)) && !coupled) || !super::interacts(p, a, b) {
            *o = 0.0;
            continue;
        }
        let r2 = c.pairs.r2(a, b);
        let s = rho_t[a] + rho_t[b];
        *o = -8.0 * mass[b] / (s * s) * c.pairs.f[k] * r2 / (r2 + eta2(c.pairs.h_ab(a, b)));
        if share != 1.0 {
            *o *= crate::multirate::pair_scale(
                share,
                crate::multirate::substepped(p, a),
                crate::multirate::substepped(p, b),
            );
        }
    }
}

/// Right-hand side of row `a` (1/s²): compression (ρ̃ > ρ0) raises the pressure.
#[inline]
pub fn rhs(rho_t: f64, rho0: f64, dt: f64) -> f64 {
    (rho_t - rho0) / (rho0 * dt * dt)
}
