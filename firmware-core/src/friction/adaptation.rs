//! On-line adaptation of the friction level (Canudas de Wit & Lischinsky, 1997): the
//! compensation is `θ̂ F̂` with the observer's `F̂` ([`super::observer`]), and `θ̂` follows the
//! tracking error so that friction the plant does not have is not injected.

use crate::error::{ConfigError, check};

/// On-line adaptation of the friction level (Canudas de Wit & Lischinsky, 1997): the
/// compensation is `θ̂ F̂` with the observer's `F̂`, and `θ̂` follows the tracking error,
///
/// ```text
/// s = ė + λ e,   dθ̂/dt = -γ s F̂,   θ̂ ∈ [0, θ_max]
/// ```
///
/// (from `V = ½ D s² + θ̃²/(2γ)`: the term `θ̃ F̂ s` of the error dynamics cancels). A model
/// that assumes friction the plant does not have (`θ = 0`) is driven to zero instead of acting
/// as a disturbance, and one that is off in level converges to the true one. Updated at the
/// observer's rate by forward Euler on `θ̂`, projected onto its range.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LevelAdaptationConfig {
    /// Adaptation gain γ, 1/(N m rad), `> 0`.
    pub gain: f32,
    /// Error weight λ of `s = ė + λ e`, 1/s, `>= 0`.
    pub lambda: f32,
    /// Upper bound θ_max of the level, `> 0` (1 is the model's level).
    pub max: f32,
    /// Initial level θ̂(0), in `[0, max]`.
    pub initial: f32,
}

/// Validated level adaptation for one step size.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LevelAdaptation {
    gamma_h: f32,
    lambda: f32,
    max: f32,
    initial: f32,
}

impl LevelAdaptation {
    /// Validate `cfg` for step `h` (s).
    pub fn new(cfg: &LevelAdaptationConfig, h: f32) -> Result<Self, ConfigError> {
        let h = check::positive(h, "step")?;
        let gamma = check::positive(cfg.gain, "gain")?;
        let lambda = check::non_negative(cfg.lambda, "lambda")?;
        let max = check::positive(cfg.max, "max")?;
        let initial = check::within(cfg.initial, 0.0, max, "initial")?;
        Ok(Self {
            gamma_h: gamma * h,
            lambda,
            max,
            initial,
        })
    }

    /// The initial level.
    pub const fn initial(&self) -> f32 {
        self.initial
    }

    /// One step: the model force `f` (N m) and the tracking errors `e = q - q_d` (rad),
    /// `ė` (rad/s) update `theta`; returns the compensation `θ̂ f` (with the updated θ̂).
    /// Non-finite inputs leave `theta` unchanged.
    ///
    /// ```
    /// use firmware_core::friction::adaptation::{LevelAdaptation, LevelAdaptationConfig};
    /// let a = LevelAdaptation::new(
    ///     &LevelAdaptationConfig { gain: 100.0, lambda: 10.0, max: 2.0, initial: 1.0 }, 1e-3,
    /// ).unwrap();
    /// let mut theta = a.initial();
    /// // the joint runs ahead (e > 0) while the model pushes forward: the level drops
    /// let out = a.update(&mut theta, 2.0, 1e-3, 0.0);
    /// assert!((theta - (1.0 - 1e-3 * 100.0 * (10.0 * 1e-3) * 2.0)).abs() < 1e-6);
    /// assert!((out - theta * 2.0).abs() < 1e-6);
    /// ```
    #[inline]
    pub fn update(&self, theta: &mut f32, f: f32, e: f32, ed: f32) -> f32 {
        let s = ed + self.lambda * e;
        let next = *theta - self.gamma_h * s * f;
        if next.is_finite() {
            *theta = crate::math::clamp(next, 0.0, self.max);
        }
        *theta * f
    }
}
