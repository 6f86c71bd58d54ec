//! Periodic axes: positions are wrapped into [lo, hi) after every move; pair
//! separations use the minimum image (`neighbours::Domain`).

use crate::neighbours::Domain;
use rayon::prelude::*;

/// Wraps every coordinate on the periodic axes into the box.
pub fn wrap_positions(domain: &Domain, x: &mut [f64], y: &mut [f64]) {
    if domain.periodic[0].is_some() {
        x.par_iter_mut().for_each(|v| *v = domain.wrap(0, *v));
    }
    if domain.periodic[1].is_some() {
        y.par_iter_mut().for_each(|v| *v = domain.wrap(1, *v));
    }
}
