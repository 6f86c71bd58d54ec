//! A rigid cylinder (`[[wall]] circle`) in a doubly periodic box of fluid
//! driven by a body force: a square array of cylinders.

use sphfsi::Simulation;
use sphfsi::particles::Kind;

const L: f64 = 1.0e-3;
const R: f64 = 0.2e-3;
const NU: f64 = 1.0e-6;
const RHO: f64 = 1000.0;
const G: f64 = 1.0e-4;

fn case(n: usize) -> Simulation {
    case_with(n, &format!("circle = [{c:e}, {c:e}, {R:e}]", c = 0.5 * L))
}

/// The cylinder as a regular 96-gon inscribed in the circle.
fn polygon_case(n: usize) -> Simulation {
    let c = 0.5 * L;
    let v: Vec<String> = (0..96)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / 96.0;
            format!("[{:e}, {:e}]", c + R * a.cos(), c + R * a.sin())
        })
        .collect();
    case_with(n, &format!("polygon = [{}]", v.join(", ")))
}

fn case_with(n: usize, shape: &str) -> Simulation {
    let dx = L / n as f64;
    let src = format!(
        r#"
[materials.water]
density = {RHO}
viscosity = {mu:e}
[particles]
dx = {dx:e}
[domain]
periodic_x = [0.0, {L:e}]
periodic_y = [0.0, {L:e}]
[[fluid]]
material = "water"
x = [0.0, {L:e}]
y = [0.0, {L:e}]
[[wall]]
name = "cylinder"
material = "water"
x = [{a:e}, {b:e}]
y = [{a:e}, {b:e}]
{shape}
[body_force]
x = {G:e}
[time]
t_end = 1.0
[pressure]
solver = "cg"
[[force]]
name = "cylinder"
blocks = ["cylinder"]
"#,
        mu = RHO * NU,
        a = 0.3 * L,
        b = 0.7 * L,
    );
    let c = sphfsi::case::parse(&src, "cylinder.toml").unwrap();
    Simulation::new(c, "cylinder.toml", &src).unwrap()
}

#[test]
fn the_cylinder_cuts_its_disc_out_of_the_fluid() {
    let n = 20;
    let sim = case(n);
    let p = &sim.particles;
    let c = 0.5 * L;
    assert_eq!(p.len(), n * n, "fluid and cylinder partition the lattice");
    let mut walls = 0;
    for i in 0..p.len() {
        let d = (p.x[i] - c).hypot(p.y[i] - c);
        match p.kind_of(i) {
            Kind::Fluid => assert!(d > R, "fluid id {} at r = {d:e}", p.id[i]),
            Kind::Wall => {
                walls += 1;
                assert!(d <= R);
                let (nx, ny) = (p.wall_nx[i], p.wall_ny[i]);
                assert!((nx.hypot(ny) - 1.0).abs() < 1e-12);
                assert!(((p.x[i] - c) * ny - (p.y[i] - c) * nx).abs() < 1e-12 * L, "normal not radial");
                assert!((p.wall_depth[i] - (R - d)).abs() < 1e-15);
            }
            k => panic!("unexpected kind {k:?}"),
        }
    }
    assert!(walls > 0);
}

/// In the periodic box the cylinder alone holds the fluid against the body
/// force: at steady state its drag is the fluid's M g. Its drag over μU is
/// Sangani & Acrivos's (1982) 30.30 at c = πR²/L² = 0.126 to −3.78 % here
/// (the cylinder 8 spacings wide).
#[test]
fn steady_drag_of_a_square_array_balances_the_body_force() {
    let k = drag_of_a_square_array(20, &[0.1, 0.3, 1.0]);
    assert!((k / sangani_acrivos() - 1.0).abs() < 0.05, "F/(mu U) = {k:.3}");
}

/// The same at 40 across (the cylinder 16 spacings wide): −1.37 %, so the
/// error falls about as Δx (−3.78 % at 20 across).
#[test]
#[ignore]
fn drag_of_a_square_array_at_40_across() {
    let k = drag_of_a_square_array(40, &[0.5, 1.0]);
    assert!((k / sangani_acrivos() - 1.0).abs() < 0.02, "F/(mu U) = {k:.3}");
}

/// Sangani & Acrivos (1982) eq. for the square array's drag F/(μU) at
/// c = πR²/L² (their series, valid here: Table 1 gives 24.83 at c = 0.1).
fn sangani_acrivos() -> f64 {
    let c = std::f64::consts::PI * R * R / (L * L);
    4.0 * std::f64::consts::PI / (-0.5 * c.ln() - 0.738 + c - 0.887 * c * c + 2.039 * c.powi(3))
}

/// A polygon wall: the 96-gon inscribed in the cylinder has the cylinder's
/// particles, near-radial normals (within π/96) and its drag to 0.5 %.
#[test]
fn a_polygon_cylinder_drags_as_the_circle() {
    let (c, p) = (case(20), polygon_case(20));
    assert_eq!(c.particles.len(), p.particles.len());
    let walls = |s: &Simulation| (0..s.particles.len()).filter(|&i| s.particles.kind_of(i) == Kind::Wall).count();
    assert_eq!(walls(&c), walls(&p));
    let q = &p.particles;
    for i in (0..q.len()).filter(|&i| q.kind_of(i) == Kind::Wall) {
        let (rx, ry) = (q.x[i] - 0.5 * L, q.y[i] - 0.5 * L);
        let cos = (rx * q.wall_nx[i] + ry * q.wall_ny[i]) / rx.hypot(ry);
        assert!(cos > (std::f64::consts::PI / 96.0).cos() - 1e-12, "normal of id {} off radial: cos {cos}", q.id[i]);
    }
    let kc = drag_of(c, &[1.0]);
    let kp = drag_of(p, &[1.0]);
    assert!((kp / kc - 1.0).abs() < 0.005, "polygon {kp:.4} against circle {kc:.4}");
}

fn drag_of_a_square_array(n: usize, times: &[f64]) -> f64 {
    drag_of(case(n), times)
}

fn drag_of(mut sim: Simulation, times: &[f64]) -> f64 {
    let bodies = sphfsi::forces::body_blocks(&sim.case);
    let m = sim.fluid_mass();
    let mut k_sph = 0.0;
    for &t in times {
        sim.advance_to(t, |_| {}).unwrap();
        let f = sphfsi::forces::forces(&sim, &bodies)[0];
        let p = &sim.particles;
        let (mut q, mut vol) = (0.0, 0.0);
        for i in 0..p.len() {
            if p.is_fluid(i) {
                q += p.mass[i] / p.rho0[i] * p.u[i];
                vol += p.mass[i] / p.rho0[i];
            }
        }
        let fx = f.pressure[0] + f.viscous[0];
        // Sangani & Acrivos (1982), square array: K = F/(μU) with U the
        // superficial velocity Q/L² and F the drag of a flow driven by a mean
        // pressure gradient G_p, which is F = G_p L² (the cell's force balance;
        // the linear part of p pushes on the cylinder too). A body force g on
        // the fluid drives the same flow as G_p = ρ g, and the cylinder then
        // carries only ρ g V_fluid: so K = fx L²/(V_fluid μ U). Popinet's
        // Basilisk test `src/test/cylinders.c` reduces its runs the same way.
        let cc = std::f64::consts::PI * R * R / (L * L);
        let k = sangani_acrivos();
        let u_sup = q / (L * L);
        k_sph = fx * (L * L / vol) / (RHO * NU * u_sup);
        eprintln!(
            "t = {t}: drag {fx:.4e} N/m (pressure {:.3e}, viscous {:.3e}) of M g {:.4e}: {:+.3} %; F/(mu U) = {k_sph:.3} vs Sangani-Acrivos {k:.3} ({:+.2} %); 1 - V_fluid/L^2 = {:.4} (pi R^2/L^2 = {cc:.4})",
            f.pressure[0],
            f.viscous[0],
            m * G,
            100.0 * (fx / (m * G) - 1.0),
            100.0 * (k_sph / k - 1.0),
            1.0 - vol / (L * L),
        );
        if t >= 1.0 {
            // Steady (νt/L² = 1): the exchange of momentum is exact pair by pair.
            assert!((fx / (m * G) - 1.0).abs() < 1e-4, "drag {fx:e} N/m against M g {:e}", m * G);
        }
    }
    k_sph
}
