//! DC motor and gearbox parameters and the conversions the servo loops need (SPEC section 1).
//!
//! ```text
//! L di/dt     = u - R i - Ke w_m                 (armature)
//! Jm dw_m/dt  = Kt i - bm w_m - T_load / N       (motor shaft; w_m = N w_joint)
//! tau_joint   = N Kt i                           (ideal gearbox, ratio N)
//! ```
//!
//! Joint-side quantities (rad, rad/s, N m) are what the cascade regulates; motor-side ones appear
//! only in the conversions here.

use crate::error::{ConfigError, check};

/// Parameters of a brushed DC motor behind an ideal gearbox.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MotorParams {
    /// Armature resistance R in ohm.
    pub resistance: f32,
    /// Armature inductance L in H.
    pub inductance: f32,
    /// Torque constant Kt in N m/A (motor side).
    pub torque_constant: f32,
    /// Back-EMF constant Ke in V s/rad (motor side).
    pub back_emf_constant: f32,
    /// Rotor inertia Jm in kg m^2.
    pub rotor_inertia: f32,
    /// Viscous friction bm of the motor bearing in N m s/rad (motor side).
    pub viscous_friction: f32,
    /// Gear ratio N = motor speed / joint speed, `> 0`.
    pub gear_ratio: f32,
}

impl MotorParams {
    /// The SPEC defaults: R = 0.6 ohm, L = 1.4 mH, Kt = Ke = 0.056, Jm = 3.66e-5 kg m^2,
    /// bm = 0, N = 100.
    pub const SPEC_DEFAULT: Self = Self {
        resistance: 0.6,
        inductance: 1.4e-3,
        torque_constant: 0.056,
        back_emf_constant: 0.056,
        rotor_inertia: 3.66e-5,
        viscous_friction: 0.0,
        gear_ratio: 100.0,
    };

    /// Check every field: all finite; R, L, Kt, Ke, Jm, N `> 0`; bm `>= 0`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.resistance, "resistance")?;
        check::positive(self.inductance, "inductance")?;
        check::positive(self.torque_constant, "torque_constant")?;
        check::positive(self.back_emf_constant, "back_emf_constant")?;
        check::positive(self.rotor_inertia, "rotor_inertia")?;
        check::non_negative(self.viscous_friction, "viscous_friction")?;
        check::positive(self.gear_ratio, "gear_ratio")?;
        Ok(())
    }

    /// Joint torque per ampere, `N Kt` in N m/A.
    pub fn joint_torque_constant(&self) -> f32 {
        self.gear_ratio * self.torque_constant
    }

    /// Current for a joint torque: `i = tau / (N Kt)`, A.
    ///
    /// ```
    /// use firmware_core::motor::MotorParams;
    /// let m = MotorParams::SPEC_DEFAULT;
    /// assert!((m.current_for_torque(112.0) - 20.0).abs() < 1e-4);
    /// ```
    pub fn current_for_torque(&self, tau: f32) -> f32 {
        tau / self.joint_torque_constant()
    }

    /// Joint torque of a current: `tau = N Kt i`, N m.
    pub fn torque_for_current(&self, i: f32) -> f32 {
        self.joint_torque_constant() * i
    }

    /// Back-EMF at a joint speed: `e = Ke N w_joint`, V.
    ///
    /// ```
    /// use firmware_core::motor::MotorParams;
    /// assert!((MotorParams::SPEC_DEFAULT.back_emf(1.0) - 5.6).abs() < 1e-5);
    /// ```
    pub fn back_emf(&self, joint_speed: f32) -> f32 {
        self.back_emf_constant * self.gear_ratio * joint_speed
    }

    /// Motor shaft speed of a joint speed, `w_m = N w_joint`, rad/s.
    pub fn motor_speed(&self, joint_speed: f32) -> f32 {
        self.gear_ratio * joint_speed
    }

    /// Rotor inertia reflected to the joint, `N^2 Jm`, kg m^2.
    pub fn reflected_inertia(&self) -> f32 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia
    }

    /// Electrical time constant `L / R`, s (2.33 ms for the defaults).
    pub fn electrical_time_constant(&self) -> f32 {
        self.inductance / self.resistance
    }

    /// Mechanical time constant of the unloaded motor, `R Jm / (Kt Ke)`, s (7.0 ms for the defaults).
    pub fn mechanical_time_constant(&self) -> f32 {
        self.resistance * self.rotor_inertia / (self.torque_constant * self.back_emf_constant)
    }

    /// No-load joint speed at armature voltage `u`, `u / (Ke N)`, rad/s.
    pub fn no_load_speed(&self, u: f32) -> f32 {
        u / (self.back_emf_constant * self.gear_ratio)
    }
}
