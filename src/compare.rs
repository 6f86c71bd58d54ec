//! `sphfsi compare CASE --pressure jacobi,cg,wcsph`: the same case once per
//! pressure solver, with a table of accuracy (against the case's analytic
//! solution, else against the most accurate run, CG if present), divergence
//! error, iterations per step, wall time and particle-steps per second,
//! written as CSV and Markdown, and the error history per solver as CSV for
//! `tools/plot_compare.py` (PNG).

use crate::analytic;
use crate::case::model::SolverKind;
use crate::sim::Simulation;
use anyhow::Context;
use sphfsi_io::csv::CsvWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Debug)]
pub struct SolverRun {
    pub solver: String,
    pub steps: u64,
    pub particles: usize,
    pub wall_seconds: f64,
    pub iterations_per_step: f64,
    /// Largest max|ρ/ρ0 − 1| over the output times.
    pub divergence_error: f64,
    /// Error at the end (analytic, or against the reference run).
    pub final_error: f64,
    /// Largest error over the output times (analytic only; else the final one).
    pub max_error: f64,
    /// (t, error or NaN, divergence error) at each output time.
    pub history: Vec<(f64, f64, f64)>,
    /// Final velocities by particle id, for the comparison against a reference run.
    velocity_by_id: Vec<(f64, f64)>,
}

impl SolverRun {
    pub fn particle_steps_per_second(&self) -> f64 {
        self.particles as f64 * self.steps as f64 / self.wall_seconds.max(1e-12)
    }
}

fn run_one(case_path: &Path, kind: SolverKind, t_end: Option<f64>) -> anyhow::Result<SolverRun> {
    let mut sim = Simulation::from_file(case_path)?;
    sim.set_solver(kind).map_err(|m| anyhow::anyhow!("--pressure {kind:?}: {m}"))?;
    let t_end = t_end.unwrap_or(sim.case.time.t_end);
    let every = sim.case.output.every.unwrap_or(t_end);
    let exact = sim.case.analytic.map(|a| a.kind);
    let u0 = sim.max_speed();
    let mut history = Vec::new();
    let started = Instant::now();
    let mut k = 1u64;
    loop {
        let mut target = (k as f64 * every).min(t_end);
        if t_end - target <= 1e-9 * every {
            target = t_end;
        }
        sim.advance_to(target, |_| {}).with_context(|| format!("solver {kind:?}"))?;
        let e = exact.map(|kd| analytic::error(kd, &sim, u0)).unwrap_or(f64::NAN);
        history.push((sim.t, e, sim.density_error()));
        if target >= t_end {
            break;
        }
        k += 1;
    }
    let wall = started.elapsed().as_secs_f64();
    let p = &sim.particles;
    let mut by_id = vec![(0.0, 0.0); p.len()];
    for i in 0..p.len() {
        by_id[p.id[i] as usize] = (p.u[i], p.v[i]);
    }
    let final_error = history.last().map(|h| h.1).unwrap_or(f64::NAN);
    Ok(SolverRun {
        solver: sim.stepper.solver.name().to_string(),
        steps: sim.step,
        particles: p.len(),
        wall_seconds: wall,
        iterations_per_step: sim.pressure_iterations as f64 / sim.step.max(1) as f64,
        divergence_error: history.iter().map(|h| h.2).fold(0.0, f64::max),
        final_error,
        max_error: history.iter().map(|h| h.1).fold(f64::NAN, f64::max),
        history,
        velocity_by_id: by_id,
    })
}

/// Runs the comparison and writes `compare.csv`, `compare.md` and
/// `compare_history.csv` into `out`. Returns the runs and whether the errors
/// are against an analytic solution.
pub fn compare(
    case_path: &Path,
    solvers: &[SolverKind],
    t_end: Option<f64>,
    out: &Path,
    quiet: bool,
) -> anyhow::Result<(Vec<SolverRun>, bool)> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut runs = Vec::new();
    for &k in solvers {
        if !quiet {
            eprintln!("running {} with --pressure {k:?} ...", case_path.display());
        }
        runs.push(run_one(case_path, k, t_end)?);
    }
    let analytic = runs.iter().any(|r| r.final_error.is_finite());
    if !analytic {
        // Against the most accurate run: CG (tightest tolerance) if present, else the first.
        let r = runs.iter().position(|r| r.solver == "cg").unwrap_or(0);
        let reference = runs[r].velocity_by_id.clone();
        let scale = reference.iter().map(|(u, v)| u.hypot(*v)).fold(0.0, f64::max).max(1e-300);
        for run in &mut runs {
            let e = run
                .velocity_by_id
                .iter()
                .zip(&reference)
                .map(|(a, b)| (a.0 - b.0).hypot(a.1 - b.1))
                .fold(0.0, f64::max)
                / scale;
            run.final_error = e;
            run.max_error = e;
        }
    }
    write_tables(out, &runs, analytic)?;
    Ok((runs, analytic))
}

fn write_tables(out: &Path, runs: &[SolverRun], analytic: bool) -> anyhow::Result<()> {
    let mut csv = CsvWriter::create(
        &out.join("compare.csv"),
        &[
            "solver",
            "final_error",
            "max_error",
            "divergence_error",
            "iterations_per_step",
            "wall_seconds",
            "particle_steps_per_second",
            "steps",
        ],
    )?;
    let mut md = String::new();
    md += &format!(
        "Errors are {}.\n\n| solver | final error | max error | max abs(rho/rho0 - 1) | iterations/step | wall s | particle-steps/s | steps |\n|---|---|---|---|---|---|---|---|\n",
        if analytic {
            "against the case's analytic solution"
        } else {
            "against the CG run (max velocity difference / max speed)"
        }
    );
    for r in runs {
        csv.labelled_row(
            &r.solver,
            &[
                r.final_error,
                r.max_error,
                r.divergence_error,
                r.iterations_per_step,
                r.wall_seconds,
                r.particle_steps_per_second(),
                r.steps as f64,
            ],
        )?;
        md += &format!(
            "| {} | {:.3e} | {:.3e} | {:.3e} | {:.1} | {:.2} | {:.3e} | {} |\n",
            r.solver,
            r.final_error,
            r.max_error,
            r.divergence_error,
            r.iterations_per_step,
            r.wall_seconds,
            r.particle_steps_per_second(),
            r.steps
        );
    }
    std::fs::write(out.join("compare.md"), &md)?;
    let mut hist = CsvWriter::create(&out.join("compare_history.csv"), &["solver", "t", "error", "divergence_error"])?;
    for r in runs {
        for &(t, e, d) in &r.history {
            hist.labelled_row(&r.solver, &[t, e, d])?;
        }
    }
    print!("{md}");
    Ok(())
}

/// Default output folder of a comparison: `runs/<case stem>-compare`.
pub fn default_out(case_path: &Path) -> PathBuf {
    let stem = case_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "case".into());
    PathBuf::from("runs").join(format!("{stem}-compare"))
}
