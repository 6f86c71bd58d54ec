//! `CgMethod::AmgPcg`: the multigrid hierarchy (`amg.rs`) kept between
//! solves.
//!
//! Its set-up (strength, aggregation, smoothed prolongator, Galerkin
//! products) cost as much as a third of the PCG it preconditions: Turek–Hron
//! FSI3 from rest, 1 thread, 49 ms of a 272 ms step, against 108 ms of PCG.
//! The particles move a fraction of a spacing per step, so the hierarchy of
//! an earlier S is still a good approximate inverse of the current one;
//! being a fixed symmetric positive-definite operator, it is a valid PCG
//! preconditioner whatever S it came from. Where the unknowns are not the
//! build's (particles recycled by the open boundaries, a re-sort, a row
//! that became Dirichlet or stopped being one), it serves through the ids:
//! z = Pᵀ M⁻¹ P r + E D⁻¹ Eᵀ r, M⁻¹ the V-cycle, P the map from the
//! current unknowns to the build's (a shared id to its own index; a new
//! unknown spread over its shared neighbours in S, weights |S_ij| / Σ|S_ij|),
//! E the new unknowns and D their diagonal of S: again a fixed symmetric
//! positive-definite operator ([`Mapped`]). A 30 × 30 lattice with 1 % of
//! its unknowns new in a block: 21 iterations against the fresh build's 19
//! (31 with the diagonal alone on them). With open boundaries the ids
//! changed on nearly every step and the set-up ran on 417 of 424 steps of
//! FSI3 at D/Δx = 40 (0.20 s each, against PCG's 0.29 s). It is rebuilt
//! from the current S
//!
//! - when there is none, or fewer than [`SHARED`] of the unknowns are
//!   among the build's;
//! - when the last solve took more than `fresh + max(2, fresh/4)` iterations,
//!   `fresh` being those of the first solve after the build.
//!
//! Restarts: the S it was built from, its unknowns and the two iteration
//! counts are the solver's state ([`crate::SolverState`]); the hierarchy
//! rebuilt from them is the uninterrupted run's bit for bit (the set-up is
//! sequential), so a resumed run continues exactly.

use super::amg::Amg;
use super::{CgSettings, Outcome, Preconditioner, System, Work, check_csr, pcg};
use crate::{SolveError, SolverState};

/// The share of a system's unknowns that must be among the build's for the
/// kept hierarchy to serve it through the ids (module docs).
pub(super) const SHARED: f64 = 0.98;

/// No index: an id the build did not have.
const NONE: u32 = u32::MAX;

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
    /// The build's index of each id ([`NONE`] where it had none), the
    /// build's index of each unknown of the current system, and the
    /// vectors in the build's numbering ([`Mapped`]).
    index_of: Vec<u32>,
    map: Vec<u32>,
    /// The new unknowns' spread over the build's indices: unknown, then
    /// (index, weight) pairs from `spread_ptr[k]` to `spread_ptr[k + 1]`.
    new_rows: Vec<u32>,
    spread_ptr: Vec<u32>,
    spread: Vec<(u32, f64)>,
    r_kept: Vec<f64>,
    z_kept: Vec<f64>,
    /// Builds so far, and the levels of the last one (`CgReport`).
    pub(super) builds: u64,
    pub(super) levels: usize,
}

impl KeptAmg {
    /// How the kept hierarchy may precondition `sys` (module docs): as it is
    /// (`Some(false)`), through the ids (`Some(true)`, `self.map` filled), or
    /// not (`None`).
    fn usable_for(&mut self, sys: &System) -> Option<bool> {
        let grown = self.fresh.is_some_and(|f| self.last > f + (f / 4).max(2));
        if self.amg.is_none() || grown {
            return None;
        }
        if self.keys == sys.keys {
            return Some(false);
        }
        let index_of = &self.index_of;
        self.map.clear();
        self.map.extend(sys.keys.iter().map(|&k| index_of.get(k as usize).copied().unwrap_or(NONE)));
        let shared = self.map.iter().filter(|&&j| j != NONE).count();
        if (shared as f64) < SHARED * sys.keys.len() as f64 {
            return None;
        }
        self.new_rows.clear();
        self.spread_ptr.clear();
        self.spread.clear();
        self.spread_ptr.push(0);
        for (i, &j) in self.map.iter().enumerate() {
            if j != NONE {
                continue;
            }
            let row = sys.row_ptr[i] as usize..sys.row_ptr[i + 1] as usize;
            let start = self.spread.len();
            let mut total = 0.0;
            for k in row {
                let c = sys.col_idx[k] as usize;
                if c != i && self.map[c] != NONE {
                    self.spread.push((self.map[c], sys.val[k].abs()));
                    total += sys.val[k].abs();
                }
            }
            if total > 0.0 {
                for e in &mut self.spread[start..] {
                    e.1 /= total;
                }
            }
            self.new_rows.push(i as u32);
            self.spread_ptr.push(self.spread.len() as u32);
        }
        Some(true)
    }

    /// Builds the hierarchy of the S (`row_ptr`, `col_idx`, `val`) of the
    /// unknowns `keys` held in `self`.
    fn build(&mut self) {
        let _g = tracing::info_span!("ppe_amg_setup").entered();
        let amg = Amg::from_csr(self.keys.len(), &self.row_ptr, &self.col_idx, &self.val);
        self.index_of.clear();
        self.index_of.resize(self.keys.iter().map(|&k| k as usize + 1).max().unwrap_or(0), NONE);
        for (j, &k) in self.keys.iter().enumerate() {
            self.index_of[k as usize] = j as u32;
        }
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
        let mapped = match self.usable_for(sys) {
            Some(mapped) => mapped,
            None => {
                self.keys.clone_from(&sys.keys);
                self.row_ptr.clone_from(&sys.row_ptr);
                self.col_idx.clone_from(&sys.col_idx);
                self.val.clone_from(&sys.val);
                self.fresh = None;
                self.build();
                false
            }
        };
        let amg = self.amg.as_mut().expect("built above");
        let _g = tracing::info_span!("ppe_pcg").entered();
        let out = if mapped {
            self.r_kept.resize(self.keys.len(), 0.0);
            self.z_kept.resize(self.keys.len(), 0.0);
            let mut pc = Mapped {
                amg,
                map: &self.map,
                new_rows: &self.new_rows,
                spread_ptr: &self.spread_ptr,
                spread: &self.spread,
                r_kept: &mut self.r_kept,
                z_kept: &mut self.z_kept,
            };
            pcg(sys, &mut pc, x, s.tolerance, s.max_iterations, w, history, on_iterate)?
        } else {
            pcg(sys, amg, x, s.tolerance, s.max_iterations, w, history, on_iterate)?
        };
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
/// The kept hierarchy on a system with other unknowns (module docs):
/// z = Pᵀ M⁻¹ P r + E D⁻¹ Eᵀ r.
struct Mapped<'a> {
    amg: &'a mut Amg,
    /// The build's index of each unknown, [`NONE`] for a new one.
    map: &'a [u32],
    /// The new unknowns and their spread over the build's indices (`KeptAmg`).
    new_rows: &'a [u32],
    spread_ptr: &'a [u32],
    spread: &'a [(u32, f64)],
    r_kept: &'a mut Vec<f64>,
    z_kept: &'a mut Vec<f64>,
}

impl Preconditioner for Mapped<'_> {
    fn apply(&mut self, sys: &System, r: &[f64], z: &mut [f64]) -> f64 {
        // P r: shared ids to their own index, new unknowns spread.
        self.r_kept.fill(0.0);
        for (&j, &ri) in self.map.iter().zip(r) {
            if j != NONE {
                self.r_kept[j as usize] += ri;
            }
        }
        for (k, &i) in self.new_rows.iter().enumerate() {
            for &(j, w) in &self.spread[self.spread_ptr[k] as usize..self.spread_ptr[k + 1] as usize] {
                self.r_kept[j as usize] += w * r[i as usize];
            }
        }
        self.amg.apply(sys, self.r_kept, self.z_kept);
        // Pᵀ z_kept, plus D⁻¹ r on the new unknowns.
        for (&j, zi) in self.map.iter().zip(z.iter_mut()) {
            *zi = if j != NONE { self.z_kept[j as usize] } else { 0.0 };
        }
        for (k, &i) in self.new_rows.iter().enumerate() {
            let i = i as usize;
            let spread = &self.spread[self.spread_ptr[k] as usize..self.spread_ptr[k + 1] as usize];
            z[i] = spread.iter().map(|&(j, w)| w * self.z_kept[j as usize]).sum::<f64>() + r[i] * sys.inv_diag[i];
        }
        z.iter().zip(r).map(|(zi, ri)| zi * ri).sum()
    }
}
