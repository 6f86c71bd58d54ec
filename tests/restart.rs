//! Checkpoint/restart continues bit for bit: a run killed with SIGKILL and
//! resumed (in a new process, with another thread count) ends in exactly the
//! state of the run that never stopped; 20 kills at random moments, many
//! during checkpoint writing, always leave a valid checkpoint to resume from.

use sphfsi_io::checkpoint::{self as ck, Snapshot};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_sphfsi");

/// A small Taylor–Green case (20 × 20, shifting on) with a fixed step, 80
/// steps in all, and a checkpoint after every step.
fn case_file(dir: &Path) -> PathBuf {
    let base = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/taylor_green.toml")).unwrap();
    let text = base
        .replace("dx = 0.02", "dx = 0.05")
        .replace("t_end = 2.0", "t_end = 0.4\ndt = 0.005")
        .replace("every = 0.1", "every = 0.1\nvtk = false")
        + "\n[checkpoint]\nevery_steps = 1\nkeep = 2\n";
    let path = dir.join("tg_small.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sphfsi-restart-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn spawn(args: &[&str]) -> Child {
    Command::new(BIN).args(args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().expect("spawn sphfsi")
}

fn run_to_end(args: &[&str]) {
    let st = Command::new(BIN).args(args).output().expect("run sphfsi");
    assert!(st.status.success(), "sphfsi {args:?} failed: {}", String::from_utf8_lossy(&st.stderr));
}

fn final_snapshot(out: &Path) -> Snapshot {
    let rec = ck::newest_valid(&out.join("checkpoints")).unwrap();
    rec.newest.expect("a final checkpoint").1
}

fn assert_bit_identical(a: &Snapshot, b: &Snapshot) {
    assert_eq!(a.step, b.step, "step");
    assert_eq!(a.t.to_bits(), b.t.to_bits(), "t");
    assert_eq!(a.f64_arrays.len(), b.f64_arrays.len());
    for (x, y) in a.f64_arrays.iter().zip(&b.f64_arrays) {
        assert_eq!(x.name, y.name);
        let same = x.data.iter().zip(&y.data).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same && x.data.len() == y.data.len(), "field `{}` differs after the restart", x.name);
    }
    assert_eq!(a.u32_arrays, b.u32_arrays);
    assert_eq!(a.u64_scalars, b.u64_scalars);
    let bits = |s: &Snapshot| s.f64_scalars.iter().map(|(n, v)| (n.clone(), v.to_bits())).collect::<Vec<_>>();
    assert_eq!(bits(a), bits(b));
}

fn newest_step(out: &Path) -> Option<u64> {
    ck::list(&out.join("checkpoints")).last().and_then(|p| ck::inspect(p).ok()).map(|h| h.step)
}

/// The uninterrupted reference run (1 thread).
fn reference(dir: &Path, case: &Path) -> Snapshot {
    let out = dir.join("reference");
    run_to_end(&["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1", "--quiet"]);
    final_snapshot(&out)
}

#[test]
fn sigkill_and_resume_is_bit_exact_across_thread_counts() {
    let dir = scratch("kill");
    let case = case_file(&dir);
    let want = reference(&dir, &case);
    assert_eq!(want.step, 80);
    let out = dir.join("killed");
    let mut child =
        spawn(&["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--threads", "1", "--quiet"]);
    let t0 = Instant::now();
    while newest_step(&out).is_none_or(|s| s < 40) {
        assert!(t0.elapsed() < Duration::from_secs(60), "no checkpoint at step 40 within a minute");
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let at = newest_step(&out).unwrap();
    eprintln!("killed after a checkpoint at step {at}; resuming with 2 threads");
    run_to_end(&["resume", out.to_str().unwrap(), "--threads", "2", "--quiet"]);
    assert_bit_identical(&want, &final_snapshot(&out));
    // The diagnostics have one row per output time, none duplicated by the restart.
    let diag = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let times: Vec<&str> = diag.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    let mut uniq = times.clone();
    uniq.dedup();
    assert_eq!(times, uniq, "duplicate rows in diagnostics.csv after the restart");
    assert_eq!(times.len(), 5, "rows at t = 0, 0.1, 0.2, 0.3, 0.4");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn twenty_random_kills_always_leave_a_valid_checkpoint() {
    let dir = scratch("twenty");
    let case = case_file(&dir);
    let want = reference(&dir, &case);
    let out = dir.join("run");
    let mut seed: u64 = 0x9e3779b97f4a7c15;
    let mut started = false;
    let mut kills = 0;
    while kills < 20 {
        let mut child = if !started {
            spawn(&["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        } else {
            spawn(&["resume", out.to_str().unwrap(), "--quiet"])
        };
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        std::thread::sleep(Duration::from_millis(10 + (seed >> 58)));
        let finished = child.try_wait().unwrap().is_some();
        child.kill().ok();
        child.wait().unwrap();
        if finished && newest_step(&out) == Some(80) {
            break;
        }
        kills += 1;
        if newest_step(&out).is_some() {
            started = true;
            let rec = ck::newest_valid(&out.join("checkpoints")).unwrap();
            assert!(rec.newest.is_some(), "kill {kills}: no valid checkpoint left");
        } else {
            // Killed before the first checkpoint: start again from scratch.
            let _ = std::fs::remove_dir_all(&out);
        }
    }
    eprintln!("{kills} kills; finishing the run");
    run_to_end(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert_bit_identical(&want, &final_snapshot(&out));
    let diag = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let times: Vec<&str> = diag.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(times.len(), 5, "one diagnostics row per output time after 20 kills: {times:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_refuses_a_changed_case_and_accepts_a_new_end_time() {
    let dir = scratch("changed");
    let case = case_file(&dir);
    let out = dir.join("run");
    run_to_end(&["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--t-end", "0.05"]);
    let text = std::fs::read_to_string(out.join("case.toml")).unwrap();
    std::fs::write(out.join("case.toml"), text.replace("viscosity = 0.01", "viscosity = 0.02")).unwrap();
    let r = Command::new(BIN).args(["resume", out.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert!(!r.status.success());
    let msg = String::from_utf8_lossy(&r.stderr);
    assert!(msg.contains("materials") && msg.contains("only [time] t_end"), "{msg}");
    std::fs::write(out.join("case.toml"), text.replace("t_end = 0.4", "t_end = 0.1")).unwrap();
    let r = Command::new(BIN).args(["resume", out.to_str().unwrap()]).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("[time] t_end 0.4 -> 0.1"));
    assert_eq!(final_snapshot(&out).step, 20);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_writes_a_checkpoint_and_exits_130() {
    let dir = scratch("sigterm");
    let case = case_file(&dir);
    // Long enough (800 steps) that the signal always lands mid-run.
    let text = std::fs::read_to_string(&case)
        .unwrap()
        .replace("every_steps = 1", "every_steps = 0")
        .replace("t_end = 0.4", "t_end = 4.0");
    std::fs::write(&case, text).unwrap();
    let want = reference(&dir, &case);
    let out = dir.join("run");
    let mut child = spawn(&["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    // Let it get going (it writes diagnostics.csv at t = 0 first).
    let t0 = Instant::now();
    while !out.join("diagnostics.csv").exists() && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(100));
    let st = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(st.success());
    let code = child.wait().unwrap().code();
    assert_eq!(code, Some(130), "exit code after SIGTERM");
    let at = newest_step(&out);
    assert!(at.is_some_and(|s| s < 800), "no mid-run checkpoint written on SIGTERM: {at:?}");
    eprintln!("SIGTERM at step {at:?}; resuming");
    run_to_end(&["resume", out.to_str().unwrap(), "--quiet"]);
    assert_bit_identical(&want, &final_snapshot(&out));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A long run may be switched to or from multi-rate stepping, its cap or the
/// solids' elastic Courant number changed, and cholesky-pcg's refresh
/// threshold, on a restart (the state is the same); anything else in
/// `[time]` (here the fluid's Courant number) still refuses.
#[test]
fn restart_may_change_the_multirate_settings() {
    let src = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/elastic_block_in_water.toml"),
    )
    .unwrap();
    let old = sphfsi::case::parse(&src, "old.toml").unwrap();
    let multi = src.replace("[time]\n", "[time]\nmultirate = true\nmax_substeps = 40\n");
    let new = sphfsi::case::parse(&multi, "new.toml").unwrap();
    assert!(sphfsi::checkpoint::incompatible_changes(&old, &new).is_empty());
    let changes = sphfsi::checkpoint::allowed_changes(&old, &new);
    assert!(changes.iter().any(|c| c.contains("[time] multirate false -> true")), "{changes:?}");
    assert!(changes.iter().any(|c| c.contains("max_substeps None -> Some(40)")), "{changes:?}");
    let elastic = src.replace("[time]\n", "[time]\nelastic = 0.1\n");
    let new = sphfsi::case::parse(&elastic, "elastic.toml").unwrap();
    assert!(sphfsi::checkpoint::incompatible_changes(&old, &new).is_empty());
    let changes = sphfsi::checkpoint::allowed_changes(&old, &new);
    assert!(changes.iter().any(|c| c.contains("[time] elastic None -> Some(0.1)")), "{changes:?}");
    let amg = format!("{src}\n[pressure.cg]\nmethod = \"amg-pcg\"\n");
    let new = sphfsi::case::parse(&amg, "amg.toml").unwrap();
    assert!(sphfsi::checkpoint::incompatible_changes(&old, &new).is_empty());
    let changes = sphfsi::checkpoint::allowed_changes(&old, &new);
    assert!(changes.iter().any(|c| c.contains("[pressure.cg] method pcg -> amg-pcg")), "{changes:?}");
    let courant = src.replace("[time]\n", "[time]\ncfl = 0.05\n");
    let bad = sphfsi::case::parse(&courant, "bad.toml").unwrap();
    assert_eq!(sphfsi::checkpoint::incompatible_changes(&old, &bad), vec!["time"]);
}

/// A restart with a finer output cadence goes on from the checkpoint's time:
/// no rows for the new cadence's slots before it (they used to be written,
/// each with the restored state).
#[test]
fn resume_with_a_finer_output_cadence_writes_no_past_rows() {
    let dir = scratch("cadence");
    let case = case_file(&dir);
    let out = dir.join("run");
    // dt = 0.005: a checkpoint every step; stop at 0.125, between outputs.
    run_to_end(&["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--t-end", "0.125"]);
    let text = std::fs::read_to_string(out.join("case.toml")).unwrap();
    std::fs::write(out.join("case.toml"), text.replace("every = 0.1", "every = 0.01")).unwrap();
    run_to_end(&["resume", out.to_str().unwrap(), "--quiet", "--t-end", "0.16"]);
    let diag = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let times: Vec<f64> = diag.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert!(times.windows(2).all(|w| w[1] > w[0]), "times not increasing: {times:?}");
    let after: Vec<f64> = times.iter().copied().filter(|&t| t > 0.1 + 1e-9).collect();
    assert_eq!(after.len(), 5, "{times:?}");
    assert!((after[0] - 0.125).abs() < 1e-9 && (after[1] - 0.13).abs() < 1e-9, "{times:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The other way: a run at outputs every 0.01 s resumed at 0.1 s with
/// outputs every 0.05 s goes on at 0.15 s (it used to count on from the
/// stored slot index, 10, to 0.5 s, and wrote nothing before it).
#[test]
fn resume_with_a_coarser_output_cadence_goes_on_at_the_next_slot() {
    let dir = scratch("coarser");
    let case = case_file(&dir);
    let text = std::fs::read_to_string(&case).unwrap().replace("every = 0.1", "every = 0.01");
    std::fs::write(&case, text).unwrap();
    let out = dir.join("run");
    run_to_end(&["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--t-end", "0.1"]);
    let text = std::fs::read_to_string(out.join("case.toml")).unwrap();
    std::fs::write(out.join("case.toml"), text.replace("every = 0.01", "every = 0.05")).unwrap();
    run_to_end(&["resume", out.to_str().unwrap(), "--quiet", "--t-end", "0.2"]);
    let diag = std::fs::read_to_string(out.join("diagnostics.csv")).unwrap();
    let times: Vec<f64> = diag.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    let after: Vec<f64> = times.iter().copied().filter(|&t| t > 0.1 + 1e-9).collect();
    assert_eq!(times.len(), 11 + 2, "{times:?}");
    assert!((after[0] - 0.15).abs() < 1e-9 && (after[1] - 0.2).abs() < 1e-9, "{times:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A restart may not change the bodies or the open boundaries: the state in
/// the checkpoint was built from them (solids, their numerics, the inlet and
/// the outlet used to pass unchecked).
#[test]
fn restart_refuses_changed_solids_and_buffers() {
    let src =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/pulsatile_channel.toml"))
            .unwrap();
    let old = sphfsi::case::parse(&src, "old.toml").unwrap();
    for (from, to, key) in [
        ("shear_modulus = 1.5e6", "shear_modulus = 1.0e6", "materials"),
        ("clamp = [[-0.003, 0.0, -0.018, -0.015]", "clamp = [[-0.003, 0.001, -0.018, -0.015]", "solid"),
        ("formulation = \"total-lagrangian\"", "formulation = \"total-lagrangian\"\nalpha = 0.5", "solid_numerics"),
        ("profile = \"womersley\"", "profile = \"parabolic\"", "inlet"),
        ("x = [0.103, 0.110]", "x = [0.104, 0.110]", "outlet"),
    ] {
        assert!(src.contains(from), "{from}");
        let new = sphfsi::case::parse(&src.replacen(from, to, 1), "new.toml").unwrap();
        let bad = sphfsi::checkpoint::incompatible_changes(&old, &new);
        assert!(bad.contains(&key), "{from} -> {to}: {bad:?}");
    }
}

/// The cholesky-pcg pressure step keeps a factor of an earlier step's matrix
/// between steps, and amg-pcg the multigrid hierarchy of one; the checkpoint
/// carries that matrix, so a run resumed from a snapshot goes on bit for bit
/// (in-process, the rigid pulsatile channel, which uses cholesky-pcg).
#[test]
fn kept_preconditioners_resume_bit_for_bit() {
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/pulsatile_channel_rigid.toml"))
        .unwrap();
    assert!(src.contains("method = \"cholesky-pcg\""), "the shipped case uses cholesky-pcg");
    resumes_bit_for_bit(&src, "solver.cholesky_pcg.ids");
    let amg = src.replace("method = \"cholesky-pcg\"", "method = \"amg-pcg\"");
    resumes_bit_for_bit(&amg, "solver.amg_pcg.ids");
}

/// 12 steps, a snapshot (which must hold `saved`), 12 more from the snapshot
/// against 24 straight: bit-identical; and without the solver's saved state
/// the resumed run ends elsewhere in the last bits.
fn resumes_bit_for_bit(src: &str, saved: &str) {
    use sphfsi::checkpoint::{RunProgress, restore, snapshot};
    let make = || {
        let case = sphfsi::case::parse(src, "rigid.toml").unwrap();
        sphfsi::sim::Simulation::new(case, "rigid.toml", src).unwrap()
    };
    let (first, second) = (12, 12);
    let mut straight = make();
    let mut iterations = Vec::new();
    for _ in 0..first + second {
        let dt = straight.next_dt();
        iterations.push(straight.step_once(dt).unwrap().pressure.iterations);
    }
    let mut head = make();
    for _ in 0..first {
        let dt = head.next_dt();
        head.step_once(dt).unwrap();
    }
    let snap = snapshot(&head, &RunProgress::default());
    assert!(snap.u32_arrays.iter().any(|a| a.name == saved), "{saved} is saved");
    drop(head);
    let (mut resumed, _) = restore(&snap, None).unwrap();
    for _ in 0..second {
        let dt = resumed.next_dt();
        resumed.step_once(dt).unwrap();
    }
    eprintln!("{saved}: PCG iterations per step: {iterations:?}");
    assert!(iterations[first..].iter().any(|&i| i > 0), "the steps after the restart use the kept preconditioner");
    let (a, b) = (snapshot(&straight, &RunProgress::default()), snapshot(&resumed, &RunProgress::default()));
    assert_bit_identical(&a, &b);
    // Without the saved matrix the resumed run builds its preconditioner
    // anew at once: it ends elsewhere in the last bits, which is what the
    // saved state prevents.
    let mut bare = snap.clone();
    bare.u32_arrays.retain(|x| !x.name.starts_with("solver."));
    bare.f64_arrays.retain(|x| !x.name.starts_with("solver."));
    let (mut rebuilt, _) = restore(&bare, None).unwrap();
    for _ in 0..second {
        let dt = rebuilt.next_dt();
        rebuilt.step_once(dt).unwrap();
    }
    let p = |s: &sphfsi::sim::Simulation| s.particles.p.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_ne!(p(&straight), p(&rebuilt));
}

/// A cholesky-pcg run resumed with `method = "amg-pcg"` (a restart may change
/// the cg method): the resumed steps solve with the multigrid preconditioner
/// (more than the two or three iterations of the kept factor) and follow the
/// uninterrupted run to the solver's tolerance.
#[test]
fn a_restart_may_switch_the_cg_method() {
    use sphfsi::checkpoint::{RunProgress, restore, snapshot};
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/pulsatile_channel_rigid.toml"))
        .unwrap();
    let amg = src.replace("method = \"cholesky-pcg\"", "method = \"amg-pcg\"");
    assert_ne!(amg, src, "the shipped case uses cholesky-pcg");
    let make = || {
        let case = sphfsi::case::parse(&src, "rigid.toml").unwrap();
        sphfsi::sim::Simulation::new(case, "rigid.toml", &src).unwrap()
    };
    let (first, second) = (8, 8);
    let mut straight = make();
    for _ in 0..first + second {
        let dt = straight.next_dt();
        straight.step_once(dt).unwrap();
    }
    let mut head = make();
    for _ in 0..first {
        let dt = head.next_dt();
        head.step_once(dt).unwrap();
    }
    let snap = snapshot(&head, &RunProgress::default());
    let (mut resumed, _) = restore(&snap, Some(("amg.toml", &amg))).unwrap();
    let mut iterations = Vec::new();
    for _ in 0..second {
        let dt = resumed.next_dt();
        iterations.push(resumed.step_once(dt).unwrap().pressure.iterations);
    }
    eprintln!("amg-pcg iterations after the restart: {iterations:?}");
    assert!(iterations.iter().all(|&i| i >= 5), "not the kept factor's few iterations: {iterations:?}");
    let peak = straight.particles.p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = straight.particles.p.iter().zip(&resumed.particles.p).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    eprintln!("max |P| difference {diff:.3e} of a peak {peak:.3e} Pa");
    assert!(diff <= 1e-6 * peak, "{diff} Pa of {peak}");
}
