//! One-off timing of checkpoint and vtu output for a 1e5-particle state (10 f64 arrays + 1 u32).
//! `cargo run --release -p sphfsi-io --example io_timing [dir] [n]`
use std::path::PathBuf;
use std::time::Instant;

use sphfsi_io::checkpoint::{self, Snapshot};
use sphfsi_io::vtk::{PointData, PvdSeries, write_vtu};

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().unwrap_or_else(|| "/tmp/sphfsi-io-timing".into()));
    let n: usize = args.next().map(|s| s.parse().unwrap()).unwrap_or(100_000);
    std::fs::create_dir_all(&dir).unwrap();
    let names = ["x", "y", "u", "v", "rho", "p", "mass", "sxx", "sxy", "syy"];
    let mut snap = Snapshot { case_name: "timing".into(), step: 1, t: 0.5, ..Default::default() };
    for (k, name) in names.iter().enumerate() {
        snap.push_f64(*name, (0..n).map(|i| (i * (k + 1)) as f64 * 1e-3).collect());
    }
    snap.push_u32("material", (0..n as u32).map(|i| i % 3).collect());
    for rep in 0..3 {
        snap.step = rep + 1;
        let t0 = Instant::now();
        let path = checkpoint::write(&dir, &snap, 2).unwrap();
        let tw = t0.elapsed();
        let t0 = Instant::now();
        let back = checkpoint::read(&path).unwrap();
        let tr = t0.elapsed();
        let t0 = Instant::now();
        let h = checkpoint::inspect(&path).unwrap();
        let ti = t0.elapsed();
        assert!(back == snap && h.checksum_ok);
        let size = std::fs::metadata(&path).unwrap().len();
        println!(
            "checkpoint n={n}: {:.1} MB, write {:.1} ms, read {:.1} ms, inspect {:.1} ms",
            size as f64 / 1e6,
            tw.as_secs_f64() * 1e3,
            tr.as_secs_f64() * 1e3,
            ti.as_secs_f64() * 1e3
        );
    }
    let xyz: Vec<f64> = (0..n).flat_map(|i| [i as f64 * 1e-3, (i % 100) as f64 * 1e-3, 0.0]).collect();
    let vel: Vec<f64> = (0..n).flat_map(|i| [i as f64 * 1e-6, -(i as f64) * 1e-6, 0.0]).collect();
    let scalars = ["rho", "p", "mass", "sxx", "sxy", "syy"];
    let mut series = PvdSeries::open(&dir, "particles").unwrap();
    for rep in 0..3 {
        let mut pd = vec![PointData { name: "velocity", components: 3, data: &vel }];
        for s in scalars {
            pd.push(PointData { name: s, components: 1, data: snap.f64_array(s).unwrap() });
        }
        let file = format!("particles_{rep:05}.vtu");
        let t0 = Instant::now();
        write_vtu(&dir.join(&file), &xyz, &pd, &[("material", snap.u32_array("material").unwrap())]).unwrap();
        let tv = t0.elapsed();
        let t0 = Instant::now();
        series.add(rep as f64 * 0.1, &file).unwrap();
        let tp = t0.elapsed();
        let size = std::fs::metadata(dir.join(&file)).unwrap().len();
        println!(
            "vtu n={n} (points + 1 vector + 6 scalars + 1 u32): {:.1} MB, write {:.1} ms, pvd rewrite {:.2} ms",
            size as f64 / 1e6,
            tv.as_secs_f64() * 1e3,
            tp.as_secs_f64() * 1e3
        );
    }
}
