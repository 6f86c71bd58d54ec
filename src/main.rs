//! The `sphfsi` command line.

use clap::{Parser, Subcommand};
use sphfsi::case::model::SolverKind;
use sphfsi::run::{RunOptions, RunSummary, resume, run};
use sphfsi::timing::{PhaseTable, PhaseTimer};
use std::path::PathBuf;
use std::process::ExitCode;
use tracing_subscriber::prelude::*;

#[derive(Parser)]
#[command(name = "sphfsi", version, about = "Fluid–structure interaction with projection SPH")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case file from t = 0 to its end time.
    Run {
        /// The case file (TOML).
        case: PathBuf,
        /// Output folder (default: runs/<case name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// End time (s), overriding the case file.
        #[arg(long)]
        t_end: Option<f64>,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Pressure solver, overriding the case file.
        #[arg(long, value_enum)]
        pressure: Option<SolverKind>,
        /// Overwrite an existing output folder.
        #[arg(long)]
        force: bool,
        /// No progress bar or summary.
        #[arg(long)]
        quiet: bool,
        /// Continue from this checkpoint (in its run folder, unless --out is given).
        #[arg(long)]
        restart: Option<PathBuf>,
    },
    /// Continue a run folder from its newest valid checkpoint (also a finished run, with a later --t-end).
    Resume {
        /// The run folder (holds case.toml and checkpoints/).
        out: PathBuf,
        /// New end time (s).
        #[arg(long)]
        t_end: Option<f64>,
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long)]
        quiet: bool,
    },
    /// Run a case once per pressure solver and tabulate accuracy, divergence error, iterations and speed.
    Compare {
        case: PathBuf,
        /// Comma-separated solvers.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "jacobi,cg,wcsph")]
        pressure: Vec<SolverKind>,
        #[arg(long)]
        t_end: Option<f64>,
        /// Folder for compare.csv, compare.md and compare_history.csv (default runs/<case>-compare).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Benchmark: Taylor–Green at given sizes (and case files), per pressure solver and thread count; prints particle-steps/s.
    Bench {
        /// Particles per side of the Taylor–Green case (n × n particles) [default: 50,100,200, none with --cases].
        #[arg(long, value_delimiter = ',')]
        sizes: Option<Vec<usize>>,
        /// Case files to benchmark as well, from their initial state (e.g.
        /// cases/pulsatile_channel.toml), or checkpoints (`.sphck`), from the
        /// state they hold (a long run's developed flow; rows named CASE@stepN).
        #[arg(long, value_delimiter = ',')]
        cases: Vec<PathBuf>,
        #[arg(long, value_enum, value_delimiter = ',', default_value = "jacobi,cg,wcsph")]
        pressure: Vec<SolverKind>,
        /// `[pressure.cg] method`s to run the cg solver with (each case's own when not given).
        #[arg(long, value_enum, value_delimiter = ',')]
        cg_method: Vec<sphfsi::case::model::CgMethodSpec>,
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// `[particles] neighbour_skin`s to run each case with (each case's
        /// own when not given; 0 is a fresh search every step). Only the
        /// speed and the memory depend on it.
        #[arg(long, value_delimiter = ',', value_parser = parse_skin)]
        neighbour_skin: Vec<f64>,
        /// Timed steps per run (after the warm-up steps).
        #[arg(long, default_value_t = 20)]
        steps: u64,
        /// Untimed steps before the timed ones, in every run: 1 takes the
        /// first step's allocations and search out of the timing; more start
        /// the timing in a developed flow (an iterative solver's warm start
        /// then holds; from Taylor–Green's initial state Jacobi needs
        /// hundreds of sweeps per step for its first steps).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        warmup: u64,
        /// Runs per row; the row reports the fastest and the median rate (a
        /// shared machine varies between repeats).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
        repeat: u64,
        /// CSV output.
        #[arg(long, default_value = "bench.csv")]
        csv: PathBuf,
    },
    /// Print a checkpoint's header, case, time, step and particle counts, and validate it.
    Inspect { checkpoint: PathBuf },
    /// Validate a case file and print what it builds, without running it.
    Check { case: PathBuf },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let table = PhaseTable::default();
    let timer = PhaseTimer { table: table.clone() };
    let filter = tracing_subscriber::filter::Targets::new().with_default(tracing::Level::INFO);
    tracing_subscriber::registry().with(timer.with_filter(filter)).init();
    match cli.command {
        Command::Run { case, out, t_end, threads, pressure, force, quiet, restart } => {
            if let Err(code) = set_threads(threads) {
                return code;
            }
            let opts = RunOptions { out, t_end, force, pressure, quiet, restart };
            finish(on_pool(|| run(&case, &opts)), quiet, &table)
        }
        Command::Resume { out, t_end, threads, quiet } => {
            if let Err(code) = set_threads(threads) {
                return code;
            }
            let opts = RunOptions { t_end, quiet, ..Default::default() };
            finish(on_pool(|| resume(&out, &opts)), quiet, &table)
        }
        Command::Inspect { checkpoint } => inspect(&checkpoint),
        Command::Bench { sizes, cases, pressure, cg_method, threads, neighbour_skin, steps, warmup, repeat, csv } => {
            let sizes = sizes.unwrap_or_else(|| if cases.is_empty() { vec![50, 100, 200] } else { Vec::new() });
            let opts = sphfsi::bench::BenchOptions {
                sizes: &sizes,
                cases: &cases,
                solvers: &pressure,
                cg_methods: &cg_method,
                threads: &threads,
                skins: &neighbour_skin,
                steps,
                warmup,
                repeat: repeat as usize,
                csv: &csv,
            };
            match sphfsi::bench::bench(&opts, &table) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Compare { case, pressure, t_end, out, threads } => {
            if let Err(code) = set_threads(threads) {
                return code;
            }
            let out = out.unwrap_or_else(|| sphfsi::compare::default_out(&case));
            match on_pool(|| sphfsi::compare::compare(&case, &pressure, t_end, &out, false)) {
                Ok(_) => {
                    sphfsi::outln!(
                        "\nwritten: {}/compare.{{csv,md}}, compare_history.csv (plot: python3 tools/plot_compare.py {})",
                        out.display(),
                        out.display()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Check { case } => match sphfsi::Simulation::from_file(&case) {
            Ok(sim) => {
                let p = &sim.particles;
                use sphfsi::particles::Kind;
                let (nf, nw, ns) = (p.count(Kind::Fluid), p.count(Kind::Wall), p.count(Kind::Solid));
                sphfsi::outln!("{}: valid; {} particles ({nf} fluid, {nw} wall, {ns} solid)", case.display(), p.len());
                sphfsi::outln!("time step limits: {}", sim.limits());
                if let Some(m) = sim.multirate_summary() {
                    sphfsi::outln!("{m}");
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
    }
}

/// Runs `f` on a worker of the global pool, as `bench` does on its own. The
/// step's sequential parts then run on a thread of the pool, so each parallel
/// loop forks there: from the main thread, each one is handed to the pool and
/// waits for a sleeping worker to wake (about 150 futex calls per step on the
/// seed case). The results do not change: every loop writes per particle and
/// reduces in fixed blocks.
/// A `--neighbour-skin` value: a fraction of the kernel support in [0, 1], as
/// `[particles] neighbour_skin` takes.
fn parse_skin(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|e| format!("{s:?} is not a number ({e})"))?;
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is not a fraction of the kernel support in [0, 1] (0: a fresh search every step)"))
    }
}

fn on_pool<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::scope(|_| f())
}

fn set_threads(threads: Option<usize>) -> Result<(), ExitCode> {
    if let Some(n) = threads
        && let Err(e) = rayon::ThreadPoolBuilder::new().num_threads(n).build_global()
    {
        eprintln!("error: --threads {n}: {e}");
        return Err(ExitCode::FAILURE);
    }
    Ok(())
}

/// Prints the summary of a run; exit code 130 when a signal stopped it.
fn finish(result: anyhow::Result<RunSummary>, quiet: bool, table: &PhaseTable) -> ExitCode {
    match result {
        Ok(s) => {
            if !quiet {
                sphfsi::outln!(
                    "{}: t = {:.6e} s, step {} ({} this run), {} particles ({} fluid), {:.2} s wall, {:.3e} particle-steps/s, {:.1} pressure iterations/step",
                    if s.interrupted { "interrupted" } else { "done" },
                    s.t,
                    s.steps,
                    s.steps_this_run,
                    s.particles,
                    s.fluid_particles,
                    s.wall_seconds,
                    s.particle_steps_per_second,
                    s.mean_pressure_iterations
                );
                if let Some(c) = &s.checkpoint {
                    sphfsi::outln!("checkpoint {}", c.display());
                }
                sphfsi::outln!("output in {}\n\ntime per phase:\n{}", s.out.display(), table.render());
            }
            if s.interrupted { ExitCode::from(130) } else { ExitCode::SUCCESS }
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn inspect(path: &std::path::Path) -> ExitCode {
    use sphfsi_io::checkpoint as ck;
    let h = match ck::inspect(path) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    sphfsi::outln!("{}", path.display());
    sphfsi::outln!(
        "  format version {}, payload {} bytes, checksum {:016x}",
        h.format_version,
        h.payload_len,
        h.checksum
    );
    sphfsi::outln!("  t = {:.9e} s, step {}, case hash {:016x}", h.t, h.step, h.case_hash);
    match ck::read(path) {
        Ok(s) => {
            let kinds = s.u32_array("kind").unwrap_or(&[]);
            let fluid = kinds.iter().filter(|&&k| k == sphfsi::particles::Kind::Fluid as u32).count();
            sphfsi::outln!(
                "  case `{}`: {} particles ({} fluid, {} other)",
                s.case_name,
                kinds.len(),
                fluid,
                kinds.len() - fluid
            );
            let range = |name: &str| {
                let v = s.f64_array(name).unwrap_or(&[]);
                let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                (lo, hi)
            };
            let ((x0, x1), (y0, y1)) = (range("x"), range("y"));
            let (h0, h1) = range("h");
            sphfsi::outln!(
                "  particles span x [{x0:.6e}, {x1:.6e}] m, y [{y0:.6e}, {y1:.6e}] m; h in [{h0:.6e}, {h1:.6e}] m"
            );
            sphfsi::outln!("  valid: checksum and archive verified");
            ExitCode::SUCCESS
        }
        Err(e) => {
            sphfsi::outln!("  INVALID: {e}");
            ExitCode::FAILURE
        }
    }
}
