#!/usr/bin/env python3
"""Velocity vector plots and staggered u(y) profiles from a sphfsi run folder (particles.pvd).

Usage: plot_velocity.py RUN_DIR [--times T1,T2,...] [--stations N | --x X1,X2,...]
                        [--out DIR] [--kind fluid|solid|wall|all]
For each time (nearest frame of the .pvd; default four frames evenly spread over the series)
it writes vectors_t{t:.4f}.png (quiver coloured by speed, rigid walls light and elastic solids dark grey dots) and
profiles_t{t:.4f}.png (u(y) at stations x_k drawn as x = x_k + s*u, one scale s for all plotted
times), plus pulse_phases.png (2 x 4) for four times, into --out (default RUN_DIR/plots).
A profile takes the particles within half a spacing (estimated from the data) of x_k; the
default N = 5 stations are spread over the fluid's x-range, each on its nearest particle column.
Runs under ParaView's pvpython or python3; if vtk or matplotlib is missing under python3,
it installs them into tools/.venv (python3 -m venv, pip install vtk matplotlib numpy) and
re-runs itself there.
"""
import argparse
import math
import os
import shutil
import subprocess
import sys
from importlib.util import find_spec
import xml.etree.ElementTree as ET

KINDS = {"fluid": [0, 3, 4], "wall": [1], "solid": [2], "all": [0, 1, 2, 3, 4]}  # 3, 4: inlet, outlet buffers
np = None  # numpy, imported once the dependencies are there


def fail(msg):
    sys.exit("plot_velocity: " + msg)


def num_list(text):
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a comma-separated list of numbers: {text!r}")


def ensure_deps():
    try:
        import numpy, matplotlib  # noqa: F401,E401
        __import__("vtkmodules.vtkIOXML" if find_spec("vtkmodules") else "vtk")
        return
    except ImportError as e:
        missing = str(e)
    venv = os.path.join(os.path.dirname(os.path.abspath(__file__)), ".venv")
    py = os.path.join(venv, "bin", "python3")
    try:
        if os.path.abspath(sys.executable) != os.path.abspath(py):  # not in the venv yet: go there
            print(f"plot_velocity: {missing} here; re-running in {venv}", flush=True)
            if not os.path.exists(py):  # pvpython's sys.executable cannot make a venv
                exe = os.path.basename(sys.executable).startswith("python")
                print(f"plot_velocity: creating {venv}", flush=True)
                base = sys.executable if exe else shutil.which("python3")
                subprocess.check_call([base, "-m", "venv", venv])
        elif os.environ.get("PLOT_VELOCITY_INSTALLED"):
            fail(f"{missing} even after installing into {venv}; remove that folder to retry")
        else:
            print("plot_velocity: pip install vtk matplotlib numpy (vtk ~100 MB, once)", flush=True)
            subprocess.check_call([py, "-m", "pip", "install", "-q", "vtk", "matplotlib", "numpy"])
            os.environ["PLOT_VELOCITY_INSTALLED"] = "1"
    except (OSError, subprocess.CalledProcessError) as e:
        fail(f"could not set up {venv}: {e}")
    os.execv(py, [py] + sys.argv)


def read_pvd(run):
    pvd = os.path.join(run, "particles.pvd")
    if not os.path.isdir(run):
        fail(f"no such run folder: {run}")
    if not os.path.isfile(pvd):
        fail(f"{run} has no particles.pvd (not a sphfsi run folder?)")
    try:
        root = ET.parse(pvd).getroot()
    except (ET.ParseError, OSError) as e:
        fail(f"{pvd}: unreadable: {e}")
    frames = {}  # time -> file; a later entry with the same time wins
    for ds in root.iter("DataSet"):
        try:
            frames[float(ds.get("timestep"))] = os.path.join(run, ds.get("file"))
        except (TypeError, ValueError):
            fail(f"{pvd}: a DataSet without a valid timestep or file")
    if not frames:
        fail(f"{pvd} lists no frames")
    return sorted(frames.items())


def pick_frames(frames, times):
    if times is None:  # four frames evenly spread, first and last included
        n = len(frames)
        return [frames[i] for i in sorted({round(i * (n - 1) / 3) for i in range(4)})]
    t0, t1 = frames[0][0], frames[-1][0]
    tol = 1e-6 * (t1 - t0) + 1e-12
    chosen = []
    for t in times:
        if not t0 - tol <= t <= t1 + tol:
            fail(f"t = {t:g} s is outside the series [{t0:g}, {t1:g}] s")
        f = min(frames, key=lambda fr: abs(fr[0] - t))
        if f in chosen:
            print(f"plot_velocity: t = {t:g} s gives the frame t = {f[0]:g} s again; skipped")
        else:
            chosen.append(f)
    return chosen


def read_vtu(path, extra=()):
    """Points (xy), velocity (vel), kind, and the point arrays named in `extra` (as numpy arrays)."""
    try:
        from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
        from vtkmodules.util.numpy_support import vtk_to_numpy
    except ImportError:
        from vtk import vtkXMLUnstructuredGridReader
        from vtk.util.numpy_support import vtk_to_numpy
    if not os.path.isfile(path):
        fail(f"frame file missing: {path}")
    r = vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    g = r.GetOutput()
    if g is None or g.GetPoints() is None:
        fail(f"{path}: no points (unreadable .vtu?)")
    names = ("velocity", "kind") + tuple(extra)
    arrays = {n: g.GetPointData().GetArray(n) for n in names}
    missing = [n for n, a in arrays.items() if a is None]
    if missing:
        fail(f"{path}: point array(s) {', '.join(repr(n) for n in missing)} missing")
    out = {"xy": np.asarray(vtk_to_numpy(g.GetPoints().GetData())[:, :2], float),
           "vel": np.asarray(vtk_to_numpy(arrays["velocity"])[:, :2], float),
           "kind": vtk_to_numpy(arrays["kind"])}
    for n in extra:
        out[n] = vtk_to_numpy(arrays[n])
    return out


def spacing(xy):
    """Median nearest-neighbour distance over a sample of the particles."""
    sample, nn = xy[:: max(1, len(xy) // 300)], []
    for i in range(0, len(sample), 50):
        d2 = ((sample[i:i + 50, None, :] - xy[None, :, :]) ** 2).sum(-1)
        d2[d2 == 0] = np.inf
        nn.append(np.sqrt(d2.min(1)))
    return float(np.median(np.concatenate(nn)))


def station_profiles(fr, sel, stations, dx):
    out = []
    for xk in stations:
        m = sel & (abs(fr["xy"][:, 0] - xk) <= 0.5 * dx)
        o = fr["xy"][m, 1].argsort()
        out.append((xk, fr["xy"][m, 1][o], fr["vel"][m, 0][o]))
    return out


def draw_vectors(ax, fig, a, j):
    (t, fr), sel = a.data[j], a.sels[j]
    ax.scatter(*fr["xy"][(fr["kind"] == 1) & ~sel].T, s=3, c="0.6", lw=0)  # rigid walls
    ax.scatter(*fr["xy"][(fr["kind"] == 2) & ~sel].T, s=2, c="0.35", lw=0)  # elastic solids
    step = max(1, int(sel.sum()) // 4000)  # thin very large sets to ~4000 arrows
    xy, v = fr["xy"][sel][::step], fr["vel"][sel][::step]
    sp = np.hypot(v[:, 0], v[:, 1])
    if sp.max() > 0:  # the longest arrow ~1.2 particle spacings
        q = ax.quiver(*xy.T, *v.T, sp, cmap="viridis", pivot="mid", angles="xy",
                      scale_units="xy", scale=sp.max() / (1.2 * a.dx * math.sqrt(step)))
        q.set_clim(0, sp.max())
        fig.colorbar(q, ax=ax, label="speed (m/s)", shrink=0.8)
    else:
        ax.scatter(*xy.T, s=3, c="C0", lw=0)
        ax.text(0.5, 0.5, "all velocities zero", transform=ax.transAxes, ha="center")
    ax.set_aspect("equal")
    ax.set(xlabel="x (m)", ylabel="y (m)", title=f"{a.kind} velocity, t = {t:.4g} s")


def draw_profiles(ax, fig, a, j):
    t, fr = a.data[j]
    ax.scatter(*fr["xy"][fr["kind"] == 1].T, s=2, c="0.8", lw=0)
    ax.scatter(*fr["xy"][fr["kind"] == 2].T, s=1, c="0.55", lw=0)
    for xk, y, u in a.profs[j]:
        ax.axvline(xk, color="0.5", lw=0.8)
        ax.plot(xk + a.scale * u, y, "-o", ms=2, lw=1.2, color="C0")
    ax.set(xlabel="x (m)", ylabel="y (m)",
           title=f"u(y), t = {t:.4g} s\n0.8 x station gap = {a.umax:.3g} m/s")
    ax.set_xlim(a.stations[0] - a.gap, a.stations[-1] + a.gap)


def main():
    global np
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--times", type=num_list, help="comma-separated times (s); nearest frames")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--stations", type=int, default=5, help="number of stations (default 5)")
    g.add_argument("--x", type=num_list, help="comma-separated station positions (m)")
    ap.add_argument("--out", help="output folder (default RUN_DIR/plots)")
    ap.add_argument("--kind", choices=sorted(KINDS), default="fluid")
    a = ap.parse_args()
    if a.stations < 1 or (a.x is not None and not a.x):
        fail("need at least one station")
    chosen = pick_frames(read_pvd(a.run_dir), a.times)  # user errors before any install
    ensure_deps()
    import numpy as np
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a.data = data = [(t, read_vtu(p)) for t, p in chosen]
    a.sels = [np.isin(fr["kind"], KINDS[a.kind]) for _, fr in data]
    if not any(m.any() for m in a.sels):
        fail(f"no {a.kind} particles in the chosen frames")
    xy0 = next(fr["xy"][m] for (_, fr), m in zip(data, a.sels) if m.any())
    a.dx = dx = spacing(xy0)
    xs = xy0[:, 0]
    x0, x1 = xs.min(), xs.max()  # default stations: evenly spread, moved onto the nearest column
    targets = a.x or [x0 + (k + 0.5) * (x1 - x0) / a.stations for k in range(a.stations)]
    a.stations = sorted(a.x) if a.x else [float(xs[abs(xs - xk).argmin()]) for xk in targets]
    a.gap = min(np.diff(a.stations)) if len(a.stations) > 1 else max(x1 - x0, dx) / 2
    a.profs = [station_profiles(fr, m, a.stations, dx) for (_, fr), m in zip(data, a.sels)]
    for xk, y, _ in a.profs[0]:
        if len(y) == 0:
            print(f"plot_velocity: no {a.kind} particle within {dx / 2:.3g} m of x = {xk:.6g} m")
    a.umax = max((abs(u).max() for p in a.profs for _, _, u in p if len(u)), default=0.0)
    a.scale = 0.8 * a.gap / a.umax if a.umax > 0 else 0.0  # the common s of x = x_k + s*u
    hw = min(max((np.ptp(xy0[:, 1]) + 6 * dx) / (x1 - x0 + 6 * dx), 0.5), 2.0)  # height / width
    out = a.out or os.path.join(a.run_dir, "plots")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        fail(f"cannot make the output folder: {e}")
    if len({f"{t:.4f}" for t, _ in data}) < len(data):
        print("plot_velocity: frames closer than 1e-4 s share a file name; the later one wins")
    written = []
    for j, (t, _) in enumerate(data):
        for name, draw in (("vectors", draw_vectors), ("profiles", draw_profiles)):
            fig, ax = plt.subplots(figsize=(6, 5 * hw + 1))
            draw(ax, fig, a, j)
            written.append(os.path.join(out, f"{name}_t{t:.4f}.png"))
            fig.savefig(written[-1], dpi=130, bbox_inches="tight")
            plt.close(fig)
    if len(data) == 4:
        fig, axs = plt.subplots(2, 4, figsize=(20, 8 * hw + 2), constrained_layout=True)
        for j in range(4):
            draw_vectors(axs[0, j], fig, a, j)
            draw_profiles(axs[1, j], fig, a, j)
        written.append(os.path.join(out, "pulse_phases.png"))
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
    print("\n".join(written))


if __name__ == "__main__":
    main()
