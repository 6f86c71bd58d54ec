//! `[walls] no_penetration` (boundary/walls.rs, `keep_out`): a fluid
//! particle behind a wall's surface line is put back on it and loses its
//! velocity into the wall; a flow that stays in front of its walls is left
//! bit for bit as it is. Unset, it is on where the fluid has a free surface.

mod common;

use sphfsi::Simulation;
use sphfsi::particles::Kind;

/// A 1 cm column at rest on a floor between two side walls (free surface,
/// extrapolated walls, cg, fixed steps of 0.25 ms), `walls` added under `[walls]`.
fn tank(walls: &str) -> Simulation {
    let src = common::water_tank("tank", (0.01, 0.016), walls, "");
    let case = sphfsi::case::parse(&src, "tank.toml").expect("valid case");
    Simulation::new(case, "tank.toml", &src).expect("builds")
}

fn state(sim: &Simulation) -> Vec<u64> {
    let p = &sim.particles;
    p.x.iter().chain(&p.y).chain(&p.u).chain(&p.v).chain(&p.p).map(|v| v.to_bits()).collect()
}

/// The fluid particle of the bottom row at x = 4.5 mm, put 0.4 mm into the
/// floor (0.1 mm above its top row of wall particles) and moving into it at
/// 0.5 m/s: after one step it is on the floor's line (y = 0 to 1e-12 m)
/// and no longer moves into it. Without the option it is deeper still.
#[test]
fn a_particle_in_the_floor_is_put_back_on_its_surface() {
    let mut depths = Vec::new();
    for walls in ["no_penetration = true", "no_penetration = false"] {
        let mut sim = tank(walls);
        let p = &mut sim.particles;
        let i = (0..p.len())
            .find(|&i| p.kind_of(i) == Kind::Fluid && (p.x[i] - 0.0045).abs() < 1e-9 && (p.y[i] - 0.0005).abs() < 1e-9)
            .expect("the particle");
        let id = p.id[i];
        p.y[i] = -0.0004;
        p.v[i] = -0.5;
        let dt = sim.next_dt();
        sim.step_once(dt).expect("steps");
        let p = &sim.particles;
        let i = (0..p.len()).find(|&i| p.id[i] == id).unwrap();
        println!("{walls:?}: y = {:.3e} m, v = {:+.3e} m/s", p.y[i], p.v[i]);
        depths.push((p.y[i], p.v[i]));
    }
    let (y, v) = depths[0];
    assert!(y.abs() < 1e-12 && v >= 0.0, "with the option: y = {y}, v = {v}");
    let (y, v) = depths[1];
    assert!(y < -0.0004 && v < 0.0, "without it: y = {y}, v = {v}");
}

/// The column at rest over 40 steps: no particle comes behind a wall, so
/// the option changes nothing, bit for bit.
#[test]
fn a_column_at_rest_is_left_as_it_is() {
    let (mut with, mut without) = (tank("no_penetration = true"), tank("no_penetration = false"));
    for sim in [&mut with, &mut without] {
        for _ in 0..40 {
            let dt = sim.next_dt();
            sim.step_once(dt).expect("steps");
        }
    }
    assert!(state(&with) == state(&without), "the option moved a column at rest");
}

/// Unset, the option follows `[pressure] free_surface`: the tank (a free
/// surface) keeps the particle out as `no_penetration = true` does, bit for
/// bit; the same tank without `free_surface` leaves it in the floor.
#[test]
fn unset_it_is_on_for_a_free_surface_only() {
    let sink = |sim: &mut Simulation| {
        let p = &mut sim.particles;
        let i = (0..p.len())
            .find(|&i| p.kind_of(i) == Kind::Fluid && (p.x[i] - 0.0045).abs() < 1e-9 && (p.y[i] - 0.0005).abs() < 1e-9)
            .expect("the particle");
        p.y[i] = -0.0004;
        p.v[i] = -0.5;
        let dt = sim.next_dt();
        sim.step_once(dt).expect("steps");
        state(sim)
    };
    let (mut on, mut unset) = (tank("no_penetration = true"), tank(""));
    assert!(sink(&mut on) == sink(&mut unset), "unset differs from on in a free-surface tank");
    let src = common::water_tank("tank", (0.01, 0.016), "", "").replace("free_surface = true", "free_surface = false");
    let case = sphfsi::case::parse(&src, "tank.toml").expect("valid case");
    assert!(!case.walls.keeps_out(case.pressure.free_surface));
    let src_on = src.replace("[walls]\n", "[walls]\nno_penetration = true\n");
    let case_on = sphfsi::case::parse(&src_on, "tank.toml").expect("valid case");
    assert!(case_on.walls.keeps_out(case_on.pressure.free_surface));
}
