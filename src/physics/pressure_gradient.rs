//! Pressure velocity, seed eq. 25:
//!
//! û_a = −Δt Σ_b m_b (P_a/ρ̃_a² + P_b/ρ̃_b²) ∇_a W_ab.

use super::Ctx;

/// û of particle `a` (m/s).
pub fn pressure_velocity(
    c: &Ctx,
    pressure: &[f64],
    rho_t: &[f64],
    dt: f64,
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    let p = c.p;
    let pa = pressure[a] / (rho_t[a] * rho_t[a]);
    let (mut sx, mut sy) = (0.0, 0.0);
    for k in row {
        let b = c.nl.indices[k] as usize;
        if !super::interacts(p, a, b) {
            continue;
        }
        let s = p.mass[b] * (pa + pressure[b] / (rho_t[b] * rho_t[b])) * c.pairs.f[k];
        sx += s * c.pairs.dx[k];
        sy += s * c.pairs.dy[k];
    }
    [-dt * sx, -dt * sy]
}
