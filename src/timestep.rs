//! Time-step limits (Morris et al. 1997, eqs. 9–11; Cummins & Rudman 1999):
//! viscous Δt ≤ C_ν h²/ν (C_ν = 0.125), advective Δt ≤ C_u h/|u|max
//! (C_u = 0.25), body force Δt ≤ C_f (h/|g|)^½ (C_f = 0.25), with h the
//! smallest smoothing length and ν the largest kinematic viscosity; for the
//! weakly compressible step also the acoustic limit Δt ≤ C_u h/c0
//! (Monaghan 1992).

/// The coefficients of the three limits (case file `[time]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtCoefficients {
    pub viscous: f64,
    pub cfl: f64,
    pub force: f64,
    /// C of the elastic-wave limit Δt ≤ C h/c_p of solids.
    pub elastic: f64,
}

impl Default for DtCoefficients {
    fn default() -> Self {
        DtCoefficients { viscous: 0.125, cfl: 0.25, force: 0.25, elastic: 0.25 }
    }
}

/// The individual limits (s); `f64::INFINITY` where a limit does not apply.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtLimits {
    pub viscous: f64,
    pub advective: f64,
    pub body_force: f64,
    pub acoustic: f64,
    /// Elastic-wave limit of the solids (set by the caller; ∞ without solids).
    pub elastic: f64,
}

impl DtLimits {
    /// `sound_speed` is 0 for the projection step (no acoustic limit).
    pub fn new(c: &DtCoefficients, h_min: f64, nu_max: f64, speed_max: f64, force_max: f64, sound_speed: f64) -> Self {
        let lim = |num: f64, den: f64| if den > 0.0 { num / den } else { f64::INFINITY };
        DtLimits {
            viscous: lim(c.viscous * h_min * h_min, nu_max),
            advective: lim(c.cfl * h_min, speed_max),
            body_force: if force_max > 0.0 { c.force * (h_min / force_max).sqrt() } else { f64::INFINITY },
            acoustic: lim(c.cfl * h_min, sound_speed),
            elastic: f64::INFINITY,
        }
    }
    pub fn min(&self) -> f64 {
        self.viscous.min(self.advective).min(self.body_force).min(self.acoustic).min(self.elastic)
    }
    /// The fluid's own step: every limit but the elastic one.
    pub fn fluid(&self) -> f64 {
        self.viscous.min(self.advective).min(self.body_force).min(self.acoustic)
    }
    /// Name of the limit that binds.
    pub fn binding(&self) -> &'static str {
        let m = self.min();
        if m == self.viscous {
            "viscous"
        } else if m == self.advective {
            "advective (CFL)"
        } else if m == self.body_force {
            "body force"
        } else if m == self.acoustic {
            "acoustic"
        } else {
            "elastic waves"
        }
    }
}

impl std::fmt::Display for DtLimits {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let show = |v: f64| {
            if v.is_finite() { format!("{v:.4e} s") } else { "none".into() }
        };
        write!(
            f,
            "viscous {}, advective {}, body force {}, acoustic {}, elastic {} -> {} binds",
            show(self.viscous),
            show(self.advective),
            show(self.body_force),
            show(self.acoustic),
            show(self.elastic),
            self.binding()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morris_poiseuille_limit() {
        // L = 1 mm, 40 across: h = 25 µm, ν = 1e-6: viscous limit 0.125 h²/ν = 7.8125e-5 s.
        let l = DtLimits::new(&DtCoefficients::default(), 2.5e-5, 1e-6, 0.0, 1e-4, 0.0);
        assert!((l.viscous - 7.8125e-5).abs() < 1e-12);
        assert_eq!(l.advective, f64::INFINITY);
        assert_eq!(l.binding(), "viscous");
    }
}
