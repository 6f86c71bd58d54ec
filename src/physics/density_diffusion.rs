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

/// The density rate of eq. 20 (`continuity::density_rate`) and D_a of
/// [`rate`] together, for the weakly compressible step, where both take the
/// carried density `rho` and its volumes `vol`: one pass over the row
/// instead of two for a plain row (`Pairs::mark_plain`), each sum formed in
/// its own order as the separate passes form it, so bit for bit theirs
/// (`tests/plain_rows.rs`); any other row calls the two.
#[allow(clippy::too_many_arguments)] // the fields of the two sums
pub fn rate_with_continuity(
    c: &Ctx,
    (rho, vol): (&[f64], &[f64]),
    (u, v): (&[f64], &[f64]),
    delta: f64,
    c0: f64,
    a: usize,
    row: std::ops::Range<usize>,
) -> (f64, f64) {
    if !c.pairs.is_plain(a) || delta == 0.0 {
        let drho = super::continuity::density_rate(c, rho, vol, (u, v), a, row.clone());
        return (drho, rate(c, (rho, vol), delta, c0, a, row));
    }
    let sums = if c.pairs.is_direct(a) { plain_sums::<true> } else { plain_sums::<false> };
    let [div, diff] = sums(c, (rho, vol), (u, v), a, row);
    (rho[a] * div, -2.0 * delta * c.p.h[a] * c0 * diff)
}

/// The two sums of [`rate_with_continuity`] over a plain row: Σ_b V_b
/// (u_a − u_b)·∇_a W_ab and Σ_b V_b (ρ_b − ρ_a) F_ab.
fn plain_sums<const DIRECT: bool>(
    c: &Ctx,
    (rho, vol): (&[f64], &[f64]),
    (u, v): (&[f64], &[f64]),
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    let (xa, ua, va, rho_a) = (c.pairs.pos(a), u[a], v[a], rho[a]);
    let (mut div, mut diff) = (0.0, 0.0);
    for (&b, &f) in c.nl.indices[row.clone()].iter().zip(&c.pairs.f[row]) {
        let b = b as usize;
        let sep = c.pairs.sep_in::<DIRECT>(xa, b);
        div += vol[b] * super::continuity::pair_divergence((ua, va), (u[b], v[b]), sep, f);
        diff += vol[b] * (rho[b] - rho_a) * f;
    }
    [div, diff]
}
