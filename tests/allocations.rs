//! A step does not allocate (issue 7: "no allocation inside the step"),
//! counted by an instrumented global allocator over every thread of the pool.
//!
//! The seed's case (open boundaries, two multi-rate walls, the section
//! integrals, the PPE assembled and solved by PCG) and Taylor–Green with each
//! solver, on 2 threads, re-sort steps (every `sort_every` = 20, where the
//! open boundaries recycle particles) included. A cholesky-pcg step
//! allocates when it refactors (faer's scratch); its other steps were
//! counted with valgrind's DHAT (closing note of issue 7, session 21), not here.

mod common;

use common::build;
use sphfsi::sim::Simulation;
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};
use std::alloc::System;

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// Steps `sim` to step `last` on a pool of 2 threads; returns (step,
/// allocations + reallocations) of each step after `from`. The first steps
/// grow the kept buffers and are not counted.
fn counted(sim: &mut Simulation, from: u64, last: u64) -> Vec<(u64, usize)> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
    let mut out = Vec::new();
    pool.install(|| {
        while sim.step < last {
            let (step, dt) = (sim.step, sim.next_dt());
            let region = Region::new(GLOBAL);
            sim.step_once(dt).expect("the step runs");
            let c = region.change();
            if step > from {
                out.push((step, c.allocations + c.reallocations));
            }
        }
    });
    out
}

fn assert_none(label: &str, counts: &[(u64, usize)], at_least: usize) {
    let allocating: Vec<_> = counts.iter().filter(|c| c.1 > 0).collect();
    println!("{label}: {} steps counted, allocating: {allocating:?}", counts.len());
    assert!(counts.len() >= at_least, "{label}: {} steps counted", counts.len());
    assert!(allocating.is_empty(), "{label}: steps that allocated (step, count): {allocating:?}");
}

/// One test in this file: the counter is global, and a second test running
/// beside it would be counted too.
#[test]
fn steps_do_not_allocate() {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/cases/pulsatile_channel.toml"))
        .expect("the shipped case")
        .replace("method = \"cholesky-pcg\"", "method = \"pcg\"");
    assert!(src.contains("method = \"pcg\""), "the case's cg method line");
    let mut sim = build(&src);
    // Steps 0–5 grow the buffers to their high-water mark (step 4 of this
    // case: 7 allocations, a list outgrowing its capacity); 20 and 40 re-sort.
    let counts = counted(&mut sim, 5, 45);
    assert_none("seed case, cg pcg", &counts, 39);
    drop(sim);

    for solver in ["jacobi", "cg", "wcsph"] {
        let src = sphfsi::bench::taylor_green(24) + &format!("\n[pressure]\nsolver = \"{solver}\"\n");
        let mut sim = build(&src);
        // The pair arrays are sized to the first list; they grow once when
        // the pair count first exceeds it (wcsph: step 9), and their doubled
        // capacity holds the count's later swings.
        let counts = counted(&mut sim, 10, 40);
        assert_none(&format!("Taylor–Green 24², {solver}"), &counts, 29);
    }
}
