//! Free surfaces of the projection: the particles whose kernel support is
//! partly empty, found by their volume fraction θ_a = Σ_b V_b W_ab (self
//! included, over the neighbours a interacts with) against θ0, the value of
//! a full lattice of a's own spacing. Their PPE rows are Dirichlet P = 0,
//! the dynamic condition of a surface to void (Cummins & Rudman 1999,
//! J. Comput. Phys. 152:584, section 4; Lind et al. 2012 use the same
//! condition with the divergence of position as the indicator).
//!
//! Two kinds of particle use it:
//! - coupled solids (`fsi`), on a face that meets neither fluid nor their own
//!   body (the outside of the seed's wall): threshold [`SOLID_FRACTION`];
//! - fluid, when the case sets `[pressure] free_surface = true`, with the
//!   threshold `free_surface_fraction` (default [`FLUID_FRACTION`]).
//!
//! On a flat surface of a square lattice (quintic kernel, h = 1.2 Δx) the
//! rows below it have θ/θ0 = 0.733, 0.973, 0.9999: 0.9 marks the first row
//! alone; a corner has 0.537 (`tests::lattice_rows_below_a_flat_surface`).
//!
//! A liquid at rest is an exact solution of the discrete equations, which it
//! is not with the plain rows: the Laplacian of eq. 23 applied to a linear
//! field φ, Σ_b B_ab (φ_a − φ_b) = −(2/ρ) ∇φ·Σ_b V_b ∇_a W_ab, vanishes only
//! where the support is full. Below a surface it does not, so the hydrostatic
//! field P_h = ρ0 g·x + C is not a solution of rows with no source, and eq.
//! 25's sum, P_a Σ_b V_b ∇_a W_ab ≠ 0, pushes the truncated rows out. Two
//! changes, the first on by default since session 33, the second off:
//! - the fluid's rows take the Laplacian of P_h as a source
//!   ([`hydrostatic_source`]): the rows act on P − P_h, whose continuous
//!   Laplacian is that of P (∇²P_h = 0 for a uniform body force), and P_h
//!   solves them exactly (`[pressure] hydrostatic_rows`, true by default:
//!   with it the shipped 12 MPa gate and the softer one run to 0.4 s, the
//!   softer within 1.62 mm of Khayyer et al.'s curve in its ignored test,
//!   1.57 mm without);
//! - the rows below the surface whose θ/θ0 is under `renormalised_below`
//!   (0.999: the second row of a flat surface) take the renormalised
//!   difference gradient, exact for a linear pressure, as the surface rows do
//!   (`pressure_gradient::renormalised`), where its matrix is well
//!   conditioned (det M ≥ `pressure_gradient::NEAR_SURFACE_MIN_DET`) and
//!   the row has no solid neighbour; the others keep eq. 25. The elastic
//!   gate (`cases/elastic_gate.toml` at 7.8 MPa, which runs to 0.4 s with
//!   neither) blew up with both at 0.138 s without these guards (at 0.158 s
//!   with the renormalised rows alone) and at 0.204 s with them; with the
//!   hydrostatic rows alone it ran to 0.4 s within 1.61 mm of Khayyer et
//!   al.'s curve (1.57 mm without). The renormalised gradient is not
//!   antisymmetric: its pair forces are not those of the partners. Session
//!   32: those blow-ups near 0.2 s were failed pressure solves (`pockets.rs`,
//!   and the lone particles below); with both fixes the 12 MPa gate runs to
//!   0.4 s with the hydrostatic rows, its tip within 0.18 mm of the run
//!   without them, and the 7.8 MPa gate with both rows ran to 0.315 s within 1.51 mm of
//!   Khayyer et al.'s curve (stopped for time: a particle at 29 m/s cut the
//!   step to 10 µs).
//!
//! Measured on a 3 cm column at rest (`tests/free_surface.rs`, h = 1.2 Δx,
//! extrapolated walls, cg): its fastest particle moved at 3.9, 13, 52 and
//! 64 mm/s at 0.08, 0.18, 0.28 and 0.48 s with neither, the surface's row
//! lifting (+1.9 mm/s at 0.01 s, row 2 at 0.2 Pa over hydrostatic) and its
//! corners drawn into the side walls; with the source alone 1.3, 0.84, 0.88
//! and 1.2 mm/s; with both 0.04, 0.02, 0.02 and 0.21 mm/s, the closest pair
//! 0.993 Δx or more. The renormalised rows alone made it worse (18 mm/s at
//! 0.18 s). What remains then starts at the floor's corners: a mode of
//! alternate columns in the rows just above the floor, growing about e-fold
//! per 0.05 s from 0.35 s (1 mm/s at 0.55 s, blow-up at 0.96 s): the
//! growth of seed eq. 27's position update (`[time] positions`; with
//! symplectic Euler under 0.1 mm/s to 0.95 s, blow-up at about 1.6 s).

//!
//! Lone particles: a fluid particle with no liquid particle in its support
//! is a free-surface row, P = 0, even where the walls fill that support (a
//! particle at the front of a jet that has sunk into the floor). Its walls
//! then read it alone. As an unknown it has only walls to balance: on the
//! softer elastic gate with both rows above (session 32) one such particle,
//! skimming the floor at 2.2 m/s at x = 0.43 m and 0.34–0.47 mm into it,
//! with 10–13 wall rows around it, formed a sealed pocket with them on
//! some steps (held by `pockets.rs`), and on a step where it did not it took
//! P = 8e10 Pa and left at 4e6 m/s (t = 0.204 s). With the rule the run
//! goes on.

use super::{Ctx, interacts};
use crate::kernel;
use crate::pairs::gather;
use rayon::prelude::*;

/// Below this fraction of θ0 a coupled solid particle is on a traction-free face.
/// Without Dirichlet rows there the pressure on the outer face of the seed's
/// wall, pushed by the symmetric gradient of eq. 25 against its one-sided
/// kernel, threw the face off within 3 steps.
pub const SOLID_FRACTION: f64 = 0.9;

/// Default threshold of a fluid's free surface (`[pressure] free_surface_fraction`).
pub const FLUID_FRACTION: f64 = 0.9;

/// θ_a/θ0 over the neighbours particle `a` interacts with (`physics::interacts`), self
/// included, less the walls marked in `skip` (dry walls): about 1 inside, 0.73 on a
/// flat surface's first row.
pub fn volume_fraction_ratio(c: &Ctx, theta0: f64, skip: &[bool], a: usize, row: std::ops::Range<usize>) -> f64 {
    let p = c.p;
    let vol = p.mass[a] / p.rho0[a];
    let mut s = vol * kernel::w(0.0, p.h[a]);
    if c.pairs.is_plain(a) {
        // Every neighbour is fluid of a's m/ρ0 (`Pairs::mark_plain`): no wall to skip.
        for &w in &c.pairs.w[row] {
            s += vol * w;
        }
        return s / theta0;
    }
    for k in row {
        let b = c.nl.indices[k] as usize;
        if interacts(p, a, b) && !(skip[b] && p.kind[b] == crate::particles::Kind::Wall as u32) {
            s += p.mass[b] / p.rho0[b] * c.pairs.w[k];
        }
    }
    s / theta0
}

/// A free surface of the fluid (`[pressure] free_surface`, module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidSurface {
    /// θ/θ0 below which a fluid row is a surface row P = 0 (`free_surface_fraction`).
    pub fraction: f64,
    /// θ/θ0 below which a fluid row takes the renormalised gradient (`renormalised_below`).
    pub renormalised_below: f64,
    /// The fluid's rows take the Laplacian of the hydrostatic field as a source (`hydrostatic_rows`).
    pub hydrostatic_rows: bool,
}

/// The source of fluid row `a` for the hydrostatic field P_h = ρ0_a g·x:
/// Σ_b B_ab (P_h,a − P_h,b) = ρ0_a Σ_b B_ab g·(x_a − x_b), with the row's
/// coefficients `coeff` (those the solver gets, dry walls zeroed) over its
/// neighbours `neighbours` (module docs). Zero where the support is full and
/// the lattice regular.
pub fn hydrostatic_source(
    pairs: &crate::pairs::Pairs,
    neighbours: &[u32],
    coeff: &[f64],
    rho0: f64,
    g: [f64; 2],
    a: usize,
) -> f64 {
    let mut s = 0.0;
    for (&b, &c) in neighbours.iter().zip(coeff) {
        let (dx, dy) = pairs.sep(a, b as usize);
        s += c * (g[0] * dx + g[1] * dy);
    }
    rho0 * s
}

/// Rows per task of [`mark`] (fixed: the split never depends on the thread count).
const MARK_ROWS: usize = 256;

/// Marks the Dirichlet rows P = 0 of free surfaces in `free`: with a fluid
/// free surface (`fluid`), first the dry walls ([`dry_wall`], into
/// `dry`), then the fluid particles whose θ/θ0, dry walls left out, is below
/// `fluid.fraction`, and in `near` the other fluid rows below
/// `fluid.renormalised_below` that have no solid neighbour (a wall above the surface fills the support of the
/// surface's corner particle as the fluid would: counted, it kept that
/// particle off the surface, and the corner fell at half the hydrostatic
/// gradient); with coupled solids, their faces to void ([`SOLID_FRACTION`]).
/// A row's θ reads no mark but the dry walls', so the rows are marked in
/// parallel, each from the same values as in any order.
pub fn mark(
    c: &Ctx,
    coupled: bool,
    fluid: Option<FluidSurface>,
    g: [f64; 2],
    dry: &mut Vec<bool>,
    (free, near): (&mut [bool], &mut Vec<bool>),
) {
    let p = c.p;
    let nl = c.nl;
    let wall = crate::particles::Kind::Wall as u32;
    dry.clear();
    dry.resize(free.len(), false);
    near.clear();
    near.resize(free.len(), false);
    if fluid.is_some() {
        gather(nl, dry, |i, row| p.kind[i] == wall && dry_wall(c, g, i, row));
    }
    let dry = &dry[..];
    free.par_chunks_mut(MARK_ROWS).zip(near.par_chunks_mut(MARK_ROWS)).enumerate().for_each(
        |(blk, (out, out_near))| {
            // θ0 of the last (spacing, h) met in this block.
            let mut theta0 = (f64::NAN, f64::NAN, 1.0);
            for ((i, f), nr) in (blk * MARK_ROWS..).zip(out.iter_mut()).zip(out_near.iter_mut()) {
                let (threshold, renormalised) = if p.kind[i] == wall {
                    *f = dry[i];
                    continue;
                } else if coupled && p.is_solid(i) && p.fixed[i] == 0 {
                    (SOLID_FRACTION, f64::NEG_INFINITY)
                } else if let (Some(s), true) = (fluid, p.is_fluid(i)) {
                    (s.fraction, s.renormalised_below)
                } else {
                    *f = false;
                    continue;
                };
                let sdx = (p.mass[i] / p.rho0[i]).sqrt();
                if (sdx, p.h[i]) != (theta0.0, theta0.1) {
                    theta0 = (sdx, p.h[i], super::density_relaxation::lattice_volume_fraction(sdx, p.h[i]));
                }
                let row = nl.offsets[i] as usize..nl.offsets[i + 1] as usize;
                let ratio = volume_fraction_ratio(c, theta0.2, dry, i, row.clone());
                // A fluid particle with no liquid neighbour is a droplet, whatever
                // the walls around it (module docs, lone particles).
                let lone = fluid.is_some()
                    && p.is_fluid(i)
                    && !nl.indices[row.clone()].iter().any(|&b| p.is_liquid(b as usize));
                *f = ratio < threshold || lone;
                // Not next to a solid: the renormalised gradient is not antisymmetric,
                // and its pair forces would not be the solid's (the gate blew up at 0.16 s).
                *nr = p.is_fluid(i)
                    && !*f
                    && ratio < renormalised
                    && !nl.indices[row].iter().any(|&b| p.is_solid(b as usize));
            }
        },
    );
}

/// Whether wall particle `w` is dry: above every liquid particle in its
/// support, by more than a quarter spacing along the body force `g`
/// (g·(x_f − x_w) > |g| Δx/4 for all liquid f), or, without liquid
/// neighbours, on the fluid-facing side of its wall (the void on the side of
/// its normal n_w: −Σ_b V_b ∇_a W_ab · n_w > 0, where the sum points into
/// the particles, and θ/θ0 below [`SOLID_FRACTION`]). That is the wall above
/// a free surface, or a floor the fluid has not reached. Its PPE row is
/// P = 0, as the free surface beside it. As an unknown it carried the
/// pressure of the wall below up past the surface (10–20 Pa above a 3 cm
/// column), which pushed the surface's corner particles off the wall until
/// the column sloshed. A wall's outer face (void behind it) and its deep
/// layers stay unknowns: held at P = 0 they drew the wall's pressure down and
/// the fluid into the floor. A face that looks down (n_w·g ≥ |g|/2) with
/// liquid against it ([`touches`]: in front of w within its depth and 1.5
/// spacings, half a spacing across) is wet however far below the rest of
/// the liquid lies: a block submerged in a tank at rest had its underside
/// taken for a dry ceiling, P = 0 there opened a surface in the liquid
/// below it, and the tank moved at 0.2 m/s (`tests/control_volume.rs`).
pub fn dry_wall(c: &Ctx, g: [f64; 2], w: usize, row: std::ops::Range<usize>) -> bool {
    let p = c.p;
    let sdx = (p.mass[w] / p.rho0[w]).sqrt();
    let gnorm = g[0].hypot(g[1]);
    let mut theta = p.mass[w] / p.rho0[w] * kernel::w(0.0, p.h[w]);
    let (mut gx, mut gy) = (0.0, 0.0);
    let mut wet = false;
    let xa = c.pairs.pos(w);
    let n = [p.wall_nx[w], p.wall_ny[w]];
    // A face that looks down (a lid, a submerged body's underside: n·g ≥
    // |g|/2) is wet where liquid touches it from below.
    let ceiling = gnorm > 0.0 && g[0] * n[0] + g[1] * n[1] >= 0.5 * gnorm;
    for k in row {
        let b = c.nl.indices[k] as usize;
        // sep_from: x_w − x_b.
        let (dx, dy) = c.pairs.sep_from(xa, b);
        if p.is_liquid(b) {
            // Liquid not clearly below w: w is wet.
            if gnorm == 0.0 || -(g[0] * dx + g[1] * dy) <= 0.25 * gnorm * sdx {
                return false;
            }
            if ceiling && touches(n, p.wall_depth[w], sdx, [-dx, -dy]) {
                return false;
            }
            wet = true;
            continue;
        }
        if !interacts(p, w, b) {
            continue;
        }
        let vol = p.mass[b] / p.rho0[b];
        theta += vol * c.pairs.w[k];
        gx += vol * c.pairs.f[k] * dx;
        gy += vol * c.pairs.f[k] * dy;
    }
    if wet {
        return true;
    }
    let theta0 = super::density_relaxation::lattice_volume_fraction(sdx, p.h[w]);
    theta / theta0 < SOLID_FRACTION && -(gx * p.wall_nx[w] + gy * p.wall_ny[w]) > 0.0
}

/// Whether liquid at `r` = x_liquid − x_w lies against the face of wall
/// particle w (normal `n`, `depth` behind its surface): in front of it,
/// within the depth and 1.5 spacings along n and half a spacing across,
/// the lattice's neighbour in contact.
fn touches(n: [f64; 2], depth: f64, sdx: f64, r: [f64; 2]) -> bool {
    let along = r[0] * n[0] + r[1] * n[1];
    let across = (r[0] * n[1] - r[1] * n[0]).abs();
    along > 0.0 && along <= depth + 1.5 * sdx && across <= 0.5 * sdx
}

/// Zeroes the PPE entries of row `a` that pair it with a dry wall (`dry`
/// marks them, among other Dirichlet rows): the space above a surface has no
/// particles, and a dry wall there, at P = 0, lifted the pressure of the
/// surface's corner rows above hydrostatic (10.7 Pa for 9.8 one spacing
/// down), which pushed the corner into the wall.
pub fn drop_dry_walls(p: &crate::particles::Particles, dry: &[bool], a: usize, neighbours: &[u32], out: &mut [f64]) {
    let wall = crate::particles::Kind::Wall as u32;
    let is_dry = |i: usize| dry[i] && p.kind[i] == wall;
    if is_dry(a) {
        out.fill(0.0);
        return;
    }
    for (o, &b) in out.iter_mut().zip(neighbours) {
        if is_dry(b as usize) {
            *o = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::kernel;

    /// θ/θ0 of the rows below a flat surface, as the module docs quote them.
    #[test]
    fn lattice_rows_below_a_flat_surface() {
        let h = 1.2;
        let sum = |rows: std::ops::Range<i32>, cols: std::ops::Range<i32>, row: i32| -> f64 {
            let mut s = 0.0;
            for j in rows {
                for i in cols.clone() {
                    s += kernel::w(f64::from(i).hypot(f64::from(j - row)), h);
                }
            }
            s
        };
        let full = sum(-6..7, -6..7, 0);
        let ratios: Vec<f64> = (0..3).map(|r| sum(0..10, -6..7, r) / full).collect();
        assert!((ratios[0] - 0.733).abs() < 1e-3, "{ratios:?}");
        assert!((ratios[1] - 0.973).abs() < 1e-3, "{ratios:?}");
        assert!(ratios[2] > 0.999, "{ratios:?}");
        assert!(ratios[0] < super::FLUID_FRACTION && ratios[1] > super::FLUID_FRACTION);
        let corner = sum(0..10, 0..10, 0) / full;
        assert!((corner - 0.537).abs() < 1e-3, "{corner}");
    }
}
