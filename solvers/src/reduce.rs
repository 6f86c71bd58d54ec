//! Reductions in a fixed order: fixed-size chunks summed in parallel, then the
//! partial sums added sequentially, so the result does not depend on the
//! number of threads.

use rayon::prelude::*;

/// Chunk length of every parallel reduction (fixed: part of the result's definition).
pub const CHUNK: usize = 4096;

/// Σ x in a thread-count-independent order.
pub fn sum(x: &[f64]) -> f64 {
    let partial: Vec<f64> = x.par_chunks(CHUNK).map(|c| c.iter().sum::<f64>()).collect();
    partial.iter().sum()
}
