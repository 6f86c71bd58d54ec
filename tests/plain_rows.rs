//! The fast path of plain rows (`Pairs::mark_plain`: a fluid particle whose
//! neighbours are all fluid of one material) gives bit for bit what the
//! general loop of each pass gives, on cases with walls, buffers and
//! periodic axes, and marks the rows it should. The same for direct rows
//! (`Pairs::is_direct`: no pair across a periodic seam), whose passes take
//! the plain difference for the minimum image.

mod common;

use sphfsi::pairs::{Pairs, gather};
use sphfsi::particles::Kind;
use sphfsi::physics::{
    Ctx, continuity, density_diffusion, free_surface, poisson, pressure_gradient, shifting, viscous,
};
use sphfsi::sim::Simulation;

fn bits<const N: usize>(v: &[[f64; N]]) -> Vec<[u64; N]> {
    v.iter().map(|a| a.map(f64::to_bits)).collect()
}

/// Runs every pass with the marks (plain and direct), with the direct marks
/// alone, and without either; returns the plain and the other fluid rows.
fn compare_passes(sim: &Simulation) -> (usize, usize) {
    let p = &sim.particles;
    let nl = sim.stepper.neighbour_list();
    let domain = sim.stepper.settings.domain;
    let mut marked = Pairs::default();
    marked.compute(nl, &p.x, &p.y, &p.h, &domain);
    marked.mark_plain(nl, p);
    let mut direct = Pairs::default();
    direct.compute(nl, &p.x, &p.y, &p.h, &domain);
    let mut general = direct.clone();
    general.clear_direct();
    let n = p.len();
    let img = sphfsi::neighbours::MinImage::new(domain);
    for a in 0..n {
        // Direct exactly when no separation of the row is changed by the minimum image.
        let plain_differences = nl.neighbours(a).iter().all(|&b| {
            let d = (p.x[a] - p.x[b as usize], p.y[a] - p.y[b as usize]);
            img.sep(d) == d
        });
        assert_eq!(direct.is_direct(a), plain_differences, "row {a}");
        assert!(!general.is_direct(a));
    }
    let plain = (0..n).filter(|&a| marked.is_plain(a)).count();
    let others = (0..n).filter(|&a| p.is_fluid(a) && !marked.is_plain(a)).count();
    for a in 0..n {
        assert!(!general.is_plain(a));
        if marked.is_plain(a) {
            assert!(p.is_fluid(a));
            assert!(nl.neighbours(a).iter().all(|&b| p.kind[b as usize] == Kind::Fluid as u32));
        }
    }
    let mut vol = Vec::new();
    continuity::volumes(&p.mass, &p.rho, &mut vol);
    let mut vol0 = Vec::new();
    continuity::volumes(&p.mass, &p.rho0, &mut vol0);
    let mut pr2 = Vec::new();
    pressure_gradient::pressure_over_rho2(&p.p, &p.rho, &mut pr2);
    let shift = shifting::ShiftParams {
        coefficient: 0.5,
        clump_r: 0.2,
        clump_n: 4,
        near_buffers: false,
        velocity_correction: true,
        form: shifting::ShiftForm::PerStep,
    };
    let shift3 = shifting::ShiftParams { clump_n: 3, ..shift };
    let run = |pairs: &Pairs| {
        let c = Ctx { p, nl, pairs };
        let mut acc = vec![[0.0; 2]; n];
        gather(nl, &mut acc, |a, row| viscous::acceleration(&c, 1.5, None, a, row));
        let mut grad = vec![[0.0; 2]; n];
        gather(nl, &mut grad, |a, row| {
            pressure_gradient::pressure_velocity(&c, None, (&p.mass, &pr2), (&p.p, &p.rho), 1e-3, a, row)
        });
        let mut diff = vec![[0.0; 2]; n];
        gather(nl, &mut diff, |a, row| {
            pressure_gradient::pressure_velocity_difference(&c, &p.mass, &p.p, &p.rho, 1e-3, a, row)
        });
        let none = vec![false; n];
        let mut theta = vec![[0.0; 1]; n];
        gather(nl, &mut theta, |a, row| [free_surface::volume_fraction_ratio(&c, 0.7, &none, a, row)]);
        let mut scalar = vec![[0.0; 4]; n];
        gather(nl, &mut scalar, |a, row| {
            let (fused_rate, fused_diffusion) =
                density_diffusion::rate_with_continuity(&c, (&p.rho, &vol), (&p.u, &p.v), 0.1, 20.0, a, row.clone());
            [
                continuity::density_rate(&c, &p.rho, &vol, (&p.u, &p.v), a, row.clone()),
                density_diffusion::rate(&c, (&p.rho, &vol), 0.1, 20.0, a, row),
                fused_rate,
                fused_diffusion,
            ]
        });
        // The fused pass is the two passes', bit for bit.
        for r in &scalar {
            assert_eq!((r[2].to_bits(), r[3].to_bits()), (r[0].to_bits(), r[1].to_bits()), "fused continuity");
        }
        let mut shifts = vec![[0.0; 8]; n];
        let vel = (&p.u[..], &p.v[..]);
        gather(nl, &mut shifts, |a, row| {
            let s4 = shifting::shift(&c, &shift, (1.0, 1e-3), &vol0, vel, a, row.clone());
            let s3 = shifting::shift(&c, &shift3, (1.0, 1e-3), &vol0, vel, a, row.clone());
            // The fused pass of a plain row is the two passes', bit for bit.
            if pairs.is_plain(a) {
                for sp in [&shift, &shift3] {
                    let (fused, drho) = shifting::shift_with_density_rate(
                        &c,
                        sp,
                        (1.0, 1e-3),
                        &vol0,
                        (&p.rho, &vol),
                        vel,
                        a,
                        row.clone(),
                    );
                    let alone = shifting::shift(&c, sp, (1.0, 1e-3), &vol0, vel, a, row.clone());
                    assert_eq!(fused.map(f64::to_bits), alone.map(f64::to_bits), "fused shift, row {a}");
                    let rate = continuity::density_rate(&c, &p.rho, &vol, vel, a, row.clone());
                    assert_eq!(drho.to_bits(), rate.to_bits(), "fused density rate, row {a}");
                }
            }
            [s4[0], s4[1], s4[2], s4[3], s3[0], s3[1], s3[2], s3[3]]
        });
        let mut coeff = vec![0.0; nl.indices.len()];
        sphfsi::pairs::gather_entries(nl, &mut coeff, |a, row, out| {
            poisson::coefficients(&c, true, 0.5, &p.mass, &p.rho, a, row, out)
        });
        let coeff: Vec<u64> = coeff.iter().map(|v| v.to_bits()).collect();
        (bits(&acc), bits(&grad), bits(&scalar), bits(&shifts), coeff, bits(&diff), bits(&theta))
    };
    let slow = run(&general);
    for (fast, marks) in [(run(&marked), "plain and direct"), (run(&direct), "direct")] {
        assert!(fast.0 == slow.0, "viscous acceleration differs ({marks})");
        assert!(fast.1 == slow.1, "pressure velocity differs ({marks})");
        assert!(fast.2 == slow.2, "density rate or diffusion differs ({marks})");
        assert!(fast.3 == slow.3, "shift differs ({marks})");
        assert!(fast.4 == slow.4, "PPE coefficients differ ({marks})");
        assert!(fast.5 == slow.5, "pressure velocity (difference form) differs ({marks})");
        assert!(fast.6 == slow.6, "volume fraction differs ({marks})");
    }
    (plain, others)
}

fn stepped(path: &str, steps: usize) -> Simulation {
    let src = std::fs::read_to_string(path).expect("case file");
    let mut sim = common::build(&src);
    for _ in 0..steps {
        let dt = sim.next_dt();
        sim.step_once(dt).expect("step");
    }
    sim
}

#[test]
fn plain_rows_match_the_general_loops_in_a_walled_channel() {
    // Periodic along x, walls top and bottom: rows by the walls are not plain.
    let sim = stepped("cases/poiseuille.toml", 5);
    let (plain, others) = compare_passes(&sim);
    assert!(plain > 0 && others > 0, "plain {plain}, others {others}");
}

#[test]
fn plain_rows_match_the_general_loops_with_buffers_and_a_body() {
    // Open axes, inlet and outlet buffers, the cylinder and its flag.
    let sim = stepped("cases/turek_hron_cfd2.toml", 2);
    let (plain, others) = compare_passes(&sim);
    assert!(plain > 0 && others > 0, "plain {plain}, others {others}");
}

#[test]
fn every_row_of_one_periodic_fluid_is_plain() {
    let sim = stepped("cases/taylor_green.toml", 3);
    let (plain, others) = compare_passes(&sim);
    assert_eq!((plain, others), (sim.particles.len(), 0));
    // Periodic on both axes: the rows by the seams are not direct, the others are.
    let nl = sim.stepper.neighbour_list();
    let p = &sim.particles;
    let mut pairs = Pairs::default();
    pairs.compute(nl, &p.x, &p.y, &p.h, &sim.stepper.settings.domain);
    let direct = (0..p.len()).filter(|&a| pairs.is_direct(a)).count();
    assert!(direct > p.len() / 2 && direct < p.len(), "{direct} of {} rows direct", p.len());
}

#[test]
fn no_row_is_plain_with_two_fluid_materials() {
    // Taylor–Green with half its particles of another viscosity.
    let src = std::fs::read_to_string("cases/taylor_green.toml").unwrap();
    let mut sim = common::build(&src);
    let n = sim.particles.len();
    for i in 0..n / 2 {
        sim.particles.mu[i] *= 2.0;
    }
    let dt = sim.next_dt();
    sim.step_once(dt).unwrap();
    let (plain, others) = compare_passes(&sim);
    assert_eq!((plain, others), (0, n));
}
