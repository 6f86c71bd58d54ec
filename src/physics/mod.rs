//! One file per physical term. Each exposes the per-particle numerics as a
//! plain function of the particle index and its neighbour range; the parallel
//! loop lives in `pairs::gather` and the composition in `step`.

pub mod body_force;
pub mod continuity;
pub mod density_diffusion;
pub mod density_relaxation;
pub mod elastic_stress;
pub mod free_surface;
pub mod fsi;
pub mod pockets;
pub mod poisson;
pub mod pressure_gradient;
pub mod shifting;
pub mod solid_momentum;
pub mod total_lagrangian;
pub mod viscous;

use crate::neighbours::NeighbourList;
use crate::pairs::Pairs;
use crate::particles::Particles;

/// What every pair pass reads: particles, their neighbour list and the pair cache.
#[derive(Clone, Copy)]
pub struct Ctx<'a> {
    pub p: &'a Particles,
    pub nl: &'a NeighbourList,
    pub pairs: &'a Pairs,
}

/// Whether particles a and b interact in continuity and the pressure terms:
/// fluid and walls with each other; a solid with its own body, and with the
/// fluid (the coupling of `fsi`); never a solid with a rigid wall.
#[inline]
pub fn interacts(p: &Particles, a: usize, b: usize) -> bool {
    match (p.is_solid(a), p.is_solid(b)) {
        (false, false) => true,
        (true, true) => p.block[a] == p.block[b],
        (true, false) => p.is_liquid(b),
        (false, true) => p.is_liquid(a),
    }
}

/// η² = 0.01 h_ab², the regulariser of eqs. 17 and 24.
#[inline]
pub fn eta2(h_ab: f64) -> f64 {
    0.01 * h_ab * h_ab
}
