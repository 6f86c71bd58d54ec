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

use crate::particles::Particles;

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
