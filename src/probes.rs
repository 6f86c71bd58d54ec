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

/// The id of the particle whose initial position is nearest to `at` (ties: lowest id).
pub fn tracer_id(p: &Particles, at: [f64; 2]) -> Option<u32> {
    (0..p.len())
        .map(|i| ((p.x0[i] - at[0]).hypot(p.y0[i] - at[1]), p.id[i]))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map(|(_, id)| id)
}

/// Columns of a tracer CSV.
pub const TRACER_HEADER: [&str; 12] = ["t", "x", "y", "disp_x", "disp_y", "u", "v", "p", "sxx", "sxy", "syy", "ps"];

/// The tracer row of particle `id` at time `t` (displacement minimum-image on periodic axes).
pub fn tracer_row(p: &Particles, domain: &Domain, id: u32, t: f64) -> Option<[f64; 12]> {
    let i = p.id.iter().position(|&k| k == id)?;
    let (dx, dy) = (domain.min_image(0, p.x[i] - p.x0[i]), domain.min_image(1, p.y[i] - p.y0[i]));
    Some([t, p.x[i], p.y[i], dx, dy, p.u[i], p.v[i], p.p[i], p.sxx[i], p.sxy[i], p.syy[i], p.ps[i]])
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
