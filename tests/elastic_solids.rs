//! Elastic-solid validations of issue 3 besides the oscillating plate
//! (`oscillating_plate.rs`): the freely spinning disc (angular momentum and the
//! Jaumann rotation terms), the clamped–clamped beam under a body force
//! (static deflection against beam theory), and Turek–Hron CSM3.
//! Fast versions run in `cargo test`; full ones are `#[ignore]`d.

use sphfsi::Simulation;
use sphfsi::particles::Particles;
use std::path::Path;

fn case_src(file: &str, edits: &[(&str, &str)]) -> String {
    let mut src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(file)).unwrap();
    for (from, to) in edits {
        assert!(src.contains(from), "{file}: `{from}` not found");
        src = src.replacen(from, to, 1);
    }
    src
}

fn sim(file: &str, edits: &[(&str, &str)]) -> Simulation {
    let src = case_src(file, edits);
    let case = sphfsi::case::parse(&src, file).unwrap();
    Simulation::new(case, file, &src).unwrap()
}

/// Switches a case to the total-Lagrangian solid with the quadratic gradient.
const TL: (&str, &str) = (
    "gradient_correction = true",
    "gradient_correction = true\nformulation = \"total-lagrangian\"\ntl_gradient = \"quadratic\"",
);

// ---------------------------------------------------------------- spinning disc

/// Angular momentum Σ m (x v − y u) about the centre of mass.
fn angular_momentum(p: &Particles) -> f64 {
    let m: f64 = p.mass.iter().sum();
    let xc = p.mass.iter().zip(&p.x).map(|(m, x)| m * x).sum::<f64>() / m;
    let yc = p.mass.iter().zip(&p.y).map(|(m, y)| m * y).sum::<f64>() / m;
    (0..p.len()).map(|i| p.mass[i] * ((p.x[i] - xc) * p.v[i] - (p.y[i] - yc) * p.u[i])).sum()
}

/// Largest |σ_rθ| over the particles within `r_in` of the centre of mass
/// (Cauchy stress σ = −P I + S in the polar frame). The
/// lattice cut to a circle has a jagged rim, whose particles carry a
/// non-axisymmetric stress whatever the rotation model.
fn max_polar_shear(p: &Particles, r_in: f64) -> f64 {
    let m: f64 = p.mass.iter().sum();
    let xc = p.mass.iter().zip(&p.x).map(|(m, x)| m * x).sum::<f64>() / m;
    let yc = p.mass.iter().zip(&p.y).map(|(m, y)| m * y).sum::<f64>() / m;
    (0..p.len())
        .filter(|&i| (p.x[i] - xc).hypot(p.y[i] - yc) < r_in)
        .map(|i| {
            let th = (p.y[i] - yc).atan2(p.x[i] - xc);
            let (c, s) = (th.cos(), th.sin());
            let (sxx, sxy, syy) = (p.sxx[i] - p.p[i], p.sxy[i], p.syy[i] - p.p[i]);
            ((syy - sxx) * s * c + sxy * (c * c - s * s)).abs()
        })
        .fold(0.0, f64::max)
}

fn max_stress(p: &Particles) -> f64 {
    (0..p.len())
        .map(|i| (p.sxx[i] - p.p[i]).abs().max(p.sxy[i].abs()).max((p.syy[i] - p.p[i]).abs()))
        .fold(0.0, f64::max)
}

/// Spins the disc of `cases/spinning_disc.toml` for two turns at spacing `dx`;
/// returns (max |L/L0 − 1|, max |σ_rθ| / σ_c, max |σ| / σ_c) with σ_c the
/// centre stress of the steadily rotating plane-strain disc,
/// (3 − 2ν)/(8(1 − ν)) ρ Ω² R² (Timoshenko & Goodier §32).
fn spin(dx: f64, tl: bool) -> (f64, f64, f64) {
    let dxs = format!("dx = {dx:e}");
    let mut edits = vec![("dx = 0.002", dxs.as_str())];
    if tl {
        edits.push(TL);
        // Multi-rate, 30 elastic sub-steps per step (`multirate::frozen_viscosity`).
        // Single-rate at dx = 4 mm: 2.00e-15, 0.048 and 1.599 for the three figures.
        edits.push(("[time]\n", "[time]\nmultirate = true\nmax_substeps = 30\n"));
    }
    let mut s = sim("spinning_disc.toml", &edits);
    let (rho, omega, r, nu) = (1000.0, 20.0 * std::f64::consts::PI, 0.05, 0.3975);
    let sigma_c = (3.0 - 2.0 * nu) / (8.0 * (1.0 - nu)) * rho * omega * omega * r * r;
    let l0 = angular_momentum(&s.particles);
    let (mut dl, mut shear, mut smax) = (0.0f64, 0.0f64, 0.0f64);
    let mut k = 1;
    while s.t < 0.2 - 1e-12 {
        s.advance_to((k as f64 * 0.005).min(0.2), |_| {}).unwrap();
        k += 1;
        dl = dl.max((angular_momentum(&s.particles) / l0 - 1.0).abs());
        shear = shear.max(max_polar_shear(&s.particles, r - 3.0 * dx) / sigma_c);
        smax = smax.max(max_stress(&s.particles) / sigma_c);
    }
    eprintln!(
        "spinning disc dx = {dx} ({}): max |L/L0 - 1| = {dl:.2e}, max |sigma_rt| (r < R - 3 dx) = {shear:.3} sigma_c, max |sigma| = {smax:.3} sigma_c",
        if tl { "total-Lagrangian" } else { "Jaumann" }
    );
    (dl, shear, smax)
}

/// The bounds: angular momentum within 1 % over 2 turns (issue 3). Spurious
/// stress: a rotation error of angle φ turns the axisymmetric centrifugal
/// stress into a polar shear (σ_rr − σ_θθ) sin 2φ ~ σ_c sin 2φ, so σ_rθ stays
/// below 0.1 σ_c only if the stress follows the body to within ~3°; started
/// stress-free, the disc rings about the steady state, so |σ| ≤ 2.5 σ_c.
fn check_spin((dl, shear, smax): (f64, f64, f64)) {
    assert!(dl < 0.01, "angular momentum drifted by {:.2} %", 100.0 * dl);
    assert!(shear < 0.1, "polar shear stress {shear:.3} sigma_c");
    assert!(smax < 2.5, "stress {smax:.3} sigma_c");
}

/// The seed's Jaumann model: fails the polar-shear bound (measured
/// 0.206 σ_c inside r < R − 3dx, angular momentum within 0.6 %).
#[test]
#[ignore]
fn spinning_disc_jaumann_dx4mm() {
    check_spin(spin(0.004, false));
}

#[test]
fn spinning_disc_total_lagrangian_dx4mm() {
    check_spin(spin(0.004, true));
}

#[test]
#[ignore]
fn spinning_disc_dx2mm_both() {
    check_spin(spin(0.002, false));
    check_spin(spin(0.002, true));
}

// ---------------------------------------------------------------- clamped beam

/// Plane-strain beam theory for `cases/clamped_beam.toml`: L = 0.09, t = 0.003,
/// G = 1.5 MPa, ν = 0.45 (K = 14.5 MPa), ρ = 1100, g = 20: E' = 2G/(1 − ν),
/// Euler–Bernoulli w = q L⁴/(384 E' I) and Timoshenko's shear term q L²/(8κGt).
fn beam_theory() -> (f64, f64) {
    let (l, t, g_mod, nu, rho, g) = (0.09f64, 0.003f64, 1.5e6, 0.45, 1100.0, 20.0);
    let e_ps = 2.0 * g_mod / (1.0 - nu);
    let q = rho * g * t;
    let eb = q * l.powi(4) / (384.0 * e_ps * t.powi(3) / 12.0);
    let shear = q * l * l / (8.0 * (5.0 / 6.0) * g_mod * t);
    (eb, eb + shear)
}

/// Mid-span deflection at rest (mean over the particles of the mid-span
/// column, so the neutral axis whatever the layer count) and its change over
/// the last 10 ms (the residual motion).
fn beam(dx: f64, tl: bool, t_end: f64) -> (f64, f64) {
    let dxs = format!("dx = {dx:e}");
    let tes = format!("t_end = {t_end}");
    // The case file is total-Lagrangian (quadratic gradient).
    let mut edits = vec![("dx = 0.0005", dxs.as_str()), ("t_end = 0.06", tes.as_str())];
    if !tl {
        edits.push(("formulation = \"total-lagrangian\"", "formulation = \"jaumann\""));
    }
    let mut s = sim("clamped_beam.toml", &edits);
    let mid = |p: &Particles| {
        let col: Vec<usize> = (0..p.len()).filter(|&i| (p.x0[i] - 0.045).abs() < 0.5 * dx + 1e-9).collect();
        assert!(!col.is_empty());
        col.iter().map(|&i| p.y[i] - p.y0[i]).sum::<f64>() / col.len() as f64
    };
    s.advance_to(t_end - 0.01, |_| {}).unwrap();
    let w1 = mid(&s.particles);
    s.advance_to(t_end, |_| {}).unwrap();
    let w = mid(&s.particles);
    (-w, (w - w1).abs())
}

fn check_beam(dx: f64, tl: bool, t_end: f64) -> f64 {
    let (eb, timo) = beam_theory();
    let (w, drift) = beam(dx, tl, t_end);
    let name = if tl { "total-Lagrangian" } else { "Jaumann" };
    eprintln!(
        "clamped beam dx = {dx} ({name}): w = {w:.4e} m, Euler-Bernoulli {eb:.4e} ({:+.1} %), Timoshenko {timo:.4e} ({:+.1} %), drift over 10 ms {drift:.1e} m",
        100.0 * (w / eb - 1.0),
        100.0 * (w / timo - 1.0)
    );
    assert!(drift < 0.005 * w, "not at rest: moved {drift:e} m in the last 10 ms");
    w
}

/// The seed's wall resolution (dx = 0.5 mm, 6 particles through the
/// thickness), total-Lagrangian: within 5 % of Euler–Bernoulli (issue 3).
#[test]
fn clamped_beam_dx05mm_total_lagrangian() {
    let (eb, _) = beam_theory();
    let w = check_beam(0.0005, true, 0.06);
    assert!((w / eb - 1.0).abs() <= 0.05, "{:.1} % off Euler-Bernoulli", 100.0 * (w / eb - 1.0));
}

/// Three resolutions (4, 6 and 8 particles through the thickness), total-Lagrangian.
#[test]
#[ignore]
fn clamped_beam_three_resolutions_total_lagrangian() {
    let (eb, _) = beam_theory();
    let w: Vec<f64> = [0.00075, 0.0005, 0.000375].iter().map(|&dx| check_beam(dx, true, 0.06)).collect();
    let err: Vec<f64> = w.iter().map(|w| (w / eb - 1.0).abs()).collect();
    eprintln!("|errors| against Euler-Bernoulli: {err:?}");
    assert!(err[1] <= 0.05 && err[2] <= 0.05, "{:.1} / {:.1} % off Euler-Bernoulli", 100.0 * err[1], 100.0 * err[2]);
    assert!(err[2] < err[0], "no convergence: {err:?}");
}

/// The seed's hypo-elastic (Jaumann) solid on the same beam at dx = 0.5 mm.
#[test]
#[ignore]
fn clamped_beam_dx05mm_jaumann() {
    let (eb, _) = beam_theory();
    let w = check_beam(0.0005, false, 0.06);
    assert!((w / eb - 1.0).abs() <= 0.05, "{:.1} % off Euler-Bernoulli", 100.0 * (w / eb - 1.0));
}

// ---------------------------------------------------------------- Turek–Hron CSM3

/// Mean, amplitude ((max + min)/2, (max − min)/2) and frequency (from the
/// spacing of the maxima) of u_y at point A (`cases/turek_hron_csm3.toml`).
fn csm3(dx: f64, t_end: f64) -> (f64, f64, f64) {
    let dxs = format!("dx = {dx:e}");
    let mut s = sim("turek_hron_csm3.toml", &[("dx = 0.002", dxs.as_str())]);
    let id = sphfsi::probes::tracer_id(&s.particles, [0.6, 0.2]).unwrap();
    let (mut t, mut y) = (vec![0.0], vec![0.0]);
    let mut k = 1;
    while s.t < t_end - 1e-12 {
        s.advance_to((k as f64 * 0.002).min(t_end), |_| {}).unwrap();
        k += 1;
        let p = &s.particles;
        let i = p.id.iter().position(|&q| q == id).unwrap();
        t.push(s.t);
        y.push(p.y[i] - p.y0[i]);
    }
    let mut maxima = Vec::new();
    for i in 1..y.len() - 1 {
        if y[i] > y[i - 1] && y[i] >= y[i + 1] {
            maxima.push(t[i]);
        }
    }
    let (lo, hi) = y.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    assert!(maxima.len() >= 2, "fewer than two maxima by t = {t_end}");
    let freq = (maxima.len() - 1) as f64 / (maxima[maxima.len() - 1] - maxima[0]);
    (0.5 * (hi + lo), 0.5 * (hi - lo), freq)
}

/// Reference (Turek & Hron 2006): u_y(A) = −63.607e-3 ± 65.160e-3 m at 1.0995 Hz.
#[test]
#[ignore]
fn turek_hron_csm3_dx2mm() {
    let (mean, amp, freq) = csm3(0.002, 3.0);
    let e = [mean / -63.607e-3 - 1.0, amp / 65.160e-3 - 1.0, freq / 1.0995 - 1.0];
    eprintln!(
        "CSM3 dx = 2 mm: u_y mean {mean:.4e} ({:+.1} %), amplitude {amp:.4e} ({:+.1} %), frequency {freq:.4} Hz ({:+.1} %)",
        100.0 * e[0],
        100.0 * e[1],
        100.0 * e[2]
    );
    for (name, err) in ["mean", "amplitude", "frequency"].iter().zip(e) {
        assert!(err.abs() <= 0.05, "CSM3 {name} {:.1} % off the reference", 100.0 * err);
    }
}
