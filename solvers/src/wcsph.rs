//! The weakly compressible fallback: no Poisson equation, the pressure comes
//! from an equation of state of the carried density,
//!
//! linear: P = c0² (ρ − ρ0);  Tait (Monaghan 1994, Batchelor's γ = 7):
//! P = (c0² ρ0/γ) ((ρ/ρ0)^γ − 1),
//!
//! with a sound speed c0 of about ten times the largest expected speed (so
//! |ρ/ρ0 − 1| ≈ Ma² ≈ 1 %). The engine carries ρ by continuity with the
//! δ-SPH density diffusion of Molteni & Colagrossi (2009) and adds the
//! acoustic limit Δt ≤ C h/c0 to the time step rule.

use crate::{PressureProblem, PressureSolver, SolveError, SolveStats};

/// Which equation of state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EosKind {
    Linear,
    Tait { gamma: f64 },
}

/// The equation of state and the density-diffusion coefficient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EquationOfState {
    /// c0 (m/s).
    pub sound_speed: f64,
    pub kind: EosKind,
    /// δ of the Molteni–Colagrossi density diffusion (0.1 is usual; 0 = off).
    pub delta: f64,
}

impl EquationOfState {
    /// P(ρ) for a material of reference density ρ0 (Pa).
    #[inline]
    pub fn pressure(&self, rho: f64, rho0: f64) -> f64 {
        let c2 = self.sound_speed * self.sound_speed;
        match self.kind {
            EosKind::Linear => c2 * (rho - rho0),
            EosKind::Tait { gamma } => c2 * rho0 / gamma * ((rho / rho0).powf(gamma) - 1.0),
        }
    }

    /// The density whose pressure is `p`: the inverse of [`Self::pressure`],
    /// to start a run at a given pressure field (a hydrostatic column).
    #[inline]
    pub fn density(&self, p: f64, rho0: f64) -> f64 {
        let c2 = self.sound_speed * self.sound_speed;
        match self.kind {
            EosKind::Linear => rho0 + p / c2,
            EosKind::Tait { gamma } => rho0 * (1.0 + gamma * p / (c2 * rho0)).powf(1.0 / gamma),
        }
    }
}

/// The weakly compressible pressure step.
pub struct WeaklyCompressible {
    pub eos: EquationOfState,
}

impl PressureSolver for WeaklyCompressible {
    fn name(&self) -> &'static str {
        "wcsph"
    }

    fn equation_of_state(&self) -> Option<EquationOfState> {
        Some(self.eos)
    }

    /// Not a Poisson solve: the engine evaluates [`EquationOfState::pressure`]
    /// on the carried density instead (see [`PressureSolver::equation_of_state`]).
    fn solve(&mut self, _problem: &PressureProblem, _p: &mut [f64]) -> Result<SolveStats, SolveError> {
        Err(SolveError::Malformed("the weakly compressible step has no Poisson equation to solve".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equations_of_state() {
        let lin = EquationOfState { sound_speed: 10.0, kind: EosKind::Linear, delta: 0.1 };
        assert_eq!(lin.pressure(1001.0, 1000.0), 100.0);
        let tait = EquationOfState { kind: EosKind::Tait { gamma: 7.0 }, ..lin };
        // Same slope at ρ0: dP/dρ = c0².
        let e = 1e-2;
        let slope = (tait.pressure(1000.0 + e, 1000.0) - tait.pressure(1000.0 - e, 1000.0)) / (2.0 * e);
        assert!((slope - 100.0).abs() < 1e-4, "{slope}");
        assert_eq!(tait.pressure(1000.0, 1000.0), 0.0);
        // density() inverts pressure().
        for e in [lin, tait] {
            let rho = e.density(250.0, 1000.0);
            assert!((e.pressure(rho, 1000.0) - 250.0).abs() < 1e-9, "{e:?}");
        }
    }
}
