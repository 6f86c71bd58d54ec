//! Body force per unit mass, per axis g_i(t) = a_i + b_i sin(2π t / T_i) (m/s²).

/// One axis of the body force.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Signal {
    pub a: f64,
    pub b: f64,
    /// Period T (s); ignored when b = 0.
    pub period: f64,
}

impl Signal {
    pub fn constant(a: f64) -> Self {
        Signal { a, b: 0.0, period: 1.0 }
    }
    pub fn at(&self, t: f64) -> f64 {
        if self.b == 0.0 { self.a } else { self.a + self.b * (2.0 * std::f64::consts::PI * t / self.period).sin() }
    }
    /// Largest |g| over time.
    pub fn max_abs(&self) -> f64 {
        self.a.abs() + self.b.abs()
    }
}

/// The body force on the fluid.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyForce {
    pub x: Signal,
    pub y: Signal,
}

impl BodyForce {
    pub fn at(&self, t: f64) -> [f64; 2] {
        [self.x.at(t), self.y.at(t)]
    }
    pub fn max_abs(&self) -> f64 {
        self.x.max_abs().hypot(self.y.max_abs())
    }
}
