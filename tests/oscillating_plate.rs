//! Oscillating cantilever plate (Gray, Monaghan & Swift 2001; reference
//! README §6): the period against the plane-strain thin-plate value
//! 2π/ω, ω² = E H² k⁴/(12 ρ (1 − ν²)), kL = 1.875 (0.2541 s), the decay of
//! the tip amplitude per period, and no clumping or fracture.
//!
//! Plane-strain Timoshenko theory (shear and rotary inertia, κ = 5/6; a
//! finite-element solve of it) gives 0.2565 s, 0.95 % longer.
//!
//! Total-Lagrangian solid with the quadratic gradient (the case file's
//! model): dx = 4 mm, T = 0.2711 s (+6.7 %); dx = 2 mm, T = 0.2616 s (+3.0 %).
//!
//! The seed's hypo-elastic (Jaumann) model, with h = dx, ε = 0.3 and the
//! kernel-gradient correction: dx = 4 mm, T = 0.308 s (+21 %); dx = 2 mm,
//! T = 0.2734 s (+7.6 %), amplitude decay 0.1 % per period, closest pair
//! 0.97 dx; dx = 1 mm (CLI run, one period), T = 0.2657 s (+4.6 %). At ε = 0
//! it is softer still (0.33 s at 2 mm) and the particles clump (closest pair
//! 0.64 dx after 0.6 s): the artificial stress stiffens it. Its tests are
//! `#[ignore]`d and fail the bound at 2 and 4 mm.

//!
//! The case file steps the solid multi-rate (`max_substeps = 30`: the
//! neighbours and per-step phases once per 30 elastic sub-steps); the test
//! `multirate_solid_alone_follows_single_rate` holds it to the single-rate path.
//! The Jaumann runs are single-rate.

use sphfsi::Simulation;
use std::path::Path;

const T_THEORY: f64 = 0.254_06;

struct PlateRun {
    periods: Vec<f64>,
    peaks: Vec<f64>,
    min_distance_over_dx: f64,
}

/// The case file at spacing `dx`, total-Lagrangian (`tl`, the file's model)
/// or the seed's hypo-elastic model, multi-rate (`multirate`, the file's
/// setting) or single-rate.
fn plate(dx: f64, tl: bool, multirate: bool) -> Simulation {
    let base =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/oscillating_plate.toml")).unwrap();
    let mut src = base.replace("dx = 0.002", &format!("dx = {dx:e}"));
    if !tl || !multirate {
        // Multi-rate sub-steps the total-Lagrangian solid only.
        src = src.replace("multirate = true", "multirate = false");
    }
    if !tl {
        // The case file is total-Lagrangian; the seed's hypo-elastic model instead:
        src = src.replace("formulation = \"total-lagrangian\"", "formulation = \"jaumann\"");
    }
    let case = sphfsi::case::parse(&src, "oscillating_plate").unwrap();
    Simulation::new(case, "oscillating_plate", &src).unwrap()
}

fn run_plate(dx: f64, t_end: f64, tl: bool) -> PlateRun {
    let mut sim = plate(dx, tl, true);
    let p = &sim.particles;
    // The tip: the free-end particle nearest to the mid-plane.
    let tip_id = sphfsi::probes::tracer_id(p, [0.2, 0.0]).unwrap();
    let (mut t_prev, mut y_prev) = (0.0, 0.0);
    let mut crossings = Vec::new();
    let mut peaks = vec![0.0f64];
    let mut min_d = f64::INFINITY;
    let every = 0.002;
    let mut k = 1;
    while sim.t < t_end - 1e-12 {
        sim.advance_to((k as f64 * every).min(t_end), |_| {}).unwrap();
        k += 1;
        let p = &sim.particles;
        let i = p.id.iter().position(|&q| q == tip_id).unwrap();
        let y = p.y[i] - p.y0[i];
        if (y_prev > 0.0 && y <= 0.0) || (y_prev < 0.0 && y >= 0.0) {
            crossings.push(t_prev + (sim.t - t_prev) * y_prev / (y_prev - y));
            peaks.push(0.0);
        }
        let last = peaks.len() - 1;
        peaks[last] = peaks[last].max(y.abs());
        (t_prev, y_prev) = (sim.t, y);
        if k % 25 == 0 {
            // Closest pair of solid particles (O(N²): a few hundred particles).
            for a in 0..p.len() {
                for b in 0..a {
                    min_d = min_d.min((p.x[a] - p.x[b]).hypot(p.y[a] - p.y[b]));
                }
            }
        }
    }
    // Crossings are half periods apart; a period spans two.
    let periods = crossings.windows(3).map(|w| w[2] - w[0]).collect();
    peaks.pop(); // the last half cycle is incomplete
    PlateRun { periods, peaks, min_distance_over_dx: min_d / dx }
}

fn check(r: &PlateRun, label: &str) {
    eprintln!(
        "{label}: periods {:?} s (theory {T_THEORY}), half-cycle peaks {:?} m, closest pair {:.3} dx",
        r.periods, r.peaks, r.min_distance_over_dx
    );
    assert!(!r.periods.is_empty(), "no full period measured");
    for &t in &r.periods {
        let e = (t / T_THEORY - 1.0).abs();
        assert!(e <= 0.05, "{label}: period {t} s is {:.1} % off the plane-strain beam value", 100.0 * e);
    }
    // Amplitude decay per period (peaks are per half cycle: compare two apart).
    for w in r.peaks.windows(3) {
        let decay = 1.0 - w[2] / w[0];
        assert!(decay < 0.10, "{label}: tip amplitude fell by {:.1} % in one period", 100.0 * decay);
    }
    assert!(r.min_distance_over_dx > 0.5, "{label}: particles clumped ({} dx)", r.min_distance_over_dx);
}

/// Multi-rate stepping of the solid alone (the case file's `max_substeps = 30`)
/// against single-rate: the tip's path over a quarter period at dx = 4 mm.
/// Measured at dx = 2 mm over 1.6 periods (CLI, outputs every 2 ms): the paths
/// differ by at most 9.1e-6 of the amplitude, and the period (0.26158 s) and
/// the half-cycle peaks agree to 5 figures; 24.6 s against 205.8 s of wall time.
#[test]
fn multirate_solid_alone_follows_single_rate() {
    let (mut mr, mut sr) = (plate(0.004, true, true), plate(0.004, true, false));
    assert!(mr.substeps(mr.next_dt()) == 30 && sr.substeps(sr.next_dt()) == 1);
    let tip = sphfsi::probes::tracer_id(&mr.particles, [0.2, 0.0]).unwrap();
    let y = |s: &Simulation| {
        let i = s.particles.id.iter().position(|&q| q == tip).unwrap();
        s.particles.y[i] - s.particles.y0[i]
    };
    let (mut worst, mut amp) = (0.0f64, 0.0f64);
    for k in 1..=30 {
        let t = k as f64 * 0.002;
        mr.advance_to(t, |_| {}).unwrap();
        sr.advance_to(t, |_| {}).unwrap();
        worst = worst.max((y(&mr) - y(&sr)).abs());
        amp = amp.max(y(&sr).abs());
    }
    eprintln!("tip path over 0.06 s: amplitude {amp:.4e} m, multi-rate - single-rate at most {worst:.2e} m");
    assert!(amp > 0.01, "the tip barely moved: {amp} m");
    assert!(worst < 1e-4 * amp, "multi-rate leaves the single-rate path by {:.2e} of the amplitude", worst / amp);
}

/// Total-Lagrangian (quadratic gradient), dx = 2 mm, 1.5 periods: the CI version.
#[test]
fn oscillating_plate_total_lagrangian_dx2mm() {
    check(&run_plate(0.002, 0.42, true), "total-Lagrangian, dx = 2 mm");
}

/// Total-Lagrangian, dx = 2 mm, five periods (amplitude decay, clumping).
#[test]
#[ignore]
fn oscillating_plate_total_lagrangian_dx2mm_five_periods() {
    check(&run_plate(0.002, 1.27, true), "total-Lagrangian, dx = 2 mm");
}

/// Total-Lagrangian, dx = 4 mm (5 particles through the thickness): resolution study.
#[test]
#[ignore]
fn oscillating_plate_total_lagrangian_dx4mm() {
    check(&run_plate(0.004, 0.6, true), "total-Lagrangian, dx = 4 mm");
}

// The seed's hypo-elastic (Jaumann) model, for comparison (fails the 5 % bound
// below dx = 1 mm; see the module comment).

#[test]
#[ignore]
fn oscillating_plate_jaumann_dx2mm_two_periods() {
    check(&run_plate(0.002, 0.6, false), "Jaumann, dx = 2 mm");
}

/// dx = 4 mm: 5 particles through the thickness (reported, for the resolution study).
#[test]
#[ignore]
fn oscillating_plate_jaumann_dx4mm_two_periods() {
    check(&run_plate(0.004, 0.6, false), "Jaumann, dx = 4 mm");
}

/// Full version: dx = 1 mm (20 particles through the thickness), 5 periods (~50 min).
#[test]
#[ignore]
fn oscillating_plate_jaumann_dx1mm_five_periods() {
    check(&run_plate(0.001, 1.27, false), "Jaumann, dx = 1 mm");
}
