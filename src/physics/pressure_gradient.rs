//! Pressure velocity, seed eq. 25:
//!
//! û_a = −Δt Σ_b m_b (P_a/ρ̃_a² + P_b/ρ̃_b²) ∇_a W_ab,
//!
//! over the neighbours the particle interacts with (`physics::interacts`).
//! Solids pass their kernel-gradient correction matrices `lmat`, which turn
//! the term into Σ_b m_b (P_a/ρ̃_a² L_a + P_b/ρ̃_b² L_b) ∇_a W_ab (still
//! antisymmetric in the pair, so momentum is conserved).
//!
//! `[pressure] gradient = "difference"` gives fluid particles, and the
//! coupled solid particles of a total-Lagrangian body, instead
//!
//! û_a = −(Δt/ρ̃_a) Σ_b (m_b/ρ̃_b) (P_b − P_a) ∇_a W_ab,
//!
//! the difference form (Monaghan 1992, Annu. Rev. Astron. Astrophys. 30:543,
//! §2), which is exact for a constant pressure on any particle arrangement.
//! Eq. 25 is not: a uniform level P0 gives û_a ≈ −2Δt (P0/ρ) Σ_b V_b ∇_a W_ab,
//! a velocity along the concentration gradient of a disordered arrangement.
//! In a long channel driven between a prescribed inflow and P = 0 the level
//! is large (CFD2's 2.5 m: kPa), and this is what the level's step-to-step
//! oscillation there fed on (README, Turek–Hron). The pair terms are then
//! not antisymmetric: momentum is conserved only to the discretisation error.
//!
//! For the solid it matters where the solid is finer than the fluid around
//! it: a solid particle's neighbours then come at two spacings, the sum
//! Σ_b m_b ∇_a W_ab/(ρ̃_a ρ̃_b) of the density-jump form below does not
//! vanish, and the level pushes the body. FSI2's flag at Δx_s = 2.5 mm in
//! 5 mm fluid (session 15) blew up within 30 steps that way, the channel's
//! level swinging with growing amplitude (tests/turek_hron.rs,
//! `a_flag_finer_than_the_fluid_between_an_inflow_and_an_outlet_stays_still`).
//!
//! Otherwise pairs with a solid partner (fluid–solid and solid–solid, in the
//! symmetric form) take the density-jump form
//!
//! û_a = −Δt Σ_b m_b (P_a + P_b)/(ρ̃_a ρ̃_b) ∇_a W_ab
//!
//! (Colagrossi & Landrini 2003, J. Comput. Phys. 191:448, eq. 2.10), still
//! antisymmetric. Eq. 25's P_b/ρ̃_b² gives a solid particle the fluid
//! neighbour's pressure divided by the fluid's density instead of its own:
//! for FSI2's flag, ten times as dense as the fluid, ten times the push, and
//! the run blew up within 10 steps. The two forms are the same when ρ̃_a = ρ̃_b.

use super::Ctx;
use super::elastic_stress::corrected;
use rayon::prelude::*;

/// P/ρ̃² per particle, the factors of eq. 25's pair terms: one division per
/// particle instead of one per pair.
pub fn pressure_over_rho2(pressure: &[f64], rho_t: &[f64], out: &mut Vec<f64>) {
    out.resize(pressure.len().min(rho_t.len()), 0.0);
    out.par_iter_mut().zip(pressure).zip(rho_t).for_each(|((o, p), r)| *o = p / (r * r));
}

/// û of particle `a` (m/s), with the masses `mass` of the pair terms,
/// `pr2` = P/ρ̃² of the provisional densities (`pressure_over_rho2`), and the
/// pressures and densities themselves for the pairs with a solid partner,
/// which take the density-jump form (module docs).
pub fn pressure_velocity(
    c: &Ctx,
    lmat: Option<&[[f64; 4]]>,
    (mass, pr2): (&[f64], &[f64]),
    (pressure, rho_t): (&[f64], &[f64]),
    dt: f64,
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    let p = c.p;
    let pa = pr2[a];
    let solid_a = p.is_solid(a);
    let (mut sx, mut sy) = (0.0, 0.0);
    let xa = c.pairs.pos(a);
    if lmat.is_none() && !solid_a && c.pairs.is_plain(a) && std::ptr::eq(mass, &p.mass[..]) {
        let sum = if c.pairs.is_direct(a) { plain_sum::<true> } else { plain_sum::<false> };
        let [sx, sy] = sum(c, pr2, a, row);
        return [-dt * sx, -dt * sy];
    }
    let entries = c.nl.indices[row.clone()].iter().zip(&c.pairs.f[row]);
    for (&b, &f) in entries {
        let b = b as usize;
        if !super::interacts(p, a, b) {
            continue;
        }
        let (dx, dy) = c.pairs.sep_from(xa, b);
        let (wx, wy) = (f * dx, f * dy);
        let ((gax, gay), (gbx, gby)) = match lmat {
            Some(l) => (corrected(&l[a], wx, wy), corrected(&l[b], wx, wy)),
            None => ((wx, wy), (wx, wy)),
        };
        if solid_a || p.is_solid(b) {
            // Colagrossi & Landrini (2003) eq. 2.10's m_b (P_a + P_b)/(ρ_a ρ_b).
            let q = mass[b] / (rho_t[a] * rho_t[b]);
            let (pa, pb) = (pressure[a], pressure[b]);
            sx += q * (pa * gax + pb * gbx);
            sy += q * (pa * gay + pb * gby);
        } else {
            let pb = pr2[b];
            sx += mass[b] * (pa * gax + pb * gbx);
            sy += mass[b] * (pa * gay + pb * gby);
        }
    }
    [-dt * sx, -dt * sy]
}

/// û of fluid particle `a`, or of a coupled total-Lagrangian solid one, by the difference form (module docs).
pub fn pressure_velocity_difference(
    c: &Ctx,
    mass: &[f64],
    pressure: &[f64],
    rho_t: &[f64],
    dt: f64,
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    // Every neighbour of a plain row interacts with it (`Pairs::mark_plain`).
    let sum = match (c.pairs.is_plain(a), c.pairs.is_direct(a)) {
        (true, true) => difference_sum::<true, true>,
        (true, false) => difference_sum::<true, false>,
        (false, true) => difference_sum::<false, true>,
        (false, false) => difference_sum::<false, false>,
    };
    let (sx, sy) = sum(c, mass, pressure, rho_t, a, row);
    [-dt * sx / rho_t[a], -dt * sy / rho_t[a]]
}

/// Σ_b m_b/ρ̃_b (P_b − P_a) ∇_a W_ab of the difference form; `PLAIN`: the
/// row is plain (no interaction test), `DIRECT`: separations by
/// `Pairs::sep_in::<true>`.
fn difference_sum<const PLAIN: bool, const DIRECT: bool>(
    c: &Ctx,
    mass: &[f64],
    pressure: &[f64],
    rho_t: &[f64],
    a: usize,
    row: std::ops::Range<usize>,
) -> (f64, f64) {
    let p = c.p;
    let pa = pressure[a];
    let (mut sx, mut sy) = (0.0, 0.0);
    let xa = c.pairs.pos(a);
    for k in row {
        let b = c.nl.indices[k] as usize;
        if !PLAIN && !super::interacts(p, a, b) {
            continue;
        }
        let f = mass[b] / rho_t[b] * (pressure[b] - pa) * c.pairs.f[k];
        let (dx, dy) = c.pairs.sep_in::<DIRECT>(xa, b);
        sx += f * dx;
        sy += f * dy;
    }
    (sx, sy)
}

/// Σ_b m (P_a/ρ_a² + P_b/ρ_b²) ∇_a W_ab of a plain row (`Pairs::mark_plain`:
/// every neighbour is fluid of a's mass, the fluid–fluid branch of
/// `pressure_velocity` with m_b read as m_a); separations by
/// `Pairs::sep_in::<DIRECT>`.
fn plain_sum<const DIRECT: bool>(c: &Ctx, pr2: &[f64], a: usize, row: std::ops::Range<usize>) -> [f64; 2] {
    let (pa, m, xa) = (pr2[a], c.p.mass[a], c.pairs.pos(a));
    let (mut sx, mut sy) = (0.0, 0.0);
    for (&b, &f) in c.nl.indices[row.clone()].iter().zip(&c.pairs.f[row]) {
        let b = b as usize;
        let (dx, dy) = c.pairs.sep_in::<DIRECT>(xa, b);
        let (wx, wy) = (f * dx, f * dy);
        let pb = pr2[b];
        sx += m * (pa * wx + pb * wx);
        sy += m * (pa * wy + pb * wy);
    }
    [sx, sy]
}

/// û of a fluid particle `a` on a free surface (a Dirichlet row P_a = 0,
/// `physics::free_surface`): the renormalised difference gradient
/// ∇P_a = M⁻¹ Σ_b V_b (P_b − P_a) ∇_a W_ab, M = Σ_b V_b (x_b − x_a) ⊗ ∇_a W_ab
/// (Bonet & Lok 1999; Randles & Libersky 1996), V_b = m_b/ρ̃_b, exact for a
/// linear pressure on the one-sided support of a surface. Eq. 25's sum and
/// the plain difference form give such a particle about half of the
/// hydrostatic gradient: the surface row fell, compressed the row below and
/// was thrown back, growing (a column at rest blew up within 0.05 s).
/// Without enough neighbours to invert M (det < 1e-3), the plain difference form.
#[allow(clippy::too_many_arguments)] // the fields of the gradient, each a separate array
pub fn pressure_velocity_surface(
    c: &Ctx,
    mass: &[f64],
    pressure: &[f64],
    rho_t: &[f64],
    dry: &[bool],
    dt: f64,
    a: usize,
    row: std::ops::Range<usize>,
) -> [f64; 2] {
    renormalised(c, (mass, pressure, rho_t), dry, dt, a, row, 1e-3).unwrap_or_else(|u| u)
}

/// Least det M (M as in [`pressure_velocity_surface`], the identity on a full
/// lattice) for the rows below a surface to take the renormalised gradient
/// (`free_surface`, `renormalised_below`); below it they keep eq. 25.
pub const NEAR_SURFACE_MIN_DET: f64 = 0.5;

/// The renormalised difference gradient's û of row `a` as in
/// [`pressure_velocity_surface`]: Ok when det M ≥ `min_det`, else Err with
/// the plain difference form's.
#[allow(clippy::too_many_arguments)] // the fields of the gradient, each a separate array
pub fn renormalised(
    c: &Ctx,
    (mass, pressure, rho_t): (&[f64], &[f64], &[f64]),
    dry: &[bool],
    dt: f64,
    a: usize,
    row: std::ops::Range<usize>,
    min_det: f64,
) -> Result<[f64; 2], [f64; 2]> {
    let p = c.p;
    let pa = pressure[a];
    let (mut gx, mut gy) = (0.0, 0.0);
    let (mut mxx, mut mxy, mut myx, mut myy) = (0.0, 0.0, 0.0, 0.0);
    let xa = c.pairs.pos(a);
    let wall = crate::particles::Kind::Wall as u32;
    for k in row {
        let b = c.nl.indices[k] as usize;
        // Dry walls (P = 0 above the surface, `free_surface::dry_wall`) are not
        // samples of the fluid's pressure: in the fit they flattened the
        // hydrostatic gradient of a surface corner, which fell.
        if !super::interacts(p, a, b) || (dry[b] && p.kind[b] == wall) {
            continue;
        }
        let vol = mass[b] / rho_t[b];
        // sep_from gives x_a − x_b; ∇_a W_ab = f (x_a − x_b).
        let (dx, dy) = c.pairs.sep_from(xa, b);
        let (wx, wy) = (c.pairs.f[k] * dx, c.pairs.f[k] * dy);
        let dp = vol * (pressure[b] - pa);
        gx += dp * wx;
        gy += dp * wy;
        mxx -= vol * dx * wx;
        mxy -= vol * dx * wy;
        myx -= vol * dy * wx;
        myy -= vol * dy * wy;
    }
    let det = mxx * myy - mxy * myx;
    let u = |px: f64, py: f64| [-dt * px / rho_t[a], -dt * py / rho_t[a]];
    if det.abs() < min_det {
        Err(u(gx, gy))
    } else {
        // ∇P = M⁻ᵀ g: M_ij = Σ V r_i ∂_j W, and Σ V (P_b − P_a) ∂_j W = Σ_i ∂_i P M_ij.
        Ok(u((myy * gx - myx * gy) / det, (-mxy * gx + mxx * gy) / det))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::{Domain, brute_force};
    use crate::pairs::Pairs;
    use crate::particles::{Kind, Particles};
    use std::f64::consts::PI;

    /// A periodic n × n lattice of fluid particles, jittered by ±`jitter` dx.
    fn jittered(n: usize, jitter: f64) -> (Particles, Domain, f64) {
        let (dx, rho) = (0.01, 1000.0);
        let l = n as f64 * dx;
        let mut p = Particles::default();
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for j in 0..n {
            for i in 0..n {
                let a = p.push_zeroed();
                p.x[a] = (i as f64 + 0.5 + jitter * rnd()) * dx;
                p.y[a] = (j as f64 + 0.5 + jitter * rnd()) * dx;
                p.h[a] = 1.2 * dx;
                p.mass[a] = rho * dx * dx;
                p.rho0[a] = rho;
                p.rho[a] = rho;
                p.kind[a] = Kind::Fluid as u32;
            }
        }
        (p, Domain { periodic: [Some((0.0, l)), Some((0.0, l))] }, l)
    }

    fn velocities(p: &Particles, d: &Domain, pressure: &[f64], difference: bool) -> Vec<[f64; 2]> {
        let nl = brute_force(&p.x, &p.y, &p.h, crate::kernel::SUPPORT, d);
        let mut pairs = Pairs::default();
        pairs.compute(&nl, &p.x, &p.y, &p.h, d);
        let c = Ctx { p, nl: &nl, pairs: &pairs };
        let mut pr2 = Vec::new();
        pressure_over_rho2(pressure, &p.rho, &mut pr2);
        (0..p.len())
            .map(|a| {
                let row = nl.offsets[a] as usize..nl.offsets[a + 1] as usize;
                if difference {
                    pressure_velocity_difference(&c, &p.mass, pressure, &p.rho, 1.0, a, row)
                } else {
                    pressure_velocity(&c, None, (&p.mass, &pr2), (pressure, &p.rho), 1.0, a, row)
                }
            })
            .collect()
    }

    /// A uniform pressure level moves nothing with the difference form, on
    /// any arrangement; eq. 25 moves a disordered arrangement along ∇C.
    #[test]
    fn difference_form_ignores_a_uniform_level() {
        let (p, d, _) = jittered(24, 0.2);
        let level = vec![1.0e4; p.len()];
        let diff = velocities(&p, &d, &level, true);
        assert!(diff.iter().all(|u| u[0] == 0.0 && u[1] == 0.0));
        let sym = velocities(&p, &d, &level, false);
        let worst = sym.iter().map(|u| u[0].hypot(u[1])).fold(0.0, f64::max);
        assert!(worst > 1.0, "eq. 25 gives {worst} m/s per second per 10 kPa here");
    }

    /// Both forms give ∇P/ρ of a smooth field: P = P1 sin(2πx/L) + P0 with a
    /// large level P0 (the difference form's error is independent of it).
    #[test]
    fn difference_form_gives_the_gradient_of_a_smooth_field() {
        let (p, d, l) = jittered(24, 0.2);
        let k = 2.0 * PI / l;
        for level in [0.0, 1.0e5] {
            let pr: Vec<f64> = (0..p.len()).map(|a| level + 100.0 * (k * p.x[a]).sin()).collect();
            let u = velocities(&p, &d, &pr, true);
            let mut worst = 0.0f64;
            for (ua, x) in u.iter().zip(&p.x) {
                let want = -100.0 * k * (k * x).cos() / 1000.0;
                worst = worst.max((ua[0] - want).abs().max(ua[1].abs()));
            }
            let scale = 100.0 * k / 1000.0;
            assert!(worst < 0.1 * scale, "level {level}: error {worst:e} of {scale:e}");
        }
    }

    /// On the top row of a jittered lattice with void above,
    /// the surface form gives the hydrostatic ∇P exactly, where the plain
    /// difference form gives about half of it.
    #[test]
    fn surface_form_is_exact_for_a_linear_pressure_at_a_surface() {
        let (p, mut d, l) = jittered(24, 0.2);
        // No periodic axis (the pressure below is not periodic); the top row away from the side edges.
        d.periodic = [None, None];
        let (rho, g) = (1000.0, 9.81);
        let pr: Vec<f64> = (0..p.len()).map(|a| rho * g * (l - p.y[a]) + 3.0 * p.x[a]).collect();
        let nl = brute_force(&p.x, &p.y, &p.h, crate::kernel::SUPPORT, &d);
        let mut pairs = Pairs::default();
        pairs.compute(&nl, &p.x, &p.y, &p.h, &d);
        let c = Ctx { p: &p, nl: &nl, pairs: &pairs };
        let want = [-3.0 / rho, g];
        let (mut worst_surface, mut worst_plain) = (0.0f64, f64::INFINITY);
        for a in (0..p.len()).filter(|&a| p.y[a] > l - 0.01 && p.x[a] > 0.05 && p.x[a] < l - 0.05) {
            let row = nl.offsets[a] as usize..nl.offsets[a + 1] as usize;
            let dry = vec![false; p.len()];
            let u = pressure_velocity_surface(&c, &p.mass, &pr, &p.rho, &dry, 1.0, a, row.clone());
            worst_surface = worst_surface.max((u[0] - want[0]).abs().max((u[1] - want[1]).abs()));
            let v = pressure_velocity_difference(&c, &p.mass, &pr, &p.rho, 1.0, a, row);
            worst_plain = worst_plain.min(v[1]);
        }
        assert!(worst_surface < 1e-9, "surface form off by {worst_surface:e} m/s²");
        assert!(worst_plain < 0.7 * g, "the plain difference form gives up to {worst_plain} of {g}");
    }
}
