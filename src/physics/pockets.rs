//! Sealed pockets of the pressure Poisson equation.
//!
//! Where some rows of the PPE (eqs. 23–24) are Dirichlet rows (a free
//! surface, an outlet buffer, a traction-free face), its matrix is definite
//! only if every connected group of unknown rows couples to one of them. A
//! group that does not, a sealed pocket, is singular: its pressure is fixed
//! only up to a constant, and a solution exists only if its right-hand side
//! sums to zero. CG then stalls or diverges there (`converged = false`, see
//! `sphfsi-solvers`' cg module docs).
//!
//! Where it was seen (session 32, the elastic gate at 12 MPa with
//! `hydrostatic_rows`): a fluid particle at the front of the jet driven
//! 0.4 mm into the floor at x = 0.40 m, surrounded by 24 wall rows that
//! couple to it alone. Not marked free (its support is full of wall), it and
//! those walls formed a pocket: PCG broke down on two steps (no iteration,
//! relative residual 0.64, the warm start kept), then returned P ≈ 1e19 on
//! the third, and the gate's sub-steps went non-finite.
//!
//! The step looks for pockets only after a solve that failed (not converged,
//! or an error), and then solves again from the same warm start: a search
//! over the PPE's graph costs about one CG iteration (1.8 ms per step of the
//! seed case, 6.5 ms of the elastic gate on one thread), which every step
//! would pay for what is rare. Each pocket's right-hand side is made
//! consistent, its weighted mean Σ m_a rhs_a / Σ m_a (the row weights of
//! `poisson::row_weights`) removed, as the solvers do for a system with no
//! Dirichlet row at all, and one of
//! its rows is held at P = 0 (made a Dirichlet row): its fluid row of the
//! lowest particle id, or its row of the lowest id if it has no fluid. With
//! a consistent right-hand side that row's own equation follows from the
//! others', so the pocket's pressure is the solution of its equations with
//! its level set by that row. The choice does not depend on the order of
//! the particles or the thread count. Rows with no coupling at all are left
//! alone: the solvers already set P = 0 there.

use crate::neighbours::NeighbourList;

/// Scratch of [`Pockets::pin`], kept between steps.
#[derive(Default)]
pub struct Pockets {
    seen: Vec<bool>,
    stack: Vec<u32>,
    members: Vec<u32>,
    /// The rows held at P = 0 by the last call.
    pub pinned: Vec<usize>,
}

impl Pockets {
    /// Finds the pockets of the PPE's graph (entries with a non-zero
    /// coefficient) among the rows that are not `dirichlet`; in each, removes
    /// the `weight`ed mean of `rhs` and makes one row a Dirichlet row with
    /// rhs 0. Does nothing when no row is Dirichlet (the whole system is then
    /// singular, which the solvers handle). Returns the rows held, also kept
    /// in `self.pinned`.
    pub fn pin(
        &mut self,
        (nl, coeff): (&NeighbourList, &[f64]),
        (dirichlet, rhs, weight): (&mut [bool], &mut [f64], &[f64]),
        fluid: impl Fn(usize) -> bool,
        id: &[u32],
    ) -> &[usize] {
        self.pinned.clear();
        let n = dirichlet.len();
        if !dirichlet.contains(&true) {
            return &self.pinned;
        }
        self.seen.clear();
        self.seen.resize(n, false);
        let row = |a: usize| nl.offsets[a] as usize..nl.offsets[a + 1] as usize;
        for start in 0..n {
            if dirichlet[start] || self.seen[start] || row(start).all(|k| coeff[k] == 0.0) {
                continue;
            }
            self.seen[start] = true;
            self.stack.clear();
            self.stack.push(start as u32);
            self.members.clear();
            let mut sealed = true;
            while let Some(a) = self.stack.pop() {
                self.members.push(a);
                for k in row(a as usize) {
                    if coeff[k] == 0.0 {
                        continue;
                    }
                    let b = nl.indices[k] as usize;
                    if dirichlet[b] {
                        sealed = false;
                    } else if !self.seen[b] {
                        self.seen[b] = true;
                        self.stack.push(b as u32);
                    }
                }
            }
            if !sealed {
                continue;
            }
            // Ascending rows: the sums below in a fixed order.
            self.members.sort_unstable();
            let (mut wr, mut w) = (0.0, 0.0);
            for &a in &self.members {
                wr += weight[a as usize] * rhs[a as usize];
                w += weight[a as usize];
            }
            let mean = wr / w;
            for &a in &self.members {
                rhs[a as usize] -= mean;
            }
            // The candidate: (not fluid, id), smallest first.
            let held = self.members.iter().map(|&a| a as usize).min_by_key(|&a| (!fluid(a), id[a])).unwrap_or(start);
            rhs[held] = 0.0;
            dirichlet[held] = true;
            self.pinned.push(held);
        }
        &self.pinned
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain 0–1–2 with 0 Dirichlet, and a pocket 3–4–5 (4 the fluid row
    /// with the lowest id among the fluid rows), and an uncoupled row 6.
    #[test]
    fn each_sealed_group_gets_a_consistent_rhs_and_one_row_held() {
        let edges: [&[u32]; 7] = [&[1], &[0, 2], &[1], &[4], &[3, 5], &[4], &[]];
        let mut nl = NeighbourList::default();
        nl.offsets.push(0);
        for e in edges {
            nl.indices.extend_from_slice(e);
            nl.offsets.push(nl.indices.len() as u32);
        }
        let coeff = vec![1.0; nl.indices.len()];
        let ids = [10, 11, 12, 9, 14, 13, 1];
        let fluid = |a: usize| a == 4 || a == 5;
        let weight = [1.0, 1.0, 1.0, 1.0, 2.0, 1.0, 1.0];
        let rhs0 = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let (mut dirichlet, mut rhs) = (vec![true, false, false, false, false, false, false], rhs0.to_vec());
        let mut pockets = Pockets::default();
        let pinned = pockets.pin((&nl, &coeff), (&mut dirichlet, &mut rhs, &weight), fluid, &ids).to_vec();
        assert_eq!(pinned, vec![5], "the fluid row of the lowest id (13) in the pocket");
        assert_eq!(dirichlet, vec![true, false, false, false, false, true, false]);
        // The pocket's weighted mean (3 + 8 + 5)/4 = 4 removed, the held row's rhs 0; the rest as they were.
        assert_eq!(rhs, vec![0.0, 1.0, 2.0, -1.0, 0.0, 0.0, 6.0]);
        // Without any Dirichlet row nothing is done.
        let (mut none, mut rhs) = (vec![false; 7], rhs0.to_vec());
        assert!(pockets.pin((&nl, &coeff), (&mut none, &mut rhs, &weight), fluid, &ids).is_empty());
        assert!(!none.contains(&true) && rhs == rhs0);
        // A zero coefficient cuts a coupling: without 0–1, rows 1–2 are sealed.
        let mut cut = coeff.clone();
        cut[0] = 0.0; // 0 → 1
        cut[1] = 0.0; // 1 → 0
        let (mut d, mut rhs) = (vec![true, false, false, false, false, false, false], rhs0.to_vec());
        let pinned = pockets.pin((&nl, &cut), (&mut d, &mut rhs, &weight), fluid, &ids).to_vec();
        assert_eq!(pinned, vec![1, 5], "rows 1–2 (lowest id 11, no fluid) and the pocket");
        assert_eq!(rhs[..3], [0.0, 0.0, 0.5]);
    }
}
