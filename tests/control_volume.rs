//! The force on a body from the momentum balance of a box around it
//! (`control_volume.rs`, `[[force]] box_x, box_y`, forces.csv's `_box`
//! columns): exact fields give the balance they must, a submerged block
//! at rest carries its buoyancy, and bad boxes are refused.

mod common;

use common::error_of;
use sphfsi::Simulation;
use sphfsi::control_volume::{ControlVolume, balance};

const RHO: f64 = 1000.0;
const G: f64 = 9.81;

/// A tank 30 × 30 mm of water at rest under gravity (dx = 1 mm, a free
/// surface at the top) with a 10 × 8 mm block cut from it as a polygon
/// wall, `force` the lines of its `[[force]]` block after the name.
fn tank(force: &str) -> String {
    format!(
        r#"
[materials.water]
density = {RHO}
viscosity = 1.0e-3
[particles]
dx = 1.0e-3
h_over_dx = 1.2
[body_force]
y = -{G}
[[fluid]]
material = "water"
x = [0.0, 0.03]
y = [0.0, 0.03]
[[wall]]
material = "water"
x = [-0.006, 0.036]
y = [-0.006, 0.0]
normal = [0.0, 1.0]
[[wall]]
material = "water"
x = [-0.006, 0.0]
y = [0.0, 0.036]
normal = [1.0, 0.0]
[[wall]]
material = "water"
x = [0.03, 0.036]
y = [0.0, 0.036]
normal = [-1.0, 0.0]
[[wall]]
name = "block"
material = "water"
x = [0.010, 0.020]
y = [0.008, 0.016]
polygon = [[0.010, 0.008], [0.020, 0.008], [0.020, 0.016], [0.010, 0.016]]
[time]
t_end = 0.02
[pressure]
solver = "cg"
free_surface = true
[[force]]
name = "block"
blocks = ["block"]
{force}
"#
    )
}

const BOX: &str = "box_x = [0.004, 0.026]\nbox_y = [0.004, 0.022]";

fn sim(src: &str) -> Simulation {
    let c = sphfsi::case::parse(src, "tank.toml").unwrap();
    Simulation::new(c, "tank.toml", src).unwrap()
}

/// The box's own integrals on fields set by hand: a linear pressure gives
/// −∇P times the box's area (the linear fit is exact for it), and the
/// steady stagnation flow u = a(x − xc), v = −a(y − yc) with Bernoulli's
/// P = −ρa²r²/2 exerts no force: its pressure and momentum-flux parts,
/// ±ρa²A(x̄ − xc) each, cancel (the viscous part of a uniform strain is
/// closed).
#[test]
fn exact_fields_give_their_balances() {
    let mut s = sim(&tank(""));
    s.stepper.settings.body_force = Default::default();
    let cv = ControlVolume::new([0.004, 0.026], [0.004, 0.022], 0.5e-3);
    let area = 0.022 * 0.018;
    let (a, b) = (3.0e3, -2.0e3);
    let p = &mut s.particles;
    for i in 0..p.len() {
        p.u[i] = 0.0;
        p.v[i] = 0.0;
        p.p[i] = 50.0 + a * p.x[i] + b * p.y[i];
    }
    let bal = balance(&s, &cv);
    assert!((bal.boundary[0] + a * area).abs() < 1e-9 * a * area, "{:?}", bal.boundary);
    assert!((bal.boundary[1] + b * area).abs() < 1e-9 * a * area, "{:?}", bal.boundary);

    let (k, xc, yc) = (20.0, 0.0, 0.0);
    let p = &mut s.particles;
    for i in 0..p.len() {
        let (x, y) = (p.x[i] - xc, p.y[i] - yc);
        p.u[i] = k * x;
        p.v[i] = -k * y;
        p.p[i] = -0.5 * RHO * k * k * (x * x + y * y);
    }
    let bal = balance(&s, &cv);
    // Each part is ρa²A x̄ = 1000 · 400 · 3.96e-4 · 0.015 = 2.38 N/m along x.
    let part = RHO * k * k * area * 0.015;
    eprintln!("stagnation flow: B = {:?} N/m against parts of {part} N/m", bal.boundary);
    assert!(bal.boundary[0].abs() < 2e-3 * part && bal.boundary[1].abs() < 2e-3 * part, "{:?}", bal.boundary);
}

/// The tank without its block (and without the `[[force]]` naming it).
fn empty_tank() -> String {
    let src = tank("").replace("[[force]]\nname = \"block\"\nblocks = [\"block\"]\n", "");
    let (i, j) = (src.find("[[wall]]\nname = \"block\"").unwrap(), src.find("[time]").unwrap());
    format!("{}{}", &src[..i], &src[j..])
}

/// The block submerged in the tank at rest carries its buoyancy,
/// ρ g V = 1000 · 9.81 · 8e-5 = 0.785 N/m upward, after 20 ms from rest: as
/// the balance of the box around it less that of the same box in the tank
/// without the block, and as the pair sum of `forces.rs`. Measured: the
/// pair sum 0.7857 N/m (+0.11 %); the box 0.7915 less the empty box's
/// 0.0131, 0.7784 (−0.82 %; with the box 2 mm taller at the bottom,
/// +0.18 %). The empty box's reading, 0.4 % of the weight of its water
/// (3.9 N/m), is the projection's hydrostatic gradient, 1 % short of ρ0 g
/// in this tank, and the block changes it near itself: at this size the
/// box's balance is good to about 1 % of the buoyancy. The surface
/// integral (`surface_pressure.rs`) is printed beside them; it reads 18 %
/// low here, at the block's corners.
#[test]
fn a_submerged_block_at_rest_carries_its_buoyancy() {
    let cv = ControlVolume::new([0.004, 0.026], [0.004, 0.022], 0.5e-3);
    let mut with = sim(&tank(BOX));
    let mut without = sim(&empty_tank());
    with.advance_to(0.02, |_| {}).unwrap();
    without.advance_to(0.02, |_| {}).unwrap();
    let (b1, b0) = (balance(&with, &cv), balance(&without, &cv));
    let bodies = sphfsi::forces::body_blocks(&with.case);
    let pairs = sphfsi::forces::forces(&with, &bodies)[0];
    let pieces = sphfsi::surface_pressure::body_samples(&with.case, &bodies);
    let surface = sphfsi::surface_pressure::surface_pressure(&with, &pieces)[0];
    let buoyancy = RHO * G * 8.0e-5;
    let pair_y = pairs.pressure[1] + pairs.viscous[1];
    eprintln!(
        "box {:?}, empty box {:?} N/m; pair sum {pair_y:.5}, surface {:.5} (+ viscous); buoyancy {buoyancy:.5} N/m",
        b1.boundary,
        b0.boundary,
        surface[1] + pairs.viscous[1]
    );
    // The block drives no motion and opens no free surface: the tank's
    // fastest particle is no faster than in the empty tank (twice, at
    // most), and P = 0 only in the surface rows (y > 27 mm). Beside the
    // block's corners the fluid rows level with its faces were pushed onto
    // the faces' lines in the first step, and its underside was taken for a
    // dry ceiling with P = 0 (`walls::keep_out`, `free_surface::dry_wall`):
    // the tank then moved at 0.2 m/s, and the pair sum read 0.67 N/m.
    let vmax = |s: &Simulation| {
        let p = &s.particles;
        (0..p.len()).filter(|&i| p.is_fluid(i)).map(|i| p.u[i].hypot(p.v[i])).fold(0.0, f64::max)
    };
    let (v1, v0) = (vmax(&with), vmax(&without));
    let p = &with.particles;
    let holes: Vec<(f64, f64)> =
        (0..p.len()).filter(|&i| p.is_fluid(i) && p.p[i] == 0.0 && p.y[i] < 0.027).map(|i| (p.x[i], p.y[i])).collect();
    eprintln!("largest speed {v1:.3e} m/s with the block, {v0:.3e} without");
    assert!(v1 < 2.0 * v0, "{v1} against {v0}");
    assert!(holes.is_empty(), "P = 0 below the surface at {holes:?}");
    let fy = b1.boundary[1] - b0.boundary[1];
    assert!((fy - buoyancy).abs() < 0.01 * buoyancy, "box less empty box: {fy} against {buoyancy}");
    assert!(b1.boundary[0].abs() < 0.01 * buoyancy, "{:?}", b1.boundary);
    assert!((pair_y - buoyancy).abs() < 0.01 * buoyancy, "pair sum {pair_y} against {buoyancy}");
    // Nearly at rest: the box's dM/dt over the last 5 ms is below 1 % of the
    // buoyancy, so B alone is the force to within the tolerance above.
    let m_before = {
        let mut s = sim(&tank(BOX));
        s.advance_to(0.015, |_| {}).unwrap();
        balance(&s, &cv).momentum
    };
    let dmdt = (b1.momentum[1] - m_before[1]) / 0.005;
    assert!(dmdt.abs() < 0.01 * buoyancy, "dM/dt = {dmdt} N/m");
}

/// forces.csv of a run with a box carries the balance in four columns, the
/// values of [`balance`] on the run's state.
#[test]
fn forces_csv_has_the_box_columns() {
    let dir = std::env::temp_dir().join(format!("sphfsi-cv-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("tank.toml");
    let src = tank(BOX).replace("t_end = 0.02", "t_end = 0.01\n[output]\nevery = 0.005\nvtk = false");
    std::fs::write(&case, &src).unwrap();
    let out = dir.join("run");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_sphfsi"))
        .args(["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let text = std::fs::read_to_string(out.join("forces.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let tail: Vec<&str> = header.iter().rev().take(4).rev().copied().collect();
    assert_eq!(tail, ["block_bx_box", "block_by_box", "block_px_box", "block_py_box"], "{header:?}");
    let last: Vec<f64> = text.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(last.len(), header.len());
    // The run's final state, from its final checkpoint.
    let rec = sphfsi_io::checkpoint::newest_valid(&out.join("checkpoints")).unwrap();
    let (s, _) = sphfsi::checkpoint::restore(&rec.newest.expect("a final checkpoint").1, None).unwrap();
    let cv = ControlVolume::new([0.004, 0.026], [0.004, 0.022], 0.5e-3);
    let b = balance(&s, &cv);
    assert_eq!(last[0], s.t);
    assert_eq!(&last[last.len() - 4..], &[b.boundary[0], b.boundary[1], b.momentum[0], b.momentum[1]]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Boxes that cannot be balanced are refused with the key and the reason.
#[test]
fn bad_boxes_are_refused() {
    let e = error_of(&tank("box_x = [0.004, 0.026]"));
    assert!(e.contains("force[0].box_y") && e.contains("both or neither"), "{e}");
    let e = error_of(&tank("box_x = [0.026, 0.004]\nbox_y = [0.004, 0.022]"));
    assert!(e.contains("force[0].box_x") && e.contains("lo < hi"), "{e}");
    // 2 mm of fluid between block and box, under a kernel support (3.6 mm).
    let e = error_of(&tank("box_x = [0.008, 0.026]\nbox_y = [0.004, 0.022]"));
    assert!(e.contains("force[0].box_x") && e.contains("`block`") && e.contains("kernel support"), "{e}");
    let periodic = tank(BOX).replace("[[fluid]]", "[domain]\nperiodic_x = [0.0, 0.03]\n[[fluid]]");
    let e = error_of(&periodic);
    assert!(e.contains("force[0].box_x") && e.contains("periodic"), "{e}");
    // Within a support of the floor (y = 0): the box would read the wall.
    let e = error_of(&tank("box_x = [0.004, 0.026]\nbox_y = [0.002, 0.022]"));
    assert!(e.contains("force[0].box_x") && e.contains("reaches block"), "{e}");
    // Past the fluid: refused, not allocated.
    let e = error_of(&tank("box_x = [-1e300, 1e300]\nbox_y = [0.004, 0.022]"));
    assert!(e.contains("force[0].box_x") && (e.contains("reaches block") || e.contains("leaves")), "{e}");
}

/// A box whose boundary runs along the free surface reads NaN: its fits
/// there would extrapolate into the air.
#[test]
fn a_box_at_the_free_surface_reads_nan() {
    let s = sim(&tank(BOX));
    let near_surface = ControlVolume::new([0.004, 0.026], [0.004, 0.030], 0.5e-3);
    let b = balance(&s, &near_surface);
    assert!(b.boundary[0].is_nan() && b.boundary[1].is_nan(), "{:?}", b.boundary);
    assert!(b.momentum[1].is_finite());
    assert!(balance(&s, &ControlVolume::new([0.004, 0.026], [0.004, 0.022], 0.5e-3)).boundary[1].is_finite());
}
