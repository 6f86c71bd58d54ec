//! Turek & Hron (2006) CFD2 (`cases/turek_hron_cfd2.toml`): a cylinder with a
//! flag, one rigid `[[wall]]` given as the union of a circle and a polygon.

use sphfsi::Simulation;
use sphfsi::particles::Kind;

fn shipped() -> Simulation {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/turek_hron_cfd2.toml");
    Simulation::from_file(&path).unwrap()
}

/// The body takes the lattice points of the circle and the flag, once each;
/// the fluid leaves them out; the flag's faces get their own normals and the
/// cylinder radial ones.
#[test]
fn the_cylinder_and_flag_are_cut_from_the_channel() {
    let sim = shipped();
    let p = &sim.particles;
    let dx = 0.005;
    let in_circle = |x: f64, y: f64| (x - 0.2f64).hypot(y - 0.2) <= 0.05;
    let in_flag = |x: f64, y: f64| (0.2..=0.6).contains(&x) && (0.19..=0.21).contains(&y);
    // Lattice points of the body's block [0.15, 0.6] x [0.15, 0.25] in the union.
    let mut expected = 0;
    for j in 0..20 {
        for i in 0..90 {
            let (x, y) = (0.15 + (i as f64 + 0.5) * dx, 0.15 + (j as f64 + 0.5) * dx);
            expected += usize::from(in_circle(x, y) || in_flag(x, y));
        }
    }
    let body = sim.case.fluid.len() + 2; // the third [[wall]]
    let mut n_body = 0;
    let mut n_fluid = 0;
    for i in 0..p.len() {
        let (x, y) = (p.x[i], p.y[i]);
        match p.kind_of(i) {
            Kind::Fluid => {
                n_fluid += 1;
                assert!(!(in_circle(x, y) || in_flag(x, y)), "fluid id {} inside the body at ({x}, {y})", p.id[i]);
            }
            Kind::Wall if p.block[i] as usize == body => {
                n_body += 1;
                let (nx, ny, d) = (p.wall_nx[i], p.wall_ny[i], p.wall_depth[i]);
                assert!((nx.hypot(ny) - 1.0).abs() < 1e-12);
                let on_flag = x > 0.26 && x < 0.59;
                if on_flag && y > 0.2 {
                    assert!(ny == 1.0 && (d - (0.21 - y)).abs() < 1e-12, "flag top: n ({nx}, {ny}), depth {d}");
                } else if on_flag {
                    assert!(ny == -1.0 && (d - (y - 0.19)).abs() < 1e-12, "flag bottom: n ({nx}, {ny}), depth {d}");
                } else if x < 0.2 {
                    let r = (x - 0.2).hypot(y - 0.2);
                    assert!(((x - 0.2) * ny - (y - 0.2) * nx).abs() < 1e-12 && (d - (0.05 - r)).abs() < 1e-12);
                }
            }
            _ => {}
        }
    }
    assert_eq!(n_body, expected);
    // The body lies inside the channel block: the channel loses exactly its points.
    assert_eq!(n_fluid, 500 * 82 - expected);
}

/// The full CFD2 run (≈ 40 min on 2 cores; `cargo test --release --test
/// turek_hron -- --ignored`): the steady drag and lift on cylinder + flag,
/// averaged over every step of the last 0.5 s, within 5 % of Turek & Hron's
/// 136.7 and 10.53 N/m (issue 8). The pressure part is the surface integral
/// −∮ P n ds that defines it (`surface_pressure.rs`), the viscous part the
/// reaction of the Morris term; the pair sum of eq. 25 is printed beside it.
/// The pair sum moves with the channel's pressure level (9 N/m per kPa by
/// t = 1.5 s), which the PPE lets swing by kPa from step to step: over
/// 2.5–3 s it gave a lift of 1.4 N/m where the surface integral gives 10.6.
/// Expected to fail: over the output frames of 4.5–5 s (session 13) the
/// drag was 152.5 N/m (+11.5 %) and the lift 6.5 N/m (−38 %).
#[test]
#[ignore]
fn cfd2_drag_and_lift_within_5_percent() {
    let mut sim = shipped();
    let bodies = sphfsi::forces::body_blocks(&sim.case);
    let pieces = sphfsi::surface_pressure::body_samples(&sim.case, &bodies);
    let t_end = sim.case.time.t_end;
    sim.advance_to(t_end - 0.5, |_| {}).unwrap();
    let (mut pair, mut surface, mut n) = ([0.0; 2], [0.0; 2], 0u64);
    sim.advance_to(t_end, |s| {
        let (pr, vi) = sphfsi::forces::forces(s, &bodies)[0];
        let su = sphfsi::surface_pressure::surface_pressure(s, &pieces)[0];
        for d in 0..2 {
            pair[d] += pr[d] + vi[d];
            surface[d] += su[d] + vi[d];
        }
        n += 1;
    })
    .unwrap();
    let mean = |f: [f64; 2]| (f[0] / n as f64, f[1] / n as f64);
    let ((drag, lift), (pair_drag, pair_lift)) = (mean(surface), mean(pair));
    eprintln!(
        "over {n} steps: drag {drag:.3} N/m ({:+.2} %), lift {lift:.3} N/m ({:+.2} %); with the pair sum {pair_drag:.3}, {pair_lift:.3}",
        100.0 * (drag / 136.7 - 1.0),
        100.0 * (lift / 10.53 - 1.0)
    );
    assert!((drag / 136.7 - 1.0).abs() < 0.05, "drag {drag}");
    assert!((lift / 10.53 - 1.0).abs() < 0.05, "lift {lift}");
}
