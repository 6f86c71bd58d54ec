//! Taylor–Green vortex at Re = 100 (reference README §7): the maximum speed
//! decays as exp(−8π²t/Re).

use sphfsi::Simulation;
use std::path::Path;

/// The case file at `n` × `n` particles.
fn tg_case(n: usize, extra: &str) -> String {
    let base = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green.toml")).unwrap();
    let dx = 1.0 / n as f64;
    base.replace("dx = 0.02", &format!("dx = {dx:e}")) + extra
}

/// Runs to each time and returns the relative error of max|u| / max|u|(0) against exp(bt).
fn decay_errors(n: usize, times: &[f64], extra: &str) -> Vec<f64> {
    let src = tg_case(n, extra);
    let case = sphfsi::case::parse(&src, "taylor_green").unwrap();
    let mut sim = Simulation::new(case, "taylor_green", &src).unwrap();
    let u0 = sim.max_speed();
    let b = -8.0 * std::f64::consts::PI.powi(2) / 100.0;
    times
        .iter()
        .map(|&t| {
            sim.advance_to(t, |_| {}).unwrap();
            let ratio = sim.max_speed() / u0;
            let e = (ratio / (b * t).exp() - 1.0).abs();
            eprintln!(
                "n={n} t={t}: max|u|/U0 = {ratio:.5}, exp(bt) = {:.5}, rel. error {e:.4}, steps {}, mean iterations {:.1}",
                (b * t).exp(),
                sim.step,
                sim.pressure_iterations as f64 / sim.step as f64
            );
            e
        })
        .collect()
}

#[test]
fn taylor_green_decay_50x50() {
    let errs = decay_errors(50, &[0.5, 1.0, 1.5, 2.0], "");
    for e in errs {
        assert!(e <= 0.02, "decay error {e} > 2 %");
    }
}

/// Full version: 100 × 100 (run with `cargo test --release -- --ignored`).
#[test]
#[ignore]
fn taylor_green_decay_100x100() {
    let errs = decay_errors(100, &[0.5, 1.0, 1.5, 2.0], "");
    for e in errs {
        assert!(e <= 0.02, "decay error {e} > 2 %");
    }
}
