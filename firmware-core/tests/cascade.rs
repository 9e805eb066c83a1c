//! Cascade faults, configuration validation, and "no input makes it panic or leave its limits".

use firmware_core::ErrorKind;
use firmware_core::bridge::Bridge;
use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Phase, Setpoint};
use firmware_core::fault::{Fault, Reaction};
use firmware_core::filter::FilterConfig;
use firmware_core::friction::StaticFriction;
use firmware_core::friction::compensation::{CompensationConfig, ErrorSource, VelocitySource};
use firmware_core::friction::lugre::{LugreParams, Scheme};
use firmware_core::friction::observer::ObserverConfig;
use proptest::prelude::*;

const M0: Measurement = Measurement {
    position: 0.0,
    velocity: Some(0.0),
    current: 0.0,
    bus_voltage: 48.0,
};

fn armed(mode: Mode) -> Cascade {
    let mut c = Cascade::new(&CascadeConfig::spec_default()).unwrap();
    c.set_mode(mode).unwrap();
    // a few healthy ticks first
    for _ in 0..50 {
        let cmd = c.tick(&M0, &Setpoint::default());
        assert_eq!(cmd.fault, None);
    }
    c
}

/// Each fault kind: the tick that sees the condition latches it and outputs duty 0; the next
/// ticks stay at 0 even once the condition is gone; clear is refused while it holds and
/// accepted after, and leaves the axis disabled.
#[test]
fn every_fault_latches_within_one_tick_and_clears_only_when_gone() {
    let cfg = CascadeConfig::spec_default();
    let f = cfg.faults;
    let cases: [(Mode, Measurement, Setpoint, Fault); 10] = [
        (
            Mode::Current,
            Measurement {
                current: f32::NAN,
                ..M0
            },
            Setpoint::default(),
            Fault::NonFiniteMeasurement,
        ),
        (
            Mode::Current,
            Measurement {
                position: f32::INFINITY,
                ..M0
            },
            Setpoint::default(),
            Fault::NonFiniteMeasurement,
        ),
        (
            Mode::Velocity,
            Measurement {
                velocity: Some(f32::NAN),
                ..M0
            },
            Setpoint::default(),
            Fault::NonFiniteMeasurement,
        ),
        (
            Mode::Velocity,
            M0,
            Setpoint {
                velocity: f32::NAN,
                ..Setpoint::default()
            },
            Fault::NonFiniteSetpoint,
        ),
        (
            Mode::Current,
            Measurement {
                current: f.current_trip + 0.1,
                ..M0
            },
            Setpoint::default(),
            Fault::OverCurrent,
        ),
        (
            Mode::Position,
            M0,
            Setpoint {
                position: f.following_error + 0.01,
                ..Setpoint::default()
            },
            Fault::FollowingError,
        ),
        (
            Mode::Velocity,
            Measurement {
                velocity: Some(-f.overspeed - 0.1),
                ..M0
            },
            Setpoint::default(),
            Fault::OverSpeed,
        ),
        (
            Mode::Current,
            Measurement {
                bus_voltage: f.bus_voltage.0 - 0.1,
                ..M0
            },
            Setpoint::default(),
            Fault::UnderVoltage,
        ),
        (
            Mode::Current,
            Measurement {
                bus_voltage: f.bus_voltage.1 + 0.1,
                ..M0
            },
            Setpoint::default(),
            Fault::OverVoltage,
        ),
        (
            Mode::Current,
            Measurement {
                position: f.position_limits.1 + 1.0,
                ..M0
            },
            Setpoint::default(),
            Fault::PositionLimit,
        ),
    ];
    for (mode, bad, sp, fault) in cases {
        let mut c = armed(mode);
        let cmd = c.tick(&bad, &sp);
        assert_eq!(cmd.fault, Some(fault), "{fault:?}");
        // the reaction starts in the tick the fault is seen (table of fault::reaction)
        let (phase, bridge) = match fault.reaction() {
            Reaction::QuickStopHold | Reaction::QuickStopBrake => {
                (Phase::QuickStop, Bridge::Switching)
            }
            Reaction::Brake => (Phase::Brake, Bridge::Brake),
            Reaction::Off => (Phase::Off, Bridge::Off),
        };
        assert_eq!((c.phase(), cmd.bridge), (phase, bridge), "{fault:?}");
        if bridge != Bridge::Switching {
            assert_eq!((cmd.duty, cmd.mode), (0.0, Mode::Disabled), "{fault:?}");
        }
        assert_eq!(c.set_mode(mode), Err(fault));
        // condition gone, but still latched: at standstill the quick stop ends in its hold
        // or brake (within the ramp from the measured speed: 0.15 s from 7.6 rad/s)
        let mut cmd = c.tick(&M0, &Setpoint::default());
        for _ in 0..4000 {
            if c.phase() != Phase::QuickStop {
                break;
            }
            cmd = c.tick(&M0, &Setpoint::default());
        }
        let (phase, bridge) = match fault.reaction() {
            Reaction::QuickStopHold => (Phase::Hold, Bridge::Switching),
            Reaction::QuickStopBrake | Reaction::Brake => (Phase::Brake, Bridge::Brake),
            Reaction::Off => (Phase::Off, Bridge::Off),
        };
        assert_eq!(cmd.fault, Some(fault));
        assert_eq!((c.phase(), cmd.bridge), (phase, bridge), "{fault:?}");
        // clearing while the condition holds is refused
        assert_eq!(c.clear_fault(&bad, &sp), Err(fault), "{fault:?}");
        assert_eq!(c.fault(), Some(fault));
        assert_eq!(c.clear_fault(&M0, &Setpoint::default()), Ok(()));
        assert_eq!((c.fault(), c.mode()), (None, Mode::Disabled));
        c.set_mode(mode).unwrap();
        assert_eq!(c.tick(&M0, &Setpoint::default()).fault, None);
    }
}

#[test]
fn sustained_overcurrent_trips_after_exactly_k_ticks() {
    let cfg = CascadeConfig::spec_default();
    let k = cfg.faults.sustained_ticks;
    let mut c = armed(Mode::Current);
    let over = Measurement {
        current: cfg.faults.current_sustained + 0.5,
        ..M0
    };
    for n in 1..k {
        assert_eq!(c.tick(&over, &Setpoint::default()).fault, None, "tick {n}");
    }
    let cmd = c.tick(&over, &Setpoint::default());
    assert_eq!(
        (cmd.fault, c.phase()),
        (Some(Fault::SustainedOverCurrent), Phase::QuickStop)
    );
    assert_eq!(
        c.clear_fault(&over, &Setpoint::default()),
        Err(Fault::SustainedOverCurrent)
    );
    assert_eq!(c.clear_fault(&M0, &Setpoint::default()), Ok(()));
    // a dip below the limit restarts the count
    c.set_mode(Mode::Current).unwrap();
    for _ in 0..k - 1 {
        c.tick(&over, &Setpoint::default());
    }
    c.tick(&M0, &Setpoint::default());
    for _ in 0..k - 1 {
        assert_eq!(c.tick(&over, &Setpoint::default()).fault, None);
    }
}

#[test]
fn disabled_outputs_zero_and_following_error_only_in_position_mode() {
    let mut c = Cascade::new(&CascadeConfig::spec_default()).unwrap();
    let far = Setpoint {
        position: 100.0,
        current: 5.0,
        velocity: 3.0,
        ..Setpoint::default()
    };
    assert_eq!(c.tick(&M0, &far).duty, 0.0);
    c.set_mode(Mode::Velocity).unwrap();
    assert_eq!(c.tick(&M0, &far).fault, None);
    c.set_mode(Mode::Position).unwrap();
    assert_eq!(c.tick(&M0, &far).fault, Some(Fault::FollowingError));
}

#[test]
fn every_cascade_field_is_validated() {
    let ok = CascadeConfig::spec_default();
    assert!(Cascade::new(&ok).is_ok());
    let check = |cfg: CascadeConfig, kind: ErrorKind, scope: &str, field: &str| {
        let e = Cascade::new(&cfg).unwrap_err();
        // "" for a top-level field
        assert_eq!(
            (e.kind, e.scope.unwrap_or(""), e.field),
            (kind, scope, field),
            "{e}"
        );
    };
    check(
        CascadeConfig {
            tick_period: 0.0,
            ..ok
        },
        ErrorKind::NonPositive,
        "",
        "tick_period",
    );
    check(
        CascadeConfig {
            tick_period: f32::NAN,
            ..ok
        },
        ErrorKind::NonFinite,
        "",
        "tick_period",
    );
    check(
        CascadeConfig {
            velocity_divider: 0,
            ..ok
        },
        ErrorKind::NonPositive,
        "",
        "velocity_divider",
    );
    check(
        CascadeConfig {
            position_divider: 0,
            ..ok
        },
        ErrorKind::NonPositive,
        "",
        "position_divider",
    );
    check(
        CascadeConfig {
            duty_max: 0.0,
            ..ok
        },
        ErrorKind::OutOfRange,
        "",
        "duty_max",
    );
    check(
        CascadeConfig {
            duty_max: 1.5,
            ..ok
        },
        ErrorKind::OutOfRange,
        "",
        "duty_max",
    );
    check(
        CascadeConfig {
            velocity_estimator_bandwidth: 1e5,
            ..ok
        },
        ErrorKind::OutOfRange,
        "",
        "velocity_estimator_bandwidth",
    );
    check(
        CascadeConfig {
            velocity_estimator_bandwidth: -1.0,
            ..ok
        },
        ErrorKind::NonPositive,
        "",
        "velocity_estimator_bandwidth",
    );
    let mut m = ok;
    for (i, field) in [
        "resistance",
        "inductance",
        "torque_constant",
        "back_emf_constant",
        "rotor_inertia",
        "gear_ratio",
    ]
    .into_iter()
    .enumerate()
    {
        m.motor = ok.motor;
        let v = [
            &mut m.motor.resistance,
            &mut m.motor.inductance,
            &mut m.motor.torque_constant,
            &mut m.motor.back_emf_constant,
            &mut m.motor.rotor_inertia,
            &mut m.motor.gear_ratio,
        ];
        *v.into_iter().nth(i).unwrap() = 0.0;
        check(m, ErrorKind::NonPositive, "motor", field);
    }
    m.motor = ok.motor;
    m.motor.viscous_friction = -1.0;
    check(m, ErrorKind::Negative, "motor", "viscous_friction");
    let mut p = ok;
    p.current_loop.output_limits = (5.0, -5.0);
    check(p, ErrorKind::InvertedRange, "current_loop", "output_limits");
    let mut p = ok;
    p.velocity_loop.setpoint_weight = f32::NAN;
    check(p, ErrorKind::NonFinite, "velocity_loop", "setpoint_weight");
    let mut p = ok;
    p.position_loop.derivative_filter = 0.0;
    check(
        p,
        ErrorKind::OutOfRange,
        "position_loop",
        "derivative_filter",
    );
    let f = |g: fn(&mut CascadeConfig), kind, field| {
        let mut c = ok;
        g(&mut c);
        check(c, kind, "faults", field);
    };
    f(
        |c| c.faults.current_trip = 0.0,
        ErrorKind::NonPositive,
        "current_trip",
    );
    f(
        |c| c.faults.current_sustained = 40.0,
        ErrorKind::OutOfRange,
        "current_sustained",
    );
    f(
        |c| c.faults.current_sustained = -1.0,
        ErrorKind::NonPositive,
        "current_sustained",
    );
    f(
        |c| c.faults.sustained_ticks = 0,
        ErrorKind::NonPositive,
        "sustained_ticks",
    );
    f(
        |c| c.faults.following_error = f32::INFINITY,
        ErrorKind::NonFinite,
        "following_error",
    );
    f(
        |c| c.faults.overspeed = 0.0,
        ErrorKind::NonPositive,
        "overspeed",
    );
    f(
        |c| c.faults.bus_voltage = (60.0, 20.0),
        ErrorKind::InvertedRange,
        "bus_voltage",
    );
    f(
        |c| c.faults.bus_voltage = (0.0, 20.0),
        ErrorKind::NonPositive,
        "bus_voltage",
    );
    f(
        |c| c.faults.position_limits = (1.0, -1.0),
        ErrorKind::InvertedRange,
        "position_limits",
    );
}

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -100.0f32..100.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(1e30f32),
        1 => Just(-1e30f32),
        1 => any::<f32>(),
    ]
}

fn any_measurement() -> impl Strategy<Value = Measurement> {
    (
        any_f32(),
        prop::option::of(any_f32()),
        any_f32(),
        prop_oneof![3 => 20.0f32..60.0, 1 => any_f32()],
    )
        .prop_map(|(position, velocity, current, bus_voltage)| Measurement {
            position,
            velocity,
            current,
            bus_voltage,
        })
}

fn any_setpoint() -> impl Strategy<Value = Setpoint> {
    (any_f32(), any_f32(), any_f32(), any_f32()).prop_map(
        |(position, velocity, torque, current)| Setpoint {
            position,
            velocity,
            torque,
            current,
            current_feedforward: 0.0,
        },
    )
}

fn any_compensation() -> impl Strategy<Value = CompensationConfig> {
    (0u8..4, 0.0f32..100.0).prop_map(|(kind, k)| match kind {
        0 => CompensationConfig::None,
        1 => CompensationConfig::static_model(StaticFriction::CoulombViscous {
            coulomb: 0.3,
            viscous: 0.1,
            band: 1e-3,
        }),
        2 => CompensationConfig::lugre(LugreParams::stiff_joint(1.0), k),
        _ => CompensationConfig::Lugre {
            observer: ObserverConfig {
                params: LugreParams::CLASSIC_1995,
                gain: k,
                scheme: Scheme::BackwardEuler,
            },
            velocity: VelocitySource::Estimated,
            error: ErrorSource::Velocity,
        },
    })
}

/// No filter, a notch or a low-pass, frequencies as fractions of the velocity loop's Nyquist
/// (`prop_filter` in [`any_config`] drops the invalid ones).
fn any_filter() -> impl Strategy<Value = Option<FilterConfig>> {
    prop_oneof![
        Just(None),
        (10.0f32..2000.0, 5.0f32..1000.0, 3.5f32..60.0).prop_map(|(frequency, width, depth)| {
            Some(FilterConfig::Notch {
                frequency,
                width,
                depth,
            })
        }),
        (10.0f32..2000.0, 0.3f32..5.0)
            .prop_map(|(frequency, q)| Some(FilterConfig::LowPass { frequency, q })),
    ]
}

fn any_config() -> impl Strategy<Value = CascadeConfig> {
    (
        (1e-5f32..1e-3, 1u32..10, 1u32..50, 0.05f32..1.0),
        (100.0f32..5000.0, 1.0f32..100.0, 0.1f32..100.0, 0.01f32..1.0),
        any_compensation(),
        [any_filter(), any_filter()],
        proptest::option::of(0.01f32..0.5),
        [any_filter(), any_filter()],
    )
        .prop_map(
            |(
                (h, nv, np, duty_max),
                (wc, wv_div, jl, dmx),
                friction,
                filters,
                dob,
                current_filters,
            )| {
                let base = CascadeConfig::spec_default();
                let motor = base.motor;
                let mut t = firmware_core::cascade::Tuning::spec_default(&motor);
                t.current_bandwidth = wc.max(1.5 * motor.resistance / motor.inductance);
                t.velocity_bandwidth = t.current_bandwidth / wv_div.max(2.0);
                t.joint_inertia = motor.reflected_inertia() + jl;
                t.current_limit = 20.0 * dmx;
                CascadeConfig {
                    tick_period: h,
                    velocity_divider: nv,
                    position_divider: np,
                    duty_max,
                    velocity_estimator_bandwidth: 0.4 / h,
                    friction,
                    filters,
                    current_filters,
                    // a disturbance observer at a fraction of its largest bandwidth 0.5/(nv h)
                    disturbance_observer: dob.map(|g| firmware_core::dob::DobConfig {
                        inertia: t.joint_inertia,
                        bandwidth: g / (nv as f32 * h),
                        limit: 20.0,
                    }),
                    ..CascadeConfig::tuned(&motor, &t, h, base.faults)
                }
            },
        )
        .prop_filter("valid configurations only", |cfg| Cascade::new(cfg).is_ok())
}

#[test]
fn friction_compensation_is_validated_in_its_scope() {
    let mut c = CascadeConfig::spec_default();
    let mut bad = LugreParams::PAPER_JOINT;
    bad.curve.stiction = 0.1; // below Fc
    c.friction = CompensationConfig::lugre(bad, 1.0);
    let e = Cascade::new(&c).unwrap_err();
    assert_eq!(
        (e.kind, e.scope, e.field),
        (ErrorKind::OutOfRange, Some("friction"), "stiction")
    );
    c.friction = CompensationConfig::lugre(LugreParams::PAPER_JOINT, -1.0);
    let e = Cascade::new(&c).unwrap_err();
    assert_eq!(
        (e.kind, e.scope, e.field),
        (ErrorKind::Negative, Some("friction"), "gain")
    );
}

/// Static compensation fed by the velocity reference: the torque feedforward the velocity loop
/// receives is exactly the model's force at w_ref (velocity mode, first velocity update).
#[test]
fn static_compensation_enters_the_torque_feedforward() {
    let model = StaticFriction::CoulombViscous {
        coulomb: 0.3,
        viscous: 0.1,
        band: 1e-3,
    };
    let mut cfg = CascadeConfig::spec_default();
    cfg.friction = CompensationConfig::static_model(model);
    let mut with = Cascade::new(&cfg).unwrap();
    let mut without = Cascade::new(&CascadeConfig::spec_default()).unwrap();
    with.set_mode(Mode::Velocity).unwrap();
    without.set_mode(Mode::Velocity).unwrap();
    let sp = Setpoint {
        velocity: 0.05,
        ..Setpoint::default()
    };
    let a = with.tick(&M0, &sp);
    let b = without.tick(&M0, &sp);
    assert!(
        (a.friction - model.force(0.05)).abs() < 1e-7,
        "{}",
        a.friction
    );
    // the velocity PI adds F / (N Kt) amperes
    let amps = model.force(0.05) / (100.0 * 0.056);
    assert!((a.current_ref - b.current_ref - amps).abs() < 1e-5);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    /// Random valid configurations and random measurement/setpoint/mode sequences, including
    /// NaN, ±∞ and 1e30: no panic, |duty| <= duty_max always, a non-finite input always
    /// faults in the same tick, a non-finite measurement never leaves the bridge switching,
    /// and a faulted axis switches only in its quick stop or hold.
    #[test]
    fn no_input_panics_or_leaves_the_duty_limits(
        cfg in any_config(),
        seq in prop::collection::vec((any_measurement(), any_setpoint(), 0u8..5), 1..200),
    ) {
        let mut c = Cascade::new(&cfg).unwrap();
        for (m, sp, op) in seq {
            match op {
                0 => { let _ = c.set_mode(Mode::Current); }
                1 => { let _ = c.set_mode(Mode::Velocity); }
                2 => { let _ = c.set_mode(Mode::Position); }
                3 => { let _ = c.clear_fault(&m, &sp); }
                _ => {}
            }
            let cmd = c.tick(&m, &sp);
            prop_assert!(cmd.duty.is_finite() && cmd.duty.abs() <= cfg.duty_max, "{cmd:?}");
            let finite_in = m.position.is_finite() && m.current.is_finite() && m.bus_voltage.is_finite()
                && m.velocity.is_none_or(f32::is_finite)
                && sp.position.is_finite() && sp.velocity.is_finite() && sp.torque.is_finite() && sp.current.is_finite();
            let measured = m.position.is_finite() && m.current.is_finite() && m.bus_voltage.is_finite()
                && m.velocity.is_none_or(f32::is_finite);
            if !finite_in {
                prop_assert!(cmd.fault.is_some());
            }
            if !measured {
                // the feedback is in doubt: never switching on it
                prop_assert!(cmd.bridge != Bridge::Switching, "{cmd:?}");
            }
            if cmd.bridge != Bridge::Switching {
                prop_assert_eq!(cmd.duty, 0.0);
            }
            if cmd.fault.is_some() && cmd.bridge == Bridge::Switching {
                // a faulted axis switches only for its quick stop or its hold
                prop_assert!(matches!(c.phase(), Phase::QuickStop | Phase::Hold), "{:?}", c.phase());
            }
        }
    }
}

/// A fault reset is refused while the residual monitors still see the cause: a current
/// sensor reading 3 A high trips the electrical residual (R δ = 1.8 V against 0.48 V) and, while
/// the axis brakes at rest with the offset still there, the filtered residual stays at -1.8 V:
/// the reset is refused naming it; once the offset is gone and the filter has decayed it is
/// accepted.
#[test]
fn a_fault_reset_waits_for_the_residual_to_clear() {
    let mut cfg = CascadeConfig::spec_default();
    cfg.faults.armature_residual = Some(firmware_core::fault::ResidualConfig {
        threshold: 0.48,
        time_constant: 2e-3,
    });
    let mut c = Cascade::new(&cfg).unwrap();
    c.set_mode(Mode::Current).unwrap();
    for _ in 0..10 {
        c.tick(&M0, &Setpoint::default());
    }
    let offset = Measurement { current: 3.0, ..M0 };
    let cmd = c.tick(&offset, &Setpoint::default());
    assert_eq!(cmd.fault, Some(Fault::ArmatureResidual));
    for _ in 0..400 {
        c.tick(&offset, &Setpoint::default());
    }
    assert_eq!(c.phase(), Phase::Brake);
    let (r, _) = c.residuals();
    assert!((r.unwrap() + 1.8).abs() < 0.01, "{r:?}");
    assert_eq!(
        c.clear_fault(&offset, &Setpoint::default()),
        Err(Fault::ArmatureResidual)
    );
    for _ in 0..400 {
        c.tick(&M0, &Setpoint::default());
    }
    assert_eq!(c.clear_fault(&M0, &Setpoint::default()), Ok(()));
}
