//! The 1995 LuGre friction observer and the compensation force it gives.
//!
//! The bristle state cannot be measured, so it is estimated with the position tracking error
//! `e = x - x_d` fed back through a gain `k > 0`:
//!
//! ```text
//! dẑ/dt = v - sigma0 |v| / g(v) ẑ - k e
//! F̂     = sigma0 ẑ + sigma1(v) dẑ/dt + sigma2 v
//! ```
//!
//! `F̂` is added to the control as feedforward. The update is the same stable zero-order-hold
//! solution as the model's ([`Lugre`]) with input `u = v - k e`; `ẑ` is kept within the
//! physical range `±Fs/sigma0` of the true state.

use super::lugre::{FrictionOutput, Lugre, LugreParams, Scheme};
use crate::error::{ConfigError, check};

/// Observer configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ObserverConfig {
    /// The friction model the observer assumes.
    pub params: LugreParams,
    /// Error gain k (1/s: velocity per unit of position error), `>= 0`.
    pub gain: f32,
    /// State-update scheme.
    pub scheme: Scheme,
}

/// Mutable observer state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ObserverState {
    /// Estimated bristle deflection ẑ.
    pub zhat: f32,
}

/// Validated observer for one step size.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LugreObserver {
    model: Lugre,
    k: f32,
}

impl LugreObserver {
    /// Validate `cfg` for step `h` (s).
    pub fn new(cfg: &ObserverConfig, h: f32) -> Result<Self, ConfigError> {
        let model = Lugre::new(&cfg.params, h, cfg.scheme)?;
        let k = check::non_negative(cfg.gain, "gain")?;
        Ok(Self { model, k })
    }

    /// The model.
    pub const fn model(&self) -> &Lugre {
        &self.model
    }

    /// One step with velocity `v` and position error `e = x - x_d`; returns `F̂`, `ẑ` and
    /// `dẑ/dt`. Non-finite inputs count as 0.
    ///
    /// ```
    /// use firmware_core::friction::lugre::{LugreParams, Scheme};
    /// use firmware_core::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
    /// let obs = LugreObserver::new(
    ///     &ObserverConfig { params: LugreParams::CLASSIC_1995, gain: 0.0, scheme: Scheme::Zoh }, 1e-3,
    /// ).unwrap();
    /// let mut s = ObserverState::default();
    /// // with k = 0 and steady sliding the estimate is the model's steady state: 1.04 N at 0.1 m/s
    /// obs.update(&mut s, 0.1, 0.0);
    /// let out = obs.update(&mut s, 0.1, 0.0);
    /// assert!((out.force - 1.04).abs() < 1e-5);
    /// ```
    pub fn update(&self, state: &mut ObserverState, v: f32, e: f32) -> FrictionOutput {
        let v = if v.is_finite() { v } else { 0.0 };
        let e = if e.is_finite() { e } else { 0.0 };
        let m = &self.model;
        let a = m.rate_at(v);
        let u = v - self.k * e;
        let z = m.advance(state.zhat, u, a, m.z_max());
        state.zhat = z;
        m.output(z, u - a * z, v)
    }
}
