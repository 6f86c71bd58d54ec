//! Walls stop the fluid: no particle crosses a wall surface, and a flow
//! pushed into the walls loses its normal velocity there.

mod common;
use common::*;

#[test]
fn no_leakage_through_walls() {
    // A divergence-free field v = U sin(2πx/Lx), U = 100 V0, that would carry
    // fluid 3 spacings into the walls within the run; the pressure step must
    // stop it at the wall surfaces y = 0 and y = L.
    let n = 20;
    let dx = L / n as f64;
    let lx = 10.0 * dx;
    let src = channel_case(n, false, "").replace(
        "y = [0.0, 1e-3]\n",
        &format!("y = [0.0, 1e-3]\nvelocity = [0.0, \"{u:e}*sin(2*pi*x/{lx:e})\"]\n", u = 100.0 * V0),
    );
    assert!(src.contains("velocity = [0.0"), "test case was not modified:\n{src}");
    let mut sim = build(&src);
    let mut min_gap = f64::INFINITY;
    for _ in 0..400 {
        let dt = sim.next_dt();
        sim.step_once(dt).unwrap();
        let p = &sim.particles;
        for i in 0..p.len() {
            if p.is_fluid(i) {
                min_gap = min_gap.min(p.y[i]).min(L - p.y[i]);
            }
        }
    }
    eprintln!("closest approach of a fluid particle to a wall surface: {:.3} dx", min_gap / dx);
    assert!(min_gap > 0.25 * dx, "a fluid particle came within {:.3} dx of a wall surface", min_gap / dx);
    // The normal velocity at the walls is gone: only a small circulation remains.
    let p = &sim.particles;
    let vmax = (0..p.len()).filter(|&i| p.is_fluid(i)).map(|i| p.v[i].abs()).fold(0.0, f64::max);
    eprintln!("max |v| after the run: {:.3e} of the initial amplitude", vmax / (100.0 * V0));
    assert!(vmax < 0.05 * 100.0 * V0, "max |v| = {} of the initial amplitude", vmax / (100.0 * V0));
}

#[test]
fn a_non_finite_state_stops_with_step_phase_and_particle() {
    let src = channel_case(20, false, "").replace("y = [0.0, 1e-3]\n", "y = [0.0, 1e-3]\nvelocity = [\"0/0\", 0.0]\n");
    let mut sim = build(&src);
    let dt = sim.next_dt();
    let e = sim.step_once(dt).unwrap_err().to_string();
    assert!(e.contains("step 0") && e.contains("phase `prediction`") && e.contains("particle id 0"), "{e}");
}
