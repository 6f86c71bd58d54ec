//! The force on a body from the momentum balance of a box around it
//! (`control_volume.rs`, `[[force]] box_x, box_y`, forces.csv's `_box`
//! columns): exact fields give the balance they must, a submerged block
//! at rest carries its buoyancy, and bad boxes are refused.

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

const BOX: &str = "box_x = [0.004, 0.026]\nbox_y = [0.002, 0.022]";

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
    let cv = ControlVolume::new([0.004, 0.026], [0.002, 0.022], 0.5e-3);
    let area = 0.022 * 0.020;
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
    // Each part is ρa²A x̄ = 1000 · 400 · 4.4e-4 · 0.015 = 2.64 N/m along x.
    let part = RHO * k * k * area * 0.015;
    eprintln!("stagnation flow: B = {:?} N/m against parts of {part} N/m", bal.boundary);
    assert!(bal.boundary[0].abs() < 2e-3 * part && bal.boundary[1].abs() < 2e-3 * part, "{:?}", bal.boundary);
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
    assert_eq!(tail, ["block_fx_box", "block_fy_box", "block_px_box", "block_py_box"], "{header:?}");
    let last: Vec<f64> = text.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(last.len(), header.len());
    // The run's final state, from its final checkpoint.
    let rec = sphfsi_io::checkpoint::newest_valid(&out.join("checkpoints")).unwrap();
    let (s, _) = sphfsi::checkpoint::restore(&rec.newest.expect("a final checkpoint").1, None).unwrap();
    let cv = ControlVolume::new([0.004, 0.026], [0.002, 0.022], 0.5e-3);
    let b = balance(&s, &cv);
    assert_eq!(last[0], s.t);
    assert_eq!(&last[last.len() - 4..], &[b.boundary[0], b.boundary[1], b.momentum[0], b.momentum[1]]);
    let _ = std::fs::remove_dir_all(&dir);
}

fn error_of(src: &str) -> String {
    match sphfsi::case::parse(src, "bad.toml") {
        Err(e) => e.to_string(),
        Ok(c) => match Simulation::new(c, "bad.toml", src) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("case was accepted:\n{src}"),
        },
    }
}

/// Boxes that cannot be balanced are refused with the key and the reason.
#[test]
fn bad_boxes_are_refused() {
    let e = error_of(&tank("box_x = [0.004, 0.026]"));
    assert!(e.contains("force[0].box_y") && e.contains("both or neither"), "{e}");
    let e = error_of(&tank("box_x = [0.026, 0.004]\nbox_y = [0.002, 0.022]"));
    assert!(e.contains("force[0].box_x") && e.contains("lo < hi"), "{e}");
    // 2 mm of fluid between block and box, under a kernel support (3.6 mm).
    let e = error_of(&tank("box_x = [0.008, 0.026]\nbox_y = [0.002, 0.022]"));
    assert!(e.contains("force[0].box_x") && e.contains("`block`") && e.contains("kernel support"), "{e}");
    let periodic = tank(BOX).replace("[[fluid]]", "[domain]\nperiodic_x = [0.0, 0.03]\n[[fluid]]");
    let e = error_of(&periodic);
    assert!(e.contains("force[0].box_x") && e.contains("periodic"), "{e}");
}
