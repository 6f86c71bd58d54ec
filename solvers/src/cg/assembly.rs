//! Assembly of the reduced symmetric system S x = b from a [`PressureProblem`]
//! (module docs of `cg`; DESIGN.md, "eq. 23 as a matrix for CG"), into
//! buffers kept from one solve to the next: in the usual SPH input (rows
//! strictly increasing, a symmetric pattern) a step allocates nothing here.

use super::{BLOCK, SYMMETRY_TOLERANCE, System};
use crate::{PressureProblem, SolveError, reduce};
use rayon::prelude::*;

/// Per-row validation (indices in range, B_ab finite and ≥ 0, m_a finite and
/// > 0, rhs_a finite) of a non-Dirichlet row; returns Σ_{b≠a} B_ab.
fn check_row(problem: &PressureProblem, a: usize) -> Result<f64, SolveError> {
    let op = &problem.op;
    let n = op.n();
    let w = problem.weight[a];
    if !(w.is_finite() && w > 0.0) {
        return Err(SolveError::Malformed(format!("weight of row {a} is {w}, expected finite > 0")));
    }
    if !problem.rhs[a].is_finite() {
        return Err(SolveError::Malformed(format!("rhs of row {a} is {}", problem.rhs[a])));
    }
    let mut diag = 0.0;
    for k in op.row(a) {
        let b = op.indices[k] as usize;
        let c = op.coeff[k];
        if b >= n {
            return Err(SolveError::Malformed(format!("row {a} refers to column {b} of {n}")));
        }
        if !(c.is_finite() && c >= 0.0) {
            return Err(SolveError::Malformed(format!("coefficient B({a},{b}) is {c}, expected finite ≥ 0")));
        }
        if b != a {
            diag += c;
        }
    }
    Ok(diag)
}

/// S over the kept unknowns in CSR form, with 1/S_ii and the largest relative
/// asymmetry (the general assembly's result).
pub(super) struct Csr {
    row_ptr: Vec<u32>,
    col_idx: Vec<u32>,
    val: Vec<f64>,
    inv_diag: Vec<f64>,
    asymmetry: f64,
}

/// The checks every assembly ends with: a finite positive diagonal and finite
/// entries in each row, and (debug builds) the symmetry tolerance.
fn check_assembled(
    rows: &[usize],
    rows_ok: impl Iterator<Item = bool>,
    asymmetry: f64,
    worst: (usize, usize),
) -> Result<(), SolveError> {
    for (i, ok) in rows_ok.enumerate() {
        if !ok {
            return Err(SolveError::NonFinite { row: rows[i], iterations: 0 });
        }
    }
    if cfg!(debug_assertions) && asymmetry > SYMMETRY_TOLERANCE {
        return Err(SolveError::Malformed(format!(
            "m_a B_ab is not symmetric: relative asymmetry {asymmetry:e} between rows {} and {} (debug check)",
            worst.0, worst.1
        )));
    }
    Ok(())
}

/// The largest of the rows' asymmetries (value, column unknown) and the pair
/// of problem rows it lies between (the first such row on a tie).
fn worst_asymmetry(rows: &[usize], asym: impl Iterator<Item = (f64, usize)>) -> (f64, (usize, usize)) {
    let (mut asymmetry, mut worst) = (0.0, (0, 0));
    for (i, (a, j)) in asym.enumerate() {
        if a > asymmetry {
            (asymmetry, worst) = (a, (rows[i], rows[j]));
        }
    }
    (asymmetry, worst)
}

/// Keeps in `asym` the largest |vr − vt| / max(vr, vt) of a row and its column.
#[inline]
fn track_asymmetry(asym: &mut (f64, usize), vr: f64, vt: f64, j: usize) {
    let big = vr.max(vt);
    if big > 0.0 {
        let rel = (vr - vt).abs() / big;
        if rel > asym.0 {
            *asym = (rel, j);
        }
    }
}

/// What one row of the one-pass assembly found: S_ii, its largest asymmetry
/// (value, column) and whether every mirror entry was present.
#[derive(Clone, Copy, Default)]
struct RowResult {
    diag: f64,
    asym: (f64, usize),
    complete: bool,
}

/// The buffers of the assembly, kept between solves.
#[derive(Default)]
pub(super) struct Assembly {
    pub(super) sys: System,
    /// Per problem row: its unknown, `u32::MAX` when eliminated.
    unknown_of: Vec<u32>,
    /// Per problem row: Σ_{b≠a} B_ab (0 for Dirichlet rows), NaN for a row
    /// that fails [`check_row`].
    diag: Vec<f64>,
    /// Per entry (a, b) of the operator: the index of (b, a) (`mirrors`).
    mirror: Vec<u32>,
    /// One cursor array per chunk of `mirrors`.
    cursors: Vec<Vec<u32>>,
    rows_found: Vec<RowResult>,
    /// Scratch of the reductions (b², the weights).
    scratch: Vec<f64>,
}

/// For every entry k = (a, b) of the operator, the index of the entry
/// (b, a), or `u32::MAX` when row b does not list a. The rows are strictly
/// increasing (checked by the caller), so as a runs up, the entries (·, b)
/// are met in the order row b lists them: one cursor per row b, moved only
/// forward, finds every mirror in one pass (a binary search per entry was
/// ~70 % of the assembly). The entries are cut into one chunk per thread,
/// each with its own cursors, started on first use at row b's first entry
/// ≥ the chunk's current row (one binary search per row and chunk). A mirror
/// is an index, one and the same however the entries are cut.
fn mirrors(op: &crate::PoissonOperator, out: &mut Vec<u32>, cursors: &mut Vec<Vec<u32>>) {
    let n = op.n();
    out.clear();
    out.resize(op.indices.len(), u32::MAX);
    // The entries the rows cover (a problem may list more; none reads them).
    let nnz = op.offsets.get(n).map_or(0, |&e| e as usize);
    if n == 0 || nnz == 0 {
        return;
    }
    let chunk = nnz.div_ceil(rayon::current_num_threads().max(1));
    cursors.resize_with(nnz.div_ceil(chunk), Vec::new);
    out[..nnz].par_chunks_mut(chunk).zip(cursors.par_iter_mut()).enumerate().for_each(|(c, (out, cursor))| {
        cursor.clear();
        cursor.resize(n, u32::MAX);
        let k0 = c * chunk;
        // The row of entry k0: the last a with offsets[a] ≤ k0.
        let mut a = op.offsets[..n].partition_point(|&o| o as usize <= k0).saturating_sub(1);
        for (k, o) in (k0..).zip(out.iter_mut()) {
            while op.offsets[a + 1] as usize <= k {
                a += 1;
            }
            if k < op.offsets[a] as usize {
                continue; // before the first row: in no row
            }
            let b = op.indices[k] as usize;
            if b >= n {
                continue; // a malformed row; check_row refuses it if it is read
            }
            let (start, end) = (op.offsets[b], op.offsets[b + 1]);
            let mut at = cursor[b];
            if at == u32::MAX {
                let row_b = &op.indices[start as usize..end as usize];
                at = start + row_b.partition_point(|&j| (j as usize) < a) as u32;
            }
            while at < end && (op.indices[at as usize] as usize) < a {
                at += 1;
            }
            if at < end && op.indices[at as usize] as usize == a {
                *o = at;
                at += 1;
            }
            cursor[b] = at;
        }
    });
}

/// Rows [lo, hi) of the system being filled, with their entries and results.
struct RowBlock<'a> {
    lo: usize,
    hi: usize,
    cols: &'a mut [u32],
    vals: &'a mut [f64],
    found: &'a mut [RowResult],
}

/// The rows in blocks of at most `BLOCK / 4`, each with its own part of the
/// CSR arrays (halved recursively; no allocation).
fn row_blocks<'a>(
    row_ptr: &'a [u32],
    cols: &'a mut [u32],
    vals: &'a mut [f64],
    found: &'a mut [RowResult],
) -> impl ParallelIterator<Item = RowBlock<'a>> {
    let all = RowBlock { lo: 0, hi: found.len(), cols, vals, found };
    rayon::iter::split(all, move |blk| {
        if blk.hi - blk.lo <= BLOCK / 4 {
            return (blk, None);
        }
        let mid = blk.lo + (blk.hi - blk.lo) / 2;
        let e = (row_ptr[mid] - row_ptr[blk.lo]) as usize;
        let (c0, c1) = blk.cols.split_at_mut(e);
        let (v0, v1) = blk.vals.split_at_mut(e);
        let (f0, f1) = blk.found.split_at_mut(mid - blk.lo);
        let left = RowBlock { lo: blk.lo, hi: mid, cols: c0, vals: v0, found: f0 };
        (left, Some(RowBlock { lo: mid, hi: blk.hi, cols: c1, vals: v1, found: f1 }))
    })
}

impl Assembly {
    /// Assembles S = diag(m)·A and b = m ∘ rhs over the kept unknowns into
    /// `self.sys`, symmetrised by averaging: S_ab = −(m_a B_ab + m_b B_ba)/2
    /// and S_aa = Σ_b (−S_ab) plus m_a Σ B_ab over the eliminated neighbours
    /// (for exactly symmetric input this is S_aa = m_a Σ_b B_ab up to
    /// round-off). Self entries B_aa are dropped: they do not act in
    /// Σ_b B_ab (P_a − P_b).
    pub(super) fn assemble(&mut self, problem: &PressureProblem) -> Result<(), SolveError> {
        problem.check()?;
        let op = &problem.op;
        let n = op.n();
        if op.offsets.windows(2).any(|w| w[0] > w[1])
            || op.offsets.last().is_some_and(|&e| e as usize > op.indices.len())
        {
            return Err(SolveError::Malformed("offsets are not a non-decreasing row index into indices".into()));
        }

        // Pass 1: validate the rows that will be read, find the kept unknowns.
        self.diag.resize(n, 0.0);
        self.diag.par_iter_mut().enumerate().with_min_len(BLOCK).for_each(|(a, d)| {
            *d = if problem.dirichlet[a] { 0.0 } else { check_row(problem, a).unwrap_or(f64::NAN) };
        });
        self.unknown_of.clear();
        self.unknown_of.resize(n, u32::MAX);
        let sys = &mut self.sys;
        sys.rows.clear();
        for (a, &d) in self.diag.iter().enumerate() {
            if d.is_nan() {
                check_row(problem, a)?;
            }
            if d > 0.0 {
                self.unknown_of[a] = sys.rows.len() as u32;
                sys.rows.push(a);
            }
        }
        sys.singular = problem.is_singular();

        if !self.symmetric_rows(problem)? {
            let csr = general_rows(problem, &self.sys.rows, &self.unknown_of)?;
            let sys = &mut self.sys;
            (sys.row_ptr, sys.col_idx, sys.val) = (csr.row_ptr, csr.col_idx, csr.val);
            (sys.inv_diag, sys.asymmetry) = (csr.inv_diag, csr.asymmetry);
        }

        // b = m ∘ rhs, projected onto the range (Σ b = 0) in the singular case.
        let sys = &mut self.sys;
        let rows = &sys.rows;
        sys.b.clear();
        sys.b.extend(rows.iter().map(|&a| problem.weight[a] * problem.rhs[a]));
        if sys.singular && !rows.is_empty() {
            self.scratch.clear();
            self.scratch.extend(rows.iter().map(|&a| problem.weight[a]));
            let mean = reduce::sum(&sys.b) / reduce::sum(&self.scratch);
            for (bi, mi) in sys.b.iter_mut().zip(&self.scratch) {
                *bi -= mi * mean;
            }
        }
        self.scratch.clear();
        self.scratch.extend(sys.b.iter().map(|x| x * x));
        sys.b_norm = reduce::sum(&self.scratch).sqrt();
        if !sys.b_norm.is_finite() {
            return Err(SolveError::NonFinite { row: rows.first().copied().unwrap_or(0), iterations: 0 });
        }
        sys.keys.clear();
        match problem.ids {
            Some(ids) => sys.keys.extend(rows.iter().map(|&a| ids[a])),
            None => sys.keys.extend(rows.iter().map(|&a| a as u32)),
        }
        Ok(())
    }

    /// One-pass assembly for the usual SPH input: every row strictly
    /// increasing in column and the mirror of every entry between kept
    /// unknowns present (a neighbour list's pattern is symmetric). The
    /// mirror value comes from [`mirrors`]. It forms the same sums in the same
    /// order as [`general_rows`], so S is bit for bit the same. `false` when
    /// the input is not of that form (nothing in `sys` is then valid).
    fn symmetric_rows(&mut self, problem: &PressureProblem) -> Result<bool, SolveError> {
        let op = &problem.op;
        let (sys, unknown_of) = (&mut self.sys, &self.unknown_of);
        let nu = sys.rows.len();
        // Row lengths (u32::MAX: not strictly increasing), then their prefix sums.
        sys.row_ptr.clear();
        sys.row_ptr.resize(nu + 1, 0);
        let rows = &sys.rows;
        sys.row_ptr[1..].par_iter_mut().zip(rows.par_iter()).with_min_len(BLOCK / 4).for_each(|(len, &a)| {
            let mut l = 1u32;
            let mut last: Option<u32> = None;
            for k in op.row(a) {
                let b = op.indices[k];
                if last.is_some_and(|x| b <= x) {
                    *len = u32::MAX;
                    return;
                }
                last = Some(b);
                if b as usize != a && unknown_of[b as usize] != u32::MAX {
                    l += 1;
                }
            }
            *len = l;
        });
        let mut total = 0u64;
        for i in 0..nu {
            let l = sys.row_ptr[i + 1];
            if l == u32::MAX {
                return Ok(false);
            }
            total += u64::from(l);
            if total > u64::from(u32::MAX) {
                return Err(SolveError::Malformed(format!("{total} matrix entries exceed the u32 index range")));
            }
            sys.row_ptr[i + 1] = total as u32;
        }
        mirrors(op, &mut self.mirror, &mut self.cursors);
        let nnz = total as usize;
        sys.col_idx.resize(nnz, 0);
        sys.val.resize(nnz, 0.0);
        self.rows_found.resize(nu, RowResult::default());
        let mirror = &self.mirror;
        let (rows, row_ptr) = (&sys.rows, &sys.row_ptr);
        row_blocks(row_ptr, &mut sys.col_idx, &mut sys.val, &mut self.rows_found).for_each(|blk| {
            let base = row_ptr[blk.lo] as usize;
            for i in blk.lo..blk.hi {
                let (lo, hi) = (row_ptr[i] as usize - base, row_ptr[i + 1] as usize - base);
                let (cols, vals) = (&mut blk.cols[lo..hi], &mut blk.vals[lo..hi]);
                blk.found[i - blk.lo] = fill_row(problem, rows[i], i, unknown_of, mirror, cols, vals);
            }
        });
        let found = &self.rows_found;
        if found.iter().any(|r| !r.complete) {
            return Ok(false);
        }
        let (asymmetry, worst) = worst_asymmetry(rows, found.iter().map(|r| r.asym));
        let ok = found.iter().enumerate().map(|(i, r)| {
            let row = &sys.val[row_ptr[i] as usize..row_ptr[i + 1] as usize];
            r.diag.is_finite() && r.diag > 0.0 && row.iter().all(|v| v.is_finite())
        });
        check_assembled(rows, ok, asymmetry, worst)?;
        sys.inv_diag.clear();
        sys.inv_diag.extend(found.iter().map(|r| 1.0 / r.diag));
        sys.asymmetry = asymmetry;
        Ok(true)
    }
}

/// Row i (problem row a) of the one-pass assembly into its `cols`, `vals`:
/// the averaged off-diagonal entries in column order with the diagonal in
/// its place.
fn fill_row(
    problem: &PressureProblem,
    a: usize,
    i: usize,
    unknown_of: &[u32],
    mirror: &[u32],
    cols: &mut [u32],
    vals: &mut [f64],
) -> RowResult {
    let op = &problem.op;
    let m = problem.weight[a];
    let (mut q, mut sum, mut eliminated) = (0usize, 0.0, 0.0);
    let mut asym = (0.0f64, 0usize);
    let mut diag_at = None;
    for k in op.row(a) {
        let b = op.indices[k] as usize;
        if b == a {
            continue;
        }
        let vr = m * op.coeff[k];
        let j = unknown_of[b];
        if j == u32::MAX {
            eliminated += vr;
            continue;
        }
        let j = j as usize;
        let vt = match mirror[k] {
            u32::MAX => return RowResult { diag: 0.0, asym, complete: false },
            o => problem.weight[b] * op.coeff[o as usize],
        };
        track_asymmetry(&mut asym, vr, vt, j);
        if diag_at.is_none() && j > i {
            diag_at = Some(q);
            cols[q] = i as u32;
            vals[q] = 0.0;
            q += 1;
        }
        let w = 0.5 * (vr + vt);
        sum += w;
        cols[q] = j as u32;
        vals[q] = -w;
        q += 1;
    }
    let at = diag_at.unwrap_or_else(|| {
        cols[q] = i as u32;
        vals[q] = 0.0;
        q
    });
    let diag = sum + eliminated;
    vals[at] = diag;
    RowResult { diag, asym, complete: true }
}

/// The general assembly: rows in any column order, with duplicates, and
/// patterns that are not symmetric (a missing mirror entry counts as zero).
fn general_rows(problem: &PressureProblem, rows: &[usize], unknown_of: &[u32]) -> Result<Csr, SolveError> {
    let op = &problem.op;
    let nu = rows.len();
    // Pass 2 (gather per unknown): the m-scaled row R_i, sorted by column with
    // duplicates summed, and the couplings to eliminated unknowns.
    let half_rows: Vec<(Vec<(usize, f64)>, f64)> = rows
        .par_iter()
        .with_min_len(BLOCK / 4)
        .map(|&a| {
            let m = problem.weight[a];
            let mut entries = Vec::with_capacity(op.row(a).len());
            let mut eliminated = 0.0;
            for k in op.row(a) {
                let b = op.indices[k] as usize;
                if b == a {
                    continue;
                }
                let v = m * op.coeff[k];
                match unknown_of[b] {
                    u32::MAX => eliminated += v,
                    j => entries.push((j as usize, v)),
                }
            }
            entries.sort_unstable_by_key(|e| e.0);
            let mut merged: Vec<(usize, f64)> = Vec::with_capacity(entries.len());
            for (j, v) in entries {
                match merged.last_mut() {
                    Some(last) if last.0 == j => last.1 += v,
                    _ => merged.push((j, v)),
                }
            }
            (merged, eliminated)
        })
        .collect();

    // Transpose of R (counting sort; rows of T come out sorted by column).
    let mut t_ptr = vec![0usize; nu + 1];
    for (r, _) in &half_rows {
        for &(j, _) in r {
            t_ptr[j + 1] += 1;
        }
    }
    for j in 0..nu {
        t_ptr[j + 1] += t_ptr[j];
    }
    let mut fill = t_ptr.clone();
    let mut t_idx = vec![0usize; t_ptr[nu]];
    let mut t_val = vec![0.0; t_ptr[nu]];
    for (i, (r, _)) in half_rows.iter().enumerate() {
        for &(j, v) in r {
            t_idx[fill[j]] = i;
            t_val[fill[j]] = v;
            fill[j] += 1;
        }
    }

    // Pass 3 (per unknown): merge R_i with (Rᵀ)_i, average, insert the diagonal.
    struct SymRow {
        cols: Vec<usize>,
        vals: Vec<f64>,
        asym: (f64, usize),
        diag: f64,
    }
    let sym_rows: Vec<SymRow> = half_rows
        .par_iter()
        .enumerate()
        .with_min_len(BLOCK / 4)
        .map(|(i, (r, eliminated))| {
            let t = (&t_idx[t_ptr[i]..t_ptr[i + 1]], &t_val[t_ptr[i]..t_ptr[i + 1]]);
            let mut cols = Vec::with_capacity(r.len() + 1);
            let mut vals = Vec::with_capacity(r.len() + 1);
            let mut asym = (0.0f64, 0usize);
            let mut sum = 0.0;
            let (mut p, mut q) = (0, 0);
            let mut diag_at = None;
            while p < r.len() || q < t.0.len() {
                let jr = r.get(p).map_or(usize::MAX, |e| e.0);
                let jt = t.0.get(q).copied().unwrap_or(usize::MAX);
                let j = jr.min(jt);
                let vr = if jr == j {
                    p += 1;
                    r[p - 1].1
                } else {
                    0.0
                };
                let vt = if jt == j {
                    q += 1;
                    t.1[q - 1]
                } else {
                    0.0
                };
                track_asymmetry(&mut asym, vr, vt, j);
                if diag_at.is_none() && j > i {
                    diag_at = Some(cols.len());
                    cols.push(i);
                    vals.push(0.0);
                }
                let w = 0.5 * (vr + vt);
                sum += w;
                cols.push(j);
                vals.push(-w);
            }
            let at = diag_at.unwrap_or_else(|| {
                cols.push(i);
                vals.push(0.0);
                cols.len() - 1
            });
            let diag = sum + eliminated;
            vals[at] = diag;
            SymRow { cols, vals, asym, diag }
        })
        .collect();

    let (asymmetry, worst) = worst_asymmetry(rows, sym_rows.iter().map(|s| s.asym));
    let ok = sym_rows.iter().map(|s| s.diag.is_finite() && s.diag > 0.0 && s.vals.iter().all(|v| v.is_finite()));
    check_assembled(rows, ok, asymmetry, worst)?;

    let nnz: usize = sym_rows.iter().map(|s| s.cols.len()).sum();
    if u32::try_from(nnz).is_err() {
        return Err(SolveError::Malformed(format!("{nnz} matrix entries exceed the u32 index range")));
    }
    let mut row_ptr = Vec::with_capacity(nu + 1);
    let mut col_idx = Vec::with_capacity(nnz);
    let mut val = Vec::with_capacity(nnz);
    let mut inv_diag = Vec::with_capacity(nu);
    row_ptr.push(0u32);
    for s in &sym_rows {
        col_idx.extend(s.cols.iter().map(|&c| c as u32));
        val.extend_from_slice(&s.vals);
        row_ptr.push(col_idx.len() as u32);
        inv_diag.push(1.0 / s.diag);
    }
    Ok(Csr { row_ptr, col_idx, val, inv_diag, asymmetry })
}

/// A fresh assembly of `problem` (tests).
#[cfg(test)]
pub(super) fn assemble(problem: &PressureProblem) -> Result<System, SolveError> {
    let mut asm = Assembly::default();
    asm.assemble(problem)?;
    Ok(asm.sys)
}
