//! The fluid's force on a body from the momentum balance of a box around it
//! (`[[force]] box_x, box_y`; forces.csv's `_box` columns).
//!
//! Over the fluid between the body and the box's boundary Γ (outward normal
//! n), the integral momentum equation gives the force of the fluid on the
//! body (Batchelor 1967, §3.2; the control-volume estimate of the
//! Turek–Hron forces):
//!
//!   F = ∮_Γ (−P n + τ·n − ρ u (u·n)) ds + ∫_CV ρ g dV − d/dt ∫_CV ρ u dV,
//!   τ = μ (∇u + ∇uᵀ).
//!
//! It reads the flow away from the body only, so it is a check on the two
//! estimators that read the body's particles (`forces.rs`, the pair sum;
//! `surface_pressure.rs`, −∮ P n ds on the body's shape): neither the
//! pressure next to the body nor the pressure level enters (∮ n ds = 0 on
//! the closed Γ). forces.csv carries B = ∮_Γ(…) ds + ∫ ρ g dV
//! (`NAME_bx_box`, `NAME_by_box`) and the box's momentum M = ∫ ρ u dV (Σ m u
//! over its fluid particles; `NAME_px_box`, `NAME_py_box`) at each row. B is
//! the force only where the box's momentum holds still: the mean force over
//! a window [t0, t1] is mean(B) − (M(t1) − M(t0))/(t1 − t0) (`tools/cv_force.py
//! --forces`). Both B and ∫ ρ g dV scale with the box: where they are large
//! against the body's force (a body in a liquid under gravity), the
//! projection's own hydrostatic error shows in B (a box in a tank at rest
//! with no body reads 0.5 % of the weight of its water,
//! `tests/control_volume.rs`), and a box no larger than it needs is best.
//!
//! On Γ, at midpoints of segments of Δx/2, u, v, P and ρ with the velocity's
//! gradient are the linear moving-least-squares fit of the fluid particles
//! (weights V_a W(r, h_a), as in `surface_pressure.rs`). A point whose
//! fluid fills less than 0.9 of a support (Σ V_a W < 0.9: a wall, a free
//! surface or a buffer within reach), or whose fit is near singular, makes
//! the row NaN: the box must keep a kernel support of fluid around its
//! boundary (`case::load` checks what the case fixes: blocks and buffers).
//! Sums run over the cells of the band and each cell's particles in index
//! order, and over Γ in a fixed order: independent of the thread count.

use crate::kernel;
use crate::sim::Simulation;

/// A box [x0, x1] × [y0, y1] and the pieces (midpoint, n ds) of its
/// boundary, counter-clockwise from (x0, y0).
#[derive(Clone, Debug)]
pub struct ControlVolume {
    pub x: [f64; 2],
    pub y: [f64; 2],
    pieces: Vec<([f64; 2], [f64; 2])>,
}

impl ControlVolume {
    /// The box with segments of at most `spacing` (m) on its boundary.
    pub fn new(x: [f64; 2], y: [f64; 2], spacing: f64) -> Self {
        let corners = [[x[0], y[0]], [x[1], y[0]], [x[1], y[1]], [x[0], y[1]]];
        let normals = [[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
        let mut pieces = Vec::new();
        for (k, n) in normals.iter().enumerate() {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let length = (b[0] - a[0]).hypot(b[1] - a[1]);
            let m = (length / spacing).ceil().max(1.0) as usize;
            let ds = length / m as f64;
            for j in 0..m {
                let s = (j as f64 + 0.5) / m as f64;
                pieces.push(([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])], [n[0] * ds, n[1] * ds]));
            }
        }
        ControlVolume { x, y, pieces }
    }

    fn inside(&self, x: f64, y: f64) -> bool {
        (self.x[0]..=self.x[1]).contains(&x) && (self.y[0]..=self.y[1]).contains(&y)
    }
}

/// The box's balance at one instant (N/m and kg/s per metre of depth).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Balance {
    /// B = ∮_Γ (−P n + τ·n − ρ u (u·n)) ds + ∫_CV ρ g dV (N/m).
    pub boundary: [f64; 2],
    /// M = Σ m u over the fluid particles in the box (kg/s per metre).
    pub momentum: [f64; 2],
}

/// The balance of `cv` on the state of `sim` (module docs).
pub fn balance(sim: &Simulation, cv: &ControlVolume) -> Balance {
    let p = &sim.particles;
    let g = sim.stepper.settings.body_force.at(sim.t);
    let (mut momentum, mut weight) = ([0.0; 2], [0.0; 2]);
    for a in (0..p.len()).filter(|&a| p.is_fluid(a) && cv.inside(p.x[a], p.y[a])) {
        momentum[0] += p.mass[a] * p.u[a];
        momentum[1] += p.mass[a] * p.v[a];
        weight[0] += p.mass[a] * g[0];
        weight[1] += p.mass[a] * g[1];
    }
    let nan = Balance { boundary: [f64::NAN; 2], momentum };
    let reach = kernel::SUPPORT * p.h.iter().copied().fold(0.0, f64::max);
    if !reach.is_finite() || reach <= 0.0 {
        return nan;
    }
    let grid = Band::new(sim, cv, reach);
    let mut boundary = weight;
    for (s, nds) in &cv.pieces {
        let Some(f) = grid.fit(sim, *s) else { return nan };
        let [u, ux, uy] = f[0];
        let [v, vx, vy] = f[1];
        let (pr, rho, mu) = (f[2][0], f[3][0], f[4][0]);
        // τ = μ (∇u + ∇uᵀ); n ds = (nds[0], nds[1]).
        let (txx, txy, tyy) = (2.0 * mu * ux, mu * (uy + vx), 2.0 * mu * vy);
        let un = u * nds[0] + v * nds[1];
        boundary[0] += -pr * nds[0] + txx * nds[0] + txy * nds[1] - rho * u * un;
        boundary[1] += -pr * nds[1] + txy * nds[0] + tyy * nds[1] - rho * v * un;
    }
    Balance { boundary, momentum }
}

/// The fluid particles within `reach` of Γ, binned in square cells of
/// `reach` over the box grown by it (each cell's particles ascending).
struct Band {
    origin: [f64; 2],
    cell: f64,
    dims: [usize; 2],
    cells: Vec<Vec<u32>>,
}

impl Band {
    fn new(sim: &Simulation, cv: &ControlVolume, reach: f64) -> Self {
        let p = &sim.particles;
        let origin = [cv.x[0] - reach, cv.y[0] - reach];
        let dims = [
            ((cv.x[1] - cv.x[0] + 2.0 * reach) / reach).ceil() as usize + 1,
            ((cv.y[1] - cv.y[0] + 2.0 * reach) / reach).ceil() as usize + 1,
        ];
        let mut cells = vec![Vec::new(); dims[0] * dims[1]];
        let deep =
            |x: f64, y: f64| x > cv.x[0] + reach && x < cv.x[1] - reach && y > cv.y[0] + reach && y < cv.y[1] - reach;
        for a in 0..p.len() {
            let (x, y) = (p.x[a], p.y[a]);
            if !p.is_fluid(a) || deep(x, y) {
                continue;
            }
            let (i, j) = ((x - origin[0]) / reach, (y - origin[1]) / reach);
            if i >= 0.0 && j >= 0.0 && (i as usize) < dims[0] && (j as usize) < dims[1] {
                cells[j as usize * dims[0] + i as usize].push(a as u32);
            }
        }
        Band { origin, cell: reach, dims, cells }
    }

    /// The linear fits [value, ∂x, ∂y] of u, v, P, ρ and μ at `s`; None
    /// where the fit is singular (module docs).
    fn fit(&self, sim: &Simulation, s: [f64; 2]) -> Option<[[f64; 3]; 5]> {
        let p = &sim.particles;
        let ci = ((s[0] - self.origin[0]) / self.cell) as usize;
        let cj = ((s[1] - self.origin[1]) / self.cell) as usize;
        let mut m = [[0.0; 3]; 3];
        let mut r = [[0.0; 3]; 5];
        let mut count = 0;
        for j in cj.saturating_sub(1)..(cj + 2).min(self.dims[1]) {
            for i in ci.saturating_sub(1)..(ci + 2).min(self.dims[0]) {
                for &a in &self.cells[j * self.dims[0] + i] {
                    let a = a as usize;
                    let (dx, dy) = (p.x[a] - s[0], p.y[a] - s[1]);
                    let w = p.mass[a] / p.rho[a] * kernel::w(dx.hypot(dy), p.h[a]);
                    if w == 0.0 {
                        continue;
                    }
                    count += 1;
                    let q = [1.0, dx, dy];
                    let f = [p.u[a], p.v[a], p.p[a], p.rho[a], p.mu[a]];
                    for k in 0..3 {
                        for l in 0..3 {
                            m[k][l] += w * q[k] * q[l];
                        }
                        for (rf, fv) in r.iter_mut().zip(f) {
                            rf[k] += w * q[k] * fv;
                        }
                    }
                }
            }
        }
        // Σ V_a W about 1 in a full support: less, and the fit extrapolates.
        if count < 3 || m[0][0] < 0.9 {
            return None;
        }
        let mut out = [[0.0; 3]; 5];
        for (o, rf) in out.iter_mut().zip(&r) {
            *o = solve3(&m, rf)?;
        }
        Some(out)
    }
}

/// The solution of m c = r by Cramer's rule; None when m is near singular
/// (its determinant below 1e-6 of the product of its diagonal, as in
/// `surface_pressure.rs`).
fn solve3(m: &[[f64; 3]; 3], r: &[f64; 3]) -> Option<[f64; 3]> {
    let det = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    if !d.is_finite() || d.abs() <= 1e-6 * (m[0][0] * m[1][1] * m[2][2]).abs() {
        return None;
    }
    let mut c = [0.0; 3];
    for (k, ck) in c.iter_mut().enumerate() {
        let mut mk = *m;
        for i in 0..3 {
            mk[i][k] = r[i];
        }
        *ck = det(&mk) / d;
    }
    Some(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The boundary is closed: Σ n ds = 0, and its length is the perimeter.
    #[test]
    fn the_boundary_is_closed() {
        let cv = ControlVolume::new([0.1, 0.7], [0.1, 0.3], 0.00125);
        let (mut sx, mut sy, mut len) = (0.0, 0.0, 0.0);
        for (_, n) in &cv.pieces {
            sx += n[0];
            sy += n[1];
            len += n[0].hypot(n[1]);
        }
        assert!(sx.abs() < 1e-12 && sy.abs() < 1e-12, "{sx} {sy}");
        assert!((len - 1.6).abs() < 1e-12, "{len}");
    }

    /// Cramer's rule solves a well-posed system and refuses a singular one.
    #[test]
    fn solve3_solves_and_refuses() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let c = [1.0, -2.0, 0.5];
        let r = [0, 1, 2].map(|i| m[i][0] * c[0] + m[i][1] * c[1] + m[i][2] * c[2]);
        let got = solve3(&m, &r).unwrap();
        for k in 0..3 {
            assert!((got[k] - c[k]).abs() < 1e-12);
        }
        assert!(solve3(&[[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 1.0]], &[1.0, 2.0, 3.0]).is_none());
    }
}
