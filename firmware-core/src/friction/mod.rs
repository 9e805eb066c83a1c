//! Friction: the Stribeck curve, static compensation models, the dynamic LuGre model and its
//! observer (SPEC section 3; Canudas de Wit, Olsson, Åström, Lischinsky, IEEE TAC 1995; Åström
//! and Canudas de Wit, IEEE Control Systems Magazine 2008).
//!
//! Units are whatever the caller uses consistently: N, m, m/s for a sliding mass (the classic
//! 1995 set) or N m, rad, rad/s for a joint. Every model is validated at construction and its
//! update is O(1) and panic-free.
//!
//! | module | what |
//! |---|---|
//! | this one | [`Stribeck`] curve `g(v)` and [`StaticFriction`] compensation models |
//! | [`lugre`] | the LuGre model with its exact zero-order-hold (or backward Euler) state update |
//! | [`observer`] | the 1995 bristle-state observer and the compensation force `F̂` |
//! | [`adaptation`] | the on-line friction-level adaptation `dθ̂/dt = -γ (ė + λ e) F̂` (1997) |
//! | [`compensation`] | the selectable compensator a servo loop adds to its torque feedforward |

pub mod adaptation;
pub mod compensation;
pub mod lugre;
pub mod observer;

use crate::error::{ConfigError, check};
use crate::math::{abs, exp, powf, tanh};

/// The Stribeck curve `g(v) = Fc + (Fs - Fc) exp(-|v/vs|^alpha)` (force units).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Stribeck {
    /// Coulomb level Fc, `> 0`.
    pub coulomb: f32,
    /// Stiction level Fs, `>= Fc`.
    pub stiction: f32,
    /// Stribeck velocity vs, `> 0`.
    pub stribeck_velocity: f32,
    /// Shape exponent alpha, `> 0` (2 is the common choice and has a fast path).
    pub alpha: f32,
}

impl Stribeck {
    /// Validate: finite, `0 < Fc <= Fs`, `vs > 0`, `alpha > 0`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let fc = check::positive(self.coulomb, "coulomb")?;
        check::positive(self.stiction, "stiction")?;
        check::require(self.stiction >= fc, "stiction")?;
        check::positive(self.stribeck_velocity, "stribeck_velocity")?;
        check::positive(self.alpha, "alpha")?;
        Ok(())
    }

    /// `g(v)`, between `Fc` and `Fs`.
    ///
    /// ```
    /// use firmware_core::friction::Stribeck;
    /// let s = Stribeck { coulomb: 1.0, stiction: 1.5, stribeck_velocity: 0.001, alpha: 2.0 };
    /// assert_eq!(s.g(0.0), 1.5);
    /// assert!((s.g(0.001) - (1.0 + 0.5 * (-1.0f32).exp())).abs() < 1e-6);
    /// assert!((s.g(-1.0) - 1.0).abs() < 1e-6);
    /// ```
    #[inline]
    pub fn g(&self, v: f32) -> f32 {
        self.g_at_ratio(abs(v / self.stribeck_velocity))
    }

    /// `g` at the speed ratio `r = |v| / vs` (for callers that hoist the division).
    #[inline]
    pub fn g_at_ratio(&self, r: f32) -> f32 {
        let e = if self.alpha == 2.0 {
            r * r
        } else {
            powf(r, self.alpha)
        };
        // e^-24 = 3.8e-11: beyond it the Stribeck term is below half an f32 ulp of g for any
        // Fs/Fc < 790, so the exponential (60+ instructions on an M4) is skipped exactly
        if e > 24.0 {
            return self.coulomb;
        }
        self.coulomb + (self.stiction - self.coulomb) * exp(-e)
    }

    /// Steady-state friction with viscous coefficient `sigma2`: `g(v) sgn(v) + sigma2 v`.
    pub fn steady_state(&self, v: f32, sigma2: f32) -> f32 {
        self.g(v) * crate::math::signum0(v) + sigma2 * v
    }
}

/// Static (memoryless) friction models for compensation, with a smooth zero-velocity transition
/// `tanh(v / band)` in place of `sgn(v)` so that a compensator does not chatter on noise.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum StaticFriction {
    /// `F = Fc tanh(v/band) + fv v`.
    CoulombViscous {
        /// Coulomb level Fc, `>= 0`.
        coulomb: f32,
        /// Viscous coefficient fv, `>= 0`.
        viscous: f32,
        /// Transition velocity band, `> 0`.
        band: f32,
    },
    /// `F = g(v) tanh(v/band) + fv v` with the Stribeck curve `g`.
    Stribeck {
        /// The curve.
        curve: Stribeck,
        /// Viscous coefficient fv, `>= 0`.
        viscous: f32,
        /// Transition velocity band, `> 0`.
        band: f32,
    },
}

impl StaticFriction {
    /// Validate every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            Self::CoulombViscous {
                coulomb,
                viscous,
                band,
            } => {
                check::non_negative(*coulomb, "coulomb")?;
                check::non_negative(*viscous, "viscous")?;
                check::positive(*band, "band")?;
            }
            Self::Stribeck {
                curve,
                viscous,
                band,
            } => {
                curve.validate()?;
                check::non_negative(*viscous, "viscous")?;
                check::positive(*band, "band")?;
            }
        }
        Ok(())
    }

    /// Friction force at velocity `v`.
    ///
    /// ```
    /// use firmware_core::friction::StaticFriction;
    /// let f = StaticFriction::CoulombViscous { coulomb: 0.3, viscous: 0.1, band: 1e-3 };
    /// assert!((f.force(1.0) - 0.4).abs() < 1e-6);
    /// assert_eq!(f.force(0.0), 0.0);
    /// assert!((f.force(-2.0) + 0.5).abs() < 1e-6);
    /// ```
    #[inline]
    pub fn force(&self, v: f32) -> f32 {
        match *self {
            Self::CoulombViscous {
                coulomb,
                viscous,
                band,
            } => coulomb * tanh(v / band) + viscous * v,
            Self::Stribeck {
                curve,
                viscous,
                band,
            } => curve.g(v) * tanh(v / band) + viscous * v,
        }
    }
}
