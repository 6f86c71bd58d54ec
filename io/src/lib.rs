//! Output for sphfsi. This crate knows nothing of particles: it writes named
//! columns and arrays (CSV probes, VTK/PVD frames) and archivable structs (checkpoints).

pub mod checkpoint;
pub mod csv;
pub mod vtk;
