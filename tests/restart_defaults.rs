//! A run resumed from a checkpoint of an older build keeps the defaults it
//! started with (src/case/defaults.rs): an upgrade does not change the
//! physics of a run mid-way.

mod common;

use sphfsi::checkpoint::{RestoreError, RunProgress, restore, snapshot};
use sphfsi::sim::Simulation;

/// A 2 cm column at rest in a tank with a free surface (cg, fixed steps of
/// 0.25 ms), with `extra` added under `[pressure]`.
fn column(extra: &str) -> String {
    column_with("", extra)
}

/// The same, with `walls` added under `[walls]` too.
fn column_with(walls: &str, extra: &str) -> String {
    common::water_tank("column", (0.02, 0.026), walls, extra)
}

/// The defaults of epoch 0 spelled out (`[time] positions` is set by `old_time`).
const OLD_WALLS: &str = "no_penetration = false";
const OLD_PRESSURE: &str = "hydrostatic_rows = false";

/// `src` with `[time] positions = "central"`, the default until session 34.
fn old_time(src: &str) -> String {
    src.replace("[time]\n", "[time]\npositions = \"central\"\n")
}

fn build(src: &str) -> Simulation {
    let case = sphfsi::case::parse(src, "column.toml").expect("valid case");
    Simulation::new(case, "column.toml", src).expect("builds")
}

fn steps(sim: &mut Simulation, n: usize) {
    for _ in 0..n {
        let dt = sim.next_dt();
        sim.step_once(dt).expect("steps");
    }
}

fn bits(sim: &Simulation) -> Vec<u64> {
    let p = &sim.particles;
    p.x.iter().chain(&p.y).chain(&p.u).chain(&p.v).chain(&p.p).map(|v| v.to_bits()).collect()
}

/// The case written as an older build would have run it: with
/// `hydrostatic_rows = false`, `no_penetration = false` and `positions =
/// "central"`, the defaults until sessions 33 and 34, and a case file that
/// sets none of them. Its checkpoint (defaults epoch 0) resumes
/// with the old default, bit for bit as the run that set it explicitly;
/// with this build's epoch the same state resumes with the new default and
/// ends elsewhere; a case file that sets the new value on the restart is
/// refused as a change of `pressure`.
#[test]
fn a_checkpoint_of_an_older_build_keeps_its_defaults() {
    let (bare, explicit) = (column(""), old_time(&column_with(OLD_WALLS, OLD_PRESSURE)));
    let mut straight = build(&explicit);
    steps(&mut straight, 20);

    let mut head = build(&explicit);
    steps(&mut head, 10);
    let mut old = snapshot(&head, &RunProgress::default());
    // As an older build wrote it: its case text without the key, no epoch.
    old.case_text = bare.clone();
    old.u64_scalars.retain(|(name, _)| name != "defaults_epoch");

    let (mut resumed, _) = restore(&old, None).expect("restores");
    assert!(!resumed.case.pressure.hydrostatic_rows, "the old default is kept");
    assert_eq!(resumed.case.walls.no_penetration, Some(false), "the old default is kept");
    assert_eq!(resumed.kept_defaults.len(), 3, "{:?}", resumed.kept_defaults);
    assert!(resumed.kept_defaults[0].starts_with("[pressure] hydrostatic_rows = false"), "{:?}", resumed.kept_defaults);
    assert!(resumed.kept_defaults[1].starts_with("[walls] no_penetration = false"), "{:?}", resumed.kept_defaults);
    assert!(resumed.kept_defaults[2].starts_with("[time] positions = \"central\""), "{:?}", resumed.kept_defaults);
    assert_eq!(resumed.defaults_epoch, 0, "the resumed run carries the old epoch on");
    steps(&mut resumed, 10);
    assert!(bits(&resumed) == bits(&straight), "the resumed run left the old run's path");
    // Its own checkpoints keep the old epoch, so they resume alike.
    let again = snapshot(&resumed, &RunProgress::default());
    assert_eq!(again.u64_scalars.iter().find(|(n, _)| n == "defaults_epoch").map(|e| e.1), Some(0));

    // The same case file given with the restart: the same.
    let (with_file, _) = restore(&old, Some(("column.toml", &bare))).expect("restores");
    assert!(!with_file.case.pressure.hydrostatic_rows);

    // A checkpoint of this build's epoch takes this build's default.
    let mut new = old.clone();
    new.u64_scalars.push(("defaults_epoch".into(), sphfsi::case::defaults::EPOCH));
    let (mut now, _) = restore(&new, None).expect("restores");
    assert!(now.case.pressure.hydrostatic_rows && now.kept_defaults.is_empty());
    assert_eq!(now.case.walls.no_penetration, Some(true));
    assert_eq!(now.case.time.positions, Some(sphfsi::case::model::PositionUpdate::Symplectic));
    steps(&mut now, 10);
    assert!(bits(&now) != bits(&straight), "the default made no difference here");

    // Setting the new value on the restart of the old checkpoint changes the physics: refused.
    let switch = column("hydrostatic_rows = true");
    match restore(&old, Some(("column.toml", &switch))) {
        Err(RestoreError::CaseChanged(what)) => assert_eq!(what, "pressure"),
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("the change of physics was accepted"),
    }
    let switch = column_with("no_penetration = true", "");
    match restore(&old, Some(("column.toml", &switch))) {
        Err(RestoreError::CaseChanged(what)) => assert_eq!(what, "walls"),
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("the change of physics was accepted"),
    }

    // An epoch-1 checkpoint (session 33) keeps only the later changes.
    let mut one = old.clone();
    one.u64_scalars.push(("defaults_epoch".into(), 1));
    let (mid, _) = restore(&one, None).expect("restores");
    assert!(mid.case.pressure.hydrostatic_rows && mid.case.walls.no_penetration == Some(false));
    assert_eq!(mid.kept_defaults.len(), 2, "{:?}", mid.kept_defaults);
}

/// A checkpoint of this build that leaves a default unset resumes with a
/// case file that spells that default out: the physics is the same.
#[test]
fn spelling_out_a_default_is_no_change() {
    let sim = build(&column(""));
    let snap = snapshot(&sim, &RunProgress::default());
    let spelled = column_with("no_penetration = true", "hydrostatic_rows = true")
        .replace("[time]\n", "[time]\npositions = \"symplectic\"\n");
    let (resumed, _) = restore(&snap, Some(("column.toml", &spelled))).expect("restores");
    assert!(resumed.kept_defaults.is_empty());
}

/// A case the change does not touch (no free surface) keeps nothing.
#[test]
fn a_case_without_a_free_surface_keeps_nothing() {
    let src = column("").replace("free_surface = true\n", "");
    let sim = build(&src);
    let mut snap = snapshot(&sim, &RunProgress::default());
    snap.u64_scalars.retain(|(name, _)| name != "defaults_epoch");
    let (resumed, _) = restore(&snap, None).expect("restores");
    assert!(resumed.kept_defaults.is_empty(), "{:?}", resumed.kept_defaults);
}
