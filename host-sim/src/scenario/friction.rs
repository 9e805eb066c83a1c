//! The `[friction]` section: the plant's joint friction and the firmware's compensation.

use firmware_core::joint::Joint;
use serde::{Deserialize, Serialize};

use super::joint_index;

/// A named friction set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionSet {
    /// No friction.
    None,
    /// The first seed's joint set (soft bristles).
    Paper,
    /// The paper's levels with sigma0 = 1e4 N m/rad.
    Stiff,
}

/// Friction compensation in the firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CompensationKind {
    /// None.
    None,
    /// Static Stribeck model on the reference velocity.
    Static,
    /// LuGre observer.
    Lugre,
}

/// Friction section.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// The plant's joint friction.
    pub plant: FrictionSet,
    /// The friction set the firmware's compensation assumes (default: the plant's, or `stiff`
    /// for a friction-free plant).
    pub model: Option<FrictionSet>,
    /// Compensation.
    pub compensation: CompensationKind,
    /// LuGre observer gain k, 1/s.
    #[serde(default = "gain")]
    pub observer_gain: f64,
    /// Per-joint parameter sets (e.g. from `servo-sim identify`) that replace `model` for the
    /// compensation of that joint.
    #[serde(default)]
    pub identified: Vec<IdentifiedFriction>,
    /// On-line adaptation of the friction level of the LuGre compensation (computed-torque
    /// structure); none if absent.
    #[serde(default)]
    pub adaptation: Option<Adaptation>,
}

/// Friction-level adaptation: `dθ/dt = -gain (ė + lambda e) F̂`, `θ ∈ [0, max]` from `initial`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Adaptation {
    /// γ, 1/(N m rad).
    pub gain: f64,
    /// λ, 1/s.
    pub lambda: f64,
    /// θ_max.
    #[serde(default = "two")]
    pub max: f64,
    /// θ(0).
    #[serde(default = "unit")]
    pub initial: f64,
}

fn two() -> f64 {
    2.0
}

fn unit() -> f64 {
    1.0
}

/// A joint's LuGre parameters, as `servo-sim identify` writes them.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedFriction {
    /// The joint, by index (0 shoulder, 1 elbow).
    #[serde(with = "joint_index")]
    pub joint: Joint,
    /// sigma0.
    pub sigma0: f64,
    /// sigma1.
    pub sigma1: f64,
    /// sigma2.
    pub sigma2: f64,
    /// Fc.
    pub coulomb: f64,
    /// Fs.
    pub stiction: f64,
    /// vs.
    pub stribeck_velocity: f64,
}

impl IdentifiedFriction {
    /// Joint `joint`'s entry for `p` (alpha 2 and constant damping, as `identify` fits them).
    pub fn from_params(joint: Joint, p: &firmware_core::friction::lugre::LugreParams) -> Self {
        let c = &p.curve;
        Self {
            joint,
            sigma0: p.sigma0.into(),
            sigma1: p.sigma1.into(),
            sigma2: p.sigma2.into(),
            coulomb: c.coulomb.into(),
            stiction: c.stiction.into(),
            stribeck_velocity: c.stribeck_velocity.into(),
        }
    }

    /// As firmware-core parameters.
    pub fn params(&self) -> firmware_core::friction::lugre::LugreParams {
        firmware_core::friction::lugre::LugreParams {
            sigma0: self.sigma0 as f32,
            sigma1: self.sigma1 as f32,
            sigma2: self.sigma2 as f32,
            curve: firmware_core::friction::Stribeck {
                coulomb: self.coulomb as f32,
                stiction: self.stiction as f32,
                stribeck_velocity: self.stribeck_velocity as f32,
                alpha: 2.0,
            },
            damping_velocity: None,
        }
    }
}

fn gain() -> f64 {
    10.0
}
