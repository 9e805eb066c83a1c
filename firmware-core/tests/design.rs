//! The drive design against the rules written out by hand (SPEC motor, paper arm), per-joint
//! motors, typed errors, and "a design `config` accepts builds a stack that cannot panic".

use firmware_core::design::{
    ArmDesign, Compensation, DesignError, IdealGains, JointDesign, Loop, Part,
};
use firmware_core::error::ErrorKind;
use firmware_core::estimate::{resolved_angle, ulp};
use firmware_core::friction::compensation::CompensationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::joint::Joint;
use firmware_core::pid::{AntiWindup, Gains};
use firmware_core::servo::{ArmFriction, ArmServo, ServoInputs, Structure};
use proptest::prelude::*;
use std::f32::consts::TAU;

fn rel(a: f32, b: f32) -> f32 {
    ((a - b) / b).abs()
}

#[test]
fn spec_design_gives_the_hand_derived_limits_and_gains() {
    let cfg = ArmDesign::spec_default().config().unwrap();
    let d = &cfg.drives[0];
    // top speed 48 / (0.056 * 100) = 8.5714 rad/s
    assert!(rel(d.position_loop.output_limits.1, 0.8 * 8.571_428) < 1e-6);
    assert!(rel(d.faults.overspeed, 0.95 * 8.571_428) < 1e-6);
    assert_eq!(d.faults.current_trip, 30.0);
    assert_eq!(d.faults.current_sustained, 18.0);
    assert_eq!(d.faults.sustained_ticks, 20_000);
    assert_eq!(d.faults.bus_voltage, (24.0, 60.0));
    assert_eq!(d.faults.position_limits, (-10.0, 10.0));
    assert_eq!(d.velocity_loop.output_limits, (-20.0, 20.0));
    assert_eq!(d.current_loop.output_limits, (-48.0, 48.0));
    // current PI: kp = L ωc = 1.4e-3 * 2π 1000 = 8.7965 V/A, Ti = L/R = 2.333 ms
    let Gains::Ideal { kp, ti, .. } = d.current_loop.gains else {
        panic!("ideal form")
    };
    assert!(rel(kp, 8.796_459) < 1e-6 && rel(ti.unwrap(), 1.4e-3 / 0.6) < 1e-6);
    // velocity PI on J = p1 + 2 p2 + N² Jm = 8.77 + 1.02 + 0.366 = 10.156 kg m²:
    // kp = J ωv / (N Kt) = 10.156 * 2π 50 / 5.6 = 569.87 A/(rad/s); the elbow's J = 0.62 + 0.366
    let Gains::Ideal { kp, ti, .. } = d.velocity_loop.gains else {
        panic!("ideal form")
    };
    assert!(rel(kp, 10.156 * 314.159_27 / 5.6) < 1e-5, "{kp}");
    assert!(rel(ti.unwrap(), 4.0 / 314.159_27) < 1e-6);
    let Gains::Ideal { kp, .. } = cfg.drives[1].velocity_loop.gains else {
        panic!("ideal form")
    };
    assert!(rel(kp, 0.986 * 314.159_27 / 5.6) < 1e-5, "{kp}");
    // computed torque ω = 2π 5: Kp = ω² = 986.96, Kv = 2ω = 62.83
    assert!(rel(cfg.computed_torque_gains.0[1], 986.960_4) < 1e-6);
    assert!(rel(cfg.computed_torque_gains.1[0], 62.831_85) < 1e-6);
    // the stack's arm carries the rotors: p1 = 8.77 + 0.366, p4 = 0.62 + 0.366
    let [p1, p2, _, p4] = cfg.arm.coefficients();
    assert!(rel(p1, 9.136) < 1e-6 && rel(p2, 0.51) < 1e-6 && rel(p4, 0.986) < 1e-6);
}

/// A shoulder and an elbow with different gearboxes and motors.
fn mixed() -> ArmDesign {
    let mut d = ArmDesign::spec_default();
    let e = &mut d.joints[1];
    e.motor.gear_ratio = 160.0;
    e.motor.torque_constant = 0.031;
    e.motor.back_emf_constant = 0.031;
    e.motor.rotor_inertia = 1.2e-5;
    e.current_limit = 8.0;
    d
}

#[test]
fn each_joint_is_designed_with_its_own_motor_gear_and_limits() {
    let cfg = mixed().config().unwrap();
    let [s, e] = &cfg.drives;
    assert_eq!(s.motor.gear_ratio, 100.0);
    assert_eq!(e.motor.gear_ratio, 160.0);
    // elbow: top speed 48 / (0.031 * 160) = 9.6774 rad/s, trip 1.5 * 8 A
    assert!(rel(e.position_loop.output_limits.1, 0.8 * 9.677_419) < 1e-6);
    assert_eq!(e.faults.current_trip, 12.0);
    assert_eq!(s.faults.current_trip, 30.0);
    // the elbow's reflected rotor: 160² * 1.2e-5 = 0.3072 kg m² on p4
    let [_, _, _, p4] = cfg.arm.coefficients();
    assert!(rel(p4, 0.62 + 0.3072) < 1e-6);
    // velocity kp = J ωv / (N Kt) with the elbow's own J and N Kt = 4.96 N m/A
    let Gains::Ideal { kp, .. } = e.velocity_loop.gains else {
        panic!("ideal form")
    };
    assert!(rel(kp, 0.9272 * 314.159_27 / 4.96) < 1e-5, "{kp}");
    assert!(ArmServo::new(&cfg).is_ok());
}

#[test]
fn computed_torque_sends_each_joint_its_own_current_per_newton_metre() {
    // the encoders' zero at q = (0, 5 mrad), the reference holding q = 0: eq. 11 at rest gives
    // tau = D(q) (-Kp e) + g(q) with e = (0, 0.005), Kp = (2π 5)² = 986.96 1/s², and each
    // drive's current reference is its joint's torque over its own N Kt
    let mut d = mixed();
    d.structure = Structure::ComputedTorque;
    d.origin = [0.0, 0.005];
    let mut s = ArmServo::new(&d.config().unwrap()).unwrap();
    let o = s.tick(&ServoInputs {
        encoder: [0; 2],
        link_encoder: [0; 2],
        current: [0.0; 2],
        bus_voltage: 48.0,
    });
    let kp_e = 986.960_4 * 0.005;
    let g2 = 6.174 * 0.005f32.sin();
    // D12 = p3 + p2 cos q2, D22 = p4 + N2² Jm2 = 0.62 + 160² 1.2e-5
    let tau1 = -(0.76 + 0.51 * 0.005f32.cos()) * kp_e + g2;
    let tau2 = -(0.62 + 0.3072) * kp_e + g2;
    let [i1, i2] = o.commands.map(|c| c.current_ref);
    assert!(rel(i1, tau1 / 5.6) < 1e-4, "{i1} vs {}", tau1 / 5.6);
    assert!(rel(i2, tau2 / 4.96) < 1e-4, "{i2} vs {}", tau2 / 4.96);
}

#[test]
fn errors_name_the_joint_and_the_design_field() {
    let mut d = ArmDesign::spec_default();
    d.joints[1].motor.resistance = -0.6;
    let e = d.config().unwrap_err();
    assert_eq!(
        (e.joint, e.part, e.error.kind, e.error.field),
        (
            Some(Joint::Elbow),
            Part::Motor,
            ErrorKind::NonPositive,
            "resistance"
        )
    );

    let mut d = ArmDesign::spec_default();
    d.joints[0].gains.velocity = Some(IdealGains {
        kp: 1.0,
        ti: Some(-1.0),
        td: 0.0,
        setpoint_weight: None,
    });
    let e = d.config().unwrap_err();
    assert_eq!(
        (e.joint, e.part, e.error.field),
        (Some(Joint::Shoulder), Part::Gains(Loop::Velocity), "ti")
    );

    // a current loop slower than the armature's own pole R/L = 428.6 rad/s cannot be designed
    let mut d = ArmDesign::spec_default();
    d.joints[0].bandwidth.current = 400.0;
    let e = d.config().unwrap_err();
    assert_eq!((e.joint, e.part), (Some(Joint::Shoulder), Part::Drive));
    assert_eq!(e.error.field, "setpoint_weight");

    let mut d = ArmDesign::spec_default();
    d.pll_bandwidth = 0.5 / 50e-6 * 1.01;
    assert_eq!(d.config().unwrap_err().part, Part::PllBandwidth);

    let mut d = ArmDesign::spec_default();
    d.compensation = Compensation::Lugre {
        observer_gain: f32::NAN,
        adaptation: None,
    };
    let e: DesignError = d.config().unwrap_err();
    assert_eq!((e.joint, e.part), (None, Part::ObserverGain));
}

#[test]
fn overrides_replace_one_loop_with_the_stated_anti_windup() {
    let mut d = ArmDesign::spec_default();
    d.joints[1].gains.current = Some(IdealGains {
        kp: 5.0,
        ti: Some(1e-4),
        td: 0.0,
        setpoint_weight: None,
    });
    d.joints[1].gains.position = Some(IdealGains {
        kp: 30.0,
        ti: None,
        td: 0.0,
        setpoint_weight: None,
    });
    let cfg = d.config().unwrap();
    let c = &cfg.drives[1].current_loop;
    assert_eq!(c.setpoint_weight, 1.0);
    // Tt = max(Ti, 20 h) = max(0.1 ms, 1 ms)
    assert_eq!(
        c.anti_windup,
        AntiWindup::BackCalculation {
            tracking_time: 20.0 * 50e-6
        }
    );
    let p = &cfg.drives[1].position_loop;
    assert_eq!(p.anti_windup, AntiWindup::Clamping);
    assert!(matches!(
        p.gains,
        Gains::Ideal {
            kp: 30.0,
            ti: None,
            ..
        }
    ));
    // the shoulder keeps its bandwidth design
    assert_eq!(
        cfg.drives[0].current_loop,
        ArmDesign::spec_default().config().unwrap().drives[0].current_loop
    );
}

#[test]
fn compensation_goes_where_the_structure_applies_it() {
    let mut d = ArmDesign::spec_default();
    d.joints[0].friction = Some(LugreParams::PAPER_JOINT);
    d.compensation = Compensation::Lugre {
        observer_gain: 10.0,
        adaptation: None,
    };
    let cascade = d.config().unwrap();
    assert!(matches!(
        cascade.drives[0].friction,
        CompensationConfig::Lugre { .. }
    ));
    // the elbow has no model: no compensation there
    assert_eq!(cascade.drives[1].friction, CompensationConfig::None);
    assert_eq!(cascade.friction, [ArmFriction::None; 2]);
    d.structure = Structure::ComputedTorque;
    let ct = d.config().unwrap();
    assert_eq!(ct.drives[0].friction, CompensationConfig::None);
    assert!(matches!(ct.friction[0], ArmFriction::Lugre { .. }));
    assert_eq!(ct.friction[1], ArmFriction::None);
}

/// A joint design and whether it carries a value the design must refuse.
/// The limits must keep the f32 joint angle at one encoder count or finer:
/// `ulp(max |limit|) <= 2π / (counts N)`. SPEC joint: 2π / (16384 x 100) = 3.835e-6 rad per
/// count, and f32 spacing is 2^-18 = 3.815e-6 rad below 64 rad, 2^-17 from 64 rad: ±63.99 rad
/// pass, 64 rad is refused (at the former ±1000 rad of `CascadeConfig::spec_default` one f32
/// step is 6.1e-5 rad, 16 counts). The check counts each joint's own encoder and gear.
#[test]
fn position_limits_are_refused_where_f32_loses_encoder_counts() {
    let rpc = TAU / (16384.0 * 100.0);
    assert!((rpc - 3.835e-6).abs() < 1e-9);
    assert_eq!(resolved_angle(rpc), 64.0);
    assert_eq!(ulp(1000.0) / rpc, 15.915_494);
    // the bare SPEC joint's defaults keep to the rule too (±50 rad)
    let (lo, hi) = firmware_core::cascade::CascadeConfig::spec_default()
        .faults
        .position_limits;
    assert!(ulp(lo) <= rpc && ulp(hi) <= rpc && hi >= 50.0, "{lo} {hi}");
    let mut d = ArmDesign::spec_default();
    d.joints[0].position_limits = (-63.99, 63.99);
    d.joints[1].position_limits = (-1.0, 63.999_996);
    assert!(d.config().is_ok());
    for limits in [(-64.0, 10.0), (-10.0, 64.0), (-1000.0, 1000.0)] {
        d.joints[0].position_limits = limits;
        let e = d.config().unwrap_err();
        assert_eq!(
            (e.joint, e.part, e.error.kind, e.error.field),
            (
                Some(Joint::Shoulder),
                Part::PositionLimits,
                ErrorKind::OutOfRange,
                "position_limits"
            ),
            "{limits:?}"
        );
    }
    // an elbow with 65536 counts behind N = 160: 5.99e-7 rad per count, f32 resolves it below
    // 8 rad only, so the SPEC ±10 rad are refused there and ±7.9 rad accepted
    let mut d = ArmDesign::spec_default();
    d.joints[1].encoder_counts = 65536;
    d.joints[1].motor.gear_ratio = 160.0;
    assert_eq!(resolved_angle(TAU / (65536.0 * 160.0)), 8.0);
    let e = d.config().unwrap_err();
    assert_eq!(
        (e.joint, e.part),
        (Some(Joint::Elbow), Part::PositionLimits)
    );
    d.joints[1].position_limits = (-7.9, 7.9);
    assert!(d.config().is_ok());
}

fn joint_design() -> impl Strategy<Value = (JointDesign, bool)> {
    (
        (0.05f32..5.0, 1e-4f32..1e-2, 0.01f32..0.5, 1e-6f32..1e-3),
        (10.0f32..300.0, 12.0f32..100.0, 1.0f32..40.0),
        (500.0f32..20_000.0, 20.0f32..2_000.0, 1.0f32..200.0),
        (256u32..100_000, -1.0f32..2.0),
    )
        .prop_map(
            |((r, l, kt, jm), (n, v, i), (wc, wv, wp), (counts, kind))| {
                let mut j = JointDesign::SPEC_DEFAULT;
                j.motor.resistance = r;
                j.motor.inductance = l;
                j.motor.torque_constant = kt;
                j.motor.back_emf_constant = kt;
                j.motor.rotor_inertia = jm;
                j.motor.gear_ratio = n;
                j.bus_voltage = v;
                j.current_limit = i;
                // a current sensor sized for the drive: twice the limit, above the 1.5x trip
                j.current_sense_range = 2.0 * i;
                j.bandwidth.current = wc;
                j.bandwidth.velocity = wv;
                j.bandwidth.position = wp;
                j.encoder_counts = counts;
                // sometimes a refused value: the design must say so, not build
                let refused = kind < 0.0;
                if refused {
                    j.motor.inductance = -l;
                }
                (j, refused)
            },
        )
}

/// A current measurement that saturates at or below the instant trip (1.5 I_max = 30 A for the
/// SPEC joint) would hide the over-current: refused, naming the joint and the field; 30.01 A
/// passes.
#[test]
fn a_current_range_below_the_trip_is_refused() {
    for (range, ok) in [
        (30.0, false),
        (20.6, false),
        (-5.0, false),
        (f32::NAN, false),
        (30.01, true),
    ] {
        let mut d = ArmDesign::spec_default();
        d.joints[1].current_sense_range = range;
        match d.config() {
            Ok(_) => assert!(ok, "{range} accepted"),
            Err(e) => {
                assert!(!ok, "{range} refused: {e}");
                assert_eq!(
                    (e.joint, e.part, e.error.field),
                    (
                        Some(Joint::Elbow),
                        Part::CurrentSenseRange,
                        "current_sense_range"
                    ),
                    "{range}"
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    /// Whatever the design, `config` either refuses it or gives a configuration the stack
    /// accepts; that stack then runs any inputs with its duties inside ±duty_max.
    #[test]
    fn an_accepted_design_builds_a_stack_that_stays_in_its_limits(
        [(j0, bad0), (j1, bad1)] in [joint_design(), joint_design()],
        ct in any::<bool>(),
        raw in prop::array::uniform2(any::<u32>()),
        current in prop::array::uniform2(-50.0f32..50.0),
        bus in prop_oneof![Just(f32::NAN), 0.0f32..100.0],
    ) {
        let d = ArmDesign {
            joints: [j0, j1],
            structure: if ct { Structure::ComputedTorque } else { Structure::Cascade },
            ..ArmDesign::spec_default()
        };
        let accepted = d.config();
        if bad0 || bad1 {
            let e = accepted.unwrap_err();
            prop_assert_eq!((e.part, e.error.field), (Part::Motor, "inductance"));
            prop_assert_eq!(e.joint, Some(if bad0 { Joint::Shoulder } else { Joint::Elbow }));
        } else if let Ok(cfg) = accepted {
            for j in &d.joints {
                prop_assert!(ulp(10.0) <= TAU / (j.encoder_counts as f32 * j.motor.gear_ratio));
            }
            let mut s = ArmServo::new(&cfg).expect("config() promises an accepted stack");
            for _ in 0..25 {
                let o = s.tick(&ServoInputs { encoder: raw, link_encoder: [0; 2], current, bus_voltage: bus });
                for c in o.commands {
                    prop_assert!(c.duty.is_finite() && c.duty.abs() <= 0.95);
                }
            }
        } else {
            // refused for a loop the bandwidths cannot realise (e.g. ωc <= R/L), or for limits
            // (±10 rad) at which f32 cannot resolve a count of a fine encoder: named so
            let e = accepted.unwrap_err();
            prop_assert!(matches!(e.part, Part::Drive | Part::PositionLimits), "{e}");
            if e.part == Part::PositionLimits {
                let j = e.joint.expect("a joint's limits").of(&d.joints);
                let rpc = TAU / (j.encoder_counts as f32 * j.motor.gear_ratio);
                prop_assert!(ulp(10.0) > rpc, "{e}: {rpc}");
            }
        }
    }
}

/// A link-side encoder's position word reaches the loops as `count 2π / cpr` on the joint whose
/// position loop closes on it, and is only reported on the one whose does not (its loops keep
/// the motor encoder's `θ_m / N`); a resolution of zero, or one finer than the f32 angle
/// resolves at the position limits, is refused naming the joint and field.
#[test]
fn a_link_encoder_feeds_the_position_loop_only_where_it_closes_it() {
    use firmware_core::design::LinkEncoderDesign;
    let link = |counts_per_rev, closes_position_loop| {
        Some(LinkEncoderDesign {
            counts_per_rev,
            closes_position_loop,
        })
    };
    let mut design = ArmDesign::spec_default();
    design.joints[0].link_encoder = link(1 << 20, false);
    design.joints[1].link_encoder = link(1 << 20, true);
    let mut s = design.servo().unwrap();
    let o = s.tick(&ServoInputs {
        encoder: [0; 2],
        link_encoder: [1000, (-2000i32) as u32],
        current: [0.0; 2],
        bus_voltage: 48.0,
    });
    let rpc = core::f32::consts::TAU / (1u32 << 20) as f32;
    assert_eq!(o.link_position, [Some(1000.0 * rpc), Some(-2000.0 * rpc)]);
    assert_eq!(o.measurements[0].position, design.origin[0]);
    assert_eq!(o.measurements[1].position, -2000.0 * rpc);
    assert!(o.commands.iter().all(|c| c.fault.is_none()));
    // the same stack without link encoders reports none
    let o = ArmDesign::spec_default()
        .servo()
        .unwrap()
        .tick(&ServoInputs {
            bus_voltage: 48.0,
            ..ServoInputs::default()
        });
    assert_eq!(o.link_position, [None; 2]);

    design.joints[1].link_encoder = link(0, true);
    let e = design.config().unwrap_err();
    assert_eq!(
        (e.joint, e.part, e.error.field),
        (Some(Joint::Elbow), Part::LinkEncoder, "counts_per_rev")
    );
    // 2^24 counts: 3.7e-7 rad, below ulp(10 rad) = 9.5e-7 rad at the ±10 rad limits
    design.joints[1].link_encoder = link(1 << 24, true);
    let e = design.config().unwrap_err();
    assert_eq!(
        (e.joint, e.part, e.error.field),
        (Some(Joint::Elbow), Part::LinkEncoder, "position_limits")
    );
}

/// A link encoder that sticks while the motor turns: the elbow, whose position loop closes
/// on it, trips `LinkEncoder` in the tick the two angles first differ by more than
/// `LINK_TWIST_LIMIT` (0.02 rad), and brakes; the shoulder quick-stops in that same tick. A
/// link encoder that only reports (the shoulder's) never trips.
#[test]
fn a_stuck_link_encoder_trips_in_the_tick_the_twist_passes_its_limit() {
    use firmware_core::bridge::Bridge;
    use firmware_core::cascade::Mode;
    use firmware_core::design::{LINK_TWIST_LIMIT, LinkEncoderDesign};
    use firmware_core::drive_state::DriveState;
    use firmware_core::fault::Fault;
    let mut design = ArmDesign::spec_default();
    design.origin = [0.0; 2];
    for (j, closes) in design.joints.iter_mut().zip([false, true]) {
        j.link_encoder = Some(LinkEncoderDesign {
            counts_per_rev: 1 << 20,
            closes_position_loop: closes,
        });
    }
    // the encoder turns with no current and no voltage: the monitors that compare it with the
    // armature and the arm's momentum would see that first, and are not what this tests
    let mut cfg = design.config().unwrap();
    for d in &mut cfg.drives {
        d.faults.armature_residual = None;
        d.faults.current_tracking = None;
    }
    cfg.supervision.momentum = None;
    cfg.supervision.tracking = None;
    let mut s = ArmServo::new(&cfg).unwrap();
    // 40 counts a tick on the elbow's motor encoder: 40 * 2π / (16384 * 100) = 1.53e-4 rad a
    // tick (3.1 rad/s at 20 kHz, under the over-speed trip); the link words stay at 0
    let per_tick = 40.0 * TAU / (16384.0 * 100.0);
    let mut tripped = None;
    for k in 0..400u32 {
        let o = s.tick(&ServoInputs {
            encoder: [0, 40 * k],
            link_encoder: [0, 0],
            current: [0.0; 2],
            bus_voltage: 48.0,
        });
        if let Some(f) = o.commands[1].fault {
            tripped = Some((k, f, o));
            break;
        }
        assert!(o.commands[0].fault.is_none());
    }
    let (k, f, o) = tripped.expect("the stuck link encoder never tripped");
    assert_eq!(f, Fault::LinkEncoder);
    // the first tick past the limit, not later: the motor angle there, and a tick before
    let at = k as f32 * per_tick;
    assert!(
        at > LINK_TWIST_LIMIT && at - per_tick <= LINK_TWIST_LIMIT,
        "tick {k}: {at} rad"
    );
    assert_ne!(o.commands[1].bridge, Bridge::Switching, "the elbow brakes");
    assert_eq!(o.commands[0].fault, None);
    // the shoulder, at rest, quick-stops (its ramp ends at once in the hold)
    assert_eq!(o.states[0], DriveState::QuickStopActive);
    assert_eq!(o.commands[0].mode, Mode::Position);
}
