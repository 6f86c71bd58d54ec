//! Analytic solutions a case may declare (`[analytic] kind = ...`), for
//! validation and for `sphfsi compare`:
//!
//! - start-up Poiseuille and Couette flow (Morris, Fox & Zhu 1997; the series
//!   of the reference folder, §2), with the channel, force, viscosity and
//!   plate speed taken from the case itself;
//! - Taylor–Green decay of the maximum speed, exp(−8π²νt/L²) (§7).

use crate::particles::Kind;
use crate::sim::Simulation;
use serde::Deserialize;
use std::f64::consts::PI;

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum AnalyticKind {
    Poiseuille,
    Couette,
    TaylorGreen,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AnalyticSpec {
    pub kind: AnalyticKind,
}

/// Start-up Poiseuille: plates at y = 0 and y = l, force f per unit mass, viscosity ν.
pub fn poiseuille(y: f64, t: f64, l: f64, f: f64, nu: f64) -> f64 {
    let mut u = f / (2.0 * nu) * y * (l - y);
    for n in 0..5000 {
        let k = (2 * n + 1) as f64;
        let term = 4.0 * f * l * l / (nu * PI.powi(3) * k.powi(3))
            * (k * PI * y / l).sin()
            * (-(k * k) * PI * PI * nu * t / (l * l)).exp();
        u -= term;
        if term.abs() < 1e-300 || (t > 0.0 && term.abs() < 1e-18 * f * l * l / nu) {
            break;
        }
    }
    u
}

/// Start-up Couette: plate y = l moves with v0 from t = 0+, plate y = 0 fixed.
pub fn couette(y: f64, t: f64, l: f64, v0: f64, nu: f64) -> f64 {
    let mut u = v0 * y / l;
    for n in 1..200_000 {
        let k = n as f64;
        let term = 2.0 * v0 / (k * PI)
            * if n % 2 == 0 { 1.0 } else { -1.0 }
            * (k * PI * y / l).sin()
            * (-(k * k) * PI * PI * nu * t / (l * l)).exp();
        u += term;
        if t > 0.0 && term.abs() < 1e-18 * v0 {
            break;
        }
    }
    u
}

/// The error of a simulation against the analytic solution its case declares:
/// channels, L∞ of u over the fluid relative to the peak speed; Taylor–Green,
/// |max|u|/U0 − exp(bt)| / exp(bt) with U0 the initial maximum `u0`.
pub fn error(kind: AnalyticKind, sim: &Simulation, u0: f64) -> f64 {
    let case = &sim.case;
    let p = &sim.particles;
    let fluid = &case.fluid[0];
    let mat = &case.materials[&fluid.material];
    let nu = mat.viscosity / mat.density;
    match kind {
        AnalyticKind::Poiseuille | AnalyticKind::Couette => {
            let (y0, l) = (fluid.y[0], fluid.y[1] - fluid.y[0]);
            let f = sim.stepper.settings.body_force.x.at(sim.t);
            let v0 = case.wall.iter().map(|w| w.velocity[0]).fold(0.0, |a: f64, b| a.max(b.abs()));
            let (exact, peak): (Box<dyn Fn(f64) -> f64>, f64) = if kind == AnalyticKind::Poiseuille {
                (Box::new(move |y| poiseuille(y, sim.t, l, f, nu)), f * l * l / (8.0 * nu))
            } else {
                (Box::new(move |y| couette(y, sim.t, l, v0, nu)), v0)
            };
            let e = (0..p.len())
                .filter(|&i| p.kind_of(i) == Kind::Fluid)
                .map(|i| (p.u[i] - exact(p.y[i] - y0)).abs())
                .fold(0.0, f64::max);
            e / peak
        }
        AnalyticKind::TaylorGreen => {
            let l = case.domain.periodic_x.map(|r| r[1] - r[0]).unwrap_or(1.0);
            let decay = (-8.0 * PI * PI * nu * sim.t / (l * l)).exp();
            (sim.max_speed() / u0 / decay - 1.0).abs()
        }
    }
}
