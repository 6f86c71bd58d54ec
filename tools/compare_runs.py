#!/usr/bin/env python3
"""Compare two runs of one case, output time by output time (issue 7: multi-rate vs single-rate).

Usage: compare_runs.py RUN_A RUN_B [--tol FRACTION] [--from T]

RUN_B is the reference. For every tracer_NAME.csv and probe_NAME.csv the two runs share, at the
output times both have (from T on, default 0), it prints:
- tracers: the largest |d_A - d_B| of the displacement (disp_x, disp_y) over the times, relative to the
  largest |d_B| over the times (the wall's motion amplitude), and the same for the velocity (u, v);
- probes: the largest |u_A - u_B| over the probe's points and the times, relative to the largest |u_B|
  (the velocity profile's peak), and the same for v relative to the same peak.
With --tol it exits with status 1 when any of these exceeds FRACTION. Standard library only.
"""
import argparse
import csv
import glob
import math
import os
import sys


def fail(msg):
    sys.exit("compare_runs: " + msg)


def read(path):
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    if not rows or "t" not in rows[0]:
        fail(f"{path}: expected a CSV with a header line that has a column t")
    return rows


def by_time(rows, t_from):
    out = {}
    for r in rows:
        t = float(r["t"])
        if t >= t_from - 1e-12:
            out.setdefault(round(t, 9), []).append(r)
    return out


def rel(num, den):
    return num / den if den > 0 else (0.0 if num == 0 else math.inf)


def compare_tracer(a, b, t_from):
    ta, tb = by_time(a, t_from), by_time(b, t_from)
    times = sorted(set(ta) & set(tb))
    if not times:
        return None
    out = {}
    for label, keys in (("displacement", ("disp_x", "disp_y")), ("velocity", ("u", "v"))):
        diff = max(math.hypot(*(float(ta[t][0][k]) - float(tb[t][0][k]) for k in keys)) for t in times)
        ref = max(math.hypot(*(float(tb[t][0][k]) for k in keys)) for t in times)
        out[label] = (rel(diff, ref), diff, ref)
    return times, out


def compare_probe(a, b, t_from):
    ta, tb = by_time(a, t_from), by_time(b, t_from)
    times = [t for t in sorted(set(ta) & set(tb)) if len(ta[t]) == len(tb[t])]
    if not times:
        return None
    peak = max(abs(float(r["u"])) for t in times for r in tb[t])
    out = {}
    for k in ("u", "v"):
        diff = max(abs(float(ra[k]) - float(rb[k])) for t in times for ra, rb in zip(ta[t], tb[t]))
        out[k] = (rel(diff, peak), diff, peak)
    return times, out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_a")
    ap.add_argument("run_b", help="the reference run")
    ap.add_argument("--tol", type=float, help="fail (exit 1) above this relative difference")
    ap.add_argument("--from", dest="t_from", type=float, default=0.0, help="compare from this time on (s)")
    args = ap.parse_args()
    for d in (args.run_a, args.run_b):
        if not os.path.isdir(d):
            fail(f"{d}: not a run folder")
    worst = 0.0
    found = False
    for kind, fn in (("tracer", compare_tracer), ("probe", compare_probe)):
        for pb in sorted(glob.glob(os.path.join(args.run_b, f"{kind}_*.csv"))):
            pa = os.path.join(args.run_a, os.path.basename(pb))
            if not os.path.exists(pa):
                continue
            r = fn(read(pa), read(pb), args.t_from)
            if r is None:
                print(f"{os.path.basename(pb)}: no common output times")
                continue
            found = True
            times, out = r
            name = os.path.basename(pb)[:-4]
            for label, (x, diff, ref) in out.items():
                worst = max(worst, x)
                print(
                    f"{name:28s} {label:13s} max |A - B| = {diff:.3e}, reference max {ref:.3e}: "
                    f"{100 * x:.3f} % over {len(times)} times ({times[0]:g}..{times[-1]:g} s)"
                )
    if not found:
        fail("the runs share no tracer or probe CSV with common output times")
    print(f"largest relative difference: {100 * worst:.3f} %")
    if args.tol is not None and worst > args.tol:
        sys.exit(1)


if __name__ == "__main__":
    main()
