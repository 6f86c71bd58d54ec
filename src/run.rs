//! `sphfsi run` and `sphfsi resume`: a case from start (or from a checkpoint)
//! to its end time, with diagnostics, probes (CSV) and VTK frames at the
//! output cadence, checkpoints at the checkpoint cadence, at the end and on
//! SIGINT/SIGTERM, and a progress bar.

use crate::case::model::SolverKind;
use crate::checkpoint::{self as ck, RunProgress};
use crate::output;
use crate::probes;
use crate::sim::Simulation;
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use sphfsi_io::checkpoint as ckio;
use sphfsi_io::csv::CsvWriter;
use sphfsi_io::vtk::PvdSeries;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub out: Option<PathBuf>,
    pub t_end: Option<f64>,
    pub force: bool,
    pub pressure: Option<SolverKind>,
    pub quiet: bool,
    /// Continue from this checkpoint (its run folder is the output folder unless `out` is given).
    pub restart: Option<PathBuf>,
}

#[derive(Clone, Debug)]
pub struct RunSummary {
    pub out: PathBuf,
    pub steps: u64,
    pub steps_this_run: u64,
    pub particles: usize,
    pub fluid_particles: usize,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    /// Pressure iterations per step, over this run's steps (not a resumed run's history).
    pub mean_pressure_iterations: f64,
    pub t: f64,
    /// The checkpoint written at the end (or on a signal).
    pub checkpoint: Option<PathBuf>,
    /// The run stopped on SIGINT/SIGTERM before its end time.
    pub interrupted: bool,
}

/// Output folder of a new run: `--out`, else `runs/<case file stem>`. An
/// existing folder is refused unless `force`.
fn prepare_out(case_path: &Path, opts: &RunOptions) -> anyhow::Result<PathBuf> {
    let out = opts.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(case_path.file_stem().map(|s| s.to_os_string()).unwrap_or_else(|| "run".into()))
    });
    if out.exists() {
        if !opts.force {
            bail!(
                "output folder {} exists; choose another with --out, overwrite it with --force, or continue it with `sphfsi resume {}`",
                out.display(),
                out.display()
            );
        }
        std::fs::remove_dir_all(&out).with_context(|| format!("cannot clear {}", out.display()))?;
    }
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    Ok(out)
}

/// The run folder a checkpoint belongs to (`OUT/checkpoints/checkpoint_….sphck`).
fn run_folder_of(checkpoint: &Path) -> PathBuf {
    checkpoint.parent().and_then(|d| d.parent()).map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."))
}

/// `sphfsi run CASE [--restart CK]`.
pub fn run(case_path: &Path, opts: &RunOptions) -> anyhow::Result<RunSummary> {
    match &opts.restart {
        None => {
            let sim = Simulation::from_file(case_path)?;
            let out = prepare_out(case_path, opts)?;
            std::fs::copy(case_path, out.join("case.toml"))
                .context("cannot copy the case file into the output folder")?;
            drive(sim, RunProgress::default(), out, opts, true)
        }
        Some(ckp) => {
            let snap = ckio::read(ckp)?;
            let text = std::fs::read_to_string(case_path)
                .with_context(|| format!("cannot read case file {}", case_path.display()))?;
            let file = case_path.display().to_string();
            let (sim, progress) = ck::restore(&snap, Some((&file, &text)))?;
            let out = opts.out.clone().unwrap_or_else(|| run_folder_of(ckp));
            std::fs::create_dir_all(&out)?;
            report_changes(&snap, &sim, opts.quiet);
            drive(sim, progress, out, opts, false)
        }
    }
}

/// `sphfsi resume OUTDIR`: continues from the newest valid checkpoint of a run folder.
pub fn resume(out: &Path, opts: &RunOptions) -> anyhow::Result<RunSummary> {
    let dir = out.join("checkpoints");
    let rec = ckio::newest_valid(&dir)?;
    for (path, e) in &rec.skipped {
        eprintln!("skipping checkpoint {}: {e}", path.display());
    }
    let Some((path, snap)) = rec.newest else {
        bail!("no valid checkpoint in {}", dir.display());
    };
    // The case as it is now in the run folder (t_end or cadence may have been edited).
    let case_file = out.join("case.toml");
    let text = std::fs::read_to_string(&case_file).unwrap_or_else(|_| snap.case_text.clone());
    let file = case_file.display().to_string();
    let (sim, progress) = ck::restore(&snap, Some((&file, &text)))?;
    if !opts.quiet {
        eprintln!("resuming from {} (t = {:.6e} s, step {})", path.display(), snap.t, snap.step);
    }
    report_changes(&snap, &sim, opts.quiet);
    drive(sim, progress, out.to_path_buf(), opts, false)
}

fn report_changes(snap: &ckio::Snapshot, sim: &Simulation, quiet: bool) {
    if quiet {
        return;
    }
    if !sim.kept_defaults.is_empty() {
        eprintln!(
            "keeping the defaults of the build that started this run, which the case file does not set: {} \
             (case/defaults.rs; start afresh to take this build's)",
            sim.kept_defaults.join("; ")
        );
    }
    if let Ok(old) = crate::case::parse(&snap.case_text, "<checkpoint>") {
        let changes = ck::allowed_changes(&old, &sim.case);
        if !changes.is_empty() {
            eprintln!("case changed since the checkpoint: {}", changes.join("; "));
        }
    }
}

const DIAG_HEADER: [&str; 9] = [
    "t",
    "step",
    "dt",
    "max_speed",
    "fluid_mass",
    "max_density_error",
    "pressure_iterations_mean",
    "pressure_residual",
    "closest_pair_over_dx",
];

fn drive(
    mut sim: Simulation,
    mut progress: RunProgress,
    out: PathBuf,
    opts: &RunOptions,
    fresh: bool,
) -> anyhow::Result<RunSummary> {
    if let Some(k) = opts.pressure {
        sim.set_solver(k).map_err(|m| anyhow::anyhow!("--pressure {k:?}: {m}"))?;
    }
    let t_end = opts.t_end.unwrap_or(sim.case.time.t_end);
    if !(t_end.is_finite() && t_end > 0.0) {
        bail!("--t-end {t_end}: expected a positive time (s)");
    }
    let limits = sim.limits();
    let n = sim.particles.len();
    let nf = sim.particles.count(crate::particles::Kind::Fluid);
    if !opts.quiet {
        eprintln!(
            "{} particles ({} fluid, {} wall, {} solid), pressure solver {}, t = {:.6e} s -> {:.6e} s",
            n,
            nf,
            sim.particles.count(crate::particles::Kind::Wall),
            sim.particles.count(crate::particles::Kind::Solid),
            sim.stepper.solver.name(),
            sim.t,
            t_end
        );
        match sim.fixed_dt {
            Some(dt) => eprintln!("time step fixed at {dt:.4e} s; limits: {limits}"),
            None => eprintln!("time step from the limits: {limits}"),
        }
        if let Some(m) = sim.multirate_summary() {
            eprintln!("{m}");
        }
    }
    // Outputs: new files for a fresh run, else trimmed to the last output the
    // checkpoint had seen written, and appended.
    let t0 = progress.last_output_t;
    let open = |path: &Path, header: &[&str]| {
        if fresh { CsvWriter::create(path, header) } else { CsvWriter::resume(path, header, t0) }
    };
    let mut diag = open(&out.join("diagnostics.csv"), &DIAG_HEADER)?;
    let domain = sim.stepper.settings.domain;
    let mut probe_files = Vec::new();
    for spec in &sim.case.probe {
        let w = open(&out.join(format!("probe_{}.csv", spec.name)), &["t", "x", "y", "u", "v", "p"])?;
        probe_files.push((probes::points(spec), w));
    }
    let mut tracer_files = Vec::new();
    for spec in &sim.case.tracer {
        let id = probes::tracer_id(&sim.particles, spec.at).context("a tracer needs at least one particle")?;
        tracer_files.push((id, open(&out.join(format!("tracer_{}.csv", spec.name)), &probes::TRACER_HEADER)?));
    }
    // Cross-sections and the control-volume mass of a channel (sections.csv).
    let sections = sim.case.section.clone();
    let mut section_file = if sections.is_empty() && sim.stepper.settings.open.is_empty() {
        None
    } else {
        let mut header = vec!["t".to_string(), "control_volume_mass".to_string()];
        for s in &sections {
            header.push(format!("{}_flow_rate", s.name));
            header.push(format!("{}_pressure", s.name));
        }
        let header: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
        Some(open(&out.join("sections.csv"), &header)?)
    };
    // The fluid's force on bodies (forces.csv: force_log.rs, forces.rs).
    let mut force_log = crate::force_log::ForceLog::open(&sim, &out, fresh, t0)?;
    let band = crate::sim::section_band(&sim.case);
    // The channel's diagnostics (channel.csv): a case with an inlet or an
    // outlet and at least two sections, the first and last being the inflow
    // and the outflow.
    let axis = sim.case.inlet.as_ref().map(|b| b.y).or(sim.case.outlet.as_ref().map(|b| b.y));
    let mut channel_file = match axis {
        Some(y) if sections.len() >= 2 => {
            let solid_tracers: Vec<(u32, String)> = sim
                .case
                .tracer
                .iter()
                .zip(&tracer_files)
                .filter(|(_, (id, _))| {
                    sim.particles.id.iter().position(|k| k == id).is_some_and(|i| sim.particles.is_solid(i))
                })
                .map(|(spec, (id, _))| (*id, spec.name.clone()))
                .collect();
            let header = channel_header(&sections, &solid_tracers);
            let header: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
            Some((open(&out.join("channel.csv"), &header)?, solid_tracers, 0.5 * (y[0] + y[1])))
        }
        _ => None,
    };
    let vtk = sim.case.output.vtk;
    let mut series = PvdSeries::open(&out, "particles")?;
    if !fresh {
        series.truncate_after(t0)?;
    }
    let every = sim.case.output.every.unwrap_or(t_end);
    let ck_dir = out.join("checkpoints");
    std::fs::create_dir_all(&ck_dir)?;
    let ck_spec = sim.case.checkpoint;

    // forces.csv is handed in: the step callback writes it too (its own cadence).
    type Forces = Option<crate::force_log::ForceLog>;
    let mut write_outputs = |sim: &Simulation, iters_mean: f64, frame: u64, fl: &mut Forces| -> anyhow::Result<()> {
        let _g = tracing::info_span!("output").entered();
        diag.row(&[
            sim.t,
            sim.step as f64,
            sim.last.dt,
            sim.max_speed(),
            sim.fluid_mass(),
            sim.density_error(),
            iters_mean,
            sim.last.pressure.relative_residual,
            sim.closest_pair(),
        ])?;
        for (pts, w) in probe_files.iter_mut() {
            for s in probes::sample(&sim.particles, &domain, pts) {
                w.row(&[sim.t, s.x, s.y, s.u, s.v, s.p])?;
            }
        }
        if let Some(w) = section_file.as_mut() {
            let mut row = vec![sim.t, sim.stepper.settings.open.control_volume_mass(&sim.particles)];
            for s in &sections {
                let (q, pr) = crate::boundary::open::section(&sim.particles, s.x, band);
                row.extend([q, pr]);
            }
            w.row(&row)?;
        }
        if let Some(f) = fl.as_mut() {
            f.at_output(sim)?;
        }
        if let Some((w, solid_tracers, y_axis)) = channel_file.as_mut() {
            w.row(&channel_row(sim, &sections, band, solid_tracers, *y_axis))?;
        }
        for (id, w) in tracer_files.iter_mut() {
            if let Some(row) = probes::tracer_row(&sim.particles, &domain, *id, sim.t) {
                w.row(&row)?;
            }
        }
        if vtk {
            output::write_frame(&out, &mut series, &sim.particles, &domain, sim.t, frame)?;
        }
        Ok(())
    };
    let write_checkpoint = |sim: &Simulation, progress: &RunProgress| -> anyhow::Result<PathBuf> {
        let _g = tracing::info_span!("checkpoint").entered();
        Ok(ckio::write(&ck_dir, &ck::snapshot(sim, progress), ck_spec.keep)?)
    };
    if fresh {
        write_outputs(&sim, 0.0, 0, &mut force_log)?;
        if let Some(f) = force_log.as_mut() {
            f.after_step(&sim)?;
        }
        progress.next_output = 1;
        progress.frame = 1;
        progress.last_output_t = sim.t;
    } else {
        // A restart may change the output cadence, so the next slot is found
        // again on the new one: the first at or after the checkpoint's time
        // and after the last output written. (Counting on from the stored
        // index instead wrote every slot of a finer cadence before the
        // checkpoint, each with the restored state, and skipped outputs up
        // to the stored index's time on a coarser one.)
        progress.next_output = next_slot(sim.t, progress.last_output_t, every);
    }

    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).context("cannot install the signal handler")?;
    }

    let bar = if opts.quiet { ProgressBar::hidden() } else { ProgressBar::new(1000) };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {percent:>3}% t = {msg} [{elapsed_precise} elapsed, ETA {eta}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let step0 = sim.step;
    let iterations0 = sim.pressure_iterations;
    let mut last_ck_time = Instant::now();
    let mut last_checkpoint = None;
    let mut interrupted = false;
    let mut pocket_steps = 0u64;
    // Until the output at t_end is written (a resume from a checkpoint taken
    // on the last step still owes that output).
    while progress.last_output_t < t_end - 1e-9 * every {
        let k = progress.next_output;
        let mut target = (k as f64 * every).min(t_end);
        if t_end - target <= 1e-9 * every {
            target = t_end;
        }
        // An end time off the cadence gets its own frame but does not consume
        // the cadence slot k (a later `resume --t-end` still outputs at k·every).
        let on_cadence = (k as f64 * every - target).abs() <= 1e-9 * every;
        // Step to the next output time, checkpointing at the cadence; stop on a signal.
        let mut ck_error = None;
        let res = {
            let prog = progress;
            sim.advance_until(target, |s| {
                if s.step % 16 == 0 {
                    let rate = (s.step - step0) as f64 / started.elapsed().as_secs_f64().max(1e-9);
                    bar.set_position((1000.0 * s.t / t_end) as u64);
                    bar.set_message(format!("{:.4e} s of {t_end:.4e} s, step {}, {rate:.0} steps/s", s.t, s.step));
                }
                if s.last.pockets > 0 {
                    // Reported at the 1st, 2nd, 4th, 8th, ... such step (physics/pockets.rs).
                    pocket_steps += 1;
                    if pocket_steps.is_power_of_two() {
                        let id = s.last.pinned.unwrap_or(0);
                        bar.suspend(|| {
                            eprintln!(
                                "warning: step {}, t = {:.6e} s: {} sealed pocket(s) of the pressure equation, each with \
                                 one row held at P = 0 (physics/pockets.rs; the lowest id held: particle {id}); \
                                 {pocket_steps} step(s) with pockets so far",
                                s.step, s.t, s.last.pockets
                            )
                        });
                    }
                }
                // forces.csv on its own cadence, before any checkpoint of this step (force_log.rs).
                if let Some(Err(e)) = force_log.as_mut().map(|f| f.after_step(s)) {
                    ck_error = Some(anyhow::Error::from(e).context("writing forces.csv"));
                    return false;
                }
                let by_steps = ck_spec.every_steps > 0 && s.step % ck_spec.every_steps == 0;
                let by_time =
                    ck_spec.every_seconds > 0.0 && last_ck_time.elapsed().as_secs_f64() >= ck_spec.every_seconds;
                if by_steps || by_time {
                    match write_checkpoint(s, &prog) {
                        Ok(p) => last_checkpoint = Some(p),
                        Err(e) => ck_error = Some(e.context("writing a checkpoint")),
                    }
                    last_ck_time = Instant::now();
                }
                !stop.load(Ordering::Relaxed) && ck_error.is_none()
            })
        };
        if let Some(e) = ck_error {
            bar.abandon();
            return Err(e.context(format!("at step {}", sim.step)));
        }
        match res {
            Err(e) => {
                bar.abandon();
                let kept = last_checkpoint
                    .as_ref()
                    .map(|p| format!("; the last good checkpoint is {}", p.display()))
                    .unwrap_or_default();
                bail!("run stopped: {e}. Outputs up to t = {:.6e} s are in {}{kept}", sim.t, out.display());
            }
            Ok(false) => {
                interrupted = true;
                break;
            }
            Ok(true) => {}
        }
        let steps = (sim.step - progress.step_at_output).max(1) as f64;
        let mean = (sim.pressure_iterations - progress.iters_at_output) as f64 / steps;
        write_outputs(&sim, mean, progress.frame, &mut force_log)?;
        progress = RunProgress {
            next_output: if on_cadence { k + 1 } else { k },
            iters_at_output: sim.pressure_iterations,
            step_at_output: sim.step,
            frame: progress.frame + 1,
            last_output_t: sim.t,
        };
    }
    bar.finish_and_clear();
    // Always leave a checkpoint: at the end, or where a signal stopped the run.
    let path = write_checkpoint(&sim, &progress)?;
    if interrupted && !opts.quiet {
        eprintln!("interrupted at t = {:.6e} s, step {}; checkpoint {}", sim.t, sim.step, path.display());
    }
    let wall = started.elapsed().as_secs_f64();
    let steps_this_run = sim.step - step0;
    Ok(RunSummary {
        out,
        steps: sim.step,
        steps_this_run,
        // The counts where the run stopped (open boundaries add and remove
        // particles); the rate is over the count it started with.
        particles: sim.particles.len(),
        fluid_particles: sim.particles.count(crate::particles::Kind::Fluid),
        wall_seconds: wall,
        particle_steps_per_second: n as f64 * steps_this_run as f64 / wall.max(1e-12),
        // Of this run's steps, as the rate is (a resumed run's history is in diagnostics.csv).
        mean_pressure_iterations: (sim.pressure_iterations - iterations0) as f64 / steps_this_run.max(1) as f64,
        t: sim.t,
        checkpoint: Some(path),
        interrupted,
    })
}

/// Columns of channel.csv: per section its rate Q (m²/s) and the volume ∫Q dt
/// since t = 0 (m², integrated every step); the fluid mass (kg/m, all liquid
/// particles) and the control-volume mass between the buffers; per tracer on
/// a solid its displacement away from the channel axis (m); the largest fluid
/// speed (m/s); the pressure drop from the first section to the last (Pa).
fn channel_header(sections: &[crate::case::model::SectionSpec], solid_tracers: &[(u32, String)]) -> Vec<String> {
    let mut h = vec!["t".to_string()];
    for s in sections {
        h.push(format!("{}_rate", s.name));
        h.push(format!("{}_volume", s.name));
    }
    h.extend(["fluid_mass".into(), "control_volume_mass".into()]);
    for (_, name) in solid_tracers {
        h.push(format!("{name}_w"));
    }
    h.extend(["max_fluid_speed".into(), "pressure_drop".into()]);
    h
}

fn channel_row(
    sim: &Simulation,
    sections: &[crate::case::model::SectionSpec],
    band: f64,
    solid_tracers: &[(u32, String)],
    y_axis: f64,
) -> Vec<f64> {
    let p = &sim.particles;
    let mut row = vec![sim.t];
    let mut pressures = Vec::with_capacity(sections.len());
    for (k, s) in sections.iter().enumerate() {
        let (q, pr) = crate::boundary::open::section(p, s.x, band);
        row.extend([q, sim.sections.volume[k]]);
        pressures.push(pr);
    }
    let liquid: f64 = {
        let mut m: Vec<(u32, f64)> = (0..p.len()).filter(|&i| p.is_liquid(i)).map(|i| (p.id[i], p.mass[i])).collect();
        m.sort_unstable_by_key(|&(id, _)| id);
        m.iter().map(|&(_, v)| v).sum()
    };
    row.extend([liquid, sim.stepper.settings.open.control_volume_mass(p)]);
    for (id, _) in solid_tracers {
        let w = p.id.iter().position(|k| k == id).and_then(|i| crate::channel::outward_displacement(p, i, y_axis));
        row.push(w.unwrap_or(f64::NAN));
    }
    let vmax = (0..p.len())
        .filter(|&i| p.kind[i] == crate::particles::Kind::Fluid as u32)
        .map(|i| p.u[i].hypot(p.v[i]))
        .fold(0.0, f64::max);
    row.extend([vmax, pressures[0] - pressures[pressures.len() - 1]]);
    row
}

/// The first output slot k (at t = k · `every`) at or after `t` and after
/// `last_output` (both within 1e-9 of the cadence).
fn next_slot(t: f64, last_output: f64, every: f64) -> u64 {
    let tol = 1e-9 * every;
    let mut k = ((t - tol) / every).ceil().max(0.0) as u64;
    while (k as f64) * every < t - tol || (k as f64) * every <= last_output + tol {
        k += 1;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::next_slot;

    #[test]
    fn next_slot_on_any_cadence() {
        // A checkpoint at 0.47 s whose output at 0.47 s is still owed.
        assert_eq!(next_slot(0.47, 0.46, 0.01), 47);
        // Resumed on a coarser cadence (0.002 s) and a finer one (0.001 s).
        assert_eq!(next_slot(0.47, 0.46, 0.002), 235);
        assert_eq!(next_slot(0.4705, 0.47, 0.001), 471);
        // The output at the checkpoint's time was written: the next slot.
        assert_eq!(next_slot(0.47, 0.47, 0.01), 48);
        // Between slots.
        assert_eq!(next_slot(0.4712, 0.47, 0.002), 236);
        // A fresh start.
        assert_eq!(next_slot(0.0, f64::NEG_INFINITY, 0.1), 0);
    }
}
