//! A simulation: the particles, the stepper, the clock, and the time-step rule.

use crate::case::model::{CgMethodSpec, EosSpec, SolverKind};
use crate::case::{self, CaseFile, build};
use crate::channel::SectionVolumes;
use crate::particles::{Kind, Particles};
use crate::step::{StepError, StepReport, StepSettings, Stepper};
use crate::timestep::{DtCoefficients, DtLimits};
use rayon::prelude::*;
use sphfsi_solvers::{
    CgMethod, CgSettings, ConjugateGradient, EosKind, EquationOfState, Jacobi, JacobiSettings, PressureSolver,
    WeaklyCompressible,
};

#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Case(#[from] case::CaseError),
    #[error("{file}: {source}")]
    Wall { file: String, source: build::WallNormalError },
    #[error("{file}: [pressure]: {message}")]
    Solver { file: String, message: String },
}

pub struct Simulation {
    pub case: CaseFile,
    /// The case file as read (checkpoints carry it and its hash).
    pub case_text: String,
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
    /// Multi-rate stepping: the cap on sub-steps per step (`u32::MAX`: none).
    pub multirate: Option<u32>,
    pub last: StepReport,
    /// ∫Q dt through each `[[section]]`, integrated every step (`channel.rs`).
    pub sections: SectionVolumes,
    /// The epoch of the defaults the run started with (`case::defaults`):
    /// this build's for a new run, the checkpoint's for a resumed one.
    pub defaults_epoch: u64,
    /// The keys a resumed run keeps at an older build's default (`case::defaults::describe`).
    pub kept_defaults: Vec<String>,
}

/// The solver a case asks for (or the CLI overrides). Fails only for a
/// weakly compressible step without a sound speed.
pub fn make_solver(case: &CaseFile, kind: SolverKind) -> Result<Box<dyn PressureSolver>, String> {
    Ok(match kind {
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
        SolverKind::Cg => {
            let c = case.pressure.cg;
            Box::new(ConjugateGradient::new(CgSettings {
                tolerance: c.tolerance,
                max_iterations: c.max_iterations,
                warm_start: c.warm_start,
                method: match c.method {
                    CgMethodSpec::Pcg => CgMethod::Pcg,
                    CgMethodSpec::FaerCg => CgMethod::FaerCg,
                    CgMethodSpec::Cholesky => CgMethod::Cholesky,
                    CgMethodSpec::CholeskyPcg => CgMethod::CholeskyPcg,
                    CgMethodSpec::AmgPcg => CgMethod::AmgPcg,
                },
                refactor_iterations: c.refactor_iterations,
            }))
        }
        SolverKind::Wcsph => {
            let w = case.pressure.wcsph;
            let kind = match w.eos {
                EosSpec::Linear => EosKind::Linear,
                EosSpec::Tait => EosKind::Tait { gamma: w.gamma.unwrap_or(7.0) },
            };
            let sound_speed = case::load::sound_speed(case)?;
            Box::new(WeaklyCompressible { eos: EquationOfState { sound_speed, kind, delta: w.delta.unwrap_or(0.1) } })
        }
    })
}

/// Half-width of the sections' tent filter: two fluid spacings.
pub fn section_band(case: &CaseFile) -> f64 {
    2.0 * case.particles.dx
}

fn max_speed(p: &Particles) -> f64 {
    // A maximum does not depend on the order it is taken in (max ignores NaN either way).
    p.u.par_iter().zip(&p.v).map(|(u, v)| u.hypot(*v)).reduce(|| 0.0, f64::max)
}

/// The weakly compressible step carries ρ: at t = 0 the fluid starts at the
/// density of its initial pressure (`[[fluid]] pressure`; a hydrostatic
/// column at rest, not one that first falls into its own compression).
/// `bench` does the same to a projection's checkpoint that it runs
/// weakly compressible.
pub fn density_of_initial_pressure(solver: &dyn PressureSolver, p: &mut Particles) {
    if let Some(e) = solver.equation_of_state() {
        for i in 0..p.len() {
            if p.is_fluid(i) {
                p.rho[i] = e.density(p.p[i], p.rho0[i]);
            }
        }
    }
}

/// A projection with a free surface under a body force g: √(2|g|H), the
/// speed of a fall through the fluid's extent H along g, as a floor of the
/// speed scale (0 otherwise). A column at rest under gravity starts at zero
/// speed; with the body-force limit alone (0.25 √(h/|g|), 2.5 ms at
/// Δx = 1 mm) its surface rows overshot and it blew up within 20 steps; at
/// the advective limit of this speed (0.4 ms) it stays at rest
/// (tests/free_surface.rs).
fn free_fall_speed(case: &CaseFile, p: &Particles, g: [f64; 2]) -> f64 {
    let gn = g[0].hypot(g[1]);
    if !case.pressure.free_surface || case.pressure.solver == SolverKind::Wcsph || gn == 0.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in (0..p.len()).filter(|&i| p.is_fluid(i)) {
        let s = (p.x[i] * g[0] + p.y[i] * g[1]) / gn;
        lo = lo.min(s);
        hi = hi.max(s);
    }
    if hi > lo { (2.0 * gn * (hi - lo)).sqrt() } else { 0.0 }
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
                near_buffers: s.near_buffers,
                velocity_correction: s.velocity_correction,
                form: match s.form {
                    crate::case::model::ShiftFormSpec::PerStep => crate::physics::shifting::ShiftForm::PerStep,
                    crate::case::model::ShiftFormSpec::Velocity => crate::physics::shifting::ShiftForm::Velocity,
                },
            }),
            sort_every: case.output.sort_every,
            beta_max: case.walls.beta_max,
            solid: crate::physics::solid_momentum::SolidNumerics {
                alpha: case.solid_numerics.alpha,
                beta: case.solid_numerics.beta,
                epsilon: case.solid_numerics.epsilon,
                n: case.solid_numerics.n,
                damping: case.solid_numerics.damping,
                gradient_correction: case.solid_numerics.gradient_correction,
                formulation: case.solid_numerics.formulation,
                tl_gradient: case.solid_numerics.tl_gradient,
            },
            open: build::open_boundaries(&case),
            density_relaxation: case.pressure.density_relaxation,
            difference_gradient: case.pressure.gradient == crate::case::model::GradientSpec::Difference,
            neighbour_skin: case.particles.neighbour_skin,
            multirate: case.time.multirate,
            symplectic_positions: case.time.position_update(case.pressure.free_surface)
                == crate::case::model::PositionUpdate::Symplectic,
            free_surface: case.pressure.free_surface.then_some(crate::physics::free_surface::FluidSurface {
                fraction: case.pressure.free_surface_fraction,
                renormalised_below: case.pressure.renormalised_below,
                hydrostatic_rows: case.pressure.hydrostatic_rows,
            }),
            extrapolated_walls: case.walls.pressure == crate::case::model::WallPressureSpec::Extrapolated,
            no_penetration: case.walls.keeps_out(case.pressure.free_surface),
            clamp_negative: case.pressure.clamp_negative,
        };
        let solver = make_solver(&case, case.pressure.solver)
            .map_err(|m| SetupError::Solver { file: file.to_string(), message: m })?;
        let mut particles = particles;
        density_of_initial_pressure(solver.as_ref(), &mut particles);
        let t = case.time;
        let inflow = settings.open.inlet.as_ref().map_or(0.0, |b| b.profile.max_speed());
        let speed_hint = t.max_speed.unwrap_or(0.0).max(max_speed(&particles)).max(inflow).max(free_fall_speed(
            &case,
            &particles,
            settings.body_force.at(0.0),
        ));
        let sections = SectionVolumes::new(case.section.iter().map(|s| s.x).collect(), section_band(&case), &particles);
        let sim = Simulation {
            stepper: Stepper::new(settings, solver),
            particles,
            t: 0.0,
            step: 0,
            dt_coefficients: DtCoefficients {
                viscous: t.viscous,
                cfl: t.cfl,
                force: t.force,
                elastic: t.elastic.unwrap_or(t.cfl),
            },
            fixed_dt: t.dt,
            speed_hint,
            pressure_iterations: 0,
            multirate: t.multirate.then(|| t.max_substeps.unwrap_or(u32::MAX)),
            last: StepReport::default(),
            sections,
            defaults_epoch: crate::case::defaults::EPOCH,
            kept_defaults: Vec::new(),
            case,
            case_text: src.to_string(),
        };
        if let Some(dt) = sim.fixed_dt {
            let lim = sim.limits();
            if dt > sim.rule(&lim) {
                return Err(case::load::dt_error(
                    file,
                    src,
                    format!("is {dt:e} s, above the stability limit {:.4e} s ({lim})", sim.rule(&lim)),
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
    pub fn set_solver(&mut self, kind: SolverKind) -> Result<(), String> {
        if self.multirate.is_some() && kind == SolverKind::Wcsph {
            return Err("the case sets [time] multirate = true, which needs a projection solver (jacobi or cg), \
                        not wcsph"
                .into());
        }
        self.stepper.solver = make_solver(&self.case, kind)?;
        if self.step == 0 {
            density_of_initial_pressure(self.stepper.solver.as_ref(), &mut self.particles);
        }
        Ok(())
    }

    /// The step the limits allow: the smallest of them, or with multi-rate
    /// stepping the fluid's own (at most `max_substeps` elastic steps).
    pub fn rule(&self, lim: &DtLimits) -> f64 {
        match self.multirate {
            Some(cap) if lim.elastic.is_finite() => lim.fluid().min(cap as f64 * lim.elastic),
            _ => lim.min(),
        }
    }

    /// The solids' sub-steps for a step of `dt` (1 single-rate).
    pub fn substeps(&self, dt: f64) -> u32 {
        let elastic = self.limits().elastic;
        if self.multirate.is_none() || !elastic.is_finite() {
            return 1;
        }
        // The last step before an output is shortened; rounding must not add a sub-step.
        ((dt / elastic) * (1.0 - 1e-12)).ceil().clamp(1.0, u32::MAX as f64) as u32
    }

    /// One line on multi-rate stepping for the CLI (None single-rate).
    pub fn multirate_summary(&self) -> Option<String> {
        self.multirate?;
        let dt = self.next_dt();
        Some(format!(
            "multi-rate: step {dt:.4e} s (the limits but the elastic one, at most {} elastic steps), {} solid sub-steps per step",
            self.case.time.max_substeps.map_or("any number of".to_string(), |c| c.to_string()),
            self.substeps(dt)
        ))
    }

    /// The stability limits at the current state.
    pub fn limits(&self) -> DtLimits {
        self.limits_at(max_speed(&self.particles).max(self.speed_hint))
    }

    /// The limits with the advective one taken at `speed` (m/s).
    fn limits_at(&self, speed: f64) -> DtLimits {
        let p = &self.particles;
        // Minima and maxima, the same in any order: taken in parallel.
        let h_min = p.h.par_iter().copied().reduce(|| f64::INFINITY, f64::min);
        let nu_max = (0..p.len())
            .into_par_iter()
            .filter(|&i| p.is_fluid(i))
            .map(|i| p.mu[i] / p.rho0[i])
            .reduce(|| 0.0, f64::max);
        let c0 = self.stepper.solver.equation_of_state().map(|e| e.sound_speed).unwrap_or(0.0);
        let mut lim =
            DtLimits::new(&self.dt_coefficients, h_min, nu_max, speed, self.stepper.settings.body_force.max_abs(), c0);
        // Elastic waves: Δt ≤ C_u h/c_p, c_p = ((K + 4G/3)/ρ0)^½ (P-wave speed), over the solid particles.
        let ce = self.dt_coefficients.elastic;
        let elastic = (0..p.len())
            .into_par_iter()
            .filter(|&i| p.is_solid(i))
            .map(|i| ce * p.h[i] / ((p.bulk[i] + 4.0 * p.shear[i] / 3.0) / p.rho0[i]).sqrt())
            .reduce(|| f64::INFINITY, f64::min);
        lim.elastic = elastic;
        lim
    }

    /// Stops a run whose step has collapsed: below `COLLAPSE` of the step
    /// the limits give at the case's speed scale (`speed_hint`: its
    /// `max_speed`, initial and inflow speeds). Such a run has a particle
    /// thrown at a speed far beyond the flow's and would otherwise creep on,
    /// finite, writing checkpoints of a broken state (measured: the seed's
    /// pulse at h = Δx went on at dt ≈ 1e-84 s).
    fn check_collapse(&self, dt: f64) -> Result<(), StepError> {
        const COLLAPSE: f64 = 1e-3;
        if self.fixed_dt.is_some() {
            return Ok(());
        }
        let reference = self.rule(&self.limits_at(self.speed_hint));
        if !(reference.is_finite() && dt < COLLAPSE * reference) {
            return Ok(());
        }
        let p = &self.particles;
        let speed = |i: usize| p.u[i].hypot(p.v[i]);
        let i = (0..p.len()).max_by(|&a, &b| speed(a).total_cmp(&speed(b))).unwrap_or(0);
        Err(StepError::TimeStepCollapsed {
            step: self.step,
            t: self.t,
            dt,
            reference,
            ratio: COLLAPSE,
            id: p.id.get(i).copied().unwrap_or(0),
            kind: if p.is_empty() { Kind::Fluid } else { p.kind_of(i) },
            speed: if p.is_empty() { 0.0 } else { speed(i) },
        })
    }

    /// The step the rule gives now.
    pub fn next_dt(&self) -> f64 {
        self.fixed_dt.unwrap_or_else(|| self.rule(&self.limits()))
    }

    /// One step of at most `dt_max`.
    pub fn step_once(&mut self, dt: f64) -> Result<StepReport, StepError> {
        // The shift is scaled when the solids' elastic waves, not the fluid, set the step.
        let shift_fraction = if self.particles.kind.contains(&(Kind::Solid as u32)) {
            let lim = self.limits();
            (self.rule(&lim) / lim.fluid()).min(1.0)
        } else {
            1.0
        };
        let substeps = self.substeps(dt);
        let r = self.stepper.advance(&mut self.particles, self.t, dt, shift_fraction, substeps, self.step)?;
        self.step += 1;
        self.t += dt;
        self.pressure_iterations += r.pressure.iterations as u64;
        self.last = r;
        self.sections.advance(&self.particles, dt);
        Ok(r)
    }

    /// Steps until `t_target`, in equal steps (at most the rule's) to land on it.
    pub fn advance_to(&mut self, t_target: f64, mut on_step: impl FnMut(&Simulation)) -> Result<(), StepError> {
        self.advance_until(t_target, |s| {
            on_step(s);
            true
        })
        .map(|_| ())
    }

    /// As [`Simulation::advance_to`], but `on_step` may stop early by returning
    /// false; returns whether `t_target` was reached.
    pub fn advance_until(
        &mut self,
        t_target: f64,
        mut on_step: impl FnMut(&Simulation) -> bool,
    ) -> Result<bool, StepError> {
        loop {
            let remaining = t_target - self.t;
            let dt = self.next_dt();
            if remaining <= 1e-9 * dt {
                return Ok(true);
            }
            self.check_collapse(dt)?;
            // Land on t_target in equal steps: the m = ⌈R/Δt⌉ steps left take
            // R/m each, so the steps before an output are no shorter than the
            // others. (Shortening only the last two, as before session 20,
            // raised the projection's pressure on them: Turek–Hron CFD1's drag
            // read 13 % high on those steps, and every output frame came
            // after one; `force_log.rs`.) A step within 1e-6 of Δt is Δt, so a
            // fixed step on its output cadence stays exact, and the last step
            // (up to 1e-6 longer than Δt) absorbs the round-off of t.
            let dt = if remaining <= dt * (1.0 + 1e-6) {
                remaining
            } else {
                let even = remaining / (remaining / (dt * (1.0 + 1e-6))).ceil();
                if even >= dt * (1.0 - 1e-6) { dt } else { even }
            };
            self.step_once(dt)?;
            if !on_step(self) {
                return Ok(false);
            }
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

    /// The closest pair of particles now, over the smaller of the two initial
    /// spacings √(m/ρ0): a clumping (tensile instability) and penetration
    /// gauge. Taken over the pairs of the last neighbour list, which holds
    /// every pair closer than the kernel support; ∞ before the first step.
    pub fn closest_pair(&self) -> f64 {
        let p = &self.particles;
        let nl = self.stepper.neighbour_list();
        if nl.len() != p.len() {
            return f64::INFINITY;
        }
        let d = &self.stepper.settings.domain;
        let mut best = f64::INFINITY;
        for a in 0..p.len() {
            let sa = (p.mass[a] / p.rho0[a]).sqrt();
            for &b in nl.neighbours(a) {
                let b = b as usize;
                let sb = (p.mass[b] / p.rho0[b]).sqrt();
                let r = d.min_image(0, p.x[a] - p.x[b]).hypot(d.min_image(1, p.y[a] - p.y[b]));
                best = best.min(r / sa.min(sb));
            }
        }
        best
    }
}
