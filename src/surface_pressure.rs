//! The pressure force on a rigid body as the surface integral that defines
//! it, F = −∮ P n ds (Turek & Hron 2006, eq. 3 without the viscous part),
//! with P at points of the body's boundary (its case shape: circle,
//! polygon, or their union) fitted from the fluid particles around each
//! point by linear moving least squares: P(x) ≈ c0 + c·(x − s), weights
//! V_a W(|x_a − s|, h_a), P(s) = c0 (Shepard's average where the fit is
//! singular). Written to forces.csv beside the pair-sum pressure force of
//! `forces.rs`.
//!
//! Why both: the pair sum Σ m_a m_b (P_a/ρ_a² + P_b/ρ_b²) ∇_a W_ab is the
//! exact reaction of the fluid's eq. 25, but not of the difference-form
//! gradient (`[pressure] gradient = "difference"`), whose pair terms are not
//! antisymmetric; and it carries a term in the pressure level, P0 Σ V_a V_b
//! 2∇_a W_ab over the body's pairs, which vanishes only for a closed body in
//! an ideal arrangement (measured on Turek–Hron CFD2 at t = 0.68 s: 5.6 N/m
//! per kPa of level, at a level of 1.6 kPa). The surface integral does not
//! see the level: a uniform P gives ∮ n ds = 0 on a closed boundary.

use crate::case::CaseFile;
use crate::kernel;
use crate::sim::Simulation;

/// The boundary pieces of one body: (sample point, n ds) each (`Shape::boundary_pieces`).
pub type Pieces = Vec<([f64; 2], [f64; 2])>;

/// (point, n ds) of the boundary pieces of each body of
/// `bodies` (`forces::body_blocks`); None for a body with a block that is not
/// a fixed wall with a shape (a solid, a moving wall, a plain rectangle).
/// Where a coupled solid overlaps the shape (a flag clamped into a cylinder)
/// the fit reads the solid's PPE pressure, which continues the fluid's
/// (`surface_pressure`): the circle stays closed, and its arc across the
/// flag's root cancels the root face of the flag's own pressure force
/// (`forces::BodyForce`), so cylinder plus flag is the wetted surface. A fit
/// of the fluid alone there (before session 23: None) read the channel's
/// level, kPa, and gave FSI3's cylinder 600 N/m of drag that is not there.
pub fn body_samples(case: &CaseFile, bodies: &[(String, Vec<u32>)]) -> Vec<Option<Pieces>> {
    let nf = case.fluid.len() as u32;
    let spacing = 0.5 * case.particles.dx;
    bodies
        .iter()
        .map(|(_, ids)| {
            let mut all = Vec::new();
            for &b in ids {
                let wall = case.wall.get(b.checked_sub(nf)? as usize)?;
                if wall.velocity != [0.0, 0.0] {
                    return None;
                }
                all.extend(wall.shape()?.boundary_pieces(spacing));
            }
            Some(all)
        })
        .collect()
}

/// F = −Σ_s P(s) n_s ds_s (N/m) of each body with pieces; NaN for the others.
/// P(s) is fitted from the fluid particles, and from coupled solid ones.
pub fn surface_pressure(sim: &Simulation, samples: &[Option<Pieces>]) -> Vec<[f64; 2]> {
    let p = &sim.particles;
    let domain = sim.stepper.settings.domain;
    let h_max = p.h.iter().copied().fold(0.0, f64::max);
    let reach = kernel::SUPPORT * h_max;
    // Coupled solids (total-Lagrangian with fluid, `physics::fsi`) are rows
    // of the fluid's PPE: their pressure is read as the fluid's.
    let tl = sim.stepper.settings.solid.formulation == crate::physics::solid_momentum::Formulation::TotalLagrangian;
    let coupled = tl && p.kind.contains(&(crate::particles::Kind::Fluid as u32));
    samples
        .iter()
        .map(|s| {
            let Some(s) = s else { return [f64::NAN; 2] };
            // Candidates: the fluid particles within a support of the samples'
            // box (all of a periodic axis: the box may cross its seam).
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for (x, _) in s {
                for d in 0..2 {
                    lo[d] = lo[d].min(x[d] - reach);
                    hi[d] = hi[d].max(x[d] + reach);
                }
            }
            for d in 0..2 {
                if domain.periodic[d].is_some() {
                    (lo[d], hi[d]) = (f64::NEG_INFINITY, f64::INFINITY);
                }
            }
            let near: Vec<usize> = (0..p.len())
                .filter(|&a| {
                    (p.is_fluid(a) || (coupled && p.is_solid(a)))
                        && (lo[0]..=hi[0]).contains(&p.x[a])
                        && (lo[1]..=hi[1]).contains(&p.y[a])
                })
                .collect();
            let mut f = [0.0, 0.0];
            for (x, nds) in s {
                // Weighted sums of the linear fit, in index order.
                let mut m = [[0.0; 3]; 3];
                let mut r = [0.0; 3];
                for &a in &near {
                    let dx = domain.min_image(0, p.x[a] - x[0]);
                    let dy = domain.min_image(1, p.y[a] - x[1]);
                    let w = p.mass[a] / p.rho[a] * kernel::w(dx.hypot(dy), p.h[a]);
                    if w == 0.0 {
                        continue;
                    }
                    let q = [1.0, dx, dy];
                    for i in 0..3 {
                        r[i] += w * q[i] * p.p[a];
                        for j in 0..3 {
                            m[i][j] += w * q[i] * q[j];
                        }
                    }
                }
                let ps = fit_value(&m, &r);
                f[0] -= ps * nds[0];
                f[1] -= ps * nds[1];
            }
            f
        })
        .collect()
}

/// c0 of the 3 × 3 system m c = r (Cramer's rule), or r0/m00 (Shepard) when
/// m is near singular; 0 with no fluid in reach (a dry boundary).
fn fit_value(m: &[[f64; 3]; 3], r: &[f64; 3]) -> f64 {
    if m[0][0] <= 0.0 {
        return 0.0;
    }
    let det3 = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det3(m);
    // Scale of the determinant: m00 times the second moments.
    let scale = m[0][0] * m[1][1] * m[2][2];
    if d.is_nan() || d.abs() <= 1e-6 * scale {
        return r[0] / m[0][0];
    }
    let mut m0 = *m;
    for i in 0..3 {
        m0[i][0] = r[i];
    }
    det3(&m0) / d
}

#[cfg(test)]
mod tests {
    use super::fit_value;

    /// The fit reproduces a linear field exactly from one-sided data, and
    /// falls back to the weighted mean on data along a line.
    #[test]
    fn linear_fit_is_exact_and_falls_back() {
        let field = |x: f64, y: f64| 3.0 + 2.0 * x - 5.0 * y;
        let mut m = [[0.0; 3]; 3];
        let mut r = [0.0; 3];
        for (k, (x, y)) in [(0.1, 0.2), (0.3, 0.1), (0.2, 0.4), (0.5, 0.3), (0.4, 0.05)].into_iter().enumerate() {
            let w = 1.0 + k as f64;
            let q = [1.0, x, y];
            for i in 0..3 {
                r[i] += w * q[i] * field(x, y);
                for j in 0..3 {
                    m[i][j] += w * q[i] * q[j];
                }
            }
        }
        assert!((fit_value(&m, &r) - 3.0).abs() < 1e-12);
        // Collinear points: singular, the weighted mean.
        let (mut m, mut r) = ([[0.0; 3]; 3], [0.0; 3]);
        for x in [0.1, 0.2, 0.3] {
            let q = [1.0, x, 0.0];
            for i in 0..3 {
                r[i] += q[i] * field(x, 0.0);
                for j in 0..3 {
                    m[i][j] += q[i] * q[j];
                }
            }
        }
        assert!((fit_value(&m, &r) - (3.0 + 2.0 * 0.2)).abs() < 1e-12);
        assert_eq!(fit_value(&[[0.0; 3]; 3], &[0.0; 3]), 0.0);
    }
}
