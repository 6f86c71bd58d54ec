//! faer's sparse Cholesky (LLᵀ, sequential) for the symmetrised PPE (seed
//! eq. 23, m-scaled): the direct method (AMD ordering), and the
//! factorisation and triangular solves that [`super::reused`] keeps as a
//! preconditioner (ordered by one dissection, its solves on two threads).

use super::dissection::dissect;
use super::split_solve::{Real, SplitScratch, SplitSolve};
use super::{Outcome, System, Work, non_finite, residual};
use crate::SolveError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::perm::PermRef;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, Mat, MatMut, Par, Side};

/// The symbolic Cholesky factorisation (ordering, elimination tree, pattern
/// of L) of the last matrix factored, with that matrix's pattern. It is a
/// function of the pattern and of the ordering the cache is set to
/// ([`SymbolicCache::set_dissect`]; changing it drops the analysis), so
/// reusing it while the pattern is unchanged gives bit-for-bit the factor a
/// fresh analysis would: restarts stay exact. (The seed's channel: analysis
/// 7 ms, numeric factorisation 10 ms, solve 1.2 ms for 6.5e3 unknowns.)
#[derive(Default)]
pub(super) struct SymbolicCache {
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    symbolic: Option<SymbolicCholesky<u32>>,
    /// Order by one dissection (`dissection.rs`) instead of AMD, so that the
    /// solves run on two threads (`split_solve.rs`); the kept factor of
    /// `reused.rs` sets it before every use.
    dissect: bool,
    /// The two-thread schedule of the solves, when the dissection split S.
    split: Option<SplitSolve>,
    /// Analyses done and reused (`CgReport`).
    pub(super) analysed: u64,
    pub(super) reused: u64,
}

impl SymbolicCache {
    /// Orders by one dissection (`true`) or by AMD; a change drops the
    /// analysis, so what is reused was always made with the current ordering.
    pub(super) fn set_dissect(&mut self, on: bool) {
        if self.dissect != on {
            self.dissect = on;
            self.symbolic = None;
            self.split = None;
        }
    }

    pub(super) fn get(&mut self, a: SparseColMatRef<'_, u32, f64>) -> Result<&SymbolicCholesky<u32>, String> {
        let sa = a.symbolic();
        let same = self.symbolic.is_some() && self.col_ptr == sa.col_ptr() && self.row_idx == sa.row_idx();
        if same {
            self.reused += 1;
        } else {
            let _g = tracing::info_span!("ppe_analysis").entered();
            self.symbolic = None;
            self.split = None;
            let n = sa.nrows();
            let dissection = if self.dissect { dissect(n, sa.col_ptr(), sa.row_idx()) } else { None };
            let symbolic = match &dissection {
                Some(d) => {
                    let mut inv = vec![0u32; n];
                    for (k, &i) in d.perm.iter().enumerate() {
                        inv[i as usize] = k as u32;
                    }
                    let perm = PermRef::new_checked(&d.perm, &inv, n);
                    // Supernodal always: the two-thread solves read its blocks.
                    let params = CholeskySymbolicParams {
                        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                        ..Default::default()
                    };
                    factorize_symbolic_cholesky(sa, Side::Lower, SymmetricOrdering::Custom(perm), params)
                }
                None => factorize_symbolic_cholesky(sa, Side::Lower, Default::default(), Default::default()),
            }
            .map_err(|e| format!("{e:?}"))?;
            self.split = dissection.and_then(|d| SplitSolve::new(&symbolic, &d.part));
            self.col_ptr.clear();
            self.col_ptr.extend_from_slice(sa.col_ptr());
            self.row_idx.clear();
            self.row_idx.extend_from_slice(sa.row_idx());
            self.symbolic = Some(symbolic);
            self.analysed += 1;
        }
        Ok(self.symbolic.as_ref().expect("set above"))
    }
}

#[cfg(test)]
impl SymbolicCache {
    pub(super) fn split_for_tests(&self) -> Option<&SplitSolve> {
        self.split.as_ref()
    }
    pub(super) fn symbolic_for_tests(&self) -> &SymbolicCholesky<u32> {
        self.symbolic.as_ref().expect("factorize ran first")
    }
}

fn chol_error(e: String) -> SolveError {
    SolveError::Malformed(format!("sparse Cholesky failed ({e}): S is not positive definite"))
}

/// The numeric LLᵀ of S (faer's sparse Cholesky, in the cache's ordering, no
/// regularisation) into `l_values`, sequential (`Par::Seq`): faer's parallel
/// supernodal factorisation gave results that differ in the last bits between
/// 1 and 2 threads. The symbolic part comes from (and stays in) `cache`.
pub(super) fn factorize(
    a: SparseColMatRef<'_, u32, f64>,
    cache: &mut SymbolicCache,
    l_values: &mut Vec<f64>,
) -> Result<(), SolveError> {
    let par = Par::Seq;
    let symbolic = cache.get(a).map_err(chol_error)?;
    let _g = tracing::info_span!("ppe_factor").entered();
    l_values.clear();
    l_values.resize(symbolic.len_val(), 0.0);
    let mut mem = MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()));
    symbolic
        .factorize_numeric_llt(
            l_values,
            a,
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map_err(|e| chol_error(format!("{e:?}")))?;
    Ok(())
}

/// rhs ← (LLᵀ)⁻¹ rhs with the factor `l_values` of the pattern in `cache`
/// (the last one [`factorize`] used); `T` is f64, or f32 for the rounded copy
/// [`super::reused`] preconditions with. On two threads when the cache's
/// dissection split S (`split_solve.rs`), else faer's sequential solve.
pub(super) fn solve_in_place<T: faer::traits::ComplexField + Real>(
    cache: &SymbolicCache,
    l_values: &[T],
    rhs: MatMut<'_, T>,
    mem: &mut MemBuffer,
    scratch: &mut SplitScratch<T>,
) {
    let mut rhs = rhs;
    if let Some(split) = cache.split.as_ref().filter(|s| rhs.ncols() == 1 && rhs.nrows() == s.n()) {
        if let Some(col) = rhs.as_mut().col_mut(0).try_as_col_major_mut() {
            split.solve(l_values, col.as_slice_mut(), scratch);
            return;
        }
    }
    let symbolic = cache.symbolic.as_ref().expect("factorize ran first");
    let llt = LltRef::new(symbolic, l_values);
    let par = Par::Seq;
    let need = symbolic.solve_in_place_scratch::<T>(rhs.ncols(), par);
    if mem.len() < need.size_bytes() {
        *mem = MemBuffer::new(need);
    }
    llt.solve_in_place_with_conj(Conj::No, rhs, par, MemStack::new(mem));
}

/// LLᵀ of S and a solve in place (a fresh numeric factorisation).
fn llt_solve(
    a: SparseColMatRef<'_, u32, f64>,
    rhs: &mut Mat<f64>,
    cache: &mut SymbolicCache,
) -> Result<(), SolveError> {
    let mut l_values = Vec::new();
    factorize(a, cache, &mut l_values)?;
    let mem = &mut MemBuffer::new(faer::dyn_stack::StackReq::EMPTY);
    solve_in_place(cache, &l_values, rhs.as_mut(), mem, &mut SplitScratch::default());
    Ok(())
}

/// Direct solve of S x = b by sparse LLᵀ. In the singular case the first
/// unknown is pinned (P = 0 there: its row and column are dropped); the caller
/// removes the weighted mean afterwards.
pub(super) fn cholesky(
    sys: &System,
    x: &mut [f64],
    w: &mut Work,
    cache: &mut SymbolicCache,
) -> Result<Outcome, SolveError> {
    let n = sys.n();
    if sys.singular && n == 1 {
        x[0] = 0.0;
    } else if sys.singular {
        let (ptr, idx, val) = (&sys.row_ptr, &sys.col_idx, &sys.val);
        let mut p2 = Vec::with_capacity(n);
        let mut i2 = Vec::new();
        let mut v2 = Vec::new();
        p2.push(0u32);
        for i in 1..n {
            for k in ptr[i] as usize..ptr[i + 1] as usize {
                if idx[k] != 0 {
                    i2.push(idx[k] - 1);
                    v2.push(val[k]);
                }
            }
            p2.push(i2.len() as u32);
        }
        let a = SparseColMat::new(SymbolicSparseColMat::new_checked(n - 1, n - 1, p2, None, i2), v2);
        let mut rhs = Mat::<f64>::from_fn(n - 1, 1, |i, _| sys.b[i + 1]);
        llt_solve(a.as_ref(), &mut rhs, cache)?;
        x[0] = 0.0;
        for i in 1..n {
            x[i] = rhs[(i - 1, 0)];
        }
    } else {
        let mut rhs = Mat::<f64>::from_fn(n, 1, |i, _| sys.b[i]);
        llt_solve(sys.mat().transpose(), &mut rhs, cache)?;
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = rhs[(i, 0)];
        }
    }
    w.resize(n);
    let rel = residual(sys, x, &mut w.q, &mut w.r, &mut w.partial).sqrt() / sys.b_norm;
    if !rel.is_finite() {
        return Err(non_finite(sys, x, 0));
    }
    Ok(Outcome { iterations: 0, relative_residual: rel, converged: true })
}
