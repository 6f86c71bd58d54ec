//! The search domain (open or periodic axes, minimum image) and the errors of a refused search.

use std::fmt;

/// Axis-aligned domain description for neighbour search.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Domain {
    /// For each axis (0 = x, 1 = y): Some((lo, hi)) when the axis is periodic with period hi - lo.
    pub periodic: [Option<(f64, f64)>; 2],
}

impl Domain {
    /// Minimum-image displacement component along `axis`: returns d wrapped into [-L/2, L/2) when periodic, else d.
    ///
    /// For `|d| < 1.5 L` (in particular for the difference of two coordinates
    /// inside the box) the result is exact and `min_image(-d) == -min_image(d)`
    /// except at `d = ±L/2`, which both map to `-L/2`. Non-finite `d` is returned
    /// unchanged.
    #[inline]
    pub fn min_image(&self, axis: usize, d: f64) -> f64 {
        match self.periodic[axis] {
            None => d,
            Some((lo, hi)) => {
                let l = hi - lo;
                let half = 0.5 * l;
                if d >= -half && d < half {
                    d
                } else if d >= half && d < 1.5 * l {
                    d - l
                } else if d < -half && d > -1.5 * l {
                    d + l
                } else {
                    min_image_far(d, l, half)
                }
            }
        }
    }

    /// Wrap a coordinate into [lo, hi) when the axis is periodic; identity otherwise.
    ///
    /// Coordinates already inside `[lo, hi)` and non-finite coordinates are
    /// returned unchanged.
    #[inline]
    pub fn wrap(&self, axis: usize, x: f64) -> f64 {
        match self.periodic[axis] {
            None => x,
            Some((lo, hi)) => {
                if (x >= lo && x < hi) || !x.is_finite() {
                    return x;
                }
                let l = hi - lo;
                if !(l > 0.0 && l.is_finite()) {
                    return x;
                }
                let mut r = x - l * ((x - lo) / l).floor();
                if r >= hi {
                    r -= l;
                }
                if r < lo {
                    r += l;
                }
                if r >= lo && r < hi {
                    r
                } else {
                    // Only reachable through rounding at the seam, where hi ≡ lo.
                    lo
                }
            }
        }
    }
}

/// [`Domain::min_image`] of both axes with each axis' constants worked out
/// once: the same value bit for bit (the same comparisons and the same one
/// subtraction or addition), without the match on the axis kind per call
/// (an open axis has L/2 = ∞, so neither comparison holds) and, with both
/// axes open, without any test per pair. What the pair loops use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MinImage {
    domain: Domain,
    /// (L, L/2) per axis: the period and its half on a periodic axis, (0, ∞) on an open one.
    period: [(f64, f64); 2],
    /// Both axes open: the separation is the plain difference.
    open: bool,
}

impl Default for MinImage {
    fn default() -> Self {
        MinImage::new(Domain::default())
    }
}

impl MinImage {
    pub fn new(domain: Domain) -> Self {
        MinImage {
            domain,
            open: domain.periodic.iter().all(Option::is_none),
            period: domain.periodic.map(|p| match p {
                Some((lo, hi)) => (hi - lo, 0.5 * (hi - lo)),
                None => (0.0, f64::INFINITY),
            }),
        }
    }

    /// The domain the constants are of.
    pub fn domain(&self) -> Domain {
        self.domain
    }

    /// L/2 per axis (∞ on an open axis): `sep` returns a difference d as it
    /// is exactly when −L/2 ≤ d < L/2 on both axes.
    #[inline]
    pub fn halves(&self) -> (f64, f64) {
        (self.period[0].1, self.period[1].1)
    }

    /// (min_image(0, d.0), min_image(1, d.1)).
    #[inline(always)]
    pub fn sep(&self, d: (f64, f64)) -> (f64, f64) {
        if self.open { d } else { (self.axis(0, d.0), self.axis(1, d.1)) }
    }

    #[inline(always)]
    fn axis(&self, axis: usize, d: f64) -> f64 {
        let (l, half) = self.period[axis];
        if d >= half {
            if d < 1.5 * l { d - l } else { self.far(axis, d) }
        } else if d < -half {
            if d > -1.5 * l { d + l } else { self.far(axis, d) }
        } else {
            d
        }
    }

    /// More than 1.5 periods apart (not reached for positions inside the box).
    #[cold]
    #[inline(never)]
    fn far(&self, axis: usize, d: f64) -> f64 {
        self.domain.min_image(axis, d)
    }
}

/// Slow path of [`Domain::min_image`] for displacements of more than 1.5 periods.
#[cold]
fn min_image_far(d: f64, l: f64, half: f64) -> f64 {
    if !(d.is_finite() && l > 0.0 && l.is_finite()) {
        return d;
    }
    let mut r = d - l * ((d + half) / l).floor();
    if r >= half {
        r -= l;
    }
    if r < -half {
        r += l;
    }
    if r >= -half && r < half { r } else { -half }
}

/// Why a neighbour search was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NeighbourError {
    /// A periodic axis shorter than 2 * the largest support radius (minimum image would be ambiguous).
    /// Also returned when the periodic bounds are not finite or `hi <= lo`.
    PeriodTooShort { axis: usize, period: f64, support: f64 },
    /// A non-finite coordinate or smoothing length, with the particle index.
    NonFinite { particle: usize },
    /// A particle outside [lo, hi) on a periodic axis.
    OutsidePeriodicBox { particle: usize, axis: usize, value: f64 },
    /// The neighbour list would hold more entries than a `u32` offset can address.
    TooManyPairs { pairs: u64 },
}

fn axis_name(axis: usize) -> &'static str {
    match axis {
        0 => "x",
        1 => "y",
        _ => "?",
    }
}

impl fmt::Display for NeighbourError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            NeighbourError::PeriodTooShort { axis, period, support } => write!(
                f,
                "the periodic {} axis has period {period}, but it must be finite and at least twice \
                 the kernel support radius kappa*max(h) = {support} (otherwise the minimum image is \
                 ambiguous); enlarge the periodic box or reduce the smoothing length",
                axis_name(axis)
            ),
            NeighbourError::NonFinite { particle } => {
                write!(f, "particle {particle} has a non-finite position or smoothing length (NaN or infinity)")
            }
            NeighbourError::OutsidePeriodicBox { particle, axis, value } => write!(
                f,
                "particle {particle} has {} = {value}, outside the periodic range [lo, hi) of that \
                 axis; wrap positions into the box (Domain::wrap) before the neighbour search",
                axis_name(axis)
            ),
            NeighbourError::TooManyPairs { pairs } => write!(
                f,
                "the neighbour list would hold {pairs} entries, more than the limit of {}; the \
                 support radius kappa*h is far too large for this many particles",
                u32::MAX
            ),
        }
    }
}

impl std::error::Error for NeighbourError {}
