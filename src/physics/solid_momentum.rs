//! Momentum of the elastic solid (Gray, Monaghan & Swift 2001; seed eqs. 8
//! and 15), the deviatoric part in the prediction step:
//!
//! (du/dt)_a = Σ_b m_b [ (S_a/ρ_a²) L_a + (S_b/ρ_b²) L_b ]·∇_a W_ab
//!           + Σ_b m_b [ −Π_ab I + f_abⁿ (R_a + R_b) ]·∇_a W_ab,
//!
//! with L the kernel-gradient correction matrices (`elastic_stress::correction_matrix`;
//! the identity without correction, which gives seed eq. 15; the pair terms
//! stay antisymmetric, so momentum is conserved either way),
//!
//! the pressure part −Σ_b m_b (P_a/ρ̃_a² + P_b/ρ̃_b²) ∇_a W_ab coming in the
//! correction step, as for the fluid (eq. 25), with P from the solid's
//! equation of state P = K (ρ/ρ0 − 1). Sums run over the particle's own body.
//!
//! Π_ab is Monaghan's artificial viscosity, (−α c̄ μ_ab + β μ_ab²)/ρ̄_ab with
//! μ_ab = h u_ab·x_ab/(r² + 0.01h²) for approaching pairs, else 0.
//! R is the artificial stress against the tensile instability (Gray et al.
//! 2001, §4; Monaghan 2000): in the principal frame of σ = −P I + S,
//! R'_ii = −ε σ'_ii/ρ² where σ'_ii > 0, else 0, rotated back; f_ab = W_ab/W(Δp).

use super::Ctx;
use super::elastic_stress::{corrected, same_body};
use crate::kernel;

/// Numerical parameters of the solid (case file `[solid_numerics]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolidNumerics {
    pub alpha: f64,
    pub beta: f64,
    /// ε of the artificial stress.
    pub epsilon: f64,
    /// n of f_abⁿ.
    pub n: i32,
    /// Optional velocity damping rate (1/s), for static problems: du/dt −= γ u.
    pub damping: f64,
    /// Kernel-gradient correction of the velocity gradient (strain rate and spin).
    pub gradient_correction: bool,
    /// Which elastic model: the seed's hypo-elastic Jaumann-rate one or the total-Lagrangian one.
    pub formulation: Formulation,
    /// The gradient of the total-Lagrangian formulation.
    pub tl_gradient: TlGradient,
}

/// The reference-configuration gradient of the total-Lagrangian solid
/// (case file `[solid_numerics] tl_gradient`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TlGradient {
    /// Bonet–Lok corrected kernel gradient: exact for linear fields.
    KernelCorrected,
    /// Quadratic moving-least-squares fit: exact for quadratic fields (bending).
    #[default]
    Quadratic,
}

/// The elastic solid model (case file `[solid_numerics] formulation`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// Seed eqs. 5–8 and 15 (Gray, Monaghan & Swift 2001): updated Lagrangian,
    /// Jaumann stress rate, equation-of-state pressure, artificial stress.
    #[default]
    Jaumann,
    /// `total_lagrangian`: St Venant–Kirchhoff on the reference configuration.
    TotalLagrangian,
}

/// The artificial stress R_a = [Rxx, Rxy, Ryy] of a particle with stress
/// σ = [σxx, σxy, σyy] and density ρ.
pub fn artificial_stress(eps: f64, sigma: [f64; 3], rho: f64) -> [f64; 3] {
    let [sxx, sxy, syy] = sigma;
    // Principal directions: tan 2θ = 2σxy/(σxx − σyy).
    let th = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (c, s) = (th.cos(), th.sin());
    let s1 = c * c * sxx + 2.0 * c * s * sxy + s * s * syy;
    let s2 = s * s * sxx - 2.0 * c * s * sxy + c * c * syy;
    let r = |x: f64| if x > 0.0 { -eps * x / (rho * rho) } else { 0.0 };
    let (r1, r2) = (r(s1), r(s2));
    [c * c * r1 + s * s * r2, c * s * (r1 - r2), s * s * r1 + c * c * r2]
}

/// Deviatoric + artificial acceleration of solid particle `a` (m/s²).
/// `art` holds R per particle, `sound` the solid's sound speed per particle.
pub fn acceleration(
    c: &Ctx,
    num: &SolidNumerics,
    lmat: &[[f64; 4]],
    art: &[[f64; 3]],
    sound: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    let p = c.p;
    if !p.is_solid(a) {
        return [0.0, 0.0];
    }
    let ra2 = 1.0 / (p.rho[a] * p.rho[a]);
    let sa = [p.sxx[a] * ra2, p.sxy[a] * ra2, p.syy[a] * ra2];
    let w_dp = kernel::w((p.mass[a] / p.rho0[a]).sqrt(), p.h[a]);
    let (mut ax, mut ay) = (0.0, 0.0);
    for k in row {
        let b = c.nl.indices[k] as usize;
        if !same_body(c, a, b) {
            continue;
        }
        let rb2 = 1.0 / (p.rho[b] * p.rho[b]);
        let ((dx, dy), f) = (c.pairs.sep(a, b), c.pairs.f[k]);
        let (wx, wy) = (f * dx, f * dy);
        let (ga, gb) = (corrected(&lmat[a], wx, wy), corrected(&lmat[b], wx, wy));
        let m = p.mass[b];
        // Deviatoric stress, corrected gradients.
        ax += m * (sa[0] * ga.0 + sa[1] * ga.1 + p.sxx[b] * rb2 * gb.0 + p.sxy[b] * rb2 * gb.1);
        ay += m * (sa[1] * ga.0 + sa[2] * ga.1 + p.sxy[b] * rb2 * gb.0 + p.syy[b] * rb2 * gb.1);
        let pi = viscosity(c, num, sound, a, k);
        let (mut txx, mut txy, mut tyy) = (-pi, 0.0, -pi);
        // Artificial stress.
        if num.epsilon > 0.0 {
            let fab = (c.pairs.w[k] / w_dp).powi(num.n);
            txx += fab * (art[a][0] + art[b][0]);
            txy += fab * (art[a][1] + art[b][1]);
            tyy += fab * (art[a][2] + art[b][2]);
        }
        // ∇_a W = f (dx, dy).
        ax += m * (txx * wx + txy * wy);
        ay += m * (txy * wx + tyy * wy);
    }
    [ax - num.damping * p.u[a], ay - num.damping * p.v[a]]
}

/// Monaghan's Π_ab for the pair entry `k` = (a, b) of the current neighbour list.
/// Branch-free (μ = 0 for receding pairs gives Π = 0 exactly): the sign of
/// u_ab·x_ab is random across a solid's pairs, and the branch cost more than the
/// arithmetic (the multi-rate sub-steps run this ~10⁸ times per pulse).
#[inline(always)]
fn viscosity(c: &Ctx, num: &SolidNumerics, sound: &[f64], a: usize, k: usize) -> f64 {
    let p = c.p;
    let b = c.nl.indices[k] as usize;
    let ((dx, dy), h) = (c.pairs.sep(a, b), c.pairs.h_ab(a, b));
    let r2 = dx * dx + dy * dy;
    let vdotx = ((p.u[a] - p.u[b]) * dx + (p.v[a] - p.v[b]) * dy).min(0.0);
    let mu = h * vdotx / (r2 + 0.01 * h * h);
    let cbar = 0.5 * (sound[a] + sound[b]);
    let rhobar = 0.5 * (p.rho[a] + p.rho[b]);
    (-num.alpha * cbar * mu + num.beta * mu * mu) / rhobar
}

/// The artificial-viscosity acceleration −Σ_b m_b Π_ab ∇_a W_ab of solid
/// particle `a` over its own body, minus the damping γu: the dissipation of the
/// total-Lagrangian solid (`total_lagrangian`).
pub fn viscous_acceleration(
    c: &Ctx,
    num: &SolidNumerics,
    sound: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    let p = c.p;
    if !p.is_solid(a) {
        return [0.0, 0.0];
    }
    let (mut ax, mut ay) = (0.0, 0.0);
    for k in row {
        let b = c.nl.indices[k] as usize;
        if !same_body(c, a, b) {
            continue;
        }
        let pi = viscosity(c, num, sound, a, k);
        let (dx, dy) = c.pairs.sep(a, b);
        ax -= p.mass[b] * pi * c.pairs.f[k] * dx;
        ay -= p.mass[b] * pi * c.pairs.f[k] * dy;
    }
    [ax - num.damping * p.u[a], ay - num.damping * p.v[a]]
}

#[cfg(test)]
mod tests {
    use super::artificial_stress;

    #[test]
    fn artificial_stress_acts_on_tension_only() {
        // Uniaxial tension along x: R = [−ε σ/ρ², 0, 0].
        let r = artificial_stress(0.3, [2.0, 0.0, -1.0], 1.0);
        assert!((r[0] + 0.6).abs() < 1e-12 && r[1].abs() < 1e-12 && r[2].abs() < 1e-12, "{r:?}");
        // Pure compression: nothing.
        assert_eq!(artificial_stress(0.3, [-2.0, 0.0, -1.0], 1.0), [0.0, 0.0, 0.0]);
        // Pure shear σxy = τ: principal ±τ at 45°, R = −ετ/ρ² on the tensile axis:
        // R = −ετ [[½, ½], [½, ½]].
        let r = artificial_stress(0.3, [0.0, 1.0, 0.0], 1.0);
        for (x, want) in r.iter().zip([-0.15, -0.15, -0.15]) {
            assert!((x - want).abs() < 1e-12, "{r:?}");
        }
    }
}
