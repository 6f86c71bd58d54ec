//! A simulation: the particles, the stepper, the clock, and the time-step rule.

use crate::case::{self, CaseFile, build, model::SolverKind};
use crate::particles::{Kind, Particles};
use crate::step::{StepError, StepReport, StepSettings, Stepper};
use crate::timestep::{DtCoefficients, DtLimits};
use sphfsi_solvers::{Jacobi, JacobiSettings, PressureSolver};

#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Case(#[from] case::CaseError),
    #[error("{file}: {source}")]
    Wall { file: String, source: build::WallNormalError },
}

pub struct Simulation {
    pub case: CaseFile,
    pub particles: Particles,
    pub stepper: Stepper,
    /// Simulated time (s).
    pub t: f64,
    /// Steps taken.
    pub step: u64,
    pub dt_coefficients: DtCoefficients,
    pub fixed_dt: Option<f64>,
    /// Speed floor for the advective limit (m/s): the case's `max_speed`, or the
    /// largest initial speed (walls included).
    pub speed_hint: f64,
    /// Sum of pressure iterations over all steps.
    pub pressure_iterations: u64,
    pub last: StepReport,
}

/// The solver a case asks for (or the CLI overrides).
pub fn make_solver(case: &CaseFile, kind: SolverKind) -> Box<dyn PressureSolver> {
    match kind {
        SolverKind::Jacobi => {
            let j = case.pressure.jacobi;
            Box::new(Jacobi::new(JacobiSettings {
                omega: j.omega,
                tolerance: j.tolerance,
                min_iterations: j.min_iterations,
                max_iterations: j.max_iterations,
                warm_start: j.warm_start,
            }))
        }
    }
}

fn max_speed(p: &Particles) -> f64 {
    p.u.iter().zip(&p.v).map(|(u, v)| u.hypot(*v)).fold(0.0, f64::max)
}

impl Simulation {
    /// Builds the simulation of a validated case; `file` and `src` locate errors.
    pub fn new(case: CaseFile, file: &str, src: &str) -> Result<Self, SetupError> {
        let particles =
            build::particles(&case).map_err(|source| SetupError::Wall { file: file.to_string(), source })?;
        let settings = StepSettings {
            domain: build::domain(&case),
            body_force: build::body_force(&case),
            shifting: case.shifting.map(|s| crate::physics::shifting::ShiftParams {
                coefficient: s.coefficient,
                clump_r: s.clump_r,
                clump_n: s.clump_n,
            }),
            sort_every: case.output.sort_every,
            beta_max: case.walls.beta_max,
        };
        let solver = make_solver(&case, case.pressure.solver);
        let t = case.time;
        let speed_hint = t.max_speed.unwrap_or(0.0).max(max_speed(&particles));
        let sim = Simulation {
            stepper: Stepper::new(settings, solver),
            particles,
            t: 0.0,
            step: 0,
            dt_coefficients: DtCoefficients { viscous: t.viscous, cfl: t.cfl, force: t.force },
            fixed_dt: t.dt,
            speed_hint,
            pressure_iterations: 0,
            last: StepReport::default(),
            case,
        };
        if let Some(dt) = sim.fixed_dt {
            let lim = sim.limits();
            if dt > lim.min() {
                return Err(case::load::dt_error(
                    file,
                    src,
                    format!("is {dt:e} s, above the stability limit {:.4e} s ({lim})", lim.min()),
                )
                .into());
            }
        }
        Ok(sim)
    }

    /// Loads, validates and builds a case file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, SetupError> {
        let file = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|source| case::CaseError::Io { file: file.clone(), source })?;
        let c = case::parse(&src, &file)?;
        Self::new(c, &file, &src)
    }

    /// Replaces the pressure solver (CLI `--pressure`).
    pub fn set_solver(&mut self, kind: SolverKind) {
        self.stepper.solver = make_solver(&self.case, kind);
    }

    /// The stability limits at the current state.
    pub fn limits(&self) -> DtLimits {
        let p = &self.particles;
        let h_min = p.h.iter().copied().fold(f64::INFINITY, f64::min);
        let nu_max = (0..p.len()).filter(|&i| p.is_fluid(i)).map(|i| p.mu[i] / p.rho0[i]).fold(0.0, f64::max);
        let speed = max_speed(p).max(self.speed_hint);
        DtLimits::new(&self.dt_coefficients, h_min, nu_max, speed, self.stepper.settings.body_force.max_abs())
    }

    /// The step the rule gives now.
    pub fn next_dt(&self) -> f64 {
        self.fixed_dt.unwrap_or_else(|| self.limits().min())
    }

    /// One step of at most `dt_max`.
    pub fn step_once(&mut self, dt: f64) -> Result<StepReport, StepError> {
        let r = self.stepper.advance(&mut self.particles, self.t, dt, self.step)?;
        self.step += 1;
        self.t += dt;
        self.pressure_iterations += r.pressure.iterations as u64;
        self.last = r;
        Ok(r)
    }

    /// Steps until `t_target`, shortening the last step to land on it.
    pub fn advance_to(&mut self, t_target: f64, mut on_step: impl FnMut(&Simulation)) -> Result<(), StepError> {
        loop {
            let remaining = t_target - self.t;
            let dt = self.next_dt();
            if remaining <= 1e-9 * dt {
                return Ok(());
            }
            // Avoid a tiny last step: split the last two evenly.
            let dt = if remaining <= dt {
                remaining
            } else if remaining < 2.0 * dt {
                0.5 * remaining
            } else {
                dt
            };
            self.step_once(dt)?;
            on_step(self);
        }
    }

    /// Total mass of the fluid (kg/m).
    pub fn fluid_mass(&self) -> f64 {
        self.particles.total_mass(Kind::Fluid)
    }

    /// Largest |ρ/ρ0 − 1| over the fluid.
    pub fn density_error(&self) -> f64 {
        let p = &self.particles;
        (0..p.len()).filter(|&i| p.is_fluid(i)).map(|i| (p.rho[i] / p.rho0[i] - 1.0).abs()).fold(0.0, f64::max)
    }

    pub fn max_speed(&self) -> f64 {
        max_speed(&self.particles)
    }
}
