//! One level of nested dissection for the kept Cholesky factor
//! (`reused.rs`): the unknowns split into two halves that share no entry of
//! S and a separator between them, the separator last (George 1973, "Nested
//! dissection of a regular finite element mesh", SIAM J. Numer. Anal.
//! 10:345). Within each part the unknowns keep the order AMD gives the whole
//! of S: on the seed's channel that factor has the fill of AMD's own (7.38e5
//! values against 7.4e5), where AMD on each half alone gave 8.7e5, and its
//! halves hold 3.52e5 and 3.57e5 of them, the separator's 171 unknowns
//! 2.9e4. The factor of S in that
//! order has no entry coupling the two halves (fill needs a path through
//! unknowns numbered below both ends, and every path between the halves
//! crosses the separator, numbered last), so the halves' triangular solves
//! are independent and run on two threads (`split_solve.rs`).
//!
//! The separator is one level of a breadth-first search from a
//! pseudo-peripheral unknown: an entry of S joins unknowns of the same or of
//! adjacent levels, so the level in the middle separates the levels before it
//! from those after it. On the seed's channel the levels run along the
//! channel and the separator is a band one kernel support wide across it.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::SymbolicSparseColMatRef;
use faer::sparse::linalg::amd;

/// Which part of the split an unknown is in.
pub(super) const FIRST: u8 = 0;
pub(super) const SECOND: u8 = 1;
pub(super) const SEPARATOR: u8 = 2;

/// The ordering of one dissection: `perm[k]` is the unknown in place k
/// (first half, second half, separator), `part[i]` the part of unknown i.
pub(super) struct Dissection {
    pub(super) perm: Vec<u32>,
    pub(super) part: Vec<u8>,
}

/// The dissection of the symmetric pattern (`ptr`, `idx`: CSR or CSC, both
/// triangles) of n unknowns, or None when n < 64, when either half would hold
/// fewer than n/8 unknowns (a small or compact system gains nothing) or when
/// AMD fails. The search runs in the largest connected component (a droplet
/// or a lone particle holding unknown 0 does not decide the split); the
/// other components join the second half.
pub(super) fn dissect(n: usize, ptr: &[u32], idx: &[u32]) -> Option<Dissection> {
    if n < 64 {
        return None;
    }
    let mut level = vec![u32::MAX; n];
    let mut queue = Vec::with_capacity(n);
    // Pseudo-peripheral start: from the largest component, twice to the farthest level.
    let mut start = largest_component(ptr, idx, n, &mut queue);
    for _ in 0..2 {
        start = bfs(ptr, idx, start, &mut level, &mut queue);
    }
    bfs(ptr, idx, start, &mut level, &mut queue);
    let reached = queue.len();
    let depth = level[*queue.last().expect("start is reached") as usize] as usize + 1;
    let mut count = vec![0usize; depth];
    for &q in &queue {
        count[level[q as usize] as usize] += 1;
    }
    // The middle level: the first whose levels up to it hold half of those reached.
    let (mut below, mut mid) = (0usize, 0usize);
    while mid < depth && 2 * (below + count[mid]) < reached {
        below += count[mid];
        mid += 1;
    }
    let sep = count.get(mid).copied().unwrap_or(0);
    // Unknowns of other components (unreached) join the second half: no entry joins them to the first.
    let second = n - below - sep;
    if 8 * below < n || 8 * second < n {
        return None;
    }
    let part: Vec<u8> = level
        .iter()
        .map(|&l| match (l as usize).cmp(&mid) {
            std::cmp::Ordering::Less => FIRST,
            std::cmp::Ordering::Equal => SEPARATOR,
            std::cmp::Ordering::Greater => SECOND, // also u32::MAX: unreached
        })
        .collect();
    let amd = amd_order(n, ptr, idx)?;
    let mut perm = Vec::with_capacity(n);
    for p in [FIRST, SECOND, SEPARATOR] {
        perm.extend(amd.iter().copied().filter(|&i| part[i as usize] == p));
    }
    Some(Dissection { perm, part })
}

/// The lowest-numbered unknown of the largest connected component (the
/// first such component on a tie), in one sweep over all components;
/// `queue` is scratch.
fn largest_component(ptr: &[u32], idx: &[u32], n: usize, queue: &mut Vec<u32>) -> usize {
    let mut seen = vec![false; n];
    let (mut best, mut best_size) = (0usize, 0usize);
    for a in 0..n {
        if seen[a] {
            continue;
        }
        queue.clear();
        queue.push(a as u32);
        seen[a] = true;
        let mut head = 0;
        while head < queue.len() {
            let q = queue[head] as usize;
            head += 1;
            for &b in &idx[ptr[q] as usize..ptr[q + 1] as usize] {
                if !seen[b as usize] {
                    seen[b as usize] = true;
                    queue.push(b);
                }
            }
        }
        if queue.len() > best_size {
            (best, best_size) = (a, queue.len());
        }
        if 2 * best_size > n {
            break; // no other component can be larger
        }
    }
    best
}

/// Breadth-first levels from `start` into `level` (u32::MAX: not reached),
/// the visit order into `queue`; returns the lowest-numbered unknown of the
/// last level (deterministic).
fn bfs(ptr: &[u32], idx: &[u32], start: usize, level: &mut [u32], queue: &mut Vec<u32>) -> usize {
    level.fill(u32::MAX);
    queue.clear();
    level[start] = 0;
    queue.push(start as u32);
    let mut head = 0;
    while head < queue.len() {
        let a = queue[head] as usize;
        head += 1;
        for &b in &idx[ptr[a] as usize..ptr[a + 1] as usize] {
            if level[b as usize] == u32::MAX {
                level[b as usize] = level[a] + 1;
                queue.push(b);
            }
        }
    }
    let last = level[*queue.last().expect("start is reached") as usize];
    queue.iter().map(|&q| q as usize).filter(|&q| level[q] == last).min().expect("the last level is not empty")
}

/// The AMD order of the pattern: `perm[k]` is the unknown in place k.
fn amd_order(n: usize, ptr: &[u32], idx: &[u32]) -> Option<Vec<u32>> {
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, ptr, None, idx);
    let (mut fwd, mut inv) = (vec![0u32; n], vec![0u32; n]);
    let mut mem = MemBuffer::new(amd::order_scratch::<u32>(n, idx.len()));
    amd::order(&mut fwd, &mut inv, pattern, amd::Control::default(), MemStack::new(&mut mem)).ok()?;
    Some(fwd)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 5-point Laplacian pattern of an nx × ny grid (both triangles, diagonal).
    pub(crate) fn grid(nx: usize, ny: usize) -> (usize, Vec<u32>, Vec<u32>) {
        let n = nx * ny;
        let (mut ptr, mut idx) = (vec![0u32], Vec::new());
        for j in 0..ny {
            for i in 0..nx {
                let a = j * nx + i;
                let mut row = vec![a];
                if i > 0 {
                    row.push(a - 1);
                }
                if i + 1 < nx {
                    row.push(a + 1);
                }
                if j > 0 {
                    row.push(a - nx);
                }
                if j + 1 < ny {
                    row.push(a + nx);
                }
                row.sort_unstable();
                idx.extend(row.iter().map(|&b| b as u32));
                ptr.push(idx.len() as u32);
            }
        }
        (n, ptr, idx)
    }

    #[test]
    fn the_separator_cuts_a_channel_across_and_no_entry_joins_the_halves() {
        let (n, ptr, idx) = grid(60, 10);
        let d = dissect(n, &ptr, &idx).expect("a long channel splits");
        let mut seen = vec![false; n];
        for &i in &d.perm {
            assert!(!seen[i as usize], "perm is a permutation");
            seen[i as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
        let count = |p| d.part.iter().filter(|&&q| q == p).count();
        let (a, b, s) = (count(FIRST), count(SECOND), count(SEPARATOR));
        assert_eq!(a + b + s, n);
        // A BFS level of the 5-point grid from a corner is a diagonal (≤ 10 cells in 10 rows).
        assert!(s <= 10, "separator of {s} unknowns");
        assert!(a.abs_diff(b) <= 2 * s, "halves {a} and {b}");
        for i in 0..n {
            for &j in &idx[ptr[i] as usize..ptr[i + 1] as usize] {
                let (pi, pj) = (d.part[i], d.part[j as usize]);
                assert!(pi == SEPARATOR || pj == SEPARATOR || pi == pj, "entry ({i}, {j})");
            }
        }
        // The halves first, the separator last.
        let parts: Vec<u8> = d.perm.iter().map(|&i| d.part[i as usize]).collect();
        assert!(parts.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn a_small_component_holding_unknown_0_does_not_decide_the_split() {
        // Unknowns 0..4: a droplet of four; then a 60 × 10 channel.
        let (m, cptr, cidx) = grid(60, 10);
        let mut ptr = vec![0u32];
        let mut idx = Vec::new();
        for a in 0..4u32 {
            idx.extend((0..4u32).filter(|&b| b.abs_diff(a) <= 1));
            ptr.push(idx.len() as u32);
        }
        for a in 0..m {
            idx.extend(cidx[cptr[a] as usize..cptr[a + 1] as usize].iter().map(|&b| b + 4));
            ptr.push(idx.len() as u32);
        }
        let d = dissect(m + 4, &ptr, &idx).expect("the channel splits");
        assert!(d.part[..4].iter().all(|&p| p == SECOND), "the droplet joins the second half");
        let first = d.part.iter().filter(|&&p| p == FIRST).count();
        assert!(first > m / 3, "first half of {first}");
    }

    #[test]
    fn small_or_compact_systems_are_not_split() {
        let (n, ptr, idx) = grid(5, 5);
        assert!(dissect(n, &ptr, &idx).is_none());
        // Fully coupled: one BFS level holds everything but the start.
        let n = 100;
        let ptr: Vec<u32> = (0..=n as u32).map(|i| i * n as u32).collect();
        let idx: Vec<u32> = (0..n * n).map(|k| (k % n) as u32).collect();
        assert!(dissect(n, &ptr, &idx).is_none());
    }
}
