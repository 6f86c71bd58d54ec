//! Phase 3 of the step: the free-surface marks and the provisional density
//! from continuity (seed eq. 20).

use super::{Flags, StepError, Stepper, check_finite};
use crate::pairs::{gather, gather2};
use crate::par;
use crate::particles::Particles;
use crate::physics::{Ctx, continuity, density_diffusion, density_relaxation, free_surface};

impl Stepper {
    /// 3. Provisional density from continuity with ũ (eq. 20); x̃ (eq. 19) is
    ///    only this predictor, evaluated on the neighbours of xⁿ. Projection:
    ///    from ρ0 (the step starts uncompressed). Weakly compressible: from the
    ///    carried ρⁿ, plus δ-SPH density diffusion.
    ///    Solids always carry their density (equation-of-state pressure).
    pub(super) fn provisional_density(
        &mut self,
        p: &mut Particles,
        f: &Flags,
        t: f64,
        dt: f64,
        step: u64,
    ) -> Result<(), StepError> {
        let Flags { tl, coupled, eos, fluid_surface, g_now, .. } = *f;
        let n = p.len();
        let s = &mut self.s;
        // Traction-free faces of coupled solids and the fluid's free surface
        // (physics/free_surface.rs), on xⁿ: Dirichlet rows P = 0 of the projection.
        if eos.is_none() && (coupled || fluid_surface.is_some()) {
            let _g = tracing::info_span!("free_surface").entered();
            s.free.resize(n, false);
            let c = Ctx { p, nl: &self.nl, pairs: &self.pairs };
            free_surface::mark(&c, coupled, fluid_surface, g_now, &mut s.dry, (&mut s.free, &mut s.near));
        }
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
        Ok(())
    }
}
