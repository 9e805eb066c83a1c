//! The panic-freedom proof of firmware-core's and servo-link's API, not of one board's call
//! sites.
//!
//! The boards' release panic handlers call a symbol that does not exist, so a binary links
//! only if the optimiser removed every panic path from the code it calls. A board binary proves
//! that only for the inputs it passes: an `unwrap` on `Measurement::velocity` links in a binary
//! that always passes `Some`. [`Harness::step`] calls every public per-tick entry (and the
//! constructors) with inputs from [`core::hint::black_box`], about which the optimiser can
//! assume nothing: every variant of every enum argument, `Some` and `None` of every `Option`,
//! any `f32` (NaN, ±inf and subnormals included), any integer. The objects are built from
//! opaque configurations ([`design`]: the structure, the compensation, the reference, every
//! number) and then driven by an opaque sequence of calls, so every state the API can reach is
//! reachable for the optimiser too. The proof binaries (`boards/qemu-m4f --bin proof`,
//! `boards/stm32g474 --bin proof --features proof`) call [`Harness::step`] in a loop;
//! `scripts/panic-proof` builds both in release: a link error naming
//! `firmware_core_panic_path_remains_in_the_control_code` is a reachable panic, and
//! `scripts/panic-proof --locate` names its source line.
//!
//! At run time the inputs are a xorshift sequence: mostly plausible values (bus near 48 V,
//! encoder counters creeping, the currents of a stalled SPEC armature under the commanded
//! voltage), now and then any bit pattern, random host commands and trips, so that a run (on
//! QEMU; on the host, `cargo test`, with overflow checks) also goes through operation, faults,
//! fault resets and refused commands.
//!
//! | covered | entries |
//! |---|---|
//! | [`ArmServo`] | `new`, `starting_at`, `tick`, `tick_with`, `control`, `control_axis`, `fault_reset`, `trip`, `set_mode`, `set_anticogging`, `anticogging`, `state`, `states`, `drive`, `motion_residual`, `friction_level`, `ticks`, `trip_axis` |
//! | [`ArmDesign`], [`JointDesign`], [`LoopGains`] | `spec_default`, `config`, `servo`, `servo_at`, `arm_with_rotors`, `joint_inertia`; `top_speed`, `current_trip`, `hardware_trip`, `faults`; `get`, `get_mut`; [`static_model`] |
//! | [`Cascade`] | `new`, `tick`, `sense`, `act`, `current_loop`, `set_mode`, `clear_fault`, `fault_reset`, `trip`, `quick_stop`, `stop_and_brake`, `brake`, `resume`, `mode`, `fault`, `phase`, `last_position`, `following_error_limit`, `bus_ok`, `residuals`; [`CascadeConfig::tuned`], [`CascadeConfig::spec_default`], [`Tuning::spec_default`] |
//! | PID | [`PidCoefficients`] `new`, `update`, `update_limited`, `preload`, `sample_time`, `output_limits`; [`PidState`] `new`, `integral`, `derivative`, `reset`; [`Gains::parallel`], [`PidConfig::new`] |
//! | filters, disturbance observer | [`FilterChain`] `new`, `update`, `settle` ([`Biquad`](firmware_core::filter::Biquad) through it); [`DisturbanceObserver`] `new`, `update` |
//! | estimation | [`TrackingPll`] `new`, `update`, `snap`, `reset`, `position`, `velocity`, `max_bandwidth`; [`Encoder`] `new`, `update`; [`EncoderConfig::rad_per_count`]; [`ulp`], [`resolved_angle`] |
//! | friction | [`Lugre`] `new`, `step`, `steady_state_force`, `params`, `sample_time`; [`LugreObserver`] `new`, `update`, `model`; [`LevelAdaptation`] `new`, `update`, `initial`; [`Compensator`] `new`, `update`; [`CompensationConfig`] `static_model`, `lugre`; [`StaticFriction`] `force`, `validate`; [`Stribeck`] `g`, `g_at_ratio`, `steady_state`, `validate`; [`LugreParams`] `stiff_joint`, `validate`, `passivity_margin`, `is_passive`, `max_deflection` |
//! | faults | [`FaultMonitor`] `new`, `check`, `condition`, `latch`, `clear`, `bus_ok`, `fault`, `config`; [`ResidualFilter`] `new`, `update`, `above`, `value`, `reset`; [`armature_residual`]; [`FaultConfig::validate`], [`ResidualConfig::validate`]; [`Fault`] `code`, `from_code`, `name`, `reaction`, `reaction_elsewhere`; [`Reaction::name`]; [`TickTiming`] `new`, `start`, `end`, `period` |
//! | drive states, bridge | [`DriveState`] `after`, `drives`, `code`, `from_code`, `name`; [`Control`] `code`, `from_code`; [`Chopper`] `new`, `start`, `next`, `model_current`; [`Bridge`] `code`, `from_code`, `name` |
//! | arm (`f32` and `f64`) | [`Arm`] `paper`, `from_coefficients`, `from_physical`, `with_reflected_inertia`, `coefficients`, `gravity_coefficients`, `lengths`, `inertia`, `inertia_at`, `inertia_rate`, `coriolis`, `coriolis_at`, `coriolis_torque_at`, `gravity`, `gravity_at`, `potential_energy`, `kinetic_energy`, `inverse_dynamics`, `inverse_dynamics_at`, `forward_kinematics`, `jacobian`, `jacobian_rate`, `inverse_kinematics` (both elbows), `joint_velocity`, `singular_sin`; [`Trig`] `of`, `from_joints`; [`ComputedTorque`] `new`, `torque`, `feedforward`, `arm` |
//! | trajectory (`f32` and `f64`) | [`Circle`] `new`, `task`, `joint`; [`MinimumJerk`] `new`, `sample`; [`Step::sample`]; [`Reference`] `new`, `joint`; [`ReferenceConfig::map`]; [`TickReference`] `new`, `joint` (any tick count; a points list among the stack's references); [`TurnPhase`] `new`, `at`, `radians`, `increment`; [`Limits`] `validated`; [`MotionState`] `rest`, `advance`, `admissible`, `stop_velocity`; [`Profile`] `plan`, `plan_for_duration`, `stretched`, `hold`, `sample`, `jerk`, `duration`, `target`, `start`; [`plan_joints`]; [`Online`] `new`, `retarget`, `advance`, `elapsed`, `state`, `reference`, `duration`, `done`, `profiles`; [`Points`] `new` (joint and task space, any count), `joint`, `leg`, `at_rest`, `legs`, `leg_start`, `leg_duration`, `active` |
//! | telemetry | [`Recorder`] `new`, `record`, `dropped` |
//! | anticogging | [`CoggingTable`] `new`, `current_at` (any count), `amps`; [`CoggingCalibration`] `new`, `record` (any count and current), `samples`, `table` |
//! | motor identification | [`MotorId`] `new`, `step` (any measurement), `start`, `config`, `total_ticks`, `speed_reference` (any tick); [`MotorIdState`] `phase`, `electrical`, `estimate`, `origin`; [`MotorEstimate::current_loop`]; [`MotorIdConfig::spec_default`], [`MotorIdConfig::for_design`] (any design, joint, nominal motor, pose); [`Phase`] `code`, `from_code`; [`Commissioning`] `start`, `tick`, `joint`, `phase`, `estimate`, `ticks`, `config`; [`CascadeConfig::current_loop_design`] |
//! | winding temperature | [`WindingTemperature`] `new`, `accumulate`, `tick`, `temperature`, `resistance`, `limit_scale`, `over_maximum`, `over_warning`; [`ThermalConfig::validate`]; [`Cascade::winding_temperature`] |
//! | PWM | [`SamplingWindow`] `at_duty_limit`, `contains` |
//! | small helpers | every function of [`firmware_core::math`]; [`MotorParams`] (all); [`Mode`], [`Joint`] helpers; [`ConfigError`] `new`, `within`; [`ErrorKind::requirement`] |
//! | servo-link | [`Decoder`] `new`, `push` (clean, corrupted and noise bytes), `poll`, `flush`, `buffered`, `reset`, `stats`; [`encode`] and [`decode`] of every message (`SetupChunk`, `Setup`, `SetupReply` with `SetupRefused`, `MeasurementFrame`, `ControlFrame`, `CommandFrame`, `Stop`), `decode` of garbage; [`Kind`] `from_u8`, `max_len`; [`serve`], [`apply_control`], [`control_of`]; [`DriveEnd`] `new`, `answer` (and so `serve`), `motor_id` (any request, through `encode`/`decode`, its reply decoded), `motor_id_status`, `motor_id_phase`, `commissioning`, `servo`, `servo_mut`; `MotorIdStatus::phase`; [`LinkWatchdog`] `new`, `heard`, `disarm`, `elapse`, `tripped`, `trips`; [`CommandFrame`] `from_outputs`, `mode`, `bridge`, `state`, `fault`, `refusal_codes`; [`MeasurementFrame::command`]; `ServoInputs::from(&MeasurementFrame)`; `SetupError::from(DesignError)`; [`SetupChunks`] `new`, `count`, `chunk`, `bytes` (opaque designs, chunks with opaque index, count, digest, length); [`SetupAssembly`] `receive` (every setup frame the drive takes), `push` and `receive` of arbitrary chunks and payloads, `refused`, `completed`, `is_open`, `received`; `TransferError::is_answered`, `describe` |
//!
//! Deliberately not covered:
//!
//! * the `Display` and `Error` impls (`ConfigError`, `DesignError`, `KinematicsError`, `Joint`,
//!   `UnknownCode`): `core::fmt`'s machinery has panic paths of its own, and no board formats;
//! * the `defmt::Format` derives (the STM32 build's logging, not the control code) and the
//!   derived `Debug`, `Clone`, `PartialEq`, `Default`;
//! * serde formats other than postcard (the only one on the wire; through `encode`/`decode`
//!   the serde impls of every message, `ArmDesign` included, are covered);
//! * `ReferenceConfig::map` with a closure that panics (the closure is the caller's code).
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use core::hint::black_box;

use firmware_core::arm::computed_torque::{ComputedTorque, JointReference};
use firmware_core::arm::kinematics::Elbow;
use firmware_core::arm::{Arm, ArmScalar, PhysicalParams, Trig};
use firmware_core::bridge::{Bridge, Chopper};
use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint, Tuning};
use firmware_core::cogging::{CoggingCalibration, CoggingTable, STACK_BINS};
use firmware_core::design::{
    ArmDesign, Compensation, IdealGains, JointDesign, LinkEncoderDesign, Loop, LoopGains,
    static_model,
};
use firmware_core::dob::{DisturbanceObserver, DobConfig, DobState};
use firmware_core::drive_state::{Control, DriveState, Refused};
use firmware_core::error::{ConfigError, ErrorKind};
use firmware_core::estimate::{
    Encoder, EncoderConfig, PllConfig, TrackingPll, resolved_angle, ulp,
};
use firmware_core::fault::residual::armature_residual;
use firmware_core::fault::{
    Fault, FaultConfig, FaultInputs, FaultMonitor, Reaction, ResidualConfig, ResidualFilter,
    TickTiming,
};
use firmware_core::filter::{FilterChain, FilterChainState, FilterConfig};
use firmware_core::friction::adaptation::{LevelAdaptation, LevelAdaptationConfig};
use firmware_core::friction::compensation::{
    CompensationConfig, CompensationInputs, Compensator, ErrorSource, VelocitySource,
};
use firmware_core::friction::lugre::{Lugre, LugreParams, LugreState, Scheme};
use firmware_core::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
use firmware_core::friction::{StaticFriction, Stribeck};
use firmware_core::joint::Joint;
use firmware_core::math;
use firmware_core::motor::MotorParams;
use firmware_core::motor_id::commissioning::Commissioning;
use firmware_core::motor_id::{
    MotorEstimate, MotorId, MotorIdConfig, MotorIdInputs, MotorIdState, Phase, ResistanceReference,
};
use firmware_core::pid::{AntiWindup, Gains, PidCoefficients, PidConfig, PidState};
use firmware_core::pwm::SamplingWindow;
use firmware_core::schedule::LoopPhases;
use firmware_core::servo::{ArmServo, ServoInputs, Structure};
use firmware_core::telemetry::{Recorder, TelemetryQueue};
use firmware_core::thermal::{ThermalConfig, WindingTemperature};
use firmware_core::trajectory::online::{Online, plan_joints};
use firmware_core::trajectory::points::{MAX_POINTS, PointSpace, Points, PointsConfig, Waypoint};
use firmware_core::trajectory::scurve::{Limits, MotionState, Profile};
use firmware_core::trajectory::{
    Circle, CircleParams, MinimumJerk, Reference, ReferenceConfig, Step, TickReference, TurnPhase,
};
use nalgebra::Vector2;
use servo_link::drive::DriveEnd;
use servo_link::frame::{Decoder, HEADER, Kind, MAX_FRAME, Stats, TRAILER, decode, encode};
use servo_link::message::{
    CommandFrame, ControlFrame, MeasurementFrame, MotorIdReply, MotorIdRequest, Setup, SetupError,
    SetupRefused, SetupReply, apply_control, control_of, serve,
};
use servo_link::segment::{SetupAssembly, SetupChunk, SetupChunks};
use servo_link::watchdog::LinkWatchdog;

/// An opaque motor: near the SPEC motor, now and then any value.
fn opaque_motor(o: &mut Opaque) -> MotorParams {
    let m = MotorParams::SPEC_DEFAULT;
    MotorParams {
        resistance: o.near(m.resistance, m.resistance),
        inductance: o.near(m.inductance, m.inductance),
        torque_constant: o.near(m.torque_constant, m.torque_constant),
        back_emf_constant: o.near(m.back_emf_constant, m.back_emf_constant),
        rotor_inertia: o.near(m.rotor_inertia, m.rotor_inertia),
        viscous_friction: o.f32(1e-3),
        gear_ratio: o.near(m.gear_ratio, m.gear_ratio),
    }
}

/// Hand `x` to the optimiser as used: nothing computed for it can be removed.
#[inline(always)]
fn keep<T>(x: T) {
    black_box(x);
}

/// Opaque inputs: every value passes through [`black_box`]. At run time a xorshift sequence.
pub struct Opaque {
    s: u32,
}

impl Opaque {
    /// A sequence from `seed` (itself opaque).
    pub fn new(seed: u32) -> Self {
        Self {
            s: black_box(seed) | 1,
        }
    }

    fn next(&mut self) -> u32 {
        let mut x = self.s;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.s = x;
        x
    }

    /// Any `u32`.
    pub fn u32(&mut self) -> u32 {
        black_box(self.next())
    }

    /// Any `u8`.
    pub fn u8(&mut self) -> u8 {
        black_box(self.next() as u8)
    }

    /// Any `u64`; at run time mostly small, sometimes near the ends of the range.
    pub fn u64(&mut self) -> u64 {
        let hi = u64::from(self.next());
        let lo = u64::from(self.next());
        let x = match hi % 8 {
            0 => (hi << 32) | lo,
            1 => u64::MAX - lo % 64,
            _ => lo % 1_000_000,
        };
        black_box(x)
    }

    /// Any `bool`.
    pub fn bool(&mut self) -> bool {
        black_box(self.next() & 1 == 1)
    }

    /// An opaque `bool`; at run time true one time in `n`.
    #[inline(always)]
    pub fn one_in(&mut self, n: u32) -> bool {
        black_box(self.next().checked_rem(n) == Some(0))
    }

    /// Any `f32`; at run time one time in 64 any bit pattern (NaN, ±inf, subnormals), else
    /// uniform in `[-scale, scale]`.
    pub fn f32(&mut self, scale: f32) -> f32 {
        let b = self.next();
        let x = if b.is_multiple_of(64) {
            f32::from_bits(self.next())
        } else {
            ((b >> 8) as f32 / 8_388_608.0 - 1.0) * scale
        };
        black_box(x)
    }

    /// Any `f32`; at run time one time in 8192 any bit pattern, else uniform in
    /// `[-scale, scale]` (the stack's inputs: rare enough for it to run between faults).
    pub fn quiet(&mut self, scale: f32) -> f32 {
        let b = self.next();
        let x = if b.is_multiple_of(8192) {
            f32::from_bits(self.next())
        } else {
            ((b >> 8) as f32 / 8_388_608.0 - 1.0) * scale
        };
        black_box(x)
    }

    /// Any `f32`; at run time near `x` (within `spread`).
    pub fn near(&mut self, x: f32, spread: f32) -> f32 {
        black_box(x + self.f32(spread))
    }

    /// Any `f64`, as [`Opaque::f32`].
    pub fn f64(&mut self, scale: f64) -> f64 {
        let b = self.next();
        let x = if b.is_multiple_of(64) {
            f64::from_bits((u64::from(self.next()) << 32) | u64::from(self.next()))
        } else {
            (f64::from(b) / 2_147_483_648.0 - 1.0) * scale
        };
        black_box(x)
    }

    /// `Some(x)` or `None`, opaquely; at run time `None` one time in 8.
    pub fn option<T>(&mut self, x: T) -> Option<T> {
        black_box(if self.next().is_multiple_of(8) {
            None
        } else {
            Some(x)
        })
    }

    /// `Some(f(self))` or `None`, as [`Opaque::option`].
    pub fn maybe<T>(&mut self, f: impl FnOnce(&mut Self) -> T) -> Option<T> {
        let x = f(self);
        self.option(x)
    }

    /// Any of `all`: every variant of an enum reachable.
    pub fn pick<T: Copy, const N: usize>(&mut self, all: [T; N]) -> T {
        let i = (self.next() as usize).checked_rem(N).unwrap_or(0);
        black_box(all.get(i).copied().unwrap_or(all[0]))
    }

    fn joint(&mut self) -> Joint {
        self.pick(Joint::ALL)
    }

    fn fault(&mut self) -> Fault {
        self.pick(Fault::ALL)
    }

    fn control(&mut self) -> Control {
        self.pick(Control::ALL)
    }

    fn mode(&mut self) -> Mode {
        self.pick([
            Mode::Disabled,
            Mode::Current,
            Mode::Velocity,
            Mode::Position,
        ])
    }
}

/// A joint-space `points` list the stack can follow: two targets, the second mid-motion.
fn points_reference() -> ReferenceConfig<f32> {
    let l = Limits {
        velocity: 1.0,
        acceleration: 4.0,
        jerk: 40.0,
    };
    let mut points = [Waypoint {
        time: 0.0,
        target: [0.0; 2],
    }; MAX_POINTS];
    points[0] = Waypoint {
        time: 0.005,
        target: [0.3, -0.2],
    };
    points[1] = Waypoint {
        time: 0.1,
        target: [-0.1, 0.1],
    };
    ReferenceConfig::Points(PointsConfig {
        start: [0.0; 2],
        space: PointSpace::Joint {
            limits: [l, l],
            synchronised: true,
        },
        points,
        count: 2,
    })
}

/// An opaque drive design: structure, compensation (with and without adaptation), joint
/// friction, gain overrides and reference all opaque, every number too. At run time one of the
/// valid combinations, one time in 8 with a field out of its range.
pub fn design(o: &mut Opaque) -> ArmDesign {
    let mut d = ArmDesign::spec_default();
    d.structure = o.pick([Structure::Cascade, Structure::ComputedTorque]);
    let stiff = LugreParams::stiff_joint(MotorParams::SPEC_DEFAULT.reflected_inertia());
    let friction = o.pick([None, Some(LugreParams::PAPER_JOINT), Some(stiff)]);
    let adaptation = LevelAdaptationConfig {
        gain: 2.0,
        lambda: 5.0,
        max: 3.0,
        initial: 1.0,
    };
    d.compensation = o.pick([
        Compensation::None,
        Compensation::Static,
        Compensation::Lugre {
            observer_gain: 10.0,
            adaptation: None,
        },
        Compensation::Lugre {
            observer_gain: 10.0,
            adaptation: Some(adaptation),
        },
    ]);
    let zero = Vector2::zeros();
    d.reference = o.pick([
        ReferenceConfig::Step(Step {
            from: zero,
            to: zero,
            at: 0.0,
        }),
        ReferenceConfig::Step(Step {
            from: zero,
            to: Vector2::new(0.05, -0.05),
            at: 0.01,
        }),
        ReferenceConfig::MinimumJerk {
            from: zero,
            to: Vector2::new(0.3, -0.2),
            start: 0.005,
            duration: 0.2,
        },
        ReferenceConfig::Circle(CircleParams::SEED),
        points_reference(),
    ]);
    for j in &mut d.joints {
        j.friction = friction;
        j.position_limits = (-3.0, 3.0);
        if o.one_in(4) {
            j.link_encoder = Some(LinkEncoderDesign {
                counts_per_rev: o.u32(),
                closes_position_loop: o.bool(),
            });
        }
        if o.one_in(4) {
            *j.gains
                .get_mut(o.pick([Loop::Current, Loop::Velocity, Loop::Position])) =
                Some(IdealGains {
                    kp: o.near(1.0, 0.5),
                    ti: o.maybe(|o| o.near(0.05, 0.01)),
                    td: 0.0,
                    setpoint_weight: None,
                });
        }
    }
    // the arm starts where the reference starts: its first sample is the encoders' origin
    if let Ok(r) = Reference::new(&d.reference, &d.arm) {
        let q = r.joint(0.0).q;
        d.origin = [q.x, q.y];
    }
    if o.one_in(8) {
        let x = o.f32(1e3);
        match o.u32() % 9 {
            0 => d.tick_period = x,
            1 => d.pll_bandwidth = x,
            2 => d.computed_torque_bandwidth = x,
            3 => d.joints[0].bus_voltage = x,
            4 => d.joints[1].current_limit = x,
            5 => d.joints[0].following_error = x,
            6 => d.origin[1] = x,
            7 => d.joints[1].current_sense_range = x,
            _ => d.position_divider = o.u32() % 64,
        }
    }
    black_box(d)
}

/// The SPEC armature, stalled (the arm held still), over one 50 µs tick of each command:
/// `L di/dt = u - R i` with the commanded voltage while switching, 0 V braking, the current
/// gone with the bridge off. Keeps the stack's residual monitors quiet at run time.
fn armature(i: &mut [f32; 2], commands: &[firmware_core::cascade::Command; 2]) {
    const R: f32 = MotorParams::SPEC_DEFAULT.resistance;
    const H_OVER_L: f32 = 50e-6 / MotorParams::SPEC_DEFAULT.inductance;
    for (i, c) in i.iter_mut().zip(commands) {
        let next = match c.bridge {
            Bridge::Switching => *i + H_OVER_L * (c.voltage - R * *i),
            Bridge::Brake => *i - H_OVER_L * R * *i,
            Bridge::Off => 0.0,
        };
        *i = if next.is_finite() { next } else { 0.0 };
    }
}

/// An opaque measurement near `position`.
fn measurement(o: &mut Opaque, position: f32) -> Measurement {
    black_box(Measurement {
        position: o.near(position, 1e-3),
        velocity: o.maybe(|o| o.f32(2.0)),
        current: o.f32(5.0),
        bus_voltage: o.near(48.0, 2.0),
    })
}

/// An opaque setpoint near `position`.
fn setpoint(o: &mut Opaque, position: f32) -> Setpoint {
    black_box(Setpoint {
        position: o.near(position, 0.01),
        velocity: o.f32(0.5),
        torque: o.f32(5.0),
        current: o.f32(3.0),
        current_feedforward: o.f32(1.0),
    })
}

/// An opaque PID configuration (either gain form, every anti-windup).
fn pid_config(o: &mut Opaque) -> PidConfig {
    let all = [
        Gains::Ideal {
            kp: o.near(2.0, 1.0),
            ti: o.maybe(|o| o.near(0.1, 0.05)),
            td: o.near(0.01, 0.01),
        },
        Gains::Parallel {
            kp: o.near(2.0, 1.0),
            ki: o.near(10.0, 5.0),
            kd: o.near(0.1, 0.1),
        },
    ];
    let gains = o.pick(all);
    let windup = [
        AntiWindup::None,
        AntiWindup::Clamping,
        AntiWindup::BackCalculation {
            tracking_time: o.near(0.1, 0.05),
        },
    ];
    let lim = o.near(10.0, 5.0);
    black_box(PidConfig {
        anti_windup: o.pick(windup),
        derivative_filter: o.near(10.0, 5.0),
        setpoint_weight: o.near(0.8, 0.2),
        ..PidConfig::new(gains, (-lim, lim))
    })
}

/// An opaque LuGre parameter set.
fn lugre_params(o: &mut Opaque) -> LugreParams {
    let all = [
        LugreParams::PAPER_JOINT,
        LugreParams::CLASSIC_1995,
        LugreParams::stiff_joint(o.near(1.0, 0.5)),
    ];
    let p = o.pick(all);
    black_box(LugreParams {
        damping_velocity: o.maybe(|o| o.near(0.01, 0.005)),
        ..p
    })
}

/// An opaque static friction model (both kinds).
fn static_friction(o: &mut Opaque) -> StaticFriction {
    let curve = lugre_params(o).curve;
    let all = [
        StaticFriction::CoulombViscous {
            coulomb: o.near(0.3, 0.1),
            viscous: o.near(0.2, 0.1),
            band: o.near(1e-3, 5e-4),
        },
        StaticFriction::Stribeck {
            curve,
            viscous: o.near(0.2, 0.1),
            band: o.near(1e-3, 5e-4),
        },
    ];
    o.pick(all)
}

/// An opaque fault configuration (residual monitors on and off).
fn fault_config(o: &mut Opaque) -> FaultConfig {
    let residual = |o: &mut Opaque| {
        o.maybe(|o| ResidualConfig {
            threshold: o.near(0.5, 0.2),
            time_constant: o.near(2e-3, 1e-3),
        })
    };
    let mut f = JointDesign::SPEC_DEFAULT.faults(o.near(50e-6, 1e-5), o.near(1.0, 0.5));
    f.armature_residual = residual(o);
    f.current_tracking = residual(o);
    black_box(f)
}

/// An opaque filter: a notch or a low-pass near a velocity loop's frequencies.
fn filter_config(o: &mut Opaque) -> FilterConfig {
    if o.one_in(2) {
        FilterConfig::Notch {
            frequency: o.near(300.0, 290.0),
            width: o.near(100.0, 99.0),
            depth: o.near(20.0, 18.0),
        }
    } else {
        FilterConfig::LowPass {
            frequency: o.near(500.0, 490.0),
            q: o.near(1.0, 0.9),
        }
    }
}

/// An opaque disturbance-observer configuration.
fn dob_config(o: &mut Opaque) -> DobConfig {
    DobConfig {
        inertia: o.near(1.0, 0.9),
        bandwidth: o.near(200.0, 190.0),
        limit: o.near(20.0, 19.0),
    }
}

/// An opaque cascade configuration: the SPEC axis or a designed joint's, with every
/// compensation.
fn cascade_config(o: &mut Opaque) -> CascadeConfig {
    let mut cfg = match o.u32() % 4 {
        0 => design(o)
            .config()
            .map_or_else(|_| CascadeConfig::spec_default(), |c| c.drives[0]),
        1 => {
            let motor = MotorParams::SPEC_DEFAULT;
            CascadeConfig::tuned(
                &motor,
                &Tuning::spec_default(&motor),
                o.near(50e-6, 1e-5),
                fault_config(o),
            )
        }
        _ => CascadeConfig::spec_default(),
    };
    let params = lugre_params(o);
    let velocity = [
        VelocitySource::Measured,
        VelocitySource::Estimated,
        VelocitySource::Reference,
    ];
    let all = [
        CompensationConfig::None,
        CompensationConfig::static_model(static_friction(o)),
        CompensationConfig::lugre(params, o.near(10.0, 5.0)),
        CompensationConfig::Static {
            model: static_friction(o),
            velocity: o.pick(velocity),
        },
        CompensationConfig::Lugre {
            observer: ObserverConfig {
                params,
                gain: o.near(10.0, 5.0),
                scheme: o.pick([Scheme::Zoh, Scheme::BackwardEuler]),
            },
            velocity: o.pick(velocity),
            error: o.pick([ErrorSource::Position, ErrorSource::Velocity]),
        },
    ];
    cfg.friction = o.pick(all);
    cfg.thermal = o.maybe(thermal_config);
    cfg.filters = [o.maybe(filter_config), o.maybe(filter_config)];
    cfg.current_filters = [o.maybe(filter_config), o.maybe(filter_config)];
    cfg.disturbance_observer = o.maybe(dob_config);
    // phases up to their dividers (those at a divider are refused at construction)
    let up_to = |o: &mut Opaque, n: u32| o.u32().checked_rem(n.saturating_add(1)).unwrap_or(0);
    cfg.phases = LoopPhases {
        velocity: up_to(o, cfg.velocity_divider),
        position: up_to(o, cfg.position_divider),
    };
    black_box(cfg)
}

/// An opaque winding model and its protection temperatures (short time constants, so that a
/// run's currents reach the derating and the trip).
fn thermal_config(o: &mut Opaque) -> ThermalConfig {
    ThermalConfig {
        thermal_resistance: o.near(3.0, 2.0),
        heat_capacity: o.near(0.01, 0.009),
        ambient: o.near(25.0, 10.0),
        reference_temperature: o.near(20.0, 10.0),
        alpha: o.near(0.004, 0.004),
        warning: o.near(50.0, 20.0),
        maximum: o.near(90.0, 30.0),
        derated_fraction: o.near(0.5, 0.5),
    }
}

/// What a run did (for the board's report line).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Calls of [`Harness::step`].
    pub steps: u32,
    /// Stacks built / refused.
    pub built: u32,
    /// Stacks refused at construction.
    pub refused: u32,
    /// Stack ticks (direct and served over the link).
    pub ticks: u32,
    /// Ticks with both axes operation enabled.
    pub operating: u32,
    /// Ticks with an axis in a fault state.
    pub faulted: u32,
    /// Measurements served from a decoded frame.
    pub served: u32,
    /// Command frames decoded back on the host side.
    pub answers: u32,
    /// Ticks of [`Harness::drive_end_step`]'s drive with a motor identification running.
    pub identifying: u32,
}

/// Every object the harness drives, built from opaque configurations.
pub struct Harness {
    o: Opaque,
    servo: Option<ArmServo>,
    /// Encoder counters fed to the stack.
    counters: [u32; 2],
    /// Armature currents fed to the stack ([`armature`]).
    currents: [f32; 2],
    axis: Option<Cascade>,
    /// The drive's receive side and the host's.
    drive_rx: Decoder,
    host_rx: Decoder,
    /// The drive's setup reassembly.
    assembly: SetupAssembly,
    seq: u32,
    pid: Option<(PidCoefficients, PidState)>,
    pll: Option<TrackingPll>,
    biquad: Option<(FilterChain, FilterChainState)>,
    dob: Option<(DisturbanceObserver, DobState)>,
    encoder: Option<Encoder>,
    lugre: Option<(Lugre, LugreState)>,
    observer: Option<(LugreObserver, ObserverState)>,
    adaptation: Option<(LevelAdaptation, f32)>,
    compensator: Option<(Compensator, ObserverState)>,
    monitor: Option<FaultMonitor>,
    residual: ResidualFilter,
    winding: Option<WindingTemperature>,
    cogging: Option<CoggingCalibration<64>>,
    motor_id: Option<(MotorId, MotorIdState)>,
    /// The drive's end of a session with a motor identification on it
    /// ([`Harness::drive_end_step`]).
    drive_end: Option<DriveEnd>,
    chopper: Chopper,
    reference: Option<TickReference>,
    /// A board's tick timing and link watchdog, around the stack.
    timing: Option<TickTiming>,
    clock: u32,
    watchdog: LinkWatchdog,
    /// What the run did so far.
    pub counts: Counts,
}

impl Harness {
    /// Nothing built yet: the first [`Harness::step`] builds every object.
    pub fn new(seed: u32) -> Self {
        let mut o = Opaque::new(seed);
        let residual = ResidualFilter::new(
            &ResidualConfig {
                threshold: o.near(0.5, 0.2),
                time_constant: o.near(2e-3, 1e-3),
            },
            o.near(50e-6, 1e-5),
        );
        let chopper = Chopper::new(
            o.near(0.6, 0.1),
            o.near(1.4e-3, 1e-4),
            o.near(5.6, 0.5),
            o.near(50e-6, 1e-5),
            o.near(20.0, 5.0),
        );
        let watchdog = LinkWatchdog::new(5_000 + o.u32() % 20_000);
        Self {
            o,
            servo: None,
            counters: [0; 2],
            currents: [0.0; 2],
            axis: None,
            drive_rx: Decoder::new(),
            host_rx: Decoder::default(),
            assembly: SetupAssembly::default(),
            seq: 0,
            pid: None,
            pll: None,
            biquad: None,
            dob: None,
            encoder: None,
            lugre: None,
            observer: None,
            adaptation: None,
            compensator: None,
            monitor: None,
            residual,
            winding: None,
            cogging: None,
            motor_id: None,
            drive_end: None,
            chopper,
            reference: None,
            timing: None,
            clock: 0,
            watchdog,
            counts: Counts::default(),
        }
    }

    /// One round: every entry once, with opaque inputs, on objects whose state is what the
    /// earlier rounds' opaque calls left.
    pub fn step(&mut self) {
        self.counts.steps = self.counts.steps.wrapping_add(1);
        self.servo_step();
        self.board_step();
        self.link_step();
        self.drive_end_step();
        self.cascade_step();
        self.leaves_step();
        self.reference_step();
        arm_step::<f32>(&mut self.o, |x| x);
        arm_step::<f64>(&mut self.o, f64::from);
        telemetry_step(&mut self.o);
        design_step(&mut self.o);
        small_step(&mut self.o);
    }

    /// Build the stack from an opaque design or configuration (every constructor).
    fn build_servo(&mut self) {
        let o = &mut self.o;
        let d = design(o);
        let uptime = o.u64();
        let built = match o.u32() % 4 {
            0 => d.servo().map_err(SetupError::from).map_err(keep),
            1 => d.servo_at(uptime).map_err(SetupError::from).map_err(keep),
            k => match d.config() {
                Ok(mut cfg) => {
                    cfg.enable_at_power_up = o.bool();
                    let cfg = black_box(cfg);
                    if k == 2 {
                        ArmServo::new(&cfg).map_err(keep)
                    } else {
                        ArmServo::starting_at(&cfg, uptime).map_err(keep)
                    }
                }
                Err(e) => {
                    keep(e);
                    Err(())
                }
            },
        };
        self.servo = built.ok();
        self.counts.built = self.counts.built.wrapping_add(1);
        if self.servo.is_none() {
            self.counts.refused = self.counts.refused.wrapping_add(1);
        }
    }

    /// The stack: host commands, trips, resets, mode requests, then a tick (its own
    /// setpoints or given ones) and every query.
    fn servo_step(&mut self) {
        if self.servo.is_none() || self.o.one_in(512) {
            self.build_servo();
        }
        let Self {
            o,
            servo,
            counters,
            currents,
            counts,
            ..
        } = self;
        let Some(servo) = servo.as_mut() else {
            return;
        };
        // a host: random commands now and then, and the enable sequence (fault reset,
        // shutdown, switch on, enable operation) while an axis is not operating
        if o.one_in(64) {
            keep(servo.control(o.control()));
        }
        if o.one_in(64) {
            keep(servo.control_axis(o.joint(), o.control()));
        }
        if o.one_in(4) {
            for j in Joint::ALL {
                let next = match servo.state(j) {
                    DriveState::Fault | DriveState::FaultReactionActive => {
                        Some(Control::FaultReset)
                    }
                    DriveState::SwitchOnDisabled => Some(Control::Shutdown),
                    DriveState::ReadyToSwitchOn => Some(Control::SwitchOn),
                    DriveState::SwitchedOn | DriveState::QuickStopActive => {
                        Some(Control::EnableOperation)
                    }
                    _ => None,
                };
                if let Some(c) = next {
                    keep(servo.control_axis(j, black_box(c)));
                }
            }
        }
        if o.one_in(256) {
            keep(servo.fault_reset());
        }
        if o.one_in(1024) {
            servo.trip(o.fault());
        }
        if o.one_in(1024) {
            servo.trip_axis(o.joint(), o.fault());
        }
        if o.one_in(256) {
            keep(servo.set_mode(o.joint(), o.mode()));
        }
        if o.one_in(256) {
            // a table of any counts per revolution (most are refused), or none
            let mut amps = [0.0f32; STACK_BINS];
            for a in amps.iter_mut().step_by(61) {
                *a = o.f32(2.0);
            }
            let cpr = if o.one_in(2) { 16_384 } else { o.u32() };
            let table = CoggingTable::new(amps, cpr).ok().filter(|_| !o.one_in(4));
            keep(servo.set_anticogging(o.joint(), table));
            keep(servo.anticogging(o.joint()).map(|t| t.counts_per_rev()));
        }
        // the arm at rest: counters creeping by a count now and then, a small current noise
        for c in counters.iter_mut() {
            *c = match o.u32() % 64 {
                0 => c.wrapping_add(1),
                1 => c.wrapping_sub(1),
                2 if o.one_in(256) => o.u32(),
                _ => *c,
            };
        }
        let x = black_box(ServoInputs {
            encoder: *counters,
            link_encoder: [0; 2],
            current: [currents[0] + o.quiet(0.01), currents[1] + o.quiet(0.01)],
            bus_voltage: 48.0 + o.quiet(0.5),
        });
        let out = if o.one_in(16) {
            let sp = black_box([setpoint(o, 0.0), setpoint(o, 0.0)]);
            servo.tick_with(&x, &sp)
        } else {
            servo.tick(&x)
        };
        armature(currents, &out.commands);
        keep(out);
        counts.ticks = counts.ticks.wrapping_add(1);
        let states = servo.states();
        if states == [DriveState::OperationEnabled; 2] {
            counts.operating = counts.operating.wrapping_add(1);
        }
        if states.contains(&DriveState::Fault) {
            counts.faulted = counts.faulted.wrapping_add(1);
        }
        let j = o.joint();
        keep(servo.state(j));
        let d = servo.drive(j);
        keep((
            d.mode(),
            d.fault(),
            d.phase(),
            d.last_position(),
            d.residuals(),
        ));
        keep(servo.motion_residual());
        keep(servo.friction_level());
        keep(servo.ticks());
    }

    /// What a board does around the stack: the tick's timing (a late start or an overrun
    /// trips the stack), the link watchdog (silence trips [`Fault::Watchdog`]), the ADC
    /// sampling window.
    fn board_step(&mut self) {
        let Self {
            o,
            servo,
            timing,
            clock,
            watchdog,
            ..
        } = self;
        if timing.is_none() || o.one_in(256) {
            let (any_period, any_budget) = (o.u32(), o.u32());
            let period = o.pick([8500, 8500, 2, any_period]);
            let budget = o.pick([6800, 6800, 0, any_budget]);
            *timing = TickTiming::new(period, budget).map_err(keep).ok();
        }
        if let Some(t) = timing.as_mut() {
            let period = t.period();
            let (late, over) = (o.u32(), o.u32());
            *clock = clock.wrapping_add(if o.one_in(512) { late } else { period });
            let start = t.start(*clock);
            // the tick's work took one count (within any budget), now and then any
            let end = t.end(clock.wrapping_add(if o.one_in(512) { over } else { 1 }));
            if let (Some(s), Err(f)) = (servo.as_mut(), start.and(end)) {
                s.trip(f);
            }
        }
        if o.one_in(64) {
            watchdog.disarm();
        }
        if o.one_in(2) {
            watchdog.heard();
        }
        if watchdog.elapse(o.u32() % 1000)
            && let Some(s) = servo.as_mut()
        {
            s.trip(Fault::Watchdog);
        }
        keep((watchdog.tripped(), watchdog.trips()));
        let w = SamplingWindow::at_duty_limit(
            o.near(50e-6, 1e-5),
            o.near(0.95, 0.05),
            o.near(100e-9, 50e-9),
            o.near(200e-9, 100e-9),
        );
        keep((w.opens, w.closes, w.contains(o.f32(1e-6), o.f32(1e-6))));
    }

    /// servo-link: a measurement frame through the drive's decoder (clean, corrupted or
    /// noise), served, the answer through the host's decoder and read back; now and then a
    /// setup (which rebuilds the stack as over the link) and a stop.
    /// The drive's end of a session ([`DriveEnd`]) built from an opaque setup, its measurements
    /// served, motor-identification requests (any joint code, any nominal motor, through
    /// `encode`/`decode`) answered and their replies decoded; a [`Commissioning`] started on an
    /// opaque design at an opaque pose and ticked on its stack; [`MotorIdConfig::for_design`]
    /// and the phase codes.
    fn drive_end_step(&mut self) {
        let Self {
            o,
            drive_end,
            counts,
            ..
        } = self;
        if drive_end.is_none() || o.one_in(1024) {
            let setup = Setup {
                design: design(o),
                uptime: o.u64(),
            };
            *drive_end = DriveEnd::new(&black_box(setup)).ok();
        }
        let Some(d) = drive_end.as_mut() else {
            return;
        };
        let mut buf = [0u8; MAX_FRAME];
        if o.one_in(64) {
            let r = if o.bool() {
                MotorIdRequest::Start {
                    joint: o.u8() % 3,
                    nominal: o.bool().then(|| opaque_motor(o)),
                }
            } else {
                MotorIdRequest::Report
            };
            // the frames' payloads, between header and CRC
            let body = |n: usize| HEADER..n.saturating_sub(TRAILER);
            let n = encode(Kind::MotorId, &black_box(r), &mut buf).unwrap_or(0);
            if let Ok(r) = decode::<MotorIdRequest>(buf.get(body(n)).unwrap_or(&[])) {
                let reply = d.motor_id(&r);
                let n = encode(Kind::MotorIdReply, &reply, &mut buf).unwrap_or(0);
                if let Ok(back) = decode::<MotorIdReply>(buf.get(body(n)).unwrap_or(&[])) {
                    keep(
                        back.result
                            .map(|s| s.map(|s| (s.phase(), s.ticks, s.estimate))),
                    );
                }
            }
            keep(decode::<MotorIdReply>(&buf[..o.u32() as usize % 64]));
        }
        let m = MeasurementFrame {
            seq: o.u32(),
            encoder: [o.u32() as u16, o.u32() as u16],
            link_encoder: [o.u32(), o.u32()],
            current: [o.f32(20.0), o.f32(20.0)],
            bus_voltage: 48.0 + o.quiet(0.5),
            control: if o.one_in(64) { Some(o.u8() % 9) } else { None },
        };
        let c = d.answer(&black_box(m), Stats::default(), o.u32(), o.u32());
        if c.motor_id.is_some() {
            counts.identifying = counts.identifying.wrapping_add(1);
        }
        keep(encode(Kind::Command, &c, &mut buf));
        keep((d.motor_id_status(), d.motor_id_phase(), d.servo().ticks()));
        if let Some(c) = d.commissioning() {
            keep((
                c.joint(),
                c.phase(),
                c.estimate(),
                c.ticks(),
                c.config().step_current,
            ));
        }
        if o.one_in(256) {
            let dz = design(o);
            let (j, nominal) = (o.joint(), o.bool().then(|| opaque_motor(o)));
            let pose = [o.f32(4.0), o.f32(4.0)];
            keep(MotorIdConfig::for_design(&dz, j, nominal, pose));
            if let Ok(mut c) = Commissioning::start(&dz, j, nominal, pose) {
                let x = ServoInputs {
                    encoder: [o.u32(), o.u32()],
                    link_encoder: [o.u32(), o.u32()],
                    current: [o.f32(20.0), o.f32(20.0)],
                    bus_voltage: o.f32(60.0),
                };
                keep(c.tick(d.servo_mut(), &x));
            }
        }
        let code = o.u8();
        keep(Phase::from_code(code).map(Phase::code));
    }

    fn link_step(&mut self) {
        let Self {
            o,
            servo,
            counters,
            currents,
            drive_rx,
            host_rx,
            assembly,
            seq,
            counts,
            ..
        } = self;
        let mut buf = [0u8; MAX_FRAME];
        // the host's frame: a setup now and then, a stop, or the tick's measurement
        let sent = match o.u32() % 512 {
            2..=33 => {
                let c = ControlFrame {
                    seq: *seq,
                    control: if o.one_in(8) { Some(o.u8() % 9) } else { None },
                };
                encode(Kind::Control, &black_box(c), &mut buf)
            }
            0 => {
                // one chunk of a setup transfer (all of one that fits a chunk), now and then
                // with an opaque index, count, digest or length
                let setup = Setup {
                    design: design(o),
                    uptime: o.u64(),
                };
                match SetupChunks::new(&black_box(setup)) {
                    Ok(chunks) => {
                        keep(chunks.bytes().len());
                        let index = o.u8() % chunks.count().max(1);
                        match chunks.chunk(index) {
                            Some(mut c) => {
                                if o.one_in(8) {
                                    c.index = o.u8();
                                }
                                if o.one_in(8) {
                                    c.count = o.u8();
                                }
                                if o.one_in(8) {
                                    c.digest = o.u32();
                                }
                                if o.one_in(8) {
                                    let cut = o.u32() as usize % (c.bytes.len() + 1);
                                    c.bytes = c.bytes.get(..cut).unwrap_or(&[]);
                                }
                                encode(Kind::Setup, &black_box(c), &mut buf)
                            }
                            None => Ok(0),
                        }
                    }
                    Err(e) => Err(e),
                }
            }
            1 => encode(Kind::Stop, &(), &mut buf),
            _ => {
                let m = MeasurementFrame {
                    seq: *seq,
                    encoder: [counters[0] as u16, counters[1] as u16],
                    link_encoder: [o.u32(), o.u32()],
                    current: [currents[0] + o.quiet(0.01), currents[1] + o.quiet(0.01)],
                    bus_voltage: 48.0 + o.quiet(0.5),
                    control: if o.one_in(64) { Some(o.u8() % 9) } else { None },
                };
                encode(Kind::Measurement, &black_box(m), &mut buf)
            }
        };
        let n = sent.unwrap_or(0);
        if o.one_in(256) {
            drive_rx.reset();
        }
        // the rescan's further frames, a line gone quiet, the bytes held
        keep(drive_rx.poll().map(|(k, p)| (k, p.len())));
        if o.one_in(128) {
            keep(drive_rx.flush().map(|(k, p)| (k, p.len())));
        }
        keep(drive_rx.buffered());
        for i in 0..n {
            let mut b = buf.get(i).copied().unwrap_or(0);
            if o.one_in(2048) {
                b ^= o.u8();
            }
            if o.one_in(4096) {
                // a noise byte before this one
                keep(drive_rx.push(o.u8()).map(|(k, p)| (k, p.len())));
            }
            let Some((kind, payload)) = drive_rx.push(b) else {
                continue;
            };
            let mut reply = [0u8; MAX_FRAME];
            let answer = match kind {
                Kind::Setup => match assembly.receive(payload) {
                    Ok(Some(setup)) => {
                        let built = setup.design.servo_at(setup.uptime);
                        let result = built
                            .as_ref()
                            .map(|_| ())
                            .map_err(|e| SetupRefused::Design(SetupError::from(*e)));
                        *servo = built.ok();
                        *seq = (setup.uptime as u32).wrapping_add(1);
                        encode(Kind::SetupReply, &SetupReply { result }, &mut reply).ok()
                    }
                    Ok(None) => None,
                    Err(e) if e.is_answered() => {
                        keep(e.describe());
                        let result = Err(SetupRefused::Transfer(e));
                        encode(Kind::SetupReply, &SetupReply { result }, &mut reply).ok()
                    }
                    Err(e) => {
                        keep(e);
                        None
                    }
                },
                Kind::Measurement => match (decode::<MeasurementFrame>(payload), servo.as_mut()) {
                    (Ok(m), Some(s)) => {
                        keep(m.command());
                        keep(ServoInputs::from(&m));
                        let (out, refused) = serve(s, &m);
                        armature(currents, &out.commands);
                        counts.served = counts.served.wrapping_add(1);
                        counts.ticks = counts.ticks.wrapping_add(1);
                        *seq = seq.wrapping_add(1);
                        let c = CommandFrame {
                            refused,
                            ..CommandFrame::from_outputs(
                                m.seq,
                                &out,
                                drive_rx.stats(),
                                o.u32(),
                                o.u32(),
                            )
                        };
                        encode(Kind::Command, &c, &mut reply).ok()
                    }
                    (r, _) => {
                        keep(r);
                        None
                    }
                },
                Kind::Control => match (decode::<ControlFrame>(payload), servo.as_mut()) {
                    (Ok(c), Some(s)) => {
                        // a drive that measures for itself: the command, then its own tick
                        keep(control_of(c.control));
                        let refused = apply_control(s, c.control);
                        let x = black_box(ServoInputs {
                            encoder: *counters,
                            link_encoder: [0; 2],
                            current: [currents[0] + o.quiet(0.01), currents[1] + o.quiet(0.01)],
                            bus_voltage: 48.0 + o.quiet(0.5),
                        });
                        let out = s.tick(&x);
                        armature(currents, &out.commands);
                        counts.ticks = counts.ticks.wrapping_add(1);
                        let frame = CommandFrame {
                            refused,
                            ..CommandFrame::from_outputs(c.seq, &out, drive_rx.stats(), 0, 0)
                        };
                        encode(Kind::Command, &frame, &mut reply).ok()
                    }
                    (r, _) => {
                        keep(r);
                        None
                    }
                },
                Kind::Stop => {
                    keep(decode::<()>(payload));
                    None
                }
                k => {
                    keep(k);
                    None
                }
            };
            // the host reads the answer
            for b in reply.iter().take(answer.unwrap_or(0)) {
                if let Some((kind, payload)) = host_rx.push(*b) {
                    match kind {
                        Kind::Command => {
                            if let Ok(c) = decode::<CommandFrame>(payload) {
                                counts.answers = counts.answers.wrapping_add(1);
                                read_command(o, &c);
                            }
                        }
                        Kind::SetupReply => keep(decode::<SetupReply>(payload).map(|r| {
                            r.result.map_err(|e| match e {
                                SetupRefused::Design(e) => {
                                    Ok((e.joint, e.part, e.kind, e.scope.map(str::len)))
                                }
                                SetupRefused::Transfer(t) => Err(t as u8),
                            })
                        })),
                        k => keep(k),
                    }
                }
            }
            keep(host_rx.stats());
        }
        keep(drive_rx.stats());
        // a command frame from a newer drive (unknown codes) and decoding garbage
        let c = black_box(CommandFrame {
            mode: [o.u8(), o.u8()],
            bridge: [o.u8(), o.u8()],
            state: [o.u8(), o.u8()],
            fault: [o.maybe(|o| o.u8()), o.maybe(|o| o.u8())],
            ..CommandFrame::default()
        });
        read_command(o, &c);
        let mut junk = [0u8; 64];
        for b in &mut junk {
            *b = o.u8();
        }
        let len = (o.u32() % 65) as usize;
        let junk = junk.get(..len).unwrap_or(&[]);
        keep(decode::<MeasurementFrame>(junk));
        keep(decode::<CommandFrame>(junk));
        keep(decode::<ControlFrame>(junk));
        keep(decode::<Setup>(junk).map(|s| s.uptime));
        keep(decode::<SetupReply>(junk).map(|r| r.result.is_ok()));
        keep(decode::<SetupChunk>(junk).map(|c| (c.index, c.count, c.digest, c.bytes.len())));
        // the drive's reassembly fed arbitrary chunks and payloads directly
        let chunk = SetupChunk {
            index: o.u8() % 8,
            count: if o.one_in(4) { o.u8() } else { o.u8() % 8 },
            digest: o.u32(),
            bytes: junk,
        };
        match assembly.push(&black_box(chunk)) {
            Ok(Some(bytes)) => keep(bytes.len()),
            Ok(None) => keep(assembly.received()),
            Err(e) => keep(e.is_answered()),
        }
        keep(assembly.receive(junk).map(|s| s.map(|s| s.uptime)));
        keep((assembly.refused(), assembly.completed(), assembly.is_open()));
        keep(decode::<()>(junk));
        let kind = Kind::from_u8(o.u8());
        keep(kind.map(Kind::max_len));
        let m = MeasurementFrame {
            control: o.maybe(|o| o.u8()),
            ..MeasurementFrame::default()
        };
        keep(black_box(m).command());
        keep(control_of(o.maybe(|o| o.u8())));
    }

    /// The joint cascade alone: every command, then a tick, its two halves, or the current
    /// loop alone, and every query.
    fn cascade_step(&mut self) {
        let o = &mut self.o;
        if self.axis.is_none() || o.one_in(512) {
            self.axis = Cascade::new(&cascade_config(o)).map_err(keep).ok();
        }
        let Some(axis) = self.axis.as_mut() else {
            return;
        };
        let q = axis.last_position().unwrap_or(0.0);
        let q = if q.is_finite() { q } else { 0.0 };
        let m = measurement(o, q);
        let sp = setpoint(o, q);
        if o.one_in(32) {
            keep(axis.set_mode(o.mode()));
        }
        if o.one_in(256) {
            axis.trip(o.fault());
        }
        if o.one_in(32) {
            keep(axis.fault_reset());
        }
        if o.one_in(64) {
            keep(axis.clear_fault(&m, &sp));
        }
        if o.one_in(128) {
            keep(axis.quick_stop());
        }
        if o.one_in(256) {
            axis.stop_and_brake();
        }
        if o.one_in(256) {
            axis.brake();
        }
        if o.one_in(32) {
            keep(axis.resume());
        }
        match o.u32() % 4 {
            0 => {
                let s = axis.sense(&m, &sp);
                keep(s.fault);
                keep(axis.act(&m, &sp, &black_box(s)));
            }
            1 => keep(axis.current_loop(&m, o.f32(5.0))),
            _ => keep(axis.tick(&m, &sp)),
        }
        keep((
            axis.mode(),
            axis.fault(),
            axis.phase(),
            axis.residuals(),
            axis.winding_temperature(),
        ));
        keep(axis.following_error_limit());
        keep(axis.bus_ok(o.near(48.0, 30.0)));
    }

    /// The building blocks alone, each rebuilt now and then from an opaque configuration.
    fn leaves_step(&mut self) {
        let o = &mut self.o;
        let rebuild = |o: &mut Opaque, absent: bool| absent || o.one_in(64);

        if rebuild(o, self.pid.is_none()) {
            self.pid = PidCoefficients::new(&pid_config(o), o.near(1e-3, 5e-4))
                .map_err(keep)
                .ok()
                .map(|c| (c, PidState::new()));
        }
        if let Some((c, s)) = &mut self.pid {
            let r = o.f32(1.0);
            let y = o.f32(1.0);
            let ff = o.f32(1.0);
            keep(c.update(s, r, y, ff));
            keep(c.update_limited(s, r, y, ff, (o.f32(20.0), o.f32(20.0))));
            if o.one_in(16) {
                c.preload(s, r, y, ff, o.f32(5.0));
            }
            if o.one_in(64) {
                s.reset();
            }
            keep((
                s.integral(),
                s.derivative(),
                c.sample_time(),
                c.output_limits(),
            ));
        }

        if rebuild(o, self.biquad.is_none()) {
            let cfg = black_box([o.maybe(filter_config), o.maybe(filter_config)]);
            self.biquad = FilterChain::new(&cfg, o.near(200e-6, 1e-4))
                .map_err(keep)
                .ok()
                .map(|f| (f, FilterChainState::default()));
        }
        if let Some((f, s)) = &mut self.biquad {
            keep(f.update(s, o.f32(1e3)));
            if o.one_in(64) {
                f.settle(s, o.f32(1e3));
            }
            if o.one_in(64) {
                s.reset();
            }
        }
        if rebuild(o, self.dob.is_none()) {
            let cfg = black_box(dob_config(o));
            self.dob = DisturbanceObserver::new(&cfg, o.near(200e-6, 1e-4))
                .map_err(keep)
                .ok()
                .map(|d| (d, DobState::default()));
        }
        if let Some((d, s)) = &mut self.dob {
            keep(d.update(s, o.f32(1e3), o.f32(1e3)));
            if o.one_in(64) {
                s.reset();
            }
        }

        if rebuild(o, self.pll.is_none()) {
            let cfg = black_box(PllConfig {
                bandwidth: o.near(1000.0, 500.0),
                sample_time: o.near(50e-6, 1e-5),
            });
            keep(TrackingPll::max_bandwidth(cfg.sample_time));
            self.pll = TrackingPll::new(&cfg).map_err(keep).ok();
        }
        if let Some(p) = &mut self.pll {
            keep(p.update(o.f32(1e3)));
            if o.one_in(64) {
                p.snap(o.f32(1e3));
            }
            if o.one_in(64) {
                p.reset();
            }
            keep((p.position(), p.velocity()));
        }

        if rebuild(o, self.encoder.is_none()) {
            let any_counts = o.u32();
            let any_bits = o.u32() % 40;
            let cfg = black_box(EncoderConfig {
                counts_per_rev: o.pick([16384, 4096, 1, any_counts]),
                counter_bits: o.pick([16, 32, 1, any_bits]),
                ratio: o.near(100.0, 50.0),
                bandwidth: o.near(1000.0, 500.0),
                sample_time: o.near(50e-6, 1e-5),
            });
            keep(cfg.rad_per_count());
            self.encoder = Encoder::new(&cfg).map_err(keep).ok();
        }
        if let Some(e) = &mut self.encoder {
            keep(e.update(o.u32()));
        }

        if rebuild(o, self.lugre.is_none()) {
            let scheme = o.pick([Scheme::Zoh, Scheme::BackwardEuler]);
            self.lugre = Lugre::new(&lugre_params(o), o.near(2e-4, 1e-4), scheme)
                .map_err(keep)
                .ok()
                .map(|l| (l, LugreState::default()));
        }
        if let Some((l, s)) = &mut self.lugre {
            keep(l.step(s, o.f32(1.0)));
            keep(l.steady_state_force(o.f32(1.0)));
            keep((l.params().sigma0, l.sample_time()));
        }

        if rebuild(o, self.observer.is_none()) {
            let cfg = black_box(ObserverConfig {
                params: lugre_params(o),
                gain: o.near(10.0, 5.0),
                scheme: o.pick([Scheme::Zoh, Scheme::BackwardEuler]),
            });
            self.observer = LugreObserver::new(&cfg, o.near(2e-4, 1e-4))
                .map_err(keep)
                .ok()
                .map(|l| (l, ObserverState::default()));
        }
        if let Some((l, s)) = &mut self.observer {
            keep(l.update(s, o.f32(1.0), o.f32(0.01)));
            keep(l.model().sample_time());
        }

        if rebuild(o, self.adaptation.is_none()) {
            let cfg = black_box(LevelAdaptationConfig {
                gain: o.near(2.0, 1.0),
                lambda: o.near(5.0, 2.0),
                max: o.near(3.0, 1.0),
                initial: o.near(1.0, 0.5),
            });
            self.adaptation = LevelAdaptation::new(&cfg, o.near(1e-3, 5e-4))
                .map_err(keep)
                .ok()
                .map(|a| (a, a.initial()));
        }
        if let Some((a, theta)) = &mut self.adaptation {
            keep(a.update(theta, o.f32(1.0), o.f32(0.01), o.f32(0.1)));
        }

        if rebuild(o, self.compensator.is_none()) {
            let cfg = cascade_config(o).friction;
            self.compensator = Compensator::new(&cfg, o.near(2e-4, 1e-4))
                .map_err(keep)
                .ok()
                .map(|c| (c, ObserverState::default()));
        }
        if let Some((c, s)) = &mut self.compensator {
            let x = black_box(CompensationInputs {
                measured: o.f32(1.0),
                estimated: o.f32(1.0),
                reference: o.f32(1.0),
                position_error: o.f32(0.01),
                velocity_error: o.f32(0.1),
            });
            keep(c.update(s, &x));
        }

        if rebuild(o, self.monitor.is_none()) {
            let cfg = fault_config(o);
            keep(cfg.validate());
            self.monitor = FaultMonitor::new(&cfg).map_err(keep).ok();
        }
        if let Some(m) = &mut self.monitor {
            let x = black_box(FaultInputs {
                measurement_finite: o.bool(),
                setpoint_finite: o.bool(),
                current: o.f32(30.0),
                velocity: o.f32(10.0),
                position: o.f32(10.0),
                bus_voltage: o.near(48.0, 30.0),
                following_error: o.maybe(|o| o.f32(1.0)),
                driving: o.bool(),
            });
            keep(m.condition(&x));
            keep(m.check(&x));
            if o.one_in(8) {
                m.latch(o.fault());
            }
            if o.one_in(4) {
                keep(m.clear(&x));
            }
            keep((
                m.fault(),
                m.bus_ok(o.near(48.0, 30.0)),
                m.config().overspeed,
            ));
        }

        if o.one_in(64) {
            let cfg = black_box(ResidualConfig {
                threshold: o.near(0.5, 0.2),
                time_constant: o.near(2e-3, 1e-3),
            });
            keep(cfg.validate());
            self.residual = ResidualFilter::new(&cfg, o.near(50e-6, 1e-5));
        }
        keep(self.residual.update(o.f32(1.0)));
        keep((self.residual.above(), self.residual.value()));
        if o.one_in(64) {
            self.residual.reset();
        }
        if self.winding.is_none() || o.one_in(64) {
            let cfg = thermal_config(o);
            keep(cfg.validate());
            let w =
                WindingTemperature::new(&cfg, o.near(0.6, 0.5), o.u32() % 64, o.near(50e-6, 1e-5));
            keep(w);
            self.winding = w.ok();
        }
        if let Some(w) = &mut self.winding {
            w.accumulate(o.f32(40.0));
            w.tick(o.one_in(4));
            keep((
                w.temperature(),
                w.resistance(),
                w.limit_scale(),
                w.over_maximum(),
                w.over_warning(),
            ));
        }
        if self.cogging.is_none() || o.one_in(256) {
            let c = CoggingCalibration::<64>::new(o.u32() % 20_000);
            keep(c);
            self.cogging = c.ok();
        }
        if let Some(c) = &mut self.cogging {
            c.record(o.u32(), o.f32(20.0));
            keep(c.samples()[0]);
            if o.one_in(16) {
                keep(c.table().map(|t| t.current_at(o.u32())));
            }
        }
        if self.motor_id.is_none() || o.one_in(4096) {
            let base = MotorIdConfig::spec_default(o.near(5.0, 4.9));
            let cfg = MotorIdConfig {
                tick_period: o.near(50e-6, 4e-5),
                step_current: o.near(5.0, 5.0),
                step_time: o.near(1e-3, 1e-3),
                step_pairs: o.u32() % 8,
                speeds: [o.near(0.3, 0.3), o.near(0.8, 0.8)],
                acceleration: o.near(30.0, 30.0),
                run_time: o.near(0.01, 0.01),
                transient_time: o.near(2e-3, 2e-3),
                run_margin: o.near(2e-3, 2e-3),
                min_speed: o.near(0.05, 0.05),
                electrical_window: o.u32() % 64,
                mechanical_window: o.u32() % 256,
                settle_time: o.near(1e-3, 1e-3),
                max_excursion: o.near(0.02, 0.02),
                max_speed: o.near(0.5, 0.5),
                thermal: o.bool().then(|| ResistanceReference {
                    alpha: o.near(0.004, 0.004),
                    reference_temperature: o.f32(100.0),
                }),
                ..base
            };
            let id = MotorId::new(&cfg);
            keep(id);
            self.motor_id = id.ok().map(|id| (id, id.start()));
        }
        if let Some((id, st)) = &mut self.motor_id {
            let x = MotorIdInputs {
                position: o.f32(10.0),
                velocity: o.f32(1.0),
                current: o.f32(20.0),
                voltage: o.f32(48.0),
                gravity: o.f32(80.0),
                temperature: o.bool().then(|| o.f32(100.0)),
            };
            keep(id.step(st, &x));
            keep((st.phase(), st.electrical(), st.origin(), id.total_ticks()));
            keep(id.speed_reference(o.u32()));
            keep(id.config().tick_period);
            if let Some(e) = st.estimate() {
                keep(MotorEstimate::current_loop(&e, o.f32(1e4), o.f32(48.0)));
            }
        }
        keep(CascadeConfig::current_loop_design(
            o.f32(1.0),
            o.f32(1e-3),
            o.f32(1e4),
            o.f32(48.0),
        ));
        let amps = [o.f32(2.0), o.f32(2.0), o.f32(2.0), o.f32(2.0)];
        if let Ok(t) = CoggingTable::new(amps, o.u32() % 20_000) {
            keep((t.current_at(o.u32()), t.amps()[0]));
        }
        keep(armature_residual(
            o.f32(48.0),
            (o.f32(20.0), o.f32(20.0)),
            o.f32(7.0),
            o.near(0.6, 0.1),
            o.near(28.0, 5.0),
            o.near(5.6, 0.5),
        ));

        if o.one_in(64) {
            self.chopper = Chopper::new(
                o.near(0.6, 0.1),
                o.near(1.4e-3, 1e-4),
                o.near(5.6, 0.5),
                o.near(50e-6, 1e-5),
                o.near(20.0, 5.0),
            );
        }
        if o.one_in(32) {
            self.chopper.start(o.f32(30.0));
        }
        keep(
            self.chopper
                .next(o.f32(30.0), o.f32(7.0), o.near(48.0, 10.0)),
        );
        keep(self.chopper.model_current());
    }

    /// The tick-counted reference at any tick count, and its phase accumulator.
    fn reference_step(&mut self) {
        let o = &mut self.o;
        if self.reference.is_none() || o.one_in(64) {
            let cfg = black_box(design(o).reference);
            let arm = black_box(Arm::<f32>::paper());
            self.reference = TickReference::new(&cfg, &arm, o.near(50e-6, 1e-5))
                .map_err(keep)
                .ok();
        }
        if let Some(r) = &self.reference {
            keep(r.joint(o.u64()));
        }
        if let Ok(p) = TurnPhase::new(o.f64(1e3), o.f64(1e-3)) {
            let k = o.u64();
            keep((p.at(k), p.radians(k), p.increment()));
        }
    }
}

/// The host's reading of a command frame: every accessor on both joints, and the wire form
/// of every refusal.
fn read_command(o: &mut Opaque, c: &CommandFrame) {
    for j in Joint::ALL {
        keep((c.mode(j), c.bridge(j), c.state(j), c.fault(j)));
    }
    let refusal = |o: &mut Opaque| {
        let all = [
            Refused::NotAllowed {
                state: o.pick(DriveState::ALL),
                control: o.control(),
            },
            Refused::CauseRemains(o.fault()),
            Refused::OffReference,
        ];
        let r = o.pick(all);
        o.option(r)
    };
    let r = [refusal(o), refusal(o)];
    keep(CommandFrame::refusal_codes(&black_box(r)));
}

/// The joint reference through its public fields.
fn joint_reference<T: ArmScalar>(o: &mut Opaque, s: fn(f32) -> T) -> JointReference<T> {
    let mut v = || Vector2::new(s(o.f32(2.0)), s(o.f32(2.0)));
    black_box(JointReference {
        q: v(),
        qd: v(),
        qdd: v(),
    })
}

/// The arm model, kinematics, computed torque and references, in `T` (`s` converts).
fn arm_step<T: ArmScalar>(o: &mut Opaque, s: fn(f32) -> T) {
    let x = |o: &mut Opaque, scale: f32| black_box(s(o.f32(scale)));
    let paper = black_box(Arm::<T>::paper());
    let arm = match o.u32() % 4 {
        0 => Arm::from_coefficients(
            [x(o, 10.0), x(o, 1.0), x(o, 1.0), x(o, 1.0)],
            [x(o, 80.0), x(o, 8.0)],
            [x(o, 2.0), x(o, 2.0)],
        ),
        1 => Arm::from_physical(&PhysicalParams {
            mass: [x(o, 10.0), x(o, 10.0)],
            length: [x(o, 1.0), x(o, 1.0)],
            com: [x(o, 0.5), x(o, 0.5)],
            inertia: [x(o, 1.0), x(o, 1.0)],
            gravity: x(o, 10.0),
        }),
        2 => paper.with_reflected_inertia([x(o, 1.0), x(o, 1.0)]),
        _ => Ok(paper),
    };
    let arm = black_box(arm.map_err(keep).unwrap_or(paper));
    keep((
        arm.coefficients(),
        arm.gravity_coefficients(),
        arm.lengths(),
    ));
    let q = Vector2::new(x(o, 4.0), x(o, 4.0));
    let qd = Vector2::new(x(o, 4.0), x(o, 4.0));
    let qdd = Vector2::new(x(o, 40.0), x(o, 40.0));
    let t = Trig::of(&q);
    let t2 = Trig::from_joints(x(o, 1.0), x(o, 1.0), x(o, 1.0), x(o, 1.0));
    keep(arm.inertia(&q));
    keep(arm.inertia_at(&t));
    keep(arm.inertia_rate(&q, &qd));
    keep(arm.coriolis(&q, &qd));
    keep(arm.coriolis_at(&t2, &qd));
    keep(arm.coriolis_torque_at(&t, &qd));
    keep(arm.gravity(&q));
    keep(arm.gravity_at(&t2));
    keep(arm.potential_energy(&q));
    keep(arm.kinetic_energy(&q, &qd));
    keep(arm.inverse_dynamics(&q, &qd, &qdd));
    keep(arm.inverse_dynamics_at(&t, &qd, &qdd));
    keep(arm.forward_kinematics(&q));
    keep(arm.jacobian(&q));
    keep(arm.jacobian_rate(&q, &qd));
    let p = Vector2::new(x(o, 2.0), x(o, 2.0));
    let elbow = o.pick([Elbow::Positive, Elbow::Negative]);
    keep(arm.inverse_kinematics(&p, elbow));
    keep(Arm::<T>::singular_sin());
    keep(arm.joint_velocity(&q, &qd));

    let gains = |o: &mut Opaque| [s(o.near(987.0, 500.0)), s(o.near(987.0, 500.0))];
    if let Ok(ct) = ComputedTorque::new(arm, gains(o), gains(o)) {
        let r = joint_reference(o, s);
        let f = Vector2::new(x(o, 1.0), x(o, 1.0));
        keep(ct.torque(&q, &qd, &r, &f));
        keep(ct.feedforward(&r));
        keep(ct.arm().lengths());
    }

    let circle = black_box(CircleParams {
        centre: [s(o.near(1.2, 0.2)), s(o.near(0.4, 0.2))],
        radius: s(o.near(0.25, 0.1)),
        period: s(o.near(5.0, 1.0)),
        start_phase: x(o, 3.0),
        ramp_time: s(o.near(1.0, 1.0)),
        elbow,
        margin: s(o.near(0.02, 0.01)),
    });
    if let Ok(c) = Circle::new(&arm, &circle) {
        let t = x(o, 100.0);
        keep(c.task(t));
        keep(c.joint(t));
    }
    let from = Vector2::new(x(o, 1.0), x(o, 1.0));
    let to = Vector2::new(x(o, 1.0), x(o, 1.0));
    if let Ok(m) = MinimumJerk::new(from, to, x(o, 1.0), x(o, 1.0)) {
        keep(m.sample(x(o, 3.0)));
    }
    let step = black_box(Step {
        from,
        to,
        at: x(o, 1.0),
    });
    keep(step.sample(x(o, 2.0)));
    let all = [
        ReferenceConfig::Circle(circle),
        ReferenceConfig::Step(step),
        ReferenceConfig::MinimumJerk {
            from,
            to,
            start: x(o, 1.0),
            duration: x(o, 1.0),
        },
    ];
    // the S-curve planner, the online generator and a list of points, on any numbers
    let l = Limits {
        velocity: x(o, 5.0),
        acceleration: x(o, 50.0),
        jerk: x(o, 500.0),
    };
    keep(l.validated());
    let st = MotionState {
        position: x(o, 5.0),
        velocity: x(o, 5.0),
        acceleration: x(o, 50.0),
    };
    keep((st.admissible(&l), st.stop_velocity(&l)));
    keep(st.advance(x(o, 100.0), x(o, 1.0)));
    keep(MotionState::rest(x(o, 1.0)));
    if let Ok(p) = Profile::plan(&st, x(o, 5.0), &l) {
        keep((p.sample(x(o, 10.0)), p.jerk(x(o, 10.0))));
        keep((p.duration(), p.target(), p.start()));
    }
    if let Ok(p) = Profile::plan_for_duration(&st, x(o, 5.0), &l, x(o, 10.0)) {
        keep(p.sample(x(o, 10.0)));
        keep(p.stretched(&l, x(o, 20.0)).duration());
    }
    keep(Profile::hold(x(o, 1.0)).sample(x(o, 1.0)));
    keep(plan_joints(&[st, st], [x(o, 1.0), x(o, 1.0)], &[l, l], o.one_in(2)).map(|p| p[0]));
    if let Ok(mut g) = Online::new([l, l], [x(o, 1.0), x(o, 1.0)], o.one_in(2), x(o, 1e-2)) {
        keep(g.retarget([x(o, 3.0), x(o, 3.0)]));
        keep(g.advance());
        keep(g.elapsed());
        keep((
            g.state(),
            g.reference(),
            g.duration(),
            g.done(),
            g.profiles()[1],
        ));
    }
    let w = |o: &mut Opaque| Waypoint {
        time: x(o, 3.0),
        target: [x(o, 2.0), x(o, 2.0)],
    };
    let points = [w(o), w(o), w(o), w(o), w(o), w(o), w(o), w(o)];
    let space = if o.one_in(2) {
        PointSpace::Joint {
            limits: [l, l],
            synchronised: o.one_in(2),
        }
    } else {
        PointSpace::Task {
            limits: l,
            joint_velocity: [x(o, 10.0), x(o, 10.0)],
            elbow,
            margin: x(o, 0.1),
        }
    };
    let list = black_box(PointsConfig {
        start: [x(o, 2.0), x(o, 2.0)],
        space,
        points,
        count: o.u32() as usize % (MAX_POINTS + 2),
    });
    if let Ok(p) = Points::new(&list, &arm) {
        let i = o.u32() as usize % (MAX_POINTS + 2);
        keep((p.joint(x(o, 10.0)), p.leg(i, x(o, 3.0)), p.at_rest()));
        keep((
            p.legs(),
            p.leg_start(i),
            p.leg_duration(i),
            p.active(x(o, 5.0)),
        ));
    }
    let all = [all[0], all[1], all[2], ReferenceConfig::Points(list)];
    let cfg = o.pick(all);
    keep(cfg.map(|v| v));
    let f32_cfg = black_box(ReferenceConfig::Circle(CircleParams::SEED));
    keep(f32_cfg.map(s));
    if let Ok(r) = Reference::new(&cfg, &arm) {
        keep(r.joint(x(o, 100.0)));
    }
}

/// The telemetry recorder on a small queue, with an opaque decimation (0 included).
fn telemetry_step(o: &mut Opaque) {
    let mut q: TelemetryQueue<4> = TelemetryQueue::new();
    let (p, mut c) = q.split();
    let mut rec = Recorder::new(p, o.u32() % 4);
    let m = measurement(o, 0.0);
    let cmd = black_box(firmware_core::cascade::Command::default());
    for _ in 0..(o.u32() % 8) {
        keep(rec.record(&m, &cmd));
        if o.one_in(2) {
            keep(c.dequeue().map(|s| s.tick));
        }
    }
    keep(rec.dropped());
}

/// The design rules: configuration, joint quantities, gain overrides.
fn design_step(o: &mut Opaque) {
    let d = design(o);
    keep(d.arm_with_rotors());
    keep(d.joint_inertia());
    keep(
        d.config()
            .map(|c| c.drives[0].tick_period)
            .map_err(SetupError::from),
    );
    let j = black_box(JointDesign::SPEC_DEFAULT);
    keep((j.top_speed(), j.current_trip(), j.hardware_trip()));
    keep(j.faults(o.near(50e-6, 1e-5), o.near(1.0, 0.5)));
    let mut g = black_box(LoopGains::default());
    let l = o.pick([Loop::Current, Loop::Velocity, Loop::Position]);
    *g.get_mut(l) = o.maybe(|o| IdealGains {
        kp: o.f32(5.0),
        ti: o.maybe(|o| o.f32(1.0)),
        td: o.f32(1.0),
        setpoint_weight: o.maybe(|o| o.f32(1.0)),
    });
    keep(g.get(o.pick([Loop::Current, Loop::Velocity, Loop::Position])));
    keep(static_model(&lugre_params(o)));
    let motor = black_box(MotorParams::SPEC_DEFAULT);
    keep(CascadeConfig::tuned(
        &motor,
        &Tuning::spec_default(&motor),
        o.near(50e-6, 1e-5),
        fault_config(o),
    ));
}

/// The small helpers: codes, names, state-machine table, math, motor, friction curves.
fn small_step(o: &mut Opaque) {
    let f = o.fault();
    keep((f.code(), f.name(), f.reaction(), f.reaction_elsewhere()));
    keep(f.reaction().name());
    keep(o.pick([
        Reaction::QuickStopHold,
        Reaction::QuickStopBrake,
        Reaction::Brake,
        Reaction::Off,
    ]));
    keep(Fault::from_code(o.u8()));
    let s = o.pick(DriveState::ALL);
    let c = o.control();
    keep((s.after(c), s.drives(), s.code(), s.name(), c.code()));
    keep(DriveState::from_code(o.u8()));
    keep(Control::from_code(o.u8()));
    let b = o.pick([Bridge::Off, Bridge::Switching, Bridge::Brake]);
    keep((b.code(), b.name(), Bridge::from_code(o.u8())));
    keep((o.mode().code(), Mode::from_code(o.u8())));
    let j = o.joint();
    let mut per = [o.u32(), o.u32()];
    *j.of_mut(&mut per) = o.u32();
    keep((
        j.index(),
        j.other(),
        *j.of(&per),
        Joint::from_index(o.u32() as usize),
    ));
    let kind = o.pick([
        ErrorKind::NonFinite,
        ErrorKind::NonPositive,
        ErrorKind::Negative,
        ErrorKind::OutOfRange,
        ErrorKind::InvertedRange,
    ]);
    keep(kind.requirement());
    keep(
        ConfigError::new(kind, "field")
            .within("scope")
            .within("outer"),
    );

    let (x, y) = (o.f32(100.0), o.f32(100.0));
    keep(math::clamp(x, y, o.f32(100.0)));
    keep((math::abs(x), math::sqrt(x), math::atan2(y, x), math::exp(x)));
    keep((math::expm1(x), math::one_minus_exp_neg(x), math::powf(x, y)));
    keep((math::tanh(x), math::signum0(x), math::sin_cos(x)));
    keep((ulp(x), resolved_angle(x)));
    keep(
        Gains::Parallel {
            kp: x,
            ki: y,
            kd: x,
        }
        .parallel(),
    );
    keep(
        Gains::Ideal {
            kp: x,
            ti: o.option(y),
            td: x,
        }
        .parallel(),
    );

    let m = black_box(MotorParams::SPEC_DEFAULT);
    keep(m.validate());
    keep((m.joint_torque_constant(), m.current_for_torque(x)));
    keep((m.torque_for_current(x), m.back_emf(x), m.motor_speed(x)));
    keep((m.reflected_inertia(), m.electrical_time_constant()));
    keep((m.mechanical_time_constant(), m.no_load_speed(x)));

    let p = lugre_params(o);
    keep(p.validate());
    keep((p.passivity_margin(), p.is_passive(), p.max_deflection()));
    let curve: Stribeck = p.curve;
    keep(curve.validate());
    keep((curve.g(x), curve.g_at_ratio(y), curve.steady_state(x, y)));
    let sf = static_friction(o);
    keep(sf.validate());
    keep(sf.force(x));
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    /// A host run: the harness reaches the operating, faulted and served states.
    #[test]
    fn reaches_the_interesting_states() {
        let mut h = Harness::new(1);
        for _ in 0..3000 {
            h.step();
        }
        let c = h.counts;
        std::println!("{c:?}");
        assert!(
            c.operating > c.ticks / 4,
            "operating a good part of the time"
        );
        assert!(c.faulted > 0 && c.served > 0 && c.answers > 0 && c.built > 1);
        assert!(c.identifying > 0, "a motor identification ran");
    }
}
