//! Morris et al. (1997) viscous term, seed eq. 17:
//!
//! (1/ρ ∇·τ)_a = Σ_b m_b (μ_a + μ_b) u_ab (x_ab·∇_a W_ab) / (ρ_a ρ_b (r_ab² + η²)),
//!
//! with u_ab = u_a − u_b between fluid particles and, for a wall neighbour b,
//! ρ = ρ0 (incompressible), and the ghost-velocity difference of eq. 29 (Morris's reading, DESIGN.md):
//! u_ab = β (u_a − u_O), β = min(1.5, 1 + d_b/d_a) — see `boundary::walls`.

use super::{Ctx, eta2};
use crate::boundary::walls;
use crate::particles::Kind;

/// Viscous acceleration of fluid particle `a` (m/s²). Zero for walls.
/// `solid_normals`: the current surface normals of coupled elastic solids
/// (`fsi`); None when no solid touches the fluid.
pub fn acceleration(
    c: &Ctx,
    beta_max: f64,
    solid_normals: Option<&[[f64; 2]]>,
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    let p = c.p;
    if !p.is_fluid(a) {
        return [0.0, 0.0];
    }
    let (mut ax, mut ay) = (0.0, 0.0);
    let pairs = c.pairs;
    // Row a's values, read once (the same expressions as per pair, so the same bits).
    let (xa, ua, va, mu_a, r0_a, h_a) = (pairs.pos(a), p.u[a], p.v[a], p.mu[a], p.rho0[a], pairs.h[a]);
    if pairs.is_plain(a) {
        let sum = if pairs.is_direct(a) { plain::<true> } else { plain::<false> };
        return sum(c, a, row);
    }
    let entries = c.nl.indices[row.clone()].iter().zip(&pairs.f[row.clone()]);
    for (k, (&b, &f)) in row.zip(entries) {
        let b = b as usize;
        if p.is_solid(b) {
            if let Some(normals) = solid_normals {
                let acc = crate::physics::fsi::viscous_pair(c, normals, beta_max, a, b, k, 1.0);
                ax += acc[0];
                ay += acc[1];
            }
            continue;
        }
        let (dx, dy) = pairs.sep_from(xa, b);
        let (ux, uy, mu_b) = if p.is_liquid(b) {
            (ua - p.u[b], va - p.v[b], p.mu[b])
        } else {
            debug_assert_eq!(p.kind_of(b), Kind::Wall);
            let beta = walls::ghost_beta(p, b, dx, dy, beta_max);
            // The ghost particle takes the fluid's viscosity (seed section V).
            (beta * (ua - p.u[b]), beta * (va - p.v[b]), mu_a)
        };
        let r2 = dx * dx + dy * dy;
        let xdotgrad = f * r2; // x_ab·∇_a W_ab ≤ 0
        let h_ab = 0.5 * (h_a + pairs.h[b]);
        let s = p.mass[b] * (mu_a + mu_b) * xdotgrad / (r0_a * p.rho0[b] * (r2 + eta2(h_ab)));
        ax += s * ux;
        ay += s * uy;
    }
    [ax, ay]
}

/// The viscous acceleration of a plain row (`Pairs::mark_plain`): every
/// neighbour is fluid with a's m, μ, ρ0 and h, so this is the general loop's
/// expression with b's values read as a's; separations by
/// `Pairs::sep_in::<DIRECT>`.
fn plain<const DIRECT: bool>(c: &Ctx, a: usize, row: std::ops::Range<usize>) -> [f64; 2] {
    let (p, pairs) = (c.p, c.pairs);
    let (xa, ua, va, mu_a, r0_a, h_a) = (pairs.pos(a), p.u[a], p.v[a], p.mu[a], p.rho0[a], pairs.h[a]);
    let k = p.mass[a] * (mu_a + mu_a);
    let (d, e2) = (r0_a * r0_a, eta2(0.5 * (h_a + h_a)));
    let (mut ax, mut ay) = (0.0, 0.0);
    for (&b, &f) in c.nl.indices[row.clone()].iter().zip(&pairs.f[row]) {
        let b = b as usize;
        let (dx, dy) = pairs.sep_in::<DIRECT>(xa, b);
        let r2 = dx * dx + dy * dy;
        let s = k * (f * r2) / (d * (r2 + e2));
        ax += s * (ua - p.u[b]);
        ay += s * (va - p.v[b]);
    }
    [ax, ay]
}
