//! The sub-cycle's elastic force on a table built once per step (quadratic
//! gradient, open axes): what the solids' ~10⁶ sub-steps per pulse of the
//! seed case spend their time in.
//!
//! The same sums as `total_lagrangian::deformation_gradient`,
//! `total_lagrangian::stvk` and `total_lagrangian::acceleration_quadratic`
//! (St Venant–Kirchhoff on the reference configuration, the total-Lagrangian
//! momentum equation), up to rounding, with what does not change over the
//! sub-steps taken out of the loops: the partners are same-body solids (no
//! test per pair), V_b g_ba and V_a Σ_b g_ab are folded in once, and F and
//! its first Piola–Kirchhoff stress P are formed in one pass:
//!
//! F_a = I + Σ_b (d_b − d_a) ⊗ g_ab, with d = x − X per particle
//! ([`ElasticTable::displacements`], once per sub-step: a pair then gathers
//! 16 bytes of its partner, not its state and its X),
//! P_a = F_a S(E_a), E = ½ (FᵀF − I), S = λ tr E I + 2G E,
//! a_a = (P_a · V_a Σ_b g_ab − Σ_b P_b · V_b g_ba) / m_a.

use crate::neighbours::NeighbourList;
use crate::pairs::Pairs;
use crate::particles::Particles;
use crate::physics::total_lagrangian;

/// Per reference pair k = (a, b) of the compact solids, and per particle.
#[derive(Default)]
pub struct ElasticTable {
    /// The reference positions X per particle.
    xref: Vec<[f64; 2]>,
    /// g_ab (for F_a).
    g_ab: Vec<[f64; 2]>,
    /// V_b g_ba (for the force on a).
    vg_ba: Vec<[f64; 2]>,
    /// V_a Σ_b g_ab.
    vs_a: Vec<[f64; 2]>,
    /// λ = K − 2G/3 and G.
    lame: Vec<[f64; 2]>,
    inv_m: Vec<f64>,
}

impl ElasticTable {
    /// From the compact solids `p`, their reference pairs and the quadratic
    /// weights [g_ab, g_ba] per pair.
    pub fn build(&mut self, p: &Particles, nl: &NeighbourList, pairs: &Pairs, qw: &[[f64; 4]]) {
        let m = p.len();
        self.xref.clear();
        self.xref.extend(p.x0.iter().zip(&p.y0).map(|(&x, &y)| [x, y]));
        self.g_ab.clear();
        self.vg_ba.clear();
        self.vs_a.clear();
        for a in 0..m {
            let mut s = [0.0, 0.0];
            for k in nl.offsets[a] as usize..nl.offsets[a + 1] as usize {
                let b = nl.indices[k] as usize;
                let [gab0, gab1, gba0, gba1] = qw[k];
                let vb = p.mass[b] / p.rho0[b];
                debug_assert_eq!(pairs.sep(a, b), (pairs.x[a] - pairs.x[b], pairs.y[a] - pairs.y[b]), "open axes");
                self.g_ab.push([gab0, gab1]);
                self.vg_ba.push([vb * gba0, vb * gba1]);
                s[0] += gab0;
                s[1] += gab1;
            }
            let va = p.mass[a] / p.rho0[a];
            self.vs_a.push([va * s[0], va * s[1]]);
        }
        self.lame.clear();
        self.lame.extend((0..m).map(|j| [p.bulk[j] - 2.0 * p.shear[j] / 3.0, p.shear[j]]));
        self.inv_m.clear();
        self.inv_m.extend(p.mass.iter().map(|m| 1.0 / m));
    }

    /// d = x − X of every compact solid at the positions of `state`
    /// ([x, y, u, v] per particle).
    pub fn displacements(&self, state: &[[f64; 4]], disp: &mut [[f64; 2]]) {
        for ((d, s), x) in disp.iter_mut().zip(state).zip(&self.xref) {
            *d = [s[0] - x[0], s[1] - x[1]];
        }
    }

    /// P_a of compact solid `a` from the displacements `disp`
    /// ([`ElasticTable::displacements`]), its pairs `row`.
    #[inline]
    pub fn pk1(&self, disp: &[[f64; 2]], idx: &[u32], a: usize, row: std::ops::Range<usize>) -> [f64; 4] {
        let [dxa, dya] = disp[a];
        let mut f = [1.0, 0.0, 0.0, 1.0];
        for (&b, g) in idx[row.clone()].iter().zip(&self.g_ab[row]) {
            let [dxb, dyb] = disp[b as usize];
            let ddx = dxb - dxa;
            let ddy = dyb - dya;
            f[0] += ddx * g[0];
            f[1] += ddx * g[1];
            f[2] += ddy * g[0];
            f[3] += ddy * g[1];
        }
        let [lambda, g] = self.lame[a];
        total_lagrangian::stvk(f, lambda, g).0
    }

    /// The elastic acceleration of compact solid `a` from the stresses `pk1`.
    #[inline]
    pub fn acceleration(&self, pk1: &[[f64; 4]], idx: &[u32], a: usize, row: std::ops::Range<usize>) -> [f64; 2] {
        let (mut ox, mut oy) = (0.0, 0.0);
        for (&b, w) in idx[row.clone()].iter().zip(&self.vg_ba[row]) {
            let pb = &pk1[b as usize];
            ox += pb[0] * w[0] + pb[1] * w[1];
            oy += pb[2] * w[0] + pb[3] * w[1];
        }
        let (pa, s) = (&pk1[a], self.vs_a[a]);
        [(pa[0] * s[0] + pa[1] * s[1] - ox) * self.inv_m[a], (pa[2] * s[0] + pa[3] * s[1] - oy) * self.inv_m[a]]
    }
}

/// The solid's artificial viscosity with its factors [A, B] frozen over the
/// sub-steps (`super::frozen_viscosity`, whose sum this is), on open axes:
/// x_ab = x_a − x_b from the current positions of `state` ([x, y, u, v] per
/// particle), so no per-pair separation is stored.
#[inline]
pub fn frozen_viscosity(nl: &NeighbourList, ab: &[[f64; 2]], state: &[[f64; 4]], damping: f64, a: usize) -> [f64; 2] {
    let [xa, ya, ua, va] = state[a];
    let (mut ax, mut ay) = (0.0, 0.0);
    let row = nl.offsets[a] as usize..nl.offsets[a + 1] as usize;
    for (&b, &[fa, fb]) in nl.indices[row.clone()].iter().zip(&ab[row]) {
        let [xb, yb, ub, vb] = state[b as usize];
        let (dx, dy) = (xa - xb, ya - yb);
        let v = ((ua - ub) * dx + (va - vb) * dy).min(0.0);
        let t = -fa * v + fb * v * v;
        ax -= t * dx;
        ay -= t * dy;
    }
    [ax - damping * ua, ay - damping * va]
}
