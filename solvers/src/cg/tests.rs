//! Tests of the CG methods on synthetic PPE lattices: agreement with the direct solve, restarts, bad input.

use super::*;
use crate::{Jacobi, JacobiSettings, PoissonOperator};
use std::f64::consts::PI;

/// A synthetic SPH pressure problem (owned arrays).
#[derive(Clone)]
struct Synthetic {
    offsets: Vec<u32>,
    indices: Vec<u32>,
    coeff: Vec<f64>,
    rhs: Vec<f64>,
    dirichlet: Vec<bool>,
    weight: Vec<f64>,
    ids: Option<Vec<u32>>,
}

impl Synthetic {
    fn problem(&self) -> PressureProblem<'_> {
        PressureProblem {
            op: PoissonOperator { offsets: &self.offsets, indices: &self.indices, coeff: &self.coeff },
            rhs: &self.rhs,
            dirichlet: &self.dirichlet,
            weight: &self.weight,
            ids: self.ids.as_deref(),
        }
    }
}

/// dW/dr of the quintic spline of Morris et al. (1997), 2-D, support 3h:
/// W = 7/(478 π h²) [(3−s)⁵ − 6(2−s)⁵ + 15(1−s)⁵] (terms dropped where negative).
fn quintic_dw(r: f64, h: f64) -> f64 {
    let s = r / h;
    let sigma = 7.0 / (478.0 * PI * h * h);
    let t = |c: f64| if s < c { (c - s).powi(4) } else { 0.0 };
    sigma / h * (-5.0 * t(3.0) + 30.0 * t(2.0) - 75.0 * t(1.0))
}

/// Deterministic 64-bit LCG (Knuth's MMIX constants), uniform in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// nx × ny lattice, spacing dx, h = dx; the bottom three rows are "wall"
/// (ρ = 1100), the rest fluid (ρ = 1000), m = ρ dx². Periodic: minimum image
/// in both directions and no Dirichlet row (singular). Else the top layer is
/// Dirichlet. B_ab = −8 m_b/(ρ_a+ρ_b)² r W'(r)/(r² + 0.01 h²) (seed eq. 23/24).
fn lattice(nx: usize, ny: usize, periodic: bool, jitter: f64, seed: u64) -> Synthetic {
    let dx = 0.01;
    let h = dx;
    let (lx, ly) = (nx as f64 * dx, ny as f64 * dx);
    let mut rng = Lcg(seed);
    let n = nx * ny;
    let mut pos = Vec::with_capacity(n);
    let mut rho = Vec::with_capacity(n);
    let mut dirichlet = Vec::with_capacity(n);
    for j in 0..ny {
        for i in 0..nx {
            let mut x = (i as f64 + 0.5) * dx + jitter * dx * (rng.next() - 0.5);
            let mut y = (j as f64 + 0.5) * dx + jitter * dx * (rng.next() - 0.5);
            if periodic {
                x = x.rem_euclid(lx);
                y = y.rem_euclid(ly);
            }
            pos.push((x, y));
            rho.push(if j < 3 { 1100.0 } else { 1000.0 });
            dirichlet.push(!periodic && j == ny - 1);
        }
    }
    let weight: Vec<f64> = rho.iter().map(|r| r * dx * dx).collect();
    let rhs: Vec<f64> = pos
        .iter()
        .map(|&(x, y)| {
            let (u, v) = (2.0 * PI * x / lx, 2.0 * PI * y / ly);
            1e4 * (u.sin() * v.cos() + 0.5 * (2.0 * v + 0.3).cos() + 0.2)
        })
        .collect();
    // Cell list, cells ≥ 3h wide.
    let support = 3.0 * h;
    let ncx = ((lx / support).floor() as usize).max(1);
    let ncy = ((ly / support).floor() as usize).max(1);
    let cell_of = |(x, y): (f64, f64)| {
        let cx = ((x / lx * ncx as f64).floor().max(0.0) as usize).min(ncx - 1);
        let cy = ((y / ly * ncy as f64).floor().max(0.0) as usize).min(ncy - 1);
        (cx, cy)
    };
    let mut cells = vec![Vec::new(); ncx * ncy];
    for (a, &p) in pos.iter().enumerate() {
        let (cx, cy) = cell_of(p);
        cells[cy * ncx + cx].push(a);
    }
    let wrap = periodic && ncx >= 3 && ncy >= 3;
    assert!(!periodic || wrap, "periodic lattice too small for the cell list");
    let mut offsets = vec![0u32];
    let mut indices = Vec::new();
    let mut coeff = Vec::new();
    for a in 0..n {
        let (cx, cy) = cell_of(pos[a]);
        let mut nb = Vec::new();
        for dj in -1i64..=1 {
            for di in -1i64..=1 {
                let (mut qx, mut qy) = (cx as i64 + di, cy as i64 + dj);
                if wrap {
                    qx = qx.rem_euclid(ncx as i64);
                    qy = qy.rem_euclid(ncy as i64);
                } else if qx < 0 || qy < 0 || qx >= ncx as i64 || qy >= ncy as i64 {
                    continue;
                }
                nb.extend_from_slice(&cells[qy as usize * ncx + qx as usize]);
            }
        }
        nb.sort_unstable();
        for b in nb {
            if b == a {
                continue;
            }
            let (mut rx, mut ry) = (pos[a].0 - pos[b].0, pos[a].1 - pos[b].1);
            if periodic {
                rx -= lx * (rx / lx).round();
                ry -= ly * (ry / ly).round();
            }
            let r2 = rx * rx + ry * ry;
            let r = r2.sqrt();
            if r >= support {
                continue;
            }
            let s = rho[a] + rho[b];
            let c = -8.0 * weight[b] / (s * s) * (r * quintic_dw(r, h)) / (r2 + 0.01 * h * h);
            indices.push(b as u32);
            coeff.push(c);
        }
        offsets.push(indices.len() as u32);
    }
    Synthetic { offsets, indices, coeff, rhs, dirichlet, weight, ids: None }
}

fn settings(method: CgMethod, tolerance: f64) -> CgSettings {
    CgSettings {
        tolerance,
        max_iterations: 10_000,
        warm_start: false,
        method,
        refactor_iterations: DEFAULT_REFACTOR_ITERATIONS,
    }
}

fn solve_with(s: &Synthetic, set: CgSettings) -> (Vec<f64>, SolveStats) {
    let mut cg = ConjugateGradient::new(set);
    let mut p = vec![0.0; s.rhs.len()];
    let st = cg.solve(&s.problem(), &mut p).unwrap();
    (p, st)
}

fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let n: f64 = b.iter().map(|y| y * y).sum();
    (d / n).sqrt()
}

/// ‖m ∘ (b − A p)‖ / ‖m ∘ b‖ with b the consistent rhs, straight from the rows
/// (the m-scaled system CG solves), and the same without the m scaling.
fn residuals(s: &Synthetic, p: &[f64]) -> (f64, f64) {
    let prob = s.problem();
    let b = prob.consistent_rhs();
    let (mut num, mut den, mut num_u, mut den_u) = (0.0, 0.0, 0.0, 0.0);
    for a in 0..b.len() {
        if s.dirichlet[a] {
            continue;
        }
        let r: f64 = b[a] - prob.op.row(a).map(|k| s.coeff[k] * (p[a] - p[s.indices[k] as usize])).sum::<f64>();
        let m = s.weight[a];
        num += (m * r).powi(2);
        den += (m * b[a]).powi(2);
        num_u += r * r;
        den_u += b[a] * b[a];
    }
    ((num / den).sqrt(), (num_u / den_u).sqrt())
}

/// The three methods and Jacobi agree to 10 × the looser tolerance.
fn check_agreement(s: &Synthetic, label: &str) {
    let tol = 1e-10;
    let jacobi_tol = 1e-10;
    let (pcg, st_pcg) = solve_with(s, settings(CgMethod::Pcg, tol));
    let (fcg, st_fcg) = solve_with(s, settings(CgMethod::FaerCg, tol));
    let (chol, st_chol) = solve_with(s, settings(CgMethod::Cholesky, tol));
    let mut jac = Jacobi::new(JacobiSettings {
        omega: 0.9,
        tolerance: jacobi_tol,
        min_iterations: 1,
        max_iterations: 1_000_000,
        warm_start: false,
    });
    let mut pj = vec![0.0; s.rhs.len()];
    let st_j = jac.solve(&s.problem(), &mut pj).unwrap();
    eprintln!("{label}: pcg {st_pcg:?}\n  faer {st_fcg:?}\n  chol {st_chol:?}\n  jacobi {st_j:?}");
    assert!(st_pcg.converged && st_fcg.converged && st_chol.converged && st_j.converged);
    let bound = 10.0 * tol.max(jacobi_tol);
    let pairs = [
        ("pcg-chol", rel_diff(&pcg, &chol)),
        ("faer-chol", rel_diff(&fcg, &chol)),
        ("pcg-faer", rel_diff(&pcg, &fcg)),
        ("jacobi-chol", rel_diff(&pj, &chol)),
    ];
    eprintln!("  {pairs:?}");
    for (what, d) in pairs {
        assert!(d <= bound, "{label} {what}: relative difference {d:e} > {bound:e}");
    }
    for (what, p) in [("pcg", &pcg), ("faer", &fcg), ("chol", &chol)] {
        let (scaled, unscaled) = residuals(s, p);
        assert!(scaled <= tol * (1.0 + 1e-6) || what == "chol", "{label} {what}: residual {scaled:e}");
        assert!(unscaled <= 2.0 * tol || what == "chol", "{label} {what}: unscaled residual {unscaled:e}");
    }
}

#[test]
fn agree_with_dirichlet_top() {
    check_agreement(&lattice(24, 24, false, 0.0, 1), "dirichlet");
}

#[test]
fn agree_periodic_singular() {
    let s = lattice(24, 24, true, 0.0, 2);
    check_agreement(&s, "periodic");
    for method in [CgMethod::Pcg, CgMethod::FaerCg, CgMethod::Cholesky, CgMethod::CholeskyPcg, CgMethod::AmgPcg] {
        let tol = 1e-8;
        let (p, st) = solve_with(&s, settings(method, tol));
        let wm: f64 = p.iter().zip(&s.weight).map(|(p, m)| p * m).sum::<f64>() / s.weight.iter().sum::<f64>();
        let pmax = p.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
        assert!(wm.abs() <= 1e-13 * pmax, "{method:?}: weighted mean {wm:e} (max |P| {pmax:e})");
        let (scaled, _) = residuals(&s, &p);
        assert!(st.relative_residual <= tol && scaled <= tol * (1.0 + 1e-6), "{method:?}: {st:?}, {scaled:e}");
    }
}

/// AMG-PCG against Cholesky and against Jacobi-PCG on lattices of growing
/// size (jittered, wall rows of another density, Dirichlet top): the same
/// solution to 10·tol, a multilevel hierarchy, and iterations that grow
/// much more slowly than Jacobi-PCG's.
#[test]
fn amg_pcg_agrees_with_cholesky_in_few_iterations() {
    let tol = 1e-10;
    let mut counts = Vec::new();
    for n in [40, 80, 160] {
        let s = lattice(n, n, false, 0.4, 11);
        let (chol, _) = solve_with(&s, settings(CgMethod::Cholesky, tol));
        let (_, st_pcg) = solve_with(&s, settings(CgMethod::Pcg, tol));
        let sys = assemble(&s.problem()).unwrap();
        let t0 = std::time::Instant::now();
        let h = amg::Amg::new(&sys);
        eprintln!("{n}²: hierarchy (unknowns, entries) {:?} in {:?}", h.sizes(), t0.elapsed());
        let mut cg = ConjugateGradient::new(settings(CgMethod::AmgPcg, tol));
        let mut p = vec![0.0; s.rhs.len()];
        let st = cg.solve(&s.problem(), &mut p).unwrap();
        let levels = cg.last_report().amg_levels;
        let d = rel_diff(&p, &chol);
        eprintln!("{n}²: amg {st:?} ({levels} levels), jacobi-pcg {} its, |amg − chol| {d:e}", st_pcg.iterations);
        assert!(st.converged && d <= 10.0 * tol, "{n}²: {st:?}, {d:e}");
        let (scaled, _) = residuals(&s, &p);
        assert!(scaled <= tol * (1.0 + 1e-6), "{n}²: residual {scaled:e}");
        assert!(levels >= 2, "{n}²: {levels} levels");
        counts.push((st.iterations, st_pcg.iterations));
    }
    for (amg, jac) in &counts {
        assert!(4 * amg <= *jac, "AMG-PCG {amg} against Jacobi-PCG {jac} iterations");
    }
    // From 40² to 160² Jacobi-PCG's count grows about 4× (∝ n); AMG's far less.
    let (first, last) = (counts[0], counts[2]);
    assert!(2 * last.0 <= 3 * first.0, "AMG-PCG iterations grew {} -> {}", first.0, last.0);
}

#[test]
fn agree_jittered() {
    check_agreement(&lattice(24, 24, false, 0.4, 3), "jittered");
    check_agreement(&lattice(24, 24, true, 0.4, 4), "jittered periodic");
}

/// ‖e‖²_S = Σ_{pairs} (−S_ij)(e_i − e_j)² + Σ_i (Σ_j S_ij) e_i² (the second
/// sum vanishes when singular): blind to the constant null space, no cancellation.
fn a_norm_sq(sys: &System, e: &[f64]) -> f64 {
    let (ptr, idx, val) = (&sys.row_ptr, &sys.col_idx, &sys.val);
    let mut total = 0.0;
    for i in 0..sys.n() {
        let mut row_sum = 0.0;
        for k in ptr[i] as usize..ptr[i + 1] as usize {
            let j = idx[k] as usize;
            row_sum += val[k];
            if j > i {
                total += -val[k] * (e[i] - e[j]).powi(2);
            }
        }
        // Without Dirichlet rows Σ_j S_ij = 0 exactly; its round-off times the
        // constant in e (Cholesky pins a row, CG does not) would swamp the rest.
        if !sys.singular {
            total += row_sum * e[i] * e[i];
        }
    }
    total
}

/// CG minimises the S-norm of the error over the Krylov space, so it
/// decreases at every iteration (guaranteed, asserted). The preconditioned
/// residual sqrt(rᵀM⁻¹r) carries no such guarantee; it is reported, and
/// not asserted (it rose at some iterations on these problems).
#[test]
fn a_norm_of_error_decreases() {
    let cases = [
        ("dirichlet", lattice(24, 24, false, 0.0, 1)),
        ("periodic", lattice(24, 24, true, 0.0, 2)),
        ("jittered", lattice(24, 24, false, 0.4, 3)),
        ("jittered periodic", lattice(24, 24, true, 0.4, 4)),
    ];
    for (label, s) in &cases {
        let sys = assemble(&s.problem()).unwrap();
        let mut w = Work::default();
        let mut exact = vec![0.0; sys.n()];
        cholesky(&sys, &mut exact, &mut w, &mut SymbolicCache::default()).unwrap();
        let mut errs = Vec::new();
        let mut x = vec![0.0; sys.n()];
        let e0: Vec<f64> = x.iter().zip(&exact).map(|(a, b)| a - b).collect();
        errs.push(a_norm_sq(&sys, &e0).sqrt());
        let mut history = Vec::new();
        let out = pcg(&sys, &mut JacobiPreconditioner::default(), &mut x, 1e-10, 10_000, &mut w, &mut history, |xk| {
            let e: Vec<f64> = xk.iter().zip(&exact).map(|(a, b)| a - b).collect();
            errs.push(a_norm_sq(&sys, &e).sqrt());
        })
        .unwrap();
        assert!(out.converged);
        assert_eq!(history.len(), errs.len());
        for k in 1..errs.len() {
            assert!(errs[k] < errs[k - 1], "{label}: ‖e‖_S rose at iteration {k}: {:e} -> {:e}", errs[k - 1], errs[k]);
        }
        let rises: Vec<usize> = (1..history.len()).filter(|&k| history[k] > history[k - 1]).collect();
        eprintln!(
            "{label}: {} iterations, ‖e‖_S {:e} -> {:e}; sqrt(rᵀM⁻¹r) rose at {} of {} iterations {:?}",
            out.iterations,
            errs[0],
            errs[errs.len() - 1],
            rises.len(),
            history.len() - 1,
            &rises[..rises.len().min(12)]
        );
    }
}

/// The one-pass assembly (sorted rows) and the general one (the same rows
/// with a zero duplicate of each row's first entry, which the general
/// assembly merges exactly) give S and b bit for bit, and so does a
/// reassembly into the kept buffers on 1, 2 and 3 threads (the mirrors
/// are found in one chunk per thread).
#[test]
fn one_pass_and_general_assembly_agree_bit_for_bit() {
    for (label, s) in [("dirichlet", lattice(30, 30, false, 0.4, 5)), ("periodic", lattice(30, 30, true, 0.4, 6))] {
        let fast = assemble(&s.problem()).unwrap();
        let mut rev = s.clone();
        (rev.offsets, rev.indices, rev.coeff) = (vec![0], Vec::new(), Vec::new());
        for a in 0..s.offsets.len() - 1 {
            for k in s.offsets[a] as usize..s.offsets[a + 1] as usize {
                rev.indices.push(s.indices[k]);
                rev.coeff.push(s.coeff[k]);
                if k == s.offsets[a] as usize {
                    rev.indices.push(s.indices[k]);
                    rev.coeff.push(0.0);
                }
            }
            rev.offsets.push(rev.indices.len() as u32);
        }
        let general = assemble(&rev.problem()).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let same = |a: &System, b: &System| {
            a.row_ptr == b.row_ptr
                && a.col_idx == b.col_idx
                && bits(&a.val) == bits(&b.val)
                && bits(&a.inv_diag) == bits(&b.inv_diag)
                && bits(&a.b) == bits(&b.b)
                && a.rows == b.rows
                && a.keys == b.keys
        };
        assert!(same(&fast, &general), "{label}: one-pass and general assembly differ");
        // Entries outside every row (before the first, after the last) are not read.
        let mut padded = s.clone();
        padded.offsets.iter_mut().for_each(|o| *o += 2);
        padded.indices.splice(0..0, [7, 3]);
        padded.coeff.splice(0..0, [1.0, 2.0]);
        padded.indices.extend([1, 0]);
        padded.coeff.extend([3.0, 4.0]);
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let sys = pool.install(|| assemble(&padded.problem()).unwrap());
            assert!(same(&sys, &fast), "{label}, {threads} threads: entries outside the rows were read");
        }
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut asm = Assembly::default();
            pool.install(|| {
                asm.assemble(&rev.problem()).unwrap();
                asm.assemble(&s.problem()).unwrap();
            });
            assert!(same(&asm.sys, &fast), "{label}, {threads} threads: the kept buffers differ");
        }
    }
}

#[test]
fn warm_start_from_exact_solution() {
    for s in [lattice(24, 24, false, 0.4, 5), lattice(24, 24, true, 0.4, 6)] {
        let (exact, _) = solve_with(&s, settings(CgMethod::Cholesky, 1e-8));
        for method in [CgMethod::Pcg, CgMethod::FaerCg] {
            let mut cg = ConjugateGradient::new(CgSettings { warm_start: true, ..settings(method, 1e-8) });
            let mut p = exact.clone();
            let st = cg.solve(&s.problem(), &mut p).unwrap();
            assert!(st.converged && st.iterations <= 1, "{method:?}: {st:?}");
            assert!(rel_diff(&p, &exact) < 1e-8);
        }
    }
}

/// Identical bits with 1- and 2-thread pools (fixed-block reductions, row
/// gathers; faer's CG and Cholesky run with `Par::Seq`).
#[test]
fn results_are_thread_count_independent() {
    for (method, s) in [
        (CgMethod::Pcg, lattice(64, 64, false, 0.4, 7)),
        (CgMethod::Pcg, lattice(64, 64, true, 0.4, 8)),
        (CgMethod::FaerCg, lattice(64, 64, true, 0.4, 8)),
        (CgMethod::Cholesky, lattice(100, 100, true, 0.4, 8)),
        (CgMethod::AmgPcg, lattice(100, 100, false, 0.4, 7)),
        (CgMethod::AmgPcg, lattice(100, 100, true, 0.4, 8)),
    ] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut cg = ConjugateGradient::new(settings(method, 1e-10));
                let mut p = vec![0.0; s.rhs.len()];
                let st = cg.solve(&s.problem(), &mut p).unwrap();
                (p, st, cg.residual_history().to_vec())
            })
        };
        let (p1, st1, h1) = run(1);
        let (p2, st2, h2) = run(2);
        assert!(st1.converged && (st1.iterations > 10 || method == CgMethod::Cholesky));
        assert_eq!(st1, st2);
        assert!(p1.iter().zip(&p2).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert!(h1.iter().zip(&h2).all(|(a, b)| a.to_bits() == b.to_bits()) && h1.len() == h2.len());
    }
    // Cholesky-PCG: a factor, then PCG on a nearby matrix with it.
    let a = lattice(100, 100, false, 0.4, 9);
    let b = drifted(&a, 1e-3);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut cg =
                ConjugateGradient::new(CgSettings { warm_start: true, ..settings(CgMethod::CholeskyPcg, 1e-10) });
            let mut p = vec![0.0; a.rhs.len()];
            cg.solve(&a.problem(), &mut p).unwrap();
            let st = cg.solve(&b.problem(), &mut p).unwrap();
            (p, st)
        })
    };
    let ((p1, st1), (p2, st2)) = (run(1), run(2));
    assert!(st1.converged && st1.iterations > 0 && st1 == st2);
    assert!(p1.iter().zip(&p2).all(|(a, b)| a.to_bits() == b.to_bits()));
}

/// The symbolic analysis is reused while the pattern of S is unchanged
/// (new values, same neighbours), redone when it changes, and the
/// solutions are bit-for-bit those of a fresh solver.
#[test]
fn cholesky_reuses_its_analysis_for_an_unchanged_pattern() {
    let a = lattice(40, 40, false, 0.4, 11);
    let mut b = lattice(40, 40, false, 0.4, 11);
    for (k, c) in b.coeff.iter_mut().enumerate() {
        *c *= 1.0 + 0.01 * ((k % 7) as f64);
    }
    for (i, r) in b.rhs.iter_mut().enumerate() {
        *r *= 1.0 + 0.02 * ((i % 5) as f64);
    }
    let c = lattice(40, 40, false, 0.3, 12); // other jitter: other neighbours
    let mut cached = ConjugateGradient::new(settings(CgMethod::Cholesky, 1e-8));
    let mut reports = Vec::new();
    for s in [&a, &b, &c] {
        let mut p = vec![0.0; s.rhs.len()];
        cached.solve(&s.problem(), &mut p).unwrap();
        reports.push(*cached.last_report());
        let mut fresh = ConjugateGradient::new(settings(CgMethod::Cholesky, 1e-8));
        let mut q = vec![0.0; s.rhs.len()];
        fresh.solve(&s.problem(), &mut q).unwrap();
        assert!(p.iter().zip(&q).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    assert_eq!(a.indices, b.indices);
    assert_ne!(a.indices, c.indices);
    let counts: Vec<(u64, u64)> = reports.iter().map(|r| (r.symbolic_analyses, r.symbolic_reuses)).collect();
    assert_eq!(counts, [(1, 0), (1, 1), (2, 1)]);
}

fn all_methods() -> [ConjugateGradient; 5] {
    [CgMethod::Pcg, CgMethod::FaerCg, CgMethod::Cholesky, CgMethod::CholeskyPcg, CgMethod::AmgPcg]
        .map(|m| ConjugateGradient::new(settings(m, 1e-8)))
}

#[test]
fn malformed_input_is_an_error() {
    let base = lattice(8, 8, false, 0.0, 9);
    let n = base.rhs.len();
    type Edit = Box<dyn Fn(&mut Synthetic)>;
    let edits: Vec<(&str, Edit)> = vec![
        ("rhs length", Box::new(|s| s.rhs.pop().map(drop).unwrap_or(()))),
        ("index out of range", Box::new(move |s| s.indices[3] = n as u32)),
        ("negative coefficient", Box::new(|s| s.coeff[5] = -1.0)),
        ("NaN coefficient", Box::new(|s| s.coeff[5] = f64::NAN)),
        ("decreasing offsets", Box::new(|s| s.offsets[4] = s.offsets[6])),
        ("offsets past the end", Box::new(|s| *s.offsets.last_mut().unwrap() += 1)),
        ("zero weight", Box::new(|s| s.weight[2] = 0.0)),
        ("NaN rhs", Box::new(|s| s.rhs[2] = f64::NAN)),
        ("indices/coeff length", Box::new(|s| s.coeff.truncate(s.coeff.len() - 1))),
    ];
    for (what, edit) in &edits {
        let mut s = lattice(8, 8, false, 0.0, 9);
        edit(&mut s);
        for mut cg in all_methods() {
            let mut p = vec![0.0; n];
            let r = cg.solve(&s.problem(), &mut p);
            assert!(matches!(r, Err(SolveError::Malformed(_))), "{what}: {r:?}");
        }
    }
    for mut cg in all_methods() {
        let mut p = vec![0.0; n + 1];
        assert!(matches!(cg.solve(&base.problem(), &mut p), Err(SolveError::Malformed(_))));
    }
    // m_a B_ab overflows: non-finite, reported, no panic.
    let mut s = lattice(8, 8, false, 0.0, 9);
    s.coeff.iter_mut().for_each(|c| *c *= 1e300);
    s.weight.iter_mut().for_each(|m| *m *= 1e300);
    for mut cg in all_methods() {
        let mut p = vec![0.0; n];
        let r = cg.solve(&s.problem(), &mut p);
        assert!(matches!(r, Err(SolveError::NonFinite { .. })), "overflow: {r:?}");
    }
}

#[test]
fn asymmetric_input_is_symmetrised_in_release() {
    let s = lattice(16, 16, false, 0.3, 10);
    let mut cg = ConjugateGradient::new(settings(CgMethod::Pcg, 1e-8));
    let mut p = vec![0.0; s.rhs.len()];
    cg.solve(&s.problem(), &mut p).unwrap();
    assert!(cg.last_asymmetry() < 1e-14, "lattice asymmetry {:e}", cg.last_asymmetry());
    let mut bad = lattice(16, 16, false, 0.3, 10);
    let k = bad.offsets[40] as usize;
    bad.coeff[k] *= 1.0 + 1e-6;
    let r = cg.solve(&bad.problem(), &mut p);
    if cfg!(debug_assertions) {
        assert!(matches!(r, Err(SolveError::Malformed(_))), "{r:?}");
    } else {
        assert!(r.unwrap().converged);
        let a = cg.last_asymmetry();
        assert!((a - 1e-6).abs() < 1e-8, "asymmetry {a:e}");
    }
}

#[test]
fn degenerate_problems() {
    // Empty problem.
    let empty = Synthetic {
        offsets: vec![0],
        indices: vec![],
        coeff: vec![],
        rhs: vec![],
        dirichlet: vec![],
        weight: vec![],
        ids: None,
    };
    for mut cg in all_methods() {
        assert!(cg.solve(&empty.problem(), &mut []).unwrap().converged);
    }
    // All rows Dirichlet; zero rhs; an isolated particle.
    let mut all_dir = lattice(8, 8, false, 0.0, 11);
    all_dir.dirichlet.fill(true);
    let mut zero = lattice(12, 12, true, 0.0, 11);
    zero.rhs.fill(0.0);
    for s in [&all_dir, &zero] {
        for mut cg in all_methods() {
            let mut p = vec![1.0; s.rhs.len()];
            let st = cg.solve(&s.problem(), &mut p).unwrap();
            assert!(st.converged && st.iterations == 0 && p.iter().all(|&x| x == 0.0), "{st:?}");
        }
    }
    let mut iso = lattice(12, 12, false, 0.0, 12);
    let a = 40;
    let (lo, hi) = (iso.offsets[a] as usize, iso.offsets[a + 1] as usize);
    iso.coeff[lo..hi].fill(0.0);
    for b in 0..iso.rhs.len() {
        for k in iso.offsets[b] as usize..iso.offsets[b + 1] as usize {
            if iso.indices[k] as usize == a {
                iso.coeff[k] = 0.0;
            }
        }
    }
    let (pc, st) = solve_with(&iso, settings(CgMethod::Cholesky, 1e-10));
    let (pp, sp) = solve_with(&iso, settings(CgMethod::Pcg, 1e-10));
    assert!(st.converged && sp.converged && pc[a] == 0.0 && pp[a] == 0.0);
    assert!(rel_diff(&pp, &pc) < 1e-9);
}

/// `s` with its coefficients scaled by a factor symmetric in (a, b) and its
/// right-hand side perturbed: the same pattern, a nearby matrix.
fn drifted(s: &Synthetic, amount: f64) -> Synthetic {
    let mut d = Synthetic {
        offsets: s.offsets.clone(),
        indices: s.indices.clone(),
        coeff: s.coeff.clone(),
        rhs: s.rhs.clone(),
        dirichlet: s.dirichlet.clone(),
        weight: s.weight.clone(),
        ids: s.ids.clone(),
    };
    for a in 0..d.rhs.len() {
        for k in d.offsets[a] as usize..d.offsets[a + 1] as usize {
            let b = d.indices[k] as usize;
            d.coeff[k] *= 1.0 + amount * (((a + b) % 7) as f64 - 3.0);
        }
        d.rhs[a] *= 1.0 + amount * ((a % 5) as f64 - 2.0);
    }
    d
}

#[test]
fn cholesky_pcg_keeps_its_factor_for_nearby_matrices_and_agrees_with_cholesky() {
    let tol = 1e-10;
    let a = lattice(40, 40, false, 0.4, 11);
    let b = drifted(&a, 1e-3);
    let c = drifted(&a, 3e-3);
    let mut reused = ConjugateGradient::new(CgSettings { warm_start: true, ..settings(CgMethod::CholeskyPcg, tol) });
    let mut p = vec![0.0; a.rhs.len()];
    let mut seen = Vec::new();
    for s in [&a, &b, &c] {
        let st = reused.solve(&s.problem(), &mut p).unwrap();
        let (exact, _) = solve_with(s, settings(CgMethod::Cholesky, tol));
        let d = rel_diff(&p, &exact);
        assert!(st.converged && d <= 10.0 * tol, "{st:?}: {d:e} from Cholesky");
        let (scaled, _) = residuals(s, &p);
        assert!(scaled <= tol * (1.0 + 1e-6), "residual {scaled:e}");
        seen.push((st.iterations, reused.last_report().factorisations));
    }
    eprintln!("(iterations, factorisations): {seen:?}");
    // The first solve factors; the nearby matrices reuse that factor.
    assert_eq!(seen[0], (0, 1));
    for &(it, f) in &seen[1..] {
        assert!(f == 1 && it > 0 && it <= DEFAULT_REFACTOR_ITERATIONS, "{seen:?}");
    }
    // Other unknowns (rows turned Dirichlet): the factor preconditions the
    // shared ones, Jacobi the rest; no new factorisation.
    let mut e = drifted(&a, 1e-3);
    for r in [100, 101, 740] {
        e.dirichlet[r] = true;
    }
    let st = reused.solve(&e.problem(), &mut p).unwrap();
    let (exact, _) = solve_with(&e, settings(CgMethod::Cholesky, tol));
    eprintln!("three rows turned Dirichlet: {st:?}");
    assert!(st.converged && rel_diff(&p, &exact) <= 10.0 * tol);
    assert!(st.iterations <= DEFAULT_REFACTOR_ITERATIONS && reused.last_report().factorisations == 1, "{st:?}");
    // Back to the first unknowns: the factor's own again.
    let st = reused.solve(&c.problem(), &mut p).unwrap();
    assert!(st.converged && reused.last_report().factorisations == 1, "{st:?}");
    // Other neighbours: PCG gives up after `refactor_iterations` and refactors.
    let far = lattice(40, 40, false, 0.3, 12);
    let mut capped = ConjugateGradient::new(CgSettings {
        warm_start: true,
        refactor_iterations: 2,
        ..settings(CgMethod::CholeskyPcg, tol)
    });
    let mut q = vec![0.0; a.rhs.len()];
    capped.solve(&a.problem(), &mut q).unwrap();
    let st = capped.solve(&far.problem(), &mut q).unwrap();
    let (exact, _) = solve_with(&far, settings(CgMethod::Cholesky, tol));
    assert_eq!((st.iterations, capped.last_report().factorisations), (2, 2));
    // Solved directly by the new factor (its own ordering: round-off from Cholesky's).
    let d = rel_diff(&q, &exact);
    assert!(d <= 1e-12, "refactored solve {d:e} from Cholesky");
    // Too few unknowns shared (fewer than half: other ids for 60 % of the
    // rows, as if those particles were new): refactored at once.
    let n = a.rhs.len();
    let mut g = drifted(&a, 1e-3);
    g.ids = Some((0..n as u32).map(|i| if (i as usize) < 6 * n / 10 { i + 1_000_000 } else { i }).collect());
    let st = capped.solve(&g.problem(), &mut q).unwrap();
    assert_eq!((st.iterations, capped.last_report().factorisations), (0, 3));
}

/// `s` with its rows re-ordered, new row i = old row perm[i], and ids = the old rows.
fn permuted(s: &Synthetic, perm: &[usize]) -> Synthetic {
    let mut inv = vec![0u32; perm.len()];
    for (i, &o) in perm.iter().enumerate() {
        inv[o] = i as u32;
    }
    let (mut offsets, mut indices, mut coeff) = (vec![0u32], Vec::new(), Vec::new());
    for &o in perm {
        let mut row: Vec<(u32, f64)> = (s.offsets[o] as usize..s.offsets[o + 1] as usize)
            .map(|k| (inv[s.indices[k] as usize], s.coeff[k]))
            .collect();
        row.sort_unstable_by_key(|e| e.0);
        indices.extend(row.iter().map(|e| e.0));
        coeff.extend(row.iter().map(|e| e.1));
        offsets.push(indices.len() as u32);
    }
    Synthetic {
        offsets,
        indices,
        coeff,
        rhs: perm.iter().map(|&o| s.rhs[o]).collect(),
        dirichlet: perm.iter().map(|&o| s.dirichlet[o]).collect(),
        weight: perm.iter().map(|&o| s.weight[o]).collect(),
        ids: Some(perm.iter().map(|&o| o as u32).collect()),
    }
}

#[test]
fn cholesky_pcg_follows_its_unknowns_through_a_reordering() {
    let tol = 1e-10;
    let a = lattice(30, 30, false, 0.4, 7);
    let b = drifted(&a, 1e-3);
    let n = a.rhs.len();
    // A fixed scramble of the rows (a multiplicative permutation of 0..n).
    let perm: Vec<usize> = (0..n).map(|i| (i * 7 + 3) % n).collect();
    assert_eq!(
        {
            let mut q = perm.clone();
            q.sort_unstable();
            q
        },
        (0..n).collect::<Vec<_>>()
    );
    let bp = permuted(&b, &perm);
    let mut reused = ConjugateGradient::new(CgSettings { warm_start: true, ..settings(CgMethod::CholeskyPcg, tol) });
    let mut p = vec![0.0; n];
    reused.solve(&a.problem(), &mut p).unwrap();
    // The warm start follows the particles too (as the step's pressure field does).
    let mut pp: Vec<f64> = perm.iter().map(|&o| p[o]).collect();
    let st = reused.solve(&bp.problem(), &mut pp).unwrap();
    eprintln!("re-ordered: {st:?}");
    assert!(st.converged && st.iterations > 0 && st.iterations <= 4, "{st:?}");
    assert_eq!(reused.last_report().factorisations, 1);
    let (exact, _) = solve_with(&b, settings(CgMethod::Cholesky, tol));
    let back: Vec<f64> = {
        let mut v = vec![0.0; n];
        for (i, &o) in perm.iter().enumerate() {
            v[o] = pp[i];
        }
        v
    };
    assert!(rel_diff(&back, &exact) <= 10.0 * tol, "{:e}", rel_diff(&back, &exact));
}

/// A damaged solver state (a column index out of range, a value missing):
/// an error, no panic.
fn refuses_damaged(set: CgSettings, state: SolverState) {
    let mut bad = state.clone();
    bad.u32_arrays[2].1[3] = 1_000_000;
    assert!(matches!(ConjugateGradient::new(set).restore_state(&bad), Err(SolveError::Malformed(_))));
    let mut short = state;
    short.f64_arrays[0].1.pop();
    assert!(matches!(ConjugateGradient::new(set).restore_state(&short), Err(SolveError::Malformed(_))));
}

#[test]
fn amg_pcg_keeps_its_hierarchy_and_restores_it_bit_for_bit() {
    let a = lattice(30, 30, false, 0.4, 5);
    let b = drifted(&a, 2e-3);
    let set = CgSettings { warm_start: true, ..settings(CgMethod::AmgPcg, 1e-10) };
    let mut straight = ConjugateGradient::new(set);
    let mut p = vec![0.0; a.rhs.len()];
    let st0 = straight.solve(&a.problem(), &mut p).unwrap();
    let state = straight.state();
    assert_eq!((state.u32_arrays.len(), state.f64_arrays.len()), (4, 1));
    let p_mid = p.clone();
    let st1 = straight.solve(&b.problem(), &mut p).unwrap();
    // The drifted system is preconditioned by a's hierarchy: one build.
    assert_eq!(straight.last_report().amg_builds, 1);
    eprintln!("amg-pcg kept: {st0:?} then {st1:?}");
    assert!(st1.converged && st1.iterations <= st0.iterations + (st0.iterations / 4).max(2), "{st1:?}");
    let (exact, _) = solve_with(&b, settings(CgMethod::Cholesky, 1e-10));
    assert!(rel_diff(&p, &exact) <= 1e-8, "{:e}", rel_diff(&p, &exact));
    let mut resumed = ConjugateGradient::new(set);
    resumed.restore_state(&state).unwrap();
    let mut q = p_mid;
    let st2 = resumed.solve(&b.problem(), &mut q).unwrap();
    assert!(st1 == st2 && p.iter().zip(&q).all(|(x, y)| x.to_bits() == y.to_bits()));
    refuses_damaged(set, state);
}

#[test]
fn cholesky_pcg_state_restores_the_factor_bit_for_bit() {
    let a = lattice(30, 30, false, 0.4, 5);
    let b = drifted(&a, 2e-3);
    let set = CgSettings { warm_start: true, ..settings(CgMethod::CholeskyPcg, 1e-10) };
    let mut straight = ConjugateGradient::new(set);
    let mut p = vec![0.0; a.rhs.len()];
    straight.solve(&a.problem(), &mut p).unwrap();
    let state = straight.state();
    assert_eq!(state.u32_arrays.len(), 3);
    let p_mid = p.clone();
    let st1 = straight.solve(&b.problem(), &mut p).unwrap();
    let mut resumed = ConjugateGradient::new(set);
    resumed.restore_state(&state).unwrap();
    let mut q = p_mid;
    let st2 = resumed.solve(&b.problem(), &mut q).unwrap();
    assert!(st1.iterations > 0 && st1 == st2);
    assert!(p.iter().zip(&q).all(|(x, y)| x.to_bits() == y.to_bits()));
    // A fresh solver without the state refactors: another result, in the last bits.
    assert_eq!(ConjugateGradient::new(set).state(), SolverState::default());
    refuses_damaged(set, state);
}

/// The solver resumed from `state` solves `next` from `p0` to the bits of
/// the uninterrupted solver `straight`.
fn resumes_exactly(straight: &mut ConjugateGradient, state: &SolverState, next: &Synthetic, p0: &[f64]) {
    let mut p = p0.to_vec();
    straight.solve(&next.problem(), &mut p).unwrap();
    let mut resumed = ConjugateGradient::new(straight.settings);
    resumed.restore_state(state).unwrap();
    let mut q = p0.to_vec();
    resumed.solve(&next.problem(), &mut q).unwrap();
    let differ = p.iter().zip(&q).filter(|(x, y)| x.to_bits() != y.to_bits()).count();
    assert_eq!(differ, 0, "{differ} of {} pressures differ after the restart", p.len());
}

#[test]
fn cholesky_pcg_resumes_exactly_after_singular_steps() {
    // Found in review: the kept factor's ordering must not depend on what
    // the solver met before (a singular step solved directly leaves no
    // state to resume from; a singular system's pinned pattern can equal
    // the next one's).
    let set = CgSettings { warm_start: true, ..settings(CgMethod::CholeskyPcg, 1e-10) };
    let (a, s) = (lattice(40, 12, false, 0.3, 5), lattice(60, 12, true, 0.3, 7));
    let mut straight = ConjugateGradient::new(set);
    straight.solve(&a.problem(), &mut vec![0.0; a.rhs.len()]).unwrap();
    let mut p = vec![0.0; s.rhs.len()];
    straight.solve(&s.problem(), &mut p).unwrap();
    let state = straight.state();
    resumes_exactly(&mut straight, &state, &drifted(&s, 2e-3), &p);
    // A periodic (singular) system, then the same with unknown 0 Dirichlet.
    let mut t = s.clone();
    t.dirichlet[0] = true;
    let mut straight = ConjugateGradient::new(set);
    let mut p = vec![0.0; s.rhs.len()];
    straight.solve(&s.problem(), &mut p).unwrap();
    straight.solve(&t.problem(), &mut p).unwrap();
    let state = straight.state();
    resumes_exactly(&mut straight, &state, &drifted(&t, 2e-3), &p);
}

/// The kept hierarchy serves systems whose unknowns are not the build's,
/// through the ids (`kept_amg.rs`): re-ordered rows, and 1 % of the ids
/// replaced (particles recycled by an open boundary: a block of rows, or
/// rows scattered through the lattice), take no new build and agree with
/// the direct solve; with 5 % replaced (fewer than `SHARED` shared) the
/// hierarchy is rebuilt. Every solve stays within the kept hierarchy's own
/// bound on iterations (the fresh build's 19 + 4): re-ordered and scattered
/// 19, the block 21 (31 and 35 with the new unknowns on their diagonal
/// alone, before they were spread over their neighbours).
#[test]
fn amg_pcg_follows_its_unknowns_through_new_ids() {
    let a = lattice(30, 30, false, 0.4, 5);
    let n = a.rhs.len();
    let set = CgSettings { warm_start: false, ..settings(CgMethod::AmgPcg, 1e-10) };
    let mut cg = ConjugateGradient::new(set);
    let mut p = vec![0.0; n];
    let st0 = cg.solve(&a.problem(), &mut p).unwrap();
    let perm: Vec<usize> = (0..n).map(|i| (i * 7 + 3) % n).collect();
    let bound = st0.iterations + (st0.iterations / 4).max(2);
    let renamed = |new: &dyn Fn(usize) -> bool| {
        let mut s = drifted(&a, 2e-3);
        s.ids = Some((0..n as u32).map(|i| if new(i as usize) { i + 1_000_000 } else { i }).collect());
        s
    };
    let cases: [(&str, Synthetic, u64, u32); 4] = [
        ("re-ordered", permuted(&drifted(&a, 2e-3), &perm), 1, bound),
        ("1 % new ids in a block", renamed(&|i| (n / 2..n / 2 + n / 100).contains(&i)), 1, bound),
        ("1 % new ids scattered", renamed(&|i| i % 100 == 0), 1, bound),
        ("5 % new ids", renamed(&|i| i % 100 < 5), 2, bound),
    ];
    for (label, s, builds, most) in cases {
        let mut cg = ConjugateGradient::new(set);
        let mut p = vec![0.0; n];
        cg.solve(&a.problem(), &mut p).unwrap();
        let mut p = vec![0.0; n];
        let st = cg.solve(&s.problem(), &mut p).unwrap();
        eprintln!("{label}: {st:?} (first solve {st0:?})");
        assert_eq!(cg.last_report().amg_builds, builds, "{label}");
        assert!(st.converged && st.iterations <= most, "{label}: {st:?}");
        let (exact, _) = solve_with(&s, settings(CgMethod::Cholesky, 1e-10));
        assert!(rel_diff(&p, &exact) <= 1e-8, "{label}: {:e}", rel_diff(&p, &exact));
    }
}
