//! Sealed pockets of the pressure equation (physics/pockets.rs): a fluid
//! particle inside a wall, away from the rest of the liquid, couples only to
//! the wall rows around it. Without a Dirichlet row among them that group of
//! rows is singular, and CG failed on it (the elastic gate, session 32).

use sphfsi::Simulation;
use sphfsi::particles::Kind;

/// A 3 cm column at rest in a tank 6 cm wide (free surface, extrapolated
/// walls, cg, fixed steps of 0.25 ms, so that the stray particle's speed does
/// not set the step; `no_penetration` off, which would put them back on the
/// floor's line after the first step), and two fluid particles at (46, 0.5) and (47, 0.5) mm,
/// 16 mm from the column, which the tests move into the floor (the case
/// builder refuses blocks that overlap).
fn tank_with_a_particle_in_the_floor() -> String {
    r#"
[case]
name = "pocket"
[materials.water]
density = 1000.0
viscosity = 1.0e-3
[particles]
dx = 1e-3
h_over_dx = 1.2
[body_force]
y = -9.81
[[fluid]]
name = "column"
material = "water"
x = [0.0, 0.03]
y = [0.0, 0.03]
[[fluid]]
name = "strays"
material = "water"
x = [0.0455, 0.0475]
y = [0.0, 0.001]
[[wall]]
material = "water"
x = [-0.006, 0.066]
y = [-0.006, 0.0]
normal = [0.0, 1.0]
[[wall]]
material = "water"
x = [-0.006, 0.0]
y = [0.0, 0.036]
normal = [1.0, 0.0]
[[wall]]
material = "water"
x = [0.06, 0.066]
y = [0.0, 0.036]
normal = [-1.0, 0.0]
[walls]
pressure = "extrapolated"
no_penetration = false
[time]
t_end = 0.03
dt = 2.5e-4
[pressure]
solver = "cg"
free_surface = true
"#
    .to_string()
}

/// Builds the tank; the stray particles with x in `moved` are moved into the
/// floor's top row, to y = −0.4 mm between its particles at y = −0.5 mm and
/// x = 45.5, 46.5, 47.5 mm (the others stay on the floor). Returns the
/// simulation and the stray particles' ids.
fn tank(moved: &[f64]) -> (Simulation, Vec<u32>) {
    let src = tank_with_a_particle_in_the_floor();
    let case = sphfsi::case::parse(&src, "<pocket>").expect("valid case");
    let mut sim = Simulation::new(case, "<pocket>", &src).expect("builds");
    let p = &mut sim.particles;
    let strays: Vec<usize> = (0..p.len()).filter(|&i| p.kind_of(i) == Kind::Fluid && p.x[i] > 0.04).collect();
    assert_eq!(strays.len(), 2);
    for &i in &strays {
        assert!((p.y[i] - 0.0005).abs() < 1e-9);
        if moved.iter().any(|&x| (p.x[i] - x).abs() < 1e-9) {
            p.y[i] = -0.0004;
        }
    }
    let ids = strays.iter().map(|&i| p.id[i]).collect();
    (sim, ids)
}

/// The column's pressure by particle id (x < 31 mm).
fn column_pressure(sim: &Simulation) -> Vec<(u32, f64)> {
    let p = &sim.particles;
    let mut v: Vec<(u32, f64)> =
        (0..p.len()).filter(|&i| p.kind_of(i) == Kind::Fluid && p.x[i] < 0.031).map(|i| (p.id[i], p.p[i])).collect();
    v.sort_by_key(|e| e.0);
    v
}

/// Both stray particles in the floor: they and the wall rows around them
/// are coupled to nothing else. From the second step that pocket is found and
/// held at P = 0 at the stray particle of the lower id (measured: on 28 of
/// the 120 steps to 0.03 s, from the second; on 27 from the first without
/// the hydrostatic rows, whose source makes the first step's rhs consistent
/// on the pocket), no other pocket is, and the column's pressure is that of the same
/// tank with the strays left on the floor, within 1e-6 of ρ g H at every
/// particle (measured 2.4e-10; 1.2e-10 without the hydrostatic rows). Without the held row (measured with
/// `Pockets::pin` disabled) the solves failed on the pocket and a stray
/// particle left at 2.9e13 m/s within 0.03 s.
#[test]
fn strays_in_the_floor_are_held_and_leave_the_column_alone() {
    let (mut sim, ids) = tank(&[0.046, 0.047]);
    let lower = *ids.iter().min().unwrap();
    let (mut held, mut other) = (vec![], 0);
    sim.advance_to(0.03, |s| {
        if s.last.pockets == 1 && s.last.pinned == Some(lower) {
            held.push(s.step);
        } else if s.last.pockets > 0 {
            other += 1;
        }
    })
    .expect("runs");
    println!("{} of {} steps held the strays' pocket (from step {:?})", held.len(), sim.step, held.first());
    // With the hydrostatic rows (the default) the first step's rhs is
    // consistent on the pocket, so its solve converges; the second's is not.
    assert_eq!(held.first(), Some(&2), "the second step did not hold the pocket");
    assert_eq!(other, 0, "other pockets were held");
    let (mut control, _) = tank(&[]);
    control.advance_to(0.03, |s| assert_eq!(s.last.pockets, 0)).expect("runs");
    let scale = 1000.0 * 9.81 * 0.03;
    let (a, b) = (column_pressure(&sim), column_pressure(&control));
    assert_eq!(a.len(), b.len());
    let worst = a.iter().zip(&b).map(|(x, y)| (x.1 - y.1).abs()).fold(0.0, f64::max) / scale;
    println!("column pressure against the control: {worst:.3e} of ρ g H at worst");
    assert!(worst < 1e-6, "the column's pressure moved by {worst} of ρ g H");
}

/// One stray particle in the floor, the other on it 9 mm away: with no liquid in
/// its support it is a free-surface row (physics/free_surface.rs, lone
/// particles), P = 0 on every step, and no pocket forms.
#[test]
fn a_lone_particle_in_the_floor_is_a_free_surface_row() {
    let (mut sim, _) = tank(&[0.046]);
    let p = &mut sim.particles;
    // The other stray, on the floor, 9 mm away: out of the support.
    let other = (0..p.len()).find(|&i| p.kind_of(i) == Kind::Fluid && (p.x[i] - 0.047).abs() < 1e-9).unwrap();
    p.x[other] = 0.055;
    let id = (0..p.len()).find(|&i| p.kind_of(i) == Kind::Fluid && p.y[i] < 0.0).map(|i| p.id[i]).unwrap();
    let mut steps = 0;
    sim.advance_to(0.01, |s| {
        steps += 1;
        let p = &s.particles;
        let i = (0..p.len()).find(|&i| p.id[i] == id).unwrap();
        assert_eq!(s.last.pockets, 0, "step {}", s.step);
        assert_eq!(p.p[i], 0.0, "step {}: the lone particle's P", s.step);
    })
    .expect("runs");
    assert!(steps > 10);
}

/// A pressure solver that returns a fixed outcome: P = `value` everywhere,
/// not converged, with the relative residual `residual`.
struct Failing {
    value: f64,
    residual: f64,
}

impl sphfsi_solvers::PressureSolver for Failing {
    fn name(&self) -> &'static str {
        "failing"
    }
    fn solve(
        &mut self,
        _problem: &sphfsi_solvers::PressureProblem,
        p: &mut [f64],
    ) -> Result<sphfsi_solvers::SolveStats, sphfsi_solvers::SolveError> {
        p.fill(self.value);
        Ok(sphfsi_solvers::SolveStats { iterations: 0, relative_residual: self.residual, converged: false })
    }
}

/// A solve that fails with a residual above the right-hand side's norm
/// (worse than P = 0) stops the step with the step, the time and the
/// residual, before the correction uses that pressure (session 32's gate:
/// P ≈ 1e19 at a residual of 1.5e8, non-finite a few steps later). One that
/// fails with a residual below it (jacobi at its iteration cap) lets the
/// step go on.
#[test]
fn a_solve_worse_than_zero_pressure_stops_the_step() {
    let (mut sim, _) = tank(&[]);
    sim.stepper.solver = Box::new(Failing { value: 1e19, residual: 1.5e8 });
    let dt = sim.next_dt();
    let e = sim.step_once(dt).expect_err("the step must stop").to_string();
    println!("{e}");
    assert!(e.starts_with("step 0 (t = 0.000000e0 s), phase `pressure`: the failing solve"), "{e}");
    assert!(e.contains("1.500e8 times the right-hand side's norm") && e.contains("worse than P = 0"), "{e}");
    let (mut sim, _) = tank(&[]);
    sim.stepper.solver = Box::new(Failing { value: 0.0, residual: 0.5 });
    let dt = sim.next_dt();
    sim.step_once(dt).expect("a residual below the rhs's lets the step go on");
}
