//! Small parallel helpers whose results do not depend on the thread count.

use rayon::prelude::*;

/// Elements per task of these helpers (fixed, so the split never depends on
/// the thread count; large enough that a task's overhead is small beside it).
pub const CHUNK: usize = 4096;

/// The smallest `i < len` with `pred(i)`, searched in parallel over fixed
/// chunks: each chunk finds its first, the smallest of those is the answer
/// (`position_first` of rayon checks a shared flag per element, which made a
/// scan of 10⁵ values several times slower than a sequential one).
pub fn first_where(len: usize, pred: impl Fn(usize) -> bool + Sync) -> Option<usize> {
    (0..len.div_ceil(CHUNK))
        .into_par_iter()
        .filter_map(|c| (c * CHUNK..((c + 1) * CHUNK).min(len)).find(|&i| pred(i)))
        .min()
}

/// `f(i0, block)` for the blocks of `CHUNK` elements of `out` in parallel,
/// `i0` the index of the block's first element: an element-wise update as
/// a sequential loop per block, which the compiler can vectorise (rayon's
/// per-element iterators did not, and cost several times the loop).
pub fn for_each_block<T: Send>(out: &mut [T], f: impl Fn(usize, &mut [T]) + Sync) {
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, block)| f(c * CHUNK, block));
}

/// [`for_each_block`] over two arrays of the same length at once.
pub fn for_each_block2<A: Send, B: Send>(a: &mut [A], b: &mut [B], f: impl Fn(usize, &mut [A], &mut [B]) + Sync) {
    assert_eq!(a.len(), b.len(), "for_each_block2: lengths differ");
    a.par_chunks_mut(CHUNK).zip(b.par_chunks_mut(CHUNK)).enumerate().for_each(|(c, (a, b))| f(c * CHUNK, a, b));
}

/// [`for_each_block`] over four arrays of the same length at once.
pub fn for_each_block4<T: Send>([a, b, c, d]: [&mut [T]; 4], f: impl Fn(usize, [&mut [T]; 4]) + Sync) {
    let n = a.len();
    assert!(b.len() == n && c.len() == n && d.len() == n, "for_each_block4: lengths differ");
    a.par_chunks_mut(CHUNK)
        .zip(b.par_chunks_mut(CHUNK))
        .zip(c.par_chunks_mut(CHUNK))
        .zip(d.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(k, (((a, b), c), d))| f(k * CHUNK, [a, b, c, d]));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_where_is_the_first_index() {
        let n = 3 * CHUNK + 17;
        for hits in [vec![], vec![5], vec![CHUNK + 3, 2], vec![n - 1, 2 * CHUNK], vec![0, n - 1]] {
            let want = hits.iter().copied().min();
            assert_eq!(first_where(n, |i| hits.contains(&i)), want, "{hits:?}");
        }
        assert_eq!(first_where(0, |_| true), None);
    }
}
