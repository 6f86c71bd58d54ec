//! The engine side of checkpoints: the whole simulation state as an
//! `sphfsi_io::checkpoint::Snapshot` and back. Everything the next step needs
//! is in it — every particle field (the pressure field is also the solver's
//! warm start; the sort order is the order of the arrays), the clock, the
//! counters and the output cadence — or is rebuilt from it deterministically
//! (neighbour list and pair cache, every step; the Morton re-sort, from the
//! step count), so a resumed run continues bit for bit.

use crate::case::{self, CaseFile};
use crate::particles::{F64_FIELDS, Particles, U32_FIELDS};
use crate::sim::{SetupError, Simulation};
use sphfsi_io::checkpoint::Snapshot;
use sphfsi_solvers::SolverState;

/// Prefix of the snapshot arrays that hold the pressure solver's state.
const SOLVER_PREFIX: &str = "solver.";

/// Progress of the run loop that a checkpoint carries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunProgress {
    /// Index of the next output time (t = k · every).
    pub next_output: u64,
    /// Pressure iterations and step count at the last output (for the mean per interval).
    pub iters_at_output: u64,
    pub step_at_output: u64,
    /// Number of VTK frames written (the next frame's file number).
    pub frame: u64,
    /// Time of the last output written (−∞ before the first). A checkpoint
    /// written on the step that reaches an output time precedes that output:
    /// a resume trims the CSV files to this time, then writes it again.
    pub last_output_t: f64,
}

impl Default for RunProgress {
    fn default() -> Self {
        RunProgress {
            next_output: 0,
            iters_at_output: 0,
            step_at_output: 0,
            frame: 0,
            last_output_t: f64::NEG_INFINITY,
        }
    }
}

/// FNV-1a (64 bit) of the case text: identifies the case a checkpoint came from.
pub fn case_hash(text: &str) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

pub fn snapshot(sim: &Simulation, progress: &RunProgress) -> Snapshot {
    let p = &sim.particles;
    let mut s = Snapshot {
        case_name: sim.case.case.name.clone(),
        case_hash: case_hash(&sim.case_text),
        case_text: sim.case_text.clone(),
        t: sim.t,
        step: sim.step,
        ..Default::default()
    };
    for (info, data) in F64_FIELDS.iter().zip(p.f64_fields()) {
        s.push_f64(info.name, data.to_vec());
    }
    for (info, data) in U32_FIELDS.iter().zip(p.u32_fields()) {
        s.push_u32(info.name, data.to_vec());
    }
    // ∫Q dt per [[section]] (channel.rs): one value per section.
    s.push_f64("section_x", sim.sections.x.clone());
    s.push_f64("section_volume", sim.sections.volume.clone());
    // The pressure solver's own state (e.g. the kept factor of cholesky-pcg).
    let st = sim.stepper.solver.state();
    for (name, data) in st.u32_arrays {
        s.push_u32(format!("{SOLVER_PREFIX}{name}"), data);
    }
    for (name, data) in st.f64_arrays {
        s.push_f64(format!("{SOLVER_PREFIX}{name}"), data);
    }
    s.f64_scalars = vec![
        ("speed_hint".into(), sim.speed_hint),
        ("last_dt".into(), sim.last.dt),
        ("last_output_t".into(), progress.last_output_t),
    ];
    s.u64_scalars = vec![
        ("pressure_iterations".into(), sim.pressure_iterations),
        ("next_output".into(), progress.next_output),
        ("iters_at_output".into(), progress.iters_at_output),
        ("step_at_output".into(), progress.step_at_output),
        ("frame".into(), progress.frame),
        // The defaults the run started with (case/defaults.rs).
        ("defaults_epoch".into(), sim.defaults_epoch),
    ];
    s
}

#[derive(Debug, thiserror::Error)]
pub enum RestoreError {
    #[error(transparent)]
    Setup(#[from] SetupError),
    #[error("checkpoint lacks `{0}`; it was written by an incompatible build")]
    Missing(String),
    #[error("the pressure solver's checkpointed state is unusable: {0}")]
    Solver(String),
    #[error("checkpoint array `{name}` has {found} values, expected {expected}")]
    Length { name: String, found: usize, expected: usize },
    #[error(
        "the case file differs from the one the checkpoint came from in {0}; only [time] t_end, elastic, multirate and max_substeps, [pressure.cg] method and refactor_iterations and the output and checkpoint cadences may change on a restart"
    )]
    CaseChanged(String),
}

/// The sections of `new` that differ from `old`, ignoring the keys a restart
/// may change (end time, output and checkpoint cadence). Empty when compatible.
pub fn incompatible_changes(old: &CaseFile, new: &CaseFile) -> Vec<&'static str> {
    let mut n = new.clone();
    n.time.t_end = old.time.t_end;
    // The stepping of coupled solids may change (a long run switched to or
    // from multi-rate, or its cap changed): the state is the same.
    n.time.multirate = old.time.multirate;
    n.time.max_substeps = old.time.max_substeps;
    // So may the elastic-wave Courant number of the solids' (sub-)steps, and
    // when cholesky-pcg refreshes its factor: the state is the same.
    n.time.elastic = old.time.elastic;
    n.pressure.cg.refactor_iterations = old.pressure.cg.refactor_iterations;
    // And the method of the cg solve (a long run carried on, or measured,
    // with another solver from where it stands): every method solves the
    // same system to the same tolerance. A Cholesky factor kept in the
    // checkpoint serves only cholesky-pcg, which refreshes it as usual.
    n.pressure.cg.method = old.pressure.cg.method;
    n.output.every = old.output.every;
    n.output.forces_every = old.output.forces_every;
    n.output.vtk = old.output.vtk;
    n.checkpoint = old.checkpoint;
    n.case = old.case.clone();
    let mut out = Vec::new();
    macro_rules! cmp {
        ($($f:ident),*) => { $( if old.$f != n.$f { out.push(stringify!($f)); } )* };
    }
    n.analytic = old.analytic;
    cmp!(
        materials,
        particles,
        domain,
        fluid,
        wall,
        walls,
        solid,
        solid_numerics,
        inlet,
        outlet,
        body_force,
        time,
        pressure,
        shifting,
        output,
        probe
    );
    out
}

/// The keys a restart changes, for the message that says what changed.
pub fn allowed_changes(old: &CaseFile, new: &CaseFile) -> Vec<String> {
    let mut v = Vec::new();
    if old.time.t_end != new.time.t_end {
        v.push(format!("[time] t_end {} -> {}", old.time.t_end, new.time.t_end));
    }
    if old.time.multirate != new.time.multirate {
        v.push(format!("[time] multirate {} -> {}", old.time.multirate, new.time.multirate));
    }
    if old.time.max_substeps != new.time.max_substeps {
        v.push(format!("[time] max_substeps {:?} -> {:?}", old.time.max_substeps, new.time.max_substeps));
    }
    if old.time.elastic != new.time.elastic {
        v.push(format!("[time] elastic {:?} -> {:?}", old.time.elastic, new.time.elastic));
    }
    if old.pressure.cg.refactor_iterations != new.pressure.cg.refactor_iterations {
        v.push(format!(
            "[pressure.cg] refactor_iterations {} -> {}",
            old.pressure.cg.refactor_iterations, new.pressure.cg.refactor_iterations
        ));
    }
    if old.pressure.cg.method != new.pressure.cg.method {
        let name = |m: crate::case::model::CgMethodSpec| {
            clap::ValueEnum::to_possible_value(&m).map_or(format!("{m:?}"), |v| v.get_name().to_string())
        };
        v.push(format!("[pressure.cg] method {} -> {}", name(old.pressure.cg.method), name(new.pressure.cg.method)));
    }
    if old.output.every != new.output.every {
        v.push(format!("[output] every {:?} -> {:?}", old.output.every, new.output.every));
    }
    if old.output.forces_every != new.output.forces_every {
        v.push(format!("[output] forces_every {:?} -> {:?}", old.output.forces_every, new.output.forces_every));
    }
    if old.output.vtk != new.output.vtk {
        v.push(format!("[output] vtk {} -> {}", old.output.vtk, new.output.vtk));
    }
    if old.checkpoint != new.checkpoint {
        v.push("[checkpoint]".to_string());
    }
    v
}

/// Rebuilds the simulation a snapshot holds. With `case` (a case file given
/// on the command line), that case is used after checking that it differs
/// from the checkpoint's only in the keys a restart may change.
///
/// Keys that neither case text sets take the defaults of the build that
/// started the run (its checkpoint's `defaults_epoch`; 0 for checkpoints
/// written before the epochs were kept), not this build's (`case::defaults`).
pub fn restore(snap: &Snapshot, case: Option<(&str, &str)>) -> Result<(Simulation, RunProgress), RestoreError> {
    let epoch = snap.u64_scalar("defaults_epoch").unwrap_or(0);
    let mut old = case::parse(&snap.case_text, "<case stored in the checkpoint>").map_err(SetupError::from)?;
    case::defaults::keep_old(&mut old, &snap.case_text, epoch);
    let (file, text) = case.unwrap_or(("<case stored in the checkpoint>", &snap.case_text));
    let mut new = case::parse(text, file).map_err(SetupError::from)?;
    let kept = case::defaults::keep_old(&mut new, text, epoch);
    let bad = incompatible_changes(&old, &new);
    if !bad.is_empty() {
        return Err(RestoreError::CaseChanged(bad.join(", ")));
    }
    let mut sim = Simulation::new(new, file, text)?;
    sim.defaults_epoch = epoch;
    sim.kept_defaults = kept.iter().map(|c| c.describe()).collect();
    // Keep the original case text so the checkpoint's identity (hash) carries on.
    sim.case_text = snap.case_text.clone();
    let n = snap.u32_array("id").ok_or_else(|| RestoreError::Missing("id".into()))?.len();
    let mut p = Particles::default();
    for _ in 0..n {
        p.push_zeroed();
    }
    for (info, field) in F64_FIELDS.iter().zip(p.f64_fields_mut()) {
        let data = snap.f64_array(info.name).ok_or_else(|| RestoreError::Missing(info.name.into()))?;
        if data.len() != n {
            return Err(RestoreError::Length { name: info.name.into(), found: data.len(), expected: n });
        }
        field.copy_from_slice(data);
    }
    for (info, field) in U32_FIELDS.iter().zip(p.u32_fields_mut()) {
        let data = snap.u32_array(info.name).ok_or_else(|| RestoreError::Missing(info.name.into()))?;
        if data.len() != n {
            return Err(RestoreError::Length { name: info.name.into(), found: data.len(), expected: n });
        }
        field.copy_from_slice(data);
    }
    sim.particles = p;
    // Section volumes: a restart that changes the sections, or a checkpoint
    // written before they were kept, starts them at zero.
    let volume = match (snap.f64_array("section_x"), snap.f64_array("section_volume")) {
        (Some(x), Some(v)) if x == sim.sections.x.as_slice() && v.len() == x.len() => v.to_vec(),
        _ => vec![0.0; sim.sections.x.len()],
    };
    sim.sections.restore(&sim.particles, volume);
    let mut st = SolverState::default();
    for a in &snap.u32_arrays {
        if let Some(name) = a.name.strip_prefix(SOLVER_PREFIX) {
            st.u32_arrays.push((name.to_string(), a.data.clone()));
        }
    }
    for a in &snap.f64_arrays {
        if let Some(name) = a.name.strip_prefix(SOLVER_PREFIX) {
            st.f64_arrays.push((name.to_string(), a.data.clone()));
        }
    }
    sim.stepper.solver.restore_state(&st).map_err(|e| RestoreError::Solver(e.to_string()))?;
    sim.t = snap.t;
    sim.step = snap.step;
    let f = |k: &str| snap.f64_scalar(k).ok_or_else(|| RestoreError::Missing(k.into()));
    let u = |k: &str| snap.u64_scalar(k).ok_or_else(|| RestoreError::Missing(k.into()));
    sim.speed_hint = f("speed_hint")?;
    sim.last.dt = f("last_dt")?;
    sim.pressure_iterations = u("pressure_iterations")?;
    let progress = RunProgress {
        next_output: u("next_output")?,
        iters_at_output: u("iters_at_output")?,
        step_at_output: u("step_at_output")?,
        frame: u("frame")?,
        last_output_t: f("last_output_t")?,
    };
    Ok((sim, progress))
}
