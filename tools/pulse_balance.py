#!/usr/bin/env python3
"""Per-pulse balance of a channel run, from the channel.csv the run writes (issue 6).

Usage: pulse_balance.py RUN_DIR [--period T] [--from T0]

For each whole pulse [k T, (k+1) T] covered by RUN_DIR/channel.csv it prints:
- in - out: the volume through the first section minus that through the last, over the pulse,
  from the volumes the run integrates every step (not from the sampled rates, which alias a wall
  mode faster than half the output rate), as a fraction of the mean volume per pulse 2 R0 A T
  (2 R0 and A from RUN_DIR/case.toml's [inlet]);
- the change of the control-volume mass and of the total fluid mass over the pulse (fraction);
- the CV mass change over rho0 less (in - out), over 2 R0 A T: what the section volumes do not
  account for (the sections stand 3 mm inside the CV's ends, so it is not zero);
- per solid tracer (the *_w columns, > 0 away from the axis) the peak |w|;
- with two such tracers, the mirror asymmetry max|w_1 - w_2| / max(|w_1|, |w_2|) over the pulse;
- the fast part of w: w less its moving average over 9 outputs, as an rms (the wall's own modes).
The period defaults to [inlet] velocity.period. Standard library only.
"""
import argparse
import csv
import math
import os
import sys
import tomllib


def fail(msg):
    sys.exit("pulse_balance: " + msg)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--period", type=float, help="pulse period T (s); default: the case's [inlet] period")
    ap.add_argument("--from", dest="t0", type=float, default=0.0, help="first pulse starts here (s)")
    a = ap.parse_args()
    case_path = os.path.join(a.run_dir, "case.toml")
    try:
        with open(case_path, "rb") as f:
            case = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        fail(f"{case_path}: {e}")
    inlet = case.get("inlet")
    if not inlet:
        fail(f"{case_path}: no [inlet]: not a channel case")
    vel = inlet.get("velocity")
    height = float(inlet["y"][1]) - float(inlet["y"][0])
    rho0 = float(case["materials"][inlet["material"]]["density"])
    mean = float(vel["a"]) if isinstance(vel, dict) else float(vel)
    period = a.period or (float(vel.get("period", 0.0)) if isinstance(vel, dict) else 0.0)
    if not period > 0:
        fail(f"{case_path}: [inlet] velocity has no period; give --period")
    path = os.path.join(a.run_dir, "channel.csv")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        fail(f"{path}: {e}")
    if not rows:
        fail(f"{path}: no rows")
    cols = list(rows[0].keys())
    vols = [c for c in cols if c.endswith("_volume")]
    ws = [c for c in cols if c.endswith("_w")]
    if len(vols) < 2:
        fail(f"{path}: need two section volumes (the run's [[section]]s), found {vols}")
    t = [float(r["t"]) for r in rows]
    col = {c: [float(r[c]) for r in rows] for c in vols + ws + ["control_volume_mass", "fluid_mass"]}
    fast = {}
    for c in ws:
        w, k = col[c], 4
        fast[c] = [w[i] - sum(w[max(0, i - k):i + k + 1]) / len(w[max(0, i - k):i + k + 1]) for i in range(len(w))]
    per_pulse = height * mean * period
    print(f"{path}: pulses of T = {period} s from t = {a.t0} s; 2 R0 A T = {per_pulse:.4e} m²; "
          f"volumes {vols[0]} - {vols[-1]}")
    head = f"{'pulse':>5} {'t0':>6} {'t1':>6} {'in-out':>9} {'CV mass':>10} {'fluid mass':>10} {'CV-(in-out)':>11}"
    for c in ws:
        head += f" {'peak ' + c:>16} {'fast rms':>9}"
    if len(ws) == 2:
        head += f" {'asymmetry':>10}"
    print(head)
    k = 0
    while True:
        t0, t1 = a.t0 + k * period, a.t0 + (k + 1) * period
        if t1 > t[-1] + 1e-9 * period:
            break
        i0 = min(range(len(t)), key=lambda i: abs(t[i] - t0))
        i1 = min(range(len(t)), key=lambda i: abs(t[i] - t1))
        if abs(t[i0] - t0) > 1e-6 * period or abs(t[i1] - t1) > 1e-6 * period:
            fail(f"{path}: no output at t = {t0} or {t1} s")
        d = lambda c: col[c][i1] - col[c][i0]  # noqa: E731
        line = (f"{k + 1:>5} {t0:>6.2f} {t1:>6.2f} {(d(vols[0]) - d(vols[-1])) / per_pulse:>+9.2%} "
                f"{d('control_volume_mass') / col['control_volume_mass'][i0]:>+10.3%} "
                f"{d('fluid_mass') / col['fluid_mass'][i0]:>+10.3%} "
                f"{(d('control_volume_mass') / rho0 - d(vols[0]) + d(vols[-1])) / per_pulse:>+11.2%}")
        span = range(i0, i1 + 1)
        for c in ws:
            peak = max(abs(col[c][i]) for i in span)
            rms = math.sqrt(sum(fast[c][i] ** 2 for i in span) / len(span))
            line += f" {peak:>16.4e} {rms:>9.2e}"
        if len(ws) == 2:
            peak = max(max(abs(col[c][i]) for i in span) for c in ws)
            asym = max(abs(col[ws[0]][i] - col[ws[1]][i]) for i in span) / peak if peak > 0 else 0.0
            line += f" {asym:>10.2e}"
        print(line)
        k += 1
    if k == 0:
        print(f"no whole pulse yet (the file ends at t = {t[-1]} s)")


if __name__ == "__main__":
    main()
