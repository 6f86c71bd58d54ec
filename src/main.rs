//! The `sphfsi` command line.

use clap::{Parser, Subcommand};
use sphfsi::case::model::SolverKind;
use sphfsi::run::{RunOptions, run};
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
    },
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
        Command::Run { case, out, t_end, threads, pressure, force, quiet } => {
            if let Some(n) = threads
                && let Err(e) = rayon::ThreadPoolBuilder::new().num_threads(n).build_global()
            {
                eprintln!("error: --threads {n}: {e}");
                return ExitCode::FAILURE;
            }
            let opts = RunOptions { out, t_end, force, pressure, quiet };
            match run(&case, &opts) {
                Ok(s) => {
                    if !quiet {
                        println!(
                            "done: t = {:.6e} s, {} steps, {} particles ({} fluid), {:.2} s wall, {:.3e} particle-steps/s, {:.1} pressure iterations/step",
                            s.t,
                            s.steps,
                            s.particles,
                            s.fluid_particles,
                            s.wall_seconds,
                            s.particle_steps_per_second,
                            s.mean_pressure_iterations
                        );
                        println!("output in {}\n\ntime per phase:\n{}", s.out.display(), table.render());
                    }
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
                let nf = p.count(sphfsi::particles::Kind::Fluid);
                println!("{}: valid; {} particles ({} fluid, {} wall)", case.display(), p.len(), nf, p.len() - nf);
                println!("time step limits: {}", sim.limits());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
    }
}
