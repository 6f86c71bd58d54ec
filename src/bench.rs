//! `sphfsi bench`: fixed benchmark cases (Taylor–Green at n × n, and any case
//! files given) run for a fixed number of steps from their initial state,
//! per pressure solver and thread count; prints particle-steps per second,
//! pressure iterations per step and the time per phase (from the `tracing`
//! spans), and writes them as CSV. Speed is measured here, never in tests.

use crate::case::model::{CgMethodSpec, SolverKind};
use crate::sim::Simulation;
use crate::timing::PhaseTable;
use anyhow::Context;
use clap::ValueEnum;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

/// The Taylor–Green case of `cases/taylor_green.toml` at n × n particles
/// (the TOML text; also the case of the criterion benches).
pub fn taylor_green(n: usize) -> String {
    let dx = 1.0 / n as f64;
    format!(
        r#"
[materials.fluid]
density = 1.0
viscosity = 0.01
[particles]
dx = {dx:e}
[domain]
periodic_x = [0.0, 1.0]
periodic_y = [0.0, 1.0]
[[fluid]]
material = "fluid"
x = [0.0, 1.0]
y = [0.0, 1.0]
velocity = ["-cos(2*pi*x)*sin(2*pi*y)", "sin(2*pi*x)*cos(2*pi*y)"]
pressure = "-0.25*(cos(4*pi*x) + cos(4*pi*y))"
perturb = 0.05
[time]
t_end = 1.0
max_speed = 1.0
[pressure.jacobi]
omega = 0.5
tolerance = 1e-4
[pressure.wcsph]
sound_speed = 10.0
[shifting]
coefficient = 0.5
[output]
vtk = false
"#
    )
}

/// Resets the peak resident memory of this process to its current size
/// (Linux: `5` into /proc/self/clear_refs), so that each run's peak is its own
/// and not that of an earlier, larger run in the same process. Elsewhere a no-op.
fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Peak resident memory of this process (bytes), from /proc (Linux); 0 elsewhere.
/// After a larger run in the same process the allocator may keep its freed
/// memory resident, and a reset peak starts from there: the first row of a
/// process is the one to read (10⁶ Taylor–Green alone, 1 or 2 threads: 966
/// bytes per particle; after the smaller rows and another thread count, 1175).
fn peak_rss() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(0)
}

pub struct BenchOptions<'a> {
    pub sizes: &'a [usize],
    /// Case files benchmarked after the Taylor–Green sizes (named by file stem in the CSV).
    pub cases: &'a [std::path::PathBuf],
    pub solvers: &'a [SolverKind],
    /// `[pressure.cg] method` for the cg runs (each case's own when empty).
    pub cg_methods: &'a [CgMethodSpec],
    pub threads: &'a [usize],
    /// `[particles] neighbour_skin`s to run each case with (each case's own when empty).
    pub skins: &'a [f64],
    pub steps: u64,
    /// Untimed steps before the timed ones, in every run (at least 1).
    pub warmup: u64,
    /// Runs per row: the row reports the fastest, and the median rate beside it
    /// (a shared VM varies by ±15 % between repeats).
    pub repeat: usize,
    pub csv: &'a Path,
}

/// What one timed run measured.
struct Measured {
    rate: f64,
    iters: f64,
    /// Time per phase, `name µs` pairs joined by ", ".
    per: String,
    /// Peak resident memory per particle (bytes).
    mem: f64,
}

pub fn bench(opts: &BenchOptions, phases: &PhaseTable) -> anyhow::Result<()> {
    // Text columns (case and solver by name), so this file is written here
    // rather than by the numeric `CsvWriter`.
    let mut csv = std::io::BufWriter::new(
        std::fs::File::create(opts.csv).with_context(|| format!("cannot create {}", opts.csv.display()))?,
    );
    writeln!(
        csv,
        "case,particles,solver,threads,steps,particle_steps_per_second,iterations_per_step,peak_rss_bytes_per_particle,phase_us_per_step,repeats,median_particle_steps_per_second,warmup_steps"
    )?;
    crate::outln!(
        "{:>24} {:>9} {:>7} {:>7} {:>14} {:>10}   time per phase (µs/step)",
        "case",
        "particles",
        "solver",
        "threads",
        "particle-st/s",
        "iter/step"
    );
    let mut runs: Vec<(String, String, Source)> = Vec::new(); // (label, file, source)
    for &n in opts.sizes {
        runs.push((format!("taylor_green_{n}x{n}"), "<bench>".into(), Source::Case(taylor_green(n))));
    }
    for path in opts.cases {
        let mut label =
            path.file_stem().map_or_else(|| path.display().to_string(), |s| s.to_string_lossy().into_owned());
        let source = if path.extension().is_some_and(|e| e == "sphck") {
            // A run's state: validated now, so that a bad file fails before any timing.
            let snap = sphfsi_io::checkpoint::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            if !opts.skins.is_empty() {
                anyhow::bail!(
                    "{}: --neighbour-skin applies to case files; a checkpoint runs with its own case's skin",
                    path.display()
                );
            }
            // Named for the run and the step it holds.
            label = format!("{}@step{}", snap.case_name, snap.step);
            Source::Checkpoint(Box::new(snap))
        } else {
            Source::Case(std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?)
        };
        runs.push((label, path.display().to_string(), source));
    }
    // Neighbour skins: every one given, or the case's own.
    let skins: Vec<Option<f64>> =
        if opts.skins.is_empty() { vec![None] } else { opts.skins.iter().copied().map(Some).collect() };
    // (solver, cg method): every cg method given, or the case's own.
    let mut variants: Vec<(SolverKind, Option<CgMethodSpec>)> = Vec::new();
    for &solver in opts.solvers {
        if solver == SolverKind::Cg && !opts.cg_methods.is_empty() {
            variants.extend(opts.cg_methods.iter().map(|&m| (solver, Some(m))));
        } else {
            variants.push((solver, None));
        }
    }
    for ((label, file, src), skin) in runs.iter().flat_map(|r| skins.iter().map(move |&s| (r, s))) {
        // The skin in the row's name when given, so that rows stay apart.
        let label = match skin {
            Some(s) => format!("{label}@skin{s}"),
            None => label.clone(),
        };
        for &(solver, method) in &variants {
            for &threads in opts.threads {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
                let mut measured = Vec::with_capacity(opts.repeat.max(1));
                let (mut name, mut np) = (String::new(), 0);
                for _ in 0..opts.repeat.max(1) {
                    let (n, p, m) =
                        run_once(src, file, (solver, method, skin), &pool, (opts.warmup, opts.steps), phases)?;
                    (name, np) = (n, p);
                    measured.push(m);
                }
                let mut rates: Vec<f64> = measured.iter().map(|m| m.rate).collect();
                rates.sort_by(f64::total_cmp);
                let median = rates[(rates.len() - 1) / 2]; // the lower one of an even count
                let best = measured.iter().max_by(|a, b| a.rate.total_cmp(&b.rate)).expect("at least one run");
                let Measured { rate, iters, per, mem } = best;
                let reps = measured.len();
                let of = if reps > 1 { format!("   (best of {reps}, median {median:.3e})") } else { String::new() };
                crate::outln!("{label:>24} {np:>9} {name:>7} {threads:>7} {rate:>14.3e} {iters:>10.1}   {per}{of}");
                // Phases as `name=µs` pairs, `;`-separated (no commas inside the field).
                let phase_field = per.replace(", ", ";").replace(' ', "=");
                writeln!(
                    csv,
                    "{label},{np},{name},{threads},{},{rate:e},{iters},{mem},{phase_field},{reps},{median:e},{}",
                    opts.steps, opts.warmup
                )?;
                csv.flush()?;
            }
        }
    }
    Ok(())
}

/// What a bench row runs: a case file's text, from its initial state, or a
/// checkpoint, from the state it holds (a long run's developed flow).
enum Source {
    Case(String),
    Checkpoint(Box<sphfsi_io::checkpoint::Snapshot>),
}

/// The simulation of a row: the case (with the cg method and skin given, if
/// any) from its initial state, or the checkpoint's state, its pressure
/// solver then replaced by `solver` (with the cg method given, or its case's).
fn simulation(
    source: &Source,
    file: &str,
    (solver, method, skin): (SolverKind, Option<CgMethodSpec>, Option<f64>),
) -> anyhow::Result<Simulation> {
    let mut from_projection = false;
    let mut sim = match source {
        Source::Case(src) => {
            let mut case = crate::case::parse(src, file)?;
            if let Some(m) = method {
                case.pressure.cg.method = m;
            }
            if let Some(s) = skin {
                case.particles.neighbour_skin = s;
            }
            Simulation::new(case, file, src)?
        }
        Source::Checkpoint(snap) => {
            let (mut sim, _) =
                crate::checkpoint::restore(snap, None).with_context(|| format!("cannot restore {file}"))?;
            if let Some(m) = method {
                sim.case.pressure.cg.method = m;
            }
            from_projection = sim.stepper.solver.equation_of_state().is_none();
            sim
        }
    };
    sim.set_solver(solver).map_err(anyhow::Error::msg)?;
    if from_projection {
        // A projection's state run weakly compressible goes on from its
        // pressure: ρ from P by the equation of state, as at t = 0 (a no-op
        // for a projection solver).
        crate::sim::density_of_initial_pressure(sim.stepper.solver.as_ref(), &mut sim.particles);
    }
    Ok(sim)
}

/// One timed run of `source` with `solver` on `pool`: `warmup` untimed steps, then
/// `steps` timed ones. Returns the solver's name, the particle count and what was measured.
fn run_once(
    source: &Source,
    file: &str,
    (solver, method, skin): (SolverKind, Option<CgMethodSpec>, Option<f64>),
    pool: &rayon::ThreadPool,
    (warmup, steps): (u64, u64),
    phases: &PhaseTable,
) -> anyhow::Result<(String, usize, Measured)> {
    reset_peak_rss();
    let mut sim = simulation(source, file, (solver, method, skin))?;
    let name = match solver {
        SolverKind::Cg => {
            let m = sim.case.pressure.cg.method.to_possible_value().expect("no skipped variants");
            format!("cg:{}", m.get_name())
        }
        _ => String::new(),
    };
    let name = if name.is_empty() { sim.stepper.solver.name().to_string() } else { name };
    let np = sim.particles.len();
    // The warm-up steps (the first one's allocations and search; a developed
    // flow with more), then the timed steps.
    pool.install(|| -> anyhow::Result<()> {
        for _ in 0..warmup.max(1) {
            let dt = sim.next_dt();
            sim.step_once(dt).context("benchmark warm-up step")?;
        }
        Ok(())
    })?;
    phases.reset();
    let it0 = sim.pressure_iterations;
    let t0 = Instant::now();
    pool.install(|| -> anyhow::Result<()> {
        for _ in 0..steps {
            let dt = sim.next_dt();
            sim.step_once(dt).context("benchmark step")?;
        }
        Ok(())
    })?;
    let wall = t0.elapsed().as_secs_f64();
    let rate = np as f64 * steps as f64 / wall;
    let iters = (sim.pressure_iterations - it0) as f64 / steps as f64;
    let per = phases
        .snapshot()
        .iter()
        .map(|(k, v)| format!("{k} {:.0}", v.total.as_secs_f64() * 1e6 / steps as f64))
        .collect::<Vec<_>>()
        .join(", ");
    let mem = peak_rss() as f64 / np as f64;
    Ok((name, np, Measured { rate, iters, per, mem }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A projection's checkpoint benched weakly compressible starts from its
    /// pressure: each fluid particle's ρ is the equation of state's density
    /// of its P (as a case's initial pressure is), not the projection's
    /// record of its divergence error; and the cg method given replaces the
    /// checkpoint's.
    #[test]
    fn a_projections_checkpoint_goes_on_from_its_pressure() {
        let src = taylor_green(16) + "[pressure]\nsolver = \"jacobi\"\n";
        let case = crate::case::parse(&src, "tg.toml").unwrap();
        let mut sim = Simulation::new(case, "tg.toml", &src).unwrap();
        for _ in 0..3 {
            let dt = sim.next_dt();
            sim.step_once(dt).unwrap();
        }
        let snap = crate::checkpoint::snapshot(&sim, &crate::checkpoint::RunProgress::default());
        let source = Source::Checkpoint(Box::new(snap));
        let wc = simulation(&source, "ck", (SolverKind::Wcsph, None, None)).unwrap();
        let e = wc.stepper.solver.equation_of_state().expect("wcsph");
        let p = &wc.particles;
        assert!(p.p.iter().any(|&v| v != 0.0));
        for i in 0..p.len() {
            assert_eq!(p.rho[i], e.density(p.p[i], p.rho0[i]), "particle {i}");
        }
        assert_eq!((wc.step, wc.t), (sim.step, sim.t));
        let cg = simulation(&source, "ck", (SolverKind::Cg, Some(CgMethodSpec::AmgPcg), None)).unwrap();
        assert_eq!(cg.case.pressure.cg.method, CgMethodSpec::AmgPcg);
        assert_eq!(cg.stepper.solver.name(), "cg");
    }
}
