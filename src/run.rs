//! `sphfsi run`: a case from start to end time, with diagnostics and probes
//! written as CSV at the output cadence and a progress bar.

use crate::case::model::SolverKind;
use crate::probes;
use crate::sim::Simulation;
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use sphfsi_io::csv::CsvWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub out: Option<PathBuf>,
    pub t_end: Option<f64>,
    pub force: bool,
    pub pressure: Option<SolverKind>,
    pub quiet: bool,
}

#[derive(Clone, Debug)]
pub struct RunSummary {
    pub out: PathBuf,
    pub steps: u64,
    pub particles: usize,
    pub fluid_particles: usize,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    pub mean_pressure_iterations: f64,
    pub t: f64,
}

/// Output folder: `--out`, else `runs/<case file stem>`. An existing folder is
/// refused unless `force`.
fn prepare_out(case_path: &Path, opts: &RunOptions) -> anyhow::Result<PathBuf> {
    let out = opts.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(case_path.file_stem().map(|s| s.to_os_string()).unwrap_or_else(|| "run".into()))
    });
    if out.exists() {
        if !opts.force {
            bail!("output folder {} exists; choose another with --out or overwrite it with --force", out.display());
        }
        std::fs::remove_dir_all(&out).with_context(|| format!("cannot clear {}", out.display()))?;
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    Ok(out)
}

pub fn run(case_path: &Path, opts: &RunOptions) -> anyhow::Result<RunSummary> {
    let mut sim = Simulation::from_file(case_path)?;
    if let Some(k) = opts.pressure {
        sim.set_solver(k);
    }
    let t_end = opts.t_end.unwrap_or(sim.case.time.t_end);
    if !(t_end.is_finite() && t_end > 0.0) {
        bail!("--t-end {t_end}: expected a positive time (s)");
    }
    let out = prepare_out(case_path, opts)?;
    std::fs::copy(case_path, out.join("case.toml")).context("cannot copy the case file into the output folder")?;

    let limits = sim.limits();
    let n = sim.particles.len();
    let nf = sim.particles.count(crate::particles::Kind::Fluid);
    if !opts.quiet {
        eprintln!(
            "case {}: {} particles ({} fluid, {} wall), pressure solver {}",
            case_path.display(),
            n,
            nf,
            n - nf,
            sim.stepper.solver.name()
        );
        match sim.fixed_dt {
            Some(dt) => eprintln!("time step fixed at {dt:.4e} s; limits: {limits}"),
            None => eprintln!("time step from the limits: {limits}"),
        }
    }

    let mut diag = CsvWriter::create(
        &out.join("diagnostics.csv"),
        &[
            "t",
            "step",
            "dt",
            "max_speed",
            "fluid_mass",
            "max_density_error",
            "pressure_iterations_mean",
            "pressure_residual",
        ],
    )?;
    let domain = sim.stepper.settings.domain;
    let mut probe_files = Vec::new();
    for spec in &sim.case.probe {
        let w = CsvWriter::create(&out.join(format!("probe_{}.csv", spec.name)), &["t", "x", "y", "u", "v", "p"])?;
        probe_files.push((probes::points(spec), w));
    }
    let every = sim.case.output.every.unwrap_or(t_end);
    let mut write_outputs = |sim: &Simulation, iters_since: f64| -> anyhow::Result<()> {
        diag.row(&[
            sim.t,
            sim.step as f64,
            sim.last.dt,
            sim.max_speed(),
            sim.fluid_mass(),
            sim.density_error(),
            iters_since,
            sim.last.pressure.relative_residual,
        ])?;
        for (pts, w) in probe_files.iter_mut() {
            for s in probes::sample(&sim.particles, &domain, pts) {
                w.row(&[sim.t, s.x, s.y, s.u, s.v, s.p])?;
            }
        }
        Ok(())
    };
    write_outputs(&sim, 0.0)?;

    let bar = if opts.quiet { ProgressBar::hidden() } else { ProgressBar::new(1000) };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {percent:>3}% t = {msg} [{elapsed_precise} elapsed, ETA {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let mut k = 1u64;
    let mut last_iters = sim.pressure_iterations;
    let mut last_step = sim.step;
    loop {
        let mut target = (k as f64 * every).min(t_end);
        if t_end - target <= 1e-9 * every {
            target = t_end;
        }
        let res = sim.advance_to(target, |s| {
            if s.step % 16 == 0 {
                let rate = s.step as f64 / started.elapsed().as_secs_f64().max(1e-9);
                bar.set_position((1000.0 * s.t / t_end) as u64);
                bar.set_message(format!("{:.4e} s of {t_end:.4e} s, step {}, {rate:.0} steps/s", s.t, s.step));
            }
        });
        if let Err(e) = res {
            bar.abandon();
            bail!("run stopped: {e}. Outputs up to t = {:.6e} s are in {}", sim.t, out.display());
        }
        let steps = (sim.step - last_step).max(1) as f64;
        write_outputs(&sim, (sim.pressure_iterations - last_iters) as f64 / steps)?;
        last_iters = sim.pressure_iterations;
        last_step = sim.step;
        if target >= t_end {
            break;
        }
        k += 1;
    }
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    Ok(RunSummary {
        out,
        steps: sim.step,
        particles: n,
        fluid_particles: nf,
        wall_seconds: wall,
        particle_steps_per_second: n as f64 * sim.step as f64 / wall.max(1e-12),
        mean_pressure_iterations: sim.pressure_iterations as f64 / sim.step.max(1) as f64,
        t: sim.t,
    })
}
