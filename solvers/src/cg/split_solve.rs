//! The triangular solves of a supernodal Cholesky factor LLᵀ (faer's) on two
//! threads, for a factor ordered by one dissection (`dissection.rs`): the
//! supernodes of each half touch only their own half and the separator, so
//!
//! forward, L y = b: the two halves' supernodes (each half in its own local
//! vector, its updates of separator rows into a buffer), then the buffers
//! added to the separator rows, then the separator's supernodes;
//! backward, Lᵀ x = y: the separator's supernodes, then the two halves.
//!
//! Each supernode is a dense column-major block [L_top; L_bot] (its columns,
//! then the rows of its pattern), as faer stores it: forward, x_top ←
//! L_top⁻¹ x_top and x[pattern] −= L_bot x_top; backward, x_top ← L_topᵀ⁻¹
//! (x_top − L_botᵀ x[pattern]). The arithmetic of every supernode, and the
//! order in which the buffers are added, are fixed, so the result does not
//! depend on the thread count (rayon::join runs the halves in turn on one
//! thread). It is the exact (LLᵀ)⁻¹ b up to rounding; `solve_matches_faers`
//! checks it against faer's solve.

use super::dissection::{FIRST, SECOND, SEPARATOR};
use faer::sparse::linalg::cholesky::{SymbolicCholesky, SymbolicCholeskyRaw};
use std::ops::{Add, AddAssign, Div, Mul, Sub, SubAssign};

/// f32 or f64: the factor's precision.
pub(super) trait Real:
    Copy
    + Default
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + AddAssign
    + SubAssign
{
}
impl Real for f32 {}
impl Real for f64 {}

/// One supernode: its first column in the vector its part works on, its
/// column and below-block row counts, where its pattern starts in the part's
/// row list and its block in the factor's values.
#[derive(Clone, Copy, Debug)]
struct Node {
    col: u32,
    ncols: u32,
    below: u32,
    rows: u32,
    val: u32,
}

/// The supernodes of one half (rows renumbered into its local vector: its own
/// unknowns, then the separator's) or of the separator (factor positions).
#[derive(Default)]
struct Part {
    nodes: Vec<Node>,
    rows: Vec<u32>,
    /// Factor positions of the local vector's entries (halves only).
    members: Vec<u32>,
    own: usize,
}

/// The schedule of the solves; None when the factor is not supernodal or does
/// not split as the dissection says (then faer's sequential solve is used).
pub(super) struct SplitSolve {
    /// Factor position k holds unknown `fwd[k]`.
    fwd: Vec<u32>,
    halves: [Part; 2],
    rest: Part,
    /// Factor positions of the separator unknowns, ascending.
    sep: Vec<u32>,
    max_below: usize,
}

/// The solves' vectors, kept between solves.
#[derive(Default)]
pub(super) struct SplitScratch<T> {
    y: Vec<T>,
    v: [Vec<T>; 2],
    tmp: [Vec<T>; 3],
}

impl SplitSolve {
    /// The schedule for `symbolic` (ordered by a dissection whose part of each
    /// unknown is `part`).
    pub(super) fn new(symbolic: &SymbolicCholesky<u32>, part: &[u8]) -> Option<SplitSolve> {
        let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else { return None };
        let n = symbolic.nrows();
        let fwd: Vec<u32> = symbolic.perm()?.arrays().0.to_vec();
        let class: Vec<u8> = fwd.iter().map(|&i| part[i as usize]).collect();
        let (begin, nnz, rptr, vptr) =
            (sn.supernode_begin(), sn.nnz_per_super(), sn.col_ptr_for_row_idx(), sn.col_ptr_for_val());
        let ns = sn.n_supernodes();
        // Part of each supernode: a half if all its columns are that half's, else the separator's.
        let mut owner = vec![SEPARATOR; ns];
        let mut node_of = vec![0u32; n];
        for s in 0..ns {
            let (lo, hi) = (begin[s] as usize, if s + 1 < ns { begin[s + 1] as usize } else { n });
            node_of[lo..hi].fill(s as u32);
            let c = class[lo];
            if c != SEPARATOR && class[lo..hi].iter().all(|&k| k == c) {
                owner[s] = c;
            }
        }
        // Local numbering of each half: its own positions, then the separator positions.
        let sep: Vec<u32> = (0..n as u32).filter(|&k| class[k as usize] == SEPARATOR).collect();
        let mut local = [vec![u32::MAX; n], vec![u32::MAX; n]];
        let mut halves: [Part; 2] = Default::default();
        for (h, c) in [FIRST, SECOND].into_iter().enumerate() {
            let members = &mut halves[h].members;
            members.extend((0..n as u32).filter(|&k| class[k as usize] == c));
            halves[h].own = members.len();
            members.extend_from_slice(&sep);
            for (j, &k) in members.iter().enumerate() {
                local[h][k as usize] = j as u32;
            }
        }
        let mut rest = Part::default();
        let mut max_below = 0;
        for s in 0..ns {
            let (lo, hi) = (begin[s] as usize, if s + 1 < ns { begin[s + 1] as usize } else { n });
            let pattern = &sn.row_idx()[rptr[s] as usize..][..nnz[s] as usize];
            max_below = max_below.max(pattern.len());
            let (part, map) = match owner[s] {
                SEPARATOR => (&mut rest, None),
                c => (&mut halves[c as usize], Some(&local[c as usize])),
            };
            let col = match map {
                Some(m) => m[lo],
                None => lo as u32,
            };
            part.nodes.push(Node {
                col,
                ncols: (hi - lo) as u32,
                below: pattern.len() as u32,
                rows: part.rows.len() as u32,
                val: vptr[s],
            });
            for &r in pattern {
                let r = r as usize;
                // The schedule holds if every update lands in the same part
                // (later) or in the separator's, which runs after the halves.
                let later = owner[node_of[r] as usize];
                match map {
                    Some(m) => {
                        if !(later == owner[s] || later == SEPARATOR) || m[r] == u32::MAX {
                            return None;
                        }
                        part.rows.push(m[r]);
                    }
                    None => {
                        if later != SEPARATOR {
                            return None;
                        }
                        part.rows.push(r as u32);
                    }
                }
            }
        }
        if halves.iter().any(|h| h.nodes.is_empty()) {
            return None;
        }
        Some(SplitSolve { fwd, halves, rest, sep, max_below })
    }

    /// rhs ← (LLᵀ)⁻¹ rhs for the factor `values` (rhs in the unknowns' order).
    pub(super) fn solve<T: Real>(&self, values: &[T], rhs: &mut [T], w: &mut SplitScratch<T>) {
        let n = self.fwd.len();
        let SplitScratch { y, v, tmp } = w;
        y.clear();
        y.extend(self.fwd.iter().map(|&i| rhs[i as usize]));
        for t in tmp.iter_mut() {
            t.resize(self.max_below, T::default());
        }
        let [t0, t1, t2] = tmp;
        // Forward: the halves, each on its own unknowns and a zeroed separator buffer.
        for (h, vh) in self.halves.iter().zip(v.iter_mut()) {
            vh.clear();
            vh.extend(h.members[..h.own].iter().map(|&k| y[k as usize]));
            vh.resize(h.members.len(), T::default());
        }
        let [v0, v1] = v;
        let ([h0, h1], sep) = (&self.halves, &self.sep);
        rayon::join(|| forward(h0, values, v0, t0), || forward(h1, values, v1, t1));
        for (h, vh) in self.halves.iter().zip([&*v0, &*v1]) {
            for (&k, &x) in h.members[..h.own].iter().zip(vh.iter()) {
                y[k as usize] = x;
            }
        }
        let (s0, s1) = (&v0[h0.own..], &v1[h1.own..]);
        for (j, &k) in sep.iter().enumerate() {
            // The buffers hold −Σ L_bot x_top of each half.
            y[k as usize] = y[k as usize] + s0[j] + s1[j];
        }
        forward(&self.rest, values, y, t2);
        backward(&self.rest, values, y, t2);
        // Backward: the halves, each reading the separator's final values.
        for (h, vh) in self.halves.iter().zip([&mut *v0, &mut *v1]) {
            vh.clear();
            vh.extend(h.members.iter().map(|&k| y[k as usize]));
        }
        rayon::join(|| backward(h0, values, v0, t0), || backward(h1, values, v1, t1));
        for (h, vh) in self.halves.iter().zip([&*v0, &*v1]) {
            for (&k, &x) in h.members[..h.own].iter().zip(vh.iter()) {
                y[k as usize] = x;
            }
        }
        for k in 0..n {
            rhs[self.fwd[k] as usize] = y[k];
        }
    }

    /// The number of unknowns.
    pub(super) fn n(&self) -> usize {
        self.fwd.len()
    }

    /// The unknowns in each part: first half, second half, separator.
    #[cfg(test)]
    pub(super) fn sizes(&self) -> [usize; 3] {
        [self.halves[0].own, self.halves[1].own, self.sep.len()]
    }
}

/// The block of supernode `nd` (column-major, ncols + below rows).
#[inline]
fn block<'a, T>(values: &'a [T], nd: &Node) -> &'a [T] {
    let nr = (nd.ncols + nd.below) as usize;
    &values[nd.val as usize..][..nr * nd.ncols as usize]
}

/// L y = b over the supernodes of `part`, in order, on its vector `x`.
fn forward<T: Real>(part: &Part, values: &[T], x: &mut [T], tmp: &mut [T]) {
    for nd in &part.nodes {
        let (c, nc, nb) = (nd.col as usize, nd.ncols as usize, nd.below as usize);
        let (l, nr) = (block(values, nd), nc + nb);
        let tmp = &mut tmp[..nb];
        tmp.fill(T::default());
        for k in 0..nc {
            let col = &l[k * nr..(k + 1) * nr];
            let xk = x[c + k] / col[k];
            x[c + k] = xk;
            for i in k + 1..nc {
                x[c + i] -= col[i] * xk;
            }
            for (t, &lv) in tmp.iter_mut().zip(&col[nc..]) {
                *t += lv * xk;
            }
        }
        for (&r, &t) in part.rows[nd.rows as usize..][..nb].iter().zip(tmp.iter()) {
            x[r as usize] -= t;
        }
    }
}

/// Lᵀ x = y over the supernodes of `part`, in reverse, on its vector `x`.
fn backward<T: Real>(part: &Part, values: &[T], x: &mut [T], tmp: &mut [T]) {
    for nd in part.nodes.iter().rev() {
        let (c, nc, nb) = (nd.col as usize, nd.ncols as usize, nd.below as usize);
        let (l, nr) = (block(values, nd), nc + nb);
        let tmp = &mut tmp[..nb];
        for (t, &r) in tmp.iter_mut().zip(&part.rows[nd.rows as usize..][..nb]) {
            *t = x[r as usize];
        }
        for k in (0..nc).rev() {
            let col = &l[k * nr..(k + 1) * nr];
            let s = x[c + k] - dot(&col[nc..], tmp) - dot(&col[k + 1..nc], &x[c + k + 1..c + nc]);
            x[c + k] = s / col[k];
        }
    }
}

/// aᵀ b in eight interleaved partial sums (vectorisable; a fixed order).
#[inline]
fn dot<T: Real>(a: &[T], b: &[T]) -> T {
    let mut acc = [T::default(); 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    for (i, (&x, &y)) in ra.iter().zip(rb).enumerate() {
        acc[i] += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

#[cfg(test)]
mod tests {
    use super::super::cholesky::{SymbolicCache, factorize, solve_in_place};
    use super::*;
    use faer::dyn_stack::{MemBuffer, StackReq};
    use faer::sparse::{SparseColMat, SymbolicSparseColMat};
    use faer::{Mat, MatMut};

    /// A channel-like SPD matrix: nx × ny points, every pair within `reach`
    /// cells coupled by −1/(1 + d²), the diagonal their sum plus 0.01.
    fn channel(nx: usize, ny: usize, reach: i64) -> SparseColMat<u32, f64> {
        let n = nx * ny;
        let (mut ptr, mut idx, mut val) = (vec![0u32], Vec::new(), Vec::new());
        for a in 0..n {
            let (ia, ja) = ((a % nx) as i64, (a / nx) as i64);
            let mut row = Vec::new();
            let mut diag = 0.01;
            for jb in (ja - reach).max(0)..=(ja + reach).min(ny as i64 - 1) {
                for ib in (ia - reach).max(0)..=(ia + reach).min(nx as i64 - 1) {
                    let d2 = ((ia - ib).pow(2) + (ja - jb).pow(2)) as f64;
                    if d2 > 0.0 && d2 <= (reach * reach) as f64 {
                        let w = 1.0 / (1.0 + d2);
                        row.push(((jb as usize * nx + ib as usize) as u32, -w));
                        diag += w;
                    }
                }
            }
            row.push((a as u32, diag));
            row.sort_by_key(|e| e.0);
            idx.extend(row.iter().map(|e| e.0));
            val.extend(row.iter().map(|e| e.1));
            ptr.push(idx.len() as u32);
        }
        SparseColMat::new(SymbolicSparseColMat::new_checked(n, n, ptr, None, idx), val)
    }

    #[test]
    fn solve_matches_faers() {
        let a = channel(120, 14, 3);
        let n = a.nrows();
        let mut cache = SymbolicCache::default();
        cache.set_dissect(true);
        let mut l = Vec::new();
        factorize(a.as_ref(), &mut cache, &mut l).unwrap();
        let split = cache.split_for_tests().expect("the channel splits");
        let [h0, h1, s] = split.sizes();
        assert_eq!(h0 + h1 + s, n);
        assert!(h0 > n / 3 && h1 > n / 3 && s < n / 10, "parts {h0}, {h1}, {s}");
        let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 / 1000.0 - 0.4).collect();
        // faer's own sequential solve of the same factor.
        let mut want = Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
        let symbolic = cache.symbolic_for_tests();
        let need = symbolic.solve_in_place_scratch::<f64>(1, faer::Par::Seq);
        let llt = faer::sparse::linalg::cholesky::LltRef::new(symbolic, &l);
        llt.solve_in_place_with_conj(
            faer::Conj::No,
            want.as_mut(),
            faer::Par::Seq,
            faer::dyn_stack::MemStack::new(&mut MemBuffer::new(need)),
        );
        let mut got = b.clone();
        let mut mem = MemBuffer::new(StackReq::EMPTY);
        let col = MatMut::from_column_major_slice_mut(&mut got, n, 1);
        solve_in_place(&cache, &l, col, &mut mem, &mut SplitScratch::default());
        let scale = (0..n).map(|i| want[(i, 0)].abs()).fold(0.0, f64::max);
        let err = (0..n).map(|i| (got[i] - want[(i, 0)]).abs()).fold(0.0, f64::max);
        assert!(err <= 1e-12 * scale, "split solve differs from faer's by {err:e} (scale {scale:e})");
        // And it solves A x = b.
        let mut ax = vec![0.0; n];
        for (j, &xj) in got.iter().enumerate() {
            for k in a.col_ptr()[j] as usize..a.col_ptr()[j + 1] as usize {
                ax[a.row_idx()[k] as usize] += a.val()[k] * xj;
            }
        }
        let res = ax.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
        assert!(res < 1e-10, "residual {res:e}");
        // f32, on two threads and on one: the same bits.
        let l32: Vec<f32> = l.iter().map(|&v| v as f32).collect();
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut x: Vec<f32> = b.iter().map(|&v| v as f32).collect();
                let mut mem = MemBuffer::new(StackReq::EMPTY);
                let col = MatMut::from_column_major_slice_mut(&mut x, n, 1);
                solve_in_place(&cache, &l32, col, &mut mem, &mut SplitScratch::default());
                x
            })
        };
        let (x1, x2) = (run(1), run(2));
        assert!(x1.iter().zip(&x2).all(|(p, q)| p.to_bits() == q.to_bits()), "thread count changed the bits");
        let err32 = (0..n).map(|i| (f64::from(x1[i]) - want[(i, 0)]).abs()).fold(0.0, f64::max);
        assert!(err32 <= 1e-4 * scale, "f32 solve off by {err32:e}");
    }

    /// An SPD matrix on the undirected `edges` of n unknowns (weights in
    /// (0.1, 1.1) from `seed`, diagonally dominant), both triangles.
    fn from_edges(n: usize, edges: &[(usize, usize)], seed: u64) -> SparseColMat<u32, f64> {
        let mut rows = vec![Vec::<(u32, f64)>::new(); n];
        let mut diag = vec![0.01; n];
        let mut set: Vec<(usize, usize)> =
            edges.iter().filter(|e| e.0 != e.1).map(|&(a, b)| (a.min(b), a.max(b))).collect();
        set.sort_unstable();
        set.dedup();
        for (k, &(a, b)) in set.iter().enumerate() {
            let w = 0.1 + ((k as u64 * 2654435761 + seed) % 1000) as f64 / 1000.0;
            rows[a].push((b as u32, -w));
            rows[b].push((a as u32, -w));
            diag[a] += w;
            diag[b] += w;
        }
        let (mut ptr, mut idx, mut val) = (vec![0u32], Vec::new(), Vec::new());
        for (a, row) in rows.iter_mut().enumerate() {
            row.push((a as u32, diag[a]));
            row.sort_by_key(|e| e.0);
            idx.extend(row.iter().map(|e| e.0));
            val.extend(row.iter().map(|e| e.1));
            ptr.push(idx.len() as u32);
        }
        SparseColMat::new(SymbolicSparseColMat::new_checked(n, n, ptr, None, idx), val)
    }

    /// Whether the dissected factor of `a` split, after checking its solve against faer's.
    fn split_solve_agrees(a: &SparseColMat<u32, f64>) -> bool {
        let n = a.nrows();
        let mut cache = SymbolicCache::default();
        cache.set_dissect(true);
        let mut l = Vec::new();
        factorize(a.as_ref(), &mut cache, &mut l).unwrap();
        let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 / 1000.0 - 0.4).collect();
        let symbolic = cache.symbolic_for_tests();
        let mut want = Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
        let need = symbolic.solve_in_place_scratch::<f64>(1, faer::Par::Seq);
        faer::sparse::linalg::cholesky::LltRef::new(symbolic, &l).solve_in_place_with_conj(
            faer::Conj::No,
            want.as_mut(),
            faer::Par::Seq,
            faer::dyn_stack::MemStack::new(&mut MemBuffer::new(need)),
        );
        let mut got = b;
        let col = MatMut::from_column_major_slice_mut(&mut got, n, 1);
        solve_in_place(&cache, &l, col, &mut MemBuffer::new(StackReq::EMPTY), &mut SplitScratch::default());
        let scale = (0..n).map(|i| want[(i, 0)].abs()).fold(0.0, f64::max);
        let err = (0..n).map(|i| (got[i] - want[(i, 0)]).abs()).fold(0.0, f64::max);
        assert!(err <= 1e-11 * scale, "n = {n}: {err:e} from faer's solve (scale {scale:e})");
        cache.split_for_tests().is_some()
    }

    #[test]
    fn awkward_graphs_split_or_fall_back_and_solve_right() {
        // Shuffled labels: unknown i is `shuffle(i)`.
        let shuffle = |n: usize| move |i: usize| (i * 7907 + 13) % n;
        let mut splits = 0;
        for n in [64, 97, 250, 601] {
            let s = shuffle(n);
            // Two or three disconnected bands.
            for parts in [2, 3] {
                let size = n / parts;
                let mut e = Vec::new();
                for c in 0..parts {
                    let (lo, hi) = (c * size, if c + 1 == parts { n } else { (c + 1) * size });
                    e.extend((lo..hi).flat_map(|a| (1..=3).filter(move |d| a + d < hi).map(move |d| (s(a), s(a + d)))));
                }
                splits += usize::from(split_solve_agrees(&from_edges(n, &e, 1)));
            }
            // A ring of reach 2, and a tree with hubs.
            let ring: Vec<_> = (0..n).flat_map(|a| (1..=2).map(move |d| (s(a), s((a + d) % n)))).collect();
            splits += usize::from(split_solve_agrees(&from_edges(n, &ring, 2)));
            let tree: Vec<_> =
                (1..n).map(|a| (s(a), s(if a % 7 == 0 { 0 } else { a - 1 - (a % 3).min(a - 1) }))).collect();
            splits += usize::from(split_solve_agrees(&from_edges(n, &tree, 3)));
            // A 2-wide strip with a quarter of the unknowns isolated and two long-range edges.
            let m = 3 * n / 4;
            let mut strip: Vec<_> = (0..m).flat_map(|a| [(a, a + 1), (a, a + 2)]).filter(|e| e.1 < m).collect();
            strip.extend([(0, m / 2), (m / 3, m - 1)]);
            let strip: Vec<_> = strip.into_iter().map(|(a, b)| (s(a), s(b))).collect();
            splits += usize::from(split_solve_agrees(&from_edges(n, &strip, 4)));
        }
        assert!(splits >= 10, "only {splits} of 20 split: the test no longer exercises the split solve");
    }
}
