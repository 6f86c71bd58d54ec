//! Rigid walls and Morris's ghost-velocity no-slip condition (seed eqs. 28–29,
//! read as in Morris, Fox & Zhu 1997 and DESIGN.md).
//!
//! Each wall particle b carries the unit normal n_b of the fluid-facing wall
//! surface (its tangent line, eq. 28) and its depth d_b behind that surface.
//! For a fluid particle a the distance to the same line is
//! d_a = n_b·(x_a − x_b) − d_b. The ghost velocity of the pair is
//! u_O + (d_b/d_a)(u_O − u_a), so the velocity difference entering eq. 17 is
//! u_ab = β (u_a − u_O), β = min(β_max, 1 + d_b/d_a), where u_O
//! is the wall velocity (that of the rigid wall particle b).

use crate::neighbours::Domain;
use crate::particles::{Kind, Particles};

/// Default cap on the extrapolation factor. Morris et al. (1997) use 1.5;
/// with it the steady Poiseuille profile slips at the wall by 4.2 % of the peak
/// speed at 20 particles across (measured here), so the default is 6 = 1 + 2.5/0.5,
/// the exact value for the first fluid layer against the third wall layer at
/// h = Δx. The case file sets it (`[walls] beta_max`).
pub const DEFAULT_BETA_MAX: f64 = 6.0;

/// β of the (fluid a, wall b) pair; (sx, sy) = x_a − x_b (minimum image).
#[inline]
pub fn ghost_beta(p: &Particles, b: usize, sx: f64, sy: f64, beta_max: f64) -> f64 {
    let d_b = p.wall_depth[b];
    let d_a = p.wall_nx[b] * sx + p.wall_ny[b] * sy - d_b;
    if d_a <= 0.0 {
        // The fluid particle sits on (or behind) the wall line: the cap applies.
        return beta_max;
    }
    (1.0 + d_b / d_a).min(beta_max)
}

/// The no-penetration correction of fluid particle `a` (`[walls]
/// no_penetration`), on the current positions: with b the nearest wall
/// particle among `neighbours` (indices of a's row) and n_b, d_b its normal
/// and depth, a's distance to b's surface line is d = n_b·(x_a − x_b) − d_b
/// (as in `ghost_beta`). Inside b's lattice cell (|x_a − x_b|, |y_a − y_b| ≤
/// Δx_b/2: inside the wall) and behind the line (d < 0), a is moved back onto the line,
/// δx = −d n_b, and its velocity relative to the wall loses the part into
/// the wall, δu = −min(w, 0) n_b with w = n_b·(u_a − u_b): an inelastic
/// contact. Returns [δx, δy, δu, δv], zero for a particle outside its
/// nearest wall particle's cell, in front of its line, or with no wall
/// neighbour. A resolved flow
/// never comes there; the jet's front on the elastic gate's floor did
/// (1.3–1.5 mm deep, then expelled at 21 m/s; README, *Status*).
pub fn keep_out(p: &Particles, domain: &Domain, neighbours: &[u32], a: usize) -> [f64; 4] {
    let (xa, ya) = (p.x[a], p.y[a]);
    let sep = |b: usize| (domain.min_image(0, xa - p.x[b]), domain.min_image(1, ya - p.y[b]));
    let wall = neighbours.iter().map(|&b| b as usize).filter(|&b| p.kind_of(b) == Kind::Wall);
    // The nearest, the lower index on a tie: the same whatever the row's order.
    let r2 = |b: usize| {
        let (sx, sy) = sep(b);
        (sx * sx + sy * sy, b)
    };
    let nearest = wall.map(r2).min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let Some((_, b)) = nearest else { return [0.0; 4] };
    let (nx, ny) = (p.wall_nx[b], p.wall_ny[b]);
    let (sx, sy) = sep(b);
    // Inside the wall only in b's own lattice cell: the walls are lattice
    // points, so the union of their cells is the wall, and a point in it lies
    // in its nearest wall particle's cell. Beside a convex corner a particle
    // can be behind the corner particle's line and still outside the wall
    // (a block submerged in a tank at rest had the fluid rows level with its
    // faces pushed onto their lines in the first step).
    let half = 0.5 * (p.mass[b] / p.rho0[b]).sqrt();
    if sx.abs() > half || sy.abs() > half {
        return [0.0; 4];
    }
    let d = nx * sx + ny * sy - p.wall_depth[b];
    if d >= 0.0 || d.is_nan() {
        return [0.0; 4];
    }
    let w = nx * (p.u[a] - p.u[b]) + ny * (p.v[a] - p.v[b]);
    let k = w.min(0.0);
    [-d * nx, -d * ny, -k * nx, -k * ny]
}

/// Extrapolated wall pressure (`[walls] pressure = "extrapolated"`): the PPE
/// row of wall particle w is
///
/// Σ_f B_wf (P_w − P_f) = Σ_f B_wf ρ̃_f g·(x_w − x_f)  over its liquid neighbours f,
///
/// i.e. P_w is the B-weighted mean of the fluid's pressure continued
/// hydrostatically into the wall, the boundary condition of Adami, Hu & Adams
/// (2012, J. Comput. Phys. 231:7057, eq. 27) with the PPE's own coefficients
/// B_wf (eq. 23) in place of their kernel weights W_wf, so that the operator
/// keeps the symmetry of the fluid's rows (row weights m_a) and CG still
/// applies; solved implicitly with the fluid. With it the walls take the
/// fluid's provisional velocity ũ_w = u_w + Δt g in the continuity of the
/// right-hand side (eq. 20), so that a fluid at rest under gravity is
/// compressed nowhere and its hydrostatic pressure, extended into the walls,
/// solves the system exactly; their corrected velocity is their own.
/// A row of the fluid's own equation (`"rows"`, the default) instead gives
/// the walls the pressure of a fluid held at rest inside them, which with a
/// normal load falls off into the wall (290 to 100 Pa across the 6 layers
/// beside a 3 cm column) and drew the fluid into the wall's corners.
///
/// Zeroes the entries of w's row (`neighbours`, coefficients `coeff`) whose
/// partner is not liquid: walls couple to the fluid only.
pub fn extrapolation_coefficients(p: &Particles, neighbours: &[u32], coeff: &mut [f64]) {
    for (c, &b) in coeff.iter_mut().zip(neighbours) {
        if !p.is_liquid(b as usize) {
            *c = 0.0;
        }
    }
}

/// The weakly compressible step's wall pressure with `[walls] pressure =
/// "extrapolated"`, explicit (Adami, Hu & Adams 2012, eq. 27, their own
/// setting): P_w = Σ_f W_wf (P_f + ρ_f g·(x_w − x_f)) / Σ_f W_wf over the
/// liquid neighbours f; 0 without any. Walls whose pressure came from their
/// own carried density started at P = 0 under a hydrostatic column: the
/// column fell free onto its floor for the first milliseconds.
pub fn extrapolated_pressure(
    c: &crate::physics::Ctx,
    pressure: &[f64],
    rho: &[f64],
    g: [f64; 2],
    w: usize,
    row: std::ops::Range<usize>,
) -> f64 {
    let p = c.p;
    let (mut sw, mut sp) = (0.0, 0.0);
    for k in row {
        let f = c.nl.indices[k] as usize;
        if !p.is_liquid(f) {
            continue;
        }
        let wk = c.pairs.w[k];
        // sep(w, f) = x_w − x_f.
        let (dx, dy) = c.pairs.sep(w, f);
        sw += wk;
        sp += wk * (pressure[f] + rho[f] * (g[0] * dx + g[1] * dy));
    }
    if sw > 0.0 { sp / sw } else { 0.0 }
}

/// The right-hand side Σ_f B_wf ρ̃_f g·(x_w − x_f) of wall w's extrapolation row
/// (see [`extrapolation_coefficients`]); None when no liquid is in its support.
pub fn extrapolation_rhs(
    pairs: &crate::pairs::Pairs,
    neighbours: &[u32],
    coeff: &[f64],
    rho_t: &[f64],
    g: [f64; 2],
    w: usize,
) -> Option<f64> {
    let (mut sum, mut any) = (0.0, false);
    for (&c, &f) in coeff.iter().zip(neighbours) {
        let f = f as usize;
        if c > 0.0 {
            any = true;
            // sep(w, f) = x_w − x_f.
            let (dx, dy) = pairs.sep(w, f);
            sum += c * rho_t[f] * (g[0] * dx + g[1] * dy);
        }
    }
    any.then_some(sum)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beta_follows_morris() {
        let mut p = Particles::default();
        p.push_zeroed();
        let b = p.push_zeroed();
        p.wall_ny[b] = 1.0;
        p.wall_depth[b] = 0.5;
        // Fluid at distance 1.0 above the line: β = 1 + 0.5/1 = 1.5 (at the cap).
        assert!((ghost_beta(&p, b, 0.0, 1.5, 1.5) - 1.5).abs() < 1e-15);
        // Fluid at distance 2.0: β = 1.25.
        assert!((ghost_beta(&p, b, 0.3, 2.5, 1.5) - 1.25).abs() < 1e-15);
        // Without the cap: 1 + 0.5/0.25 = 3.
        assert!((ghost_beta(&p, b, 0.0, 0.75, 6.0) - 3.0).abs() < 1e-15);
        // Penetrated: capped.
        assert_eq!(ghost_beta(&p, b, 0.0, 0.2, 1.5), 1.5);
    }
}
