//! The C functions called as C would: null pointers, misaligned and uninitialised storage,
//! refusals with their field names, and a cascade that ticks as firmware-core's does.
//! (Calling the C functions is `unsafe`: this test is the other side of the FFI boundary.)
#![allow(unsafe_code)]

use std::ffi::CStr;
use std::mem::MaybeUninit;

use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
use servo_capi::*;

fn field(e: &ServoError) -> String {
    // SAFETY: `field` is NUL-terminated (its last byte is always 0)
    unsafe { CStr::from_ptr(e.field.as_ptr()) }
        .to_str()
        .unwrap()
        .to_owned()
}

fn storage() -> Box<ServoCascadeStorage> {
    Box::new(ServoCascadeStorage {
        bytes: [0xa5; SERVO_CASCADE_SIZE],
    })
}

fn error() -> ServoError {
    ServoError {
        code: ServoStatus::Invalid,
        field: [1; SERVO_FIELD_CAPACITY],
    }
}

fn spec() -> ServoJointDesign {
    let mut d = MaybeUninit::<ServoJointDesign>::uninit();
    // SAFETY: a valid out pointer; the call writes the whole struct
    unsafe {
        servo_joint_design_spec_default(d.as_mut_ptr());
        d.assume_init()
    }
}

#[test]
fn refusals_name_the_field_and_leave_no_cascade() {
    let mut s = storage();
    let mut e = error();
    let mut d = spec();
    // SAFETY (every call below): valid or null pointers, as the C contract allows
    unsafe {
        assert_eq!(
            servo_cascade_init(&d, &mut *s, &mut e),
            ServoStatus::Ok as i32
        );
        assert_eq!((e.code, field(&e).as_str()), (ServoStatus::Ok, ""));
        d.motor.resistance = -0.6;
        assert_eq!(
            servo_cascade_init(&d, &mut *s, &mut e),
            ServoStatus::NonPositive as i32
        );
        assert_eq!(field(&e), "motor.resistance");
        // the refused init cleared the storage: it ticks to zero duty
        let m = ServoMeasurement {
            position: 0.0,
            velocity: 0.0,
            has_velocity: 1,
            current: 0.0,
            bus_voltage: 48.0,
        };
        let mut out = MaybeUninit::<ServoOutput>::uninit();
        servo_cascade_tick(&mut *s, &m, &ServoSetpoint::default(), out.as_mut_ptr());
        let out = out.assume_init();
        assert_eq!((out.ran, out.duty, out.bridge), (0, 0.0, ServoBridge::Off));
        assert_eq!(
            servo_cascade_set_mode(&mut *s, 1),
            ServoStatus::NotInitialised as i32
        );

        let mut d = spec();
        d.faults.bus_voltage_min = 70.0;
        assert_eq!(
            servo_cascade_init(&d, &mut *s, &mut e),
            ServoStatus::InvertedRange as i32
        );
        assert_eq!(field(&e), "faults.bus_voltage");
        let mut d = spec();
        d.friction.model = 7;
        assert_eq!(
            servo_cascade_init(&d, &mut *s, &mut e),
            ServoStatus::OutOfRange as i32
        );
        assert_eq!(field(&e), "friction.model");
        let mut d = spec();
        d.friction.model = ServoFrictionModel::Lugre as u32;
        d.friction.lugre.sigma0 = f32::NAN;
        assert_eq!(
            servo_cascade_init(&d, &mut *s, &mut e),
            ServoStatus::NonFinite as i32
        );
        assert_eq!(field(&e), "friction.sigma0");
        // a current-loop crossover below R/L: the design's setpoint weight goes negative
        let mut d = spec();
        d.tuning.current_bandwidth = 100.0;
        assert_eq!(
            servo_cascade_init(&d, &mut *s, &mut e),
            ServoStatus::OutOfRange as i32
        );
        assert_eq!(field(&e), "current_loop.setpoint_weight");
        let mut d = spec();
        d.velocity_divider = 0;
        assert_eq!(
            servo_cascade_init(&d, &mut *s, &mut e),
            ServoStatus::NonPositive as i32
        );
        assert_eq!(field(&e), "velocity_divider");

        // null pointers: a status, and the parameter's name
        assert_eq!(
            servo_cascade_init(std::ptr::null(), &mut *s, &mut e),
            ServoStatus::NullPointer as i32
        );
        assert_eq!(field(&e), "design");
        assert_eq!(
            servo_cascade_init(&spec(), std::ptr::null_mut(), std::ptr::null_mut()),
            ServoStatus::NullPointer as i32
        );
        // misaligned storage
        let misaligned = (&mut *s as *mut ServoCascadeStorage)
            .cast::<u8>()
            .add(4)
            .cast::<ServoCascadeStorage>();
        assert_eq!(
            servo_cascade_init(&spec(), misaligned, &mut e),
            ServoStatus::Misaligned as i32
        );
        servo_cascade_tick(
            std::ptr::null_mut(),
            &m,
            &ServoSetpoint::default(),
            std::ptr::null_mut(),
        );
        let mut out = MaybeUninit::<ServoOutput>::uninit();
        servo_cascade_tick(misaligned, &m, &ServoSetpoint::default(), out.as_mut_ptr());
        assert_eq!(out.assume_init().ran, 0);
        assert_eq!(
            servo_cascade_fault_reset(std::ptr::null_mut()),
            ServoStatus::NullPointer as i32
        );
        assert_eq!(servo_cascade_quick_stop(std::ptr::null_mut()), 0);
        let mut est = MaybeUninit::<ServoEncoderEstimate>::uninit();
        servo_encoder_update(std::ptr::null_mut(), 5, est.as_mut_ptr());
        assert_eq!(est.assume_init().ran, 0);
    }
}

#[test]
fn the_cascade_ticks_as_firmware_cores() {
    let mut s = storage();
    let mut rust = Cascade::new(&CascadeConfig::spec_default()).unwrap();
    rust.set_mode(Mode::Position).unwrap();
    // SAFETY: valid pointers throughout
    unsafe {
        assert_eq!(
            servo_cascade_init(&spec(), &mut *s, std::ptr::null_mut()),
            ServoStatus::Ok as i32
        );
        assert_eq!(
            servo_cascade_set_mode(&mut *s, 9),
            ServoStatus::OutOfRange as i32
        );
        assert_eq!(
            servo_cascade_set_mode(&mut *s, ServoMode::Position as u32),
            ServoStatus::Ok as i32
        );
        for k in 0..200 {
            let x = k as f32 * 1e-4;
            let m = ServoMeasurement {
                position: x,
                velocity: 0.0,
                has_velocity: u32::from(k % 2 == 0),
                current: 0.1,
                bus_voltage: 48.0,
            };
            let sp = ServoSetpoint {
                position: 0.01,
                ..ServoSetpoint::default()
            };
            let mut out = MaybeUninit::<ServoOutput>::uninit();
            servo_cascade_tick(&mut *s, &m, &sp, out.as_mut_ptr());
            let out = out.assume_init();
            let c = rust.tick(
                &Measurement {
                    position: x,
                    velocity: (k % 2 == 0).then_some(0.0),
                    current: 0.1,
                    bus_voltage: 48.0,
                },
                &Setpoint {
                    position: 0.01,
                    ..Setpoint::default()
                },
            );
            assert_eq!(out.ran, 1);
            assert_eq!(out.duty.to_bits(), c.duty.to_bits(), "tick {k}");
            assert_eq!(out.mode, ServoMode::Position);
        }
        // a non-finite measurement is a fault, reported in the output, not a failure
        let m = ServoMeasurement {
            position: f32::NAN,
            velocity: 0.0,
            has_velocity: 1,
            current: 0.0,
            bus_voltage: 48.0,
        };
        let mut out = MaybeUninit::<ServoOutput>::uninit();
        servo_cascade_tick(&mut *s, &m, &ServoSetpoint::default(), out.as_mut_ptr());
        let out = out.assume_init();
        assert_eq!(out.fault, ServoFault::NonFiniteMeasurement);
        assert_eq!(out.duty, 0.0);
        assert_eq!(
            CStr::from_ptr(servo_fault_name(out.fault as u32))
                .to_str()
                .unwrap(),
            "non-finite-measurement"
        );
        assert_eq!(
            servo_cascade_set_mode(&mut *s, ServoMode::Current as u32),
            ServoStatus::FaultLatched as i32
        );
    }
}

#[test]
fn the_encoder_decodes_wraps() {
    let mut s = Box::new(ServoEncoderStorage {
        bytes: [0; SERVO_ENCODER_SIZE],
    });
    let d = ServoEncoderDesign {
        counts_per_rev: 16384,
        counter_bits: 16,
        ratio: 100.0,
        bandwidth: 2000.0,
        sample_time: 50e-6,
    };
    let mut e = error();
    // SAFETY: valid pointers throughout
    unsafe {
        let bad = ServoEncoderDesign {
            counts_per_rev: 0,
            ..d
        };
        assert_eq!(
            servo_encoder_init(&bad, &mut *s, &mut e),
            ServoStatus::NonPositive as i32
        );
        assert_eq!(field(&e), "counts_per_rev");
        assert_eq!(
            servo_encoder_init(&d, &mut *s, &mut e),
            ServoStatus::Ok as i32
        );
        let mut est = MaybeUninit::<ServoEncoderEstimate>::uninit();
        servo_encoder_update(&mut *s, 0xfff0, est.as_mut_ptr());
        servo_encoder_update(&mut *s, 0x0010, est.as_mut_ptr());
        let est = est.assume_init();
        // 0xfff0 -> 0x10 across the 16-bit wrap is +32 counts
        assert_eq!((est.ran, est.counts), (1, 32));
    }
}
