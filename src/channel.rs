//! Channel diagnostics (issue 6): the volume that has passed each
//! `[[section]]`, integrated every step, and the per-output row of
//! `channel.csv`.
//!
//! The section rate Q_s(t) = Σ_b V_b u_b φ(x_b − x_s) (`boundary::open::section`)
//! is sampled after every step and integrated by the trapezoidal rule,
//! V_s(tⁿ⁺¹) = V_s(tⁿ) + ½ (Q_s(tⁿ) + Q_s(tⁿ⁺¹)) Δt. Rates sampled only at
//! the output times alias any wall mode faster than half the output rate
//! (the seed wall's 57 Hz mode against 100 Hz outputs); the integral does not.
//! The integrals are part of the checkpointed state, so a resumed run goes
//! on with them bit for bit.

use crate::particles::{Kind, Particles};

/// ∫Q dt through each section since t = 0 (m² per metre of depth).
#[derive(Clone, Debug, Default)]
pub struct SectionVolumes {
    /// Section positions x_s (m).
    pub x: Vec<f64>,
    /// Half-width w of the tent filter (m).
    pub band: f64,
    /// Q_s at the current state (m²/s).
    pub rate: Vec<f64>,
    /// ∫₀ᵗ Q_s dt (m²).
    pub volume: Vec<f64>,
    /// The rates' buffers, kept between steps (`section_with`).
    parts: Vec<(u32, f64, usize)>,
    next: Vec<f64>,
}

impl SectionVolumes {
    /// Integrals at zero, the rates of the state `p`.
    pub fn new(x: Vec<f64>, band: f64, p: &Particles) -> Self {
        let mut s = SectionVolumes { volume: vec![0.0; x.len()], x, band, ..Default::default() };
        s.rates(p);
        std::mem::swap(&mut s.rate, &mut s.next);
        s
    }

    /// The rates of the state `p` into `next`.
    fn rates(&mut self, p: &Particles) {
        self.next.clear();
        for &xs in &self.x {
            self.next.push(crate::boundary::open::section_with(p, xs, self.band, &mut self.parts).0);
        }
    }

    /// After a step of `dt` that led to the state `p` (trapezoidal rule).
    pub fn advance(&mut self, p: &Particles, dt: f64) {
        if self.x.is_empty() {
            return;
        }
        self.rates(p);
        for ((v, q0), q1) in self.volume.iter_mut().zip(&self.rate).zip(&self.next) {
            *v += 0.5 * (q0 + q1) * dt;
        }
        std::mem::swap(&mut self.rate, &mut self.next);
    }

    /// The rates of a restored state `p` (they are a function of it; the
    /// integrals come from the checkpoint).
    pub fn restore(&mut self, p: &Particles, volume: Vec<f64>) {
        self.rates(p);
        std::mem::swap(&mut self.rate, &mut self.next);
        self.volume = volume;
    }
}

/// A tracer on a solid, reported as its displacement away from the channel
/// axis y = y_axis (m, > 0 outward): w = sign(y0 − y_axis) (y − y0).
pub fn outward_displacement(p: &Particles, i: usize, y_axis: f64) -> Option<f64> {
    (p.kind[i] == Kind::Solid as u32).then(|| (p.y0[i] - y_axis).signum() * (p.y[i] - p.y0[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// nx × ny fluid particles of unit mass and density on a unit lattice, all at speed u.
    fn stream(nx: usize, ny: usize, u: f64) -> Particles {
        let mut p = Particles::default();
        for j in 0..ny {
            for i in 0..nx {
                let k = p.push_zeroed();
                p.x[k] = i as f64 + 0.5;
                p.y[k] = j as f64 + 0.5;
                p.mass[k] = 1.0;
                p.rho0[k] = 1.0;
                p.u[k] = u;
                p.kind[k] = Kind::Fluid as u32;
            }
        }
        p
    }

    /// A uniform stream u on a unit lattice: Q = u·H exactly (the tent filter
    /// sums to one on a lattice of spacing w/k), so V = u·H·t.
    #[test]
    fn volume_of_a_uniform_stream() {
        let u = 0.3;
        let p = stream(20, 4, u);
        let mut s = SectionVolumes::new(vec![10.0], 2.0, &p);
        for _ in 0..7 {
            s.advance(&p, 0.25);
        }
        assert!((s.rate[0] - u * 4.0).abs() < 1e-12, "Q = {}", s.rate[0]);
        assert!((s.volume[0] - u * 4.0 * 1.75).abs() < 1e-12, "V = {}", s.volume[0]);
    }

    /// A rate that grows linearly in time is integrated exactly.
    #[test]
    fn trapezoid_is_exact_for_a_linear_rate() {
        let mut p = stream(12, 2, 0.0);
        let mut s = SectionVolumes::new(vec![6.0], 2.0, &p);
        let dt = 0.1;
        for step in 1..=10 {
            let u = 0.5 * step as f64 * dt; // u(t) = t/2
            p.u.iter_mut().for_each(|v| *v = u);
            s.advance(&p, dt);
        }
        // V = ∫₀¹ 2 · t/2 dt = 1/2 (Q = 2u, H = 2).
        assert!((s.volume[0] - 0.5).abs() < 1e-12, "V = {}", s.volume[0]);
    }
}
