//! Pressure velocity, seed eq. 25:
//!
//! û_a = −Δt Σ_b m_b (P_a/ρ̃_a² + P_b/ρ̃_b²) ∇_a W_ab,
//!
//! over the neighbours the particle interacts with (`physics::interacts`).
//! Solids pass their kernel-gradient correction matrices `lmat`, which turn
//! the term into Σ_b m_b (P_a/ρ̃_a² L_a + P_b/ρ̃_b² L_b) ∇_a W_ab (still
//! antisymmetric in the pair, so momentum is conserved).

use super::Ctx;
use super::elastic_stress::corrected;

/// û of particle `a` (m/s), with the masses `mass` and provisional densities
/// `rho_t` of the pair terms.
#[allow(clippy::too_many_arguments)] // the fields of eq. 25, each a separate array
pub fn pressure_velocity(
    c: &Ctx,
    lmat: Option<&[[f64; 4]]>,
    mass: &[f64],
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
        let (wx, wy) = (c.pairs.f[k] * c.pairs.dx[k], c.pairs.f[k] * c.pairs.dy[k]);
        let pb = pressure[b] / (rho_t[b] * rho_t[b]);
        let ((gax, gay), (gbx, gby)) = match lmat {
            Some(l) => (corrected(&l[a], wx, wy), corrected(&l[b], wx, wy)),
            None => ((wx, wy), (wx, wy)),
        };
        sx += mass[b] * (pa * gax + pb * gbx);
        sy += mass[b] * (pa * gay + pb * gby);
    }
    [-dt * sx, -dt * sy]
}
