//! Open boundaries of a channel whose flow runs along +x: an inlet buffer that
//! imposes the seed's U(t) (eq. 30) with a chosen profile, and an outlet
//! buffer at zero pressure. DESIGN.md "Boundary conditions"; the buffer
//! technique of Lastiwka, Basa & Quinlan (2009) and, for projection SPH,
//! Kunz et al. (2016), reduced to what a channel needs:
//!
//! - inlet particles (`Kind::Inlet`) move on their lattice rows with the
//!   prescribed velocity; they take part in continuity and the pressure
//!   equation like a moving wall (their rows have no source, so the pressure
//!   there is extrapolated from the fluid), and become fluid when they cross
//!   the buffer's downstream edge x = x_in. A new particle enters a row at its
//!   upstream end once that row has advanced one spacing.
//! - outlet particles (`Kind::Outlet`) are Dirichlet rows P = 0 of the
//!   pressure equation; their velocity is extrapolated with zero gradient
//!   along x: each takes the mean velocity, weighted by distance in y, of
//!   the fluid within one spacing of its own y over the last kernel support
//!   upstream of x_out. Fluid becomes outlet when it
//!   crosses x_out; outlet particles are removed past the buffer's end and
//!   their slots and ids are recycled for the inlet's new particles, so the
//!   particle count stays bounded.
//! - flow reversal (U < 0 for part of the seed's pulse, and near-wall
//!   reversal while it decelerates): outlet particles moving back upstream of
//!   x_out become fluid again; fluid pushed back into the inlet buffer stays
//!   fluid (the buffer's rows are a lattice that must not be overlapped).
//!
//! Particles are added and removed only on Morton re-sort steps, where every
//! index-keyed structure is rebuilt anyway; kinds change every step.

// Per-particle updates touch several arrays at one index: index loops read best.
#![allow(clippy::needless_range_loop)]

use super::inflow_profile::InflowProfile;
use crate::particles::{Kind, Particles};

/// The constant fields of a particle a buffer creates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Template {
    pub mass: f64,
    pub rho0: f64,
    pub h: f64,
    pub mu: f64,
    pub material: u32,
    pub block: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Inlet {
    /// Buffer extent (m); the flow enters the fluid at x[1].
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub dx: f64,
    pub profile: InflowProfile,
    pub template: Template,
    /// Fluid-shaped inlet: the rows take the fluid's shape just downstream
    /// (see `inlet_shape`); otherwise the profile's shape at all times.
    pub follow_fluid: bool,
    /// Length of the fluid strip downstream of x[1] whose shape is copied (m).
    pub strip: f64,
    /// Pressure rows of the inlet: only the linear field of the imposed
    /// acceleration (a Neumann condition), without the compression that
    /// continuity finds at the inlet particles (`inlet_rows_extend`).
    pub extension_rows: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Outlet {
    /// Buffer extent (m); the flow leaves the fluid at x[0].
    pub x: [f64; 2],
    pub y: [f64; 2],
    pub dx: f64,
    /// Length of the fluid strip upstream of x[0] whose velocity is extrapolated (m).
    pub strip: f64,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct OpenBoundaries {
    pub inlet: Option<Inlet>,
    pub outlet: Option<Outlet>,
}

fn in_band(y: f64, band: [f64; 2], dx: f64) -> bool {
    y >= band[0] - dx && y <= band[1] + dx
}

impl OpenBoundaries {
    pub fn is_empty(&self) -> bool {
        self.inlet.is_none() && self.outlet.is_none()
    }

    /// Kind changes at the buffer edges (every step, before the neighbour search).
    pub fn classify(&self, p: &mut Particles) {
        let (fluid, inlet, outlet) = (Kind::Fluid as u32, Kind::Inlet as u32, Kind::Outlet as u32);
        for i in 0..p.len() {
            let k = p.kind[i];
            if let Some(b) = &self.inlet {
                // One way only: fluid pushed back into the buffer (near-wall
                // reversal in the decelerating phase of the pulse) stays fluid.
                // Turned into inlet particles, such particles sat off the
                // buffer's lattice rows and overlapped them; the seed's pulse
                // blew up within 0.4 s (measured).
                if k == inlet && p.x[i] >= b.x[1] {
                    p.kind[i] = fluid;
                }
            }
            if let Some(b) = &self.outlet {
                if k == fluid && p.x[i] >= b.x[0] && in_band(p.y[i], b.y, b.dx) {
                    p.kind[i] = outlet;
                } else if k == outlet && p.x[i] < b.x[0] {
                    p.kind[i] = fluid;
                }
            }
        }
    }

    /// The shape of a fluid-shaped inlet at tⁿ: per row j, d_j = ū_j − ⟨ū⟩,
    /// where ū_j is the mean fluid velocity of row j over one kernel support
    /// downstream of x_in and ⟨ū⟩ the mean over the rows. The rows then move
    /// with u_j(t) = U(t) + d_j: the section mean is U(t) exactly (eq. 30, the
    /// rows have equal width) and the shape is the fluid's own, so the wall's
    /// boundary layer meets no imposed profile at the inlet's corners (a
    /// zero-gradient condition on the shape; the prescribed Womersley
    /// profile differs from the discrete near-wall solution at 1 mm and drove
    /// a corner vortex that broke the seed's pulse at 0.45 s, measured).
    /// Empty for a profile inlet. Summed in index order. Into `shape`, with
    /// the row sums in `rows` (both kept by the caller: no allocation per step).
    pub fn inlet_shape(&self, p: &Particles, rows: &mut RowSums, shape: &mut Vec<f64>) {
        shape.clear();
        let Some(b) = self.inlet.as_ref().filter(|b| b.follow_fluid) else { return };
        rows.sample(
            b.profile.rows(),
            (0..p.len())
                .filter(|&i| {
                    p.is_fluid(i) && p.x[i] >= b.x[1] && p.x[i] < b.x[1] + b.strip && in_band(p.y[i], b.y, 0.0)
                })
                .map(|i| (b.profile.row(p.y[i]), p.u[i])),
        );
        if !rows.means(shape) {
            shape.resize(b.profile.rows(), 0.0);
            return;
        }
        let mean = shape.iter().sum::<f64>() / shape.len() as f64;
        shape.iter_mut().for_each(|v| *v -= mean);
    }

    /// Whether the inlet's pressure rows hold only the source of the imposed
    /// gradient. Inlet particles cannot respond to their own compression
    /// (their velocity is prescribed), so in these rows it only feeds the
    /// pressure level of the whole channel. Measured on the seed's pulse at
    /// h = 1.2 dx: with the compression source the run blew up at 1.66 s, in
    /// the second flow reversal, by a step-to-step oscillation of that level;
    /// without it, it runs (session-4 note of issue 6). Its cost: the fluid
    /// next to the inlet compresses more, so the volume rate falls short by
    /// more (steady plug: −3.4 % against −1.4 % at 0.3 s).
    pub fn inlet_rows_extend(&self) -> bool {
        self.inlet.as_ref().is_some_and(|b| b.extension_rows)
    }

    /// The velocity of inlet row j at time t (m/s); `shape` from `inlet_shape`.
    fn row_velocity(b: &Inlet, j: usize, t: f64, shape: &[f64]) -> f64 {
        match shape.get(j) {
            Some(d) => b.profile.mean.at(t) + d,
            None => b.profile.velocity(j, t),
        }
    }

    /// The inlet velocity of particle `i` at time t (m/s); `shape` from `inlet_shape`.
    pub fn inlet_velocity(&self, p: &Particles, i: usize, t: f64, shape: &[f64]) -> [f64; 2] {
        match &self.inlet {
            Some(b) => [Self::row_velocity(b, b.profile.row(p.y[i]), t, shape), 0.0],
            None => [0.0, 0.0],
        }
    }

    /// Sets the velocity of buffer particles at time t: the inlet profile, and
    /// the outlet's zero-gradient extrapolation of the fluid's u upstream (v = 0). Sums run
    /// in index order (sequential): the result does not depend on threads.
    /// `rows` holds the outlet's row sums (kept by the caller).
    pub fn impose(&self, p: &mut Particles, t: f64, shape: &[f64], rows: &mut RowSums) {
        if let Some(b) = &self.inlet {
            for i in 0..p.len() {
                if p.kind[i] == Kind::Inlet as u32 {
                    [p.u[i], p.v[i]] = [Self::row_velocity(b, b.profile.row(p.y[i]), t, shape), 0.0];
                }
            }
        }
        if let Some(b) = &self.outlet {
            let n_rows = ((b.y[1] - b.y[0]) / b.dx).round().max(1.0) as usize;
            let row = |y: f64| (((y - b.y[0]) / b.dx).floor().max(0.0) as usize).min(n_rows - 1);
            let in_strip =
                |i: usize| p.is_fluid(i) && p.x[i] < b.x[0] && p.x[i] >= b.x[0] - b.strip && in_band(p.y[i], b.y, 0.0);
            // The strip's (y, index, u), in index order; its row sums; then
            // sorted by y, ties by index: deterministic, and unstable, which
            // sorts in place (a stable sort allocates beyond a few hundred entries).
            let mut strip = std::mem::take(&mut rows.strip);
            strip.clear();
            strip.extend((0..p.len()).filter(|&i| in_strip(i)).map(|i| (p.y[i], i as u32, p.u[i])));
            rows.sample(n_rows, strip.iter().map(|&(y, _, u)| (row(y), u)));
            let mut vel = std::mem::take(&mut rows.out);
            if !rows.means(&mut vel) {
                rows.out = vel;
                rows.strip = strip;
                return;
            }
            strip.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            // The buffer's particles move parallel to the axis: u from the
            // strip at their own y, v = 0. With the strip's mean v as well,
            // neighbouring rows of slightly different v drift into each other
            // over the seconds a particle stays in the buffer near a flow
            // reversal (the rigid pulsatile channel: a pair 0.27 Δx apart at
            // t = 2.26 s, measured).
            //
            // u is the tent-weighted mean u(y) = Σ_b φ(y − y_b) u_b / Σ_b φ,
            // φ(s) = max(0, 1 − |s|/Δx), over the strip: a zero-gradient
            // extrapolation along x that is continuous in y. The means per
            // 1 mm row it replaces are a step function in y; next to shifted
            // particles, which sit off the rows, they drove a column-to-column
            // pressure mode before the outlet at small steps. Rigid pulsatile
            // channel at Δt = 2.45 µs, mean pressure per 1 mm column over
            // 0.03–0.05 s, largest |P_i − (P_{i−1} + P_{i+1})/2| over the last
            // 15 mm: 0.10–0.12 Pa with row means, 0.03–0.04 Pa with this, 0.01 Pa
            // without shifting. A particle with no strip particle within Δx
            // keeps its row's mean.
            for i in 0..p.len() {
                if p.kind[i] == Kind::Outlet as u32 {
                    let y = p.y[i];
                    let lo = strip.partition_point(|s| s.0 <= y - b.dx);
                    let (mut su, mut sw) = (0.0, 0.0);
                    for &(yb, _, ub) in strip[lo..].iter().take_while(|s| s.0 < y + b.dx) {
                        let w = 1.0 - (y - yb).abs() / b.dx;
                        su += w * ub;
                        sw += w;
                    }
                    p.u[i] = if sw > 0.0 { su / sw } else { vel[row(y)] };
                    p.v[i] = 0.0;
                }
            }
            rows.out = vel;
            rows.strip = strip;
        }
    }

    /// ∂P/∂x that the imposed flow needs at inlet particle `a`, from the
    /// momentum balance ∂P/∂x = −ρ0 ∂u_j/∂t of its row (the viscous part,
    /// 3μU/R² for Poiseuille, is two orders smaller in the seed's case).
    ///
    /// Inlet rows of the pressure equation get the source Σ_b B_ab (φ_a − φ_b)
    /// of the linear field φ = G x, G this gradient: the buffer's pressure is
    /// then G x plus a part with no source, whose gradient vanishes at the
    /// buffer's free upstream end, so ∂P/∂x → G there (a Neumann condition).
    /// Without it the buffer holds ∂P/∂x = 0: at the accelerating phases of
    /// the seed's pulse the fluid next to the inlet then lags it, and the
    /// run blew up within 0.7 s (measured).
    pub fn inlet_pressure_gradient(&self, p: &Particles, a: usize, t: f64, dt: f64, shape: &[f64]) -> f64 {
        let Some(b) = &self.inlet else { return 0.0 };
        let j = b.profile.row(p.y[a]);
        let accel = (Self::row_velocity(b, j, t + dt, shape) - Self::row_velocity(b, j, t, shape)) / dt;
        -p.rho0[a] * accel
    }

    /// Removes outlet particles past the buffer's end and inlet particles that
    /// left the buffer upstream (flow reversal), and fills each inlet row up to
    /// its upstream end, recycling removed slots and ids first. Returns whether
    /// the particle set changed (every index-keyed structure is then stale).
    /// `r` holds the lists of this pass (kept by the caller).
    pub fn update_particles(&self, p: &mut Particles, t: f64, r: &mut Recycling) -> bool {
        let (inlet_k, outlet_k) = (Kind::Inlet as u32, Kind::Outlet as u32);
        let Recycling { keep, free_ids, spawn, upstream } = r;
        keep.clear();
        keep.resize(p.len(), true);
        free_ids.clear();
        spawn.clear();
        for i in 0..p.len() {
            let gone_out = self.outlet.as_ref().is_some_and(|b| p.kind[i] == outlet_k && p.x[i] >= b.x[1]);
            let gone_in = self.inlet.as_ref().is_some_and(|b| p.kind[i] == inlet_k && p.x[i] < b.x[0]);
            if gone_out || gone_in {
                keep[i] = false;
                free_ids.push(p.id[i]);
            }
        }
        if let Some(b) = &self.inlet {
            upstream.clear();
            upstream.resize(b.profile.rows(), f64::INFINITY);
            for i in 0..p.len() {
                if keep[i] && p.kind[i] == inlet_k {
                    let j = b.profile.row(p.y[i]);
                    upstream[j] = upstream[j].min(p.x[i]);
                }
            }
            let first = b.x[0] + 0.5 * b.dx;
            for (j, &m) in upstream.iter().enumerate() {
                let y = b.profile.y0 + (j as f64 + 0.5) * b.dx;
                // An empty row restarts at the buffer's downstream end.
                let mut x = if m.is_finite() { m - b.dx } else { b.x[1] - 0.5 * b.dx };
                while x >= first - 1e-9 * b.dx {
                    spawn.push((x, y, j));
                    x -= b.dx;
                }
            }
        }
        if free_ids.is_empty() && spawn.is_empty() {
            return false;
        }
        free_ids.sort_unstable();
        p.retain(keep);
        let mut next_id = p.id.iter().copied().max().map_or(0, |m| m + 1);
        let mut free = free_ids.iter().copied();
        if let Some(b) = &self.inlet {
            for &(x, y, j) in spawn.iter() {
                let i = p.push_zeroed();
                let tp = b.template;
                p.id[i] = free.next().unwrap_or_else(|| {
                    next_id += 1;
                    next_id - 1
                });
                (p.x[i], p.y[i], p.x0[i], p.y0[i]) = (x, y, x, y);
                p.u[i] = b.profile.velocity(j, t);
                (p.rho[i], p.rho0[i], p.mass[i], p.h[i], p.mu[i]) = (tp.rho0, tp.rho0, tp.mass, tp.h, tp.mu);
                (p.kind[i], p.material[i], p.block[i]) = (inlet_k, tp.material, tp.block);
            }
        }
        true
    }

    /// Mass (kg/m) inside the fluid's control volume x_in ≤ x ≤ x_out: each
    /// fluid or buffer particle counts with the fraction of its square cell
    /// (side (m/ρ0)^½) inside, so a particle crossing an edge moves its mass
    /// over continuously. Summed in id order.
    pub fn control_volume_mass(&self, p: &Particles) -> f64 {
        let lo = self.inlet.as_ref().map_or(f64::NEG_INFINITY, |b| b.x[1]);
        let hi = self.outlet.as_ref().map_or(f64::INFINITY, |b| b.x[0]);
        let mut parts: Vec<(u32, f64)> = (0..p.len())
            .filter(|&i| p.is_liquid(i))
            .map(|i| {
                let s = (p.mass[i] / p.rho0[i]).sqrt();
                let (a, b) = (p.x[i] - 0.5 * s, p.x[i] + 0.5 * s);
                let inside = (b.min(hi) - a.max(lo)).clamp(0.0, s) / s;
                (p.id[i], p.mass[i] * inside)
            })
            .collect();
        parts.sort_unstable_by_key(|&(id, _)| id);
        parts.iter().map(|&(_, m)| m).sum()
    }
}

/// The lists of `OpenBoundaries::update_particles`, kept between its calls.
#[derive(Default)]
pub struct Recycling {
    keep: Vec<bool>,
    free_ids: Vec<u32>,
    /// (x, y, row) of the particles to add.
    spawn: Vec<(f64, f64, usize)>,
    /// The upstream-most inlet particle's x per row.
    upstream: Vec<f64>,
}

/// The mean u per row of a buffer's sampling strip (`inlet_shape`, the
/// outlet's extrapolation in `impose`), in buffers kept between steps.
#[derive(Default)]
pub struct RowSums {
    /// [Σ u, count] per row.
    sum: Vec<[f64; 2]>,
    /// The outlet's row velocities.
    out: Vec<f64>,
    /// The outlet strip's (y, index, u), sorted by y and index.
    strip: Vec<(f64, u32, f64)>,
}

impl RowSums {
    /// Σ u and the count per row over `items`, (row, u) in the order given (index order).
    fn sample(&mut self, rows: usize, items: impl Iterator<Item = (usize, f64)>) {
        self.sum.clear();
        self.sum.resize(rows, [0.0; 2]);
        for (j, u) in items {
            let s = &mut self.sum[j];
            s[0] += u;
            s[1] += 1.0;
        }
    }

    /// The mean of each row into `out`, an empty row taking the nearest
    /// filled one (the lower on a tie); false, and `out` empty, when every row is.
    fn means(&self, out: &mut Vec<f64>) -> bool {
        out.clear();
        let (sum, n) = (&self.sum, self.sum.len());
        if !sum.iter().any(|s| s[1] > 0.0) {
            return false;
        }
        for j in 0..n {
            let filled = |k: &usize| *k < n && sum[*k][1] > 0.0;
            let k = (0..n).flat_map(|d| [j.checked_sub(d), Some(j + d)]).flatten().find(filled).unwrap_or(j);
            out.push(sum[k][0] / sum[k][1]);
        }
        true
    }
}

/// Volume rate (m²/s, per metre of depth) and mean pressure (Pa) of the fluid
/// through the section x = xs, by a tent filter φ(s) = max(0, 1 − |s|/w)/w
/// along x: Q = Σ_b V_b u_b φ(x_b − xs), P = Σ_b V_b P_b φ / Σ_b V_b φ over
/// the liquid particles, V_b = m_b/ρ0_b. On a lattice of spacing w/k (k whole)
/// the tent sums to one over any offset, so a plug gives Q exactly.
/// Summed in id order.
pub fn section(p: &Particles, xs: f64, w: f64) -> (f64, f64) {
    section_with(p, xs, w, &mut Vec::new())
}

/// [`section`] with its list of (id, weight, index) in `parts`, kept by the
/// caller (the per-step section integrals: no allocation per step).
pub fn section_with(p: &Particles, xs: f64, w: f64, parts: &mut Vec<(u32, f64, usize)>) -> (f64, f64) {
    parts.clear();
    parts.extend(
        (0..p.len())
            .filter(|&i| p.is_liquid(i) && (p.x[i] - xs).abs() < w)
            .map(|i| (p.id[i], p.mass[i] / p.rho0[i] * (1.0 - (p.x[i] - xs).abs() / w) / w, i)),
    );
    parts.sort_unstable_by_key(|&(id, _, _)| id);
    let (mut q, mut pv, mut v) = (0.0, 0.0, 0.0);
    for &(_, vol, i) in parts.iter() {
        q += vol * p.u[i];
        pv += vol * p.p[i];
        v += vol;
    }
    (q, if v > 0.0 { pv / v } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::inflow_profile::ProfileKind;
    use crate::physics::body_force::Signal;

    fn channel(u: f64) -> (OpenBoundaries, Particles) {
        let dx = 1.0;
        let tp = Template { mass: 1.0, rho0: 1.0, h: 1.0, mu: 0.0, material: 0, block: 0 };
        let profile = InflowProfile::new(ProfileKind::Plug, Signal::constant(u), 0.0, dx, 2, 1.0);
        let ob = OpenBoundaries {
            inlet: Some(Inlet {
                x: [-3.0, 0.0],
                y: [0.0, 2.0],
                dx,
                profile,
                template: tp,
                follow_fluid: false,
                strip: 3.0 * dx,
                extension_rows: false,
            }),
            outlet: Some(Outlet { x: [10.0, 13.0], y: [0.0, 2.0], dx, strip: 3.0 }),
        };
        let mut p = Particles::default();
        for j in 0..2 {
            for i in 0..16 {
                let k = p.push_zeroed();
                let x = -3.0 + (i as f64 + 0.5) * dx;
                (p.x[k], p.y[k], p.mass[k], p.rho0[k], p.id[k]) = (x, 0.5 + j as f64, 1.0, 1.0, k as u32);
                p.kind[k] = if x < 0.0 {
                    Kind::Inlet as u32
                } else if x >= 10.0 {
                    Kind::Outlet as u32
                } else {
                    Kind::Fluid as u32
                };
            }
        }
        (ob, p)
    }

    #[test]
    fn a_plug_through_the_buffers_keeps_the_count_and_the_lattice() {
        let (ob, mut p) = channel(1.0);
        let n = p.len();
        let m0 = ob.control_volume_mass(&p);
        assert!((m0 - 20.0).abs() < 1e-12, "{m0}");
        // March the whole lattice at u = 1 in steps of 0.25 dx.
        for step in 0..40 {
            ob.impose(&mut p, 0.0, &[], &mut RowSums::default());
            for i in 0..p.len() {
                p.u[i] = 1.0;
                p.x[i] += 0.25;
            }
            ob.classify(&mut p);
            ob.update_particles(&mut p, 0.0, &mut Recycling::default());
            // A column leaves the outlet before the next enters the inlet.
            assert!(p.len() <= n && p.len() + 2 >= n, "step {step}: {} of {n}", p.len());
            let m = ob.control_volume_mass(&p);
            assert!((m - 20.0).abs() < 1e-12, "step {step}: {m}");
        }
        // After a whole number of spacings the count is back; ids stay unique
        // and the lattice stays regular.
        assert_eq!(p.len(), n);
        let mut ids = p.id.clone();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), n);
        let mut xs: Vec<f64> = (0..p.len()).filter(|&i| p.y[i] < 1.0).map(|i| p.x[i]).collect();
        xs.sort_by(f64::total_cmp);
        for w in xs.windows(2) {
            assert!((w[1] - w[0] - 1.0).abs() < 1e-12, "{xs:?}");
        }
        // The band flux of a unit plug over a 2-high section is 2.
        let (q, _) = section(&p, 5.3, 2.0);
        assert!((q - 2.0).abs() < 1e-12, "{q}");
    }

    /// The channel's fluid with u = 0.3 in its lower row and 0.7 in its upper one.
    fn two_fluid_rows(mut p: Particles) -> Particles {
        for i in 0..p.len() {
            if p.is_fluid(i) {
                p.u[i] = if p.y[i] < 1.0 { 0.3 } else { 0.7 };
            }
        }
        p
    }

    #[test]
    fn the_outlet_copies_the_upstream_rows() {
        let (ob, p) = channel(1.0);
        let mut p = two_fluid_rows(p);
        ob.impose(&mut p, 0.0, &[], &mut RowSums::default());
        for i in 0..p.len() {
            if p.kind[i] == Kind::Outlet as u32 {
                let want = if p.y[i] < 1.0 { 0.3 } else { 0.7 };
                assert!((p.u[i] - want).abs() < 1e-15, "{} vs {want}", p.u[i]);
            }
            if p.kind[i] == Kind::Inlet as u32 {
                assert_eq!(p.u[i], 1.0);
            }
        }
    }

    #[test]
    fn the_outlet_takes_the_strip_s_u_continuously_in_y() {
        let (ob, p) = channel(1.0);
        let mut p = two_fluid_rows(p);
        // Outlet particles of the lower row moved off it, to y = 1.0 and 0.75:
        // the tent-weighted means of the two rows, where row means gave 0.7 and 0.3.
        let outlet: Vec<usize> = (0..p.len()).filter(|&i| p.kind[i] == Kind::Outlet as u32 && p.y[i] < 1.0).collect();
        let (a, b) = (outlet[0], outlet[1]);
        (p.y[a], p.y[b]) = (1.0, 0.75);
        ob.impose(&mut p, 0.0, &[], &mut RowSums::default());
        assert!((p.u[a] - 0.5).abs() < 1e-15, "{}", p.u[a]);
        assert!((p.u[b] - (0.75 * 0.3 + 0.25 * 0.7)).abs() < 1e-15, "{}", p.u[b]);
        assert_eq!((p.v[a], p.v[b]), (0.0, 0.0));
    }

    #[test]
    fn a_fluid_shaped_inlet_takes_the_fluid_rows_at_the_mean_velocity() {
        let (mut ob, mut p) = channel(1.0);
        if let Some(b) = ob.inlet.as_mut() {
            b.follow_fluid = true;
            b.profile.mean = Signal { a: 1.0, b: 0.5, period: 4.0, ramp: 0.0 };
        }
        // Fluid rows at 0.2 (lower) and 1.0 (upper): shape ∓0.4 about their mean 0.6.
        for i in 0..p.len() {
            if p.is_fluid(i) {
                p.u[i] = if p.y[i] < 1.0 { 0.2 } else { 1.0 };
            }
        }
        let (mut rows, mut shape) = (RowSums::default(), Vec::new());
        ob.inlet_shape(&p, &mut rows, &mut shape);
        assert_eq!(shape.len(), 2);
        assert!((shape[0] + 0.4).abs() < 1e-15 && (shape[1] - 0.4).abs() < 1e-15, "{shape:?}");
        let t = 1.0; // U(1) = 1 + 0.5 sin(π/2) = 1.5
        ob.impose(&mut p, t, &shape, &mut rows);
        let (mut sum, mut n) = (0.0, 0);
        for i in 0..p.len() {
            if p.kind[i] == Kind::Inlet as u32 {
                let want = if p.y[i] < 1.0 { 1.1 } else { 1.9 };
                assert!((p.u[i] - want).abs() < 1e-14, "{} vs {want}", p.u[i]);
                sum += p.u[i];
                n += 1;
            }
        }
        // The section mean is U(t) exactly (both rows hold the same count).
        assert!((sum / n as f64 - 1.5).abs() < 1e-14);
        // Its pressure gradient is that of the mean's acceleration alone.
        let a = (0..p.len()).find(|&i| p.kind[i] == Kind::Inlet as u32).unwrap_or(0);
        let dt = 0.01;
        let g = ob.inlet_pressure_gradient(&p, a, t, dt, &shape);
        let want = -(ob.inlet.as_ref().map_or(0.0, |b| b.profile.mean.at(t + dt) - b.profile.mean.at(t))) / dt;
        assert!((g - want).abs() < 1e-12 * want.abs().max(1.0), "{g} vs {want}");
        // A profile inlet has no shape.
        if let Some(b) = ob.inlet.as_mut() {
            b.follow_fluid = false;
        }
        let mut shape = vec![1.0];
        ob.inlet_shape(&p, &mut RowSums::default(), &mut shape);
        assert!(shape.is_empty());
    }
}
