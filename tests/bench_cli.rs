//! `sphfsi bench` as a user runs it, and the amg-pcg pressure step inside
//! whole steps against the direct solve.

use sphfsi::case::model::{CgMethodSpec, SolverKind};
use sphfsi::sim::Simulation;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_sphfsi");

/// One row per (solver, cg method), named `cg:METHOD`, with a rate, the
/// iterations per step and the memory per particle; amg-pcg takes fewer
/// iterations than Jacobi-PCG on the same steps.
#[test]
fn bench_runs_each_cg_method_and_writes_its_row() {
    let dir = std::env::temp_dir().join(format!("sphfsi_bench_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("bench.csv");
    let out = Command::new(BIN)
        .args(["bench", "--sizes", "32", "--pressure", "wcsph,cg", "--cg-method", "pcg,amg-pcg"])
        .args(["--threads", "1", "--steps", "3", "--csv"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "bench failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    let names: Vec<&str> = rows.iter().map(|r| r[2]).collect();
    assert_eq!(names, ["wcsph", "cg:pcg", "cg:amg-pcg"], "{text}");
    for r in &rows {
        assert_eq!(r[1], "1024");
        let rate: f64 = r[5].parse().unwrap();
        let mem: f64 = r[7].parse().unwrap();
        assert!(rate > 0.0 && mem > 0.0, "{r:?}");
    }
    let iters = |r: &Vec<&str>| r[6].parse::<f64>().unwrap();
    assert!(iters(&rows[2]) > 0.0 && 2.0 * iters(&rows[2]) < iters(&rows[1]), "{text}");

    // --repeat: the fastest of the runs, with the median beside it.
    let out = Command::new(BIN)
        .args(["bench", "--sizes", "24", "--pressure", "wcsph", "--threads", "1", "--steps", "2", "--repeat", "3"])
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "bench --repeat failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header[9..], ["repeats", "median_particle_steps_per_second", "warmup_steps"], "{text}");
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let (best, median): (f64, f64) = (row[5].parse().unwrap(), row[10].parse().unwrap());
    assert_eq!(row[9], "3", "{text}");
    assert!(median > 0.0 && median <= best, "{text}");
    let zero = Command::new(BIN).args(["bench", "--sizes", "8", "--repeat", "0"]).output().unwrap();
    assert!(!zero.status.success(), "--repeat 0 was accepted");

    // --warmup: the timing starts in a developed flow, where Jacobi's warm
    // start holds and it needs far fewer sweeps than in the first steps.
    let jacobi_iters = |warmup: &str| {
        let out = Command::new(BIN)
            .args(["bench", "--sizes", "24", "--pressure", "jacobi", "--threads", "1", "--steps", "2"])
            .args(["--warmup", warmup, "--csv"])
            .arg(&csv)
            .output()
            .unwrap();
        assert!(out.status.success(), "bench --warmup failed: {}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(&csv).unwrap();
        let row: Vec<String> = text.lines().nth(1).unwrap().split(',').map(str::to_string).collect();
        assert_eq!(row[11], warmup, "{text}");
        row[6].parse::<f64>().unwrap()
    };
    let (cold, warm) = (jacobi_iters("1"), jacobi_iters("300"));
    assert!(warm > 0.0 && 2.0 * warm < cold, "sweeps per step: {cold} after 1 warm-up step, {warm} after 300");
    let none = Command::new(BIN).args(["bench", "--sizes", "8", "--warmup", "0"]).output().unwrap();
    assert!(!none.status.success(), "--warmup 0 was accepted");

    // --neighbour-skin: one row per skin, named for it; a skin out of range is refused.
    let out = Command::new(BIN)
        .args(["bench", "--sizes", "24", "--pressure", "wcsph", "--threads", "1", "--steps", "2"])
        .args(["--neighbour-skin", "0,0.1", "--csv"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "bench --neighbour-skin failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let labels: Vec<&str> = text.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(labels, ["taylor_green_24x24@skin0", "taylor_green_24x24@skin0.1"], "{text}");
    let bad = Command::new(BIN).args(["bench", "--sizes", "8", "--neighbour-skin", "1.5"]).output().unwrap();
    assert!(!bad.status.success(), "a skin of 1.5 was accepted");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("neighbour-skin") && err.contains("[0, 1]"), "{err}");

    // A method that does not exist is refused by name, before anything runs.
    let bad = Command::new(BIN).args(["bench", "--sizes", "8", "--cg-method", "multigrid"]).output().unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("multigrid") && err.contains("amg-pcg"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Taylor–Green 24² over 10 steps with the PPE solved by amg-pcg and by
/// Cholesky (tolerance 1e-10): the same velocities to 1e-8 of the peak.
#[test]
fn amg_pcg_steps_follow_the_direct_solve() {
    let run = |method: CgMethodSpec| {
        let src = sphfsi::bench::taylor_green(24);
        let mut case = sphfsi::case::parse(&src, "tg24.toml").unwrap();
        case.pressure.cg.method = method;
        case.pressure.cg.tolerance = 1e-10;
        let mut sim = Simulation::new(case, "tg24.toml", &src).unwrap();
        sim.set_solver(SolverKind::Cg).unwrap();
        for _ in 0..10 {
            let dt = sim.next_dt();
            sim.step_once(dt).unwrap();
        }
        let p = &sim.particles;
        let mut by_id: Vec<(u32, f64, f64)> = (0..p.len()).map(|i| (p.id[i], p.u[i], p.v[i])).collect();
        by_id.sort_by_key(|e| e.0);
        (by_id, sim.pressure_iterations)
    };
    let (amg, it_amg) = run(CgMethodSpec::AmgPcg);
    let (chol, _) = run(CgMethodSpec::Cholesky);
    let peak = chol.iter().fold(0.0f64, |m, e| m.max(e.1.abs()).max(e.2.abs()));
    let worst = amg.iter().zip(&chol).fold(0.0f64, |m, (a, c)| {
        assert_eq!(a.0, c.0);
        m.max((a.1 - c.1).abs()).max((a.2 - c.2).abs())
    });
    eprintln!("amg-pcg: {it_amg} iterations in 10 steps; max |u − u_cholesky| = {worst:e} of peak {peak:e}");
    assert!(it_amg > 0 && worst <= 1e-8 * peak, "{worst:e} against {peak:e}");
}

/// `bench --cases RUN.sphck` times the state a checkpoint holds: its rows are
/// named for the run and its step, and they step as the run would have gone
/// on (the same Jacobi sweeps per step as the case benched after as many
/// warm-up steps); a skin is refused for it, and so is a damaged file.
#[test]
fn bench_runs_a_checkpoints_state() {
    let dir = std::env::temp_dir().join(format!("sphfsi_bench_ck_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("tg.toml");
    let src = sphfsi::bench::taylor_green(24).replace("max_speed = 1.0", "max_speed = 1.0\ndt = 1e-3")
        + "[case]\nname = \"tg24\"\n[pressure]\nsolver = \"jacobi\"\n";
    std::fs::write(&case, src).unwrap();
    let run = Command::new(BIN)
        .args(["run", "--quiet", "--t-end", "0.04", "--out"])
        .arg(dir.join("run"))
        .arg(&case)
        .output()
        .unwrap();
    assert!(run.status.success(), "run failed: {}", String::from_utf8_lossy(&run.stderr));
    let ck = dir.join("run/checkpoints/checkpoint_000000000040.sphck");
    assert!(ck.exists(), "no checkpoint at step 40");
    let csv = dir.join("bench.csv");
    let bench = |input: &std::path::Path, extra: &[&str]| {
        let out = Command::new(BIN)
            .args(["bench", "--pressure", "jacobi", "--threads", "1", "--steps", "3", "--cases"])
            .arg(input)
            .args(extra)
            .arg("--csv")
            .arg(&csv)
            .output()
            .unwrap();
        assert!(out.status.success(), "bench failed: {}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(&csv).unwrap();
        let row: Vec<String> = text.lines().nth(1).unwrap().split(',').map(str::to_string).collect();
        (row[0].clone(), row[6].parse::<f64>().unwrap())
    };
    let (label, from_checkpoint) = bench(&ck, &[]);
    assert_eq!(label, "tg24@step40");
    // The checkpoint's warm-up step is step 41: the case needs 41 to get there.
    let (_, from_case) = bench(&case, &["--warmup", "41"]);
    assert_eq!(from_checkpoint, from_case, "sweeps per step from the checkpoint and from the case");
    let (_, cold) = bench(&case, &[]);
    eprintln!(
        "Jacobi sweeps per step: {from_checkpoint} from the checkpoint at step 40, {from_case} from the case after 41 warm-up steps, {cold} from the initial state"
    );
    assert!(from_checkpoint < cold, "developed {from_checkpoint} against {cold} from the initial state");

    // The projection's state runs weakly compressible too (ρ from its P:
    // `bench.rs`'s unit test).
    let out = Command::new(BIN)
        .args(["bench", "--pressure", "wcsph", "--threads", "1", "--steps", "3", "--cases"])
        .arg(&ck)
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(out.status.success(), "bench wcsph failed: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    assert_eq!((row[0], row[2], row[6]), ("tg24@step40", "wcsph", "0"), "{text}");

    let skin = Command::new(BIN).args(["bench", "--neighbour-skin", "0.1", "--cases"]).arg(&ck).output().unwrap();
    let err = String::from_utf8_lossy(&skin.stderr);
    assert!(!skin.status.success() && err.contains("--neighbour-skin"), "{err}");
    let bad = dir.join("bad.sphck");
    std::fs::write(&bad, b"not a checkpoint").unwrap();
    let out = Command::new(BIN).args(["bench", "--cases"]).arg(&bad).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("bad.sphck"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
