//! δ-SPH density diffusion of Molteni & Colagrossi (2009, Comput. Phys.
//! Commun. 180:861), for the weakly compressible pressure step:
//!
//! D_a = δ h_a c0 Σ_b ψ_ab·∇_a W_ab V_b,  ψ_ab = 2 (ρ_b − ρ_a) (x_b − x_a)/|x_ab|²,
//!
//! i.e. D_a = −2 δ h_a c0 Σ_b V_b (ρ_b − ρ_a) F_ab with F_ab = W'/r ≤ 0, which
//! moves density from denser to lighter neighbours. Only between fluid particles.

use super::Ctx;

/// D_a (kg/m³/s) for the carried density `rho`; `vol` is m/ρ of it
/// (`continuity::volumes`).
pub fn rate(c: &Ctx, (rho, vol): (&[f64], &[f64]), delta: f64, c0: f64, a: usize, row: std::ops::Range<usize>) -> f64 {
    let p = c.p;
    if !p.is_fluid(a) || delta == 0.0 {
        return 0.0;
    }
    let mut s = 0.0;
    let entries = c.nl.indices[row.clone()].iter().zip(&c.pairs.f[row]);
    if c.pairs.is_plain(a) {
        // Every neighbour of a plain row is fluid (`Pairs::mark_plain`).
        for (&b, &f) in entries {
            let b = b as usize;
            s += vol[b] * (rho[b] - rho[a]) * f;
        }
    } else {
        for (&b, &f) in entries {
            let b = b as usize;
            if p.is_liquid(b) {
                s += vol[b] * (rho[b] - rho[a]) * f;
            }
        }
    }
    -2.0 * delta * p.h[a] * c0 * s
}
