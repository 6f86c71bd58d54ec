//! forces.csv of a run: the fluid's force on each `[[force]]` body
//! (`forces.rs`, `surface_pressure.rs`; the `surface_pressure` columns of a
//! coupled elastic body are its own pressure force, `forces::BodyForce`),
//! a row at every output or, with
//! `[output] forces_every`, on a cadence of its own. A body with a box
//! (`[[force]] box_x, box_y`) has four more columns: the momentum balance
//! over the box, B (`_bx_box`, `_by_box`, N/m), and the box's momentum M
//! (`_px_box`, `_py_box`, kg/s per metre), from which the force is
//! B − dM/dt (`control_volume.rs`).
//!
//! On its own cadence a row follows the first step that reaches each
//! multiple k·Δ of the interval (every step for Δ = 0). Steps are not
//! shortened to land on those times, so the trajectory is the same with or
//! without the finer sampling; the row carries the time of its step. The
//! point is the mean of a force that varies from step to step. It also
//! showed why frames read high: outputs landed on their times by
//! shortening the last two steps, on which the projection's pressure rose
//! (Schäfer–Turek 2D-1 at D/Δx = 10: +5–6 % drag; its 13 frames of 6–12 s
//! read +11.8 % of the benchmark, every step +8.3 %). Outputs now land in
//! equal steps (`Simulation::advance_until`).
//!
//! Restarts: the rows are written (and flushed) in the step's callback
//! before any checkpoint of that step, so a checkpoint at t has every row
//! up to t on disk. A resumed run keeps the rows with time ≤ t and finds
//! its next slot from t by the rule that wrote them ([`next_slot`]): the
//! file is the uninterrupted run's.

use crate::control_volume::ControlVolume;
use crate::sim::Simulation;
use sphfsi_io::csv::{CsvError, CsvWriter};
use std::path::Path;

/// Relative slack of the cadence: a step within 1e-9 Δ of k·Δ reaches it.
const SLACK: f64 = 1e-9;

/// The index of the first slot k·`every` (k ≥ 1 after t = 0) not yet
/// reached at time `t`: slot k is reached when t ≥ (k − 1e-9)·every.
pub fn next_slot(t: f64, every: f64) -> u64 {
    let reached = |k: u64| t >= (k as f64 - SLACK) * every;
    let mut k = ((t / every + SLACK).floor().max(0.0) as u64).saturating_add(1);
    while reached(k) {
        k += 1;
    }
    while k > 0 && !reached(k - 1) {
        k -= 1;
    }
    k
}

/// When the rows of forces.csv are written.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Cadence {
    /// At every output (the default).
    Outputs,
    /// After every step.
    Steps,
    /// After the first step reaching each multiple of the interval (s);
    /// `next` is the slot due.
    Every { every: f64, next: u64 },
}

/// The open forces.csv and its cadence (`None` for a case without `[[force]]`).
pub struct ForceLog {
    bodies: Vec<(String, Vec<u32>)>,
    surface: Vec<Option<crate::surface_pressure::Pieces>>,
    boxes: Vec<Option<ControlVolume>>,
    file: CsvWriter,
    cadence: Cadence,
}

impl ForceLog {
    /// Opens forces.csv in `out`: a new file for a fresh run; for a resumed
    /// one the rows up to the last output `last_output_t` (forces at the
    /// outputs) or up to the restored time `sim.t` (on a cadence of its own).
    pub fn open(sim: &Simulation, out: &Path, fresh: bool, last_output_t: f64) -> Result<Option<Self>, CsvError> {
        let bodies = crate::forces::body_blocks(&sim.case);
        if bodies.is_empty() {
            return Ok(None);
        }
        let surface = crate::surface_pressure::body_samples(&sim.case, &bodies);
        let boxes: Vec<Option<ControlVolume>> = sim
            .case
            .force
            .iter()
            .map(|f| Some(ControlVolume::new(f.box_x?, f.box_y?, 0.5 * sim.case.particles.dx)))
            .collect();
        let mut header = vec!["t".to_string()];
        for ((name, _), cv) in bodies.iter().zip(&boxes) {
            for part in ["pressure", "viscous", "total", "surface_pressure"] {
                header.push(format!("{name}_fx_{part}"));
                header.push(format!("{name}_fy_{part}"));
            }
            if cv.is_some() {
                for col in ["bx_box", "by_box", "px_box", "py_box"] {
                    header.push(format!("{name}_{col}"));
                }
            }
        }
        let header: Vec<&str> = header.iter().map(|s| s.as_str()).collect();
        let cadence = match sim.case.output.forces_every {
            None => Cadence::Outputs,
            Some(0.0) => Cadence::Steps,
            Some(every) => Cadence::Every { every, next: if fresh { 0 } else { next_slot(sim.t, every) } },
        };
        let path = out.join("forces.csv");
        let file = if fresh {
            CsvWriter::create(&path, &header)?
        } else {
            CsvWriter::resume(&path, &header, if cadence == Cadence::Outputs { last_output_t } else { sim.t })?
        };
        Ok(Some(ForceLog { bodies, surface, boxes, file, cadence }))
    }

    /// At an output: a row when the forces follow the outputs.
    pub fn at_output(&mut self, sim: &Simulation) -> Result<(), CsvError> {
        if self.cadence == Cadence::Outputs { self.row(sim) } else { Ok(()) }
    }

    /// At the start of a fresh run (t = 0) and after every step: a row when
    /// one is due on the forces' own cadence.
    pub fn after_step(&mut self, sim: &Simulation) -> Result<(), CsvError> {
        match self.cadence {
            Cadence::Outputs => Ok(()),
            Cadence::Steps => self.row(sim),
            Cadence::Every { every, next } => {
                if sim.t < (next as f64 - SLACK) * every {
                    return Ok(());
                }
                self.cadence = Cadence::Every { every, next: next_slot(sim.t, every) };
                self.row(sim)
            }
        }
    }

    fn row(&mut self, sim: &Simulation) -> Result<(), CsvError> {
        let _g = tracing::info_span!("forces").entered();
        let mut row = vec![sim.t];
        let on_surface = {
            let _g = tracing::info_span!("forces_surface").entered();
            crate::surface_pressure::surface_pressure(sim, &self.surface)
        };
        let forces = crate::forces::forces(sim, &self.bodies);
        for ((f, su), cv) in forces.into_iter().zip(on_surface).zip(&self.boxes) {
            let (pr, vi) = (f.pressure, f.viscous);
            // The surface columns: the integral on a rigid body's shape, or a
            // coupled elastic body's own pressure force (forces.rs).
            let su = if su[0].is_nan() { f.solid_pressure } else { su };
            row.extend([pr[0], pr[1], vi[0], vi[1], pr[0] + vi[0], pr[1] + vi[1], su[0], su[1]]);
            if let Some(cv) = cv {
                let _g = tracing::info_span!("forces_box").entered();
                let b = crate::control_volume::balance(sim, cv);
                row.extend([b.boundary[0], b.boundary[1], b.momentum[0], b.momentum[1]]);
            }
        }
        self.file.row(&row)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The next slot is the first multiple of the interval above t (less the
    /// slack), whatever the rounding of t/Δ.
    #[test]
    fn next_slot_is_the_first_multiple_not_reached() {
        assert_eq!(next_slot(0.0, 0.1), 1);
        assert_eq!(next_slot(0.05, 0.1), 1);
        assert_eq!(next_slot(0.1, 0.1), 2);
        // 0.3 is 0.30000000000000004 by 3·0.1, and 0.1 + 0.2 lands just above.
        assert_eq!(next_slot(0.1 + 0.2, 0.1), 4);
        assert_eq!(next_slot(0.3 - 1e-12, 0.1), 4);
        assert_eq!(next_slot(0.3 - 1e-6, 0.1), 3);
        assert_eq!(next_slot(12.0, 0.01), 1201);
        for i in 0..2000u64 {
            let t = i as f64 * 0.0037;
            let k = next_slot(t, 0.01);
            assert!(t < (k as f64 - SLACK) * 0.01 && t >= (k as f64 - 1.0 - SLACK) * 0.01, "t = {t}, k = {k}");
        }
    }
}
