#!/usr/bin/env python3
"""Growth or decay of a wall's fast mode, from a run's tracer CSV.

    tools/wall_mode.py RUN/tracer_top_midspan.csv [--from T] [--window 0.05]

The fast part of the tracer's velocity normal to the wall (column `v`, or
`--column`) is v less its centred moving average over one mode period (the
period is found from the zero crossings of v less its moving average over
`--slow` seconds, or given by `--period`). Its rms is taken over consecutive windows of
`--window` seconds; a least-squares line through log(rms) against the windows'
mid-times gives the growth per mode period, exp(slope · period) − 1 (negative:
the mode decays).

The tracers are sampled at the case's `[output] every`: it must resolve the
mode (the seed case's 57 Hz wall mode needs every ≤ 2 ms; 1 ms is used in the
closing notes of issue 7).
"""

import argparse
import csv
import math
import sys


def fail(msg):
    print(f"wall_mode.py: {msg}", file=sys.stderr)
    sys.exit(2)


def read(path, column, t_from):
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    if not rows or column not in rows[0] or "t" not in rows[0]:
        fail(f"{path}: expected a tracer CSV with columns `t` and `{column}`")
    t, v = [], []
    for k, r in enumerate(rows, start=2):
        try:
            tk, vk = float(r["t"]), float(r[column])
        except ValueError:
            fail(f"{path}, line {k}: `t` and `{column}` must be numbers")
        if tk >= t_from:
            t.append(tk)
            v.append(vk)
    return t, v


def zero_crossing_period(t, x):
    """Mean period from upward zero crossings (linear interpolation)."""
    ups = []
    for i in range(1, len(x)):
        if x[i - 1] < 0.0 <= x[i]:
            ups.append(t[i - 1] + (t[i] - t[i - 1]) * (-x[i - 1]) / (x[i] - x[i - 1]))
    if len(ups) < 3:
        return None
    return (ups[-1] - ups[0]) / (len(ups) - 1)


def moving_average(x, half):
    n = len(x)
    prefix = [0.0]
    for v in x:
        prefix.append(prefix[-1] + v)
    out = []
    for i in range(n):
        lo, hi = max(0, i - half), min(n, i + half + 1)
        out.append((prefix[hi] - prefix[lo]) / (hi - lo))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("tracer", help="a run's tracer CSV (tracer_NAME.csv)")
    ap.add_argument("--column", default="v", help="the velocity column (default v)")
    ap.add_argument("--from", dest="t_from", type=float, default=0.0, help="start of the record (s)")
    ap.add_argument("--window", type=float, default=0.05, help="rms window (s, default 0.05)")
    ap.add_argument("--period", type=float, help="the mode's period (s; default: from zero crossings)")
    ap.add_argument("--slow", type=float, default=0.05, help="window that removes the slow motion before the zero crossings (s)")
    a = ap.parse_args()
    t, v = read(a.tracer, a.column, a.t_from)
    if len(t) < 8:
        fail(f"{a.tracer}: {len(t)} samples from t = {a.t_from} s; need at least 8")
    dt = (t[-1] - t[0]) / (len(t) - 1)
    coarse = moving_average(v, max(1, round(0.5 * a.slow / dt)))
    period = a.period or zero_crossing_period(t, [x - s for x, s in zip(v, coarse)])
    if period is None or not period > 2.0 * dt:
        fail(f"{a.tracer}: no mode resolved by samples {dt:.3g} s apart (give --period, or output more often)")
    half = max(1, round(0.5 * period / dt))
    slow = moving_average(v, half)
    fast = [x - s for x, s in zip(v, slow)]
    # Leave out the ends, where the centred average is one-sided.
    t, fast = t[half:-half], fast[half:-half]
    per = max(2, round(a.window / dt))
    mids, rms = [], []
    for i in range(0, len(t) - per + 1, per):
        seg = fast[i : i + per]
        mids.append(0.5 * (t[i] + t[i + per - 1]))
        rms.append(math.sqrt(sum(x * x for x in seg) / len(seg)))
    if len(rms) < 2 or min(rms) <= 0.0:
        fail(f"{a.tracer}: fewer than two windows of {a.window} s with motion")
    ly = [math.log(r) for r in rms]
    mt, ml = sum(mids) / len(mids), sum(ly) / len(ly)
    slope = sum((x - mt) * (y - ml) for x, y in zip(mids, ly)) / sum((x - mt) ** 2 for x in mids)
    growth = math.exp(slope * period) - 1.0
    print(f"{a.tracer}: {len(v)} samples, dt {dt:.3g} s; mode period {period * 1e3:.2f} ms ({1 / period:.1f} Hz)")
    for m, r in zip(mids, rms):
        print(f"  t = {m:.4f} s  fast rms {r:.4e}")
    print(f"fast rms {rms[0]:.4e} -> {rms[-1]:.4e}; growth per period {100 * growth:+.2f} % (fit over {len(rms)} windows)")


if __name__ == "__main__":
    main()
