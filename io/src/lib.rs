//! Output for sphfsi. This crate knows nothing of particles: it writes named
//! columns and arrays.

pub mod csv;
