//! The fluid's force on bodies (`forces.rs`, `[[force]]`, forces.csv).

use sphfsi::Simulation;

const L: f64 = 1.0e-3;
const NU: f64 = 1.0e-6;
const RHO: f64 = 1000.0;

/// A channel of width L between two named walls, periodic along x (10 dx
/// long), with a body force (gx, gy); n particles across.
fn channel(n: usize, gx: f64, gy: f64) -> (Simulation, f64) {
    let dx = L / n as f64;
    let lx = 10.0 * dx;
    let w = 3.0 * dx;
    let src = format!(
        r#"
[materials.water]
density = {RHO}
viscosity = {mu:e}
[particles]
dx = {dx:e}
[domain]
periodic_x = [0.0, {lx:e}]
[[fluid]]
material = "water"
x = [0.0, {lx:e}]
y = [0.0, {L:e}]
[[wall]]
name = "bottom"
material = "water"
x = [0.0, {lx:e}]
y = [{ym:e}, 0.0]
[[wall]]
name = "top"
material = "water"
x = [0.0, {lx:e}]
y = [{L:e}, {yp:e}]
[body_force]
x = {gx:e}
y = {gy:e}
[time]
t_end = 1.0
[[force]]
name = "bottom"
blocks = ["bottom"]
[[force]]
name = "walls"
blocks = ["bottom", "top"]
"#,
        mu = RHO * NU,
        ym = -w,
        yp = L + w,
    );
    let c = sphfsi::case::parse(&src, "forces.toml").unwrap();
    (Simulation::new(c, "forces.toml", &src).unwrap(), lx)
}

/// Wall shear stress of the start-up Poiseuille flow (Morris et al. 1997):
/// τ_w = μ ∂u/∂y at y = 0 = ρ F [L/2 − Σ_k 4L/(π² k²) exp(−k²π²νt/L²)], k odd.
fn wall_shear(f: f64, t: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut s = L / 2.0;
    for n in 0..20000 {
        let k = (2 * n + 1) as f64;
        s -= 4.0 * L / (pi * pi * k * k) * (-(k * k) * pi * pi * NU * t / (L * L)).exp();
    }
    RHO * f * s
}

#[test]
fn viscous_force_on_the_walls_of_a_poiseuille_flow() {
    let f = 1.0e-4;
    let (mut sim, lx) = channel(20, f, 0.0);
    let bodies = sphfsi::forces::body_blocks(&sim.case);
    for t in [0.05, 0.1, 0.25, 0.5, 1.0] {
        sim.advance_to(t, |_| {}).unwrap();
        let r = sphfsi::forces::forces(&sim, &bodies);
        let (bottom, walls) = (r[0], r[1]);
        let exact = wall_shear(f, t) * lx;
        eprintln!(
            "t = {t}: bottom viscous Fx = {:.4e} (exact {exact:.4e}, {:+.3} %), pressure Fx {:.2e}; both walls {:.4e} of 2x exact",
            bottom.viscous[0],
            100.0 * (bottom.viscous[0] / exact - 1.0),
            bottom.pressure[0],
            walls.viscous[0] / (2.0 * exact)
        );
        // Measured at 20 across: -0.59 % at t = 0.05 s (νt/L² = 0.05), -0.001 % steady.
        assert!(
            (bottom.viscous[0] / exact - 1.0).abs() < 0.01,
            "t = {t}: {:e} N/m against {exact:e}",
            bottom.viscous[0]
        );
        assert!(
            bottom.pressure[0].abs() < 1e-6 * exact,
            "pressure Fx {:e} N/m in a periodic channel",
            bottom.pressure[0]
        );
    }
    // Steady: the walls hold the fluid against the body force, Σ F = M f.
    let r = sphfsi::forces::forces(&sim, &bodies);
    let m = RHO * L * lx;
    assert!(
        (r[1].viscous[0] / (m * f) - 1.0).abs() < 1e-3,
        "walls {:e} N/m against M f = {:e}",
        r[1].viscous[0],
        m * f
    );
}

#[test]
fn pressure_force_of_a_fluid_at_rest_under_gravity() {
    let g = -1.0e-4;
    let (mut sim, lx) = channel(20, 0.0, g);
    let bodies = sphfsi::forces::body_blocks(&sim.case);
    let weight = RHO * L * lx * g;
    for t in [0.01, 0.1, 0.5] {
        sim.advance_to(t, |_| {}).unwrap();
        let r = sphfsi::forces::forces(&sim, &bodies);
        let (bottom, walls) = (r[0], r[1]);
        eprintln!(
            "t = {t}: walls pressure Fy = {:.5e} (weight {weight:.5e}, {:+.3} %), bottom {:.4e}, viscous {:.2e}, max speed {:.2e}",
            walls.pressure[1],
            100.0 * (walls.pressure[1] / weight - 1.0),
            bottom.pressure[1],
            walls.viscous[1],
            sim.max_speed()
        );
        // The walls carry the weight: pressure and viscous parts together to
        // round-off of the momentum exchange; the pressure part alone measured
        // −0.96 % short (a 1.3e-8 m/s residual flow takes the rest).
        let total = walls.pressure[1] + walls.viscous[1];
        eprintln!("  pressure + viscous {:+.2e} of the weight", total / weight - 1.0);
        assert!((total / weight - 1.0).abs() < 1e-3, "t = {t}: walls {total:e} N/m against the weight {weight:e}");
        assert!((walls.pressure[1] / weight - 1.0).abs() < 0.02, "t = {t}: pressure {:e} N/m", walls.pressure[1]);
    }
}

/// The surface-integral pressure force (`surface_pressure.rs`) on a cylinder
/// off the lattice's symmetry, in fluid at rest, with the pressure set to
/// P0 + G (x − x_c): −G A along x (A the enclosed area; the linear fit is
/// exact for a linear field), however large the level P0. The pair sum of
/// `forces.rs` is printed beside it (−0.08 % here; on this regular lattice it
/// has no level term either, which it does in a disordered flow: CFD2).
#[test]
fn surface_pressure_force_is_the_gradient_times_the_area_whatever_the_level() {
    let (dx, r) = (0.0025, 0.02);
    let src = format!(
        r#"
[materials.water]
density = 1000.0
viscosity = 1.0e-3
[particles]
dx = {dx}
h_over_dx = 1.2
[domain]
periodic_x = [0.0, 0.1]
periodic_y = [0.0, 0.1]
[[fluid]]
material = "water"
x = [0.0, 0.1]
y = [0.0, 0.1]
[[wall]]
name = "cylinder"
material = "water"
x = [0.025, 0.075]
y = [0.025, 0.075]
circle = [0.0512, 0.0507, {r}]
[time]
t_end = 1.0
[[force]]
name = "cylinder"
blocks = ["cylinder"]
"#
    );
    let c = sphfsi::case::parse(&src, "cylinder.toml").unwrap();
    let mut sim = Simulation::new(c, "cylinder.toml", &src).unwrap();
    let bodies = sphfsi::forces::body_blocks(&sim.case);
    let pieces = sphfsi::surface_pressure::body_samples(&sim.case, &bodies);
    let area = std::f64::consts::PI * r * r;
    let g = 250.0; // Pa/m
    for p0 in [0.0, 1.0e3, 1.0e5] {
        let p = &mut sim.particles;
        for i in 0..p.len() {
            p.p[i] = p0 + g * (p.x[i] - 0.0512);
        }
        let f = sphfsi::surface_pressure::surface_pressure(&sim, &pieces)[0];
        let pair = sphfsi::forces::forces(&sim, &bodies)[0].pressure;
        eprintln!(
            "P0 = {p0:e} Pa: surface ({:.6e}, {:.2e}) N/m, pair sum ({:.6e}, {:.2e}), -G A = {:.6e}",
            f[0],
            f[1],
            pair[0],
            pair[1],
            -g * area
        );
        assert!((f[0] / (-g * area) - 1.0).abs() < 2e-3, "P0 = {p0}: Fx = {} against {}", f[0], -g * area);
        assert!(f[1].abs() < 1e-9 * (1.0 + p0) * r, "P0 = {p0}: Fy = {}", f[1]);
    }
}

/// A coupled elastic disc off the lattice's symmetry in water at rest, with
/// the pressure set to P0 + G (x − x_c) everywhere: its own pressure force
/// (`forces::BodyForce::solid_pressure`, Σ m_a a_P,a of its particles) is
/// −G A along x, A the disc's particle area Σ m/ρ0, for both forms of the
/// gradient; with the difference form a level P0 of 1e5 Pa adds nothing,
/// with eq. 25 it adds its level term (printed). Before this column the
/// pair sum was all there was for such a body, and on FSI2's flag it read
/// 793 N/m of drag against 208.8.
#[test]
fn an_elastic_body_feels_the_gradient_times_its_area_whatever_the_level() {
    let (dx, r) = (0.0025, 0.02);
    for gradient in ["difference", "symmetric"] {
        let src = format!(
            r#"
[materials.water]
density = 1000.0
viscosity = 1.0e-3
[materials.rubber]
density = 1200.0
shear_modulus = 1.0e5
bulk_modulus = 1.0e6
[particles]
dx = {dx}
h_over_dx = 1.2
[domain]
periodic_x = [0.0, 0.1]
periodic_y = [0.0, 0.1]
[[fluid]]
material = "water"
x = [0.0, 0.1]
y = [0.0, 0.1]
[[solid]]
name = "disc"
material = "rubber"
x = [0.025, 0.075]
y = [0.025, 0.075]
circle = [0.0512, 0.0507, {r}]
[solid_numerics]
formulation = "total-lagrangian"
[pressure]
solver = "cg"
gradient = "{gradient}"
[time]
t_end = 1.0
[[force]]
name = "disc"
blocks = ["disc"]
"#
        );
        let c = sphfsi::case::parse(&src, "disc.toml").unwrap();
        let mut sim = Simulation::new(c, "disc.toml", &src).unwrap();
        let bodies = sphfsi::forces::body_blocks(&sim.case);
        let p = &sim.particles;
        let area: f64 = (0..p.len()).filter(|&i| p.is_solid(i)).map(|i| p.mass[i] / p.rho0[i]).sum();
        assert!((area / (std::f64::consts::PI * r * r) - 1.0).abs() < 0.05, "disc area {area}");
        let g = 250.0; // Pa/m
        let mut at_zero = 0.0;
        for p0 in [0.0, 1.0e5] {
            let p = &mut sim.particles;
            for i in 0..p.len() {
                p.p[i] = p0 + g * (p.x[i] - 0.0512);
            }
            let f = sphfsi::forces::forces(&sim, &bodies)[0];
            let fx = f.solid_pressure[0];
            eprintln!(
                "{gradient}, P0 = {p0:e} Pa: own pressure force ({fx:.6e}, {:.2e}) N/m, pair sum ({:.4e}, {:.2e}), -G A = {:.6e}",
                f.solid_pressure[1],
                f.pressure[0],
                f.pressure[1],
                -g * area
            );
            if p0 == 0.0 {
                at_zero = fx;
                assert!((fx / (-g * area) - 1.0).abs() < 0.01, "{gradient}: Fx = {fx} against {}", -g * area);
                assert!(f.solid_pressure[1].abs() < 0.01 * g * area, "{gradient}: Fy = {}", f.solid_pressure[1]);
            } else if gradient == "difference" {
                assert!((fx - at_zero).abs() < 1e-9 * g * area, "the level moved Fx {at_zero} -> {fx}");
            }
        }
    }
}

/// A rigid cylinder with an elastic flag clamped into it (Turek–Hron's
/// arrangement), in water at rest with P = P0 + G (x − x_c): the cylinder's
/// surface integral, whose arc across the flag's root reads the flag's PPE
/// pressure, plus the flag's own pressure force is −G A of the outline (the
/// circle and the free flag; measured −0.19 %), and a level P0 of 1e5 Pa
/// does not move it (measured 3e-16 of P0 times the root's width): the
/// circle is closed and the flag's difference-form sum is level-free.
#[test]
fn cylinder_and_clamped_flag_feel_the_gradient_times_their_area() {
    let (dx, r, xc, yc) = (0.0025, 0.02, 0.0512, 0.0507);
    let src = format!(
        r#"
[materials.water]
density = 1000.0
viscosity = 1.0e-3
[materials.rubber]
density = 1000.0
shear_modulus = 1.0e5
bulk_modulus = 1.0e6
[particles]
dx = {dx}
h_over_dx = 1.2
[domain]
periodic_x = [0.0, 0.12]
periodic_y = [0.0, 0.1]
[[fluid]]
material = "water"
x = [0.0, 0.12]
y = [0.0, 0.045]
[[fluid]]
material = "water"
x = [0.0, 0.12]
y = [0.055, 0.1]
[[fluid]]
material = "water"
x = [0.0, 0.05]
y = [0.045, 0.055]
[[fluid]]
material = "water"
x = [0.095, 0.12]
y = [0.045, 0.055]
[[wall]]
name = "cylinder"
material = "water"
x = [0.025, 0.0775]
y = [0.025, 0.0775]
circle = [{xc}, {yc}, {r}]
[[solid]]
name = "flag"
material = "rubber"
x = [0.05, 0.095]
y = [0.045, 0.055]
clamp = [[0.05, 0.07, 0.045, 0.055]]
[solid_numerics]
formulation = "total-lagrangian"
[pressure]
solver = "cg"
gradient = "difference"
[time]
t_end = 1.0
[[force]]
name = "cylinder"
blocks = ["cylinder"]
[[force]]
name = "flag"
blocks = ["flag"]
"#
    );
    let c = sphfsi::case::parse(&src, "flag.toml").unwrap();
    let mut sim = Simulation::new(c, "flag.toml", &src).unwrap();
    let bodies = sphfsi::forces::body_blocks(&sim.case);
    let pieces = sphfsi::surface_pressure::body_samples(&sim.case, &bodies);
    let p = &sim.particles;
    let free_flag: f64 =
        (0..p.len()).filter(|&i| p.is_solid(i) && p.fixed[i] == 0).map(|i| p.mass[i] / p.rho0[i]).sum();
    // The free flag's particles start at x = 0.07; the circle's arc across the root sits at 0.0704–0.0707.
    let area = std::f64::consts::PI * r * r + free_flag;
    let g = 250.0; // Pa/m
    let mut at_zero = 0.0;
    for p0 in [0.0, 1.0e5] {
        let p = &mut sim.particles;
        for i in 0..p.len() {
            p.p[i] = p0 + g * (p.x[i] - xc);
        }
        let cyl = sphfsi::surface_pressure::surface_pressure(&sim, &pieces)[0];
        let flag = sphfsi::forces::forces(&sim, &bodies)[1].solid_pressure;
        let fx = cyl[0] + flag[0];
        eprintln!(
            "P0 = {p0:e} Pa: cylinder {:.6e}, flag {:.6e}, sum {fx:.6e} N/m (Fy {:.2e}), -G A = {:.6e}",
            cyl[0],
            flag[0],
            cyl[1] + flag[1],
            -g * area
        );
        if p0 == 0.0 {
            at_zero = fx;
            assert!((fx / (-g * area) - 1.0).abs() < 0.01, "Fx = {fx} against {}", -g * area);
        } else {
            let shift = (fx - at_zero) / (p0 * 0.01);
            eprintln!("the level moved Fx by {:.2e} of P0 times the root's width", shift);
            assert!(shift.abs() < 1e-9, "the level moved Fx {at_zero} -> {fx}");
        }
    }
}
