//! Supervision by residuals (SPEC section 9): quantities that are near zero while the drive's
//! models hold, low-passed and compared with a threshold every tick.
//!
//! The electrical residual of one axis, from what the drive has (`u` the voltage applied over
//! the last tick, `i` measured, `q` the encoder angle), averaged over the tick:
//!
//! ```text
//! r_e = u_{k-1} - R (i_k + i_{k-1})/2 - L (i_k - i_{k-1})/h - Ke N (q_k - q_{k-1})/h
//! ```
//!
//! A frozen encoder (q stops while the motor turns) moves it by `Ke N w` at once (5.6 V per
//! rad/s of joint speed with the SPEC motor), a current-sensor offset `δ` by `-R δ`. Through
//! the first-order filter `y += (h/τ)(r - y)` the two difference terms telescope to
//! `(L/τ)(i_k - ī)` and `(Ke N/τ)(q_k - q̄)`, so the ADC noise that makes `L di/dt` jump by
//! volts per tick, and the one-count steps of `Δq/h` (0.43 V per tick), are left at hundredths
//! of a volt. The encoder's mean speed over the tick has no lag; a PLL's speed lags by
//! `2 q̈ / ω` and would put volts into the residual on every fast move.

use crate::error::{ConfigError, check};
use crate::math::abs;

/// A low-passed residual and its trip level.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ResidualConfig {
    /// Trip level on the filtered residual's magnitude (the residual's unit), `> 0`.
    pub threshold: f32,
    /// Time constant τ of the first-order filter, s, `> 0`.
    pub time_constant: f32,
}

impl ResidualConfig {
    /// Validate both fields.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.threshold, "threshold")?;
        check::positive(self.time_constant, "time_constant")?;
        Ok(())
    }
}

/// A first-order filter `y += a (r - y)`, `a = min(h/τ, 1)`, with its threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ResidualFilter {
    a: f32,
    threshold: f32,
    y: f32,
}

impl ResidualFilter {
    /// The filter for `cfg` (validated by the caller) updated every `h` s.
    pub fn new(cfg: &ResidualConfig, h: f32) -> Self {
        let a = h / cfg.time_constant;
        Self {
            a: if a < 1.0 { a } else { 1.0 },
            threshold: cfg.threshold,
            y: 0.0,
        }
    }

    /// Feed one residual sample; `true` when the filtered magnitude exceeds the threshold.
    /// A non-finite sample is not taken in (the non-finite checks report it).
    ///
    /// ```
    /// use firmware_core::fault::{ResidualConfig, ResidualFilter};
    /// let mut f = ResidualFilter::new(&ResidualConfig { threshold: 1.0, time_constant: 2e-3 }, 50e-6);
    /// // a 2 V step crosses 1 V after τ ln 2 = 1.39 ms: the 28th tick (1 - (1 - 1/40)^k > 0.5)
    /// let k = (1..100).find(|_| f.update(2.0)).unwrap();
    /// assert_eq!(k, 28);
    /// ```
    pub fn update(&mut self, r: f32) -> bool {
        if r.is_finite() {
            // bounded so that the filter cannot overflow to ±∞ (and then NaN, which would
            // never trip again): 1e6 is far above any threshold
            let r = crate::math::clamp(r, -1e6, 1e6);
            self.y += self.a * (r - self.y);
        }
        self.above()
    }

    /// Whether the filtered magnitude is above the threshold.
    pub fn above(&self) -> bool {
        abs(self.y) > self.threshold
    }

    /// The filtered residual.
    pub const fn value(&self) -> f32 {
        self.y
    }

    /// Forget the history (the residual was not observable, e.g. the bridge was off).
    pub fn reset(&mut self) {
        self.y = 0.0;
    }
}

/// The electrical residual `r_e` of the module doc, V: `u` the voltage applied over the last
/// tick (V), `(i0, i1)` the current (A) at its two ends, `w` the encoder's mean joint speed
/// over it `(q_k - q_{k-1}) / h` (rad/s), `r` (ohm), `l_over_h` = `L/h` (ohm), `back_emf` =
/// `Ke N` (V s/rad).
///
/// ```
/// use firmware_core::fault::residual::armature_residual;
/// // SPEC motor holding 10 A at 1 rad/s: u = R i + Ke N w = 6 + 5.6 V, residual 0
/// let r = armature_residual(11.6, (10.0, 10.0), 1.0, 0.6, 1.4e-3 / 50e-6, 5.6);
/// assert!(r.abs() < 1e-5);
/// // the encoder freezes: w reads 0, the residual is the back-EMF the encoder misses
/// let r = armature_residual(11.6, (10.0, 10.0), 0.0, 0.6, 1.4e-3 / 50e-6, 5.6);
/// assert!((r - 5.6).abs() < 1e-5);
/// ```
pub fn armature_residual(
    u: f32,
    (i0, i1): (f32, f32),
    w: f32,
    r: f32,
    l_over_h: f32,
    back_emf: f32,
) -> f32 {
    u - r * 0.5 * (i0 + i1) - l_over_h * (i1 - i0) - back_emf * w
}
