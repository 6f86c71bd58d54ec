#!/usr/bin/env python3
"""Velocity profiles from a sphfsi probe CSV (t, x, y, u, v, p), one curve per output time.

Usage: plot_profiles.py PROBE_CSV [OUT_PNG]
Without matplotlib it prints the profiles as a table instead.
"""
import csv
import sys
from collections import defaultdict


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    rows = defaultdict(list)
    with open(sys.argv[1]) as f:
        for r in csv.DictReader(f):
            rows[float(r["t"])].append((float(r["y"]), float(r["u"])))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        for t, prof in sorted(rows.items()):
            print(f"t = {t:.6g} s: " + " ".join(f"{u:.4g}" for _, u in prof))
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    for t, prof in sorted(rows.items()):
        ys, us = zip(*prof)
        ax.plot(us, ys, label=f"t = {t:.3g} s")
    ax.set_xlabel("u (m/s)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=6)
    out = sys.argv[2] if len(sys.argv) > 2 else sys.argv[1].rsplit(".", 1)[0] + ".png"
    fig.savefig(out, dpi=150, bbox_inches="tight")
    print(out)


if __name__ == "__main__":
    main()
