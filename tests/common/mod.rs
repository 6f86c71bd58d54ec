//! Shared pieces of the validation tests: the Morris 1997 channel-flow cases
//! at a given resolution and their series solutions.
#![allow(dead_code)]

use sphfsi::Simulation;
use sphfsi::particles::Kind;

pub const L: f64 = 1.0e-3;
pub const NU: f64 = 1.0e-6;
pub const F: f64 = 1.0e-4;
/// Peak speed of both flows: F L²/(8ν) = V0 = 1.25e-5 m/s.
pub const V0: f64 = 1.25e-5;

/// Morris et al. 1997 start-up Poiseuille series (reference README §2, sign-corrected form).
pub fn poiseuille(y: f64, t: f64) -> f64 {
    let mut u = F / (2.0 * NU) * y * (L - y);
    for n in 0..2000 {
        let k = (2 * n + 1) as f64;
        let pi = std::f64::consts::PI;
        let term = 4.0 * F * L * L / (NU * pi.powi(3) * k.powi(3))
            * (k * pi * y / L).sin()
            * (-(k * k) * pi * pi * NU * t / (L * L)).exp();
        u -= term;
        if term.abs() < 1e-30 {
            break;
        }
    }
    u
}

/// Morris et al. 1997 start-up Couette series (plate y = L moves with V0).
pub fn couette(y: f64, t: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut u = V0 * y / L;
    for n in 1..20000 {
        let k = n as f64;
        let term = 2.0 * V0 / (k * pi)
            * if n % 2 == 0 { 1.0 } else { -1.0 }
            * (k * pi * y / L).sin()
            * (-(k * k) * pi * pi * NU * t / (L * L)).exp();
        u += term;
        if t > 0.0 && term.abs() < 1e-30 {
            break;
        }
    }
    u
}

/// The channel case text with `n` particles across L (Couette when `couette`).
pub fn channel_case(n: usize, couette: bool, extra: &str) -> String {
    let dx = L / n as f64;
    // Periodic length: at least 10 spacings (the minimum image needs 9h).
    let nx = (n / 2).max(10);
    let lx = nx as f64 * dx;
    let w = 3.0 * dx;
    let (force, top_velocity) = if couette { (0.0, V0) } else { (F, 0.0) };
    format!(
        r#"
[materials.water]
density = 1000.0
viscosity = 1.0e-3
[particles]
dx = {dx:e}
[domain]
periodic_x = [0.0, {lx:e}]
[[fluid]]
material = "water"
x = [0.0, {lx:e}]
y = [0.0, {L:e}]
[[wall]]
material = "water"
x = [0.0, {lx:e}]
y = [{ym:e}, 0.0]
[[wall]]
material = "water"
x = [0.0, {lx:e}]
y = [{L:e}, {yp:e}]
velocity = [{top_velocity:e}, 0.0]
[body_force]
x = {force:e}
[time]
t_end = 1.0
{extra}
"#,
        ym = -w,
        yp = L + w,
    )
}

/// The error a bad case gives, from parsing or from building it ("bad.toml");
/// panics when the case is accepted.
pub fn error_of(src: &str) -> String {
    match sphfsi::case::parse(src, "bad.toml") {
        Err(e) => e.to_string(),
        Ok(c) => match Simulation::new(c, "bad.toml", src) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("case was accepted:\n{src}"),
        },
    }
}

pub fn build(src: &str) -> Simulation {
    let case = sphfsi::case::parse(src, "<test case>").expect("valid case");
    Simulation::new(case, "<test case>", src).expect("builds")
}

/// L∞ error of the fluid's x-velocity against `exact(y, t)`, relative to V0,
/// and the largest |v|/V0 (should stay ~0 in a channel).
pub fn linf_error(sim: &Simulation, exact: impl Fn(f64, f64) -> f64) -> (f64, f64) {
    let p = &sim.particles;
    let mut e: f64 = 0.0;
    let mut vmax: f64 = 0.0;
    for i in 0..p.len() {
        if p.kind_of(i) == Kind::Fluid {
            e = e.max((p.u[i] - exact(p.y[i], sim.t)).abs());
            vmax = vmax.max(p.v[i].abs());
        }
    }
    (e / V0, vmax / V0)
}

/// Runs the channel flow at `n` across and returns the L∞ errors at the given
/// times τ = νt/L² (t = τ seconds here).
pub fn channel_errors(n: usize, couette_flow: bool, taus: &[f64], extra: &str) -> Vec<f64> {
    let mut sim = build(&channel_case(n, couette_flow, extra));
    let exact = if couette_flow { couette } else { poiseuille };
    taus.iter()
        .map(|&tau| {
            sim.advance_to(tau, |_| {}).expect("runs");
            let (e, v) = linf_error(&sim, exact);
            eprintln!(
                "n={n} {} tau={tau}: Linf/V0 = {e:.5}, max|v|/V0 = {v:.2e}, steps {}, mean iterations {:.1}",
                if couette_flow { "couette" } else { "poiseuille" },
                sim.step,
                sim.pressure_iterations as f64 / sim.step.max(1) as f64
            );
            e
        })
        .collect()
}

/// A water column `w` × `w` (m) at Δx = 1 mm at rest on a floor between two
/// side walls reaching to `outer` (6 mm thick: the literal values, so that
/// no sum moves a block's edge by an ulp), under gravity, free surface,
/// extrapolated walls, cg, fixed steps of 0.25 ms to 0.01 s; `walls` and
/// `pressure` are added under those tables.
pub fn water_tank(name: &str, (w, outer): (f64, f64), walls: &str, pressure: &str) -> String {
    format!(
        r#"
[case]
name = "{name}"
[materials.water]
density = 1000.0
viscosity = 1.0e-3
[particles]
dx = 1e-3
h_over_dx = 1.2
[body_force]
y = -9.81
[[fluid]]
material = "water"
x = [0.0, {w}]
y = [0.0, {w}]
[[wall]]
material = "water"
x = [-0.006, {outer}]
y = [-0.006, 0.0]
normal = [0.0, 1.0]
[[wall]]
material = "water"
x = [-0.006, 0.0]
y = [0.0, {outer}]
normal = [1.0, 0.0]
[[wall]]
material = "water"
x = [{w}, {outer}]
y = [0.0, {outer}]
normal = [-1.0, 0.0]
[walls]
pressure = "extrapolated"
{walls}
[time]
t_end = 0.01
dt = 2.5e-4
[pressure]
solver = "cg"
free_surface = true
{pressure}
"#
    )
}
