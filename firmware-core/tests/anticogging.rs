//! The anticogging table in the stack: where its current goes (the current reference, by the
//! interpolation at the encoder's counter), when it may be loaded, and what a fault's reaction
//! does with it.

use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
use firmware_core::cogging::{CoggingTable, STACK_BINS, StackTable};
use firmware_core::design::ArmDesign;
use firmware_core::drive_state::DriveState;
use firmware_core::fault::Fault;
use firmware_core::joint::Joint;
use firmware_core::servo::{ArmServo, ServoInputs, Structure};

/// Bin k holds 1 mA times k: the feedforward at count c is `c 512 / 16384` mA between bins.
fn ramp() -> StackTable {
    let mut amps = [0.0f32; STACK_BINS];
    for (k, a) in amps.iter_mut().enumerate() {
        *a = 1e-3 * k as f32;
    }
    CoggingTable::new(amps, 16_384).unwrap()
}

fn servo() -> ArmServo {
    let mut d = ArmDesign::spec_default();
    d.structure = Structure::ComputedTorque;
    d.servo().unwrap()
}

fn inputs(count: u32) -> ServoInputs {
    ServoInputs {
        encoder: [count, 0],
        link_encoder: [0; 2],
        current: [0.0; 2],
        bus_voltage: 48.0,
    }
}

/// In current mode (the computed-torque structure) the shoulder's current reference is the
/// setpoint plus the table at the counter: 1000 counts are bin 31.25, 31.25 mA; the elbow,
/// without a table, gets its setpoint alone.
#[test]
fn the_table_adds_its_interpolated_current_to_the_reference() {
    let mut s = servo();
    s.set_anticogging(Joint::Shoulder, Some(ramp())).unwrap();
    let sp = [Setpoint {
        current: 0.25,
        ..Setpoint::default()
    }; 2];
    let out = s.tick_with(&inputs(1000), &sp);
    assert_eq!(s.state(Joint::Shoulder), DriveState::OperationEnabled);
    let [c0, c1] = out.commands;
    assert_eq!(c0.mode, Mode::Current);
    assert!(
        (c0.current_ref - (0.25 + 0.031_25)).abs() < 1e-6,
        "{}",
        c0.current_ref
    );
    assert_eq!(c1.current_ref, 0.25);
    // the counter's high bits are whole revolutions: a stack powered up at 3 x 16384 + 1000
    // reads the same bin
    let mut s = servo();
    s.set_anticogging(Joint::Shoulder, Some(ramp())).unwrap();
    let out = s.tick_with(&inputs(3 * 16_384 + 1000), &sp);
    assert!((out.commands[0].current_ref - 0.281_25).abs() < 1e-6);
}

/// A table is loaded only while the axis cannot drive; one of another resolution or with a
/// peak beyond half the current limit (10 A of 20) is refused, naming the field.
#[test]
fn a_table_is_refused_while_driving_or_when_it_does_not_fit() {
    let mut s = servo();
    let mut amps = [0.0f32; STACK_BINS];
    amps[7] = 10.5;
    let big = CoggingTable::new(amps, 16_384).unwrap();
    assert_eq!(
        s.set_anticogging(Joint::Elbow, Some(big))
            .unwrap_err()
            .field,
        "anticogging.amps"
    );
    let coarse = CoggingTable::new([0.0; STACK_BINS], 4096 * 3).unwrap();
    assert_eq!(
        s.set_anticogging(Joint::Elbow, Some(coarse))
            .unwrap_err()
            .field,
        "anticogging.counts_per_rev"
    );
    s.set_anticogging(Joint::Elbow, Some(ramp())).unwrap();
    s.tick(&inputs(0));
    assert_eq!(s.state(Joint::Elbow), DriveState::OperationEnabled);
    assert_eq!(
        s.set_anticogging(Joint::Elbow, None).unwrap_err().field,
        "anticogging"
    );
    // a fault's reaction runs the loops: still refused
    s.trip(Fault::Watchdog);
    s.tick(&inputs(0));
    assert_ne!(s.state(Joint::Elbow), DriveState::OperationEnabled);
    assert_eq!(
        s.set_anticogging(Joint::Elbow, None).unwrap_err().field,
        "anticogging"
    );
    assert!(s.anticogging(Joint::Elbow).is_some());
}

/// One axis in velocity mode at rest with 0.5 A of feedforward: a commanded quick stop keeps
/// it in the reference, a fault's quick stop drops it (the velocity loop's output is the same
/// in the three ticks: no speed error, no integrator yet).
#[test]
fn a_fault_reaction_drops_the_feedforward_a_commanded_stop_keeps_it() {
    let cfg = CascadeConfig::spec_default();
    let m = Measurement {
        position: 0.0,
        velocity: Some(0.0),
        current: 0.0,
        bus_voltage: 48.0,
    };
    let sp = Setpoint {
        current_feedforward: 0.5,
        ..Setpoint::default()
    };
    let run = |stop: fn(&mut Cascade)| {
        let mut a = Cascade::new(&cfg).unwrap();
        a.set_mode(Mode::Velocity).unwrap();
        let before = a.tick(&m, &sp).current_ref;
        stop(&mut a);
        (before, a.tick(&m, &sp).current_ref)
    };
    let (before, commanded) = run(|a| {
        assert!(a.quick_stop());
    });
    assert_eq!((before, commanded), (0.5, 0.5));
    let (before, faulted) = run(|a| a.trip(Fault::Watchdog));
    assert_eq!((before, faulted), (0.5, 0.0));
}
