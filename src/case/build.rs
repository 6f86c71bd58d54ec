//! The particle set and engine settings a validated case file describes.
//!
//! Blocks are filled with particles at the centres of a square lattice of
//! spacing Δx: x = x_min + (i + ½)Δx. Mass m = ρ0 Δx² (per metre of depth).
//! Wall particles get the normal of the fluid-facing face they are nearest to
//! (a face is fluid-facing when a fluid block touches it) and their depth
//! behind it (d_b of eq. 29).

use super::expr::Expr;
use super::model::*;
use crate::boundary::inflow_profile::InflowProfile;
use crate::boundary::open::{Inlet, OpenBoundaries, Outlet, Template};
use crate::neighbours::Domain;
use crate::particles::{Kind, Particles};
use crate::physics::body_force::{BodyForce, Signal};

fn value(v: &Value) -> Expr {
    match v {
        Value::Num(x) => Expr::Num(*x),
        // Validated in `load`.
        Value::Expr(s) => Expr::parse(s).unwrap_or(Expr::Num(f64::NAN)),
    }
}

fn lattice(x: [f64; 2], y: [f64; 2], dx: f64) -> impl Iterator<Item = (f64, f64)> {
    let nx = ((x[1] - x[0]) / dx).round() as usize;
    let ny = ((y[1] - y[0]) / dx).round() as usize;
    (0..ny).flat_map(move |j| (0..nx).map(move |i| (x[0] + (i as f64 + 0.5) * dx, y[0] + (j as f64 + 0.5) * dx)))
}

/// A 64-bit linear congruential generator (Knuth's MMIX constants): the
/// lattice perturbation is the same on every machine and every run.
struct Lcg(u64);

impl Lcg {
    /// Uniform in [-1/2, 1/2).
    fn next_centered(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// The faces of wall block `w` that touch a fluid block: (outward normal, face coordinate).
/// An axis-aligned block.
struct Rect {
    x: [f64; 2],
    y: [f64; 2],
}

/// The nearest of `faces` (outward normal, coordinate) to (x, y), and the
/// depth of the point behind it (≥ 0).
fn nearest_face(faces: &[([f64; 2], f64)], x: f64, y: f64) -> ([f64; 2], f64) {
    let (n, depth) = faces
        .iter()
        .map(|&(n, c)| {
            let d = if n[0].abs() >= n[1].abs() { (c - x) * n[0].signum() } else { (c - y) * n[1].signum() };
            (n, d)
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or(([0.0, 0.0], 0.0));
    (n, depth.max(0.0))
}

fn fluid_faces(w: &Rect, fluids: &[FluidBlock], domain: &Domain, tol: f64) -> Vec<([f64; 2], f64)> {
    let mut out = Vec::new();
    let overlaps = |a: [f64; 2], b: [f64; 2], axis: usize| {
        let direct = a[1].min(b[1]) - a[0].max(b[0]) > tol;
        // On a periodic axis a block spanning the period overlaps everything.
        direct || domain.periodic[axis].is_some_and(|(lo, hi)| (a[1] - a[0]) >= hi - lo - tol)
    };
    let close = |a: f64, b: f64| (a - b).abs() <= tol;
    for f in fluids {
        if overlaps(w.x, f.x, 0) {
            if close(w.y[1], f.y[0]) {
                out.push(([0.0, 1.0], w.y[1]));
            }
            if close(w.y[0], f.y[1]) {
                out.push(([0.0, -1.0], w.y[0]));
            }
        }
        if overlaps(w.y, f.y, 1) {
            if close(w.x[1], f.x[0]) {
                out.push(([1.0, 0.0], w.x[1]));
            }
            if close(w.x[0], f.x[1]) {
                out.push(([-1.0, 0.0], w.x[0]));
            }
        }
    }
    out
}

/// Error raised while building (a wall touching no fluid, without a `normal`).
#[derive(Debug, thiserror::Error)]
#[error(
    "wall[{index}] `{name}` touches no fluid block; give it `normal = [nx, ny]` (unit normal of its fluid-facing face)"
)]
pub struct WallNormalError {
    pub index: usize,
    pub name: String,
}

pub fn domain(case: &CaseFile) -> Domain {
    Domain { periodic: [case.domain.periodic_x.map(|r| (r[0], r[1])), case.domain.periodic_y.map(|r| (r[0], r[1]))] }
}

fn signal(s: SignalSpec) -> Signal {
    match s {
        SignalSpec::Constant(a) => Signal::constant(a),
        SignalSpec::Pulsed(p) => Signal { a: p.a, b: p.b, period: p.period, ramp: p.ramp.unwrap_or(0.0) },
    }
}

pub fn body_force(case: &CaseFile) -> BodyForce {
    BodyForce { x: signal(case.body_force.x), y: signal(case.body_force.y) }
}

/// The open boundaries of a validated case (none when it has no `[inlet]`/`[outlet]`).
pub fn open_boundaries(case: &CaseFile) -> OpenBoundaries {
    let dx = case.particles.dx;
    let h = dx * case.particles.h_over_dx;
    let mat_index = |name: &str| case.materials.keys().position(|k| k == name).unwrap_or(0) as u32;
    let blocks = case.fluid.len() + case.wall.len() + case.solid.len();
    let inlet = case.inlet.as_ref().map(|b| {
        let m = &case.materials[&b.material];
        let rows = ((b.y[1] - b.y[0]) / dx).round() as usize;
        let nu = m.viscosity / m.density;
        Inlet {
            x: b.x,
            y: b.y,
            dx,
            profile: InflowProfile::new(b.profile, signal(b.velocity), b.y[0], dx, rows, nu),
            template: Template {
                mass: m.density * dx * dx,
                rho0: m.density,
                h,
                mu: m.viscosity,
                material: mat_index(&b.material),
                block: blocks as u32,
            },
            follow_fluid: b.shape == InletShape::Fluid,
            strip: crate::kernel::SUPPORT * h,
            extension_rows: b.pressure_rows == InletPressureRows::Extension,
        }
    });
    let outlet = case.outlet.as_ref().map(|b| Outlet { x: b.x, y: b.y, dx, strip: crate::kernel::SUPPORT * h });
    OpenBoundaries { inlet, outlet }
}

/// The particles of a validated case, fluid first, then walls, in block order.
pub fn particles(case: &CaseFile) -> Result<Particles, WallNormalError> {
    let dx = case.particles.dx;
    let h = dx * case.particles.h_over_dx;
    let dom = domain(case);
    let mat_index = |name: &str| case.materials.keys().position(|k| k == name).unwrap_or(0) as u32;
    let mut p = Particles::default();
    let add = |p: &mut Particles, x: f64, y: f64, m: &Material, kind: Kind, mat: u32, block: u32| {
        let i = p.push_zeroed();
        p.x[i] = x;
        p.y[i] = y;
        p.x0[i] = x;
        p.y0[i] = y;
        p.rho[i] = m.density;
        p.rho0[i] = m.density;
        p.mass[i] = m.density * dx * dx;
        p.h[i] = h;
        p.mu[i] = m.viscosity;
        p.kind[i] = kind as u32;
        p.material[i] = mat;
        p.block[i] = block;
        p.id[i] = i as u32;
        i
    };
    let ob = open_boundaries(case);
    // Cylinders (walls and solids with a `circle`) inside fluid blocks: the
    // fluid leaves out the lattice points the circle keeps.
    let shapes: Vec<super::shapes::Shape> = case
        .wall
        .iter()
        .filter_map(|w| w.shape())
        .chain(
            case.solid.iter().filter_map(|s| s.circle.map(|c| super::shapes::Shape { circle: Some(c), polygon: None })),
        )
        .collect();
    let in_shape = |x: f64, y: f64| shapes.iter().any(|s| s.contains(x, y));
    for (bi, f) in case.fluid.iter().enumerate() {
        let m = &case.materials[&f.material];
        let (eu, ev, ep) = (value(&f.velocity[0]), value(&f.velocity[1]), value(&f.pressure));
        let mut rnd = Lcg(0x5eed_0000 + bi as u64);
        for (x, y) in lattice(f.x, f.y, dx) {
            let (px, py) = (rnd.next_centered(), rnd.next_centered());
            if in_shape(x, y) {
                continue;
            }
            let (x, y) = (x + f.perturb * dx * px, y + f.perturb * dx * py);
            let i = add(&mut p, x, y, m, Kind::Fluid, mat_index(&f.material), bi as u32);
            [p.u[i], p.v[i]] =
                if f.inlet_profile { ob.inlet_velocity(&p, i, 0.0, &[]) } else { [eu.eval(x, y), ev.eval(x, y)] };
            p.p[i] = ep.eval(x, y);
        }
    }
    let nf = case.fluid.len();
    let nw = case.wall.len();
    let ns = case.solid.len();
    // The buffers: lattices of fluid material, of kind Inlet and Outlet, with
    // the inlet's velocity at t = 0.
    for (k, (kind, x, y, mat)) in [
        case.inlet.as_ref().map(|b| (Kind::Inlet, b.x, b.y, &b.material)),
        case.outlet.as_ref().map(|b| (Kind::Outlet, b.x, b.y, &b.material)),
    ]
    .into_iter()
    .enumerate()
    .filter_map(|(k, b)| b.map(|b| (k, b)))
    {
        let m = &case.materials[mat];
        for (x, y) in lattice(x, y, dx) {
            let i = add(&mut p, x, y, m, kind, mat_index(mat), (nf + nw + ns + k) as u32);
            if kind == Kind::Inlet {
                p.u[i] = ob.inlet_velocity(&p, i, 0.0, &[])[0];
            }
        }
    }
    // Faces of walls and solids that touch fluid or a buffer.
    let mut liquid = case.fluid.clone();
    for (x, y, material) in
        [case.inlet.as_ref().map(|b| (b.x, b.y, &b.material)), case.outlet.as_ref().map(|b| (b.x, b.y, &b.material))]
            .into_iter()
            .flatten()
    {
        liquid.push(FluidBlock {
            name: String::new(),
            material: material.clone(),
            x,
            y,
            velocity: Default::default(),
            inlet_profile: false,
            pressure: Value::Num(0.0),
            perturb: 0.0,
        });
    }
    for (si, b) in case.solid.iter().enumerate() {
        let m = &case.materials[&b.material];
        let sdx = b.dx.unwrap_or(dx);
        let (eu, ev) = (value(&b.velocity[0]), value(&b.velocity[1]));
        // Fluid-facing faces: the reference normals and depths of the no-slip
        // condition on the deforming surface (none for a solid without fluid).
        let faces = fluid_faces(&Rect { x: b.x, y: b.y }, &liquid, &dom, 1e-6 * sdx);
        let disc = b.circle.map(|c| super::shapes::Shape { circle: Some(c), polygon: None });
        let keep = |x: f64, y: f64| disc.is_none_or(|s| s.contains(x, y));
        for (x, y) in lattice(b.x, b.y, sdx).filter(|&(x, y)| keep(x, y)) {
            let i = add(&mut p, x, y, m, Kind::Solid, mat_index(&b.material), (nf + nw + si) as u32);
            p.mass[i] = m.density * sdx * sdx;
            p.h[i] = sdx * case.particles.h_over_dx;
            p.shear[i] = m.shear_modulus.unwrap_or(0.0);
            p.bulk[i] = m.bulk_modulus.unwrap_or(0.0);
            let (n, depth) = match disc {
                Some(s) => s.normal_and_depth(x, y),
                None => nearest_face(&faces, x, y),
            };
            p.wall_nx[i] = n[0];
            p.wall_ny[i] = n[1];
            p.wall_depth[i] = depth;
            let clamped = b.clamp.iter().any(|c| x >= c[0] && x <= c[1] && y >= c[2] && y <= c[3]);
            if clamped {
                p.fixed[i] = 1;
            } else {
                p.u[i] = eu.eval(x, y);
                p.v[i] = ev.eval(x, y);
            }
        }
    }
    let in_solid = |x: f64, y: f64| {
        case.solid.iter().any(|b| {
            x > b.x[0]
                && x < b.x[1]
                && y > b.y[0]
                && y < b.y[1]
                && b.circle.is_none_or(|c| super::shapes::in_circle(c, x, y))
        })
    };
    for (wi, w) in case.wall.iter().enumerate() {
        let m = &case.materials[&w.material];
        let faces = match w.normal {
            Some(n) => {
                // The face with this outward normal: the block edge furthest along n.
                let c = if n[0].abs() >= n[1].abs() {
                    if n[0] > 0.0 { w.x[1] } else { w.x[0] }
                } else if n[1] > 0.0 {
                    w.y[1]
                } else {
                    w.y[0]
                };
                vec![(n, c)]
            }
            None => fluid_faces(&Rect { x: w.x, y: w.y }, &liquid, &dom, 1e-6 * dx),
        };
        let shape = w.shape();
        if faces.is_empty() && shape.is_none() {
            return Err(WallNormalError { index: wi, name: w.name.clone() });
        }
        // A solid block takes the place of the wall it overlaps: the root of an
        // elastic flag clamped inside its rigid cylinder (turek_hron_fsi2.toml).
        let keep = |x: f64, y: f64| shape.is_none_or(|s| s.contains(x, y)) && !in_solid(x, y);
        for (x, y) in lattice(w.x, w.y, dx).filter(|&(x, y)| keep(x, y)) {
            let i = add(&mut p, x, y, m, Kind::Wall, mat_index(&w.material), (nf + wi) as u32);
            p.u[i] = w.velocity[0];
            p.v[i] = w.velocity[1];
            // Nearest fluid-facing face (of the shape's boundary, if any).
            let (n, depth) = match shape {
                Some(s) => s.normal_and_depth(x, y),
                None => nearest_face(&faces, x, y),
            };
            p.wall_nx[i] = n[0];
            p.wall_ny[i] = n[1];
            p.wall_depth[i] = depth;
        }
    }
    Ok(p)
}
