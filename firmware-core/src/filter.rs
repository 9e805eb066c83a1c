//! Second-order IIR filters (biquads) for the loops: a notch of given centre, width and depth
//! and a second-order low-pass, designed by the bilinear transform with prewarping.
//!
//! A filter is a validated, immutable [`Biquad`] (five coefficients, `a0 = 1`) and a mutable
//! [`BiquadState`] (two numbers), run in Direct Form II transposed:
//!
//! ```text
//! y = b0 x + s1 ;   s1 <- b1 x - a1 y + s2 ;   s2 <- b2 x - a2 y
//! H(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)
//! ```
//!
//! **Design.** With `T` the sample time and `t = tan(π f T)` the prewarped frequency, the
//! analog prototype in `p = s / (2/T)` (so that `p = j t` at the digital frequency `f`) is
//!
//! ```text
//! notch:     H(p) = (p² + 2 g ζ t0 p + t0²) / (p² + 2 ζ t0 p + t0²),   g = 10^(-depth/20)
//! low-pass:  H(p) = t0² / (p² + (t0 / Q) p + t0²)
//! ```
//!
//! and `p = (1 - z^-1) / (1 + z^-1)` gives the coefficients. The centre (corner) `f0` is
//! exact: `|H(f0)| = g` for the notch, `Q` for the low-pass (`-3.01 dB` at `Q = 1/√2`); both
//! pass DC with gain 1. The notch's `width` is the distance, Hz, between its two `-3 dB`
//! frequencies `f1 < f0 < f2`, exact in the digital response: they are placed with
//! `f2 - f1 = width` and `tan(π f1 T) tan(π f2 T) = t0²` (the bilinear images of an analog
//! pair symmetric in `log Ω`), and the prototype's `-3 dB` points, where
//! `(t0/t - t/t0)² = 4 ζ² (1 - 2 g²)`, fix `ζ = (t2 - t1) / (2 t0 √(1 - 2 g²))`. So the depth
//! must exceed `20 log10 √2 = 3.01 dB` (a notch shallower than that has no `-3 dB` points).
//! The design runs once, in `f64`.
//!
//! **What f32 holds.** The coefficients run in `f32`, so the design is validated on the
//! rounded ones: the poles of `z² + a1 z + a2` are inside the unit circle iff `|a2| < 1` and
//! `|a1| < 1 + a2` (the stability triangle), and both are required with the margin
//! [`STABILITY_MARGIN`]: `1 - |a2| >= m` (the pole radius `√a2`, named `width` for a notch,
//! `q` for a low-pass) and `1 + a2 - |a1| >= m` (the poles' distance from `z = ±1`, named
//! `frequency`). For a prototype `p² + c1 p + t0²` the two distances from `z = ±1` are
//! `4 t0² / a0` and `4 / a0` (`a0 = 1 + c1 + t0²`): the first, the DC gain's denominator
//! `1 + a1 + a2`, is about `4 t0²` for a low corner, and each `f32` coefficient (`|a1| < 2`)
//! is rounded by at most `2^-24`, so the margin `1e-4` keeps the DC gain within
//! `2 · 2^-24 / 1e-4 = 0.12 %` of 1 (a 0.1 Hz low-pass at 5 kHz has `1 + a1 + a2 = 1.6e-8`,
//! below one rounding: an integrator, or an unstable filter). At 5 kHz this admits a
//! Butterworth low-pass from 7.99 Hz and any filter up to `0.4984 fs` (`4 / t0² >= 1e-4`,
//! `t0 <= 200`); a notch's pole radius, `1 - a2 ≈ 2π W T / √(1 - 2 g²)`, admits widths from
//! `W = 1e-4 √(1 - 2 g²) / (2π T)`, 0.079 Hz at 5 kHz for 20 dB. The quality factor is also
//! at least [`MIN_Q`].
//!
//! **Faults.** [`Biquad::update`] is O(1) and cannot panic. A non-finite input, or an output
//! that is not finite, resets the state to zero and is returned as it is (NaN stays NaN), so
//! the caller's fault handling sees it and the filter does not stay poisoned.
//!
//! ```
//! use firmware_core::filter::{Biquad, BiquadState, FilterConfig};
//! // a 20 dB notch at 250 Hz, 100 Hz wide, in a 5 kHz loop
//! let notch = Biquad::new(
//!     &FilterConfig::Notch { frequency: 250.0, width: 100.0, depth: 20.0 },
//!     200e-6,
//! )
//! .unwrap();
//! assert!((notch.magnitude(250.0, 200e-6) - 0.1).abs() < 1e-4); // -20 dB at the centre
//! assert!((notch.magnitude(0.0, 200e-6) - 1.0).abs() < 1e-5); // unity at DC
//! let mut s = BiquadState::default();
//! notch.settle(&mut s, 2.0);
//! assert!((notch.update(&mut s, 2.0) - 2.0).abs() < 1e-5); // settled on a constant
//! ```

use crate::error::{ConfigError, check};

/// Smallest notch depth, dB: above `20 log10 √2` so that the `-3 dB` points exist.
pub const MIN_NOTCH_DEPTH_DB: f32 = 3.1;

/// Largest notch depth, dB.
pub const MAX_NOTCH_DEPTH_DB: f32 = 120.0;

/// Largest low-pass quality factor.
pub const MAX_Q: f32 = 50.0;

/// Smallest low-pass quality factor: below it the two real poles lie more than
/// `(1/q)² = 100` apart and the filter is a first-order one with a far second pole.
pub const MIN_Q: f32 = 0.1;

/// The least distance of the `f32` coefficients from the stability triangle's edges,
/// `1 - |a2|` and `1 + a2 - |a1|` (module doc, "What f32 holds").
pub const STABILITY_MARGIN: f64 = 1e-4;

/// What a filter is to do. Validated by [`Biquad::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum FilterConfig {
    /// A notch.
    Notch {
        /// Centre frequency `f0`, Hz, in `(0, 0.4999 fs)`.
        frequency: f32,
        /// Distance between the `-3 dB` frequencies, Hz, `> 0` and below `0.4999 fs` (and
        /// wide enough for the margin of the module doc's "What f32 holds").
        width: f32,
        /// Attenuation at the centre, dB, in `[3.1, 120]`.
        depth: f32,
    },
    /// A second-order low-pass.
    LowPass {
        /// Corner frequency `f0`, Hz, in `(0, 0.4999 fs)`.
        frequency: f32,
        /// Quality factor `Q` (`|H(f0)| = Q`; `1/√2` for Butterworth), in `[0.1, 50]`.
        q: f32,
    },
}

/// Validated biquad coefficients, `a0 = 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Biquad {
    b: [f32; 3],
    a: [f32; 2],
}

/// A biquad's state (Direct Form II transposed), zero at rest.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BiquadState {
    s1: f32,
    s2: f32,
}

impl BiquadState {
    /// The state at rest.
    pub const fn new() -> Self {
        Self { s1: 0.0, s2: 0.0 }
    }

    /// Back to rest.
    pub const fn reset(&mut self) {
        *self = Self::new();
    }
}

/// The analog prototype in `p = s T / 2`: numerator and denominator, `[p², p, 1]`.
type Prototype = ([f64; 3], [f64; 3]);

impl Biquad {
    /// The filter `cfg` at sample time `sample_time` (s), designed as the module's doc says
    /// and validated on its `f32` coefficients ("What f32 holds"); an error names the field
    /// (`frequency`, `width`, `depth`, `q` or `sample_time`).
    ///
    /// ```
    /// use firmware_core::filter::{Biquad, FilterConfig};
    /// let lp = FilterConfig::LowPass { frequency: 3000.0, q: 0.7 };
    /// assert_eq!(Biquad::new(&lp, 200e-6).unwrap_err().field, "frequency"); // above 2.5 kHz
    /// // 0.1 Hz at 5 kHz: 1 + a1 + a2 = 1.6e-8 in f64, nothing in f32
    /// let slow = FilterConfig::LowPass { frequency: 0.1, q: 0.7 };
    /// assert_eq!(Biquad::new(&slow, 200e-6).unwrap_err().field, "frequency");
    /// ```
    pub fn new(cfg: &FilterConfig, sample_time: f32) -> Result<Self, ConfigError> {
        let h = f64::from(check::positive(sample_time, "sample_time")?);
        // just below Nyquist: `tan(π f T)` stays finite whatever the rounding of `T`
        let nyquist = 0.4999 / h;
        let centre = |f: f32| -> Result<f64, ConfigError> {
            let f = f64::from(check::positive(f, "frequency")?);
            check::require(f < nyquist, "frequency")?;
            Ok(f)
        };
        let (num, den): Prototype = match *cfg {
            FilterConfig::Notch {
                frequency,
                width,
                depth,
            } => {
                let f0 = centre(frequency)?;
                let w = f64::from(check::positive(width, "width")?);
                let depth = check::within(depth, MIN_NOTCH_DEPTH_DB, MAX_NOTCH_DEPTH_DB, "depth")?;
                let g = libm::pow(10.0, -f64::from(depth) / 20.0);
                let t0 = libm::tan(core::f64::consts::PI * f0 * h);
                let tw = libm::tan(core::f64::consts::PI * w * h);
                // t1 (t1 + tw) = t0² (1 - t1 tw): tan(π f1 T) tan(π (f1 + W) T) = t0²
                let b = tw * (1.0 + t0 * t0);
                let t1 = 0.5 * (libm::sqrt(b * b + 4.0 * t0 * t0) - b);
                // the upper edge below Nyquist: tan(π f2 T) finite and positive
                check::require(w < nyquist && t1 * tw < 1.0, "width")?;
                let t2 = t0 * t0 / t1;
                let zeta = (t2 - t1) / (2.0 * t0 * libm::sqrt(1.0 - 2.0 * g * g));
                (
                    [1.0, 2.0 * g * zeta * t0, t0 * t0],
                    [1.0, 2.0 * zeta * t0, t0 * t0],
                )
            }
            FilterConfig::LowPass { frequency, q } => {
                let f0 = centre(frequency)?;
                let q = f64::from(check::within(q, MIN_Q, MAX_Q, "q")?);
                let t0 = libm::tan(core::f64::consts::PI * f0 * h);
                ([0.0, 0.0, t0 * t0], [1.0, t0 / q, t0 * t0])
            }
        };
        let coefficients = Self::bilinear(num, den);
        // a design f32 cannot hold (a corner far below the sample rate) is out of range
        check::require(
            coefficients
                .b
                .iter()
                .chain(&coefficients.a)
                .all(|c| c.is_finite()),
            "frequency",
        )?;
        // the poles f32 holds, inside the stability triangle with the margin
        let [a1, a2] = coefficients.a.map(f64::from);
        let radius_field = match cfg {
            FilterConfig::Notch { .. } => "width",
            FilterConfig::LowPass { .. } => "q",
        };
        check::require(1.0 - libm::fabs(a2) >= STABILITY_MARGIN, radius_field)?;
        check::require(1.0 + a2 - libm::fabs(a1) >= STABILITY_MARGIN, "frequency")?;
        Ok(coefficients)
    }

    /// `p = (1 - z^-1)/(1 + z^-1)` in `(n2 p² + n1 p + n0)/(d2 p² + d1 p + d0)`:
    /// `b = [n2 + n1 + n0, 2 (n0 - n2), n2 - n1 + n0]`, likewise `a`, both over `a0`.
    fn bilinear(n: [f64; 3], d: [f64; 3]) -> Self {
        let z = |c: [f64; 3]| [c[0] + c[1] + c[2], 2.0 * (c[2] - c[0]), c[0] - c[1] + c[2]];
        let (b, a) = (z(n), z(d));
        let inv = 1.0 / a[0];
        Self {
            b: [
                (b[0] * inv) as f32,
                (b[1] * inv) as f32,
                (b[2] * inv) as f32,
            ],
            a: [(a[1] * inv) as f32, (a[2] * inv) as f32],
        }
    }

    /// The pass-through filter, `H = 1`.
    pub const IDENTITY: Self = Self {
        b: [1.0, 0.0, 0.0],
        a: [0.0, 0.0],
    };

    /// The coefficients `([b0, b1, b2], [a1, a2])` of `H(z)` (module doc), `a0 = 1`.
    pub const fn coefficients(&self) -> ([f32; 3], [f32; 2]) {
        (self.b, self.a)
    }

    /// The DC gain `(b0 + b1 + b2) / (1 + a1 + a2)`.
    pub fn dc_gain(&self) -> f32 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }

    /// One sample: `y = b0 x + s1`, `s1 <- b1 x - a1 y + s2`, `s2 <- b2 x - a2 y`. O(1), no
    /// panic; a non-finite `x` or `y` resets the state and is returned as it is.
    #[inline]
    pub fn update(&self, s: &mut BiquadState, x: f32) -> f32 {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let y = b0 * x + s.s1;
        if !y.is_finite() {
            s.reset();
            return if x.is_finite() { y } else { x };
        }
        s.s1 = b1 * x - a1 * y + s.s2;
        s.s2 = b2 * x - a2 * y;
        y
    }

    /// Preload `s` as if `x` had been the input forever (bumpless start on a held value):
    /// `y = G x` with the DC gain `G`, `s2 = b2 x - a2 y`, `s1 = (b1 + b2) x - (a1 + a2) y`.
    /// A non-finite `x` or a non-finite result resets the state instead.
    pub fn settle(&self, s: &mut BiquadState, x: f32) {
        let y = self.dc_gain() * x;
        let s2 = self.b[2] * x - self.a[1] * y;
        let s1 = (self.b[1] + self.b[2]) * x - (self.a[0] + self.a[1]) * y;
        if s1.is_finite() && s2.is_finite() {
            *s = BiquadState { s1, s2 };
        } else {
            s.reset();
        }
    }

    /// `|H(e^{jωT})|` at `frequency` (Hz) for sample time `sample_time` (s), evaluated in
    /// `f64` from the coefficients (for tests, tuning and telemetry; not for a control tick).
    pub fn magnitude(&self, frequency: f32, sample_time: f32) -> f32 {
        let wt = 2.0 * core::f64::consts::PI * f64::from(frequency) * f64::from(sample_time);
        let (c1, s1) = (libm::cos(wt), -libm::sin(wt));
        let (c2, s2) = (libm::cos(2.0 * wt), -libm::sin(2.0 * wt));
        let b = self.b.map(f64::from);
        let a = self.a.map(f64::from);
        let nr = b[0] + b[1] * c1 + b[2] * c2;
        let ni = b[1] * s1 + b[2] * s2;
        let dr = 1.0 + a[0] * c1 + a[1] * c2;
        let di = a[0] * s1 + a[1] * s2;
        libm::sqrt((nr * nr + ni * ni) / (dr * dr + di * di)) as f32
    }
}

/// Most filters in a [`FilterChain`].
pub const MAX_FILTERS: usize = 2;

/// Up to [`MAX_FILTERS`] biquads in series, each optional: `y = H_1(H_0(x))`, an empty slot
/// passing its input.
///
/// ```
/// use firmware_core::filter::{FilterChain, FilterChainState, FilterConfig};
/// let cfg = [None, Some(FilterConfig::LowPass { frequency: 500.0, q: 0.707 })];
/// let chain = FilterChain::new(&cfg, 200e-6).unwrap();
/// assert!(!chain.is_empty());
/// let mut s = FilterChainState::default();
/// chain.settle(&mut s, 1.5);
/// assert!((chain.update(&mut s, 1.5) - 1.5).abs() < 1e-5);
/// let bad = [Some(FilterConfig::LowPass { frequency: 500.0, q: -1.0 }), None];
/// let e = FilterChain::new(&bad, 200e-6).unwrap_err();
/// assert_eq!((e.scope, e.field), (Some("filters[0]"), "q"));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FilterChain {
    stages: [Option<Biquad>; MAX_FILTERS],
}

/// A [`FilterChain`]'s state, at rest by default.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FilterChainState {
    stages: [BiquadState; MAX_FILTERS],
}

impl FilterChainState {
    /// Every stage at rest.
    pub const fn reset(&mut self) {
        *self = Self {
            stages: [BiquadState::new(); MAX_FILTERS],
        };
    }
}

impl FilterChain {
    /// The chain that passes its input.
    pub const EMPTY: Self = Self {
        stages: [None; MAX_FILTERS],
    };

    /// Validate each configured stage at sample time `sample_time` (s); an error is scoped
    /// `filters[k]`.
    pub fn new(
        cfg: &[Option<FilterConfig>; MAX_FILTERS],
        sample_time: f32,
    ) -> Result<Self, ConfigError> {
        Self::new_scoped(cfg, sample_time, &["filters[0]", "filters[1]"])
    }

    /// [`FilterChain::new`] with stage `k`'s error scoped `scopes[k]` (e.g.
    /// `current_filters[1]`).
    pub fn new_scoped(
        cfg: &[Option<FilterConfig>; MAX_FILTERS],
        sample_time: f32,
        scopes: &[&'static str; MAX_FILTERS],
    ) -> Result<Self, ConfigError> {
        let mut stages = [None; MAX_FILTERS];
        for ((stage, c), scope) in stages.iter_mut().zip(cfg).zip(scopes) {
            if let Some(c) = c {
                *stage = Some(Biquad::new(c, sample_time).map_err(|e| e.within(scope))?);
            }
        }
        Ok(Self { stages })
    }

    /// No stage configured.
    pub fn is_empty(&self) -> bool {
        self.stages.iter().all(Option::is_none)
    }

    /// One sample through every stage ([`Biquad::update`]). O(1), no panic.
    #[inline]
    pub fn update(&self, s: &mut FilterChainState, x: f32) -> f32 {
        let mut y = x;
        for (f, st) in self.stages.iter().zip(s.stages.iter_mut()) {
            if let Some(f) = f {
                y = f.update(st, y);
            }
        }
        y
    }

    /// Each stage settled on the constant its predecessor passes for a held `x`
    /// ([`Biquad::settle`]).
    pub fn settle(&self, s: &mut FilterChainState, x: f32) {
        let mut y = x;
        for (f, st) in self.stages.iter().zip(s.stages.iter_mut()) {
            if let Some(f) = f {
                f.settle(st, y);
                y *= f.dc_gain();
            }
        }
    }

    /// `|H|` of the chain at `frequency` (Hz), the product of the stages' ([`Biquad::magnitude`]).
    pub fn magnitude(&self, frequency: f32, sample_time: f32) -> f32 {
        self.stages
            .iter()
            .flatten()
            .map(|f| f.magnitude(frequency, sample_time))
            .product()
    }
}

#[cfg(test)]
mod tests;
