//! Turek & Hron (2006) CFD2 (`cases/turek_hron_cfd2.toml`): a cylinder with a
//! flag, one rigid `[[wall]]` given as the union of a circle and a polygon;
//! FSI2 and FSI3 (`cases/turek_hron_fsi{2,3}.toml`): the flag an elastic
//! `[[solid]]` clamped inside the cylinder. Schäfer & Turek 2D-1
//! (`cases/schaefer_turek_2d1.toml`): the cylinder alone, for the drag's
//! convergence in dx.

use sphfsi::Simulation;
use sphfsi::particles::Kind;

fn shipped() -> Simulation {
    case("turek_hron_cfd2")
}

fn case(name: &str) -> Simulation {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("cases/{name}.toml"));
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
/// the time means over every step from 3 s to the end (5 s), within 5 % of
/// Turek & Hron's 136.7 and 10.53 N/m (issue 8), by the pair sum and by the
/// box balance (`cfd2_within_5_percent`). Expected to fail on drag and lift at
/// this resolution: `sphfsi run` of this case (session 31, forces.csv, 3–5
/// s) gave the pair sum's drag 153.1 N/m (+12.0 %), lift 9.68 (−8.1 %);
/// resumed with the box to 6 s (session 35, 5–6 s): box 146.0 (+6.8 %),
/// 9.05 (−14.1 %), pair sum 153.1, 8.69, surface integral 148.7, 10.72.
/// Until session 35 this test asserted the surface integral over 4.5–5 s:
/// drag 148.53 N/m (+8.65 %), lift 13.37 N/m (+27 %).
#[test]
#[ignore]
fn cfd2_drag_and_lift_within_5_percent() {
    cfd2_within_5_percent(shipped());
}

/// CFD2 at Δx = 2.5 mm (`cases/turek_hron_cfd2_fine.toml`, D/Δx = 40; its
/// header has the run and the figures): the same test as above (≈ 3 h on 2
/// cores). Expected to pass: `sphfsi run` of this case from rest to 5 s
/// (sessions 26–27) gave over 3–5 s a pair-sum drag of 140.41 N/m (+2.71 %)
/// and lift 10.58 N/m (+0.49 %); resumed to 7 s (session 35), 140.29 and
/// 10.61 over 5–7 s, and the box, which it had from 5.35 s on, 136.07
/// (−0.46 %) and 10.69 (+1.47 %) over 5.35–7 s. The box over 3–5 s, which
/// this test also asserts, was not measured in that run. The surface
/// integral's lift is 11.53 (+9.5 %) over 3–5 s: it reads about 1 N/m above
/// both (README, CFD2). Until session 35 this test asserted the surface
/// integral over 4.5–5 s, and failed on its lift (+15.6 %; the pair sum
/// there +6.2 %).
#[test]
#[ignore]
fn cfd2_fine_drag_and_lift_within_5_percent() {
    cfd2_within_5_percent(case("turek_hron_cfd2_fine"));
}

/// The drag and lift of cylinder + flag, the time means over every step of
/// the steady flow (from 3 s, a second after the ramp, to the case's end),
/// against Turek & Hron's 136.7 and 10.53 N/m. Asserted: the pair sum +
/// viscous (the force integrated over the body's particles, issue 8's
/// definition) and the case's box balance (`control_volume.rs`), which
/// reads only the flow away from the body; printed beside them: the surface
/// integral + viscous.
fn cfd2_within_5_percent(mut sim: Simulation) {
    let bodies = sphfsi::forces::body_blocks(&sim.case);
    let pieces = sphfsi::surface_pressure::body_samples(&sim.case, &bodies);
    let spec = &sim.case.force[0];
    let cv = sphfsi::control_volume::ControlVolume::new(
        spec.box_x.expect("the CFD2 cases have a box"),
        spec.box_y.expect("the CFD2 cases have a box"),
        0.5 * sim.case.particles.dx,
    );
    sim.advance_to(3.0, |_| {}).unwrap();
    let t_end = sim.case.time.t_end;
    // Time means by the trapezoidal rule over the steps' own times.
    let mut sums = [[0.0; 2]; 3];
    let mut last: Option<(f64, [[f64; 2]; 3])> = None;
    let mut first: Option<(f64, [f64; 2])> = None;
    let mut m1 = [0.0; 2];
    sim.advance_to(t_end, |s| {
        let f = sphfsi::forces::forces(s, &bodies)[0];
        let su = sphfsi::surface_pressure::surface_pressure(s, &pieces)[0];
        let b = sphfsi::control_volume::balance(s, &cv);
        let now = [
            [f.pressure[0] + f.viscous[0], f.pressure[1] + f.viscous[1]],
            [su[0] + f.viscous[0], su[1] + f.viscous[1]],
            b.boundary,
        ];
        if let Some((t, prev)) = last {
            for (k, sum) in sums.iter_mut().enumerate() {
                for d in 0..2 {
                    sum[d] += 0.5 * (prev[k][d] + now[k][d]) * (s.t - t);
                }
            }
        }
        first.get_or_insert((s.t, b.momentum));
        m1 = b.momentum;
        last = Some((s.t, now));
    })
    .unwrap();
    let ((t_last, _), (t_first, m0)) = (last.expect("steps after 3 s"), first.unwrap());
    let span = t_last - t_first;
    let mean = |k: usize| [sums[k][0] / span, sums[k][1] / span];
    let (pair, surface) = (mean(0), mean(1));
    let boxed = [mean(2)[0] - (m1[0] - m0[0]) / span, mean(2)[1] - (m1[1] - m0[1]) / span];
    let pc = |v: f64, r: f64| 100.0 * (v / r - 1.0);
    let mut line = format!("over {t_first:.4}-{t_last:.4} s:");
    for (name, f) in [("pair sum", pair), ("box", boxed), ("surface", surface)] {
        let (d, l) = (pc(f[0], 136.7), pc(f[1], 10.53));
        line += &format!(" {name} drag {:.3} ({d:+.2} %), lift {:.3} ({l:+.2} %);", f[0], f[1]);
    }
    eprintln!("{line}");
    for (name, f) in [("pair sum", pair), ("box", boxed)] {
        assert!(pc(f[0], 136.7).abs() < 5.0, "{name} drag {}", f[0]);
        assert!(pc(f[1], 10.53).abs() < 5.0, "{name} lift {}", f[1]);
    }
}

/// Mean drag (surface pressure + viscous, N/m) of the Schäfer–Turek 2D-1
/// cylinder over the steps of 6–12 s, at the case's dx or at 10 mm (4-layer
/// walls and 40 mm buffers then, the kernel support's need).
fn schaefer_turek_drag(coarse: bool) -> f64 {
    let mut sim = schaefer_turek(coarse, |s| s);
    let bodies = sphfsi::forces::body_blocks(&sim.case);
    let pieces = sphfsi::surface_pressure::body_samples(&sim.case, &bodies);
    sim.advance_to(6.0, |_| {}).unwrap();
    let (mut drag, mut n) = (0.0, 0u64);
    sim.advance_to(12.0, |s| {
        let vi = sphfsi::forces::forces(s, &bodies)[0].viscous;
        drag += sphfsi::surface_pressure::surface_pressure(s, &pieces)[0][0] + vi[0];
        n += 1;
    })
    .unwrap();
    drag / n as f64
}

/// `cases/schaefer_turek_2d1.toml`, at 10 mm if `coarse`, its text passed through `edit`.
fn schaefer_turek(coarse: bool, edit: impl Fn(String) -> String) -> Simulation {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/schaefer_turek_2d1.toml");
    let mut src = std::fs::read_to_string(&path).unwrap();
    if coarse {
        for (from, to) in [
            ("dx = 0.005", "dx = 0.01"),
            ("x = [-0.03, 0.0]", "x = [-0.04, 0.0]"),
            ("x = [2.5, 2.53]", "x = [2.5, 2.54]"),
            ("x = [-0.05, 2.55]\ny = [-0.02, 0.0]", "x = [-0.06, 2.56]\ny = [-0.04, 0.0]"),
            ("x = [-0.05, 2.55]\ny = [0.41, 0.43]", "x = [-0.06, 2.56]\ny = [0.41, 0.45]"),
        ] {
            assert!(src.contains(from), "the case file no longer has `{from}`");
            src = src.replace(from, to);
        }
    }
    let src = edit(src);
    let file = path.display().to_string();
    let c = sphfsi::case::parse(&src, &file).unwrap();
    Simulation::new(c, &file, &src).unwrap()
}

/// Schäfer & Turek (1996) 2D-1 (`cases/schaefer_turek_2d1.toml`): the drag
/// converges at first order in dx to the benchmark's. Its bounds c_D in
/// [5.57, 5.59] are 11.14–11.18 N/m at ρ = 1000 kg/m³; the first-order
/// Richardson value 2 D(5 mm) − D(10 mm) must fall within 1 % of 11.16 N/m,
/// and the error at 5 mm must be at most 0.6 of the one at 10 mm. Session
/// 19: +8.27 % and +3.93 %, Richardson 11.114 N/m (−0.41 %), 24 min on one
/// core beside other work. Session 24, with the case's density relaxation
/// (α = 0.05; `sphfsi run`, the same columns of forces.csv): +6.21 % and
/// +2.92 %, Richardson 11.118 N/m (−0.36 %).
#[test]
#[ignore]
fn schaefer_turek_2d1_drag_converges_at_first_order() {
    let reference = 11.159;
    let (coarse, fine) = (schaefer_turek_drag(true), schaefer_turek_drag(false));
    let richardson = 2.0 * fine - coarse;
    let err = |d: f64| d / reference - 1.0;
    eprintln!(
        "drag at 10 mm {coarse:.3} N/m ({:+.2} %), at 5 mm {fine:.3} ({:+.2} %), Richardson {richardson:.3} ({:+.2} %)",
        100.0 * err(coarse),
        100.0 * err(fine),
        100.0 * err(richardson)
    );
    assert!(err(richardson).abs() < 0.01, "Richardson value {richardson}");
    assert!(err(fine).abs() <= 0.6 * err(coarse).abs(), "no first-order convergence: {coarse} -> {fine}");
}

/// `[pressure] density_relaxation` (physics/density_relaxation.rs) holds the
/// particles' volume fraction, and with it the mass in the channel. The
/// projection alone lets it drift: the Schäfer–Turek channel at 10 mm lost
/// 0.22 % of its control-volume mass by t = 3 s, 0.45 % by 4 s and 2.2 % by
/// 12 s (session 24, `sphfsi run`, sections.csv), and its number density
/// fell to 0.96–0.97 of the lattice's in the middle of the channel. With
/// α = 0.05 the mass stayed within +0.04 % and −0.06 % of its start over the
/// 12 s (the dips of −0.06 % come every 2.5 s and pass). Here: t = 4 s at
/// 10 mm, bound 0.15 %.
#[test]
fn density_relaxation_holds_the_channels_mass() {
    let relax = |s: String| {
        assert!(s.contains("density_relaxation = 0.05"), "the case no longer relaxes at 0.05");
        assert!(s.contains("t_end = 12.0"), "the case no longer has `t_end = 12.0`");
        s.replace("t_end = 12.0", "t_end = 4.0")
    };
    let mut sim = schaefer_turek(true, relax);
    let m0 = sim.stepper.settings.open.control_volume_mass(&sim.particles);
    sim.advance_to(4.0, |_| {}).unwrap();
    let m = sim.stepper.settings.open.control_volume_mass(&sim.particles);
    eprintln!("control-volume mass at 4 s: {:+.3e} of its start", m / m0 - 1.0);
    assert!((m / m0 - 1.0).abs() < 1.5e-3, "mass drift {:+.3e}", m / m0 - 1.0);
}

/// The FSI cases: the flag's solid takes the lattice points of its rectangle
/// [0.2, 0.6] x [0.19, 0.21], the part inside the circle clamped; the
/// cylinder's wall keeps the rest of the circle; no fluid lies inside either,
/// and every lattice point of the channel is taken exactly once.
#[test]
fn the_elastic_flag_is_clamped_inside_the_cylinder() {
    for name in ["turek_hron_fsi2", "turek_hron_fsi3"] {
        let sim = case(name);
        let p = &sim.particles;
        let in_circle = |x: f64, y: f64| (x - 0.2f64).hypot(y - 0.2) <= 0.05;
        let in_flag = |x: f64, y: f64| x > 0.2 && x < 0.6 && y > 0.19 && y < 0.21;
        let (mut solid, mut clamped, mut cylinder, mut fluid) = (0, 0, 0, 0);
        let cyl_block = (sim.case.fluid.len() + 2) as u32;
        for i in 0..p.len() {
            let (x, y) = (p.x[i], p.y[i]);
            match p.kind_of(i) {
                Kind::Solid => {
                    solid += 1;
                    assert!(in_flag(x, y), "{name}: solid id {} at ({x}, {y})", p.id[i]);
                    // Clamped exactly where the flag is inside the cylinder.
                    assert_eq!(p.fixed[i] != 0, in_circle(x, y), "{name}: solid at ({x}, {y})");
                    clamped += usize::from(p.fixed[i] != 0);
                    let (nx, ny) = (p.wall_nx[i], p.wall_ny[i]);
                    if x > 0.26 && x < 0.59 {
                        assert_eq!([nx, ny], [0.0, if y > 0.2 { 1.0 } else { -1.0 }], "{name}: ({x}, {y})");
                        assert!((p.wall_depth[i] - (0.01 - (y - 0.2).abs())).abs() < 1e-12);
                    }
                }
                Kind::Wall if p.block[i] == cyl_block => {
                    cylinder += 1;
                    assert!(in_circle(x, y) && !in_flag(x, y), "{name}: cylinder wall at ({x}, {y})");
                }
                Kind::Fluid => {
                    fluid += 1;
                    assert!(!in_circle(x, y) && !in_flag(x, y), "{name}: fluid at ({x}, {y})");
                }
                _ => {}
            }
        }
        let dx = 0.005;
        let mut circle_points = 0;
        for j in 0..20 {
            for i in 0..20 {
                let (x, y) = (0.15 + (i as f64 + 0.5) * dx, 0.15 + (j as f64 + 0.5) * dx);
                circle_points += usize::from(in_circle(x, y));
            }
        }
        assert_eq!(solid, 80 * 4, "{name}");
        assert_eq!(clamped, 10 * 4, "{name}: the root x < 0.25 m");
        assert_eq!(cylinder, circle_points - clamped, "{name}");
        assert_eq!(fluid, 500 * 82 - circle_points - (solid - clamped), "{name}");
    }
}

/// The FSI cylinder keeps its surface integral where the flag is clamped
/// into it (the arc across the root reads the flag's PPE pressure,
/// `surface_pressure.rs`), as CFD2's rigid body does, and the flag has its
/// own pressure force (`forces::BodyForce`): with a uniform level of 10 kPa
/// (FSI3's channel swings by kPa) cylinder and flag together feel less
/// than 1e-9 N/m of it (measured 2e-13). On this initial lattice the pair
/// sums do not feel it either (printed); in a disordered flow they do
/// (CFD2 at t = 0.68 s: 5.6 N/m per kPa, `surface_pressure.rs`). A uniform
/// (or linear) field is fitted exactly from the fluid alone too, so this
/// test does not tell the arc's solid-reading fit from a fluid-only one; it
/// checks that the two bodies together stay closed.
#[test]
fn the_fsi_cylinder_and_flag_forces_do_not_see_the_pressure_level() {
    for name in ["turek_hron_cfd2", "turek_hron_fsi3"] {
        let mut sim = case(name);
        let bodies = sphfsi::forces::body_blocks(&sim.case);
        let pieces = sphfsi::surface_pressure::body_samples(&sim.case, &bodies);
        assert!(pieces[0].is_some(), "{name}: body `{}`", bodies[0].0);
        sim.particles.p.fill(1.0e4);
        let surface = sphfsi::surface_pressure::surface_pressure(&sim, &pieces);
        let all = sphfsi::forces::forces(&sim, &bodies);
        let mut total = surface[0];
        if name == "turek_hron_fsi3" {
            let own = all[1].solid_pressure;
            total = [total[0] + own[0], total[1] + own[1]];
        }
        eprintln!(
            "{name}, uniform 10 kPa: cylinder (+ flag) {:.2e}, {:.2e} N/m; pair sums {:.3e}, {:.3e}",
            total[0],
            total[1],
            all.iter().map(|f| f.pressure[0]).sum::<f64>(),
            all.iter().map(|f| f.pressure[1]).sum::<f64>()
        );
        assert!(total[0].abs() < 1e-9 && total[1].abs() < 1e-9, "{name}: {total:?}");
    }
}

/// Point A's y-displacement over a run: the mean of the two tip particles
/// beside A (the case's tracers `A_lower` and `A_upper`), sampled every step.
fn tip_series(sim: &mut Simulation, t_end: f64) -> Vec<(f64, f64)> {
    let ids: Vec<usize> = ["A_lower", "A_upper"]
        .iter()
        .map(|n| {
            let at = sim.case.tracer.iter().find(|t| t.name == *n).unwrap().at;
            let id = sphfsi::probes::tracer_id(&sim.particles, at).unwrap();
            (0..sim.particles.len()).find(|&i| sim.particles.id[i] == id).unwrap()
        })
        .collect();
    assert!(ids.iter().all(|&i| sim.particles.is_solid(i)));
    let ids: Vec<u32> = ids.iter().map(|&i| sim.particles.id[i]).collect();
    let mut out = vec![];
    sim.advance_to(t_end, |s| {
        let p = &s.particles;
        let mut d = 0.0;
        for i in 0..p.len() {
            if ids.contains(&p.id[i]) {
                d += 0.5 * (p.y[i] - p.y0[i]);
            }
        }
        out.push((s.t, d));
    })
    .unwrap();
    out
}

/// (mean, amplitude) as (max + min)/2, (max − min)/2 over the window, the
/// benchmark's convention, and the frequency from the upward crossings of the
/// mean (linearly interpolated), with the number of whole periods.
fn oscillation(series: &[(f64, f64)]) -> (f64, f64, f64, usize) {
    let max = series.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
    let min = series.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
    let mean = 0.5 * (max + min);
    let mut ups = vec![];
    for w in series.windows(2) {
        let ((t0, y0), (t1, y1)) = (w[0], w[1]);
        if y0 < mean && y1 >= mean {
            ups.push(t0 + (mean - y0) / (y1 - y0) * (t1 - t0));
        }
    }
    let periods = ups.len().saturating_sub(1);
    let freq = if periods > 0 { periods as f64 / (ups[periods] - ups[0]) } else { f64::NAN };
    (mean, 0.5 * (max - min), freq, periods)
}

/// The fine-flag variants (`cases/turek_hron_fsi*_fine_flag.toml`): the flag
/// at Δx = 2.5 mm in the 5 mm fluid, 8 layers of 160 particles, its first 20
/// columns (x < 0.25 m) clamped inside the cylinder, and the two tracers on
/// the tip particles beside A, 1.25 mm either side of the centreline.
#[test]
fn the_fine_flag_cases_have_eight_layers_and_their_tracers_beside_a() {
    for name in ["turek_hron_fsi2_fine_flag", "turek_hron_fsi3_fine_flag"] {
        let sim = case(name);
        let p = &sim.particles;
        let solids: Vec<usize> = (0..p.len()).filter(|&i| p.kind_of(i) == Kind::Solid).collect();
        assert_eq!(solids.len(), 160 * 8, "{name}");
        assert_eq!(solids.iter().filter(|&&i| p.fixed[i] != 0).count(), 20 * 8, "{name}");
        for tr in &sim.case.tracer {
            let near = solids.iter().any(|&i| (p.x[i] - tr.at[0]).hypot(p.y[i] - tr.at[1]) < 1e-9);
            assert!(near, "{name}: tracer {} at {:?} on no flag particle", tr.name, tr.at);
            assert!((tr.at[0] - 0.59875).abs() < 1e-12 && ((tr.at[1] - 0.2).abs() - 0.00125).abs() < 1e-12);
        }
        assert_eq!(sim.case.tracer.len(), 2, "{name}");
    }
}

/// The fine-flag FSI3 (`cargo test --release --test turek_hron -- --ignored
/// fine_flag`; ≈ 3 h on one core, to the case's t_end = 4 s): as
/// `fsi3_tip_amplitude_and_frequency_within_10_percent`, with the flag at 8
/// layers. Expected to fail on the amplitude: the CLI run (session 23, to
/// t = 3.46 s) gave 42.3e-3 m (+21.1 %) at 5.58 Hz (+2.3 %) over 2.9–3.46 s.
#[test]
#[ignore]
fn fsi3_fine_flag_tip_amplitude_and_frequency_within_10_percent() {
    tip_within_10_percent("turek_hron_fsi3_fine_flag", 2.9, 34.90e-3, 5.46);
}

/// The fine-flag FSI2 (`cargo test --release --test turek_hron -- --ignored
/// fine_flag`; ≈ 3 h on 2 cores): as
/// `fsi2_tip_amplitude_and_frequency_within_10_percent`, with the flag at 8
/// layers. The CLI run (sessions 31–32, to the case's t_end = 10.5 s) gave
/// 84.69e-3 m (+5.1 %) at 1.928 Hz (−3.6 %) over 7–10.5 s, 5 periods by
/// this test's count of upward crossings (4 over 7–10 s, hence the 10.5 s).
#[test]
#[ignore]
fn fsi2_fine_flag_tip_amplitude_and_frequency_within_10_percent() {
    tip_within_10_percent("turek_hron_fsi2_fine_flag", 7.0, 80.6e-3, 2.0);
}

/// The full FSI3 run (`cargo test --release --test turek_hron -- --ignored
/// fsi3`; ≈ 1 h on 2 cores): point A's y-displacement over t ≥ 2.9 s, once
/// the oscillation that starts at t ≈ 1.7 s has settled, within 10 % of
/// Featflow's amplitude 34.90e-3 m and 5.46 Hz (issue 8), over at least 5
/// periods. Expected to fail on the amplitude: the CLI run of this case
/// (session 14, stopped at t = 3.4 s) gave 45.1e-3 m (+29 %) at 5.57 Hz
/// (+2.1 %) over 2.9–3.4 s; the case header has the figures.
#[test]
#[ignore]
fn fsi3_tip_amplitude_and_frequency_within_10_percent() {
    tip_within_10_percent("turek_hron_fsi3", 2.9, 34.90e-3, 5.46);
}

/// The full FSI2 run (`cargo test --release --test turek_hron -- --ignored
/// fsi2`; ≈ 2 h on 2 cores): point A's y-displacement over t ≥ 7 s, once
/// the oscillation that starts at t ≈ 3 s has grown to its size, within
/// 10 % of the reference amplitude 80.6e-3 m and 2.0 Hz (Turek & Hron 2006
/// as quoted in turek_hron2006_reference_values.csv; Featflow's series gives
/// 81.66e-3 m at 1.9306 Hz), over at least 5 periods. Expected to fail on
/// the amplitude: the CLI run of this case (session 14) gave 90.2e-3 m
/// (+12.0 %) at 1.897 Hz (−5.2 %) over 7–10 s.
#[test]
#[ignore]
fn fsi2_tip_amplitude_and_frequency_within_10_percent() {
    tip_within_10_percent("turek_hron_fsi2", 7.0, 80.6e-3, 2.0);
}

fn tip_within_10_percent(name: &str, t_from: f64, ref_amp: f64, ref_freq: f64) {
    let mut sim = case(name);
    let t_end = sim.case.time.t_end;
    let series = tip_series(&mut sim, t_end);
    let window: Vec<(f64, f64)> = series.into_iter().filter(|s| s.0 >= t_from).collect();
    let (mean, amp, freq, periods) = oscillation(&window);
    eprintln!(
        "{name} u_y(A) over {t_from} <= t <= {t_end} s: mean {mean:.4e} m, amplitude {amp:.4e} m ({:+.2} %), \
         {freq:.4} Hz ({:+.2} %), {periods} periods",
        100.0 * (amp / ref_amp - 1.0),
        100.0 * (freq / ref_freq - 1.0)
    );
    assert!(periods >= 5, "{periods} periods");
    assert!((amp / ref_amp - 1.0).abs() < 0.10, "amplitude {amp}");
    assert!((freq / ref_freq - 1.0).abs() < 0.10, "frequency {freq}");
}

/// A clamped flag twice as fine as the fluid around it (Δx_s = 2.5 mm in
/// 5 mm fluid, 8 layers, as FSI2's flag at the resolution its bending needs),
/// in a short channel between a ramped parabolic inflow and an outlet at
/// P = 0, single-rate, with `[pressure] gradient = "difference"`. With the
/// flag's pressure velocity in the density-jump form of eq. 25 the channel's
/// pressure level swung with growing amplitude (0.05, −7, +1e3, −1.7e5 Pa
/// every third step) and the run blew up at step 38, the flag at 1e5 m/s:
/// Σ_b m_b ∇W_ab/(ρ̃_a ρ̃_b) does not vanish on a solid particle whose
/// neighbours come at two spacings, so the level pushed the flag. The
/// difference form gives a level no force. Over 80 steps (1.1 ms) nothing
/// may move faster than twice the inflow's peak, 1.5 U(t) (measured: the
/// worst ratio 1.49; before the change, 8e22 within the 80 steps).
#[test]
fn a_flag_finer_than_the_fluid_between_an_inflow_and_an_outlet_stays_still() {
    let worst = finer_flag(false, 80);
    assert!(worst < 2.0, "largest speed {worst} times the inflow's peak");
}

/// The same, multi-rate (28 sub-steps per step of 0.375 ms): the predictor's
/// held pressure acceleration a_Pⁿ (multirate.rs) in the density-jump form
/// made the flag's speed grow fourfold per step, to 1.7 m/s by 5.5 ms, and
/// the run blew up at step 122; with the difference form, over 30 steps
/// (11 ms) the worst ratio is 1.49, and a 0.1 s run follows the inflow.
#[test]
fn a_finer_flag_stays_still_multirate_too() {
    let worst = finer_flag(true, 30);
    assert!(worst < 2.0, "largest speed {worst} times the inflow's peak");
}

/// The largest speed over the inflow's peak 1.5 U(t) in `steps` steps of the
/// finer-flag channel.
fn finer_flag(multirate: bool, steps: usize) -> f64 {
    let src = r#"
[materials.fluid]
density = 1000.0
viscosity = 1.0
[materials.flag]
density = 1000.0
shear_modulus = 0.5e6
bulk_modulus = 2.3333333333e6
[particles]
dx = 0.005
h_over_dx = 1.2
[inlet]
material = "fluid"
x = [-0.03, 0.0]
y = [0.0, 0.2]
velocity = { a = 1.0, ramp = 2.0 }
profile = "parabolic"
[outlet]
material = "fluid"
x = [0.4, 0.43]
y = [0.0, 0.2]
[[fluid]]
material = "fluid"
x = [0.0, 0.4]
y = [0.0, 0.09]
[[fluid]]
material = "fluid"
x = [0.0, 0.4]
y = [0.11, 0.2]
[[fluid]]
material = "fluid"
x = [0.0, 0.1]
y = [0.09, 0.11]
[[fluid]]
material = "fluid"
x = [0.3, 0.4]
y = [0.09, 0.11]
[[wall]]
material = "fluid"
x = [-0.05, 0.45]
y = [-0.02, 0.0]
[[wall]]
material = "fluid"
x = [-0.05, 0.45]
y = [0.2, 0.22]
[[solid]]
name = "flag"
material = "flag"
x = [0.1, 0.3]
y = [0.09, 0.11]
dx = 0.0025
clamp = [[0.1, 0.11, 0.09, 0.11]]
[solid_numerics]
formulation = "total-lagrangian"
tl_gradient = "quadratic"
[time]
t_end = 1.0
cfl = 0.25
max_speed = 2.0
multirate = MULTIRATE
max_substeps = 60
[pressure]
solver = "cg"
gradient = "difference"
[pressure.cg]
method = "pcg"
tolerance = 1e-10
[output]
vtk = false
"#
    .replace("MULTIRATE", if multirate { "true" } else { "false" });
    let src = &src[..];
    let case = sphfsi::case::parse(src, "flag_mix.toml").unwrap();
    let mut sim = Simulation::new(case, "flag_mix.toml", src).unwrap();
    let solids = (0..sim.particles.len()).filter(|&i| sim.particles.is_solid(i)).count();
    assert_eq!(solids, 80 * 8, "the flag 8 layers thick");
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        let dt = sim.next_dt();
        sim.step_once(dt).unwrap();
        let p = &sim.particles;
        let t = sim.t;
        let u_peak = 1.5 * 0.5 * (1.0 - (std::f64::consts::PI * t / 2.0).cos());
        let fastest = (0..p.len()).map(|i| p.u[i].hypot(p.v[i])).fold(0.0, f64::max);
        worst = worst.max(fastest / u_peak);
    }
    eprintln!("t = {:.3e} s: largest speed over the inflow's peak, at worst {worst:.3}", sim.t);
    worst
}
