//! ParaView output: one `.vtu` per output time (vtkio, one vertex cell per
//! particle) in `vtk/`, and the `particles.pvd` collection beside it,
//! rewritten atomically after each frame.

use crate::neighbours::Domain;
use crate::particles::Particles;
use sphfsi_io::vtk::{PointData, PvdSeries, VtkError, write_vtu};
use std::path::Path;

/// Writes frame `k` at time `t` and adds it to the series.
/// Displacements are minimum-image on periodic axes.
pub fn write_frame(
    out: &Path,
    series: &mut PvdSeries,
    p: &Particles,
    domain: &Domain,
    t: f64,
    k: u64,
) -> Result<(), VtkError> {
    let n = p.len();
    let dir = out.join("vtk");
    std::fs::create_dir_all(&dir).map_err(|source| VtkError::Io { path: dir.clone(), source })?;
    let mut xyz = Vec::with_capacity(3 * n);
    let mut vel = Vec::with_capacity(3 * n);
    let mut disp = Vec::with_capacity(3 * n);
    for i in 0..n {
        xyz.extend_from_slice(&[p.x[i], p.y[i], 0.0]);
        vel.extend_from_slice(&[p.u[i], p.v[i], 0.0]);
        disp.extend_from_slice(&[domain.min_image(0, p.x[i] - p.x0[i]), domain.min_image(1, p.y[i] - p.y0[i]), 0.0]);
    }
    let name = format!("particles_{k:06}.vtu");
    write_vtu(
        &dir.join(&name),
        &xyz,
        &[
            PointData { name: "velocity", components: 3, data: &vel },
            PointData { name: "pressure", components: 1, data: &p.p },
            PointData { name: "density", components: 1, data: &p.rho },
            PointData { name: "displacement", components: 3, data: &disp },
            PointData { name: "stress_xx", components: 1, data: &p.sxx },
            PointData { name: "stress_xy", components: 1, data: &p.sxy },
            PointData { name: "stress_yy", components: 1, data: &p.syy },
            PointData { name: "solid_mean_stress", components: 1, data: &p.ps },
        ],
        &[("material", &p.material), ("kind", &p.kind), ("id", &p.id), ("fixed", &p.fixed)],
    )?;
    series.add(t, &format!("vtk/{name}"))
}
