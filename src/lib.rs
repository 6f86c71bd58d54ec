//! sphfsi: fluid–structure interaction with projection (incompressible) SPH.
//!
//! The engine follows Farahani, Amanifard & Pouryoussefi (the seed paper):
//! an explicit two-step projection scheme (prediction with the Morris viscous
//! term, correction by a pressure Poisson equation) with no-slip walls by
//! ghost-velocity extrapolation. See DESIGN.md in the project's shared folder
//! and the README for the case-file format.

/// `println!` that ignores a closed stdout (`sphfsi check case.toml | head -1`)
/// instead of panicking: a run keeps going, and writing its results, when
/// whatever read its messages has gone.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

pub mod analytic;
pub mod bench;
pub mod boundary;
pub mod case;
pub mod channel;
pub mod checkpoint;
pub mod compare;
pub mod control_volume;
pub mod force_log;
pub mod forces;
pub mod kernel;
pub mod multirate;
pub mod neighbours;
pub mod output;
pub mod pairs;
pub mod par;
pub mod particles;
pub mod physics;
pub mod probes;
pub mod run;
pub mod sim;
pub mod step;
pub mod surface_pressure;
pub mod timestep;
pub mod timing;
pub mod verlet;

pub use sim::Simulation;
