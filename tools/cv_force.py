#!/usr/bin/env python3
"""The force on a body from a momentum balance over a box around it, frame by frame.

Usage:
    python3 tools/cv_force.py RUN --box X0,X1,Y0,Y1 [--box ...] [--t-start T] [--t-end T]
                              [--spacing DS] [--fit-radius R] [--rho RHO --mu MU]
    python3 tools/cv_force.py --forces RUN/forces.csv [--t-start T] [--t-end T]

A third estimator of the force on a body, beside the two of forces.csv (the pair sum of seed
eq. 25's pressure term and the surface integral -∮ P n ds over the body's particles): the
integral form of the momentum equation over the fluid between the body and a rectangle Γ
around it (outward normal n on Γ),

    F = ∮_Γ (-P n + τ·n - ρ u (u·n)) ds - d/dt ∫_CV ρ u dV,    τ = μ (∇u + ∇uᵀ),

which holds for any Γ in the fluid that encloses the body and nothing else. Its inputs are the
flow away from the body, so it tests the flow and the body-force estimators separately: if the
box's F agrees with the reference and the body's does not, the estimators are off; if they
agree with each other, the flow is. A uniform pressure level drops out (∮ n ds = 0).

On Γ, at midpoints of segments of length DS (default dx/2), u, v and P and their gradients are
the weighted linear least-squares fit (Wendland C2 weight, radius R, default 2.5 dx) of the
fluid particles around the point. The body force ∫ ρ g dV is the sum of m g(t) over the fluid
particles inside the box (m = ρ dx², the lattice mass; g from the case's [body_force]). The
time derivative is that of the box's momentum M = Σ m u: its mean over the window is
(M(t_end) - M(t_start)) / (t_end - t_start), set against the arithmetic mean of the frames' Γ
integrals (frames at equal spacing). A single frame's integral is not the force where the box's
momentum changes: in the Turek–Hron channel the drag of one frame swings by ±80 N/m with the
channel's own acceleration, so only the window's lift is usable from frames 0.1 s apart.

RUN is an output folder of `sphfsi run` (particles.pvd, vtk/*.vtu, case.toml, forces.csv); ρ,
μ and dx are read from its case.toml (the first [[fluid]] block's material) unless given. For
each frame it prints F_x and F_y with their pressure, viscous and momentum-flux parts, and the
forces.csv row nearest in time (surface integral + viscous, pair sum + viscous) summed over
its bodies; then the window means.

With --forces, the same balance from the run itself: a `[[force]]` block with `box_x, box_y`
writes it to forces.csv after every row (`control_volume.rs`: B = NAME_b?_box, M = NAME_p?_box,
on Γ's midpoints every dx/2 with the kernel's own weights). For each body, the time means
(trapezoidal, over the rows' times) of the three estimators over the window: surface integral +
viscous, pair sum + viscous, and mean(B) - (M(t1) - M(t0))/(t1 - t0). Standard library only.
"""
import argparse
import base64
import csv
import math
import os
import re
import struct
import sys
import tomllib


def fail(msg):
    sys.exit("cv_force: " + msg)


FORMATS = {"Float64": "d", "Float32": "f", "Int32": "i", "UInt8": "B", "Int64": "q",
           "UInt32": "I", "UInt64": "Q", "Int8": "b"}


def read_vtu(path, names):
    """Inline-binary (base64) DataArrays of an UnstructuredGrid file, by name."""
    try:
        text = open(path).read()
    except OSError as e:
        fail(f"{path}: {e.strerror}")
    out = {}
    for m in re.finditer(r"<DataArray([^>]*)>([^<]*)</DataArray>", text):
        attrs = dict(re.findall(r'(\w+)="([^"]*)"', m.group(1)))
        name = attrs.get("Name")
        if name not in names:
            continue
        if attrs.get("format") != "binary":
            fail(f"{path}: DataArray {name}: expected format=\"binary\"")
        raw = base64.b64decode(m.group(2).strip())
        nbytes = struct.unpack("<Q", raw[:8])[0]
        fmt = FORMATS[attrs["type"]]
        vals = struct.unpack("<%d%s" % (nbytes // struct.calcsize(fmt), fmt), raw[8:8 + nbytes])
        nc = int(attrs.get("NumberOfComponents", "1"))
        out[name] = vals if nc == 1 else [vals[i * nc:(i + 1) * nc] for i in range(len(vals) // nc)]
    missing = [n for n in names if n not in out]
    if missing:
        fail(f"{path}: no DataArray named {', '.join(missing)}")
    return out


def frames(run):
    pvd = os.path.join(run, "particles.pvd")
    try:
        text = open(pvd).read()
    except OSError as e:
        fail(f"{pvd}: {e.strerror}")
    out = []
    for m in re.finditer(r"<DataSet([^>]*)/>", text):
        attrs = dict(re.findall(r'(\w+)="([^"]*)"', m.group(1)))
        out.append((float(attrs["timestep"]), os.path.join(run, attrs["file"])))
    if not out:
        fail(f"{pvd}: no DataSet entries")
    return out


def signal(v, path, key):
    """g(t) of a [body_force] component: a number or {a, b, period, ramp} (physics/body_force.rs)."""
    if isinstance(v, (int, float)):
        return lambda t: float(v)
    if not isinstance(v, dict):
        fail(f"{path}: [body_force] {key}: expected a number or a table {{a, b, period, ramp}}")
    a, b = float(v.get("a", 0.0)), float(v.get("b", 0.0))
    period, ramp = float(v.get("period", 1.0)), float(v.get("ramp", 0.0))

    def at(t):
        g = a + (b * math.sin(2 * math.pi * t / period) if b else 0.0)
        return g * (0.5 * (1 - math.cos(math.pi * t / ramp)) if 0 < t < ramp else 1.0)
    return at


def case_constants(run):
    path = os.path.join(run, "case.toml")
    try:
        with open(path, "rb") as f:
            case = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        fail(f"{path}: {e}")
    try:
        dx = float(case["particles"]["dx"])
        mat = case["materials"][case["fluid"][0]["material"]]
        rho, mu = float(mat["density"]), float(mat["viscosity"])
    except (KeyError, IndexError, TypeError):
        fail(f"{path}: expected [particles] dx, a [[fluid]] block with a material, and that "
             "material's density and viscosity under [materials]")
    bf = case.get("body_force", {})
    g = (signal(bf.get("x", 0.0), path, "x"), signal(bf.get("y", 0.0), path, "y"))
    return dx, rho, mu, g


class Grid:
    """Fluid particles binned in square cells of the fit radius."""

    def __init__(self, pts, r):
        self.r = r
        self.cells = {}
        for i, (x, y) in enumerate(pts):
            self.cells.setdefault((math.floor(x / r), math.floor(y / r)), []).append(i)

    def near(self, x, y):
        cx, cy = math.floor(x / self.r), math.floor(y / self.r)
        for ix in (cx - 1, cx, cx + 1):
            for iy in (cy - 1, cy, cy + 1):
                yield from self.cells.get((ix, iy), ())


def fit(grid, pts, fields, x0, y0):
    """Weighted linear least squares f ≈ a + b (x - x0) + c (y - y0) for each field."""
    r = grid.r
    s = [[0.0] * 3 for _ in range(3)]
    rhs = [[0.0] * 3 for _ in fields]
    count = 0
    for i in grid.near(x0, y0):
        dx, dy = pts[i][0] - x0, pts[i][1] - y0
        q = math.hypot(dx, dy) / r
        if q >= 1.0:
            continue
        w = (1.0 - q) ** 4 * (1.0 + 4.0 * q)  # Wendland C2 (2D), unnormalised
        basis = (1.0, dx, dy)
        for a in range(3):
            for b in range(3):
                s[a][b] += w * basis[a] * basis[b]
        for k, f in enumerate(fields):
            for a in range(3):
                rhs[k][a] += w * basis[a] * f[i]
        count += 1
    if count < 6:
        fail(f"the fit at ({x0:.4f}, {y0:.4f}) m has {count} fluid particles: is the box in the fluid?")
    return [solve3(s, b) for b in rhs]


def solve3(a, b):
    scale = max(abs(a[i][i]) for i in range(3)) or 1.0
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(3):
        p = max(range(c, 3), key=lambda r: abs(m[r][c]))
        m[c], m[p] = m[p], m[c]
        if abs(m[c][c]) <= 1e-9 * scale:
            fail("a singular fit: the particles around a contour point are collinear")
        for r in range(3):
            if r != c:
                f = m[r][c] / m[c][c]
                for k in range(c, 4):
                    m[r][k] -= f * m[c][k]
    return [m[i][3] / m[i][i] for i in range(3)]


def contour(box, ds):
    """Midpoints, outward normals and lengths of Γ's segments, counter-clockwise."""
    x0, x1, y0, y1 = box
    out = []
    for (ax, ay), (bx, by), n in (((x0, y0), (x1, y0), (0.0, -1.0)), ((x1, y0), (x1, y1), (1.0, 0.0)),
                                  ((x1, y1), (x0, y1), (0.0, 1.0)), ((x0, y1), (x0, y0), (-1.0, 0.0))):
        length = math.hypot(bx - ax, by - ay)
        k = max(1, round(length / ds))
        for j in range(k):
            s = (j + 0.5) / k
            out.append((ax + s * (bx - ax), ay + s * (by - ay), n, length / k))
    return out


def box_force(grid, pts, u, v, p, box, ds, rho, mu):
    parts = {"pressure": [0.0, 0.0], "viscous": [0.0, 0.0], "flux": [0.0, 0.0]}
    for x, y, (nx, ny), l in contour(box, ds):
        (u0, ux, uy), (v0, vx, vy), (p0, _, _) = fit(grid, pts, (u, v, p), x, y)
        txx, txy, tyy = 2.0 * mu * ux, mu * (uy + vx), 2.0 * mu * vy
        un = u0 * nx + v0 * ny
        parts["pressure"][0] -= p0 * nx * l
        parts["pressure"][1] -= p0 * ny * l
        parts["viscous"][0] += (txx * nx + txy * ny) * l
        parts["viscous"][1] += (txy * nx + tyy * ny) * l
        parts["flux"][0] -= rho * u0 * un * l
        parts["flux"][1] -= rho * v0 * un * l
    return parts


def box_momentum(pts, u, v, box, mass):
    """(Σ m u, Σ m v, the mass) over the fluid particles inside the box."""
    x0, x1, y0, y1 = box
    mx = my = mt = 0.0
    for i, (x, y) in enumerate(pts):
        if x0 <= x <= x1 and y0 <= y <= y1:
            mx += mass * u[i]
            my += mass * v[i]
            mt += mass
    return mx, my, mt


def body_forces(run):
    """forces.csv's estimators summed over its bodies, per row; None without one."""
    path = os.path.join(run, "forces.csv")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return None
    bodies = sorted({k[:-len("_fx_surface_pressure")] for k in rows[0] if k.endswith("_fx_surface_pressure")}) if rows else []
    if not bodies:
        return None
    out = []
    for r in rows:
        def total(kind, axis):
            return sum(float(r[f"{b}_f{axis}_{kind}"]) + float(r[f"{b}_f{axis}_viscous"]) for b in bodies)
        out.append((float(r["t"]), total("surface_pressure", "x"), total("surface_pressure", "y"),
                    total("pressure", "x"), total("pressure", "y")))
    return out


def nearest(rows, t):
    if rows is None:
        return (t, math.nan, math.nan, math.nan, math.nan)
    return min(rows, key=lambda r: abs(r[0] - t))


def time_mean(ts, vs):
    if len(ts) < 2 or ts[-1] <= ts[0]:
        fail("fewer than two rows at distinct times in the window")
    area = sum(0.5 * (vs[i] + vs[i + 1]) * (ts[i + 1] - ts[i]) for i in range(len(ts) - 1))
    return area / (ts[-1] - ts[0])


def forces_means(path, t0, t1):
    try:
        with open(path, newline="") as f:
            rows = [r for r in csv.DictReader(f) if t0 - 1e-9 <= float(r["t"]) <= t1 + 1e-9]
    except (OSError, KeyError) as e:
        fail(f"{path}: {e}")
    if len(rows) < 2:
        fail(f"{path}: fewer than two rows in [{t0}, {t1}] s")
    ts = [float(r["t"]) for r in rows]
    bodies = sorted({k[:-len("_fx_viscous")] for k in rows[0] if k.endswith("_fx_viscous")})
    print(f"# {path}: {len(rows)} rows over {ts[0]:.6g}-{ts[-1]:.6g} s, time means (N/m)")
    print("body,axis,surface+viscous,pairs+viscous,box")
    for b in bodies:
        for ax in "xy":
            col = lambda k: [float(r[k]) for r in rows]
            vis = col(f"{b}_f{ax}_viscous")
            surf = time_mean(ts, [a + v for a, v in zip(col(f"{b}_f{ax}_surface_pressure"), vis)])
            pair = time_mean(ts, [a + v for a, v in zip(col(f"{b}_f{ax}_pressure"), vis)])
            box = "nan"
            if f"{b}_b{ax}_box" in rows[0]:
                m = col(f"{b}_p{ax}_box")
                box = f"{time_mean(ts, col(f'{b}_b{ax}_box')) - (m[-1] - m[0]) / (ts[-1] - ts[0]):.6g}"
            print(f"{b},{ax},{surf:.6g},{pair:.6g},{box}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", nargs="?")
    ap.add_argument("--forces", help="a forces.csv: the window means of its estimators")
    ap.add_argument("--box", action="append", help="X0,X1,Y0,Y1 in m (repeatable)")
    ap.add_argument("--t-start", type=float, default=0.0)
    ap.add_argument("--t-end", type=float, default=math.inf)
    ap.add_argument("--spacing", type=float, help="segment length on Γ (m; default dx/2)")
    ap.add_argument("--fit-radius", type=float, help="radius of the least-squares fit (m; default 2.5 dx)")
    ap.add_argument("--rho", type=float)
    ap.add_argument("--mu", type=float)
    a = ap.parse_args()
    if a.forces:
        forces_means(a.forces, a.t_start, a.t_end)
        return
    if not a.run or not a.box:
        fail("expected RUN and at least one --box, or --forces FILE")

    boxes = []
    for b in a.box:
        try:
            x0, x1, y0, y1 = (float(s) for s in b.split(","))
        except ValueError:
            fail(f"--box {b}: expected four numbers X0,X1,Y0,Y1")
        if not (x0 < x1 and y0 < y1):
            fail(f"--box {b}: expected X0 < X1 and Y0 < Y1")
        boxes.append((x0, x1, y0, y1))
    dx, rho, mu, g = case_constants(a.run)
    rho = a.rho if a.rho is not None else rho
    mu = a.mu if a.mu is not None else mu
    ds = a.spacing or dx / 2
    r = a.fit_radius or 2.5 * dx
    forces = body_forces(a.run)

    sel = [(t, f) for t, f in frames(a.run) if a.t_start - 1e-9 <= t <= a.t_end + 1e-9]
    if len(sel) < 2 or sel[-1][0] <= sel[0][0]:
        fail(f"fewer than two frames at distinct times in [{a.t_start}, {a.t_end}] s")
    print(f"# rho {rho} kg/m³, mu {mu} Pa·s, dx {dx} m, segments {ds} m, fit radius {r} m")
    print("t,box,fx,fy,fx_pressure,fy_pressure,fx_viscous,fy_viscous,fx_flux,fy_flux,"
          "body_fx_surface,body_fy_surface,body_fx_pairs,body_fy_pairs")
    sums = {bi: [0.0] * 4 for bi in range(len(boxes))}
    body_sum = [0.0] * 4
    momentum = {}
    for t, path in sel:
        d = read_vtu(path, ("Points", "velocity", "pressure", "kind"))
        fluid = [i for i, k in enumerate(d["kind"]) if k == 0]
        pts = [(d["Points"][i][0], d["Points"][i][1]) for i in fluid]
        u = [d["velocity"][i][0] for i in fluid]
        v = [d["velocity"][i][1] for i in fluid]
        p = [d["pressure"][i] for i in fluid]
        grid = Grid(pts, r)
        row = nearest(forces, t)
        for k in range(4):
            body_sum[k] += row[1 + k]
        for bi, box in enumerate(boxes):
            parts = box_force(grid, pts, u, v, p, box, ds, rho, mu)
            fx = sum(q[0] for q in parts.values())
            fy = sum(q[1] for q in parts.values())
            mx, my, mt = box_momentum(pts, u, v, box, rho * dx * dx)
            momentum[(bi, t)] = (mx, my)
            fx += mt * g[0](t)
            fy += mt * g[1](t)
            sums[bi][0] += fx
            sums[bi][1] += fy
            print(f"{t:.6g},{bi},{fx:.6g},{fy:.6g},{parts['pressure'][0]:.6g},{parts['pressure'][1]:.6g},"
                  f"{parts['viscous'][0]:.6g},{parts['viscous'][1]:.6g},{parts['flux'][0]:.6g},"
                  f"{parts['flux'][1]:.6g},{row[1]:.6g},{row[2]:.6g},{row[3]:.6g},{row[4]:.6g}", flush=True)
    n = len(sel)
    t0, t1 = sel[0][0], sel[-1][0]
    print(f"# means over the {n} frames of {t0:.6g}-{t1:.6g} s:")
    print(f"#   body (forces.csv at the frames): surface + viscous ({body_sum[0] / n:.5g}, "
          f"{body_sum[1] / n:.5g}), pair sum + viscous ({body_sum[2] / n:.5g}, {body_sum[3] / n:.5g}) N/m")
    for bi, box in enumerate(boxes):
        m0, m1 = momentum[(bi, t0)], momentum[(bi, t1)]
        dmx, dmy = (m1[0] - m0[0]) / (t1 - t0), (m1[1] - m0[1]) / (t1 - t0)
        print(f"#   box {bi} {box}: B ({sums[bi][0] / n:.5g}, {sums[bi][1] / n:.5g}) N/m, "
              f"minus the mean dM/dt ({dmx:.3g}, {dmy:.3g}): ({sums[bi][0] / n - dmx:.5g}, "
              f"{sums[bi][1] / n - dmy:.5g}) N/m")


if __name__ == "__main__":
    main()
