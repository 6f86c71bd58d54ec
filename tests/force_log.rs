//! forces.csv on its own cadence (`[output] forces_every`, `force_log.rs`):
//! the finer sampling leaves the run as it is, its rows fall where the rule
//! says, and a run killed and resumed writes the uninterrupted run's file.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_sphfsi");

/// A periodic channel 1 mm wide and 2 mm long (8 particles across) driven by a body force,
/// with a force body on its bottom wall: 60 fixed steps of 1 ms, outputs
/// every 20 ms, a checkpoint after every step; `forces` is the `[output]`
/// line of the cadence ("" for the default).
fn case(dir: &Path, forces: &str) -> PathBuf {
    let text = format!(
        r#"[materials.water]
density = 1000.0
viscosity = 1.0e-3
[particles]
dx = 1.25e-4
[domain]
periodic_x = [0.0, 2.0e-3]
[[fluid]]
material = "water"
x = [0.0, 2.0e-3]
y = [0.0, 1.0e-3]
[[wall]]
name = "bottom"
material = "water"
x = [0.0, 2.0e-3]
y = [-3.75e-4, 0.0]
[[wall]]
name = "top"
material = "water"
x = [0.0, 2.0e-3]
y = [1.0e-3, 1.375e-3]
[body_force]
x = 1.0e-3
[time]
t_end = 0.06
dt = 1.0e-3
[output]
every = 0.02
vtk = false
{forces}
[checkpoint]
every_steps = 1
keep = 2
[[force]]
name = "bottom"
blocks = ["bottom"]
"#
    );
    let path = dir.join(format!("channel{}.toml", forces.len()));
    std::fs::write(&path, text).unwrap();
    path
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sphfsi-forcelog-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) {
    let st = Command::new(BIN).args(args).output().expect("run sphfsi");
    assert!(st.status.success(), "sphfsi {args:?} failed: {}", String::from_utf8_lossy(&st.stderr));
}

/// The rows of `out`/forces.csv: (t, the rest of the line).
fn rows(out: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(out.join("forces.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let (t, rest) = l.split_once(',').unwrap();
            (t.parse().unwrap(), rest.to_string())
        })
        .collect()
}

/// The particle fields of the newest checkpoint, as bits.
fn final_state(out: &Path) -> Vec<(String, Vec<u64>)> {
    let rec = sphfsi_io::checkpoint::newest_valid(&out.join("checkpoints")).unwrap();
    let snap = rec.newest.expect("a final checkpoint").1;
    snap.f64_arrays.iter().map(|a| (a.name.clone(), a.data.iter().map(|v| v.to_bits()).collect())).collect()
}

#[test]
fn forces_on_their_own_cadence_sample_without_changing_the_run() {
    let dir = scratch("cadence");
    let outs: Vec<PathBuf> = ["", "forces_every = 0", "forces_every = 0.0025"]
        .iter()
        .enumerate()
        .map(|(i, line)| {
            let out = dir.join(format!("run{i}"));
            run(&["run", case(&dir, line).to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
            out
        })
        .collect();
    let (frames, steps, every) = (rows(&outs[0]), rows(&outs[1]), rows(&outs[2]));
    // The same trajectory: the final states agree bit for bit.
    let state = final_state(&outs[0]);
    assert!(outs[1..].iter().all(|o| final_state(o) == state), "the force cadence changed the run");
    // At the outputs by default (t = 0, 0.02, 0.04, 0.06); after every step with 0.
    assert_eq!(frames.len(), 4, "{frames:?}");
    assert_eq!(steps.len(), 61, "t = 0 and 60 steps");
    assert!(steps.windows(2).all(|w| w[1].0 > w[0].0));
    // The output rows are the every-step rows of the same times, value for value.
    for (t, line) in &frames {
        assert!(steps.iter().any(|(s, l)| (s - t).abs() < 1e-12 && l == line), "t = {t}");
    }
    // Every 2.5 ms on 1 ms steps: the first step at or past each multiple.
    let want = [0.0, 3e-3, 5e-3, 8e-3, 10e-3, 13e-3, 15e-3];
    for (w, (t, _)) in want.iter().zip(&every) {
        assert!((t - w).abs() < 1e-9, "row at {t}, expected {w}: {:?}", &every[..7]);
    }
    assert_eq!(every.len(), 25, "t = 0 and one row per 2.5 ms to 60 ms");
    // The wall holds the fluid against the body force: a viscous drag on it.
    let viscous = |l: &str| l.split(',').nth(2).unwrap().parse::<f64>().unwrap();
    assert!(viscous(&steps[60].1) > 0.0, "{}", steps[60].1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_killed_run_resumed_writes_the_uninterrupted_forces_csv() {
    let dir = scratch("kill");
    for line in ["forces_every = 0", "forces_every = 0.0025"] {
        let case = case(&dir, line);
        let (whole, killed) = (dir.join("whole"), dir.join("killed"));
        run(&["run", case.to_str().unwrap(), "--out", whole.to_str().unwrap(), "--quiet", "--force"]);
        let _ = std::fs::remove_dir_all(&killed);
        let mut child = Command::new(BIN)
            .args(["run", case.to_str().unwrap(), "--out", killed.to_str().unwrap(), "--quiet"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Killed once forces.csv has a good part of its rows (mid-step, mid-write or between).
        let t0 = Instant::now();
        while std::fs::read_to_string(killed.join("forces.csv")).map_or(0, |s| s.lines().count()) < 12 {
            assert!(t0.elapsed() < Duration::from_secs(60), "no progress within a minute");
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        child.kill().unwrap();
        child.wait().unwrap();
        let written = std::fs::read_to_string(killed.join("forces.csv")).map_or(0, |s| s.lines().count() - 1);
        eprintln!("{line}: killed with {written} rows of forces.csv written");
        run(&["resume", killed.to_str().unwrap(), "--quiet", "--threads", "2"]);
        let (a, b) = (rows(&whole), rows(&killed));
        assert_eq!(a.len(), b.len(), "{line}: {} rows against {}", b.len(), a.len());
        assert!(a == b, "{line}: forces.csv differs after the restart");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A restart may switch forces.csv to its own cadence (a long run asked for
/// finer force samples from where it stands): the rows written stay, the
/// new ones follow every step.
#[test]
fn a_restart_may_change_the_force_cadence() {
    let dir = scratch("switch");
    let case = case(&dir, "");
    let out = dir.join("run");
    run(&["run", case.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--t-end", "0.03"]);
    let text = std::fs::read_to_string(out.join("case.toml")).unwrap();
    std::fs::write(out.join("case.toml"), text.replace("vtk = false", "vtk = false\nforces_every = 0")).unwrap();
    let r = Command::new(BIN).args(["resume", out.to_str().unwrap()]).output().unwrap();
    let msg = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{msg}");
    assert!(msg.contains("[output] forces_every None -> Some(0.0)"), "{msg}");
    let t: Vec<f64> = rows(&out).into_iter().map(|(t, _)| t).collect();
    assert!(t.windows(2).all(|w| w[1] > w[0]), "{t:?}");
    // Outputs at 0, 0.02 and the stop at 0.03, then one row per step to 0.06.
    assert_eq!(t.len(), 3 + 30, "{t:?}");
    assert!((t[2] - 0.03).abs() < 1e-12 && (t[3] - 0.031).abs() < 1e-9, "{t:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
