//! The `[motor]` section: each joint's motor and gearbox, the bus, the plant's cogging and
//! winding temperature.

use firmware_core::joint::Joint;
use firmware_core::motor::MotorParams;
use serde::{Deserialize, Serialize};

use super::PerJoint;
use crate::plant::arm_plant::{Cogging, Thermal};

/// Motor and gearbox parameters (SPEC defaults; any field may be omitted). Each drive
/// parameter is one number for both joints or an array `[shoulder, elbow]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Motor {
    /// Ohm.
    pub resistance: PerJoint,
    /// H.
    pub inductance: PerJoint,
    /// N m/A.
    pub torque_constant: PerJoint,
    /// V s/rad.
    pub back_emf_constant: PerJoint,
    /// kg m^2.
    pub rotor_inertia: PerJoint,
    /// N m s/rad (motor side).
    pub viscous_friction: PerJoint,
    /// Gear ratio.
    pub gear_ratio: PerJoint,
    /// Bus voltage, V (one bus feeds both bridges).
    pub bus_voltage: f64,
    /// Current limit, A.
    pub current_limit: PerJoint,
    /// Cogging, if any (one table for both motors or `[shoulder, elbow]`).
    pub cogging: Option<PerJoint<Cogging>>,
    /// Winding thermal model, if any (one table for both motors or `[shoulder, elbow]`).
    pub thermal: Option<PerJoint<Thermal>>,
}

impl Motor {
    /// Joint `j`'s motor and gearbox as firmware-core's parameters (f32).
    pub fn params(&self, j: Joint) -> MotorParams {
        let f = |p: &PerJoint| p.get(j) as f32;
        MotorParams {
            resistance: f(&self.resistance),
            inductance: f(&self.inductance),
            torque_constant: f(&self.torque_constant),
            back_emf_constant: f(&self.back_emf_constant),
            rotor_inertia: f(&self.rotor_inertia),
            viscous_friction: f(&self.viscous_friction),
            gear_ratio: f(&self.gear_ratio),
        }
    }

    /// Joint `j`'s joint torque per ampere `N Kt`, N m/A.
    pub fn joint_torque_constant(&self, j: Joint) -> f64 {
        self.gear_ratio.get(j) * self.torque_constant.get(j)
    }
}

impl Default for Motor {
    /// firmware-core's [`MotorParams::SPEC_DEFAULT`], 48 V, 20 A.
    fn default() -> Self {
        let m = MotorParams::SPEC_DEFAULT;
        let both = |x: f32| PerJoint::Both(x.into());
        Self {
            resistance: both(m.resistance),
            inductance: both(m.inductance),
            torque_constant: both(m.torque_constant),
            back_emf_constant: both(m.back_emf_constant),
            rotor_inertia: both(m.rotor_inertia),
            viscous_friction: both(m.viscous_friction),
            gear_ratio: both(m.gear_ratio),
            bus_voltage: 48.0,
            current_limit: PerJoint::Both(20.0),
            cogging: None,
            thermal: None,
        }
    }
}
