//! Phase 2 of the step: the prediction (seed eqs. 17–19) and, multi-rate,
//! the solids' predictor sub-steps.

use super::{Flags, StepError, Stepper, check_finite};
use crate::multirate;
use crate::pairs::gather;
use crate::par;
use crate::particles::{Kind, Particles};
use crate::physics::solid_momentum::{self, TlGradient};
use crate::physics::{Ctx, elastic_stress, fsi, total_lagrangian, viscous};

impl Stepper {
    /// 2. Prediction: viscous term (eq. 17, ghost velocities eq. 29) for the
    ///    fluid, the divergence of the deviatoric stress with artificial
    ///    viscosity and stress (eq. 15) for solids, and the body force;
    ///    provisional velocity (eq. 18). Walls and clamped solids keep their
    ///    prescribed velocity.
    pub(super) fn predict(
        &mut self,
        p: &mut Particles,
        f: &Flags,
        t: f64,
        dt: f64,
        step: u64,
    ) -> Result<(), StepError> {
        let Flags { tl, coupled, mr, has_solid, .. } = *f;
        let domain = self.settings.domain;
        let n = p.len();
        let s = &mut self.s;
        s.u_t.resize(n, 0.0);
        s.v_t.resize(n, 0.0);
        s.rho_t.resize(n, 0.0);
        s.acc.resize(n, [0.0; 2]);
        s.drho.resize(n, 0.0);
        s.rhs.resize(n, 0.0);
        s.dirichlet.resize(n, false);
        s.u_hat.resize(n, [0.0; 2]);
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
                let mut acc =
                    if mr { [0.0, 0.0] } else { solid_momentum::viscous_acceleration(&c, &num, sound, a, row.clone()) };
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
        Ok(())
    }

    /// Multi-rate: the solids' sub-steps with the fluid's forces held (multirate.rs).
    pub(super) fn predict_substeps(
        &mut self,
        p: &mut Particles,
        f: &Flags,
        t: f64,
        dt: f64,
        substeps: u32,
        step: u64,
    ) -> Result<(), StepError> {
        let domain = self.settings.domain;
        let coupled = f.coupled;
        let s = &mut self.s;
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
        Ok(())
    }
}
