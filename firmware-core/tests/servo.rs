//! The two-joint stack: start-up on the reference, the supervisor, the watchdog trip, the
//! structures' modes, configuration errors, and the one-byte fault and mode codes.

use firmware_core::arm::Arm;
use firmware_core::bridge::Bridge;
use firmware_core::cascade::{CascadeConfig, Mode, Phase};
use firmware_core::drive_state::{Control, DriveState, Refused};
use firmware_core::error::ErrorKind;
use firmware_core::estimate::EncoderConfig;
use firmware_core::fault::Fault;
use firmware_core::joint::Joint;
use firmware_core::servo::supervisor::SupervisionConfig;
use firmware_core::servo::{
    ArmFriction, ArmServo, ArmServoConfig, ResetRefused, ServoInputs, Structure,
};
use firmware_core::trajectory::{ReferenceConfig, Step};
use nalgebra::Vector2;

fn config(structure: Structure) -> ArmServoConfig {
    let drive = CascadeConfig::spec_default();
    let encoder = EncoderConfig {
        counts_per_rev: 16384,
        counter_bits: 16,
        ratio: drive.motor.gear_ratio,
        bandwidth: 1000.0,
        sample_time: drive.tick_period,
    };
    let arm = Arm::<f32>::paper()
        .with_reflected_inertia([drive.motor.reflected_inertia(); 2])
        .unwrap();
    ArmServoConfig {
        drives: [drive; 2],
        encoders: [encoder; 2],
        link_encoders: [None; 2],
        origin: [0.3, 1.1],
        arm,
        reference: ReferenceConfig::Step(Step {
            from: Vector2::new(0.3, 1.1),
            to: Vector2::new(0.35, 1.05),
            at: 0.01,
        }),
        structure,
        computed_torque_gains: ([987.0; 2], [62.8; 2]),
        friction: [ArmFriction::None; 2],
        supervision: SupervisionConfig {
            tracking: None,
            momentum: None,
        },
        enable_at_power_up: true,
    }
}

/// At rest on the reference start (encoders at zero, no current).
const REST: ServoInputs = ServoInputs {
    encoder: [0, 0],
    link_encoder: [0; 2],
    current: [0.0, 0.0],
    bus_voltage: 48.0,
};

#[test]
fn fault_and_mode_codes_round_trip_and_zero_means_none() {
    for (i, f) in Fault::ALL.iter().enumerate() {
        assert_eq!(f.code() as usize, i + 1);
        assert_eq!(Fault::from_code(f.code()), Some(*f));
    }
    assert_eq!(Fault::from_code(0), None);
    assert_eq!(Fault::from_code(Fault::ALL.len() as u8 + 1), None);
    assert_eq!(Fault::from_code(255), None);
    for m in [
        Mode::Disabled,
        Mode::Current,
        Mode::Velocity,
        Mode::Position,
    ] {
        assert_eq!(Mode::from_code(m.code()), Some(m));
    }
}

#[test]
fn cascade_structure_holds_the_reference_start_then_follows_the_step() {
    let mut s = ArmServo::new(&config(Structure::Cascade)).unwrap();
    let o = s.tick(&REST);
    for c in &o.commands {
        assert_eq!(c.mode, Mode::Position);
        assert_eq!(c.fault, None);
    }
    // on the reference with zero speed: the position loop asks for (almost) nothing; the
    // gravity feedforward is the model's g(q0) and the duty stays small
    assert_eq!(o.reference.q, Vector2::new(0.3, 1.1));
    assert!((o.measurements[0].position - 0.3).abs() < 1e-7);
    assert!((o.measurements[1].position - 1.1).abs() < 1e-7);
    // 200 ticks = 10 ms: the arm task (every 20 ticks) has moved to the step's target
    let mut last = o;
    for _ in 0..200 {
        last = s.tick(&REST);
    }
    assert_eq!(s.ticks(), 201);
    assert!((last.reference.q - Vector2::new(0.35, 1.05)).norm() < 1e-7);
    // the 0.05 rad error drives the position loops in opposite directions
    assert!(last.commands[0].velocity_ref > 0.0 && last.commands[1].velocity_ref < 0.0);
}

#[test]
fn computed_torque_structure_runs_current_mode() {
    let mut s = ArmServo::new(&config(Structure::ComputedTorque)).unwrap();
    let o = s.tick(&REST);
    for c in &o.commands {
        assert_eq!(c.mode, Mode::Current);
    }
    // on the reference at rest: i_ref = g(q0) / (N Kt) per joint, from the model directly
    let arm = config(Structure::ComputedTorque).arm;
    let g = arm.gravity(&Vector2::new(0.3, 1.1));
    let k = CascadeConfig::spec_default().motor.current_for_torque(1.0);
    assert!((o.commands[0].current_ref - g.x * k).abs() < 1e-4 * (g.x * k).abs().max(1.0));
    assert!((o.commands[1].current_ref - g.y * k).abs() < 1e-4 * (g.y * k).abs().max(1.0));
}

/// 100 A on one joint: over-current there, its bridge off (braking unsafe); the other joint,
/// holding the arm against gravity, starts its quick stop in the same tick (its command of
/// that tick is already the quick stop's velocity loop), whichever joint the cascade runs
/// first, then holds its position. A trip latches both, each quick-stopping and holding.
#[test]
fn a_fault_on_one_axis_quick_stops_the_other_in_the_same_tick_and_a_trip_latches_both() {
    for faulted in Joint::ALL {
        let mut s = ArmServo::new(&config(Structure::Cascade)).unwrap();
        let o = s.tick(&REST);
        assert_eq!(o.states, [DriveState::OperationEnabled; 2]);
        let mut current = [0.0; 2];
        current[faulted.index()] = 100.0;
        let o = s.tick(&ServoInputs { current, ..REST });
        let (f, h) = (faulted.index(), faulted.other().index());
        assert_eq!(o.commands[f].fault, Some(Fault::OverCurrent));
        assert_eq!(
            (o.commands[f].bridge, o.commands[f].duty),
            (Bridge::Off, 0.0)
        );
        assert_eq!(o.commands[h].fault, None);
        assert_eq!(o.commands[h].bridge, Bridge::Switching, "{faulted:?}");
        assert_eq!(o.commands[h].mode, Mode::Velocity, "{faulted:?}");
        assert_eq!(o.states[f], DriveState::Fault);
        assert_eq!(o.states[h], DriveState::QuickStopActive);
        // at rest: the ramp ends at once and the healthy joint holds
        let o = s.tick(&REST);
        assert_eq!(o.commands[h].mode, Mode::Position);
        assert_eq!(s.drive(faulted.other()).phase(), Phase::Hold);
        assert_eq!(o.commands[f].bridge, Bridge::Off);
    }

    let mut s = ArmServo::new(&config(Structure::Cascade)).unwrap();
    s.tick(&REST);
    s.trip(Fault::Watchdog);
    let o = s.tick(&REST);
    for (c, state) in o.commands.iter().zip(o.states) {
        assert_eq!(c.fault, Some(Fault::Watchdog));
        assert_eq!(state, DriveState::Fault); // at rest the quick stop is done at once
        assert_eq!(c.bridge, Bridge::Switching); // holding
    }
    assert_eq!(
        s.set_mode(Joint::Shoulder, Mode::Position),
        Err(Fault::Watchdog)
    );
}

/// A board's hardware trip on one bridge (`trip_axis`): that axis latches over-current with
/// its bridge off, the other quick-stops in the same call and then holds, exactly as for an
/// over-current the loops measured; a tick overrun (the processor's timing) brakes both.
#[test]
fn a_trip_on_one_axis_reacts_like_a_measured_fault_and_an_overrun_brakes_both() {
    for faulted in Joint::ALL {
        let mut s = ArmServo::new(&config(Structure::Cascade)).unwrap();
        s.tick(&REST);
        s.trip_axis(faulted, Fault::OverCurrent);
        let (f, h) = (faulted.index(), faulted.other().index());
        assert_eq!(s.states()[f], DriveState::Fault);
        assert_eq!(s.states()[h], DriveState::QuickStopActive);
        let o = s.tick(&REST);
        assert_eq!(
            (o.commands[f].fault, o.commands[f].bridge),
            (Some(Fault::OverCurrent), Bridge::Off)
        );
        assert_eq!(
            (o.commands[h].fault, o.commands[h].bridge),
            (None, Bridge::Switching)
        );
        // a second trip on the latched axis changes nothing
        s.trip_axis(faulted, Fault::Watchdog);
        assert_eq!(s.drive(faulted).fault(), Some(Fault::OverCurrent));
    }
    let mut s = ArmServo::new(&config(Structure::Cascade)).unwrap();
    s.tick(&REST);
    s.trip(Fault::TickOverrun);
    let o = s.tick(&REST);
    for c in &o.commands {
        assert_eq!(
            (c.fault, c.bridge),
            (Some(Fault::TickOverrun), Bridge::Brake)
        );
    }
    // the overrun has no condition in the measurement: a reset re-arms both axes
    assert_eq!(s.fault_reset(), Ok(()));
    assert_eq!(s.states(), [DriveState::SwitchOnDisabled; 2]);
}

#[test]
fn configuration_errors_name_the_part() {
    let mut c = config(Structure::Cascade);
    c.drives[1].tick_period = 100e-6;
    let e = ArmServo::new(&c).unwrap_err();
    assert_eq!((e.kind, e.field), (ErrorKind::OutOfRange, "drives"));

    let mut c = config(Structure::Cascade);
    c.encoders[0].bandwidth = 1e9;
    assert_eq!(ArmServo::new(&c).unwrap_err().scope, Some("encoders"));

    let mut c = config(Structure::Cascade);
    c.origin[1] = f32::NAN;
    let e = ArmServo::new(&c).unwrap_err();
    assert_eq!((e.kind, e.field), (ErrorKind::NonFinite, "origin"));

    let mut c = config(Structure::Cascade);
    c.reference = ReferenceConfig::MinimumJerk {
        from: Vector2::zeros(),
        to: Vector2::zeros(),
        start: 0.0,
        duration: 0.0,
    };
    let e = ArmServo::new(&c).unwrap_err();
    assert_eq!((e.scope, e.field), (Some("reference"), "duration"));
}

/// The drive powers up before its bus: nothing latches, both axes wait not ready to switch
/// on with their bridges off, and enable (`enable_at_power_up`) in the tick the bus enters its
/// window. A bus that then drops latches under-voltage on both joints (braking); a fault reset
/// is refused, naming the cause on each joint, while the bus stays low, and succeeds once it is
/// up: the joints come back switch on disabled, braking, and take the host's enable. A cause
/// on one joint only: the other is re-armed, the refusal names the one left.
#[test]
fn power_up_waits_for_the_bus_and_fault_reset_waits_for_the_cause() {
    let mut s = ArmServo::new(&config(Structure::ComputedTorque)).unwrap();
    let low = ServoInputs {
        bus_voltage: 5.0,
        ..REST
    };
    for _ in 0..3 {
        let o = s.tick(&low);
        assert_eq!(
            o.commands.map(|c| (c.fault, c.bridge)),
            [(None, Bridge::Off); 2]
        );
        assert_eq!(o.states, [DriveState::NotReadyToSwitchOn; 2]);
    }
    let o = s.tick(&REST);
    assert_eq!(o.states, [DriveState::OperationEnabled; 2]);
    assert!(
        o.commands
            .iter()
            .all(|c| c.mode == Mode::Current && c.fault.is_none())
    );

    let o = s.tick(&low);
    assert_eq!(o.commands.map(|c| c.fault), [Some(Fault::UnderVoltage); 2]);
    assert_eq!(o.commands.map(|c| c.bridge), [Bridge::Brake; 2]);
    assert_eq!(o.states, [DriveState::Fault; 2]);
    s.tick(&low);
    assert_eq!(
        s.fault_reset(),
        Err(ResetRefused {
            remaining: [Some(Fault::UnderVoltage); 2]
        })
    );
    assert_eq!(
        s.control(Control::FaultReset),
        Err([Some(Refused::CauseRemains(Fault::UnderVoltage)); 2])
    );
    assert_eq!(
        s.set_mode(Joint::Elbow, Mode::Current),
        Err(Fault::UnderVoltage)
    );
    // the bus comes up (48 V, inside 20..60 V): the next tick's measurement clears the cause
    let o = s.tick(&REST);
    assert!(o.commands.iter().all(|c| c.duty == 0.0));
    assert_eq!(s.fault_reset(), Ok(()));
    let o = s.tick(&REST);
    assert_eq!(o.states, [DriveState::SwitchOnDisabled; 2]);
    assert_eq!(o.commands.map(|c| c.bridge), [Bridge::Brake; 2]);
    // not in one step; then the table's 2, 3, 4
    assert!(matches!(
        s.control(Control::EnableOperation),
        Err([
            Some(Refused::NotAllowed { .. }),
            Some(Refused::NotAllowed { .. })
        ])
    ));
    for c in [
        Control::Shutdown,
        Control::SwitchOn,
        Control::EnableOperation,
    ] {
        s.control(c).unwrap();
    }
    let o = s.tick(&REST);
    assert_eq!(o.states, [DriveState::OperationEnabled; 2]);
    assert!(
        o.commands
            .iter()
            .all(|c| c.fault.is_none() && c.mode == Mode::Current && c.bridge == Bridge::Switching)
    );
    // a cause on one joint only
    let o = s.tick(&ServoInputs {
        current: [0.0, 100.0],
        ..REST
    });
    assert_eq!(o.commands[1].fault, Some(Fault::OverCurrent));
    assert_eq!(o.states, [DriveState::QuickStopActive, DriveState::Fault]);
    s.tick(&ServoInputs {
        current: [0.0, 100.0],
        ..REST
    });
    assert_eq!(
        s.fault_reset(),
        Err(ResetRefused {
            remaining: [None, Some(Fault::OverCurrent)]
        })
    );
}

/// An axis still driving in a fault's reaction keeps checking: holding after a watchdog trip,
/// a further fault (100 A: over-current, which opens the bridge; a bus at 70 V: over-voltage,
/// which brakes) ends the hold at once, and the first fault stays the one reported. Enabling
/// is refused while an axis is faulted (one axis alone cannot carry the arm).
#[test]
fn a_reaction_escalates_on_a_further_fault_and_no_axis_enables_beside_a_fault() {
    for (bad, bridge) in [
        (
            ServoInputs {
                current: [100.0, 0.0],
                ..REST
            },
            Bridge::Off,
        ),
        (
            ServoInputs {
                bus_voltage: 70.0,
                ..REST
            },
            Bridge::Brake,
        ),
    ] {
        let mut s = ArmServo::new(&config(Structure::Cascade)).unwrap();
        s.tick(&REST);
        s.trip(Fault::Watchdog);
        for _ in 0..3 {
            s.tick(&REST);
        }
        assert_eq!(s.drive(Joint::Shoulder).phase(), Phase::Hold);
        let o = s.tick(&bad);
        assert_eq!(o.commands[0].bridge, bridge, "{bad:?}");
        assert_eq!(o.commands[0].duty, 0.0);
        assert_eq!(o.commands[0].fault, Some(Fault::Watchdog));
    }

    let mut s = ArmServo::new(&config(Structure::Cascade)).unwrap();
    s.tick(&REST);
    s.tick(&ServoInputs {
        current: [0.0, 100.0],
        ..REST
    });
    assert_eq!(s.states(), [DriveState::QuickStopActive, DriveState::Fault]);
    assert_eq!(
        s.control_axis(Joint::Shoulder, Control::EnableOperation),
        Err(Refused::NotAllowed {
            state: DriveState::Fault,
            control: Control::EnableOperation
        })
    );
}

/// Enabling again after an interruption restarts the reference from its start (it does not
/// chase the reference that kept running) and is refused while a joint is farther from that
/// start than its following-error limit (0.5 rad here).
#[test]
fn re_enabling_restarts_the_reference_and_refuses_off_it() {
    let cfg = config(Structure::Cascade);
    let ReferenceConfig::Step(step) = cfg.reference else {
        unreachable!()
    };
    let enable = |s: &mut ArmServo| {
        s.fault_reset().unwrap();
        s.control(Control::Shutdown).unwrap();
        s.control(Control::SwitchOn).unwrap();
        s.control(Control::EnableOperation)
    };
    // at rest on the step's start; the step (at 0.01 s) has happened by 0.02 s
    let mut s = ArmServo::new(&cfg).unwrap();
    let mut o = s.tick(&REST);
    for _ in 0..400 {
        o = s.tick(&REST);
    }
    assert_eq!(o.reference.q, step.to);
    s.trip(Fault::Watchdog);
    for _ in 0..10 {
        s.tick(&REST);
    }
    assert_eq!(enable(&mut s), Ok(()));
    let o = s.tick(&REST);
    assert_eq!(o.states, [DriveState::OperationEnabled; 2]);
    assert_eq!(o.reference.q, step.from, "the reference restarted");
    for _ in 0..400 {
        s.tick(&REST);
    }
    assert_eq!(s.tick(&REST).reference.q, step.to);

    // the shoulder moved 0.6 rad (by hand, braking) while faulted: enabling is refused there
    let mut s = ArmServo::new(&cfg).unwrap();
    s.tick(&REST);
    s.trip(Fault::Watchdog);
    let counts = (0.6 * 16384.0 * 100.0 / core::f64::consts::TAU) as u32;
    for k in 1..=10u32 {
        s.tick(&ServoInputs {
            encoder: [counts * k / 10, 0],
            link_encoder: [0; 2],
            ..REST
        });
    }
    let moved = ServoInputs {
        encoder: [counts, 0],
        link_encoder: [0; 2],
        ..REST
    };
    // the speed estimate settles (a fault reset checks over-speed on it)
    for _ in 0..400 {
        s.tick(&moved);
    }
    assert_eq!(enable(&mut s), Err([Some(Refused::OffReference), None]));
}

/// The staggered loop schedule seen from outside ([`firmware_core::schedule`]): the SPEC design
/// (dividers 4 and 20) on the seed circle with the encoders held at the circle's start. What
/// changes from one tick to the next tells which task ran: the sampled reference (the arm
/// task), an axis' velocity reference (its position loop), its current reference (its velocity
/// loop). No tick runs two of them, and each runs where `staggered(4, 20)` puts it. (The
/// residual monitors are off: with the currents held at zero they would see a broken armature.)
#[test]
fn the_outer_loops_and_the_arm_task_run_one_a_tick_at_their_phases() {
    use firmware_core::design::ArmDesign;
    use firmware_core::schedule::staggered;
    use firmware_core::trajectory::{CircleParams, TickReference};
    let mut d = ArmDesign::spec_default();
    d.reference = ReferenceConfig::Circle(CircleParams::SEED);
    let start = TickReference::new(&d.reference, &d.arm_with_rotors().unwrap(), d.tick_period)
        .unwrap()
        .joint(0);
    d.origin = [start.q.x, start.q.y];
    let mut cfg = d.config().unwrap();
    for c in &mut cfg.drives {
        c.faults.armature_residual = None;
        c.faults.current_tracking = None;
    }
    cfg.supervision.momentum = None;
    let phases = staggered(4, 20);
    assert_eq!(cfg.drives.map(|c| c.phases), phases);
    let mut s = ArmServo::new(&cfg).unwrap();
    let mut prev = s.tick(&REST);
    let mut seen = [[0u32; 5]; 20];
    for _ in 1..400 {
        let o = s.tick(&REST);
        let n = (s.ticks() - 1) as usize;
        let ran = [
            o.reference != prev.reference,
            o.commands[0].velocity_ref != prev.commands[0].velocity_ref,
            o.commands[1].velocity_ref != prev.commands[1].velocity_ref,
            o.commands[0].current_ref != prev.commands[0].current_ref,
            o.commands[1].current_ref != prev.commands[1].current_ref,
        ];
        assert!(
            o.commands.iter().all(|c| c.fault.is_none()),
            "tick {n}: {:?}",
            o.commands.map(|c| c.fault)
        );
        assert!(ran.iter().filter(|r| **r).count() <= 1, "tick {n}: {ran:?}");
        for (k, r) in ran.iter().enumerate() {
            seen[n % 20][k] += u32::from(*r);
        }
        prev = o;
    }
    for (n, row) in seen.iter().enumerate() {
        let n = n as u32;
        let expected = [
            n == 0,
            n == phases[0].position,
            n == phases[1].position,
            n % 4 == phases[0].velocity,
            n % 4 == phases[1].velocity,
        ];
        for (k, e) in expected.iter().enumerate() {
            // 400 ticks: each phase of the 20-tick period came 20 times (19 for phase 0 after
            // the first tick); a task seen there every time, or never
            assert_eq!(row[k] > 0, *e, "phase {n}, task {k}: {row:?}");
            if *e {
                assert!(row[k] >= 19, "phase {n}, task {k}: {row:?}");
            }
        }
    }
}
