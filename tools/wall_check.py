#!/usr/bin/env python3
"""Wall checks of a channel run with two flexible walls (cases/pulsatile_channel*.toml).

Usage: wall_check.py RUN_DIR [--csv FILE]
For every frame of RUN_DIR/particles.pvd it prints and writes (default RUN_DIR/wall_check.csv):
- the mid-span displacement of the fluid-facing surface of the bottom and top walls (w > 0 outward),
  and their mirror asymmetry |w_top - w_bottom| / max(|w|) of that frame (large where w passes
  through zero; tools/pulse_balance.py gives it over the pulse's peak instead);
- the beam estimate: the clamped-clamped plate E' I w'''' = q(x) (plane strain, E' = 2G/(1 - nu),
  I = t^3/12, w = w' = 0 at the clamps), solved by finite differences under the load q(x) that the
  run computes: the mean pressure of the fluid particles within one fluid spacing of each wall's surface,
  in bins one fluid spacing wide, averaged over the two walls (the outer face is at P = 0);
- the fluid particles beyond a wall: centres past the wall's first particle layer (interpolated in x);
- the area (m² per unit depth) the walls' outward motion adds to the channel, over the span (CSV only).
The run itself writes the channel's diagnostics per output time (RUN_DIR/channel.csv: section rates
and volumes, masses, mid-span displacements, fluid speed, pressure drop); tools/pulse_balance.py
reduces them per pulse.
Material, span and thickness come from RUN_DIR/case.toml (the two [[solid]] blocks and their clamps).
The beam estimate is quasi-static: it holds when the wall's lowest mode is fast against the load's change.
Needs the same Python packages as plot_velocity.py (it installs them the same way).
"""
import argparse
import os
import sys
import tomllib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import plot_velocity as pv  # noqa: E402  (ensure_deps, read_pvd, fail)


def fail(msg):
    sys.exit("wall_check: " + msg)


def read_frame(path):
    fr = pv.read_vtu(path, ("pressure", "displacement"))
    fr["disp"] = fr.pop("displacement")[:, :2].astype(float)
    return fr


def geometry(case_path):
    try:
        with open(case_path, "rb") as f:
            case = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        fail(f"{case_path}: {e}")
    solids = case.get("solid", [])
    if len(solids) != 2:
        fail(f"{case_path}: expected two [[solid]] walls, found {len(solids)}")
    s = solids[0]
    mat = case["materials"][s["material"]]
    g, k = float(mat["shear_modulus"]), float(mat["bulk_modulus"])
    nu = (3 * k - 2 * g) / (2 * (3 * k + g))
    clamps = sorted(s.get("clamp", []), key=lambda c: c[0])
    if len(clamps) != 2:
        fail(f"{case_path}: solid '{s.get('name')}': expected a clamp at each end")
    x0, x1 = clamps[0][1], clamps[1][0]
    t = s["y"][1] - s["y"][0]
    dxf = float(case["particles"]["dx"])
    return {"G": g, "nu": nu, "x0": x0, "x1": x1, "t": t, "dxf": dxf,
            "E": 2 * g / (1 - nu), "I": t ** 3 / 12}


def beam_midspan(np, geo, xq, q):
    """w at mid-span of the clamped-clamped plate under q(x) (FD, w = w' = 0 at both ends)."""
    n = 400
    L = geo["x1"] - geo["x0"]
    h = L / n
    xs = geo["x0"] + h * np.arange(n + 1)
    load = np.interp(xs, xq, q)
    # Unknowns w_1..w_{n-1}; ghost nodes from w' = 0: w_{-1} = w_1, w_{n+1} = w_{n-1}.
    m = n - 1
    a = np.zeros((m, m))
    for i in range(m):
        for off, c in ((-2, 1), (-1, -4), (0, 6), (1, -4), (2, 1)):
            j = i + off
            if j == -2:  # w_{-1} = w_1
                a[i, 0] += c
            elif j == -1:  # w_0 = 0
                pass
            elif j == m:  # w_n = 0
                pass
            elif j == m + 1:  # w_{n+1} = w_{n-1}
                a[i, m - 1] += c
            else:
                a[i, j] += c
    w = np.linalg.solve(a, load[1:n] * h ** 4 / (geo["E"] * geo["I"]))
    return float(np.interp(0.5 * (geo["x0"] + geo["x1"]), xs[1:n], w))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run_dir")
    ap.add_argument("--csv", help="output CSV (default RUN_DIR/wall_check.csv)")
    a = ap.parse_args()
    frames = pv.read_pvd(a.run_dir)
    geo = geometry(os.path.join(a.run_dir, "case.toml"))
    pv.ensure_deps()
    import numpy as np

    pv.np = np  # plot_velocity's reader uses its module's numpy

    xm = 0.5 * (geo["x0"] + geo["x1"])
    edges = np.arange(geo["x0"], geo["x1"] + 0.5 * geo["dxf"], geo["dxf"])
    rows = []
    print(f"walls: span [{geo['x0']}, {geo['x1']}] m, t = {geo['t']} m, G = {geo['G']:g} Pa, nu = {geo['nu']:.3f}, "
          f"E' = {geo['E']:.4g} Pa")
    print("      t      w_bottom         w_top  asymmetry    beam (q)      ratio   q_mid (Pa)  crossed")
    for t, path in frames:
        fr = read_frame(path)
        xy, kind, p = fr["xy"], fr["kind"], fr["pressure"]
        ref = xy - fr["disp"]
        solid = kind == 2
        fluid = np.isin(kind, [0, 3, 4])
        inner_y = np.min(np.abs(ref[solid, 1]))
        w, surf, stored = {}, {}, 0.0
        for side, sgn in (("bottom", -1.0), ("top", 1.0)):
            layer = solid & (np.abs(ref[:, 1] - sgn * inner_y) < 1e-9)
            order = np.argsort(xy[layer, 0])
            sx, sy = xy[layer, 0][order], xy[layer, 1][order]
            surf[side] = (sx, sy, sgn)
            j = np.argmin(np.abs(ref[layer, 0] - xm))
            w[side] = sgn * fr["disp"][layer][j, 1]
            # Area the wall's outward motion adds to the channel (trapezoids over the layer).
            wx = sgn * fr["disp"][layer][order, 1]
            stored += float(np.sum(0.5 * (wx[1:] + wx[:-1]) * np.diff(ref[layer, 0][order])))
        # Load: fluid within one spacing of each wall's first layer, binned in x over the span.
        loads = []
        crossed = 0
        for side, (sx, sy, sgn) in surf.items():
            yw = np.interp(xy[fluid, 0], sx, sy)
            gap = sgn * (yw - xy[fluid, 1])  # > 0 inside the channel
            inside_span = (xy[fluid, 0] >= sx[0]) & (xy[fluid, 0] <= sx[-1])
            crossed += int(np.sum(inside_span & (gap <= 0)))
            near = inside_span & (gap > 0) & (gap < 0.25 * geo["dxf"] + geo["dxf"])
            xb, pb = xy[fluid, 0][near], p[fluid][near]
            idx = np.digitize(xb, edges) - 1
            q = np.array([pb[idx == k].mean() if np.any(idx == k) else np.nan for k in range(len(edges) - 1)])
            loads.append(q)
        both = np.array(loads)
        counts = np.isfinite(both).sum(axis=0)
        q = np.where(counts > 0, np.nansum(both, axis=0) / np.maximum(counts, 1), np.nan)
        xc = 0.5 * (edges[:-1] + edges[1:])
        ok = np.isfinite(q)
        wb = beam_midspan(np, geo, xc[ok], q[ok]) if ok.sum() > 2 else float("nan")
        wmax = max(abs(w["bottom"]), abs(w["top"]))
        asym = abs(w["top"] - w["bottom"]) / wmax if wmax > 0 else 0.0
        wmean = 0.5 * (w["top"] + w["bottom"])
        ratio = wmean / wb if wb != 0 else float("nan")
        qmid = float(np.interp(xm, xc[ok], q[ok])) if ok.any() else float("nan")
        vf = fr["vel"][fluid]
        vmax = float(np.sqrt((vf ** 2).sum(axis=1)).max()) if fluid.any() else 0.0
        rows.append((t, w["bottom"], w["top"], asym, wb, ratio, qmid, crossed, stored, vmax))
        print(f"{t:7.3f}  {w['bottom']:12.4e}  {w['top']:12.4e}  {asym:9.2e}  {wb:10.3e}  {ratio:9.3f}  "
              f"{qmid:11.4g}  {crossed:7d}")
    out = a.csv or os.path.join(a.run_dir, "wall_check.csv")
    with open(out, "w") as f:
        f.write("t,w_bottom,w_top,asymmetry,w_beam,ratio,q_mid,fluid_beyond_wall,stored_area,max_fluid_speed\n")
        for r in rows:
            f.write(",".join(f"{v:.6e}" if isinstance(v, float) else str(v) for v in r) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
