#!/usr/bin/env python3
"""Plot the error history of `sphfsi compare` (compare_history.csv) per solver as PNG.

Usage: python3 tools/plot_compare.py COMPARE_DIR
Needs matplotlib; if it is missing, the script installs it into tools/.venv
(python3 -m venv, pip install matplotlib) and re-runs itself there.
"""
import csv
import os
import subprocess
import sys


def ensure_matplotlib():
    try:
        import matplotlib  # noqa: F401
        return
    except ImportError:
        pass
    venv = os.path.join(os.path.dirname(os.path.abspath(__file__)), ".venv")
    py = os.path.join(venv, "bin", "python3")
    if os.path.abspath(sys.executable) == os.path.abspath(py):
        sys.exit("matplotlib could not be installed into " + venv)
    if not os.path.exists(py):
        subprocess.check_call([sys.executable, "-m", "venv", venv])
        subprocess.check_call([py, "-m", "pip", "install", "-q", "matplotlib"])
    os.execv(py, [py] + sys.argv)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    ensure_matplotlib()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = sys.argv[1]
    series = {}
    path = os.path.join(d, "compare_history.csv")
    with open(path) as f:
        for r in csv.DictReader(f):
            if "solver" not in r:
                sys.exit(f"{path}: expected a column 'solver' (older outputs numbered the solvers in 'solver_index'; re-run sphfsi compare)")
            series.setdefault(r["solver"], []).append((float(r["t"]), float(r["error"]), float(r["divergence_error"])))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for name, pts in series.items():
        t, e, dv = zip(*pts)
        a1.plot(t, e, marker="o", ms=3, label=name)
        a2.semilogy(t, [max(x, 1e-16) for x in dv], marker="o", ms=3, label=name)
    a1.set_xlabel("t (s)")
    a1.set_ylabel("error (relative)")
    a1.set_title("error against the analytic solution")
    a2.set_xlabel("t (s)")
    a2.set_ylabel("max |rho/rho0 - 1|")
    a2.set_title("divergence error")
    a1.legend()
    out = os.path.join(d, "compare_errors.png")
    fig.savefig(out, dpi=120, bbox_inches="tight")
    print(out)


if __name__ == "__main__":
    main()
