//! The fluid's force on bodies (`[[force]]`, forces.csv): N per metre of
//! depth, pressure and viscous parts, on the output state.
//!
//! Each part is the reaction of the fluid's own pair terms, so what the body
//! feels is what the fluid loses (momentum is exchanged pair by pair):
//!
//! - pressure, seed eq. 25 over Δt: the fluid particle a gets
//!   −m_b (P_a/ρ_a² + P_b/ρ_b²) ∇_a W_ab from the body particle b, so
//!   F_b = Σ_a m_a m_b (P_a/ρ_a² + P_b/ρ_b²) ∇_a W_ab (uncorrected kernel
//!   gradient, the fluid's form; ρ the carried densities);
//! - viscous, seed eq. 17 with the ghost velocities of eq. 29: the reaction
//!   −m_a a_{a←b} of the Morris term on a wall particle (`physics::viscous`),
//!   or of the solid pair term on a coupled solid (`physics::fsi`).
//!
//! Per body particle a gather over its liquid neighbours, then the sum over
//! the body in index order: independent of the thread count.
//!
//! On a coupled elastic body the pair sum is not the force the step
//! applies: between fluid and a solid the step takes the density-jump form
//! m_b (P_a + P_b)/(ρ_a ρ_b) (`pressure_gradient`), or the difference form,
//! where the pair sum keeps the fluid's P_a/ρ_a² + P_b/ρ_b², which weights
//! the pressure by ρ_s/ρ_f more (FSI2's flag, ten times the fluid's density:
//! the flag alone read 793 N/m of drag, the benchmark's cylinder + flag
//! 208.8). [`forces`] gives such a body also the pressure force the step
//! applies to it, Σ_a m_a a_P,a over its free (unclamped) particles, with
//! a_P,a = −∇P/ρ in the step's own form (eq. 25 with the density-jump pairs,
//! or the difference form with `[pressure] gradient = "difference"`), over
//! all their neighbours. It is evaluated on the output state (ρ and x of
//! t^{n+1}, where the step used ρ̃ and xⁿ: a difference of the order of the
//! density error). The body's PPE pressure continues the fluid's across the
//! interface, so the sum approximates ∫ −∇P dV = −∮ P n ds over the free
//! part's boundary, including the face where it meets its clamp: a clamped
//! part is held, not moved, and where it sits inside a rigid body (FSI's
//! flag in the cylinder) its load belongs to that body's surface integral,
//! whose arc across the root reads the flag's pressure (`surface_pressure`).
//! Where a clamp is wetted (the elastic gate's top strip) the fluid's load
//! on it is not in the column. With the difference form a uniform level
//! gives no force; a fully clamped body gives 0.

use crate::boundary::walls;
use crate::case::CaseFile;
use crate::kernel;
use crate::neighbours::{NeighbourList, NeighbourSearch};
use crate::pairs::{Pairs, gather};
use crate::physics::{Ctx, eta2, fsi, interacts, pressure_gradient};
use crate::sim::Simulation;

/// The block indices of each `[[force]]` (validated names: walls after the
/// fluid blocks, solids after the walls, as `case::build` numbers them).
pub fn body_blocks(case: &CaseFile) -> Vec<(String, Vec<u32>)> {
    let (nf, nw) = (case.fluid.len(), case.wall.len());
    case.force
        .iter()
        .map(|f| {
            let ids = f
                .blocks
                .iter()
                .filter_map(|b| {
                    case.wall
                        .iter()
                        .position(|w| &w.name == b)
                        .map(|k| (nf + k) as u32)
                        .or_else(|| case.solid.iter().position(|s| &s.name == b).map(|k| (nf + nw + k) as u32))
                })
                .collect();
            (f.name.clone(), ids)
        })
        .collect()
}

/// The forces (N/m) on one body: the pair-sum pressure, the viscous part,
/// and for a body of coupled elastic solids only, the pressure force of its
/// particles' own gradients (module docs; NaN for any other body).
#[derive(Clone, Copy, Debug)]
pub struct BodyForce {
    pub pressure: [f64; 2],
    pub viscous: [f64; 2],
    pub solid_pressure: [f64; 2],
}

/// The forces on each body of `bodies` ([`BodyForce`]). The viscous force on
/// a coupled solid needs the surface normals of the last step
/// (`Stepper::solid_normals`): NaN before the first step.
pub fn forces(sim: &Simulation, bodies: &[(String, Vec<u32>)]) -> Vec<BodyForce> {
    let p = &sim.particles;
    let n = p.len();
    let domain = sim.stepper.settings.domain;
    let beta_max = sim.stepper.settings.beta_max;
    let on_body: Vec<bool> = (0..n).map(|i| bodies.iter().any(|(_, ids)| ids.contains(&p.block[i]))).collect();
    let nan = BodyForce { pressure: [f64::NAN; 2], viscous: [f64::NAN; 2], solid_pressure: [f64::NAN; 2] };
    let Some(nl) = body_rows(p, &on_body, &domain) else {
        return vec![nan; bodies.len()];
    };
    // Coupled solids (`physics::fsi`): total-Lagrangian ones with fluid.
    let settings = &sim.stepper.settings;
    let tl = settings.solid.formulation == crate::physics::solid_momentum::Formulation::TotalLagrangian;
    let coupled = tl && p.kind.contains(&(crate::particles::Kind::Fluid as u32));
    let mut pr2 = Vec::new();
    if coupled && !settings.difference_gradient {
        pressure_gradient::pressure_over_rho2(&p.p, &p.rho, &mut pr2);
    }
    let solid_form = coupled.then_some((settings.difference_gradient, &pr2[..]));
    let mut pairs = Pairs::default();
    pairs.compute(&nl, &p.x, &p.y, &p.h, &domain);
    let c = Ctx { p, nl: &nl, pairs: &pairs };
    let normals = sim.stepper.solid_normals();
    let normals = (normals.len() == n).then_some(normals);
    let mut per = vec![[0.0f64; 6]; n];
    gather(&nl, &mut per, |b, row| {
        if on_body[b] { particle_force(&c, normals, beta_max, solid_form, b, row) } else { [0.0; 6] }
    });
    bodies
        .iter()
        .map(|(_, ids)| {
            let mut s = [0.0; 6];
            let mut all_solid = true;
            for (i, f) in per.iter().enumerate() {
                if ids.contains(&p.block[i]) {
                    all_solid &= p.is_solid(i);
                    for (a, v) in s.iter_mut().zip(f) {
                        *a += v;
                    }
                }
            }
            let solid_pressure = if all_solid && coupled { [s[4], s[5]] } else { [f64::NAN; 2] };
            BodyForce { pressure: [s[0], s[1]], viscous: [s[2], s[3]], solid_pressure }
        })
        .collect()
}

/// The neighbour rows of the body particles (`on_body`), every other row
/// empty: the search runs over the particles within a support of the
/// bodies' bounding box (every particle along a periodic axis), and each
/// kept row, mapped back to particle indices, is the full search's row (the
/// same pair test; the map is increasing, so rows stay ascending). A force
/// row after every step then costs a search of a few hundred particles, not
/// of the whole case (2D-1 at 10 mm: 9.6 ms per row before). None when the
/// search fails (non-finite positions).
fn body_rows(
    p: &crate::particles::Particles,
    on_body: &[bool],
    domain: &crate::neighbours::Domain,
) -> Option<NeighbourList> {
    let n = p.len();
    if p.x.iter().chain(&p.y).chain(&p.h).any(|v| !v.is_finite()) {
        return None;
    }
    let reach = kernel::SUPPORT * p.h.iter().copied().fold(0.0, f64::max);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for i in (0..n).filter(|&i| on_body[i]) {
        for (d, v) in [p.x[i], p.y[i]].into_iter().enumerate() {
            lo[d] = lo[d].min(v - reach);
            hi[d] = hi[d].max(v + reach);
        }
    }
    for d in 0..2 {
        if domain.periodic[d].is_some() {
            (lo[d], hi[d]) = (f64::NEG_INFINITY, f64::INFINITY);
        }
    }
    let near: Vec<usize> =
        (0..n).filter(|&i| (lo[0]..=hi[0]).contains(&p.x[i]) && (lo[1]..=hi[1]).contains(&p.y[i])).collect();
    let pick = |v: &[f64]| near.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    let mut compact = NeighbourList::default();
    NeighbourSearch::new().build(&pick(&p.x), &pick(&p.y), &pick(&p.h), kernel::SUPPORT, domain, &mut compact).ok()?;
    let mut out = NeighbourList { offsets: Vec::with_capacity(n + 1), indices: Vec::new() };
    out.offsets.push(0);
    let mut c = 0;
    for (a, &body) in on_body.iter().enumerate() {
        if near.get(c) == Some(&a) {
            if body {
                out.indices.extend(compact.neighbours(c).iter().map(|&j| near[j as usize] as u32));
            }
            c += 1;
        }
        out.offsets.push(out.indices.len() as u32);
    }
    Some(out)
}

/// [pressure x, y, viscous x, y, solid pressure x, y] of the fluid on body
/// particle `b`; the last two only on a coupled solid (`solid_form`: Some
/// with coupling, with true for the difference form and P/ρ² per particle
/// for eq. 25), m_b a_P,b (module docs).
fn particle_force(
    c: &Ctx,
    normals: Option<&[[f64; 2]]>,
    beta_max: f64,
    solid_form: Option<(bool, &[f64])>,
    b: usize,
    row: std::ops::Range<usize>,
) -> [f64; 6] {
    let p = c.p;
    let pb = p.p[b] / (p.rho[b] * p.rho[b]);
    let (mut fx, mut fy) = (0.0, 0.0);
    for k in row.clone() {
        let a = c.nl.indices[k] as usize;
        // Fluid only: the buffers' velocities are prescribed, not pushed.
        if !p.is_fluid(a) || !interacts(p, a, b) {
            continue;
        }
        // In b's row (dx, dy) = x_b − x_a, so ∇_a W_ab = −f (dx, dy).
        let (dx, dy) = c.pairs.sep(b, a);
        let pa = p.p[a] / (p.rho[a] * p.rho[a]);
        let s = -p.mass[a] * p.mass[b] * (pa + pb) * c.pairs.f[k];
        fx += s * dx;
        fy += s * dy;
    }
    let visc = if p.is_solid(b) {
        match normals {
            Some(nrm) => {
                let a = fsi::viscous_on_solid(c, nrm, beta_max, b, row.clone());
                [p.mass[b] * a[0], p.mass[b] * a[1]]
            }
            None => [f64::NAN; 2],
        }
    } else {
        wall_viscous(c, beta_max, b, row.clone())
    };
    let own = match solid_form {
        Some((difference, pr2)) if p.is_solid(b) && p.fixed[b] == 0 => {
            // a_P as the step forms it (step/correction.rs), over Δt = 1.
            let a = if difference {
                pressure_gradient::pressure_velocity_difference(c, &p.mass, &p.p, &p.rho, 1.0, b, row)
            } else {
                pressure_gradient::pressure_velocity(c, None, (&p.mass, pr2), (&p.p, &p.rho), 1.0, b, row)
            };
            [p.mass[b] * a[0], p.mass[b] * a[1]]
        }
        _ => [0.0; 2],
    };
    [fx, fy, visc[0], visc[1], own[0], own[1]]
}

/// −Σ_a m_a a_{a←b} of the Morris term with the ghost velocity (eq. 29) on
/// the fluid neighbours a of wall particle `b` (`physics::viscous`).
fn wall_viscous(c: &Ctx, beta_max: f64, b: usize, row: std::ops::Range<usize>) -> [f64; 2] {
    let p = c.p;
    let (mut fx, mut fy) = (0.0, 0.0);
    for k in row {
        let a = c.nl.indices[k] as usize;
        if !p.is_fluid(a) {
            continue;
        }
        // The fluid's offset from the wall particle: x_a − x_b = −(dx, dy) of b's row.
        let (dx, dy) = c.pairs.sep(b, a);
        let beta = walls::ghost_beta(p, b, -dx, -dy, beta_max);
        let r2 = dx * dx + dy * dy;
        let xdotgrad = c.pairs.f[k] * r2;
        let s = p.mass[b] * 2.0 * p.mu[a] * xdotgrad / (p.rho0[a] * p.rho0[b] * (r2 + eta2(c.pairs.h_ab(a, b))));
        fx -= p.mass[a] * s * beta * (p.u[a] - p.u[b]);
        fy -= p.mass[a] * s * beta * (p.v[a] - p.v[b]);
    }
    [fx, fy]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::{Domain, brute_force};
    use crate::particles::Particles;

    /// The body rows of the search near the bodies are the full search's
    /// rows, on open and periodic axes (a body across the seam); the other
    /// rows are empty.
    #[test]
    fn body_rows_are_the_full_search_rows() {
        let mut p = Particles::default();
        let mut s = 11u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..900 {
            let a = p.push_zeroed();
            (p.x[a], p.y[a], p.h[a]) = (rnd(), 0.6 * rnd(), 0.012 + 0.006 * rnd());
            // Two bodies: a disc in the middle and a strip across x = 0.
            let (dx, dy) = (p.x[a] - 0.5, p.y[a] - 0.3);
            p.block[a] = if dx * dx + dy * dy < 0.01 {
                1
            } else if !(0.05..=0.95).contains(&p.x[a]) {
                2
            } else {
                0
            };
        }
        for domain in [Domain { periodic: [None, None] }, Domain { periodic: [Some((0.0, 1.0)), None] }] {
            let on_body: Vec<bool> = p.block.iter().map(|&b| b != 0).collect();
            let got = body_rows(&p, &on_body, &domain).unwrap();
            let all = brute_force(&p.x, &p.y, &p.h, kernel::SUPPORT, &domain);
            let mut kept = 0;
            for (a, &body) in on_body.iter().enumerate() {
                let want: &[u32] = if body { all.neighbours(a) } else { &[] };
                assert_eq!(got.neighbours(a), want, "row {a}, {domain:?}");
                kept += want.len();
            }
            assert!(kept > 1000, "{kept} entries in the body rows");
        }
    }
}
