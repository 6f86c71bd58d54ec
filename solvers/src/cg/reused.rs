//! `CgMethod::CholeskyPcg`: CG on the m-scaled PPE (seed eq. 23) preconditioned
//! by the sparse Cholesky factor of an earlier step's S.
//!
//! From one step to the next the particles move a small fraction of a spacing
//! (the seed's channel: 4e-4 Δx per step), so S changes little and the factor
//! of an earlier S is an almost exact inverse of the current one. Warm-started
//! from the last pressure, PCG then converges in a few iterations of one SpMV
//! and two triangular solves each, where a fresh numeric factorisation costs
//! ten to twenty such solves.
//!
//! The factor follows its unknowns by the problem's ids (the particle ids):
//! a re-ordering (the Morton re-sort) keeps it as it is, and when unknowns
//! change (a particle recycled between the buffers, a row that became
//! Dirichlet or stopped being one) the preconditioner is the old factor on the
//! unknowns it shares with the new system and Jacobi on the others,
//!
//! M⁻¹ = Qᵀ S_old⁻¹ Q ⊕ D_new⁻¹,
//!
//! with Q the selection of the shared unknowns: a principal block of S_old⁻¹
//! beside a diagonal, so symmetric positive definite, as PCG needs. The
//! factor is refreshed — S factored now and solved directly, as
//! [`CgMethod::Cholesky`](super::CgMethod::Cholesky) does but in its own
//! ordering (below) — when there is none
//! yet, when fewer than half of the new unknowns are shared, and when PCG has
//! not reached the tolerance after `refactor_iterations` iterations. Singular
//! systems (no Dirichlet row) are always solved directly.
//!
//! PCG applies the factor rounded to f32 (M = L̃L̃ᵀ with L̃ = fl32(L), the
//! triangular solves in f32): the solves stream half the bytes (L of the seed
//! channel is 7.4e5 values), the residuals, the search directions and x stay
//! in f64, and the tolerance is met as before. Seed channel, 60 steps on 2
//! threads: 6.2 iterations per step either way, ppe_pcg 6.7–8.4 → 5.8–6.9 ms.
//!
//! The factor is ordered by one dissection (`dissection.rs`), so that its
//! triangular solves run on two threads (`split_solve.rs`): seed channel,
//! `bench`, 150 steps from rest, the solves (`ppe_trisolve`) took 4.46 ms per
//! step on 2 threads with faer's sequential solve of the AMD-ordered factor,
//! and 2.48–2.73 ms split (4.28–4.61 ms on 1 thread); 2.02–2.07 ms (3.65–3.70
//! on 1) once the backward pass's in-block sums were vectorised too.
//!
//! Restarts: the S that was factored and its unknowns are the solver's state
//! ([`crate::SolverState`]), carried by checkpoints. The factor rebuilt from
//! them is bit for bit the uninterrupted run's (the ordering is a function of
//! S's pattern alone, the factorisation is sequential and deterministic), so
//! a resumed run continues exactly, also after singular steps
//! (`cholesky_pcg_resumes_exactly_after_singular_steps`).

use super::cholesky::{SymbolicCache, cholesky, factorize, solve_in_place};
use super::split_solve::SplitScratch;
use super::{CgSettings, Outcome, Preconditioner, System, Work, check_csr, dot, non_finite, pcg, residual};
use crate::{SolveError, SolverState};
use faer::MatMut;
use faer::dyn_stack::{MemBuffer, StackReq};
use faer::sparse::{SparseRowMat, SymbolicSparseRowMat};

/// The factor kept between solves, and the S it was made from.
#[derive(Default)]
pub(super) struct ReusedFactor {
    /// The id of each unknown of the factored S.
    keys: Vec<u32>,
    /// Per unknown of the current system: its position in the factor, or
    /// `u32::MAX` for one the factor does not have (empty: the same unknowns).
    map: Vec<u32>,
    /// The ids `map` was made for, and how many of them the factor has: a
    /// re-sort changes the order of the unknowns once, and the steps until
    /// the next factorisation keep that order (no search, no allocation).
    map_keys: Vec<u32>,
    map_shared: usize,
    /// (id, position) of the factor's unknowns, sorted by id (made at each factorisation).
    by_id: Vec<(u32, u32)>,
    /// The factored S (CSR; symmetric, so also its CSC), kept for checkpoints.
    mat: Option<SparseRowMat<u32, f64>>,
    cache: SymbolicCache,
    l_values: Vec<f64>,
    /// The factor rounded to f32, what PCG preconditions with.
    l32: Vec<f32>,
    /// The preconditioner's vectors and the triangular solves' scratch.
    buffers: Buffers,
    /// Numeric factorisations done so far (`CgReport`).
    pub(super) factorisations: u64,
}

const KEYS: &str = "cholesky_pcg.ids";
const ROW_PTR: &str = "cholesky_pcg.row_ptr";
const COL_IDX: &str = "cholesky_pcg.col_idx";
const VAL: &str = "cholesky_pcg.val";

impl ReusedFactor {
    /// Whether the kept factor can precondition `sys`; sets `map`.
    fn usable_for(&mut self, sys: &System) -> bool {
        if self.mat.is_none() || self.keys == sys.keys {
            self.map.clear();
            self.map_keys.clear();
            return self.mat.is_some();
        }
        if self.map_keys != sys.keys {
            // Position of each id in the factor.
            let (old, mut shared) = (&self.by_id, 0usize);
            self.map.clear();
            self.map.extend(sys.keys.iter().map(|k| match old.binary_search_by_key(k, |e| e.0) {
                Ok(j) => {
                    shared += 1;
                    old[j].1
                }
                Err(_) => u32::MAX,
            }));
            self.map_keys.clear();
            self.map_keys.extend_from_slice(&sys.keys);
            self.map_shared = shared;
        }
        2 * self.map_shared >= sys.n().max(1)
    }

    /// Factors `mat` (the S of the unknowns `keys`) and keeps both.
    fn refresh(&mut self, keys: Vec<u32>, mat: SparseRowMat<u32, f64>) -> Result<(), SolveError> {
        self.mat = None;
        self.map.clear();
        self.map_keys.clear();
        self.cache.set_dissect(true);
        factorize(mat.as_ref().transpose(), &mut self.cache, &mut self.l_values)?;
        self.l32.clear();
        self.l32.extend(self.l_values.iter().map(|&v| v as f32));
        self.factorisations += 1;
        self.keys = keys;
        self.by_id.clear();
        self.by_id.extend(self.keys.iter().enumerate().map(|(i, &k)| (k, i as u32)));
        self.by_id.sort_unstable();
        self.mat = Some(mat);
        Ok(())
    }

    /// S x = b, from the x given (the warm start).
    pub(super) fn solve(
        &mut self,
        sys: &System,
        x: &mut [f64],
        s: &CgSettings,
        w: &mut Work,
        history: &mut Vec<f64>,
    ) -> Result<Outcome, SolveError> {
        // Ordered by one dissection (the preconditioner's solves on two
        // threads), the singular systems' direct solves too: every analysis
        // this cache holds is one a resumed run would make.
        self.cache.set_dissect(true);
        if sys.singular {
            self.mat = None;
            return cholesky(sys, x, w, &mut self.cache);
        }
        let mut spent = 0;
        if self.usable_for(sys) {
            let cap = s.refactor_iterations.min(s.max_iterations);
            let _g = tracing::info_span!("ppe_pcg").entered();
            let mut buffers = std::mem::take(&mut self.buffers);
            let mut pc = FactorPreconditioner { f: self, b: &mut buffers };
            let out = pcg(sys, &mut pc, x, s.tolerance, cap, w, history, |_| {});
            self.buffers = buffers;
            let out = out?;
            if out.converged {
                return Ok(out);
            }
            spent = out.iterations;
        }
        self.refresh(sys.keys.clone(), sys.to_faer())?;
        x.copy_from_slice(&sys.b);
        let b = &mut self.buffers;
        let mem = b.mem.get_or_insert_with(|| MemBuffer::new(StackReq::EMPTY));
        let x_col = MatMut::from_column_major_slice_mut(x, sys.n(), 1);
        solve_in_place(&self.cache, &self.l_values, x_col, mem, &mut b.split64);
        w.resize(sys.n());
        let rel = residual(sys, x, &mut w.q, &mut w.r, &mut w.partial).sqrt() / sys.b_norm;
        if !rel.is_finite() {
            return Err(non_finite(sys, x, spent));
        }
        Ok(Outcome { iterations: spent, relative_residual: rel, converged: true })
    }

    /// The factored S and its unknowns (empty before the first factorisation).
    pub(super) fn state(&self) -> SolverState {
        let mut st = SolverState::default();
        if let Some(m) = &self.mat {
            let sym = m.symbolic();
            st.u32_arrays.push((KEYS.into(), self.keys.clone()));
            st.u32_arrays.push((ROW_PTR.into(), sym.row_ptr().to_vec()));
            st.u32_arrays.push((COL_IDX.into(), sym.col_idx().to_vec()));
            st.f64_arrays.push((VAL.into(), m.val().to_vec()));
        }
        st
    }

    /// Rebuilds the factor from a [`ReusedFactor::state`]; an empty state
    /// leaves none (the next solve factors), and so does one written before
    /// the factor was keyed by id (it named its unknowns by row).
    pub(super) fn restore(&mut self, st: &SolverState) -> Result<(), SolveError> {
        self.mat = None;
        let (Some(keys), Some(ptr), Some(idx), Some(val)) =
            (st.u32_array(KEYS), st.u32_array(ROW_PTR), st.u32_array(COL_IDX), st.f64_array(VAL))
        else {
            return Ok(());
        };
        let n = keys.len();
        check_csr(n, ptr, idx, val.len())
            .map_err(|e| SolveError::Malformed(format!("checkpointed Cholesky-PCG factor: {e}")))?;
        let mat =
            SparseRowMat::new(SymbolicSparseRowMat::new_checked(n, n, ptr.to_vec(), None, idx.to_vec()), val.to_vec());
        self.refresh(keys.to_vec(), mat)
    }
}

/// M⁻¹ = (L Lᵀ)⁻¹ of the kept factor (its solves on two threads, `split_solve.rs`).
struct FactorPreconditioner<'a> {
    f: &'a ReusedFactor,
    b: &'a mut Buffers,
}

/// The preconditioner's vectors, kept between solves (`ReusedFactor::buffers`).
#[derive(Default)]
struct Buffers {
    /// r in the factor's order (f64, then f32), and the solve's result.
    column: Vec<f64>,
    column32: Vec<f32>,
    mem: Option<MemBuffer>,
    split64: SplitScratch<f64>,
    split32: SplitScratch<f32>,
    partial: Vec<f64>,
}

impl Preconditioner for FactorPreconditioner<'_> {
    fn apply(&mut self, sys: &System, r: &[f64], z: &mut [f64]) -> f64 {
        let (map, k) = (&self.f.map, self.f.keys.len());
        let b = &mut *self.b;
        b.column.clear();
        if map.is_empty() {
            b.column.extend_from_slice(r);
        } else {
            // The shared unknowns into the factor's order, zeros for the rest.
            b.column.resize(k, 0.0);
            for (&o, ri) in map.iter().zip(r) {
                if o != u32::MAX {
                    b.column[o as usize] = *ri;
                }
            }
        }
        // In f32 (`l32`): half the bytes of L streamed per solve. Within
        // the factor's staleness (an earlier step's S) the rounding is lost:
        // the seed channel takes 6.2 iterations per step with either.
        b.column32.clear();
        b.column32.extend(b.column.iter().map(|&v| v as f32));
        let mem = b.mem.get_or_insert_with(|| MemBuffer::new(StackReq::EMPTY));
        let col = MatMut::from_column_major_slice_mut(&mut b.column32, k, 1);
        let _g = tracing::info_span!("ppe_trisolve").entered();
        solve_in_place(&self.f.cache, &self.f.l32, col, mem, &mut b.split32);
        for (c, &c32) in b.column.iter_mut().zip(&b.column32) {
            *c = f64::from(c32);
        }
        if map.is_empty() {
            z.copy_from_slice(&b.column);
        } else {
            for (i, (&o, zi)) in map.iter().zip(z.iter_mut()).enumerate() {
                *zi = if o == u32::MAX { r[i] * sys.inv_diag[i] } else { b.column[o as usize] };
            }
        }
        dot(r, z, &mut b.partial)
    }
}
