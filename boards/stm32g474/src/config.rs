//! The drive's configuration, in the same primitive form a host sends over the link
//! ([`servo_link::message::Setup`]) and derived by the same code: SPEC motors (gear 100, 48 V,
//! 20 A), the paper arm, 16384-count encoders, cascade structure holding the power-up position.
//! Joint angles count from the power-up position (no homing); soft limits ±3 rad around it.

use firmware_core::arm::Arm;
use firmware_core::motor::MotorParams;
use servo_link::message::{CompensationSetup, FaultSetup, MotorSetup, ReferenceSetup, Setup};

use crate::bridge::PWM_HZ;

/// Bus voltage the loops are designed for, V.
pub const BUS_VOLTAGE: f32 = 48.0;
/// Current limit, A.
pub const CURRENT_LIMIT: f32 = 20.0;

/// The setup (validated by `Setup::servo_config` and `ArmServo::new` at start).
pub fn setup() -> Setup {
    let m = MotorParams::SPEC_DEFAULT;
    let arm = Arm::<f32>::paper();
    let [p1, p2, _, p4] = arm.coefficients();
    let reflected = m.reflected_inertia();
    let tau = core::f32::consts::TAU;
    let top_speed = BUS_VOLTAGE / (m.back_emf_constant * m.gear_ratio);
    Setup {
        tick_period: 1.0 / PWM_HZ as f32,
        velocity_divider: 4,
        position_divider: 20,
        motor: MotorSetup::from(m),
        current_limit: CURRENT_LIMIT,
        bus_voltage: BUS_VOLTAGE,
        velocity_limit: 0.8 * top_speed,
        bandwidth: [tau * 1000.0, tau * 50.0, tau * 10.0],
        joint_inertia: [
            p1 + 2.0 * firmware_core::math::abs(p2) + reflected,
            p4 + reflected,
        ],
        faults: FaultSetup {
            current_trip: 1.5 * CURRENT_LIMIT,
            current_sustained: 0.9 * CURRENT_LIMIT,
            sustained_ticks: PWM_HZ,
            following_error: 0.2,
            overspeed: 0.95 * top_speed,
            bus_voltage: (0.5 * BUS_VOLTAGE, 1.25 * BUS_VOLTAGE),
            position_limits: (-3.0, 3.0),
        },
        gains: [None; 6],
        computed_torque: false,
        computed_torque_bandwidth: tau * 5.0,
        compensation: CompensationSetup::None,
        observer_gain: 10.0,
        friction_model: [None; 2],
        friction_adaptation: None,
        encoder_counts: 16384,
        pll_bandwidth: 1000.0,
        origin: [0.0; 2],
        arm: (
            arm.coefficients(),
            arm.gravity_coefficients(),
            arm.lengths(),
        ),
        reference: ReferenceSetup::Step {
            from: [0.0; 2],
            to: [0.0; 2],
            at: 0.0,
        },
    }
}
