//! Fluid–structure coupling in the one projection step (seed section IV, end):
//! the solid particles take part in the fluid's continuity equation and
//! pressure Poisson equation as moving boundary particles, so that the fluid
//! pressure pushes the solid and the solid pushes back, and they carry the
//! no-slip condition by Morris ghost velocities on their deforming surface
//! (eqs. 28–29).
//!
//! Monolithic, as the seed has it: a coupled solid particle is a particle of
//! the projection like a fluid one, with its own mass and density. It enters
//! the continuity equation (eq. 20) of its fluid and solid neighbours, has its
//! own PPE row (eqs. 23–24, so the Laplacian is the variable-density one), and
//! takes the pressure velocity of eq. 25 from the same pressure field, on top
//! of its elastic force. The pressure then also holds the solid incompressible,
//! as the seed's wall is. Solving fluid and solid motion in one PPE is what
//! keeps a light wall stable: treating the solid as a boundary that the fluid
//! pressure pushes afterwards (tried first) blew up within 20 steps for a
//! ρ_s/ρ_f = 1.5 block, the added-mass instability, and was stable only at 15.
//! Every pair term acts on both partners with opposite signs (gathered from
//! each side, no atomics), so momentum is exchanged exactly.
//!
//! The surface normal of a solid particle follows its material surface by
//! Nanson's relation, n ∝ F⁻ᵀ n0, from the deformation gradient of the
//! total-Lagrangian solid (`total_lagrangian`), recomputed every step; n0 and
//! the depth d_b behind the fluid-facing face are set when the case is built.

use super::{Ctx, eta2};

/// n = F⁻ᵀ n0 / |F⁻ᵀ n0| (zero when n0 is zero: a particle with no fluid-facing face).
pub fn current_normal(f: [f64; 4], n0: [f64; 2]) -> [f64; 2] {
    let [fxx, fxy, fyx, fyy] = f;
    // F⁻ᵀ ∝ [[fyy, −fyx], [−fxy, fxx]] (the 1/J drops out on normalising).
    let nx = fyy * n0[0] - fyx * n0[1];
    let ny = -fxy * n0[0] + fxx * n0[1];
    let l = nx.hypot(ny);
    if l > 0.0 { [nx / l, ny / l] } else { [0.0, 0.0] }
}

/// Morris's β for a fluid particle at offset (sx, sy) = x_fluid − x_solid from
/// a solid particle with surface normal `n` and depth `d_b` (eq. 29, as
/// `boundary::walls::ghost_beta`).
#[inline]
pub fn ghost_beta(n: [f64; 2], d_b: f64, sx: f64, sy: f64, beta_max: f64) -> f64 {
    let d_a = n[0] * sx + n[1] * sy - d_b;
    if d_a <= 0.0 { beta_max } else { (1.0 + d_b / d_a).min(beta_max) }
}

/// The viscous acceleration (eq. 17) on fluid particle `f` from solid
/// particle `s`, for the pair entry `k` of f's row (sign 1) or of s's row (sign −1):
/// V_s 2μ_f (x_fs·∇W)/(ρ0_f (r² + η²)) β (u_f − u_s).
#[inline]
pub fn viscous_pair(c: &Ctx, normals: &[[f64; 2]], beta_max: f64, f: usize, s: usize, k: usize, sign: f64) -> [f64; 2] {
    let p = c.p;
    // Offset of the fluid particle from the solid one, whichever row this is.
    let (dx, dy) = if sign > 0.0 { c.pairs.sep(f, s) } else { c.pairs.sep(s, f) };
    let (sx, sy) = (sign * dx, sign * dy);
    let beta = ghost_beta(normals[s], p.wall_depth[s], sx, sy, beta_max);
    let r2 = dx * dx + dy * dy;
    let xdotgrad = c.pairs.f[k] * r2;
    let vs = p.mass[s] / p.rho[s];
    let coef = vs * 2.0 * p.mu[f] * xdotgrad / (p.rho0[f] * (r2 + eta2(c.pairs.h_ab(f, s))));
    [coef * beta * (p.u[f] - p.u[s]), coef * beta * (p.v[f] - p.v[s])]
}

/// The fluid's viscous force on solid particle `a` over its mass: the
/// reaction −Σ_f (m_f/m_a) a_{f←a} of the fluid neighbours' pair terms.
pub fn viscous_on_solid(
    c: &Ctx,
    normals: &[[f64; 2]],
    beta_max: f64,
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    let p = c.p;
    let (mut ax, mut ay) = (0.0, 0.0);
    for k in row {
        let b = c.nl.indices[k] as usize;
        if !p.is_fluid(b) {
            continue;
        }
        // In a's row the separation is x_a − x_b: the fluid's offset is its negative.
        let acc = viscous_pair(c, normals, beta_max, b, a, k, -1.0);
        let w = p.mass[b] / p.mass[a];
        ax -= w * acc[0];
        ay -= w * acc[1];
    }
    [ax, ay]
}

#[cfg(test)]
mod tests {
    use super::current_normal;

    #[test]
    fn normal_follows_a_rotation_and_a_shear() {
        let th: f64 = 0.3;
        let n = current_normal([th.cos(), -th.sin(), th.sin(), th.cos()], [0.0, 1.0]);
        assert!((n[0] + th.sin()).abs() < 1e-14 && (n[1] - th.cos()).abs() < 1e-14, "{n:?}");
        // Simple shear x += γ y keeps the plane y = const: the normal of a top face stays (0, 1).
        let n = current_normal([1.0, 0.4, 0.0, 1.0], [0.0, 1.0]);
        assert!(n[0].abs() < 1e-14 && (n[1] - 1.0).abs() < 1e-14, "{n:?}");
        // And tilts the normal of a side face x = const.
        let n = current_normal([1.0, 0.4, 0.0, 1.0], [1.0, 0.0]);
        let want = [1.0 / 1.16f64.sqrt(), -0.4 / 1.16f64.sqrt()];
        assert!((n[0] - want[0]).abs() < 1e-14 && (n[1] - want[1]).abs() < 1e-14, "{n:?}");
    }
}
