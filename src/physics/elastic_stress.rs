//! Hypo-elastic solid (Gray, Monaghan & Swift 2001; seed eqs. 5–7), 2-D plane
//! strain. The velocity gradient of solid particle a from its own body's
//! neighbours,
//!
//! ∂u^i/∂x^j |_a = Σ_b (m_b/ρ_b) (u_b^i − u_a^i) ∂W_ab/∂x_a^j,
//!
//! gives the strain rate ε̇ (eq. 6) and the spin ω = ½(∂u/∂y − ∂v/∂x) (eq. 7),
//! and the Jaumann rate of the deviatoric stress (eq. 5, read as in DESIGN.md):
//!
//! Ṡxx = 2G(ε̇xx − tr/3) + 2 Sxy ω,  Ṡyy = 2G(ε̇yy − tr/3) − 2 Sxy ω,
//! Ṡxy = 2G ε̇xy + ω (Syy − Sxx),    tr = ε̇xx + ε̇yy,  Szz = −(Sxx + Syy).
//!
//! A rigid rotation (ε̇ = 0) then rotates S with the body.

use super::Ctx;

/// True when b belongs to the same elastic body as a.
#[inline]
pub fn same_body(c: &Ctx, a: usize, b: usize) -> bool {
    c.p.is_solid(b) && c.p.block[a] == c.p.block[b]
}

/// The kernel-gradient correction matrix of solid particle `a` (Bonet & Lok
/// 1999): L_a = M⁻¹, M = Σ_b V_b (x_b − x_a) ⊗ ∇_a W_ab over its own body, so
/// that corrected gradients Σ_b V_b (f_b − f_a) L_a ∇_a W_ab are exact for
/// linear fields, at free surfaces too. Row-major [Lxx, Lxy, Lyx, Lyy];
/// the identity for other particles, without correction, or when M is singular.
pub fn correction_matrix(c: &Ctx, enabled: bool, a: usize, row: std::ops::Range<usize>) -> [f64; 4] {
    if !enabled || !c.p.is_solid(a) {
        return [1.0, 0.0, 0.0, 1.0];
    }
    correction_matrix_with(c, &c.p.rho, a, row)
}

/// L_a as above with the volumes V_b = m_b/ρ_b of the densities `rho` (the
/// current ones, or ρ0 on the reference configuration).
pub fn correction_matrix_with(c: &Ctx, rho: &[f64], a: usize, row: std::ops::Range<usize>) -> [f64; 4] {
    const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 1.0];
    let p = c.p;
    let (mut mxx, mut mxy, mut myx, mut myy) = (0.0, 0.0, 0.0, 0.0);
    for k in row {
        let b = c.nl.indices[k] as usize;
        if !same_body(c, a, b) {
            continue;
        }
        let vol = p.mass[b] / rho[b];
        let (dx, dy) = c.pairs.sep(a, b);
        let (wx, wy) = (c.pairs.f[k] * dx, c.pairs.f[k] * dy);
        let (rx, ry) = (-dx, -dy);
        mxx += vol * rx * wx;
        mxy += vol * rx * wy;
        myx += vol * ry * wx;
        myy += vol * ry * wy;
    }
    let det = mxx * myy - mxy * myx;
    if det.abs() < 1e-3 {
        return IDENTITY;
    }
    [myy / det, -mxy / det, -myx / det, mxx / det]
}

/// L ∇W for a correction matrix `l` and an uncorrected gradient (wx, wy).
#[inline]
pub fn corrected(l: &[f64; 4], wx: f64, wy: f64) -> (f64, f64) {
    (l[0] * wx + l[1] * wy, l[2] * wx + l[3] * wy)
}

/// The velocity gradient grad[i][j] = ∂u_i/∂x_j of solid particle `a` for the
/// velocity field (u, v), from its own body's neighbours with the correction
/// matrix `l` of `a`.
pub fn velocity_gradient(
    c: &Ctx,
    l: &[f64; 4],
    u: &[f64],
    v: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
) -> [[f64; 2]; 2] {
    let p = c.p;
    let (mut dudx, mut dudy, mut dvdx, mut dvdy) = (0.0, 0.0, 0.0, 0.0);
    for k in row {
        let b = c.nl.indices[k] as usize;
        if !same_body(c, a, b) {
            continue;
        }
        let vol = p.mass[b] / p.rho[b];
        let (dx, dy) = c.pairs.sep(a, b);
        let (wx, wy) = corrected(l, c.pairs.f[k] * dx, c.pairs.f[k] * dy);
        let (du, dv) = (u[b] - u[a], v[b] - v[a]);
        dudx += vol * du * wx;
        dudy += vol * du * wy;
        dvdx += vol * dv * wx;
        dvdy += vol * dv * wy;
    }
    [[dudx, dudy], [dvdx, dvdy]]
}

/// [Ṡxx, Ṡxy, Ṡyy] of solid particle `a` for the velocity field (u, v), with
/// the correction matrix `l` of `a`; 0 for other particles.
pub fn stress_rate(
    c: &Ctx,
    g: f64,
    l: &[f64; 4],
    u: &[f64],
    v: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 3] {
    let p = c.p;
    if !p.is_solid(a) {
        return [0.0; 3];
    }
    jaumann(g, [p.sxx[a], p.sxy[a], p.syy[a]], velocity_gradient(c, l, u, v, a, row))
}

/// Eq. 5 for the stress s = [Sxx, Sxy, Syy] and velocity gradient grad[i][j] = ∂u_i/∂x_j.
#[inline]
pub fn jaumann(g: f64, s: [f64; 3], grad: [[f64; 2]; 2]) -> [f64; 3] {
    let (exx, eyy) = (grad[0][0], grad[1][1]);
    let exy = 0.5 * (grad[0][1] + grad[1][0]);
    let w = 0.5 * (grad[0][1] - grad[1][0]);
    let tr = exx + eyy;
    [
        2.0 * g * (exx - tr / 3.0) + 2.0 * s[1] * w,
        2.0 * g * exy + w * (s[2] - s[0]),
        2.0 * g * (eyy - tr / 3.0) - 2.0 * s[1] * w,
    ]
}

#[cfg(test)]
mod tests {
    use super::jaumann;

    #[test]
    fn rigid_rotation_rotates_the_stress_with_the_body() {
        // Spin ω about z: u = −Ω y, v = Ω x, so ∂u/∂y = −Ω, ∂v/∂x = Ω and ω = −Ω.
        // S must follow S(t) = R S0 Rᵀ with R the rotation by +Ω t.
        let omega = 2.0;
        let grad = [[0.0, -omega], [omega, 0.0]];
        let mut s = [1.0, 0.3, -0.5];
        let (dt, n) = (1e-5, 100_000);
        for _ in 0..n {
            // RK2 (midpoint) for accuracy.
            let k1 = jaumann(1.0, s, grad);
            let mid = [s[0] + 0.5 * dt * k1[0], s[1] + 0.5 * dt * k1[1], s[2] + 0.5 * dt * k1[2]];
            let k2 = jaumann(1.0, mid, grad);
            for i in 0..3 {
                s[i] += dt * k2[i];
            }
        }
        let th = omega * dt * n as f64;
        let (c, sn) = (th.cos(), th.sin());
        // R S0 Rᵀ for S0 = [[1, .3], [.3, -.5]].
        let r = [[c, -sn], [sn, c]];
        let s0 = [[1.0, 0.3], [0.3, -0.5]];
        let mut want = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                for k in 0..2 {
                    for l in 0..2 {
                        want[i][j] += r[i][k] * s0[k][l] * r[j][l];
                    }
                }
            }
        }
        assert!((s[0] - want[0][0]).abs() < 1e-6, "{s:?} vs {want:?}");
        assert!((s[1] - want[0][1]).abs() < 1e-6, "{s:?} vs {want:?}");
        assert!((s[2] - want[1][1]).abs() < 1e-6, "{s:?} vs {want:?}");
    }
}
