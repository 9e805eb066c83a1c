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
    /// The drive's motor as identified (`servo-sim identify --motor`,
    /// `[motor.identified.shoulder]`, `[motor.identified.elbow]`): the drive designs its loops
    /// and models from it, the plant keeps the fields above.
    #[serde(skip_serializing_if = "IdentifiedMotors::is_empty")]
    pub identified: IdentifiedMotors,
}

/// One joint's identified motor: what the drive takes instead of `[motor]`'s values.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedMotor {
    /// Ohm (at the thermal model's reference temperature where the drive has one).
    pub resistance: f64,
    /// H.
    pub inductance: f64,
    /// N m/A.
    pub torque_constant: f64,
    /// V s/rad.
    pub back_emf_constant: f64,
    /// kg m^2.
    pub rotor_inertia: f64,
    /// N m s/rad (motor side).
    pub viscous_friction: f64,
}

/// The identified motors, per joint.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedMotors {
    /// The shoulder's.
    pub shoulder: Option<IdentifiedMotor>,
    /// The elbow's.
    pub elbow: Option<IdentifiedMotor>,
}

impl IdentifiedMotors {
    /// Joint `j`'s, if identified.
    pub const fn get(&self, j: Joint) -> Option<IdentifiedMotor> {
        match j {
            Joint::Shoulder => self.shoulder,
            Joint::Elbow => self.elbow,
        }
    }

    /// Neither joint identified.
    pub const fn is_empty(&self) -> bool {
        self.shoulder.is_none() && self.elbow.is_none()
    }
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

    /// Joint `j`'s motor as the drive knows it: the identified one where
    /// `[motor.identified.<joint>]` gives it (gear ratio from `[motor]`), else [`Motor::params`].
    pub fn drive_params(&self, j: Joint) -> MotorParams {
        let m = self.params(j);
        match self.identified.get(j) {
            Some(i) => MotorParams {
                resistance: i.resistance as f32,
                inductance: i.inductance as f32,
                torque_constant: i.torque_constant as f32,
                back_emf_constant: i.back_emf_constant as f32,
                rotor_inertia: i.rotor_inertia as f32,
                viscous_friction: i.viscous_friction as f32,
                ..m
            },
            None => m,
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
            identified: IdentifiedMotors::default(),
        }
    }
}
