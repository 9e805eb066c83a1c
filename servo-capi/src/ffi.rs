//! The C types and functions (every C name starts with `servo_` / `Servo` / `SERVO_`).
//!
//! The only module with `unsafe`: each exported function checks its pointers (null, alignment,
//! the storage's state word) before it reads or writes through them, copies its inputs by
//! value, and writes its outputs with one `ptr::write`. Units are SI throughout: ohm, H,
//! N m/A, V s/rad, kg m², N m s/rad, V, A, rad, rad/s, s.
#![allow(unsafe_code)]

use core::ffi::c_char;
use core::ptr;

use firmware_core::cascade::Cascade;
use firmware_core::estimate::Encoder;

use crate::convert;
use crate::{
    SERVO_CASCADE_ALIGN, SERVO_ENCODER_ALIGN, SERVO_FIELD_CAPACITY, ServoCascadeStorage,
    ServoEncoderStorage, Slot,
};

/// A call's result. Stable values: new codes are only ever appended.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoStatus {
    /// Success.
    Ok = 0,
    /// A value is NaN or infinite.
    NonFinite = 1,
    /// A value must be finite and > 0.
    NonPositive = 2,
    /// A value must be finite and >= 0.
    Negative = 3,
    /// A value is outside the range its field allows (also: an unknown enum value).
    OutOfRange = 4,
    /// A (min, max) pair has min > max.
    InvertedRange = 5,
    /// A required pointer is null.
    NullPointer = 6,
    /// A storage pointer is not aligned to its `SERVO_*_ALIGN`.
    Misaligned = 7,
    /// The storage holds no object: no init succeeded on it.
    NotInitialised = 8,
    /// Refused while a fault is latched (`servo_cascade_set_mode`; `servo_cascade_fault_reset`
    /// while a fault condition still holds).
    FaultLatched = 9,
    /// firmware-core refused the design for a reason this version has no code for.
    Invalid = 10,
}

/// Operating mode of the axis: firmware-core's `Mode::code`.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoMode {
    /// No drive: duty 0, loops reset.
    Disabled = 0,
    /// Current (torque) control: `ServoSetpoint::current` is the reference.
    Current = 1,
    /// Velocity control: `ServoSetpoint::velocity` the reference, `torque` feedforward.
    Velocity = 2,
    /// Position control: `ServoSetpoint::position` the reference, `velocity` and `torque`
    /// feedforward.
    Position = 3,
}

/// A latched fault: firmware-core's `Fault::code`, 0 for none.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoFault {
    /// No fault.
    None = 0,
    /// A measurement (position, velocity, current, bus voltage) was NaN or infinite.
    NonFiniteMeasurement = 1,
    /// A setpoint value was NaN or infinite.
    NonFiniteSetpoint = 2,
    /// |current| above the instant trip level.
    OverCurrent = 3,
    /// |current| above the sustained level for too long.
    SustainedOverCurrent = 4,
    /// Position-mode following error above its limit.
    FollowingError = 5,
    /// |speed| above the over-speed level.
    OverSpeed = 6,
    /// Bus voltage below its window.
    UnderVoltage = 7,
    /// Bus voltage above its window.
    OverVoltage = 8,
    /// Position outside the soft limits.
    PositionLimit = 9,
    /// A loop state became non-finite.
    Numeric = 10,
    /// The command link went silent.
    Watchdog = 11,
    /// The electrical residual tripped.
    ArmatureResidual = 12,
    /// The current did not track its reference.
    CurrentTracking = 13,
    /// The arm's momentum residual tripped.
    MotionResidual = 14,
    /// The control tick overran.
    TickOverrun = 15,
    /// The winding-temperature estimate tripped.
    OverTemperature = 16,
    /// The link-side encoder disagrees with the motor encoder.
    LinkEncoder = 17,
    /// A fault this version of the C API has no code for.
    Unknown = 255,
}

/// Bridge state for the next tick: firmware-core's `Bridge::code`.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoBridge {
    /// Every switch off.
    Off = 0,
    /// PWM at `ServoOutput::duty`.
    Switching = 1,
    /// Both low sides on (dynamic braking).
    Brake = 2,
    /// A state this version of the C API has no code for.
    Unknown = 255,
}

/// The friction compensation of [`ServoFriction::model`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoFrictionModel {
    /// No compensation.
    None = 0,
    /// A LuGre observer with gain `observer_gain`.
    Lugre = 1,
    /// The LuGre set's static model (its Stribeck curve plus `sigma2 v`) at the reference
    /// velocity.
    Static = 2,
}

/// Motor and gearbox (firmware-core's `MotorParams`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoMotor {
    /// Armature resistance R, ohm, > 0.
    pub resistance: f32,
    /// Armature inductance L, H, > 0.
    pub inductance: f32,
    /// Torque constant Kt, N m/A (motor side), > 0.
    pub torque_constant: f32,
    /// Back-EMF constant Ke, V s/rad (motor side), > 0.
    pub back_emf_constant: f32,
    /// Rotor inertia Jm, kg m², > 0.
    pub rotor_inertia: f32,
    /// Viscous friction bm of the motor bearing, N m s/rad (motor side), >= 0.
    pub viscous_friction: f32,
    /// Gear ratio N = motor speed / joint speed, > 0.
    pub gear_ratio: f32,
}

/// Bandwidths and limits the gains are designed from (firmware-core's `Tuning`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoTuning {
    /// Current-loop crossover ωc, rad/s, > R/L.
    pub current_bandwidth: f32,
    /// Velocity-loop crossover ωv, rad/s, > 0.
    pub velocity_bandwidth: f32,
    /// Position-loop bandwidth ωp, rad/s, > 0.
    pub position_bandwidth: f32,
    /// Total inertia at the joint, the reflected rotor `N² Jm` included, kg m², > 0.
    pub joint_inertia: f32,
    /// Current limit (the velocity loop's output limit), A, > 0.
    pub current_limit: f32,
    /// Joint velocity limit (the position loop's output limit), rad/s, > 0.
    pub velocity_limit: f32,
    /// Armature voltage limit (the current loop's output limit), V, > 0.
    pub voltage_limit: f32,
}

/// A residual monitor (firmware-core's `ResidualConfig`), used when `enabled` is nonzero.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoResidual {
    /// Nonzero to monitor.
    pub enabled: u32,
    /// Trip level on the filtered residual's magnitude (V or A), > 0.
    pub threshold: f32,
    /// Time constant of its first-order filter, s, > 0.
    pub time_constant: f32,
}

/// Fault thresholds and reactions (firmware-core's `FaultConfig`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoFaults {
    /// Instant over-current trip, A, > 0.
    pub current_trip: f32,
    /// Sustained over-current level, A, > 0.
    pub current_sustained: f32,
    /// Ticks above `current_sustained` that trip, >= 1.
    pub sustained_ticks: u32,
    /// Position-mode following-error trip, rad, > 0.
    pub following_error: f32,
    /// Over-speed trip, rad/s (joint), > 0.
    pub overspeed: f32,
    /// Lowest allowed bus voltage, V.
    pub bus_voltage_min: f32,
    /// Highest allowed bus voltage, V, >= `bus_voltage_min`.
    pub bus_voltage_max: f32,
    /// Lower soft position limit, rad.
    pub position_min: f32,
    /// Upper soft position limit, rad, >= `position_min`.
    pub position_max: f32,
    /// Quick-stop deceleration, rad/s², > 0.
    pub quick_stop_deceleration: f32,
    /// Speed below which a quick stop is complete, rad/s, > 0.
    pub standstill_speed: f32,
    /// Current the braking chopper holds, A, > 0.
    pub brake_current: f32,
    /// The electrical residual `u - R i - L di/dt - Ke N w` (V).
    pub armature_residual: ServoResidual,
    /// The current-tracking residual `i_ref - i` (A).
    pub current_tracking: ServoResidual,
}

/// LuGre friction parameters at the joint (firmware-core's `LugreParams`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoLugre {
    /// Bristle stiffness sigma0, N m/rad, > 0.
    pub sigma0: f32,
    /// Bristle damping sigma1, N m s/rad, >= 0.
    pub sigma1: f32,
    /// Viscous coefficient sigma2, N m s/rad, >= 0.
    pub sigma2: f32,
    /// Coulomb level Fc, N m, > 0.
    pub coulomb: f32,
    /// Stiction level Fs, N m, >= Fc.
    pub stiction: f32,
    /// Stribeck velocity vs, rad/s, > 0.
    pub stribeck_velocity: f32,
    /// Stribeck shape exponent alpha, > 0 (2 has a fast path).
    pub alpha: f32,
    /// Nonzero to roll the damping off as `sigma1 exp(-(v/vd)²)`.
    pub has_damping_velocity: u32,
    /// The roll-off velocity vd, rad/s, > 0 (read only with `has_damping_velocity`).
    pub damping_velocity: f32,
}

/// The friction compensation.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoFriction {
    /// A [`ServoFrictionModel`] value; any other is refused (`SERVO_STATUS_OUT_OF_RANGE`,
    /// field `friction.model`).
    pub model: u32,
    /// The joint's friction (read by `LUGRE` and `STATIC`).
    pub lugre: ServoLugre,
    /// Observer gain k, 1/s, >= 0 (`LUGRE`).
    pub observer_gain: f32,
}

/// One joint's drive: what firmware-core's cascade design (`CascadeConfig::tuned`) takes,
/// plus the loop rates and the friction compensation.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoJointDesign {
    /// Control tick (current-loop period), s, > 0.
    pub tick_period: f32,
    /// The velocity loop runs every `velocity_divider` ticks, >= 1.
    pub velocity_divider: u32,
    /// The position loop runs every `position_divider` ticks, >= 1.
    pub position_divider: u32,
    /// Motor and gearbox.
    pub motor: ServoMotor,
    /// Bandwidths and limits.
    pub tuning: ServoTuning,
    /// Fault thresholds.
    pub faults: ServoFaults,
    /// Friction compensation.
    pub friction: ServoFriction,
}

/// An encoder on a shaft read through a wrapping hardware counter, with a tracking-PLL speed
/// estimate (firmware-core's `EncoderConfig`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoEncoderDesign {
    /// Counts per revolution of the shaft the encoder sits on (quadrature edges), >= 1.
    pub counts_per_rev: u32,
    /// Width of the hardware counter, bits, 1..=32.
    pub counter_bits: u32,
    /// Shaft angle / output angle (N for an encoder on the motor of a geared joint), > 0.
    pub ratio: f32,
    /// PLL bandwidth, rad/s, in (0, 0.5 / sample_time].
    pub bandwidth: f32,
    /// Sample time, s, > 0.
    pub sample_time: f32,
}

/// What an encoder update produced (joint side).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoEncoderEstimate {
    /// Quantised output angle of the accumulated count, rad.
    pub position: f32,
    /// PLL-estimated output angle, rad.
    pub position_estimate: f32,
    /// PLL-estimated output speed, rad/s.
    pub velocity: f32,
    /// Accumulated count since init (multi-turn).
    pub counts: i64,
    /// 1 when the update ran; 0 when the call was refused (null or uninitialised storage).
    pub ran: u32,
}

/// Why an init refused: the status and the refused field's name.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoError {
    /// A [`ServoStatus`]; `SERVO_STATUS_OK` after a success.
    pub code: ServoStatus,
    /// The refused field, NUL-terminated, as `scope.field` in firmware-core's naming
    /// (`motor.resistance`, `faults.current_trip`, `current_loop.setpoint_weight` for a
    /// current bandwidth not above R/L), or the pointer's parameter name for
    /// `SERVO_STATUS_NULL_POINTER` / `MISALIGNED`; empty after a success.
    pub field: [c_char; SERVO_FIELD_CAPACITY],
}

/// One tick's measurement, joint side.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoMeasurement {
    /// Joint angle, rad.
    pub position: f32,
    /// Joint speed, rad/s (read only with `has_velocity`).
    pub velocity: f32,
    /// Nonzero when `velocity` is measured; 0 to have the cascade estimate it (its PLL).
    pub has_velocity: u32,
    /// Armature current, A.
    pub current: f32,
    /// Bus voltage, V.
    pub bus_voltage: f32,
}

/// References (firmware-core's `Setpoint`); the fields a mode does not use are still checked
/// for finiteness.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoSetpoint {
    /// Position reference, rad (position mode).
    pub position: f32,
    /// Velocity reference (velocity mode) or feedforward (position mode), rad/s.
    pub velocity: f32,
    /// Joint torque feedforward, N m.
    pub torque: f32,
    /// Current reference, A (current mode).
    pub current: f32,
    /// Current feedforward added in every mode that runs the loops, A.
    pub current_feedforward: f32,
}

/// What one tick produced (firmware-core's `Command`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoOutput {
    /// PWM duty in [-duty_max, duty_max] while the bridge is switching; 0 otherwise.
    pub duty: f32,
    /// Bridge state for the next tick.
    pub bridge: ServoBridge,
    /// Armature voltage command, V.
    pub voltage: f32,
    /// Current reference, A.
    pub current_ref: f32,
    /// Velocity reference, rad/s.
    pub velocity_ref: f32,
    /// Position reference in use (after the position limits), rad.
    pub position_ref: f32,
    /// Joint speed the loops used (measured or estimated), rad/s.
    pub velocity: f32,
    /// Friction compensation in the torque feedforward, N m.
    pub friction: f32,
    /// Winding-temperature estimate, °C (0 without a thermal model).
    pub winding_temperature: f32,
    /// Nonzero when `winding_temperature` is an estimate.
    pub has_winding_temperature: u32,
    /// Mode the loops ran in this tick.
    pub mode: ServoMode,
    /// Latched fault, `SERVO_FAULT_NONE` for none.
    pub fault: ServoFault,
    /// 1 when the cascade ran; 0 when the call was refused (a null pointer, or storage no init
    /// succeeded on): then every other field is zero (duty 0, bridge off).
    pub ran: u32,
}

impl ServoOutput {
    /// The output of a refused tick: duty 0, bridge off, `ran = 0`.
    pub(crate) const REFUSED: Self = Self {
        duty: 0.0,
        bridge: ServoBridge::Off,
        voltage: 0.0,
        current_ref: 0.0,
        velocity_ref: 0.0,
        position_ref: 0.0,
        velocity: 0.0,
        friction: 0.0,
        winding_temperature: 0.0,
        has_winding_temperature: 0,
        mode: ServoMode::Disabled,
        fault: ServoFault::None,
        ran: 0,
    };
}

/// Write `status` and `field` to `err` when it is not null; return the status as the C
/// functions' `int32_t`.
///
/// # Safety
/// `err` is null or points to a writable `ServoError`.
unsafe fn report(err: *mut ServoError, status: ServoStatus, field: &[&str]) -> i32 {
    if !err.is_null() {
        let e = ServoError {
            code: status,
            field: convert::field_name(field),
        };
        // SAFETY: non-null, and the caller guarantees it points to a writable ServoError;
        // `write_unaligned` makes no alignment assumption about C's pointer.
        unsafe { ptr::write_unaligned(err, e) };
    }
    status as i32
}

/// The cascade in `storage` if it holds one.
///
/// # Safety
/// `storage` is null or points to a `ServoCascadeStorage` that nothing else accesses during the
/// returned borrow.
unsafe fn cascade<'a>(storage: *mut ServoCascadeStorage) -> Result<&'a mut Cascade, ServoStatus> {
    if storage.is_null() {
        return Err(ServoStatus::NullPointer);
    }
    if !(storage as usize).is_multiple_of(SERVO_CASCADE_ALIGN) {
        return Err(ServoStatus::Misaligned);
    }
    let slot = storage.cast::<Slot<Cascade>>();
    // SAFETY: aligned for Slot<Cascade> (SERVO_CASCADE_ALIGN >= its alignment, asserted at
    // compile time) and inside the storage (its size >= the slot's, asserted); any bit pattern
    // is a valid u32, so reading the state word is defined for any storage contents.
    let magic = unsafe { ptr::addr_of!((*slot).magic).read() };
    if magic != Slot::<Cascade>::MAGIC {
        return Err(ServoStatus::NotInitialised);
    }
    // SAFETY: the state word is set only by `servo_cascade_init` right after it wrote a valid
    // Cascade into this slot (and cleared by a refused init), so the value is initialised;
    // exclusive access for the borrow is the caller's guarantee.
    Ok(unsafe { &mut (*slot).value })
}

/// The encoder in `storage` if it holds one.
///
/// # Safety
/// As [`cascade`], for a `ServoEncoderStorage`.
unsafe fn encoder<'a>(storage: *mut ServoEncoderStorage) -> Result<&'a mut Encoder, ServoStatus> {
    if storage.is_null() {
        return Err(ServoStatus::NullPointer);
    }
    if !(storage as usize).is_multiple_of(SERVO_ENCODER_ALIGN) {
        return Err(ServoStatus::Misaligned);
    }
    let slot = storage.cast::<Slot<Encoder>>();
    // SAFETY: as in `cascade`: aligned, in bounds, any bits are a valid u32.
    let magic = unsafe { ptr::addr_of!((*slot).magic).read() };
    if magic != Slot::<Encoder>::MAGIC {
        return Err(ServoStatus::NotInitialised);
    }
    // SAFETY: the state word is set only after a valid Encoder was written (`servo_encoder_init`).
    Ok(unsafe { &mut (*slot).value })
}

/// Fill `out` with the SPEC joint of firmware-core's `CascadeConfig::spec_default`: SPEC motor
/// (0.6 ohm, 1.4 mH, Kt = Ke = 0.056, Jm = 3.66e-5 kg m², N = 100), 20 kHz with dividers 4 and
/// 20, ωc = 2π 1 kHz, ωv = 2π 100 Hz, ωp = 2π 10 Hz on the bare joint's `N² Jm`, 20 A, 6 rad/s,
/// 48 V; its fault set; no friction compensation. A null `out` is ignored.
///
/// # Safety
/// `out` is null or points to a writable `ServoJointDesign`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_joint_design_spec_default(out: *mut ServoJointDesign) {
    if !out.is_null() {
        // SAFETY: non-null and writable by the caller's guarantee; no alignment assumed.
        unsafe { ptr::write_unaligned(out, convert::spec_default()) };
    }
}

/// Fill `out` with firmware-core's `LugreParams::stiff_joint(inertia)`: the paper joint's
/// Stribeck curve and viscous term with sigma0 = 1e4 N m/rad and sigma1 critically damping
/// `inertia` (kg m²) on its bristles. A null `out` is ignored.
///
/// # Safety
/// `out` is null or points to a writable `ServoLugre`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_lugre_stiff_joint(inertia: f32, out: *mut ServoLugre) {
    if !out.is_null() {
        let p = firmware_core::friction::lugre::LugreParams::stiff_joint(inertia);
        // SAFETY: non-null and writable by the caller's guarantee; no alignment assumed.
        unsafe { ptr::write_unaligned(out, convert::lugre_to_c(&p)) };
    }
}

/// Validate `design`, build the cascade (disabled) into `storage` and return
/// `SERVO_STATUS_OK`; or return the refusal's status, write it and the refused field's name to
/// `err` (when not null) and leave `storage` holding no cascade (its state word cleared).
/// Null `design` or `storage`: `SERVO_STATUS_NULL_POINTER`; `storage` not aligned to
/// `SERVO_CASCADE_ALIGN`: `SERVO_STATUS_MISALIGNED` (the storage untouched in both cases).
///
/// # Safety
/// `design` is null or points to a readable `ServoJointDesign`; `storage` is null or points to
/// `SERVO_CASCADE_SIZE` writable bytes that no other call uses meanwhile; `err` is null or
/// points to a writable `ServoError`. None of them overlap.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_cascade_init(
    design: *const ServoJointDesign,
    storage: *mut ServoCascadeStorage,
    err: *mut ServoError,
) -> i32 {
    if design.is_null() {
        // SAFETY: `err` as the caller guarantees.
        return unsafe { report(err, ServoStatus::NullPointer, &["design"]) };
    }
    if storage.is_null() {
        // SAFETY: as above.
        return unsafe { report(err, ServoStatus::NullPointer, &["storage"]) };
    }
    if !(storage as usize).is_multiple_of(SERVO_CASCADE_ALIGN) {
        // SAFETY: as above.
        return unsafe { report(err, ServoStatus::Misaligned, &["storage"]) };
    }
    // SAFETY: non-null and readable by the caller's guarantee; every field is an f32 or u32, so
    // any bits are a valid value; no alignment assumed.
    let d = unsafe { ptr::read_unaligned(design) };
    let slot = storage.cast::<Slot<Cascade>>();
    match convert::cascade(&d) {
        Ok(value) => {
            // SAFETY: aligned and in bounds (compile-time asserts on the storage type), writable
            // by the caller's guarantee; the write does not read the old contents.
            unsafe {
                ptr::write(
                    slot,
                    Slot {
                        magic: Slot::<Cascade>::MAGIC,
                        value,
                    },
                )
            };
            // SAFETY: `err` as the caller guarantees.
            unsafe { report(err, ServoStatus::Ok, &[]) }
        }
        Err((status, field)) => {
            // SAFETY: aligned and in bounds for a u32 at the slot's start; writable.
            unsafe { ptr::addr_of_mut!((*slot).magic).write(0) };
            // SAFETY: `err` as the caller guarantees.
            unsafe { report(err, status, &field) }
        }
    }
}

/// One control tick: fault monitors, the loops due in this tick, the duty. Cannot fail: a
/// non-finite measurement or setpoint is a fault (`SERVO_FAULT_NON_FINITE_*`) reported in
/// `out`. A null `out` makes the call a no-op; a null `m` or `sp`, or a `storage` that is null,
/// misaligned or holds no cascade, writes `ServoOutput` zeros (duty 0, bridge off, `ran = 0`)
/// and leaves the cascade as it was.
///
/// # Safety
/// `storage` is null or points to a `ServoCascadeStorage` (it holds a cascade only if an init
/// succeeded on it; any other contents are detected by its state word, except, with
/// probability 2^-32, bytes that happen to equal it); `m`, `sp` are null or readable; `out` is
/// null or writable; no other call uses `storage` meanwhile.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_cascade_tick(
    storage: *mut ServoCascadeStorage,
    m: *const ServoMeasurement,
    sp: *const ServoSetpoint,
    out: *mut ServoOutput,
) {
    if out.is_null() {
        return;
    }
    let result = if m.is_null() || sp.is_null() {
        ServoOutput::REFUSED
    } else {
        // SAFETY: non-null and readable by the caller's guarantee; all fields are f32/u32 (any
        // bits valid); copied before the cascade is borrowed, so overlap cannot alias it.
        let (m, sp) = unsafe { (ptr::read_unaligned(m), ptr::read_unaligned(sp)) };
        // SAFETY: `storage` as the caller guarantees; the borrow ends in this block.
        match unsafe { cascade(storage) } {
            Ok(axis) => {
                convert::output(&axis.tick(&convert::measurement(&m), &convert::setpoint(&sp)))
            }
            Err(_) => ServoOutput::REFUSED,
        }
    };
    // SAFETY: non-null and writable by the caller's guarantee; no alignment assumed.
    unsafe { ptr::write_unaligned(out, result) };
}

/// Request `mode` (a [`ServoMode`] value); it takes effect, bumplessly, at the next tick.
/// `SERVO_STATUS_OUT_OF_RANGE` for an unknown value, `SERVO_STATUS_FAULT_LATCHED` while a
/// fault is latched, `NULL_POINTER` / `MISALIGNED` / `NOT_INITIALISED` for the storage.
///
/// # Safety
/// As [`servo_cascade_tick`]'s `storage`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_cascade_set_mode(
    storage: *mut ServoCascadeStorage,
    mode: u32,
) -> i32 {
    // SAFETY: `storage` as the caller guarantees.
    let axis = match unsafe { cascade(storage) } {
        Ok(a) => a,
        Err(s) => return s as i32,
    };
    let Some(mode) = convert::mode_from_code(mode) else {
        return ServoStatus::OutOfRange as i32;
    };
    match axis.set_mode(mode) {
        Ok(()) => ServoStatus::Ok as i32,
        Err(_) => ServoStatus::FaultLatched as i32,
    }
}

/// Re-arm after a fault on the last tick's measurement, holding its position; the axis comes
/// back disabled. `SERVO_STATUS_OK` also when nothing was latched; `SERVO_STATUS_FAULT_LATCHED`
/// while a fault condition still holds.
///
/// # Safety
/// As [`servo_cascade_tick`]'s `storage`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_cascade_fault_reset(storage: *mut ServoCascadeStorage) -> i32 {
    // SAFETY: `storage` as the caller guarantees.
    match unsafe { cascade(storage) } {
        Ok(axis) => match axis.fault_reset() {
            Ok(()) => ServoStatus::Ok as i32,
            Err(_) => ServoStatus::FaultLatched as i32,
        },
        Err(s) => s as i32,
    }
}

/// Start a quick stop (ramp to standstill, then hold). Returns 1 when one started, 0 when not
/// (not driving, already stopping, faulted, or a storage with no cascade).
///
/// # Safety
/// As [`servo_cascade_tick`]'s `storage`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_cascade_quick_stop(storage: *mut ServoCascadeStorage) -> u32 {
    // SAFETY: `storage` as the caller guarantees.
    match unsafe { cascade(storage) } {
        Ok(axis) => u32::from(axis.quick_stop()),
        Err(_) => 0,
    }
}

/// Validate `design` and build the encoder decoder into `storage`; statuses and `err` as
/// [`servo_cascade_init`]. The first update after init reads the counter's zero.
///
/// # Safety
/// As [`servo_cascade_init`], with `SERVO_ENCODER_SIZE` bytes of storage.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_encoder_init(
    design: *const ServoEncoderDesign,
    storage: *mut ServoEncoderStorage,
    err: *mut ServoError,
) -> i32 {
    if design.is_null() {
        // SAFETY: `err` as the caller guarantees.
        return unsafe { report(err, ServoStatus::NullPointer, &["design"]) };
    }
    if storage.is_null() {
        // SAFETY: as above.
        return unsafe { report(err, ServoStatus::NullPointer, &["storage"]) };
    }
    if !(storage as usize).is_multiple_of(SERVO_ENCODER_ALIGN) {
        // SAFETY: as above.
        return unsafe { report(err, ServoStatus::Misaligned, &["storage"]) };
    }
    // SAFETY: readable by the caller's guarantee; u32/f32 fields, any bits valid.
    let d = unsafe { ptr::read_unaligned(design) };
    let slot = storage.cast::<Slot<Encoder>>();
    match convert::encoder(&d) {
        Ok(value) => {
            // SAFETY: aligned and in bounds (compile-time asserts), writable.
            unsafe {
                ptr::write(
                    slot,
                    Slot {
                        magic: Slot::<Encoder>::MAGIC,
                        value,
                    },
                )
            };
            // SAFETY: `err` as the caller guarantees.
            unsafe { report(err, ServoStatus::Ok, &[]) }
        }
        Err((status, field)) => {
            // SAFETY: aligned and in bounds for the state word; writable.
            unsafe { ptr::addr_of_mut!((*slot).magic).write(0) };
            // SAFETY: `err` as the caller guarantees.
            unsafe { report(err, status, &field) }
        }
    }
}

/// Decode the counter's `raw` value (any u32: the counter's bits are taken, wraps handled) and
/// update the speed estimate. Cannot fail; a null `out` is a no-op, a storage that holds no
/// encoder writes zeros with `ran = 0`.
///
/// # Safety
/// As [`servo_cascade_tick`], for a `ServoEncoderStorage`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn servo_encoder_update(
    storage: *mut ServoEncoderStorage,
    raw: u32,
    out: *mut ServoEncoderEstimate,
) {
    if out.is_null() {
        return;
    }
    // SAFETY: `storage` as the caller guarantees; the borrow ends in this statement.
    let result = match unsafe { encoder(storage) } {
        Ok(e) => convert::estimate(&e.update(raw)),
        Err(_) => ServoEncoderEstimate::default(),
    };
    // SAFETY: non-null and writable by the caller's guarantee; no alignment assumed.
    unsafe { ptr::write_unaligned(out, result) };
}

/// The fault's name, a static NUL-terminated string (firmware-core's `Fault::name`:
/// `"over-current"`; `"none"` for 0, `"unknown"` for a code with no fault).
#[unsafe(no_mangle)]
pub extern "C" fn servo_fault_name(code: u32) -> *const c_char {
    convert::fault_name(code).as_ptr()
}
