//! Line probes: velocity and pressure sampled at points by the SPH
//! interpolant, seed eq. 13: A(r) = Σ_b (m_b/ρ_b) A_b W(r − r_b, h_b).
//! Fluid and wall particles both contribute (walls with their own velocity
//! and pressure), so the value at a wall is the wall's.

use crate::case::model::ProbeSpec;
use crate::kernel;
use crate::neighbours::Domain;
use crate::particles::Particles;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub x: f64,
    pub y: f64,
    pub u: f64,
    pub v: f64,
    pub p: f64,
}

/// The sample points of a probe, evenly spaced from `from` to `to`.
pub fn points(spec: &ProbeSpec) -> Vec<[f64; 2]> {
    let n = spec.points.max(2);
    (0..n)
        .map(|k| {
            let s = k as f64 / (n - 1) as f64;
            [spec.from[0] + s * (spec.to[0] - spec.from[0]), spec.from[1] + s * (spec.to[1] - spec.from[1])]
        })
        .collect()
}

/// Samples at the given points (O(N) per point: probes are output, not a hot path).
pub fn sample(p: &Particles, domain: &Domain, pts: &[[f64; 2]]) -> Vec<Sample> {
    pts.iter()
        .map(|&[x, y]| {
            let (mut u, mut v, mut pr) = (0.0, 0.0, 0.0);
            for b in 0..p.len() {
                let dx = domain.min_image(0, x - p.x[b]);
                let dy = domain.min_image(1, y - p.y[b]);
                let r = dx.hypot(dy);
                if r < kernel::SUPPORT * p.h[b] {
                    let w = p.mass[b] / p.rho0[b] * kernel::w(r, p.h[b]);
                    u += w * p.u[b];
                    v += w * p.v[b];
                    pr += w * p.p[b];
                }
            }
            Sample { x, y, u, v, p: pr }
        })
        .collect()
}
