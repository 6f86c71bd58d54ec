//! A run that goes wrong stops with the step, the phase and the particle.

use sphfsi::Simulation;
use sphfsi::step::StepError;
use std::path::Path;

#[test]
fn a_collapsing_time_step_stops_the_run_and_names_the_particle() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green.toml");
    let src = std::fs::read_to_string(&path).unwrap().replace("dx = 0.02", "dx = 0.1");
    let c = sphfsi::case::parse(&src, "taylor_green.toml").unwrap();
    let mut sim = Simulation::new(c, "taylor_green.toml", &src).unwrap();
    // One particle thrown at 1e4 times the case's speed scale (max_speed = 1 m/s).
    let k = 7;
    sim.particles.u[k] = 1e4;
    let id = sim.particles.id[k];
    let e = sim.advance_to(0.1, |_| {}).unwrap_err();
    assert!(matches!(e, StepError::TimeStepCollapsed { step: 0, .. }), "{e}");
    let msg = e.to_string();
    assert!(msg.contains(&format!("particle id {id}")) && msg.contains("time step"), "{msg}");
    // A healthy run is not stopped.
    let c = sphfsi::case::parse(&src, "taylor_green.toml").unwrap();
    let mut sim = Simulation::new(c, "taylor_green.toml", &src).unwrap();
    sim.advance_to(0.1, |_| {}).unwrap();
}

/// A closed stdout (`sphfsi check case.toml | head -0`) is not a panic.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    use std::process::{Command, Stdio};
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/elastic_gate.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sphfsi"))
        .arg("check")
        .arg(&case)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "status {:?}: {err}", out.status);
    assert!(!err.contains("panicked"), "{err}");
}
