//! Criterion benches of the step's kernels, one at a time, on the Taylor–Green
//! case of `sphfsi bench` (`cargo bench -p sphfsi-benches`; a filter such as
//! `cargo bench -p sphfsi-benches -- neighbours` runs one group). Whole steps per
//! pressure solver are in `sphfsi bench`, which also reports iterations, the
//! time per phase and memory; these isolate the loops beneath them:
//! - `kernel`: the quintic W and ∇W factor (seed eq. 16) at 10⁴ radii;
//! - `neighbours`: the cell-list search (Morton-sorted particles), 200² particles;
//! - `pair_geometry`: x_ab, W_ab, F_ab for every entry of that list;
//! - `step`: one whole step of 50² particles per pressure solver (1 thread of
//!   the global pool unless RAYON_NUM_THREADS says otherwise).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use sphfsi::case::model::{CgMethodSpec, SolverKind};
use sphfsi::kernel;
use sphfsi::neighbours::{NeighbourList, NeighbourSearch};
use sphfsi::pairs::Pairs;
use sphfsi::sim::Simulation;
use std::hint::black_box;

/// The bench case at n × n, set up (initial state, particles in Morton order).
fn simulation(n: usize, solver: SolverKind, method: Option<CgMethodSpec>) -> Simulation {
    let src = sphfsi::bench::taylor_green(n);
    let mut case = sphfsi::case::parse(&src, "<bench>").expect("the bench case parses");
    if let Some(m) = method {
        case.pressure.cg.method = m;
    }
    let mut sim = Simulation::new(case, "<bench>", &src).expect("the bench case sets up");
    sim.set_solver(solver).expect("the bench case takes every solver");
    let dt = sim.next_dt();
    sim.step_once(dt).expect("a first step");
    sim
}

fn kernel_values(c: &mut Criterion) {
    let h = 0.01;
    let radii: Vec<f64> = (0..10_000).map(|i| 3.0 * h * i as f64 / 10_000.0).collect();
    c.bench_function("kernel/w_and_grad_factor_1e4", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for &r in &radii {
                let (w, f) = kernel::w_and_grad_factor(black_box(r), h);
                acc += w + f;
            }
            acc
        })
    });
    c.bench_function("kernel/scales_1e4", |b| {
        let s = kernel::Scales::new(h);
        b.iter(|| {
            let mut acc = 0.0;
            for &r in &radii {
                let (w, f) = s.w_and_grad_factor(black_box(r));
                acc += w + f;
            }
            acc
        })
    });
}

fn search_and_pairs(c: &mut Criterion) {
    let sim = simulation(200, SolverKind::Wcsph, None);
    let p = &sim.particles;
    let domain = sim.stepper.settings.domain;
    let mut search = NeighbourSearch::new();
    let mut nl = NeighbourList::default();
    c.bench_function("neighbours/build_200x200", |b| {
        b.iter(|| search.build(&p.x, &p.y, &p.h, kernel::SUPPORT, &domain, &mut nl).expect("finite positions"))
    });
    search.build(&p.x, &p.y, &p.h, kernel::SUPPORT, &domain, &mut nl).expect("finite positions");
    let mut pairs = Pairs::default();
    c.bench_function("pair_geometry/compute_200x200", |b| b.iter(|| pairs.compute(&nl, &p.x, &p.y, &p.h, &domain)));
}

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("step_50x50");
    g.sample_size(10);
    let variants = [
        ("wcsph", SolverKind::Wcsph, None),
        ("jacobi", SolverKind::Jacobi, None),
        ("cg:pcg", SolverKind::Cg, Some(CgMethodSpec::Pcg)),
        ("cg:amg-pcg", SolverKind::Cg, Some(CgMethodSpec::AmgPcg)),
    ];
    for (name, solver, method) in variants {
        let mut sim = simulation(50, solver, method);
        g.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| {
                let dt = sim.next_dt();
                sim.step_once(dt).expect("a bench step")
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(3));
    targets = kernel_values, search_and_pairs, steps
}
criterion_main!(benches);
