//! One time step of the projection scheme (seed section IV, DESIGN.md "One
//! time step"): neighbours → prediction (eqs. 17–19) → provisional density
//! (eq. 20) → pressure (eqs. 23–24, pluggable) → correction (eqs. 25–27) →
//! shifting. Each phase is a `tracing` span.

// The per-particle updates below touch several arrays at one index: index loops read best.
#![allow(clippy::needless_range_loop)]

use crate::boundary::open::OpenBoundaries;
use crate::boundary::{periodic, walls};
use crate::kernel;
use crate::multirate::{self, SubSteps};
use crate::neighbours::{Domain, NeighbourError, NeighbourList, NeighbourSearch, RowOrder};
use crate::pairs::{Pairs, gather, gather_unless, gather2};
use crate::par;
use crate::particles::{Kind, Particles};
use crate::physics::body_force::BodyForce;
use crate::physics::free_surface::FluidSurface;
use crate::physics::solid_momentum::{self, Formulation, SolidNumerics, TlGradient};
use crate::physics::{
    Ctx, continuity, density_diffusion, density_relaxation, elastic_stress, free_surface, fsi, pockets, poisson,
    pressure_gradient, shifting, total_lagrangian, viscous,
};
use crate::verlet::VerletList;
use sphfsi_solvers::{PoissonOperator, PressureProblem, PressureSolver, SolveError, SolveStats};

/// Physics settings that the step needs.
#[derive(Clone, Debug, PartialEq)]
pub struct StepSettings {
    pub domain: Domain,
    pub body_force: BodyForce,
    /// Particle shifting (None: off).
    pub shifting: Option<shifting::ShiftParams>,
    /// Re-sort particles in Morton order every this many steps (0: never).
    pub sort_every: u64,
    /// Cap β_max of the ghost-velocity factor (eq. 29).
    pub beta_max: f64,
    /// Artificial viscosity, artificial stress and damping of elastic solids.
    pub solid: SolidNumerics,
    /// Inlet and outlet buffers (`boundary::open`); empty when the case has none.
    pub open: OpenBoundaries,
    /// α of the projection's density relaxation (`physics::density_relaxation`).
    pub density_relaxation: f64,
    /// Fluid particles' pressure gradient by the difference form
    /// (`pressure_gradient`) instead of seed eq. 25.
    pub difference_gradient: bool,
    /// Skin of the neighbour list as a fraction of the support (`verlet`; 0: off).
    pub neighbour_skin: f64,
    /// Positions by symplectic Euler, x^{n+1} = xⁿ + Δt u^{n+1}, instead of
    /// seed eq. 27's central difference (`[time] positions`).
    pub symplectic_positions: bool,
    /// Multi-rate stepping of total-Lagrangian solids (`multirate`): the step
    /// is the fluid's (solids alone: `max_substeps` elastic steps), the
    /// solids take `substeps` sub-steps of it.
    pub multirate: bool,
    /// Free surfaces in the fluid (`physics::free_surface`): the thresholds of
    /// θ/θ0 and the hydrostatic rows (None: none).
    pub free_surface: Option<FluidSurface>,
    /// Rigid walls' PPE rows extrapolate the fluid's pressure with the body
    /// force (`boundary::walls`, `[walls] pressure = "extrapolated"`) instead
    /// of being rows of the fluid's own equation.
    pub extrapolated_walls: bool,
    /// Fluid particles behind a wall's surface line are put back on it (`walls::keep_out`).
    pub no_penetration: bool,
    /// The pressure of fluid and walls clipped at zero after each solve or
    /// equation of state (`[pressure] clamp_negative`).
    pub clamp_negative: bool,
}

/// Per-step scratch arrays (rebuilt each step; not state).
#[derive(Default)]
pub struct Scratch {
    /// The re-sort's permutation and its scratch (kept: a re-sort then
    /// allocates and frees nothing of the particles' size; `Particles::permute_with`).
    perm: Vec<u32>,
    sort_f: Vec<f64>,
    sort_u: Vec<u32>,
    u_t: Vec<f64>,
    v_t: Vec<f64>,
    rho_t: Vec<f64>,
    acc: Vec<[f64; 2]>,
    drho: Vec<f64>,
    diffusion: Vec<f64>,
    rho_base: Vec<f64>,
    art: Vec<[f64; 3]>,
    sound: Vec<f64>,
    sdot: Vec<[f64; 3]>,
    lmat: Vec<[f64; 4]>,
    coeff: Vec<f64>,
    rhs: Vec<f64>,
    dirichlet: Vec<bool>,
    /// Coupled solids: on a traction-free face (P = 0 rows).
    free: Vec<bool>,
    /// The dry walls of `free_surface::mark`.
    dry: Vec<bool>,
    /// Fluid rows that take the renormalised gradient (`free_surface::mark`).
    near: Vec<bool>,
    pockets: pockets::Pockets,
    /// The pressure before the solve (its warm start), for a second solve.
    p_start: Vec<f64>,
    u_hat: Vec<[f64; 2]>,
    shift: Vec<[f64; 4]>,
    /// Total-Lagrangian solids: B, F, the first Piola–Kirchhoff and the Cauchy stress.
    bmat: Vec<[f64; 4]>,
    defgrad: Vec<[f64; 4]>,
    pk1: Vec<[f64; 4]>,
    cauchy: Vec<[f64; 4]>,
    acc0: Vec<[f64; 2]>,
    /// Coupled solids: current surface normals.
    normals: Vec<[f64; 2]>,
    /// Quadratic total-Lagrangian gradient: R_a per particle, [g_ab, g_ba] per reference pair.
    qrows: Vec<[f64; 10]>,
    qweights: Vec<[f64; 4]>,
    /// The PPE's row weights (`poisson::row_weights`).
    weight: Vec<f64>,
    /// Volume fractions θ (density relaxation).
    theta: Vec<f64>,
    /// A fluid-shaped inlet's row shape at tⁿ (`OpenBoundaries::inlet_shape`).
    inlet_shape: Vec<f64>,
    /// The buffers' row sums (`OpenBoundaries::inlet_shape`, `impose`).
    open_rows: crate::boundary::open::RowSums,
    /// The open boundaries' particle recycling (`OpenBoundaries::update_particles`).
    recycling: crate::boundary::open::Recycling,
    /// Multi-rate: the accelerations held over the solids' sub-steps.
    held: Vec<[f64; 2]>,
    /// Per-particle factors of the pair terms, hoisted out of the pair loops:
    /// m/ρ of the continuity base densities (in the weakly compressible step
    /// the carried ρⁿ, which the density diffusion takes too), P/ρ̃² (eq. 25)
    /// and m/ρ0 (shifting).
    vol_base: Vec<f64>,
    pr2: Vec<f64>,
    vol0: Vec<f64>,
    /// The weakly compressible step with extrapolated walls: the pressures, the walls' extrapolated.
    wall_p: Vec<f64>,
    /// Per particle: the no-penetration correction [δx, δy, δu, δv].
    keep_out: Vec<[f64; 4]>,
}

/// The reference-configuration neighbours of total-Lagrangian solids, on
/// (x0, y0). Rebuilt after every re-sort (the indices follow the particle
/// order) and after a restore; derived data, not state.
#[derive(Default)]
struct Reference {
    search: NeighbourSearch,
    nl: NeighbourList,
    pairs: Pairs,
    valid: bool,
    /// Counts the rebuilds (`multirate::Reference::generation`).
    generation: u64,
    /// The solids' indices and reference positions X, h: the search runs over
    /// the solids alone (`compact`, then spread to the full-length `nl`).
    solids: Vec<u32>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    hs: Vec<f64>,
    compact: NeighbourList,
}

/// What one step reports.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepReport {
    pub dt: f64,
    pub pressure: SolveStats,
    pub pairs: usize,
    /// Sealed pockets of the PPE held at P = 0 in this step (physics/pockets.rs).
    pub pockets: u32,
    /// The lowest particle id among the rows they held.
    pub pinned: Option<u32>,
}

#[derive(Debug, thiserror::Error)]
pub enum StepError {
    #[error("step {step} (t = {t:.6e} s), phase `{phase}`: {field} of particle id {id} (kind {kind:?}) is non-finite")]
    NonFinite { step: u64, t: f64, phase: &'static str, field: &'static str, id: u32, kind: Kind },
    #[error("step {step}, phase `neighbours`: {source}")]
    Neighbours { step: u64, source: NeighbourError },
    #[error("step {step}, phase `pressure`: {source}")]
    Pressure { step: u64, source: SolveError },
    #[error(
        "step {step} (t = {t:.6e} s), phase `pressure`: the {solver} solve did not converge and left a residual of \
         {residual:.3e} times the right-hand side's norm after {iterations} iterations, worse than P = 0 would; \
         the pressure problem is singular or ill-posed here (a body of fluid sealed off from every free surface, \
         outlet and Dirichlet row that the pocket search did not find?)"
    )]
    PressureDiverged { step: u64, t: f64, solver: &'static str, iterations: u32, residual: f64 },
    #[error(
        "step {step} (t = {t:.6e} s), phase `time step`: the step collapsed to {dt:.3e} s, below {ratio:e} of the \
         {reference:.3e} s the case's speed scale gives; particle id {id} (kind {kind:?}) moves at {speed:.3e} m/s. \
         The run is unstable"
    )]
    TimeStepCollapsed { step: u64, t: f64, dt: f64, reference: f64, ratio: f64, id: u32, kind: Kind, speed: f64 },
}

/// The engine state that persists across steps, minus the particles.
pub struct Stepper {
    pub settings: StepSettings,
    pub solver: Box<dyn PressureSolver>,
    search: NeighbourSearch,
    /// The per-step list, with the skin of `settings.neighbour_skin` (verlet.rs).
    pub verlet: VerletList,
    nl: NeighbourList,
    pairs: Pairs,
    reference: Reference,
    s: Scratch,
    substeps: SubSteps,
}

fn check_finite(
    step: u64,
    t: f64,
    phase: &'static str,
    p: &Particles,
    fields: &[(&'static str, &[f64])],
) -> Result<(), StepError> {
    for (name, v) in fields {
        // The first such particle, whatever the thread count.
        if let Some(i) = crate::par::first_where(v.len(), |i| !v[i].is_finite()) {
            return Err(StepError::NonFinite { step, t, phase, field: name, id: p.id[i], kind: p.kind_of(i) });
        }
    }
    Ok(())
}

impl Stepper {
    /// The current surface normals of coupled solids from the last step
    /// (empty before the first, or without coupling).
    pub fn solid_normals(&self) -> &[[f64; 2]] {
        &self.s.normals
    }

    pub fn new(settings: StepSettings, solver: Box<dyn PressureSolver>) -> Self {
        Stepper {
            verlet: VerletList::new(settings.neighbour_skin),
            settings,
            solver,
            search: NeighbourSearch::new(),
            nl: NeighbourList::default(),
            pairs: Pairs::default(),
            reference: Reference::default(),
            s: Scratch::default(),
            substeps: SubSteps::default(),
        }
    }

    /// The neighbour list of the last step (positions at its start).
    pub fn neighbour_list(&self) -> &NeighbourList {
        &self.nl
    }

    /// Advances `p` from t to t + dt. `step` is the index of this step.
    /// `shift_fraction` (≤ 1) scales the shift: the elastic limit over the
    /// fluid's own when the former binds (`shifting`), else 1. With
    /// `settings.multirate`, total-Lagrangian solids take `substeps` sub-steps.
    pub fn advance(
        &mut self,
        p: &mut Particles,
        t: f64,
        dt: f64,
        shift_fraction: f64,
        substeps: u32,
        step: u64,
    ) -> Result<StepReport, StepError> {
        let domain = self.settings.domain;
        let se = self.settings.sort_every;
        let sort_step = se > 0 && step % se == 0;

        // 0. Open boundaries: kinds at the buffer edges; particles enter and
        //    leave on re-sort steps (every step without sorting); buffer velocities at tⁿ.
        let open = &self.settings.open;
        if !open.is_empty() {
            let _g = tracing::info_span!("open_boundaries").entered();
            open.classify(p);
            if (sort_step || se == 0) && open.update_particles(p, t, &mut self.s.recycling) {
                self.reference.valid = false;
                self.verlet.invalidate();
            }
            let s = &mut self.s;
            open.inlet_shape(p, &mut s.open_rows, &mut s.inlet_shape);
            open.impose(p, t, &s.inlet_shape, &mut s.open_rows);
        }
        let n = p.len();

        // 1. Neighbours on xⁿ (one search per step, DESIGN.md on eq. 27).
        let given;
        {
            let _g = tracing::info_span!("neighbours").entered();
            periodic::wrap_positions(&domain, &mut p.x, &mut p.y);
            if sort_step {
                let s = &mut self.s;
                self.search
                    .morton_permutation_into(&p.x, &p.y, &p.h, kernel::SUPPORT, &domain, &mut s.perm)
                    .map_err(|source| StepError::Neighbours { step, source })?;
                p.permute_with(&s.perm, &mut s.sort_f, &mut s.sort_u);
                self.reference.valid = false;
                self.verlet.invalidate();
            }
            // A solver that assembles wants ascending rows; every other pass
            // sums a row in whatever order it has, so the search may skip the sort.
            self.verlet.order_rows =
                if self.solver.wants_ascending_rows() { RowOrder::Ascending } else { RowOrder::Gather };
            // In the gather's order the search also hands on the r² it formed
            // (into the pair cache's arrays), which the pair geometry then
            // takes instead of a pass of its own (`Pairs::compute_given`).
            given = self
                .verlet
                .build_with_geometry(
                    &p.x,
                    &p.y,
                    &p.h,
                    kernel::SUPPORT,
                    &domain,
                    &mut self.nl,
                    self.pairs.search_buffers(),
                )
                .map_err(|source| StepError::Neighbours { step, source })?;
        }
        {
            let _g = tracing::info_span!("pair_geometry").entered();
            self.pairs.compute_given(&self.nl, &p.x, &p.y, &p.h, &domain, given);
            self.pairs.mark_plain(&self.nl, p);
        }
        let tl =
            self.settings.solid.formulation == Formulation::TotalLagrangian && p.kind.contains(&(Kind::Solid as u32));
        // Fluid–structure coupling (fsi.rs): total-Lagrangian solids with fluid.
        let coupled = tl && p.kind.contains(&(Kind::Fluid as u32));
        if tl && (!self.reference.valid || self.reference.nl.len() != n) {
            let _g = tracing::info_span!("neighbours").entered();
            let r = &mut self.reference;
            // Only solid–solid pairs of one body are read from this list
            // (`same_body`). A search over every particle's X also met the
            // inlet's recycled fluid, whose X is its entry point, shared by
            // thousands: FSI3 at t = 3.4 s spent 0.87 s and 6.9 GB in it.
            r.solids.clear();
            r.solids.extend((0..n).filter(|&i| p.is_solid(i)).map(|i| i as u32));
            for (v, src) in [(&mut r.xs, &p.x0), (&mut r.ys, &p.y0), (&mut r.hs, &p.h)] {
                v.clear();
                v.extend(r.solids.iter().map(|&i| src[i as usize]));
            }
            r.search
                .build(&r.xs, &r.ys, &r.hs, kernel::SUPPORT, &domain, &mut r.compact)
                .map_err(|source| StepError::Neighbours { step, source })?;
            spread_rows(&r.compact, &r.solids, n, &mut r.nl);
            r.pairs.compute(&r.nl, &p.x0, &p.y0, &p.h, &domain);
            self.s.bmat.resize(n, [1.0, 0.0, 0.0, 1.0]);
            let c0 = Ctx { p, nl: &r.nl, pairs: &r.pairs };
            gather(&r.nl, &mut self.s.bmat, |a, row| total_lagrangian::correction_matrix(&c0, a, row));
            if self.settings.solid.tl_gradient == TlGradient::Quadratic {
                self.s.qrows.resize(n, [0.0; 10]);
                gather(&r.nl, &mut self.s.qrows, |a, row| total_lagrangian::quadratic_rows(&c0, a, row));
                total_lagrangian::quadratic_weights(&c0, &self.s.qrows, &mut self.s.qweights);
            }
            r.valid = true;
            r.generation += 1;
        }
        let s = &mut self.s;
        s.u_t.resize(n, 0.0);
        s.v_t.resize(n, 0.0);
        s.rho_t.resize(n, 0.0);
        s.acc.resize(n, [0.0; 2]);
        s.drho.resize(n, 0.0);
        s.rhs.resize(n, 0.0);
        s.dirichlet.resize(n, false);
        s.u_hat.resize(n, [0.0; 2]);

        // 2. Prediction: viscous term (eq. 17, ghost velocities eq. 29) for the
        //    fluid, the divergence of the deviatoric stress with artificial
        //    viscosity and stress (eq. 15) for solids, and the body force;
        //    provisional velocity (eq. 18). Walls and clamped solids keep their
        //    prescribed velocity.
        let has_solid = p.kind.contains(&(Kind::Solid as u32));
        // Multi-rate stepping of the total-Lagrangian solids, coupled or alone (multirate.rs).
        let mr = tl && self.settings.multirate;
        {
            let _g = tracing::info_span!("prediction").entered();
            let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
            let beta_max = self.settings.beta_max;
            let num = self.settings.solid;
            if has_solid {
                s.lmat.resize(n, [1.0, 0.0, 0.0, 1.0]);
                let kgc = num.gradient_correction && !tl;
                gather(&self.nl, &mut s.lmat, |a, row| elastic_stress::correction_matrix(&c, kgc, a, row));
                s.art.resize(n, [0.0; 3]);
                s.sound.resize(n, 0.0);
                for i in 0..n {
                    if p.is_solid(i) {
                        let sigma = [p.sxx[i] - p.p[i], p.sxy[i], p.syy[i] - p.p[i]];
                        if !tl {
                            s.art[i] = solid_momentum::artificial_stress(num.epsilon, sigma, p.rho[i]);
                        }
                        s.sound[i] = p.solid_sound_speed(i);
                    }
                }
            }
            if tl {
                // Elastic force on the reference configuration (total_lagrangian.rs).
                let r = &self.reference;
                let c0 = Ctx { p, nl: &r.nl, pairs: &r.pairs };
                s.defgrad.resize(n, [1.0, 0.0, 0.0, 1.0]);
                s.pk1.resize(n, [0.0; 4]);
                s.cauchy.resize(n, [0.0; 4]);
                s.acc0.resize(n, [0.0; 2]);
                let (bmat, qw) = (&s.bmat, &s.qweights);
                let quadratic = num.tl_gradient == TlGradient::Quadratic;
                gather(&r.nl, &mut s.defgrad, |a, row| {
                    if quadratic {
                        total_lagrangian::deformation_gradient(&c0, &domain, |k| [qw[k][0], qw[k][1]], a, row)
                    } else {
                        let g = |k| total_lagrangian::kernel_corrected_weight(&c0, &bmat[a], a, k);
                        total_lagrangian::deformation_gradient(&c0, &domain, g, a, row)
                    }
                });
                for i in 0..n {
                    if p.is_solid(i) {
                        let lambda = p.bulk[i] - 2.0 * p.shear[i] / 3.0;
                        (s.pk1[i], s.cauchy[i]) = total_lagrangian::stvk(s.defgrad[i], lambda, p.shear[i]);
                    }
                }
                let pk1 = &s.pk1;
                if !mr {
                    // Multi-rate: the sub-steps take the elastic force.
                    gather(&r.nl, &mut s.acc0, |a, row| {
                        if quadratic {
                            total_lagrangian::acceleration_quadratic(&c0, pk1, qw, a, row)
                        } else {
                            total_lagrangian::acceleration(&c0, pk1, bmat, a, row)
                        }
                    });
                }
                if coupled {
                    // Current surface normals (Nanson), for the no-slip condition.
                    s.normals.resize(n, [0.0; 2]);
                    for i in 0..n {
                        s.normals[i] = if p.is_solid(i) {
                            fsi::current_normal(s.defgrad[i], [p.wall_nx[i], p.wall_ny[i]])
                        } else {
                            [0.0; 2]
                        };
                    }
                }
            }
            let (art, sound, lmat) = (&s.art, &s.sound, &s.lmat);
            let normals = if coupled { Some(&s.normals[..]) } else { None };
            // Multi-rate: a coupled solid's own forces are taken in its sub-steps.
            gather(&self.nl, &mut s.acc, |a, row| {
                if c.p.is_solid(a) && tl {
                    let mut acc = if mr {
                        [0.0, 0.0]
                    } else {
                        solid_momentum::viscous_acceleration(&c, &num, sound, a, row.clone())
                    };
                    if let Some(normals) = normals {
                        let f = fsi::viscous_on_solid(&c, normals, beta_max, a, row);
                        acc = [acc[0] + f[0], acc[1] + f[1]];
                    }
                    acc
                } else if c.p.is_solid(a) {
                    solid_momentum::acceleration(&c, &num, lmat, art, sound, a, row)
                } else {
                    viscous::acceleration(&c, beta_max, normals, a, row)
                }
            });
            if tl && !mr {
                for i in 0..n {
                    if p.is_solid(i) {
                        s.acc[i][0] += s.acc0[i][0];
                        s.acc[i][1] += s.acc0[i][1];
                    }
                }
            }
            let g = self.settings.body_force.at(t);
            let open = &self.settings.open;
            // Extrapolated walls in the projection (not the weakly compressible step).
            let projection_walls = self.settings.extrapolated_walls && self.solver.equation_of_state().is_none();
            let (acc, shape) = (&s.acc, &s.inlet_shape);
            par::for_each_block2(&mut s.u_t, &mut s.v_t, |i0, us, vs| {
                for ((i, u_t), v_t) in (i0..).zip(us.iter_mut()).zip(vs.iter_mut()) {
                    (*u_t, *v_t) = if p.fixed[i] != 0 {
                        (0.0, 0.0)
                    } else if p.is_fluid(i) || p.is_solid(i) {
                        (p.u[i] + dt * (acc[i][0] + g[0]), p.v[i] + dt * (acc[i][1] + g[1]))
                    } else if p.kind[i] == Kind::Inlet as u32 {
                        // The inlet's prescribed velocity at t^{n+1} (eq. 30 and its profile).
                        let [u, v] = open.inlet_velocity(p, i, t + dt, shape);
                        (u, v)
                    } else if projection_walls && p.kind[i] == Kind::Wall as u32 {
                        // Extrapolated walls: provisional as if fluid at rest relative to the wall
                        // (boundary::walls); the correction gives them back their own velocity.
                        (p.u[i] + dt * g[0], p.v[i] + dt * g[1])
                    } else {
                        (p.u[i], p.v[i])
                    };
                }
            });
            check_finite(step, t, "prediction", p, &[("provisional u", &s.u_t), ("provisional v", &s.v_t)])?;
        }
        if mr {
            // The solids' sub-steps with the fluid's forces held (multirate.rs).
            let _g = tracing::info_span!("solid_substeps").entered();
            let g = self.settings.body_force.at(t);
            s.held.clear();
            s.held.extend(s.acc.iter().map(|a| [a[0] + g[0], a[1] + g[1]]));
            let r = &self.reference;
            let reference = multirate::Reference {
                nl: &r.nl,
                pairs: &r.pairs,
                bmat: &s.bmat,
                qweights: &s.qweights,
                gradient: self.settings.solid.tl_gradient,
                generation: r.generation,
            };
            let num = self.settings.solid;
            self.substeps.predict(
                p,
                &self.nl,
                &self.pairs,
                &reference,
                &domain,
                &num,
                &s.sound,
                &s.held,
                (dt, substeps, coupled, self.settings.difference_gradient),
                &mut s.u_t,
                &mut s.v_t,
            );
            check_finite(step, t, "solid sub-steps", p, &[("provisional u", &s.u_t), ("provisional v", &s.v_t)])?;
        }
        let share = if mr { self.substeps.share } else { 1.0 };

        // 3. Provisional density from continuity with ũ (eq. 20); x̃ (eq. 19) is
        //    only this predictor, evaluated on the neighbours of xⁿ. Projection:
        //    from ρ0 (the step starts uncompressed). Weakly compressible: from the
        //    carried ρⁿ, plus δ-SPH density diffusion.
        //    Solids always carry their density (equation-of-state pressure).
        let eos = self.solver.equation_of_state();
        // Traction-free faces of coupled solids and the fluid's free surface
        // (physics/free_surface.rs), on xⁿ: Dirichlet rows P = 0 of the projection.
        let fluid_surface = if eos.is_none() { self.settings.free_surface } else { None };
        let g_now = self.settings.body_force.at(t);
        if eos.is_none() && (coupled || fluid_surface.is_some()) {
            let _g = tracing::info_span!("free_surface").entered();
            s.free.resize(n, false);
            let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
            free_surface::mark(&c, coupled, fluid_surface, g_now, &mut s.dry, (&mut s.free, &mut s.near));
        }
        {
            let _g = tracing::info_span!("continuity").entered();
            s.rho_base.resize(n, 0.0);
            par::for_each_block(&mut s.rho_base, |i0, bases| {
                for (i, base) in (i0..).zip(bases.iter_mut()) {
                    // Coupled solids join the projection as the fluid does (fsi.rs).
                    let carried = eos.is_some() || (p.is_solid(i) && !coupled);
                    *base = if carried { p.rho[i] } else { p.rho0[i] };
                }
            });
            let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
            let alpha = self.settings.density_relaxation;
            if eos.is_none()
                && alpha > 0.0
                && let Some(f) = (0..n).find(|&i| p.is_fluid(i))
            {
                // Fluid particles only: buffers and walls have truncated or prescribed neighbourhoods.
                s.theta.resize(n, 0.0);
                gather(&self.nl, &mut s.theta, |a, row| density_relaxation::volume_fraction(&c, a, row));
                let theta0 = density_relaxation::lattice_volume_fraction((p.mass[f] / p.rho0[f]).sqrt(), p.h[f]);
                for i in 0..n {
                    if p.is_fluid(i) {
                        s.rho_base[i] = density_relaxation::base_density(p.rho0[i], alpha, s.theta[i], theta0);
                    }
                }
            }
            let (u_t, v_t) = (&s.u_t, &s.v_t);
            let base = &s.rho_base;
            continuity::volumes(&p.mass, base, &mut s.vol_base);
            let vol = &s.vol_base;
            s.diffusion.resize(n, 0.0);
            match eos {
                // The weakly compressible step carries ρ (the base is ρ itself,
                // and its volumes m/ρ): continuity and the δ-SPH diffusion in one pass.
                Some(e) => gather2(&self.nl, &mut s.drho, &mut s.diffusion, |a, row| {
                    density_diffusion::rate_with_continuity(&c, (base, vol), (u_t, v_t), e.delta, e.sound_speed, a, row)
                }),
                None => {
                    gather(&self.nl, &mut s.drho, |a, row| continuity::density_rate(&c, base, vol, (u_t, v_t), a, row));
                    s.diffusion.fill(0.0);
                }
            }
            let (drho, diffusion) = (&s.drho, &s.diffusion);
            par::for_each_block(&mut s.rho_t, |i0, rs| {
                for (i, r) in (i0..).zip(rs.iter_mut()) {
                    *r = base[i] + dt * (drho[i] + diffusion[i]);
                }
            });
            if tl && !coupled {
                // A total-Lagrangian solid alone: ρ = ρ0/J with J = det F (of xⁿ).
                for i in 0..n {
                    if p.is_solid(i) {
                        let f = s.defgrad[i];
                        s.rho_t[i] = p.rho0[i] / (f[0] * f[3] - f[1] * f[2]);
                    }
                }
            }
            check_finite(step, t, "continuity", p, &[("provisional density", &s.rho_t)])?;
        }

        // 4. Pressure: eqs. 23–24 behind the solver trait, or the equation of state.
        let stats = if let Some(e) = eos {
            let _g = tracing::info_span!("pressure").entered();
            let clamp = self.settings.clamp_negative;
            let (kind, rho0, rho_t) = (&p.kind, &p.rho0, &s.rho_t);
            par::for_each_block(&mut p.p, |i0, ps| {
                for (i, pi) in (i0..).zip(ps.iter_mut()) {
                    *pi = if kind[i] == Kind::Outlet as u32 { 0.0 } else { e.pressure(rho_t[i], rho0[i]) };
                    if clamp && kind[i] != Kind::Solid as u32 {
                        *pi = pi.max(0.0);
                    }
                }
            });
            if self.settings.extrapolated_walls {
                // The walls' pressure from the fluid's (walls::extrapolated_pressure).
                let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
                let (wall, rho_t) = (Kind::Wall as u32, &s.rho_t);
                s.wall_p.resize(n, 0.0);
                gather(&self.nl, &mut s.wall_p, |a, row| {
                    if c.p.kind[a] == wall {
                        walls::extrapolated_pressure(&c, &c.p.p, rho_t, g_now, a, row).max(if clamp {
                            0.0
                        } else {
                            f64::NEG_INFINITY
                        })
                    } else {
                        c.p.p[a]
                    }
                });
                p.p.copy_from_slice(&s.wall_p);
            }
            check_finite(step, t, "pressure", p, &[("pressure", &p.p)])?;
            SolveStats { iterations: 0, relative_residual: 0.0, converged: true }
        } else {
            let _g = tracing::info_span!("pressure").entered();
            let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
            s.coeff.resize(self.nl.indices.len(), 0.0);
            let nl = &self.nl;
            let rho_t = &s.rho_t;
            let extrapolated = self.settings.extrapolated_walls;
            let dry = fluid_surface.is_some().then_some(&s.free[..]);
            // The coefficient array row by row, in parallel.
            crate::pairs::gather_entries(nl, &mut s.coeff, |a, row, out| {
                poisson::coefficients(&c, coupled, share, &c.p.mass, rho_t, a, row.clone(), out);
                if extrapolated && c.p.kind[a] == Kind::Wall as u32 {
                    walls::extrapolation_coefficients(c.p, &nl.indices[row.clone()], out);
                }
                if let Some(dry) = dry {
                    // Dry walls are void to the fluid's equation, as the space above its surface is.
                    free_surface::drop_dry_walls(c.p, dry, a, &nl.indices[row], out);
                }
            });
            for i in 0..n {
                // Solids alone keep the pressure of their own stress, the
                // outlet buffer is held at P = 0, and so are the free faces of
                // coupled solids (Dirichlet rows).
                let outlet = p.kind[i] == Kind::Outlet as u32;
                let free = (coupled || fluid_surface.is_some()) && s.free[i];
                let dirichlet = (p.is_solid(i) && !coupled) || outlet || free;
                s.rhs[i] = if dirichlet { 0.0 } else { poisson::rhs(s.rho_t[i], p.rho0[i], dt) };
                if extrapolated && p.kind[i] == Kind::Wall as u32 && !dirichlet {
                    let row = nl.offsets[i] as usize..nl.offsets[i + 1] as usize;
                    let (coeff, pairs) = (&s.coeff[row.clone()], &self.pairs);
                    match walls::extrapolation_rhs(pairs, &nl.indices[row], coeff, &s.rho_t, g_now, i) {
                        Some(r) => s.rhs[i] = r,
                        None => {
                            // No liquid in the support: nothing reads this wall's pressure.
                            s.dirichlet[i] = true;
                            s.rhs[i] = 0.0;
                            p.p[i] = 0.0;
                            continue;
                        }
                    }
                }
                s.dirichlet[i] = dirichlet;
                if outlet || free {
                    p.p[i] = 0.0;
                }
            }
            if fluid_surface.is_some_and(|f| f.hydrostatic_rows) {
                // The fluid's rows act on P − ρ0 g·x (free_surface::hydrostatic_source).
                let pairs = &self.pairs;
                par::for_each_block(&mut s.rhs, |i0, rs| {
                    for (a, r) in (i0..).zip(rs.iter_mut()) {
                        if p.is_fluid(a) && !s.dirichlet[a] {
                            let row = nl.offsets[a] as usize..nl.offsets[a + 1] as usize;
                            let (nb, cf) = (&nl.indices[row.clone()], &s.coeff[row]);
                            *r += free_surface::hydrostatic_source(pairs, nb, cf, p.rho0[a], g_now, a);
                        }
                    }
                });
            }
            if self.settings.open.inlet.is_some() {
                // Inlet rows: the pressure gradient of the imposed acceleration (open.rs).
                let open = &self.settings.open;
                for a in 0..n {
                    if p.kind[a] == Kind::Inlet as u32 {
                        let g = open.inlet_pressure_gradient(p, a, t, dt, &s.inlet_shape);
                        let row = nl.offsets[a] as usize..nl.offsets[a + 1] as usize;
                        let pairs = &self.pairs;
                        let src = row.map(|k| s.coeff[k] * g * pairs.sep(a, nl.indices[k] as usize).0).sum::<f64>();
                        s.rhs[a] = if open.inlet_rows_extend() { src } else { s.rhs[a] + src };
                    }
                }
            }
            poisson::row_weights(&p.mass, &p.rho0, &mut s.weight);
            s.p_start.clear();
            s.p_start.extend_from_slice(&p.p);
            let solve = |solver: &mut Box<dyn PressureSolver>, s: &Scratch, pr: &mut [f64]| {
                let problem = PressureProblem {
                    op: PoissonOperator { offsets: &nl.offsets, indices: &nl.indices, coeff: &s.coeff },
                    rhs: &s.rhs,
                    dirichlet: &s.dirichlet,
                    weight: &s.weight,
                    ids: Some(&p.id),
                };
                solver.solve(&problem, pr)
            };
            let mut solved = solve(&mut self.solver, s, &mut p.p);
            s.pockets.pinned.clear();
            if !solved.as_ref().is_ok_and(|st| st.converged) {
                // A failed solve: a group of rows coupled to no Dirichlet row gets
                // a consistent rhs and one row held at P = 0, and the solve starts
                // again from the same warm start (pockets.rs).
                let _g = tracing::info_span!("ppe_pockets").entered();
                let rows = (&mut s.dirichlet[..], &mut s.rhs[..], &s.weight[..]);
                if !s.pockets.pin((nl, &s.coeff), rows, |a| p.is_fluid(a), &p.id).is_empty() {
                    p.p.copy_from_slice(&s.p_start);
                    for &a in &s.pockets.pinned {
                        p.p[a] = 0.0;
                    }
                    solved = solve(&mut self.solver, s, &mut p.p);
                }
            }
            let stats = solved.map_err(|source| StepError::Pressure { step, source })?;
            if !stats.converged && (stats.relative_residual > 1.0 || stats.relative_residual.is_nan()) {
                // ‖r‖ > ‖rhs‖: P = 0 would solve the rows better than this
                // pressure, which would then drive the correction (session 32:
                // P ≈ 1e19 from a sealed pocket, non-finite a few steps later).
                let (solver, iterations, residual) = (self.solver.name(), stats.iterations, stats.relative_residual);
                return Err(StepError::PressureDiverged { step, t, solver, iterations, residual });
            }
            if extrapolated {
                for i in 0..n {
                    if p.kind[i] == Kind::Wall as u32 {
                        s.u_t[i] = p.u[i];
                        s.v_t[i] = p.v[i];
                    }
                }
            }
            if self.settings.clamp_negative {
                // `[pressure] clamp_negative`: no tension in the fluid and the walls.
                for i in 0..n {
                    if !p.is_solid(i) {
                        p.p[i] = p.p[i].max(0.0);
                    }
                }
            }
            check_finite(step, t, "pressure", p, &[("pressure", &p.p)])?;
            stats
        };
        // Solids' mean stress ps: P = K (ρ̃/ρ0 − 1) (Gray et al. 2001) for the
        // Jaumann model, −tr σ/3 of the Cauchy stress for the total-Lagrangian
        // one. Its pressure p is ps, except that a coupled solid keeps the
        // fluid pressure of the PPE.
        if has_solid {
            for i in 0..n {
                if p.is_solid(i) {
                    p.ps[i] = if tl {
                        let c = s.cauchy[i];
                        -(c[0] + c[2] + c[3]) / 3.0
                    } else {
                        p.bulk[i] * (s.rho_t[i] / p.rho0[i] - 1.0)
                    };
                    if !coupled {
                        p.p[i] = p.ps[i];
                    }
                }
            }
        }

        // 5. Correction: û (eq. 25), u^{n+1} = ũ + û (eq. 26), positions by the
        //    central difference from xⁿ (eq. 27; or symplectic Euler,
        //    `[time] positions`). The density field records
        //    ρ0 + Δt dρ/dt(u^{n+1}) (eq. 20): the compression the corrected
        //    velocity still carries, i.e. the divergence error of the projection.
        {
            let _g = tracing::info_span!("correction").entered();
            let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
            let (pr, rho_t, lmat) = (&p.p, &s.rho_t, &s.lmat);
            pressure_gradient::pressure_over_rho2(pr, rho_t, &mut s.pr2);
            let pr2 = &s.pr2;
            let difference = self.settings.difference_gradient;
            // The fluid's free-surface rows (set in the pressure phase; projection only).
            let surface = (self.settings.free_surface.is_some() && eos.is_none()).then_some((&s.free[..], &s.near[..]));
            gather(&self.nl, &mut s.u_hat, |a, row| {
                if c.p.fixed[a] != 0 || (tl && c.p.is_solid(a) && !coupled) {
                    [0.0, 0.0]
                } else if tl && c.p.is_solid(a) && difference {
                    pressure_gradient::pressure_velocity_difference(&c, &c.p.mass, pr, rho_t, dt, a, row)
                } else if tl && c.p.is_solid(a) {
                    pressure_gradient::pressure_velocity(&c, None, (&c.p.mass, pr2), (pr, rho_t), dt, a, row)
                } else if c.p.is_solid(a) {
                    pressure_gradient::pressure_velocity(&c, Some(lmat), (&c.p.mass, pr2), (pr, rho_t), dt, a, row)
                } else if let Some((free, _)) = surface.filter(|(f, _)| c.p.is_fluid(a) && f[a]) {
                    pressure_gradient::pressure_velocity_surface(&c, &c.p.mass, pr, rho_t, free, dt, a, row)
                } else if let Some(u) = surface.filter(|(_, near)| c.p.is_fluid(a) && near[a]).and_then(|(free, _)| {
                    // The rows below the surface, where M is well conditioned (free_surface, module docs).
                    let min_det = pressure_gradient::NEAR_SURFACE_MIN_DET;
                    pressure_gradient::renormalised(&c, (&c.p.mass, pr, rho_t), free, dt, a, row.clone(), min_det).ok()
                }) {
                    u
                } else if c.p.is_fluid(a) && difference {
                    pressure_gradient::pressure_velocity_difference(&c, &c.p.mass, pr, rho_t, dt, a, row)
                } else if c.p.is_fluid(a) {
                    pressure_gradient::pressure_velocity(&c, None, (&c.p.mass, pr2), (pr, rho_t), dt, a, row)
                } else {
                    [0.0, 0.0]
                }
            });
            let u_hat = &s.u_hat;
            par::for_each_block2(&mut s.u_t, &mut s.v_t, |i0, us, vs| {
                for ((i, u_t), v_t) in (i0..).zip(us.iter_mut()).zip(vs.iter_mut()) {
                    // Multi-rate: û changes a sub-stepped solid's mean velocity by c û (multirate.rs).
                    let k = if mr && multirate::substepped(p, i) { share } else { 1.0 };
                    *u_t += k * u_hat[i][0];
                    *v_t += k * u_hat[i][1];
                }
            });
            let (u1, v1) = (&s.u_t, &s.v_t);
            let (base, vol) = (&s.rho_base, &s.vol_base);
            match self.settings.shifting {
                // Shifting reads the same velocities u^{n+1} on the same
                // geometry: a plain row's shift is formed here, in the
                // continuity pass (its velocities are fluid ones, which the
                // update below gives the particles as they are); the other
                // rows' in the shifting phase.
                Some(sp) => {
                    continuity::volumes(&p.mass, &p.rho0, &mut s.vol0);
                    s.shift.resize(n, [0.0; 4]);
                    let vol0 = &s.vol0;
                    gather2(&self.nl, &mut s.drho, &mut s.shift, |a, row| {
                        if c.pairs.is_plain(a) {
                            let (shift, drho) = shifting::shift_with_density_rate(
                                &c,
                                &sp,
                                (shift_fraction, dt),
                                vol0,
                                (base, vol),
                                (u1, v1),
                                a,
                                row,
                            );
                            (drho, shift)
                        } else {
                            (continuity::density_rate(&c, base, vol, (u1, v1), a, row), [0.0; 4])
                        }
                    });
                }
                None => {
                    gather(&self.nl, &mut s.drho, |a, row| continuity::density_rate(&c, base, vol, (u1, v1), a, row))
                }
            }
            // Deviatoric stress with the new velocity (eq. 5): symplectic in (u, S).
            if has_solid && !tl {
                s.sdot.resize(n, [0.0; 3]);
                let lmat = &s.lmat;
                gather(&self.nl, &mut s.sdot, |a, row| {
                    elastic_stress::stress_rate(&c, c.p.shear[a], &lmat[a], u1, v1, a, row)
                });
            }
            // Every particle but the total-Lagrangian solids: positions by the
            // central difference (eq. 27), ρ, u^{n+1}; element-wise, in parallel.
            {
                let (u_t, v_t, base, drho, diffusion) = (&s.u_t, &s.v_t, &s.rho_base, &s.drho, &s.diffusion);
                let (kind, solid) = (&p.kind, Kind::Solid as u32);
                let symplectic = self.settings.symplectic_positions;
                par::for_each_block4([&mut p.x, &mut p.y, &mut p.u, &mut p.v], |i0, [xs, ys, us, vs]| {
                    for k in 0..xs.len() {
                        let i = i0 + k;
                        if tl && kind[i] == solid {
                            continue;
                        }
                        if symplectic {
                            xs[k] += dt * u_t[i];
                            ys[k] += dt * v_t[i];
                        } else {
                            xs[k] += 0.5 * dt * (us[k] + u_t[i]);
                            ys[k] += 0.5 * dt * (vs[k] + v_t[i]);
                        }
                        us[k] = u_t[i];
                        vs[k] = v_t[i];
                    }
                });
                par::for_each_block(&mut p.rho, |i0, rhos| {
                    for (i, rho) in (i0..).zip(rhos.iter_mut()) {
                        if !(tl && kind[i] == solid) {
                            *rho = base[i] + dt * (drho[i] + diffusion[i]);
                        }
                    }
                });
            }
            if tl {
                for i in 0..n {
                    if p.is_solid(i) {
                        // Symplectic Euler for the total-Lagrangian solid, whose state
                        // is its positions: x^{n+1} = xⁿ + Δt u^{n+1}; ρ = ρ0/J; the
                        // deviatoric Cauchy stress kept for output and probes.
                        // Multi-rate: the sub-steps with P^{n+1} held move it (below).
                        if !(mr && multirate::substepped(p, i)) {
                            p.x[i] += dt * s.u_t[i];
                            p.y[i] += dt * s.v_t[i];
                            p.u[i] = s.u_t[i];
                            p.v[i] = s.v_t[i];
                        }
                        let f = s.defgrad[i];
                        p.rho[i] = p.rho0[i] / (f[0] * f[3] - f[1] * f[2]);
                        let c = s.cauchy[i];
                        p.sxx[i] = c[0] + p.ps[i];
                        p.sxy[i] = c[1];
                        p.syy[i] = c[2] + p.ps[i];
                    }
                }
            }
            if mr {
                let _g = tracing::info_span!("solid_substeps").entered();
                self.substeps.finish(p, &s.u_hat, dt);
            }
            if has_solid && !tl {
                for i in 0..n {
                    if p.is_solid(i) {
                        p.sxx[i] += dt * s.sdot[i][0];
                        p.sxy[i] += dt * s.sdot[i][1];
                        p.syy[i] += dt * s.sdot[i][2];
                    }
                }
            }
            check_finite(step, t, "correction", p, &[("u", &p.u), ("v", &p.v), ("x", &p.x), ("y", &p.y)])?;
        }

        // 6. Shifting (optional), on the geometry of this step.
        if let Some(sp) = self.settings.shifting {
            let _g = tracing::info_span!("shifting").entered();
            let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
            let vol = &s.vol0;
            // The plain rows' shifts were formed in the correction.
            let plain = |a| c.pairs.is_plain(a);
            gather_unless(&self.nl, &mut s.shift, plain, |a, row| {
                shifting::shift(&c, &sp, (shift_fraction, dt), vol, (&p.u, &p.v), a, row)
            });
            add_corrections(p, &s.shift);
            check_finite(step, t, "shifting", p, &[("x", &p.x), ("y", &p.y)])?;
        }
        if self.settings.no_penetration {
            // 7. No particle behind a wall (walls::keep_out), on this step's neighbours.
            let _g = tracing::info_span!("no_penetration").entered();
            let s = &mut self.s;
            s.keep_out.resize(n, [0.0; 4]);
            let nl = &self.nl;
            let pp = &*p;
            gather(nl, &mut s.keep_out, |a, row| {
                if pp.is_fluid(a) && pp.fixed[a] == 0 {
                    walls::keep_out(pp, &domain, &nl.indices[row], a)
                } else {
                    [0.0; 4]
                }
            });
            add_corrections(p, &s.keep_out);
        }
        periodic::wrap_positions(&domain, &mut p.x, &mut p.y);
        let pinned = self.s.pockets.pinned.iter().map(|&a| p.id[a]).min();
        let pockets = self.s.pockets.pinned.len() as u32;
        Ok(StepReport { dt, pressure: stats, pairs: self.nl.indices.len(), pockets, pinned })
    }
}

/// x += d[0], y += d[1], u += d[2], v += d[3] per particle: the shift and
/// the no-penetration correction.
fn add_corrections(p: &mut Particles, d: &[[f64; 4]]) {
    par::for_each_block4([&mut p.x, &mut p.y, &mut p.u, &mut p.v], |i0, [xs, ys, us, vs]| {
        for k in 0..xs.len() {
            let c = d[i0 + k];
            xs[k] += c[0];
            ys[k] += c[1];
            us[k] += c[2];
            vs[k] += c[3];
        }
    });
}

/// The full-length list (n rows, empty for the particles not in `members`)
/// of a list over `members` (ascending particle indices): rows stay
/// ascending, since the map from compact to particle index is increasing.
fn spread_rows(compact: &NeighbourList, members: &[u32], n: usize, out: &mut NeighbourList) {
    out.offsets.clear();
    out.offsets.reserve(n + 1);
    out.offsets.push(0);
    out.indices.clear();
    let mut next = members.iter().enumerate().peekable();
    for a in 0..n {
        if let Some((c, _)) = next.next_if(|&(_, &m)| m as usize == a) {
            out.indices.extend(compact.neighbours(c).iter().map(|&j| members[j as usize]));
        }
        out.offsets.push(out.indices.len() as u32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The solids' list spread to every particle: the members' rows with
    /// their particle indices, ascending; empty rows for the others.
    #[test]
    fn spread_rows_maps_the_members_back_in_order() {
        // Members 1, 3, 4 of 6 particles; compact rows 0: {1, 2}, 1: {0}, 2: {0}.
        let compact = NeighbourList { offsets: vec![0, 2, 3, 4], indices: vec![1, 2, 0, 0] };
        let mut out = NeighbourList::default();
        spread_rows(&compact, &[1, 3, 4], 6, &mut out);
        let rows: Vec<&[u32]> = (0..6).map(|a| out.neighbours(a)).collect();
        assert_eq!(rows, vec![&[][..], &[3, 4], &[], &[1], &[1], &[]]);
    }
}
