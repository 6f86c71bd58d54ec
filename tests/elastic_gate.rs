//! Antoci et al. (2007)'s elastic gate (`cases/elastic_gate.toml`, issue 8):
//! the free end's displacement against the digitized experiment
//! (../shared/reference/antoci2007_gate_tip_{x,y}_displacement_experiment.csv).
//! Issue 8's bound: within 20 % of the horizontal peak, 0.046 m.

use sphfsi::Simulation;
use std::path::Path;

/// The experiment's points (t, dx) and (t, dy), m.
const EXPERIMENT_DX: [(f64, f64); 9] = [
    (0.040154, 0.012537),
    (0.079923, 0.033997),
    (0.119305, 0.043953),
    (0.160618, 0.046386),
    (0.200386, 0.044174),
    (0.239768, 0.042994),
    (0.281081, 0.041150),
    (0.321236, 0.040044),
    (0.359846, 0.037389),
];
const EXPERIMENT_DY: [(f64, f64); 9] = [
    (0.039968, 0.001106),
    (0.079060, 0.010037),
    (0.119208, 0.015069),
    (0.160041, 0.017088),
    (0.200320, 0.016009),
    (0.240552, 0.013880),
    (0.281245, 0.012829),
    (0.320715, 0.012028),
    (0.360583, 0.010949),
];
const PEAK_DX: f64 = 0.046386;

fn case_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/elastic_gate.toml")).unwrap()
}

fn build(src: &str) -> Simulation {
    let case = sphfsi::case::parse(src, "elastic_gate.toml").expect("valid case");
    Simulation::new(case, "elastic_gate.toml", src).expect("builds")
}

/// The gate particle nearest the tracer point (the free end, mid-thickness).
fn tip(sim: &Simulation) -> usize {
    let p = &sim.particles;
    (0..p.len())
        .filter(|&i| p.is_solid(i))
        .min_by(|&a, &b| {
            let d = |i: usize| (p.x[i] - 0.1025).hypot(p.y[i] - 0.0005);
            d(a).total_cmp(&d(b))
        })
        .unwrap()
}

/// Runs `sim` through the experiment's times up to `t_end` and returns the
/// free end's (t, dx − dx_exp, dy − dy_exp) at each.
fn errors(sim: &mut Simulation, t_end: f64) -> Vec<(f64, f64, f64)> {
    let id = sim.particles.id[tip(sim)];
    let mut out = Vec::new();
    for (&(tx, ex), &(_, ey)) in EXPERIMENT_DX.iter().zip(&EXPERIMENT_DY) {
        if tx > t_end {
            break;
        }
        // The dx and dy series were digitized at slightly different times: dx's are used for both.
        sim.advance_to(tx, |_| {}).expect("the gate runs");
        let p = &sim.particles;
        let i = (0..p.len()).find(|&i| p.id[i] == id).unwrap();
        let (dx, dy) = (p.x[i] - p.x0[i], p.y[i] - p.y0[i]);
        println!("t = {tx:.4} s: dx = {dx:.5} m (experiment {ex:.5}), dy = {dy:.5} m (experiment {ey:.5})");
        out.push((tx, dx - ex, dy - ey));
    }
    out
}

/// Fast version: Δx = 1.25 mm (the gate 4 layers thick), to the first
/// experimental point, t = 0.04 s. Measured: dx 14.6 mm against 12.5
/// (+4.4 % of the peak), dy 1.36 mm against 1.11.
#[test]
fn the_gate_opens_as_in_the_experiment_over_its_first_40_ms() {
    let src = case_text()
        .replace("dx = 0.001\n", "dx = 0.00125\n")
        .replace("-0.006", "-0.005")
        .replace("1.006", "1.005")
        .replace("vtk = true", "vtk = false");
    let mut sim = build(&src);
    assert_eq!(sim.case.particles.dx, 0.00125, "the coarse lattice");
    let e = errors(&mut sim, 0.045);
    assert_eq!(e.len(), 1);
    let (_, ex, ey) = e[0];
    assert!(ex.abs() < 0.2 * PEAK_DX, "dx off by {ex} m");
    assert!(ey.abs() < 0.2 * PEAK_DX, "dy off by {ey} m");
}

/// The shipped case (Δx = 1 mm) over the experiment's 0.4 s: every point
/// within 20 % of the horizontal peak. Expected to fail: in session 15's run
/// the gate closed too early, −18.2 mm (39 % of the peak) at 0.24 s
/// (session 33, with the hydrostatic rows: −18.1 mm, 39.1 %; session 34,
/// with `no_penetration` on by default too: −18.2 mm, 39.3 %; and with
/// symplectic positions, the free-surface default since then too: 39.3 %). `cargo test --release --test
/// elastic_gate -- --ignored --nocapture`.
#[test]
#[ignore = "full resolution: about 20 min on 2 cores"]
fn the_gate_follows_the_experiment_within_20_percent_of_its_peak() {
    let mut sim = build(&case_text());
    let e = errors(&mut sim, 0.4);
    assert_eq!(e.len(), 9);
    let worst = e.iter().map(|&(_, ex, _)| ex.abs()).fold(0.0, f64::max);
    println!("largest |dx − experiment| {worst:.5} m = {:.1} % of the peak", 100.0 * worst / PEAK_DX);
    assert!(worst < 0.2 * PEAK_DX, "dx off by up to {worst} m");
}

/// A published SPH curve (t, d) from `tools/data/` (header lines start with `#`).
fn published(name: &str) -> Vec<(f64, f64)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/data").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("t_s"))
        .map(|l| {
            let (t, d) = l.split_once(',').expect("t,d");
            (t.trim().parse().unwrap(), d.trim().parse().unwrap())
        })
        .collect()
}

/// SPHinXsys' rubber (E = 7.8 MPa, ν = 0.47) at Δx = 1 mm against Khayyer et
/// al.'s (2018) ISPH-SPH result (digitized second-hand, `tools/data/`) from
/// 0.02 s to 0.38 s, every 20 ms of their curve: within 5 % of the
/// experiment's peak (2.3 mm). A regression bound, not issue 8's: session
/// 15's run of this variant was within 1.6 mm (3.4 %) of their dx and 0.7 mm
/// of their dy, while both published curves are 26 % and 33 % (Yang et al.
/// 2012) of the peak off the experiment (`tools/gate_compare.py --published`).
/// Session 16's run of this test failed: within 1.6 mm at each of the 12
/// points to 0.308 s, it blew up at t = 0.332 s (step 29 427, a gate
/// particle; the steps had shrunk to a quarter of the CLI run's, 29 427
/// against ≈ 5800 by then), after 100 min on a shared core. The CLI run of
/// the same case (`sphfsi run`, outputs every 5 ms) reached 0.4 s in 6960
/// steps, within 1.59 mm (3.4 %) of the curve: the two differ only in where
/// steps are shortened to land on a time, so the case is marginal somewhere
/// past 0.3 s (not diagnosed). Since outputs land in equal steps (session 20)
/// it runs through: session 21, all 14 points of their curve (0.0247 …
/// 0.3664 s) within 1.57 mm (3.4 % of the peak), 800 s on 2 threads.
/// Session 33, with the hydrostatic rows on by default: within 1.62 mm
/// (3.5 %), 749 s on one thread; session 34, with `no_penetration` on by
/// default too: within 1.62 mm (3.5 %), 1162 s on one thread beside the
/// other gate test; with symplectic positions, the free-surface default
/// since then too: within 1.35 mm (2.9 %), 1192 s.
/// `cargo test --release --test elastic_gate -- --ignored --nocapture`.
#[test]
#[ignore = "full resolution: about 20 min on 2 cores"]
fn the_softer_gate_follows_the_published_isph_sph_curve_within_5_percent() {
    let src = case_text()
        .replace("shear_modulus = 4.2857142857e6", "shear_modulus = 2.6530612245e6")
        .replace("bulk_modulus = 2.0e7", "bulk_modulus = 4.3333333333e7")
        .replace("vtk = true", "vtk = false");
    let mut sim = build(&src);
    let id = sim.particles.id[tip(&sim)];
    let curve = published("gate_khayyer2018_isph_sph_tip_x.csv");
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    let mut next = 0.02;
    for &(t, d) in curve.iter().filter(|&&(t, _)| (0.02..=0.38).contains(&t)) {
        if t < next {
            continue;
        }
        next = t + 0.02;
        sim.advance_to(t, |_| {}).expect("the gate runs");
        let p = &sim.particles;
        let i = (0..p.len()).find(|&i| p.id[i] == id).unwrap();
        let dx = p.x[i] - p.x0[i];
        println!("t = {t:.4} s: dx = {dx:.5} m, Khayyer et al. {d:.5} m, difference {:+.5} m", dx - d);
        worst = worst.max((dx - d).abs());
        checked += 1;
    }
    // The curve's points 20 ms apart from 0.02 s: 14, the last at 0.3664 s.
    assert!(checked == 14 && sim.t > 0.36, "{checked} points, to t = {} s", sim.t);
    println!("largest |dx − published| {worst:.5} m = {:.1} % of the peak", 100.0 * worst / PEAK_DX);
    assert!(worst < 0.05 * PEAK_DX, "dx off the published curve by up to {worst} m");
}
