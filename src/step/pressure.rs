//! Phase 4 of the step: the pressure, by the PPE (seed eqs. 23–24, behind
//! the solver trait) or the equation of state, and the solids' mean stress.

use super::{Flags, Scratch, StepError, Stepper, check_finite};
use crate::boundary::walls;
use crate::pairs::gather;
use crate::par;
use crate::particles::{Kind, Particles};
use crate::physics::{Ctx, free_surface, poisson};
use sphfsi_solvers::{EquationOfState, PoissonOperator, PressureProblem, PressureSolver, SolveStats};

impl Stepper {
    /// The weakly compressible step: P from the equation of state of ρ̃, the
    /// walls' extrapolated from the fluid's where asked.
    pub(super) fn pressure_from_density(
        &mut self,
        p: &mut Particles,
        e: EquationOfState,
        f: &Flags,
        t: f64,
        step: u64,
    ) -> Result<SolveStats, StepError> {
        let g_now = f.g_now;
        let n = p.len();
        let s = &mut self.s;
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
        Ok(SolveStats { iterations: 0, relative_residual: 0.0, converged: true })
    }

    /// The projection: the PPE (eqs. 23–24) assembled row by row and solved;
    /// sealed pockets held at P = 0 and solved again (pockets.rs).
    pub(super) fn pressure_solve(
        &mut self,
        p: &mut Particles,
        f: &Flags,
        t: f64,
        dt: f64,
        share: f64,
        step: u64,
    ) -> Result<SolveStats, StepError> {
        let Flags { coupled, fluid_surface, g_now, .. } = *f;
        let n = p.len();
        let s = &mut self.s;
        let _g = tracing::info_span!("pressure").entered();
        let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
        s.coeff.resize(self.nl.indices.len(), 0.0);
        let nl = &self.nl;
        let rho_t = &s.rho_t;
        let extrapolated = self.settings.extrapolated_walls;
        let dry = fluid_surface.is_some().then_some(&s.free[..]);
        // The coefficient array row by row, in parallel.
        let coefficients = tracing::info_span!("ppe_coefficients").entered();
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
        drop(coefficients);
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
        Ok(stats)
    }

    /// Solids' mean stress ps: P = K (ρ̃/ρ0 − 1) (Gray et al. 2001) for the
    /// Jaumann model, −tr σ/3 of the Cauchy stress for the total-Lagrangian
    /// one. Its pressure p is ps, except that a coupled solid keeps the
    /// fluid pressure of the PPE.
    pub(super) fn solid_mean_stress(&mut self, p: &mut Particles, f: &Flags) {
        let Flags { tl, coupled, .. } = *f;
        let n = p.len();
        let s = &mut self.s;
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
}
