//! Results do not depend on the thread count (bit for bit), and mass is
//! conserved exactly.

mod common;
use sphfsi::particles::Particles;

fn run_with_threads(threads: usize, src: &str, steps: usize) -> Particles {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sim = common::build(src);
        for _ in 0..steps {
            let dt = sim.next_dt();
            sim.step_once(dt).unwrap();
        }
        sim.particles
    })
}

fn taylor_green_src() -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green.toml")).unwrap()
}

#[test]
fn one_and_two_threads_agree_bit_for_bit() {
    // Taylor–Green exercises shifting, sorting and the full pressure solve;
    // the channel exercises walls and ghost velocities.
    for src in [taylor_green_src(), common::channel_case(20, true, "")] {
        let a = run_with_threads(1, &src, 60);
        let b = run_with_threads(2, &src, 60);
        for (k, (fa, fb)) in a.f64_fields().iter().zip(b.f64_fields()).enumerate() {
            let same = fa.iter().zip(fb).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(same, "field {} differs between 1 and 2 threads", sphfsi::particles::F64_FIELDS[k].name);
        }
        assert_eq!(a.u32_fields(), b.u32_fields());
    }
}

/// The same for elastic solids (total-Lagrangian with its reference list,
/// the Jaumann model) and for the fluid–structure coupling.
#[test]
fn solids_and_coupling_agree_bit_for_bit_with_1_and_2_threads() {
    let case = |f: &str| {
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(f)).unwrap()
    };
    let plate = case("oscillating_plate.toml").replace("dx = 0.002", "dx = 0.004");
    let disc = case("spinning_disc.toml").replace("dx = 0.002", "dx = 0.004");
    // Multi-rate: 40 sub-steps per step (multirate.rs), with the cycle on a pool worker.
    let block = case("elastic_block_in_water.toml");
    let multirate = block.replace("[time]\n", "[time]\nmultirate = true\nmax_substeps = 40\n");
    for src in [plate, disc, block, multirate] {
        let a = run_with_threads(1, &src, 40);
        let b = run_with_threads(2, &src, 40);
        for (k, (fa, fb)) in a.f64_fields().iter().zip(b.f64_fields()).enumerate() {
            let same = fa.iter().zip(fb).all(|(x, y)| x.to_bits() == y.to_bits());
            assert!(same, "field {} differs between 1 and 2 threads", sphfsi::particles::F64_FIELDS[k].name);
        }
        assert_eq!(a.u32_fields(), b.u32_fields());
    }
}

#[test]
fn mass_is_conserved_exactly() {
    let src = taylor_green_src();
    let mut sim = common::build(&src);
    let m0 = sim.fluid_mass();
    let n0 = sim.particles.len();
    for _ in 0..50 {
        let dt = sim.next_dt();
        sim.step_once(dt).unwrap();
    }
    assert_eq!(sim.particles.len(), n0);
    assert_eq!(sim.fluid_mass().to_bits(), m0.to_bits());
}

/// Two elastic bodies (the seed channel's walls: the table's sub-steps on
/// open axes; the periodic channel between elastic walls: the general
/// ones) sub-step one body per thread with 1 and 2 threads and with their
/// loops over the pool with 3 (`multirate::SubSteps::inner`): the same
/// particles, bit for bit.
#[test]
fn two_bodies_sub_step_alike_one_per_thread_and_over_the_pool() {
    let case = |f: &str| {
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(f)).unwrap()
    };
    let seed = case("pulsatile_channel.toml");
    let walls =
        case("poiseuille_elastic_walls.toml").replace("[time]\n", "[time]\nmultirate = true\nmax_substeps = 20\n");
    for (src, steps) in [(seed, 12), (walls, 20)] {
        let a = run_with_threads(1, &src, steps);
        for threads in [2, 3] {
            let b = run_with_threads(threads, &src, steps);
            for (k, (fa, fb)) in a.f64_fields().iter().zip(b.f64_fields()).enumerate() {
                let same = fa.iter().zip(fb).all(|(x, y)| x.to_bits() == y.to_bits());
                let name = sphfsi::particles::F64_FIELDS[k].name;
                assert!(same, "field {name} differs between 1 and {threads} threads");
            }
            assert_eq!(a.u32_fields(), b.u32_fields());
        }
        // The walls moved (the sub-steps ran): some solid is displaced from its reference position.
        let moved = (0..a.len()).any(|i| a.is_solid(i) && (a.x[i] != a.x0[i] || a.y[i] != a.y0[i]));
        assert!(moved, "no solid particle moved");
    }
}
