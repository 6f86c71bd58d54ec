//! Phase 1 of the step: the neighbour list on xⁿ and its pair geometry, and
//! the reference configuration's neighbours of total-Lagrangian solids.

use super::{StepError, Stepper, spread_rows};
use crate::boundary::periodic;
use crate::kernel;
use crate::neighbours::RowOrder;
use crate::pairs::gather;
use crate::particles::Particles;
use crate::physics::solid_momentum::TlGradient;
use crate::physics::{Ctx, total_lagrangian};

impl Stepper {
    /// 1. Neighbours on xⁿ (one search per step, DESIGN.md on eq. 27), after a
    ///    re-sort on its steps, and the pair geometry.
    pub(super) fn neighbours(&mut self, p: &mut Particles, step: u64, sort_step: bool) -> Result<(), StepError> {
        let domain = self.settings.domain;
        let given = {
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
            self.verlet
                .build_with_geometry(
                    &p.x,
                    &p.y,
                    &p.h,
                    kernel::SUPPORT,
                    &domain,
                    &mut self.nl,
                    self.pairs.search_buffers(),
                )
                .map_err(|source| StepError::Neighbours { step, source })?
        };
        let _g = tracing::info_span!("pair_geometry").entered();
        self.pairs.compute_given(&self.nl, &p.x, &p.y, &p.h, &domain, given);
        self.pairs.mark_plain(&self.nl, p);
        Ok(())
    }

    /// The reference configuration's neighbours (on X) of the
    /// total-Lagrangian solids, rebuilt after a re-sort or a restore.
    pub(super) fn reference(&mut self, p: &Particles, step: u64) -> Result<(), StepError> {
        let domain = self.settings.domain;
        let n = p.len();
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
        Ok(())
    }
}
