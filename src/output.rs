//! ParaView output: one `.vtu` per output time (vtkio, one vertex cell per
//! particle) in `vtk/`, and the `particles.pvd` collection beside it,
//! rewritten atomically after each frame.

use crate::particles::Particles;
use sphfsi_io::vtk::{PointData, PvdSeries, VtkError, write_vtu};
use std::path::Path;

/// Writes frame `k` at time `t` and adds it to the series.
pub fn write_frame(out: &Path, series: &mut PvdSeries, p: &Particles, t: f64, k: u64) -> Result<(), VtkError> {
    let n = p.len();
    let dir = out.join("vtk");
    std::fs::create_dir_all(&dir).map_err(|source| VtkError::Io { path: dir.clone(), source })?;
    let mut xyz = Vec::with_capacity(3 * n);
    let mut vel = Vec::with_capacity(3 * n);
    let mut disp = Vec::with_capacity(3 * n);
    for i in 0..n {
        xyz.extend_from_slice(&[p.x[i], p.y[i], 0.0]);
        vel.extend_from_slice(&[p.u[i], p.v[i], 0.0]);
        disp.extend_from_slice(&[p.x[i] - p.x0[i], p.y[i] - p.y0[i], 0.0]);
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
        ],
        &[("material", &p.material), ("kind", &p.kind), ("id", &p.id)],
    )?;
    series.add(t, &format!("vtk/{name}"))
}
