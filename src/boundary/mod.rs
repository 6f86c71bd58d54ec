//! Boundary treatments: rigid walls with ghost velocities, periodic axes.

pub mod periodic;
pub mod walls;
