//! Boundary treatments: rigid walls with ghost velocities, periodic axes,
//! open inlet and outlet buffers.

pub mod inflow_profile;
pub mod open;
pub mod periodic;
pub mod walls;
