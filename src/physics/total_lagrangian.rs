//! Total-Lagrangian elastic solid: the alternative to the seed's hypo-elastic
//! Jaumann-rate model (eqs. 5–8), selected by `[solid_numerics] formulation =
//! "total-lagrangian"`. Everything is written on the reference (initial)
//! configuration X, with kernel-gradient correction there (Bonet & Lok 1999;
//! the form of SPHinXsys, Zhang, Rezavand & Hu 2021, JCP 429:110028):
//!
//! B_a = [Σ_b V_b⁰ (X_b − X_a) ⊗ ∇_a W⁰_ab]⁻¹,
//! F_a = I + Σ_b V_b⁰ (d_b − d_a) ⊗ B_a ∇_a W⁰_ab,   d = x − X,
//! E = ½(FᵀF − I),  S = λ tr(E) I + 2G E  (St Venant–Kirchhoff, plane strain),
//! P = F S  (first Piola–Kirchhoff),
//! (du/dt)_a = Σ_b m_b/(ρ⁰_a ρ⁰_b) (P_a B_a + P_b B_b) ∇_a W⁰_ab,
//!
//! with λ = K − 2G/3 and V⁰ = m/ρ⁰. The pair term is antisymmetric, so linear
//! momentum is conserved. The neighbours are the reference ones, so there is
//! no tensile instability and no artificial stress; Monaghan's artificial
//! viscosity (on the current configuration) damps the particle-scale modes.
//! For small strain this is linear elasticity; for large rotations it is the
//! material of the Turek–Hron CSM benchmarks.

use super::Ctx;
use super::elastic_stress::{corrected, same_body};
use crate::neighbours::Domain;

/// B_a of solid particle `a` on the reference pairs `c0` (row-major; the
/// identity for other particles or a singular moment matrix).
pub fn correction_matrix(c0: &Ctx, a: usize, row: std::ops::Range<usize>) -> [f64; 4] {
    if !c0.p.is_solid(a) {
        return [1.0, 0.0, 0.0, 1.0];
    }
    super::elastic_stress::correction_matrix_with(c0, &c0.p.rho0, a, row)
}

/// F_a (row-major, F_ij = ∂x_i/∂X_j) of solid particle `a` on the reference
/// pairs `c0`: I + Σ_b (d_b − d_a) ⊗ g_ab with the gradient weights
/// `g(k)` of the pair entry k (`kernel_corrected_weight` or the quadratic
/// ones). The current separation is taken by the minimum image, so a body may
/// cross a periodic boundary.
pub fn deformation_gradient(
    c0: &Ctx,
    domain: &Domain,
    g: impl Fn(usize) -> [f64; 2],
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 4] {
    let p = c0.p;
    let mut f = [1.0, 0.0, 0.0, 1.0];
    if !p.is_solid(a) {
        return f;
    }
    let periodic = domain.periodic.iter().any(Option::is_some);
    for k in row {
        let b = c0.nl.indices[k] as usize;
        if !same_body(c0, a, b) {
            continue;
        }
        let w = g(k);
        // d_b − d_a = (x_b − x_a) − (X_b − X_a); the reference pair stores X_a − X_b.
        let (mut ex, mut ey) = (p.x[b] - p.x[a], p.y[b] - p.y[a]);
        if periodic {
            (ex, ey) = min_image_pair(domain, ex, ey);
        }
        let (rx, ry) = c0.pairs.sep(a, b);
        let (ddx, ddy) = (ex + rx, ey + ry);
        f[0] += ddx * w[0];
        f[1] += ddx * w[1];
        f[2] += ddy * w[0];
        f[3] += ddy * w[1];
    }
    f
}

/// The minimum image of (ex, ey). Kept out of line: inlined, the optimiser
/// hoists the period arithmetic of both axes to the caller's entry, where on
/// an open axis it runs on the uninitialised payload of `None` (measured: the
/// entry of `deformation_gradient` took over half its time).
#[inline(never)]
fn min_image_pair(domain: &Domain, ex: f64, ey: f64) -> (f64, f64) {
    (domain.min_image(0, ex), domain.min_image(1, ey))
}

/// The kernel-corrected gradient weight V_b B_a ∇_a W_ab of the pair entry `k` = (a, b).
#[inline]
pub fn kernel_corrected_weight(c0: &Ctx, bmat: &[f64; 4], a: usize, k: usize) -> [f64; 2] {
    let b = c0.nl.indices[k] as usize;
    let vol = c0.p.mass[b] / c0.p.rho0[b];
    let (dx, dy) = c0.pairs.sep(a, b);
    let (gx, gy) = corrected(bmat, c0.pairs.f[k] * dx, c0.pairs.f[k] * dy);
    [vol * gx, vol * gy]
}

/// The stresses of St Venant–Kirchhoff for F (plane strain): the first
/// Piola–Kirchhoff P = F S (row-major), and the Cauchy stress σ = F S Fᵀ / J
/// as [σxx, σxy, σyy, σzz] with σzz = λ tr(E) / J.
pub fn stvk(f: [f64; 4], lambda: f64, g: f64) -> ([f64; 4], [f64; 4]) {
    let [fxx, fxy, fyx, fyy] = f;
    // E = ½ (FᵀF − I).
    let exx = 0.5 * (fxx * fxx + fyx * fyx - 1.0);
    let eyy = 0.5 * (fxy * fxy + fyy * fyy - 1.0);
    let exy = 0.5 * (fxx * fxy + fyx * fyy);
    let tr = exx + eyy;
    let (sxx, syy, sxy) = (lambda * tr + 2.0 * g * exx, lambda * tr + 2.0 * g * eyy, 2.0 * g * exy);
    let pk1 = [fxx * sxx + fxy * sxy, fxx * sxy + fxy * syy, fyx * sxx + fyy * sxy, fyx * sxy + fyy * syy];
    let j = fxx * fyy - fxy * fyx;
    // σ = P Fᵀ / J.
    let cxx = (pk1[0] * fxx + pk1[1] * fxy) / j;
    let cxy = (pk1[0] * fyx + pk1[1] * fyy) / j;
    let cyy = (pk1[2] * fyx + pk1[3] * fyy) / j;
    (pk1, [cxx, cxy, cyy, lambda * tr / j])
}

/// The elastic acceleration of solid particle `a` (m/s²) from the first
/// Piola–Kirchhoff stresses `pk1` and correction matrices `bmat`, on the
/// reference pairs `c0`.
pub fn acceleration(c0: &Ctx, pk1: &[[f64; 4]], bmat: &[[f64; 4]], a: usize, row: std::ops::Range<usize>) -> [f64; 2] {
    let p = c0.p;
    if !p.is_solid(a) {
        return [0.0, 0.0];
    }
    let pa = &pk1[a];
    let (mut ax, mut ay) = (0.0, 0.0);
    for k in row {
        let b = c0.nl.indices[k] as usize;
        if !same_body(c0, a, b) {
            continue;
        }
        let (dx, dy) = c0.pairs.sep(a, b);
        let (wx, wy) = (c0.pairs.f[k] * dx, c0.pairs.f[k] * dy);
        let (ga, gb) = (corrected(&bmat[a], wx, wy), corrected(&bmat[b], wx, wy));
        let pb = &pk1[b];
        let w = p.mass[b] / (p.rho0[a] * p.rho0[b]);
        ax += w * (pa[0] * ga.0 + pa[1] * ga.1 + pb[0] * gb.0 + pb[1] * gb.1);
        ay += w * (pa[2] * ga.0 + pa[3] * ga.1 + pb[2] * gb.0 + pb[3] * gb.1);
    }
    [ax, ay]
}

// ------------------------------------------------ quadratic (second-order) gradient
//
// The corrected kernel gradient above is exact for linear fields only. At a
// free surface the neighbourhood is one-sided, so for the quadratic
// displacement of bending it returns the strain of the neighbourhood's
// centroid, about a spacing inside the body: the outer layers, which carry
// the bending moment, see too small a strain and the beam is too soft
// (measured: plate period +20 % with 5 layers). The quadratic variant fits
// d_b − d_a = ∇d·Δ + ½ Δᵀ(∇∇d)Δ by kernel-weighted least squares over the
// reference neighbours (moving least squares with a quadratic basis), so F is
// exact for quadratic displacements, surfaces included:
//
// M_a = Σ_b V_b W_ab p̂(Δ_ab) p̂(Δ_ab)ᵀ,  p̂(Δ) = [ξ, η, ξ²/2, ξη, η²/2],  (ξ, η) = Δ/h,
// g_ab = (V_b W_ab / h) R_a p̂(Δ_ab),  R_a = the first two rows of M_a⁻¹,
// F_a = I + Σ_b (d_b − d_a) ⊗ g_ab,
//
// and the force is the derivative of the discrete strain energy
// Σ_c V_c ψ(F_c), which conserves linear and angular momentum:
//
// m_a (du/dt)_a = V_a P_a Σ_b g_ab − Σ_b V_b P_b g_ba.

/// p̂(Δ/h).
#[inline]
fn basis(dx: f64, dy: f64, h: f64) -> [f64; 5] {
    let (xi, eta) = (dx / h, dy / h);
    [xi, eta, 0.5 * xi * xi, xi * eta, 0.5 * eta * eta]
}

/// R_a (2 × 5, row-major) of solid particle `a` on the reference pairs; rows
/// of zeros for other particles. Falls back to the linear fit when the
/// quadratic moment matrix is singular (fewer than 5 independent neighbours).
pub fn quadratic_rows(c0: &Ctx, a: usize, row: std::ops::Range<usize>) -> [f64; 10] {
    let p = c0.p;
    let mut out = [0.0; 10];
    if !p.is_solid(a) {
        return out;
    }
    let mut m = [[0.0f64; 5]; 5];
    let mut lin = [[0.0f64; 2]; 2];
    for k in row {
        let b = c0.nl.indices[k] as usize;
        if !same_body(c0, a, b) {
            continue;
        }
        let h = c0.pairs.h_ab(a, b);
        let w = p.mass[b] / p.rho0[b] * c0.pairs.w[k];
        let (dx, dy) = c0.pairs.sep(a, b);
        let q = basis(-dx, -dy, h);
        for i in 0..5 {
            for j in 0..5 {
                m[i][j] += w * q[i] * q[j];
            }
        }
        for i in 0..2 {
            for j in 0..2 {
                lin[i][j] += w * q[i] * q[j];
            }
        }
    }
    if let Some(inv) = invert5(m) {
        out[..5].copy_from_slice(&inv[0]);
        out[5..].copy_from_slice(&inv[1]);
    } else {
        let det = lin[0][0] * lin[1][1] - lin[0][1] * lin[1][0];
        if det.abs() > 1e-12 {
            out[0] = lin[1][1] / det;
            out[1] = -lin[0][1] / det;
            out[5] = -lin[1][0] / det;
            out[6] = lin[0][0] / det;
        }
    }
    out
}

/// M⁻¹ by Gauss–Jordan elimination with partial pivoting; None when a pivot
/// falls below 1e-10 of the largest diagonal entry.
fn invert5(mut m: [[f64; 5]; 5]) -> Option<[[f64; 5]; 5]> {
    let scale = (0..5).map(|i| m[i][i].abs()).fold(0.0, f64::max);
    let mut inv = [[0.0; 5]; 5];
    for (i, r) in inv.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    for col in 0..5 {
        let piv = (col..5).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[piv][col].abs() <= 1e-10 * scale {
            return None;
        }
        m.swap(col, piv);
        inv.swap(col, piv);
        let d = m[col][col];
        for j in 0..5 {
            m[col][j] /= d;
            inv[col][j] /= d;
        }
        for r in 0..5 {
            if r != col {
                let f = m[r][col];
                if f != 0.0 {
                    for j in 0..5 {
                        m[r][j] -= f * m[col][j];
                        inv[r][j] -= f * inv[col][j];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// [g_ab, g_ba] for every entry k = (a, b) of the reference list, computed
/// once per reference rebuild (the weights depend on X only).
pub fn quadratic_weights(c0: &Ctx, rows: &[[f64; 10]], out: &mut Vec<[f64; 4]>) {
    out.clear();
    out.resize(c0.nl.indices.len(), [0.0; 4]);
    for a in 0..c0.nl.len() {
        let start = c0.nl.offsets[a] as usize;
        let end = c0.nl.offsets[a + 1] as usize;
        for (k, o) in out.iter_mut().enumerate().take(end).skip(start) {
            let b = c0.nl.indices[k] as usize;
            if c0.p.is_solid(a) && same_body(c0, a, b) {
                let (gab, gba) = pair_weights(c0, rows, a, b, k);
                *o = [gab[0], gab[1], gba[0], gba[1]];
            }
        }
    }
}

/// g_ab for the pair entry `k` of a's row (Δ = X_b − X_a), and g_ba (Δ = X_a − X_b).
#[inline]
fn pair_weights(c0: &Ctx, rows: &[[f64; 10]], a: usize, b: usize, k: usize) -> ([f64; 2], [f64; 2]) {
    let p = c0.p;
    let h = c0.pairs.h_ab(a, b);
    let w = c0.pairs.w[k] / h;
    let (dx, dy) = c0.pairs.sep(a, b);
    let qab = basis(-dx, -dy, h);
    let qba = basis(dx, dy, h);
    let apply = |r: &[f64; 10], q: &[f64; 5], vol: f64| {
        let (mut gx, mut gy) = (0.0, 0.0);
        for i in 0..5 {
            gx += r[i] * q[i];
            gy += r[5 + i] * q[i];
        }
        [vol * w * gx, vol * w * gy]
    };
    (apply(&rows[a], &qab, p.mass[b] / p.rho0[b]), apply(&rows[b], &qba, p.mass[a] / p.rho0[a]))
}

/// The elastic acceleration with the quadratic weights:
/// (V_a P_a Σ_b g_ab − Σ_b V_b P_b g_ba) / m_a.
pub fn acceleration_quadratic(
    c0: &Ctx,
    pk1: &[[f64; 4]],
    weights: &[[f64; 4]],
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    let p = c0.p;
    if !p.is_solid(a) {
        return [0.0, 0.0];
    }
    let (mut sx, mut sy) = (0.0, 0.0);
    let (mut ox, mut oy) = (0.0, 0.0);
    for k in row {
        let b = c0.nl.indices[k] as usize;
        if !same_body(c0, a, b) {
            continue;
        }
        let [gab0, gab1, gba0, gba1] = weights[k];
        let gba = [gba0, gba1];
        sx += gab0;
        sy += gab1;
        let pb = &pk1[b];
        let vb = p.mass[b] / p.rho0[b];
        ox += vb * (pb[0] * gba[0] + pb[1] * gba[1]);
        oy += vb * (pb[2] * gba[0] + pb[3] * gba[1]);
    }
    let pa = &pk1[a];
    let va = p.mass[a] / p.rho0[a];
    [(va * (pa[0] * sx + pa[1] * sy) - ox) / p.mass[a], (va * (pa[2] * sx + pa[3] * sy) - oy) / p.mass[a]]
}

#[cfg(test)]
mod tests {
    use super::stvk;

    #[test]
    fn small_strain_stvk_is_hooke_plane_strain() {
        // F = I + ε with a small symmetric ε: σ = λ tr ε I + 2G ε, σzz = λ tr ε.
        let (lambda, g) = (2.0e6, 0.5e6);
        let e = [1e-7, 3e-8, 3e-8, -2e-7];
        let (_, s) = stvk([1.0 + e[0], e[1], e[2], 1.0 + e[3]], lambda, g);
        let tr = e[0] + e[3];
        let want = [lambda * tr + 2.0 * g * e[0], 2.0 * g * e[1], lambda * tr + 2.0 * g * e[3], lambda * tr];
        for (x, w) in s.iter().zip(want) {
            assert!((x - w).abs() < 1e-6, "{s:?} vs {want:?}");
        }
    }

    #[test]
    fn rigid_rotation_is_stress_free() {
        let th: f64 = 0.7;
        let (c, s) = (th.cos(), th.sin());
        let (pk1, sigma) = stvk([c, -s, s, c], 2.0e6, 0.5e6);
        assert!(pk1.iter().chain(sigma.iter()).all(|v| v.abs() < 1e-9), "{pk1:?} {sigma:?}");
    }
}
