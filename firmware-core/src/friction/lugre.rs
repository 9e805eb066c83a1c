//! The LuGre dynamic friction model with an unconditionally stable discrete state update.
//!
//! ```text
//! dz/dt = v - sigma0 |v| / g(v) z                 (bristle deflection z)
//! F     = sigma0 z + sigma1(v) dz/dt + sigma2 v,   sigma1(v) = sigma1 exp(-(v/vd)^2) (optional)
//! ```
//!
//! With `v` held over a step `h` the state equation is linear, `dz/dt = u - a z` with
//! `a = sigma0 |v| / g(v) >= 0` and input `u = v`, and has the exact zero-order-hold solution
//!
//! ```text
//! z_{k+1} = z_ss + (z_k - z_ss) exp(-a h),   z_ss = u / a = sgn(v) g(v) / sigma0
//!         = z_k + h (u - a z_k) φ(a h),      φ(x) = (1 - e^{-x}) / x,  φ(0) = 1
//! ```
//!
//! ([`Scheme::Zoh`]): a convex combination of `z_k` and `z_ss`, so it is stable for any `h` and
//! never leaves `max(|z_k|, g(v)/sigma0)`; the second form, with `expm1` or a series for small
//! `a h`, keeps full precision as `a h -> 0` (where it becomes `z_k + h v`). Explicit Euler, by
//! contrast, is unstable once `a h > 2` (at 1 kHz with the 1995 set: `|v| > 0.02 m/s`).
//! [`Scheme::BackwardEuler`] `z_{k+1} = (z_k + h u)/(1 + a h)` is the cheaper stable alternative
//! (first-order transient, no exponential).
//!
//! The force uses `dz/dt` evaluated at the new state, `u - a z_{k+1}`, which is zero in steady
//! sliding, so the steady-state force is exactly `g(v) sgn(v) + sigma2 v`.

use super::Stribeck;
use crate::error::{ConfigError, check};
use crate::math::{abs, clamp, exp, one_minus_exp_neg, sqrt};

/// State-update scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Scheme {
    /// Exact zero-order-hold solution (default).
    #[default]
    Zoh,
    /// Backward (implicit) Euler.
    BackwardEuler,
}

/// LuGre parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LugreParams {
    /// Bristle stiffness sigma0 (force per displacement), `> 0`.
    pub sigma0: f32,
    /// Bristle damping sigma1 (force per velocity), `>= 0`.
    pub sigma1: f32,
    /// Viscous coefficient sigma2 (force per velocity), `>= 0`.
    pub sigma2: f32,
    /// Stribeck curve (Fc, Fs, vs, alpha).
    pub curve: Stribeck,
    /// Velocity vd of the damping roll-off `sigma1 exp(-(v/vd)^2)` (2008, property 4); `None` for
    /// constant damping.
    pub damping_velocity: Option<f32>,
}

impl LugreParams {
    /// The 1995 paper's single-mass set (m = 1 kg): sigma0 = 1e5 N/m, sigma1 = sqrt(1e5) N s/m,
    /// sigma2 = 0.4 N s/m, Fc = 1 N, Fs = 1.5 N, vs = 0.001 m/s.
    pub const CLASSIC_1995: Self = Self {
        sigma0: 1e5,
        sigma1: 316.227_77,
        sigma2: 0.4,
        curve: Stribeck {
            coulomb: 1.0,
            stiction: 1.5,
            stribeck_velocity: 0.001,
            alpha: 2.0,
        },
        damping_velocity: None,
    };

    /// The first seed's joint set (Table 2): sigma0 = 0.5 N m/rad, sigma1 = 0.1, sigma2 = 0.3,
    /// Fc = 0.285 N m, Fs = 0.335 N m, vs = 0.001 rad/s. Very soft (0.67 rad of presliding).
    pub const PAPER_JOINT: Self = Self {
        sigma0: 0.5,
        sigma1: 0.1,
        sigma2: 0.3,
        curve: Stribeck {
            coulomb: 0.285,
            stiction: 0.335,
            stribeck_velocity: 0.001,
            alpha: 2.0,
        },
        damping_velocity: None,
    };

    /// The paper's joint levels with a stiff bristle: sigma0 = 1e4 N m/rad and
    /// `sigma1 = 2 sqrt(sigma0 J) - sigma2` (critically damped presliding with inertia `J`,
    /// kg m^2), floored at 0.
    pub fn stiff_joint(inertia: f32) -> Self {
        let sigma0 = 1e4;
        let sigma2 = Self::PAPER_JOINT.sigma2;
        Self {
            sigma0,
            sigma1: (2.0 * sqrt(sigma0 * inertia) - sigma2).max(0.0),
            ..Self::PAPER_JOINT
        }
    }

    /// Validate every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.sigma0, "sigma0")?;
        check::non_negative(self.sigma1, "sigma1")?;
        check::non_negative(self.sigma2, "sigma2")?;
        self.curve.validate()?;
        if let Some(vd) = self.damping_velocity {
            check::positive(vd, "damping_velocity")?;
        }
        Ok(())
    }

    /// Passivity margin of `v -> F` with constant damping (2008, eq. 7):
    /// `sigma2 - sigma1 (Fs - Fc) / Fc`; the map is passive iff it is positive. Reported, not
    /// enforced: the classic 1995 set is not passive (margin -157.7).
    pub fn passivity_margin(&self) -> f32 {
        let c = &self.curve;
        self.sigma2 - self.sigma1 * (c.stiction - c.coulomb) / c.coulomb
    }

    /// Whether the passivity condition `sigma2 > sigma1 (Fs - Fc)/Fc` holds.
    pub fn is_passive(&self) -> bool {
        self.passivity_margin() > 0.0
    }

    /// Largest bristle deflection the model can reach, `Fs / sigma0`.
    pub fn max_deflection(&self) -> f32 {
        self.curve.stiction / self.sigma0
    }
}

/// One update's result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrictionOutput {
    /// Friction force (or torque), opposing positive velocity when positive.
    pub force: f32,
    /// Bristle state after the update.
    pub z: f32,
    /// `dz/dt` at the new state.
    pub zdot: f32,
}

/// Mutable LuGre state: the bristle deflection.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LugreState {
    /// Bristle deflection z (displacement units).
    pub z: f32,
}

/// Validated LuGre model discretised for a step `h`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Lugre {
    p: LugreParams,
    h: f32,
    scheme: Scheme,
    z_max: f32,
    /// `1 / vs`, hoisted out of the step.
    inv_vs: f32,
}

impl Lugre {
    /// Validate `params` and fix the step `h` (s) and the scheme.
    pub fn new(params: &LugreParams, h: f32, scheme: Scheme) -> Result<Self, ConfigError> {
        params.validate()?;
        let h = check::positive(h, "sample_time")?;
        Ok(Self {
            p: *params,
            h,
            scheme,
            z_max: params.max_deflection(),
            inv_vs: 1.0 / params.curve.stribeck_velocity,
        })
    }

    /// The parameters.
    pub const fn params(&self) -> &LugreParams {
        &self.p
    }

    /// Step h, s.
    pub const fn sample_time(&self) -> f32 {
        self.h
    }

    /// `a = sigma0 |v| / g(v)`, 1/s.
    #[inline]
    fn rate(&self, v: f32) -> f32 {
        let speed = abs(v);
        self.p.sigma0 * speed / self.p.curve.g_at_ratio(speed * self.inv_vs)
    }

    /// Advance `dz/dt = u - a z` over one step with the configured scheme; the result is kept
    /// within `±limit` (the true LuGre state never reaches it; this only guards rounding and the
    /// observer's correction term).
    #[inline]
    pub(crate) fn advance(&self, z: f32, u: f32, a: f32, limit: f32) -> f32 {
        let h = self.h;
        let x = a * h;
        let next = match self.scheme {
            // φ(x) = 1 - x/2 + x^2/6 - ..., truncation below 1e-10 relative for x < 1e-3
            Scheme::Zoh if x < 1e-3 => z + h * (u - a * z) * (1.0 - x * (0.5 - x * (1.0 / 6.0))),
            // e^-24 = 3.8e-11 is below f32 resolution: the state is at its steady value
            Scheme::Zoh if x > 24.0 => u / a,
            Scheme::Zoh => z + (u / a - z) * one_minus_exp_neg(x),
            Scheme::BackwardEuler => (z + h * u) / (1.0 + x),
        };
        clamp(next, -limit, limit)
    }

    /// `sigma1(v)`.
    #[inline]
    fn damping(&self, v: f32) -> f32 {
        match self.p.damping_velocity {
            Some(vd) => {
                let r = v / vd;
                self.p.sigma1 * exp(-r * r)
            }
            None => self.p.sigma1,
        }
    }

    /// `F = sigma0 z + sigma1(v) zdot + sigma2 v`.
    #[inline]
    pub(crate) fn output(&self, z: f32, zdot: f32, v: f32) -> FrictionOutput {
        FrictionOutput {
            force: self.p.sigma0 * z + self.damping(v) * zdot + self.p.sigma2 * v,
            z,
            zdot,
        }
    }

    /// One step at velocity `v` held over the step. O(1), no panic; a non-finite `v` leaves the
    /// state unchanged and returns the force at `v = 0`.
    ///
    /// ```
    /// use firmware_core::friction::lugre::{Lugre, LugreParams, LugreState, Scheme};
    /// let m = Lugre::new(&LugreParams::CLASSIC_1995, 1e-3, Scheme::Zoh).unwrap();
    /// let mut s = LugreState::default();
    /// // sliding at 0.1 m/s: a h = 1e5 · 0.1 / 1 · 1e-3 = 10, so z reaches z_ss within e^-10
    /// // per step, and the force is the steady-state g(v) + sigma2 v = 1.0 + 0.04 N
    /// m.step(&mut s, 0.1);
    /// let out = m.step(&mut s, 0.1);
    /// assert!((out.force - 1.04).abs() < 1e-5);
    /// assert!((out.z - 1.0 / 1e5).abs() < 1e-10);
    /// ```
    pub fn step(&self, state: &mut LugreState, v: f32) -> FrictionOutput {
        let v = if v.is_finite() { v } else { 0.0 };
        let a = self.rate(v);
        let z = self.advance(state.z, v, a, self.z_max);
        state.z = z;
        self.output(z, v - a * z, v)
    }

    /// Steady-state force `g(v) sgn(v) + sigma2 v`.
    pub fn steady_state_force(&self, v: f32) -> f32 {
        self.p.curve.steady_state(v, self.p.sigma2)
    }

    /// `a = sigma0 |v| / g(v)` for the observer.
    #[inline]
    pub(crate) fn rate_at(&self, v: f32) -> f32 {
        self.rate(v)
    }

    /// `Fs / sigma0`.
    pub(crate) const fn z_max(&self) -> f32 {
        self.z_max
    }
}
