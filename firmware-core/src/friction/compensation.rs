//! Friction compensation for a servo loop: which model, fed by which velocity and error.
//!
//! The compensator's output `F̂` (force or torque) is added to the loop's torque feedforward.
//! The choices a drive has to make, and their defaults:
//!
//! * model: none, a static model ([`StaticFriction`]) or the LuGre observer;
//! * velocity: [`VelocitySource::Measured`] (the loop's feedback velocity: measured, or the PLL
//!   estimate when the measurement has none), [`VelocitySource::Estimated`] (always the PLL
//!   estimate from position) or [`VelocitySource::Reference`] (the velocity reference). The
//!   constructors' defaults: `Reference` for the static model (a smooth feedforward that does
//!   not chatter on encoder noise around zero speed), `Measured` for the observer (the bristle
//!   state is driven by the real sliding velocity, and the 1995 stability argument uses it);
//! * observer error: [`ErrorSource::Position`] (`e = q - q_ref`, the 1995 choice; zero outside
//!   position mode) or [`ErrorSource::Velocity`] (`e = w - w_ref`, for velocity mode).

use super::StaticFriction;
use super::lugre::{LugreParams, Scheme};
use super::observer::{LugreObserver, ObserverConfig, ObserverState};
use crate::error::ConfigError;

/// Which velocity drives the compensator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum VelocitySource {
    /// The loop's feedback velocity.
    Measured,
    /// The tracking-PLL estimate from the position measurement.
    Estimated,
    /// The velocity reference.
    Reference,
}

/// Which tracking error drives the observer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ErrorSource {
    /// `q - q_ref` (rad), zero outside position mode.
    Position,
    /// `w - w_ref` (rad/s).
    Velocity,
}

/// Friction compensation configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum CompensationConfig {
    /// No compensation.
    None,
    /// A static model.
    Static {
        /// The model.
        model: StaticFriction,
        /// Its velocity input.
        velocity: VelocitySource,
    },
    /// The LuGre observer.
    Lugre {
        /// The observer.
        observer: ObserverConfig,
        /// Its velocity input.
        velocity: VelocitySource,
        /// Its error input.
        error: ErrorSource,
    },
}

impl CompensationConfig {
    /// A static model fed by the velocity reference.
    pub const fn static_model(model: StaticFriction) -> Self {
        Self::Static {
            model,
            velocity: VelocitySource::Reference,
        }
    }

    /// The LuGre observer with gain `k` (ZOH update), fed by the measured velocity and the
    /// position error.
    pub const fn lugre(params: LugreParams, gain: f32) -> Self {
        Self::Lugre {
            observer: ObserverConfig {
                params,
                gain,
                scheme: Scheme::Zoh,
            },
            velocity: VelocitySource::Measured,
            error: ErrorSource::Position,
        }
    }
}

/// What the compensator may read in one update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CompensationInputs {
    /// Feedback velocity.
    pub measured: f32,
    /// PLL velocity estimate.
    pub estimated: f32,
    /// Velocity reference.
    pub reference: f32,
    /// `q - q_ref`, or 0 outside position mode.
    pub position_error: f32,
    /// `w - w_ref`.
    pub velocity_error: f32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
enum Model {
    None,
    Static(StaticFriction),
    Lugre(LugreObserver, ErrorSource),
}

/// Validated compensator for one update period.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Compensator {
    model: Model,
    velocity: VelocitySource,
}

impl Compensator {
    /// Validate `cfg` for update period `h` (s).
    pub fn new(cfg: &CompensationConfig, h: f32) -> Result<Self, ConfigError> {
        Ok(match *cfg {
            CompensationConfig::None => Self {
                model: Model::None,
                velocity: VelocitySource::Measured,
            },
            CompensationConfig::Static { model, velocity } => {
                model.validate()?;
                Self {
                    model: Model::Static(model),
                    velocity,
                }
            }
            CompensationConfig::Lugre {
                observer,
                velocity,
                error,
            } => Self {
                model: Model::Lugre(LugreObserver::new(&observer, h)?, error),
                velocity,
            },
        })
    }

    /// `F̂` for this update. O(1), no panic.
    pub fn update(&self, state: &mut ObserverState, x: &CompensationInputs) -> f32 {
        let v = match self.velocity {
            VelocitySource::Measured => x.measured,
            VelocitySource::Estimated => x.estimated,
            VelocitySource::Reference => x.reference,
        };
        match self.model {
            Model::None => 0.0,
            Model::Static(m) => m.force(v),
            Model::Lugre(obs, source) => {
                let e = match source {
                    ErrorSource::Position => x.position_error,
                    ErrorSource::Velocity => x.velocity_error,
                };
                obs.update(state, v, e).force
            }
        }
    }
}
