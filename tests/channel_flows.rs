//! Start-up Poiseuille and Couette flow against the Morris et al. (1997)
//! series (reference README §2): L∞ error of the fluid velocity relative to
//! the peak speed V0 at τ = νt/L² = 0.0225, 0.045, 0.1125, 0.225 and at
//! steady state (τ = 1, where the series is within 5e-5 V0 of steady).

mod common;
use common::*;

const TAUS: [f64; 5] = [0.0225, 0.045, 0.1125, 0.225, 1.0];
/// Jacobi settings of these tests: the channel flows carry almost no pressure.
const SOLVER: &str = "[pressure.jacobi]\nomega = 0.9\ntolerance = 1e-3\n";

#[test]
fn series_solutions_match_reference_tables() {
    // Our series against the CSVs in the shared reference folder (computed there independently).
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference");
    for (file, f, scale) in [
        ("morris1997_poiseuille_startup_analytic.csv", poiseuille as fn(f64, f64) -> f64, V0),
        ("morris1997_couette_startup_analytic.csv", couette as fn(f64, f64) -> f64, V0),
    ] {
        let Ok(text) = std::fs::read_to_string(dir.join(file)) else {
            eprintln!("reference folder not found beside the checkout; skipping the table cross-check");
            return;
        };
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let taus: Vec<Option<f64>> =
            header[1..].iter().map(|h| h.rsplit('_').next().and_then(|s| s.parse().ok())).collect();
        for l in lines {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            let y = v[0] * L;
            for (k, tau) in taus.iter().enumerate() {
                let t = tau.unwrap_or(1e3); // "steady"
                let ours = f(y, t) / scale;
                assert!((ours - v[k + 1]).abs() < 1e-8, "{file} eta={} tau={t}: {ours} vs {}", v[0], v[k + 1]);
            }
        }
    }
}

#[test]
fn poiseuille_40_across_within_one_percent() {
    let e = channel_errors(40, false, &TAUS, SOLVER);
    for (tau, e) in TAUS.iter().zip(&e) {
        assert!(*e <= 0.01, "Poiseuille, 40 across, tau = {tau}: Linf/V0 = {e} > 1 %");
    }
}

#[test]
fn couette_40_across_within_one_percent() {
    let e = channel_errors(40, true, &TAUS, SOLVER);
    for (tau, e) in TAUS.iter().zip(&e) {
        assert!(*e <= 0.01, "Couette, 40 across, tau = {tau}: Linf/V0 = {e} > 1 %");
    }
}

/// Full version: 20, 40 and 80 across; prints the observed order and asserts
/// that the error falls with resolution at every τ.
#[test]
#[ignore]
fn channel_convergence_20_40_80() {
    for couette_flow in [false, true] {
        let errs: Vec<Vec<f64>> =
            [20, 40, 80].iter().map(|&n| channel_errors(n, couette_flow, &TAUS, SOLVER)).collect();
        for (k, tau) in TAUS.iter().enumerate() {
            let (e1, e2, e3) = (errs[0][k], errs[1][k], errs[2][k]);
            eprintln!(
                "{} tau={tau}: Linf/V0 {e1:.5} {e2:.5} {e3:.5}; order 20->40 {:.2}, 40->80 {:.2}",
                if couette_flow { "couette" } else { "poiseuille" },
                (e1 / e2).log2(),
                (e2 / e3).log2()
            );
            assert!(e2 < e1 && e3 < e2, "error does not fall with resolution at tau = {tau}");
        }
    }
}

/// Both channels with the pressure settings `extra` at 20 across (8× cheaper
/// than 40: half the particles, a quarter of the viscous step count): within
/// 1 % of the series at every τ, and within 1e-4 V0 of the Jacobi run at the
/// same resolution (the channels carry almost no pressure, so a solver that
/// disturbs the viscous flow shows here). Measured: Poiseuille 0.28–0.93 %,
/// Couette 3e-6–0.43 % for all three solvers; they differ from Jacobi by
/// ≤ 1.1e-6 V0.
fn both_channels_as_jacobi(label: &str, extra: &str) {
    for couette_flow in [false, true] {
        let e = channel_errors(20, couette_flow, &TAUS, extra);
        let reference = channel_errors(20, couette_flow, &TAUS, SOLVER);
        for ((tau, e), r) in TAUS.iter().zip(&e).zip(&reference) {
            assert!(*e <= 0.01, "{label}, couette={couette_flow}, 20 across, tau = {tau}: Linf/V0 = {e} > 1 %");
            assert!(
                (e - r).abs() <= 1e-4,
                "{label}, couette={couette_flow}, 20 across, tau = {tau}: Linf/V0 = {e}, Jacobi {r}"
            );
        }
    }
}

/// The weakly compressible step (c0 = 10 V0, linear EOS, δ = 0.1) on the same channels.
#[test]
fn wcsph_channels_as_jacobi() {
    both_channels_as_jacobi("wcsph", "[pressure]\nsolver = \"wcsph\"\n[pressure.wcsph]\nsound_speed = 1.25e-4\n");
}

/// The assembled CG step on the same channels.
#[test]
fn cg_channels_as_jacobi() {
    both_channels_as_jacobi("cg", "[pressure]\nsolver = \"cg\"\n[pressure.cg]\ntolerance = 1e-8\n");
}
