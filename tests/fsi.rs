//! Fluid–structure coupling (physics/fsi.rs): no-slip on elastic walls and the
//! exact exchange of momentum between fluid and solid.

use sphfsi::Simulation;
use sphfsi::analytic::AnalyticKind;
use sphfsi::particles::Particles;
use std::path::Path;

fn load(src: &str, name: &str) -> Simulation {
    let case = sphfsi::case::parse(src, name).unwrap();
    Simulation::new(case, name, src).unwrap()
}

/// `cases/poiseuille_elastic_walls.toml` at `n` particles across, the walls
/// kept at 6 layers (3 clamped), with shear modulus `g` and K = 10 G.
fn elastic_walls_case(n: usize, g: f64) -> String {
    let src =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/poiseuille_elastic_walls.toml"))
            .unwrap();
    let dx = 1.0e-3 / n as f64;
    let (w, c) = (6.0 * dx, 3.0 * dx);
    src.replace("dx = 2.5e-5", &format!("dx = {dx:e}"))
        .replace("shear_modulus = 1.0e3", &format!("shear_modulus = {g:e}"))
        .replace("bulk_modulus = 1.0e4", &format!("bulk_modulus = {:e}", 10.0 * g))
        .replace("y = [-1.5e-4, 0.0]", &format!("y = [{:e}, 0.0]", -w))
        .replace("clamp = [[0.0, 5.0e-4, -1.5e-4, -7.5e-5]]", &format!("clamp = [[0.0, 5.0e-4, {:e}, {:e}]]", -w, -c))
        .replace("y = [1.0e-3, 1.15e-3]", &format!("y = [1.0e-3, {:e}]", 1.0e-3 + w))
        .replace(
            "clamp = [[0.0, 5.0e-4, 1.075e-3, 1.15e-3]]",
            &format!("clamp = [[0.0, 5.0e-4, {:e}, {:e}]]", 1.0e-3 + c, 1.0e-3 + w),
        )
}

/// Start-up Poiseuille flow between clamped elastic walls
/// (`cases/poiseuille_elastic_walls.toml`) against the Morris series, with the
/// bound of the rigid-wall channel test, 1 % of the peak speed. `n` particles
/// across; the walls keep 6 layers.
fn elastic_walls(n: usize, taus: &[f64]) {
    let dx = 1.0e-3 / n as f64;
    let src = elastic_walls_case(n, 1.0e3);
    let mut sim = load(&src, "poiseuille_elastic_walls");
    for &tau in taus {
        sim.advance_to(tau, |_| {}).unwrap();
        let e = sphfsi::analytic::error(AnalyticKind::Poiseuille, &sim, 0.0);
        let p = &sim.particles;
        let moved = (0..p.len())
            .filter(|&i| p.is_solid(i))
            .map(|i| (p.x[i] - p.x0[i]).abs().max((p.y[i] - p.y0[i]).abs()))
            .fold(0.0, f64::max);
        eprintln!(
            "elastic walls, {n} across, tau = {tau}: Linf/V0 = {:.3} %, largest wall displacement {moved:.2e} m",
            100.0 * e
        );
        assert!(e <= 0.01, "tau = {tau}: {:.3} % of the peak speed", 100.0 * e);
        assert!(moved < 0.01 * dx, "the walls moved by {moved:e} m");
    }
}

/// The traction the fluid puts on the solid: in steady Poiseuille flow each
/// wall carries the shear stress τ_w = ρ F L/2 = 5e-5 Pa. The body force F
/// acts on the wall too, so at depth d below the wall surface the shear
/// stress is τ_w + ρ_s F d, and between the outermost free layer (d = Δx/2)
/// and the first free one (d = 5Δx/2) of a soft wall (G = 0.75 Pa,
/// K = 7.5 Pa) the mean shear strain is γ = (τ_w + ρ_s F 1.5Δx)/G. It is
/// measured as the difference of the two layers' mean x-displacements over
/// their distance 2Δx, on both walls; 20 across, t = 1 s (τ = 1, steady to
/// 5e-5).
#[test]
fn fluid_shear_strains_soft_walls() {
    let (n, g) = (20usize, 0.75);
    let dx = 1.0e-3 / n as f64;
    let src = elastic_walls_case(n, g);
    let mut sim = load(&src, "soft_walls");
    sim.advance_to(1.0, |_| {}).unwrap();
    let p = &sim.particles;
    // Mean x-displacement of the solid layer whose initial y is `y`.
    let layer = |y: f64| {
        let ids: Vec<usize> = (0..p.len()).filter(|&i| p.is_solid(i) && (p.y0[i] - y).abs() < 0.25 * dx).collect();
        assert!(!ids.is_empty(), "no layer at y = {y}");
        ids.iter().map(|&i| p.x[i] - p.x0[i]).sum::<f64>() / ids.len() as f64
    };
    let (rho, f) = (1000.0, 1.0e-4);
    let want = (rho * f * 1.0e-3 / 2.0 + rho * f * 1.5 * dx) / g;
    // Bottom wall: free layers at y = −2.5dx (first) … −0.5dx (outermost, against the fluid).
    let bottom = (layer(-0.5 * dx) - layer(-2.5 * dx)) / (2.0 * dx);
    // Top wall: the fluid drags its surface along +x too.
    let top = (layer(1.0e-3 + 0.5 * dx) - layer(1.0e-3 + 2.5 * dx)) / (2.0 * dx);
    let e = sphfsi::analytic::error(AnalyticKind::Poiseuille, &sim, 0.0);
    eprintln!(
        "soft walls: shear strain bottom {bottom:.4e}, top {top:.4e}, expected {want:.4e} ({:+.1} %, {:+.1} %); flow Linf/V0 {:.2} %",
        100.0 * (bottom / want - 1.0),
        100.0 * (top / want - 1.0),
        100.0 * e
    );
    for (name, v) in [("bottom", bottom), ("top", top)] {
        assert!((v / want - 1.0).abs() <= 0.05, "{name} wall strain {v:e} against {want:e}");
    }
}

/// 20 across, τ = 0.0225 (rigid walls at 20 across: 0.28 %).
#[test]
fn poiseuille_between_elastic_walls_20() {
    elastic_walls(20, &[0.0225]);
}

/// 40 across to τ = 0.1125 (rigid walls: 0.081 % at τ = 0.0225, 0.20 % at 0.1125).
#[test]
#[ignore]
fn poiseuille_between_elastic_walls_40() {
    elastic_walls(40, &[0.0225, 0.1125]);
}

fn momentum(p: &Particles) -> [f64; 2] {
    let mut m = [0.0, 0.0];
    for i in 0..p.len() {
        m[0] += p.mass[i] * p.u[i];
        m[1] += p.mass[i] * p.v[i];
    }
    m
}

/// A free elastic block (ρ = 1500) moving through water at rest in a
/// periodic box: every fluid–solid pair force (pressure and viscous) acts on
/// both partners with opposite signs, so the total momentum stays at its
/// initial value to round-off while it passes from the solid to the fluid.
#[test]
fn fluid_solid_momentum_exchange_is_exact() {
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/elastic_block_in_water.toml"))
        .unwrap();
    let mut sim = load(&src, "elastic_block_in_water");
    let m0 = momentum(&sim.particles);
    let solid_m0: f64 = (0..sim.particles.len())
        .filter(|&i| sim.particles.is_solid(i))
        .map(|i| sim.particles.mass[i] * sim.particles.u[i])
        .sum();
    sim.advance_to(0.05, |_| {}).unwrap();
    let p = &sim.particles;
    let m1 = momentum(p);
    let solid_m1: f64 = (0..p.len()).filter(|&i| p.is_solid(i)).map(|i| p.mass[i] * p.u[i]).sum();
    let scale = m0[0].hypot(m0[1]);
    let drift = (m1[0] - m0[0]).hypot(m1[1] - m0[1]) / scale;
    eprintln!(
        "momentum: drift {drift:.2e} of the initial; the solid kept {:.1} % of its x-momentum",
        100.0 * solid_m1 / solid_m0
    );
    assert!(drift < 1e-10, "total momentum drifted by {drift:e}");
    assert!(solid_m1 < 0.9 * solid_m0, "the fluid did not take momentum from the solid");
}

/// The same block ten times as dense as the water (ρ = 10 000, FSI2's flag):
/// with eq. 25's P_a/ρ_a² + P_b/ρ_b² for the fluid–solid pairs and the PPE's
/// 8 m_b/(ρ_a + ρ_b)², the water's pressure pushed the block ten times too
/// hard and the run blew up at step 3. With the density-jump forms
/// (pressure_gradient.rs, poisson.rs) it runs, momentum is still exchanged
/// exactly, and the heavy block, with 6.7 times the light one's momentum,
/// keeps more of it.
#[test]
fn heavy_block_in_water_is_stable_and_exchanges_momentum_exactly() {
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/elastic_block_in_water.toml"))
        .unwrap();
    let kept = |src: &str| {
        let mut sim = load(src, "block");
        let solid =
            |p: &Particles| -> f64 { (0..p.len()).filter(|&i| p.is_solid(i)).map(|i| p.mass[i] * p.u[i]).sum() };
        let (m0, s0) = (momentum(&sim.particles), solid(&sim.particles));
        sim.advance_to(0.05, |_| {}).unwrap();
        let m1 = momentum(&sim.particles);
        let drift = (m1[0] - m0[0]).hypot(m1[1] - m0[1]) / m0[0].hypot(m0[1]);
        (drift, solid(&sim.particles) / s0, sim.step)
    };
    let heavy = src.replace("density = 1500.0", "density = 10000.0");
    assert_ne!(heavy, src);
    let (drift, heavy_kept, steps) = kept(&heavy);
    let (_, light_kept, _) = kept(&src);
    eprintln!(
        "heavy block: {steps} steps, momentum drift {drift:.2e}; kept {:.1} % of its x-momentum (light block {:.1} %)",
        100.0 * heavy_kept,
        100.0 * light_kept
    );
    assert!(drift < 1e-10, "total momentum drifted by {drift:e}");
    assert!(heavy_kept > light_kept && heavy_kept < 1.0, "kept {heavy_kept} against {light_kept}");
}

/// The seed's case (`cases/pulsatile_channel.toml`: flexible walls, G =
/// 1.5 MPa, dt = 1.22e-6 s from the wall's elastic waves) through its first
/// 205 steps (0.25 ms). Before the traction-free faces (P = 0 rows on the
/// wall's outer face, fsi::volume_fraction_ratio) and the Δt-scaled shift it
/// blew up within 4 to 19 steps: the pressure on the outer face threw it off,
/// and the per-step shift drew the fluid into the walls. Checked: the wall's
/// outer faces carry P = 0, the fluid moves only as its velocity carries it,
/// no fluid is inside a wall, and the walls stay still (the load is still
/// a few Pa).
#[test]
fn seed_channel_with_flexible_walls_first_steps() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/pulsatile_channel.toml");
    // Single-rate: every particle at the wall's elastic step, at the Courant
    // number 0.25 this test was written for (the case steps its wall at 0.5).
    let src = std::fs::read_to_string(&path)
        .unwrap()
        .replace("multirate = true", "multirate = false")
        .replace("elastic = 0.5 ", "elastic = 0.25 ");
    let mut sim = load(&src, "pulsatile_channel");
    let start: Vec<(f64, f64)> = {
        let p = &sim.particles;
        (0..p.len()).map(|i| (p.x[i], p.y[i])).collect()
    };
    let ids0: Vec<u32> = sim.particles.id.clone();
    let mut steps = 0;
    sim.advance_to(2.5e-4, |_| steps += 1).unwrap();
    let p = &sim.particles;
    let (mut outer, mut outer_nonzero, mut moved_fluid, mut moved_wall) = (0, 0, 0.0f64, 0.0f64);
    for i in 0..p.len() {
        let id = p.id[i];
        let Some(j) = ids0.iter().position(|&k| k == id) else { continue };
        let d = (p.x[i] - start[j].0).hypot(p.y[i] - start[j].1);
        if p.is_solid(i) {
            moved_wall = moved_wall.max(d);
            // The outer face's layer (y = ±0.01775) away from the clamps.
            if (p.y0[i].abs() - 0.01775).abs() < 1e-6 && p.fixed[i] == 0 {
                outer += 1;
                if p.p[i] != 0.0 {
                    outer_nonzero += 1;
                }
            }
        } else if p.is_fluid(i) {
            moved_fluid = moved_fluid.max(d);
            assert!(p.y[i].abs() < 0.015, "fluid id {id} at y = {} is inside a wall", p.y[i]);
        }
    }
    eprintln!(
        "seed channel: {steps} steps to t = {:.3e} s, dt {:.3e} s; fluid moved <= {moved_fluid:.3e} m, wall <= {moved_wall:.3e} m; \
         outer-face rows {outer}, non-zero P {outer_nonzero}; closest pair {:.3} dx",
        sim.t,
        sim.last.dt,
        sim.closest_pair()
    );
    assert!(steps >= 200, "{steps} steps");
    assert!(outer >= 2 * 180 && outer_nonzero == 0, "{outer_nonzero} of {outer} outer-face rows with P ≠ 0");
    // Advection: 8.7 mm/s for 2.5e-4 s is 2.2e-6 m. The scaled shift, at most
    // 0.1 h per fluid step (3.7e-3 s), adds up to ~8e-6 m over 2.5e-4 s; it
    // reaches that cap beside the clamp. Unscaled, the cap 0.1 h = 1.2e-4 m
    // applies to every one of the 205 steps.
    assert!(moved_fluid < 2.5e-5, "fluid moved {moved_fluid:e} m");
    assert!(moved_wall < 1.0e-7, "wall moved {moved_wall:e} m");
}

/// `src` with multi-rate stepping switched on (`[time] multirate`), at most
/// `cap` sub-steps per step when given.
fn multirate(src: &str, cap: Option<u32>) -> String {
    let extra = match cap {
        Some(c) => format!("[time]\nmultirate = true\nmax_substeps = {c}\n"),
        None => "[time]\nmultirate = true\n".to_string(),
    };
    assert!(src.contains("[time]\n"), "the case has no [time] table");
    src.replacen("[time]\n", &extra, 1)
}

/// Multi-rate stepping with one sub-step per step (`max_substeps = 1`) is the
/// single-rate step (multirate.rs: c = 1, the predictor's held pressure drops
/// out), up to the order of the sums: the elastic block in water over 40 steps.
#[test]
fn multirate_with_one_substep_is_the_single_rate_step() {
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/elastic_block_in_water.toml"))
        .unwrap();
    let mut single = load(&src, "single");
    let mut multi = load(&multirate(&src, Some(1)), "multi");
    for _ in 0..40 {
        let dt = single.next_dt();
        assert_eq!(dt, multi.next_dt());
        assert_eq!(multi.substeps(dt), 1);
        single.step_once(dt).unwrap();
        multi.step_once(dt).unwrap();
    }
    let (a, b) = (&single.particles, &multi.particles);
    let (mut dx, mut du, mut umax) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..a.len() {
        dx = dx.max((a.x[i] - b.x[i]).abs()).max((a.y[i] - b.y[i]).abs());
        du = du.max((a.u[i] - b.u[i]).abs()).max((a.v[i] - b.v[i]).abs());
        umax = umax.max(a.u[i].hypot(a.v[i]));
    }
    eprintln!("one sub-step vs single-rate, 40 steps: |dx| <= {dx:.2e} m, |du| <= {du:.2e} m/s (u max {umax:.2e})");
    // Rounding: the CG solve spreads the last-bit differences of the sums.
    assert!(dx < 1e-15 && du < 1e-10 * umax, "|dx| {dx:e} m, |du| {du:e} m/s");
}

/// Multi-rate on the elastic block in water (elastic step 6.4e-5 s, the
/// fluid's own 0.025 s): the solid's final sub-steps take the same pair
/// forces as the fluid does over the step, so the total momentum holds to
/// round-off while the block hands it to the water. The block's motion
/// converges to the single-rate run's as the step is capped at 40 and then 10
/// sub-steps (first order in the fluid step: the pressure is held over it).
#[test]
fn multirate_momentum_exchange_is_exact() {
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/elastic_block_in_water.toml"))
        .unwrap();
    let solid = |p: &Particles| {
        let ids: Vec<usize> = (0..p.len()).filter(|&i| p.is_solid(i)).collect();
        let m: f64 = ids.iter().map(|&i| p.mass[i]).sum();
        let c = |f: &dyn Fn(usize) -> f64| ids.iter().map(|&i| p.mass[i] * f(i)).sum::<f64>() / m;
        [c(&|i| p.x[i]), c(&|i| p.y[i])]
    };
    let mut single = load(&src, "single");
    single.advance_to(0.05, |_| {}).unwrap();
    let xs = solid(&single.particles);
    let travel = 0.05 * 0.01f64.hypot(0.004);
    let mut errors = vec![];
    for cap in [40u32, 10] {
        let mut sim = load(&multirate(&src, Some(cap)), "multi");
        let m0 = momentum(&sim.particles);
        let n = sim.substeps(sim.next_dt());
        sim.advance_to(0.05, |_| {}).unwrap();
        let m1 = momentum(&sim.particles);
        let drift = (m1[0] - m0[0]).hypot(m1[1] - m0[1]) / m0[0].hypot(m0[1]);
        let xm = solid(&sim.particles);
        let e = (xm[0] - xs[0]).hypot(xm[1] - xs[1]) / travel;
        eprintln!(
            "multi-rate block, {n} sub-steps per step, {} steps: momentum drift {drift:.2e}; block centre vs single-rate \
             {:.3} % of its travel",
            sim.step,
            100.0 * e
        );
        assert_eq!(n, cap);
        assert!(drift < 1e-10, "total momentum drifted by {drift:e}");
        errors.push(e);
    }
    assert!(errors[1] < 0.005 && errors[1] < 0.5 * errors[0], "centre errors {errors:?} of the travel");
}

/// Start-up Poiseuille flow between clamped elastic walls (G = 1 kPa), 20
/// across, multi-rate: ~80 wall sub-steps per fluid step, and the flow still
/// meets the Morris series within the rigid-wall bound, 1 % of the peak speed.
#[test]
fn multirate_poiseuille_between_elastic_walls_20() {
    let src = multirate(&elastic_walls_case(20, 1.0e3), None);
    let mut sim = load(&src, "poiseuille_elastic_walls_multirate");
    let dt = sim.next_dt();
    let n = sim.substeps(dt);
    sim.advance_to(0.0225, |_| {}).unwrap();
    let e = sphfsi::analytic::error(AnalyticKind::Poiseuille, &sim, 0.0);
    eprintln!(
        "multi-rate elastic walls, 20 across: {n} sub-steps per step, {} steps, Linf/V0 = {:.3} %",
        sim.step,
        100.0 * e
    );
    assert!(n > 20, "{n} sub-steps");
    assert!(e <= 0.01, "{:.3} % of the peak speed", 100.0 * e);
}

/// Mid-span displacement of the top wall's tracer (`[[tracer]] top_midspan`).
fn top_midspan(sim: &Simulation) -> f64 {
    let p = &sim.particles;
    let i = (0..p.len())
        .filter(|&i| p.is_solid(i))
        .min_by(|&a, &b| {
            let d = |i: usize| (p.x0[i] - 0.04525).hypot(p.y0[i] - 0.01525);
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    p.y[i] - p.y0[i]
}

/// The seed's case as shipped (multi-rate, fluid steps of at most 15 wall
/// sub-steps of 0.5 h/c) through its first 0.01 s: 273 steps of 15 sub-steps
/// each (measured w = 2.009e-7 m; 2.000e-7 m at 30 sub-steps of 0.25 h/c, the
/// setting until session 12; 2.17e-7 m at the earlier cap of 100),
/// no fluid inside a wall, the outer faces at P = 0, and the mid-span
/// displacement within 10 % of the single-rate run's 2.078e-7 m at that time
/// (recorded from `sphfsi run` of the case with `multirate = false`, 8166
/// steps; the full comparison is the ignored test below).
#[test]
fn seed_channel_multirate_first_hundredth_second() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/pulsatile_channel.toml");
    let mut sim = Simulation::from_file(&path).unwrap();
    let n = sim.substeps(sim.next_dt());
    let mut steps = 0;
    sim.advance_to(0.01, |_| steps += 1).unwrap();
    let p = &sim.particles;
    for i in 0..p.len() {
        if p.is_fluid(i) {
            assert!(p.y[i].abs() < 0.015, "fluid id {} at y = {} is inside a wall", p.id[i], p.y[i]);
        }
        if p.is_solid(i) && p.fixed[i] == 0 && (p.y0[i].abs() - 0.01775).abs() < 1e-6 {
            assert_eq!(p.p[i], 0.0, "outer-face particle id {} has P = {}", p.id[i], p.p[i]);
        }
    }
    let w = top_midspan(&sim);
    eprintln!("seed channel, multi-rate: {n} sub-steps per step, {steps} steps to 0.01 s; mid-span w = {w:.4e} m");
    assert_eq!(n, 15);
    assert!((w / 2.078e-7 - 1.0).abs() < 0.1, "w = {w:e} m");
}

/// Multi-rate against single-rate on the seed's case over 0.05 s (22 min
/// single-rate on one core): mid-span displacement within 3 % of the
/// single-rate run's largest, over outputs every 5 ms (measured with
/// tools/compare_runs.py at 10 ms: 1.8 % at the case's cap of 30, 2.5 % at
/// 100; closing note of issue 7).
#[test]
#[ignore]
fn seed_channel_multirate_against_single_rate() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/pulsatile_channel.toml");
    let src = std::fs::read_to_string(&path).unwrap();
    let mut multi = load(&src, "multi");
    // The reference steps at the Courant number 0.25 (the case's wall steps at 0.5).
    let mut single = load(
        &src.replace("multirate = true", "multirate = false").replace("elastic = 0.5 ", "elastic = 0.25 "),
        "single",
    );
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    for k in 1..=10 {
        let t = 0.005 * k as f64;
        multi.advance_to(t, |_| {}).unwrap();
        single.advance_to(t, |_| {}).unwrap();
        let (a, b) = (top_midspan(&multi), top_midspan(&single));
        worst = worst.max((a - b).abs());
        peak = peak.max(b.abs());
        eprintln!("t = {t:.3}: w multi-rate {a:.4e}, single-rate {b:.4e} m");
    }
    eprintln!("largest difference {:.2} % of the single-rate peak {peak:.3e} m", 100.0 * worst / peak);
    assert!(worst < 0.03 * peak, "{worst:e} m against the peak {peak:e} m");
}
