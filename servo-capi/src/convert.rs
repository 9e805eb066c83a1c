//! Safe conversions between the C types and firmware-core's: field copies only; every design
//! rule and every check is firmware-core's.

use core::ffi::{CStr, c_char};

use firmware_core::ConfigError;
use firmware_core::ErrorKind;
use firmware_core::bridge::Bridge;
use firmware_core::cascade::{
    Cascade, CascadeConfig, Command, Measurement, Mode, Setpoint, Tuning,
};
use firmware_core::estimate::{Encoder, EncoderConfig, EncoderEstimate};
use firmware_core::fault::{Fault, FaultConfig, ResidualConfig};
use firmware_core::friction::Stribeck;
use firmware_core::friction::compensation::CompensationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::motor::MotorParams;

use crate::SERVO_FIELD_CAPACITY;
use crate::ffi::{
    ServoBridge, ServoEncoderDesign, ServoEncoderEstimate, ServoFault, ServoFaults, ServoFriction,
    ServoFrictionModel, ServoJointDesign, ServoLugre, ServoMeasurement, ServoMode, ServoMotor,
    ServoOutput, ServoResidual, ServoSetpoint, ServoStatus, ServoTuning,
};

/// A refusal: the status and the field's path, outermost first (`["motor", "resistance"]`).
pub(crate) type Refusal = (ServoStatus, [&'static str; 2]);

/// The status of a firmware-core error kind.
pub(crate) fn status(kind: ErrorKind) -> ServoStatus {
    match kind {
        ErrorKind::NonFinite => ServoStatus::NonFinite,
        ErrorKind::NonPositive => ServoStatus::NonPositive,
        ErrorKind::Negative => ServoStatus::Negative,
        ErrorKind::OutOfRange => ServoStatus::OutOfRange,
        ErrorKind::InvertedRange => ServoStatus::InvertedRange,
        _ => ServoStatus::Invalid,
    }
}

/// A firmware-core error as a refusal (scope, then field).
fn refusal(e: ConfigError) -> Refusal {
    (status(e.kind), [e.scope.unwrap_or(""), e.field])
}

/// `parts` joined by `.` (empty parts skipped), truncated to fit, NUL-terminated.
pub(crate) fn field_name(parts: &[&str]) -> [c_char; SERVO_FIELD_CAPACITY] {
    let mut out = [0 as c_char; SERVO_FIELD_CAPACITY];
    let mut bytes = parts
        .iter()
        .filter(|p| !p.is_empty())
        .enumerate()
        .flat_map(|(k, p)| {
            let dot: &[u8] = if k == 0 { b"" } else { b"." };
            dot.iter().chain(p.as_bytes())
        });
    // the last slot stays NUL
    for slot in out.iter_mut().take(SERVO_FIELD_CAPACITY - 1) {
        match bytes.next() {
            Some(&b) => *slot = b as c_char,
            None => break,
        }
    }
    out
}

fn motor(m: &ServoMotor) -> MotorParams {
    MotorParams {
        resistance: m.resistance,
        inductance: m.inductance,
        torque_constant: m.torque_constant,
        back_emf_constant: m.back_emf_constant,
        rotor_inertia: m.rotor_inertia,
        viscous_friction: m.viscous_friction,
        gear_ratio: m.gear_ratio,
    }
}

fn motor_to_c(m: &MotorParams) -> ServoMotor {
    ServoMotor {
        resistance: m.resistance,
        inductance: m.inductance,
        torque_constant: m.torque_constant,
        back_emf_constant: m.back_emf_constant,
        rotor_inertia: m.rotor_inertia,
        viscous_friction: m.viscous_friction,
        gear_ratio: m.gear_ratio,
    }
}

fn tuning(t: &ServoTuning) -> Tuning {
    Tuning {
        current_bandwidth: t.current_bandwidth,
        velocity_bandwidth: t.velocity_bandwidth,
        position_bandwidth: t.position_bandwidth,
        joint_inertia: t.joint_inertia,
        current_limit: t.current_limit,
        velocity_limit: t.velocity_limit,
        voltage_limit: t.voltage_limit,
    }
}

fn tuning_to_c(t: &Tuning) -> ServoTuning {
    ServoTuning {
        current_bandwidth: t.current_bandwidth,
        velocity_bandwidth: t.velocity_bandwidth,
        position_bandwidth: t.position_bandwidth,
        joint_inertia: t.joint_inertia,
        current_limit: t.current_limit,
        velocity_limit: t.velocity_limit,
        voltage_limit: t.voltage_limit,
    }
}

fn residual(r: &ServoResidual) -> Option<ResidualConfig> {
    (r.enabled != 0).then_some(ResidualConfig {
        threshold: r.threshold,
        time_constant: r.time_constant,
    })
}

fn residual_to_c(r: &Option<ResidualConfig>) -> ServoResidual {
    match r {
        Some(r) => ServoResidual {
            enabled: 1,
            threshold: r.threshold,
            time_constant: r.time_constant,
        },
        None => ServoResidual {
            enabled: 0,
            threshold: 0.0,
            time_constant: 0.0,
        },
    }
}

fn faults(f: &ServoFaults) -> FaultConfig {
    FaultConfig {
        current_trip: f.current_trip,
        current_sustained: f.current_sustained,
        sustained_ticks: f.sustained_ticks,
        following_error: f.following_error,
        overspeed: f.overspeed,
        bus_voltage: (f.bus_voltage_min, f.bus_voltage_max),
        position_limits: (f.position_min, f.position_max),
        quick_stop_deceleration: f.quick_stop_deceleration,
        standstill_speed: f.standstill_speed,
        brake_current: f.brake_current,
        armature_residual: residual(&f.armature_residual),
        current_tracking: residual(&f.current_tracking),
    }
}

fn faults_to_c(f: &FaultConfig) -> ServoFaults {
    ServoFaults {
        current_trip: f.current_trip,
        current_sustained: f.current_sustained,
        sustained_ticks: f.sustained_ticks,
        following_error: f.following_error,
        overspeed: f.overspeed,
        bus_voltage_min: f.bus_voltage.0,
        bus_voltage_max: f.bus_voltage.1,
        position_min: f.position_limits.0,
        position_max: f.position_limits.1,
        quick_stop_deceleration: f.quick_stop_deceleration,
        standstill_speed: f.standstill_speed,
        brake_current: f.brake_current,
        armature_residual: residual_to_c(&f.armature_residual),
        current_tracking: residual_to_c(&f.current_tracking),
    }
}

fn lugre(p: &ServoLugre) -> LugreParams {
    LugreParams {
        sigma0: p.sigma0,
        sigma1: p.sigma1,
        sigma2: p.sigma2,
        curve: Stribeck {
            coulomb: p.coulomb,
            stiction: p.stiction,
            stribeck_velocity: p.stribeck_velocity,
            alpha: p.alpha,
        },
        damping_velocity: (p.has_damping_velocity != 0).then_some(p.damping_velocity),
    }
}

pub(crate) fn lugre_to_c(p: &LugreParams) -> ServoLugre {
    ServoLugre {
        sigma0: p.sigma0,
        sigma1: p.sigma1,
        sigma2: p.sigma2,
        coulomb: p.curve.coulomb,
        stiction: p.curve.stiction,
        stribeck_velocity: p.curve.stribeck_velocity,
        alpha: p.curve.alpha,
        has_damping_velocity: u32::from(p.damping_velocity.is_some()),
        damping_velocity: p.damping_velocity.unwrap_or(0.0),
    }
}

/// The compensation: a LuGre observer, or the design's static model of the LuGre set
/// (`firmware_core::design::static_model`).
fn friction(f: &ServoFriction) -> Result<CompensationConfig, Refusal> {
    const LUGRE: u32 = ServoFrictionModel::Lugre as u32;
    const STATIC: u32 = ServoFrictionModel::Static as u32;
    const NONE: u32 = ServoFrictionModel::None as u32;
    match f.model {
        NONE => Ok(CompensationConfig::None),
        LUGRE => Ok(CompensationConfig::lugre(lugre(&f.lugre), f.observer_gain)),
        STATIC => Ok(CompensationConfig::static_model(
            firmware_core::design::static_model(&lugre(&f.lugre)),
        )),
        _ => Err((ServoStatus::OutOfRange, ["friction", "model"])),
    }
}

/// The cascade of a C design: firmware-core's `CascadeConfig::tuned`, the rates and the
/// compensation set, validated by `Cascade::new`.
pub(crate) fn cascade(d: &ServoJointDesign) -> Result<Cascade, Refusal> {
    let mut cfg = CascadeConfig::tuned(
        &motor(&d.motor),
        &tuning(&d.tuning),
        d.tick_period,
        faults(&d.faults),
    );
    cfg.velocity_divider = d.velocity_divider;
    cfg.position_divider = d.position_divider;
    cfg.friction = friction(&d.friction)?;
    Cascade::new(&cfg).map_err(refusal)
}

/// The C design of `CascadeConfig::spec_default` (its inputs to `CascadeConfig::tuned`).
pub(crate) fn spec_default() -> ServoJointDesign {
    let cfg = CascadeConfig::spec_default();
    ServoJointDesign {
        tick_period: cfg.tick_period,
        velocity_divider: cfg.velocity_divider,
        position_divider: cfg.position_divider,
        motor: motor_to_c(&cfg.motor),
        tuning: tuning_to_c(&Tuning::spec_default(&cfg.motor)),
        faults: faults_to_c(&cfg.faults),
        friction: ServoFriction {
            model: ServoFrictionModel::None as u32,
            lugre: lugre_to_c(&LugreParams::stiff_joint(cfg.motor.reflected_inertia())),
            observer_gain: 0.0,
        },
    }
}

pub(crate) fn encoder(d: &ServoEncoderDesign) -> Result<Encoder, Refusal> {
    Encoder::new(&EncoderConfig {
        counts_per_rev: d.counts_per_rev,
        counter_bits: d.counter_bits,
        ratio: d.ratio,
        bandwidth: d.bandwidth,
        sample_time: d.sample_time,
    })
    .map_err(refusal)
}

pub(crate) fn estimate(e: &EncoderEstimate) -> ServoEncoderEstimate {
    ServoEncoderEstimate {
        position: e.position,
        position_estimate: e.position_estimate,
        velocity: e.velocity,
        counts: e.counts,
        ran: 1,
    }
}

pub(crate) fn measurement(m: &ServoMeasurement) -> Measurement {
    Measurement {
        position: m.position,
        velocity: (m.has_velocity != 0).then_some(m.velocity),
        current: m.current,
        bus_voltage: m.bus_voltage,
    }
}

pub(crate) fn setpoint(s: &ServoSetpoint) -> Setpoint {
    Setpoint {
        position: s.position,
        velocity: s.velocity,
        torque: s.torque,
        current: s.current,
        current_feedforward: s.current_feedforward,
    }
}

pub(crate) fn mode_from_code(code: u32) -> Option<Mode> {
    u8::try_from(code).ok().and_then(Mode::from_code)
}

pub(crate) fn mode(m: Mode) -> ServoMode {
    match m.code() {
        1 => ServoMode::Current,
        2 => ServoMode::Velocity,
        3 => ServoMode::Position,
        // 0, and (not produced) a mode this version does not know: reported as not driving
        _ => ServoMode::Disabled,
    }
}

pub(crate) fn fault(f: Option<Fault>) -> ServoFault {
    let Some(f) = f else {
        return ServoFault::None;
    };
    match f.code() {
        1 => ServoFault::NonFiniteMeasurement,
        2 => ServoFault::NonFiniteSetpoint,
        3 => ServoFault::OverCurrent,
        4 => ServoFault::SustainedOverCurrent,
        5 => ServoFault::FollowingError,
        6 => ServoFault::OverSpeed,
        7 => ServoFault::UnderVoltage,
        8 => ServoFault::OverVoltage,
        9 => ServoFault::PositionLimit,
        10 => ServoFault::Numeric,
        11 => ServoFault::Watchdog,
        12 => ServoFault::ArmatureResidual,
        13 => ServoFault::CurrentTracking,
        14 => ServoFault::MotionResidual,
        15 => ServoFault::TickOverrun,
        16 => ServoFault::OverTemperature,
        17 => ServoFault::LinkEncoder,
        _ => ServoFault::Unknown,
    }
}

pub(crate) fn bridge(b: Bridge) -> ServoBridge {
    match b.code() {
        0 => ServoBridge::Off,
        1 => ServoBridge::Switching,
        2 => ServoBridge::Brake,
        _ => ServoBridge::Unknown,
    }
}

pub(crate) fn output(c: &Command) -> ServoOutput {
    ServoOutput {
        duty: c.duty,
        bridge: bridge(c.bridge),
        voltage: c.voltage,
        current_ref: c.current_ref,
        velocity_ref: c.velocity_ref,
        position_ref: c.position_ref,
        velocity: c.velocity,
        friction: c.friction,
        winding_temperature: c.winding_temperature.unwrap_or(0.0),
        has_winding_temperature: u32::from(c.winding_temperature.is_some()),
        mode: mode(c.mode),
        fault: fault(c.fault),
        ran: 1,
    }
}

/// Fault names by code (index 0: no fault), firmware-core's `Fault::name` as C strings
/// (a test checks each against it).
pub(crate) const FAULT_NAMES: [&CStr; 18] = [
    c"none",
    c"non-finite-measurement",
    c"non-finite-setpoint",
    c"over-current",
    c"sustained-over-current",
    c"following-error",
    c"over-speed",
    c"under-voltage",
    c"over-voltage",
    c"position-limit",
    c"numeric",
    c"watchdog",
    c"armature-residual",
    c"current-tracking",
    c"motion-residual",
    c"tick-overrun",
    c"over-temperature",
    c"link-encoder",
];

pub(crate) fn fault_name(code: u32) -> &'static CStr {
    usize::try_from(code)
        .ok()
        .and_then(|k| FAULT_NAMES.get(k).copied())
        .unwrap_or(c"unknown")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_firmware_cores() {
        for f in Fault::ALL {
            assert_eq!(fault(Some(f)) as u32, u32::from(f.code()), "{f:?}");
            assert_eq!(
                fault_name(u32::from(f.code())).to_str().unwrap(),
                f.name(),
                "{f:?}"
            );
        }
        assert_eq!(fault_name(0), c"none");
        assert_eq!(fault_name(18), c"unknown");
        assert_eq!(fault_name(u32::MAX), c"unknown");
        for m in [
            Mode::Disabled,
            Mode::Current,
            Mode::Velocity,
            Mode::Position,
        ] {
            assert_eq!(mode(m) as u32, u32::from(m.code()));
            assert_eq!(mode_from_code(u32::from(m.code())), Some(m));
        }
        assert_eq!(mode_from_code(4), None);
        assert_eq!(mode_from_code(256 + 3), None);
        for b in [Bridge::Off, Bridge::Switching, Bridge::Brake] {
            assert_eq!(bridge(b) as u32, u32::from(b.code()));
        }
        for (k, s) in [
            (ErrorKind::NonFinite, ServoStatus::NonFinite),
            (ErrorKind::NonPositive, ServoStatus::NonPositive),
            (ErrorKind::Negative, ServoStatus::Negative),
            (ErrorKind::OutOfRange, ServoStatus::OutOfRange),
            (ErrorKind::InvertedRange, ServoStatus::InvertedRange),
        ] {
            // the status is the kind's discriminant + 1 (0 is success)
            assert_eq!(status(k), s);
            assert_eq!(s as u32, k as u32 + 1);
        }
    }

    #[test]
    fn field_names_are_nul_terminated_and_truncated() {
        let f = field_name(&["motor", "resistance"]);
        let s = unsafe_free_cstr(&f);
        assert_eq!(s, "motor.resistance");
        assert_eq!(
            unsafe_free_cstr(&field_name(&["", "tick_period"])),
            "tick_period"
        );
        assert_eq!(unsafe_free_cstr(&field_name(&[])), "");
        let long = "x".repeat(100);
        let t = field_name(&["a", &long]);
        assert_eq!(unsafe_free_cstr(&t).len(), SERVO_FIELD_CAPACITY - 1);
        assert_eq!(t[SERVO_FIELD_CAPACITY - 1], 0);
    }

    fn unsafe_free_cstr(b: &[c_char]) -> std::string::String {
        b.iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8 as char)
            .collect()
    }

    #[test]
    fn spec_default_is_cascade_config_spec_default() {
        // the C design of the SPEC joint builds exactly CascadeConfig::spec_default's cascade
        let c = cascade(&spec_default()).unwrap();
        assert_eq!(c, Cascade::new(&CascadeConfig::spec_default()).unwrap());
    }
}
