//! `CgMethod::AmgPcg`: the multigrid hierarchy (`amg.rs`) kept between
//! solves.
//!
//! Its set-up (strength, aggregation, smoothed prolongator, Galerkin
//! products) cost as much as a third of the PCG it preconditions: Turek–Hron
//! FSI3 from rest, 1 thread, 49 ms of a 272 ms step, against 108 ms of PCG.
//! The particles move a fraction of a spacing per step, so the hierarchy of
//! an earlier S is still a good approximate inverse of the current one;
//! being a fixed symmetric positive-definite operator, it is a valid PCG
//! preconditioner whatever S it came from. It is rebuilt from the current S
//!
//! - when there is none, or the unknowns are not the same ids in the same
//!   order (a re-sort, particles recycled by the open boundaries, a row that
//!   became Dirichlet or stopped being one);
//! - when the last solve took more than `fresh + max(2, fresh/4)` iterations,
//!   `fresh` being those of the first solve after the build.
//!
//! Restarts: the S it was built from, its unknowns and the two iteration
//! counts are the solver's state ([`crate::SolverState`]); the hierarchy
//! rebuilt from them is the uninterrupted run's bit for bit (the set-up is
//! sequential), so a resumed run continues exactly.

use super::amg::Amg;
use super::{CgSettings, Outcome, System, Work, check_csr, pcg};
use crate::{SolveError, SolverState};

const KEYS: &str = "amg_pcg.ids";
const ROW_PTR: &str = "amg_pcg.row_ptr";
const COL_IDX: &str = "amg_pcg.col_idx";
const VAL: &str = "amg_pcg.val";
const ITERATIONS: &str = "amg_pcg.iterations";

/// The hierarchy kept between solves, and the S it was built from.
#[derive(Default)]
pub(super) struct KeptAmg {
    amg: Option<Amg>,
    /// The id of each unknown, and S (CSR), of the build.
    keys: Vec<u32>,
    row_ptr: Vec<u32>,
    col_idx: Vec<u32>,
    val: Vec<f64>,
    /// PCG iterations of the first solve after the build, and of the last solve.
    fresh: Option<u32>,
    last: u32,
    /// Builds so far, and the levels of the last one (`CgReport`).
    pub(super) builds: u64,
    pub(super) levels: usize,
}

impl KeptAmg {
    /// Whether the kept hierarchy may precondition `sys` (module docs).
    fn usable_for(&self, sys: &System) -> bool {
        let grown = self.fresh.is_some_and(|f| self.last > f + (f / 4).max(2));
        self.amg.is_some() && self.keys == sys.keys && !grown
    }

    /// Builds the hierarchy of the S (`row_ptr`, `col_idx`, `val`) of the
    /// unknowns `keys` held in `self`.
    fn build(&mut self) {
        let _g = tracing::info_span!("ppe_amg_setup").entered();
        let amg = Amg::from_csr(self.keys.len(), &self.row_ptr, &self.col_idx, &self.val);
        self.levels = amg.sizes().len();
        self.amg = Some(amg);
        self.builds += 1;
    }

    /// S x = b by PCG from the x given, on the kept hierarchy or a new one.
    pub(super) fn solve(
        &mut self,
        sys: &System,
        x: &mut [f64],
        s: &CgSettings,
        w: &mut Work,
        history: &mut Vec<f64>,
        on_iterate: impl FnMut(&[f64]),
    ) -> Result<Outcome, SolveError> {
        if !self.usable_for(sys) {
            self.keys.clone_from(&sys.keys);
            self.row_ptr.clone_from(&sys.row_ptr);
            self.col_idx.clone_from(&sys.col_idx);
            self.val.clone_from(&sys.val);
            self.fresh = None;
            self.build();
        }
        let pc = self.amg.as_mut().expect("built above");
        let _g = tracing::info_span!("ppe_pcg").entered();
        let out = pcg(sys, pc, x, s.tolerance, s.max_iterations, w, history, on_iterate)?;
        self.last = out.iterations;
        self.fresh.get_or_insert(out.iterations);
        Ok(out)
    }

    /// The S of the kept hierarchy, its unknowns and iteration counts (empty before the first build).
    pub(super) fn state(&self, st: &mut SolverState) {
        if self.amg.is_none() {
            return;
        }
        let its = vec![self.fresh.map_or(u32::MAX, |f| f), self.last];
        for (name, v) in [(KEYS, &self.keys), (ROW_PTR, &self.row_ptr), (COL_IDX, &self.col_idx), (ITERATIONS, &its)] {
            st.u32_arrays.push((name.into(), v.clone()));
        }
        st.f64_arrays.push((VAL.into(), self.val.clone()));
    }

    /// Rebuilds the hierarchy from a [`KeptAmg::state`]; a state without one
    /// leaves none (the next solve builds it).
    pub(super) fn restore(&mut self, st: &SolverState) -> Result<(), SolveError> {
        self.amg = None;
        let (Some(keys), Some(ptr), Some(idx), Some(val), Some(its)) = (
            st.u32_array(KEYS),
            st.u32_array(ROW_PTR),
            st.u32_array(COL_IDX),
            st.f64_array(VAL),
            st.u32_array(ITERATIONS),
        ) else {
            return Ok(());
        };
        let n = keys.len();
        check_csr(n, ptr, idx, val.len())
            .map_err(|e| SolveError::Malformed(format!("checkpointed AMG-PCG hierarchy: {e}")))?;
        let [fresh, last] = its else {
            return Err(SolveError::Malformed(
                "checkpointed AMG-PCG hierarchy: iterations is not [fresh, last]".into(),
            ));
        };
        (self.keys, self.row_ptr, self.col_idx, self.val) = (keys.to_vec(), ptr.to_vec(), idx.to_vec(), val.to_vec());
        (self.fresh, self.last) = ((*fresh != u32::MAX).then_some(*fresh), *last);
        self.build();
        Ok(())
    }
}
