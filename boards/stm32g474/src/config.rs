//! The drive's design, from firmware-core directly (no link): SPEC motors (gear 100, 48 V,
//! 20 A), the paper arm, 16384-count encoders, loops at 2π·1 kHz / 2π·50 Hz / 2π·10 Hz, cascade
//! structure holding the power-up position. Joint angles count from the power-up position (no
//! homing); soft limits ±3 rad around it. Every derived quantity (gains, limits, fault
//! thresholds) comes from [`ArmDesign::config`], the same function the host simulator calls.

use firmware_core::design::{ArmDesign, JointDesign};

use crate::bridge::PWM_HZ;

/// Bus voltage the loops are designed for, V.
pub const BUS_VOLTAGE: f32 = 48.0;
/// Current limit, A.
pub const CURRENT_LIMIT: f32 = 20.0;

/// One joint of this board: the SPEC joint with ±3 rad soft limits.
pub const JOINT: JointDesign = JointDesign {
    bus_voltage: BUS_VOLTAGE,
    current_limit: CURRENT_LIMIT,
    position_limits: (-3.0, 3.0),
    ..JointDesign::SPEC_DEFAULT
};

/// The design (validated by `ArmDesign::servo` at start).
pub fn design() -> ArmDesign {
    ArmDesign {
        tick_period: 1.0 / PWM_HZ as f32,
        joints: [JOINT; 2],
        ..ArmDesign::spec_default()
    }
}
