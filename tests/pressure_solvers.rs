//! Jacobi and CG solve the same pressure problem: from one frozen particle
//! configuration (Taylor–Green after 20 steps), one step with each solver
//! gives the same pressure field within the solvers' tolerances.

mod common;
use sphfsi::case::model::SolverKind;

fn pressure_after_one_step(src: &str, warmup: usize, kind: SolverKind, tol: f64) -> (Vec<f64>, u32) {
    let extra = format!(
        "\n[pressure.jacobi]\nomega = 0.9\ntolerance = {tol:e}\nmax_iterations = 200000\n[pressure.cg]\ntolerance = {tol:e}\n"
    );
    let src = strip_solver_tables(src) + &extra;
    let mut sim = common::build(&src);
    for _ in 0..warmup {
        let dt = sim.next_dt();
        sim.step_once(dt).unwrap();
    }
    sim.set_solver(kind).unwrap();
    let dt = sim.next_dt();
    let r = sim.step_once(dt).unwrap();
    assert!(r.pressure.converged, "{kind:?} did not converge: {:?}", r.pressure);
    // By particle id, so that the two runs line up whatever the sort order.
    let p = &sim.particles;
    let mut by_id = vec![0.0; p.len()];
    for i in 0..p.len() {
        by_id[p.id[i] as usize] = p.p[i];
    }
    (by_id, r.pressure.iterations)
}

/// Drops `[pressure.jacobi]` and `[pressure.cg]` tables so the test sets its own.
fn strip_solver_tables(src: &str) -> String {
    let mut out = String::new();
    let mut skip = false;
    for line in src.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            skip = t == "[pressure.jacobi]" || t == "[pressure.cg]";
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

fn rel_l2(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let n: f64 = b.iter().map(|y| y * y).sum();
    (d / n).sqrt()
}

#[test]
fn jacobi_and_cg_agree_on_a_frozen_configuration() {
    let tg = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green.toml"))
        .unwrap();
    let tol = 1e-8;
    // Warm up with Jacobi at the same tolerance, then one step with each solver from the same state.
    let (pj, itj) = pressure_after_one_step(&tg, 20, SolverKind::Jacobi, tol);
    let (pc, itc) = pressure_after_one_step(&tg, 20, SolverKind::Cg, tol);
    let d = rel_l2(&pj, &pc);
    eprintln!("Taylor–Green 50²: relative L2 difference {d:.3e} (Jacobi {itj} iterations, CG {itc})");
    assert!(d <= 10.0 * tol, "Jacobi and CG differ by {d:e} > 10 × {tol:e}");
}
