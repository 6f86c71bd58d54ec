//! Wall shapes cut from a block's lattice: a circle, a polygon, or their
//! union (a cylinder with a flag, as in Turek & Hron 2006). A shape's
//! lattice points become wall particles and the fluid leaves them out; each
//! particle takes the outward normal at the nearest point of the shape's
//! boundary and its distance from it (the depth d_b of seed eq. 29).

/// A circle [x_c, y_c, r] and/or a polygon (vertices in order, either sense).
#[derive(Clone, Copy, Debug, Default)]
pub struct Shape<'a> {
    pub circle: Option<[f64; 3]>,
    pub polygon: Option<&'a [[f64; 2]]>,
}

/// Even–odd rule: is (x, y) inside the polygon?
pub fn in_polygon(poly: &[[f64; 2]], x: f64, y: f64) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let ([xi, yi], [xj, yj]) = (poly[i], poly[(i + n - 1) % n]);
        if (yi > y) != (yj > y) && x < xi + (y - yi) * (xj - xi) / (yj - yi) {
            inside = !inside;
        }
    }
    inside
}

pub(super) fn in_circle([xc, yc, r]: [f64; 3], x: f64, y: f64) -> bool {
    (x - xc).hypot(y - yc) <= r
}

/// Twice the signed area (> 0 when the vertices run counter-clockwise).
fn signed_area2(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1]).sum()
}

impl Shape<'_> {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.circle.is_some_and(|c| in_circle(c, x, y)) || self.polygon.is_some_and(|p| in_polygon(p, x, y))
    }

    /// Pieces of the boundary of the shape (of the union: the circle's arcs
    /// outside the polygon and the polygon's edges outside the circle), each
    /// at most `spacing` long: (sample point on the boundary, n ds, where n is
    /// the outward normal and ds the piece's chord length). The arcs and
    /// edges are split exactly where they cross, and each piece's n ds is its
    /// chord turned outward, so that Σ n ds over the closed boundary is zero
    /// to rounding: a uniform pressure gives no force.
    pub fn boundary_pieces(&self, spacing: f64) -> Vec<([f64; 2], [f64; 2])> {
        let mut out = Vec::new();
        // Crossings of the polygon's edges with the circle: (edge, t along it).
        let mut cross: Vec<(usize, f64)> = Vec::new();
        if let (Some([xc, yc, r]), Some(poly)) = (self.circle, self.polygon) {
            let m = poly.len();
            for i in 0..m {
                let ([ax, ay], [bx, by]) = (poly[i], poly[(i + 1) % m]);
                let (ex, ey, ox, oy) = (bx - ax, by - ay, ax - xc, ay - yc);
                let len2 = ex * ex + ey * ey;
                let (b2, c2) = (ox * ex + oy * ey, ox * ox + oy * oy - r * r);
                let disc = b2 * b2 - len2 * c2;
                if len2 > 0.0 && disc > 0.0 {
                    for t in [(-b2 - disc.sqrt()) / len2, (-b2 + disc.sqrt()) / len2] {
                        if t > 0.0 && t < 1.0 {
                            cross.push((i, t));
                        }
                    }
                }
            }
        }
        if let Some([xc, yc, r]) = self.circle {
            let at = |th: f64| [xc + r * th.cos(), yc + r * th.sin()];
            let mut cuts: Vec<f64> = cross
                .iter()
                .map(|&(i, t)| {
                    let poly = self.polygon.unwrap_or(&[]);
                    let ([ax, ay], [bx, by]) = (poly[i], poly[(i + 1) % poly.len()]);
                    (ay + t * (by - ay) - yc).atan2(ax + t * (bx - ax) - xc)
                })
                .collect();
            cuts.sort_by(f64::total_cmp);
            if cuts.is_empty() {
                cuts.push(0.0);
            }
            for (k, &t0) in cuts.iter().enumerate() {
                let t1 = if k + 1 < cuts.len() { cuts[k + 1] } else { cuts[0] + std::f64::consts::TAU };
                let mid = at(0.5 * (t0 + t1));
                if self.polygon.is_some_and(|p| in_polygon(p, mid[0], mid[1])) {
                    continue;
                }
                let n = ((r * (t1 - t0) / spacing).ceil() as usize).max(1);
                for j in 0..n {
                    let (s0, s1) = (t0 + (t1 - t0) * j as f64 / n as f64, t0 + (t1 - t0) * (j + 1) as f64 / n as f64);
                    let (p0, p1) = (at(s0), at(s1));
                    // Counter-clockwise: the outside is to the right of the chord.
                    out.push((at(0.5 * (s0 + s1)), [p1[1] - p0[1], p0[0] - p1[0]]));
                }
            }
        }
        if let Some(poly) = self.polygon {
            let sense = if signed_area2(poly) > 0.0 { 1.0 } else { -1.0 };
            let m = poly.len();
            for i in 0..m {
                let ([ax, ay], [bx, by]) = (poly[i], poly[(i + 1) % m]);
                let mut ts: Vec<f64> = cross.iter().filter(|c| c.0 == i).map(|c| c.1).collect();
                ts.sort_by(f64::total_cmp);
                ts.insert(0, 0.0);
                ts.push(1.0);
                let point = |t: f64| [ax + t * (bx - ax), ay + t * (by - ay)];
                for w in ts.windows(2) {
                    let mid = point(0.5 * (w[0] + w[1]));
                    if self.circle.is_some_and(|[xc, yc, r]| (mid[0] - xc).hypot(mid[1] - yc) < r) {
                        continue;
                    }
                    let len = (bx - ax).hypot(by - ay) * (w[1] - w[0]);
                    let n = ((len / spacing).ceil() as usize).max(1);
                    for j in 0..n {
                        let (s0, s1) = (
                            w[0] + (w[1] - w[0]) * j as f64 / n as f64,
                            w[0] + (w[1] - w[0]) * (j + 1) as f64 / n as f64,
                        );
                        let (p0, p1) = (point(s0), point(s1));
                        out.push((point(0.5 * (s0 + s1)), [sense * (p1[1] - p0[1]), sense * (p0[0] - p1[0])]));
                    }
                }
            }
        }
        out
    }

    /// Outward normal and depth of the point (x, y) inside the shape: from the
    /// nearest point of the union's boundary, i.e. of the circle's arc outside
    /// the polygon and the polygon's edges outside the circle. The normal is
    /// the edge's own on an edge and radial on the arc; at a polygon corner it
    /// points from the particle to the corner.
    pub fn normal_and_depth(&self, x: f64, y: f64) -> ([f64; 2], f64) {
        let mut best: Option<([f64; 2], f64)> = None;
        let mut offer = |n: [f64; 2], d: f64| {
            if best.is_none_or(|(_, bd)| d < bd) {
                best = Some((n, d));
            }
        };
        if let Some([xc, yc, r]) = self.circle {
            let (dx, dy) = (x - xc, y - yc);
            let d = dx.hypot(dy);
            let n = if d > 0.0 { [dx / d, dy / d] } else { [1.0, 0.0] };
            let foot = (xc + r * n[0], yc + r * n[1]);
            if !self.polygon.is_some_and(|p| in_polygon(p, foot.0, foot.1)) {
                offer(n, (r - d).max(0.0));
            }
        }
        if let Some(poly) = self.polygon {
            let ccw = signed_area2(poly) > 0.0;
            let m = poly.len();
            for i in 0..m {
                let ([ax, ay], [bx, by]) = (poly[i], poly[(i + 1) % m]);
                let (ex, ey) = (bx - ax, by - ay);
                let len2 = ex * ex + ey * ey;
                if len2 == 0.0 {
                    continue;
                }
                // Where the edge crosses the circle: corners of the union.
                if let Some([xc, yc, r]) = self.circle {
                    let (ox, oy) = (ax - xc, ay - yc);
                    let (b2, c2) = (ox * ex + oy * ey, ox * ox + oy * oy - r * r);
                    let disc = b2 * b2 - len2 * c2;
                    if disc >= 0.0 {
                        for t in [(-b2 - disc.sqrt()) / len2, (-b2 + disc.sqrt()) / len2] {
                            let (jx, jy) = (ax + t * ex - x, ay + t * ey - y);
                            let d = jx.hypot(jy);
                            if (0.0..=1.0).contains(&t) && d > 0.0 {
                                offer([jx / d, jy / d], d);
                            }
                        }
                    }
                }
                let t = (((x - ax) * ex + (y - ay) * ey) / len2).clamp(0.0, 1.0);
                let (fx, fy) = (ax + t * ex, ay + t * ey);
                // A foot strictly inside the circle is not on the union's boundary.
                if self.circle.is_some_and(|[xc, yc, r]| (fx - xc).hypot(fy - yc) < r) {
                    continue;
                }
                let d = (fx - x).hypot(fy - y);
                let len = len2.sqrt();
                let edge_n = if ccw { [ey / len, -ex / len] } else { [-ey / len, ex / len] };
                let n = if t > 0.0 && t < 1.0 || d == 0.0 { edge_n } else { [(fx - x) / d, (fy - y) / d] };
                offer(n, d);
            }
        }
        best.unwrap_or(([0.0, 0.0], 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_membership_and_edge_normals() {
        // Clockwise square: normals still outward.
        let sq = [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]];
        assert!(in_polygon(&sq, 0.5, 0.5) && !in_polygon(&sq, 1.5, 0.5) && !in_polygon(&sq, 0.5, -0.1));
        let s = Shape { circle: None, polygon: Some(&sq) };
        let (n, d) = s.normal_and_depth(0.5, 0.9);
        assert!((n[0]).abs() < 1e-15 && (n[1] - 1.0).abs() < 1e-15 && (d - 0.1).abs() < 1e-15);
        let (n, d) = s.normal_and_depth(0.2, 0.5);
        assert!((n[0] + 1.0).abs() < 1e-15 && (d - 0.2).abs() < 1e-15);
    }

    /// The boundary pieces close (Σ n ds = 0), add up to the union's
    /// perimeter, are no longer than the spacing, lie on the boundary, and
    /// integrate the area: ½ Σ x·n ds = A (divergence theorem, exact for the
    /// chords' polygon, close for the arcs).
    #[test]
    fn boundary_pieces_close_and_measure_the_union() {
        let flag = [[0.2, 0.19], [0.6, 0.19], [0.6, 0.21], [0.2, 0.21]];
        let cw: Vec<[f64; 2]> = flag.iter().rev().copied().collect();
        let r = 0.05;
        let x0 = (r * r - 0.01f64 * 0.01).sqrt(); // where the flag's faces leave the circle
        let theta = (0.01f64 / r).asin();
        let perimeter = r * (std::f64::consts::TAU - 2.0 * theta) + 2.0 * (0.4 - x0) + 0.02;
        let area = std::f64::consts::PI * r * r - (r * r * theta - 0.01 * x0) + 0.02 * (0.4 - x0);
        for poly in [&flag[..], &cw[..]] {
            let s = Shape { circle: Some([0.2, 0.2, r]), polygon: Some(poly) };
            let spacing = 0.0025;
            let pieces = s.boundary_pieces(spacing);
            let (mut sx, mut sy, mut len, mut a2) = (0.0, 0.0, 0.0, 0.0);
            for (x, n) in &pieces {
                let ds = n[0].hypot(n[1]);
                assert!(ds <= spacing * (1.0 + 1e-12), "piece of {ds}");
                let on_arc = ((x[0] - 0.2).hypot(x[1] - 0.2) - r).abs() < 1e-12;
                let on_flag = (x[1] - 0.19).abs() < 1e-12 || (x[1] - 0.21).abs() < 1e-12 || (x[0] - 0.6).abs() < 1e-12;
                assert!(on_arc || on_flag, "{x:?} is not on the boundary");
                (sx, sy, len) = (sx + n[0], sy + n[1], len + ds);
                a2 += (x[0] - 0.2) * n[0] + (x[1] - 0.2) * n[1];
            }
            assert!(sx.abs() < 1e-15 && sy.abs() < 1e-15, "sum n ds = ({sx}, {sy})");
            assert!((len / perimeter - 1.0).abs() < 1e-4, "perimeter {len} vs {perimeter}");
            assert!((0.5 * a2 / area - 1.0).abs() < 1e-3, "area {} vs {area}", 0.5 * a2);
        }
        // A circle alone, a polygon alone.
        let c = Shape { circle: Some([0.0, 0.0, 1.0]), polygon: None }.boundary_pieces(0.1);
        assert_eq!(c.len(), 63);
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let q = Shape { circle: None, polygon: Some(&sq) }.boundary_pieces(0.3);
        assert_eq!(q.len(), 16);
        assert!(q.iter().all(|(x, n)| (x[1] == 0.0) == (n[1] < 0.0)), "outward normals");
    }

    #[test]
    fn a_flag_on_a_cylinder_uses_the_union_boundary() {
        // Turek–Hron: cylinder r = 0.05 at (0.2, 0.2), flag 0.2 ≤ x ≤ 0.6, |y − 0.2| ≤ 0.01.
        let flag = [[0.2, 0.19], [0.6, 0.19], [0.6, 0.21], [0.2, 0.21]];
        let s = Shape { circle: Some([0.2, 0.2, 0.05]), polygon: Some(&flag) };
        // On the flag, beyond the circle: the flag's top face.
        let (n, d) = s.normal_and_depth(0.4, 0.208);
        assert!((n[1] - 1.0).abs() < 1e-15 && (d - 0.002).abs() < 1e-12);
        // Inside the circle where the flag joins it: the flag's edges there are
        // not boundary, so the arc is nearest (not the flag's top face at 0.001).
        let (n, d) = s.normal_and_depth(0.21, 0.209);
        let r = (0.01f64).hypot(0.009);
        assert!((d - (0.05 - r)).abs() < 1e-12, "depth {d}");
        assert!((n[0] - 0.01 / r).abs() < 1e-12);
        // Upstream on the cylinder: radial.
        let (n, d) = s.normal_and_depth(0.16, 0.2);
        assert!((n[0] + 1.0).abs() < 1e-15 && (d - 0.01).abs() < 1e-12);
        // Inside the circle by the junction: the corner where the flag's top
        // face leaves the circle (x = 0.2 + (0.05² − 0.01²)^½) is nearest.
        let xj = 0.2 + (0.05f64 * 0.05 - 0.01 * 0.01).sqrt();
        let (_, d) = s.normal_and_depth(0.247, 0.2085);
        assert!((d - (xj - 0.247).hypot(0.0015)).abs() < 1e-12, "depth {d}");
        assert!(s.contains(0.55, 0.2) && s.contains(0.2, 0.24) && !s.contains(0.55, 0.22));
    }
}
