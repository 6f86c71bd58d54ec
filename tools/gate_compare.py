#!/usr/bin/env python3
"""The elastic gate's free-end displacement against Antoci et al.'s (2007) experiment.

Usage:
    python3 tools/gate_compare.py RUN [RUN2 ...] [--tracer tip] [--t-max 0.4]
                                  [--label NAME ...] [--png FILE]

Reads RUN/tracer_<tracer>.csv (columns t, x, y, disp_x, disp_y, ...) and the
digitized experiment (../shared/reference/antoci2007_gate_tip_{x,y}_
displacement_experiment.csv, or --reference-dir). At each experimental time
0 <= t <= t-max it interpolates the run linearly and prints the difference;
the summary is the largest |difference| over the points as a fraction of the
experiment's peak (0.046 m for dx: issue 8's bound is 20 % of it), and the
run's own peak and its time.
With --published it also reads the published SPH results of tools/data/
(gate_<name>_tip_{x,y}.csv: Khayyer et al. 2018 ISPH-SPH, Yang et al. 2012
SPH-FEM, digitized second-hand) and prints, for each, its own largest
difference from the experiment (the same measure as the run's, so the bound
can be read against what published codes reach) and the run's largest
difference from it over 0 <= t <= t-max, at the published curve's points.
With --png (needs matplotlib; skipped with a message when it is missing) it
overlays the runs on the experimental points, dx and dy in two panels (and
the published curves, dashed, with --published).
Standard library only otherwise.
"""
import argparse
import bisect
import csv
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_REF = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "reference"))
PUBLISHED_DIR = os.path.join(HERE, "data")


def published(comp):
    """[(name, t, d)] of the published curves in tools/data/ for component comp."""
    suffix = f"_tip_{comp}.csv"
    out = []
    for f in sorted(os.listdir(PUBLISHED_DIR)):
        if f.startswith("gate_") and f.endswith(suffix):
            t, d = read_csv(os.path.join(PUBLISHED_DIR, f), ["t_s", f"tip_d{comp}_m"])
            out.append((f[len("gate_"):-len(suffix)], t, d))
    if not out:
        fail(f"no gate_*{suffix} in {PUBLISHED_DIR}")
    return out


def fail(msg):
    sys.exit("gate_compare: " + msg)


def read_csv(path, cols):
    """Columns `cols` of a CSV with a header (lines starting with # skipped)."""
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    except OSError as e:
        fail(f"cannot read {path}: {e}")
    if not rows:
        fail(f"{path}: empty")
    head = rows[0]
    missing = [c for c in cols if c not in head]
    if missing:
        fail(f"{path}: column(s) {', '.join(missing)} missing (has {', '.join(head)})")
    idx = [head.index(c) for c in cols]
    out = [[] for _ in cols]
    for n, r in enumerate(rows[1:], start=2):
        try:
            vals = [float(r[i]) for i in idx]
        except (ValueError, IndexError):
            fail(f"{path}, line {n}: expected numbers in {', '.join(cols)}")
        for o, v in zip(out, vals):
            o.append(v)
    return out


def interp(t, y, tq):
    """Linear interpolation of (t, y) at tq; None outside the run's times."""
    if not t or tq < t[0] or tq > t[-1]:
        return None
    i = bisect.bisect_left(t, tq)
    if i == 0:
        return y[0]
    t0, t1 = t[i - 1], t[i]
    s = 0.0 if t1 == t0 else (tq - t0) / (t1 - t0)
    return y[i - 1] + s * (y[i] - y[i - 1])


def compare(t, y, ref_t, ref_y, t_max):
    """Per experimental point (t, exp, run, run - exp) and the largest |difference|."""
    pts = []
    for tq, ye in zip(ref_t, ref_y):
        if 0.0 <= tq <= t_max:
            yr = interp(t, y, tq)
            pts.append((tq, ye, yr, None if yr is None else yr - ye))
    diffs = [abs(d) for *_, d in pts if d is not None]
    return pts, (max(diffs) if diffs else None), sum(d is None for *_, d in pts)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="run folders")
    ap.add_argument("--tracer", default="tip")
    ap.add_argument("--t-max", type=float, default=0.4)
    ap.add_argument("--label", action="append", help="one per run (default: the folder names)")
    ap.add_argument("--reference-dir", default=DEFAULT_REF)
    ap.add_argument("--published", action="store_true",
                    help="also compare with the published SPH results in tools/data/")
    ap.add_argument("--png", help="write the overlay here")
    a = ap.parse_args()
    labels = a.label or [os.path.basename(os.path.normpath(r)) for r in a.runs]
    if len(labels) != len(a.runs):
        fail(f"{len(labels)} --label for {len(a.runs)} runs")
    ref = {}
    for comp, col in (("x", "tip_dx_m"), ("y", "tip_dy_m")):
        path = os.path.join(a.reference_dir, f"antoci2007_gate_tip_{comp}_displacement_experiment.csv")
        ref[comp] = read_csv(path, ["t_s", col])
    pubs = {c: published(c) for c in ("x", "y")} if a.published else {}
    for comp, curves in pubs.items():
        rt, ry = ref[comp]
        for name, pt, py in curves:
            _, worst, _ = compare(pt, py, rt, ry, a.t_max)
            tp, yp = max(zip(pt, py), key=lambda q: q[1])
            print(f"published {name}: d{comp} peak {yp:.5f} m at t = {tp:.4f} s; largest |pub - exp| "
                  f"{worst:.5f} m = {100 * worst / max(ry):.1f} % of the experiment's peak")
    series = []
    for run, label in zip(a.runs, labels):
        path = os.path.join(run, f"tracer_{a.tracer}.csv")
        t, dx, dy = read_csv(path, ["t", "disp_x", "disp_y"])
        series.append((label, t, dx, dy))
        print(f"{label}: {path}, {len(t)} samples, t = {t[0]:g} .. {t[-1]:g} s")
        for comp, y in (("x", dx), ("y", dy)):
            rt, ry = ref[comp]
            peak_ref = max(ry)
            pts, worst, outside = compare(t, y, rt, ry, a.t_max)
            print(f"  d{comp}:    t (s)   experiment (m)   run (m)   run - exp (m)")
            for tq, ye, yr, d in pts:
                run_s = "      -" if yr is None else f"{yr:9.5f}"
                d_s = "      -" if d is None else f"{d:+9.5f}"
                print(f"        {tq:7.4f}   {ye:9.5f}       {run_s}   {d_s}")
            within = [(ti, yi) for ti, yi in zip(t, y) if ti <= a.t_max]
            tp, yp = max(within, key=lambda q: q[1]) if within else (float("nan"), float("nan"))
            print(f"  d{comp}: run peak {yp:.5f} m at t = {tp:.4f} s; experiment peak {peak_ref:.5f} m")
            if worst is None:
                print(f"  d{comp}: no experimental point inside the run's times")
            else:
                note = f" ({outside} point(s) beyond the run's end left out)" if outside else ""
                print(f"  d{comp}: largest |run - exp| {worst:.5f} m = {100 * worst / peak_ref:.1f} % of the "
                      f"experiment's peak{note}")
            for name, pt, py in pubs.get(comp, []):
                pts, worst, _ = compare(t, y, pt, py, a.t_max)
                if worst is None:
                    continue
                print(f"  d{comp}: largest |run - {name}| {worst:.5f} m = {100 * worst / peak_ref:.1f} % of the "
                      f"experiment's peak")
    if a.png:
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            print("gate_compare: matplotlib is missing; no PNG written (pip install matplotlib)")
            return
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for ax, comp, k in ((axes[0], "x", 2), (axes[1], "y", 3)):
            rt, ry = ref[comp]
            ax.plot(rt, ry, "ko", label="experiment (Antoci et al. 2007)")
            for name, pt, py in pubs.get(comp, []):
                ax.plot(pt, py, "--", lw=1, label=name)
            for s in series:
                ax.plot(s[1], s[k], label=s[0])
            ax.set_xlim(0, a.t_max)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(f"free end d{comp} (m)")
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(a.png, dpi=120)
        print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
