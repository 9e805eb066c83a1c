//! The hot functions of firmware-core behind one call each, with numbered input cases, so that
//! the emulated instruction count (`boards/qemu-m4f --bin cycles` + `tools/cycle-count`) and the
//! DWT cycle counter on hardware (`boards/stm32g474 --features bench`) measure the same calls:
//!
//! | case | inputs |
//! |---|---|
//! | 0 | at rest: zero speed, zero error |
//! | 1 | sliding: 0.5 rad/s with a tracking error |
//! | 2 | saturated: a far setpoint, loops at their limits |
//! | 3 | faulted: 100 A measured (the fault path) |
//!
//! The arm task's reference ([`Bench::arm_reference`]) has cases of its own: the default
//! scenario's circle sampled at [`REFERENCE_TICKS`] (20 kHz ticks since the motion started).
//! The whole two-axis stack tick ([`stack::StackBench`], one per structure) is counted tick by
//! tick through the loop schedule.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use firmware_core::arm::Arm;
use firmware_core::arm::computed_torque::{ComputedTorque, JointReference};
use firmware_core::cascade::{Cascade, CascadeConfig, Command, Measurement, Mode, Setpoint};
use firmware_core::cogging::{CoggingCalibration, CoggingTable};
use firmware_core::dob::DobConfig;
use firmware_core::fault::{FaultInputs, FaultMonitor};
use firmware_core::filter::FilterConfig;
use firmware_core::friction::compensation::CompensationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
use firmware_core::motor_id::{MotorId, MotorIdConfig, MotorIdInputs, MotorIdState, Phase};
use firmware_core::thermal::{ThermalConfig, WindingTemperature};
use firmware_core::trajectory::online::plan_joints;
use firmware_core::trajectory::points::{MAX_POINTS, PointSpace, PointsConfig, Waypoint};
use firmware_core::trajectory::scurve::{Limits, MotionState, Profile};
use firmware_core::trajectory::{CircleParams, ReferenceConfig, TickReference};
use nalgebra::Vector2;

pub mod exact_joint;
pub mod stack;

use exact_joint::{ExactJoint, ExactJointState};

/// Names of the input cases, by number.
pub const CASES: [&str; 4] = ["rest", "sliding", "saturated", "faulted"];

/// Control tick of the reference cases, s.
pub const REFERENCE_TICK: f32 = 50e-6;
/// The reference cases: ticks since the motion started (0.5 s: on the ramp-in; 10 s; one day;
/// 1e6 s), by number.
pub const REFERENCE_TICKS: [u64; 4] = [10_000, 200_000, 1_728_000_000, 20_000_000_000];
/// Names of the reference cases.
pub const REFERENCE_CASES: [&str; 4] = ["ramp", "10s", "86400s", "1e6s"];

/// Every object a hot function needs, built once. In declaration order (`repr(C)`): the small
/// hot objects first, so that each is within a VLDR's ±1020-byte offset of the bench's base
/// (left to the compiler, the kilobyte tables went first and the current loop counted 14
/// instructions of address arithmetic more).
#[repr(C)]
pub struct Bench {
    axis: Cascade,
    winding: WindingTemperature,
    observer: LugreObserver,
    observer_state: ObserverState,
    monitor: FaultMonitor,
    ct: ComputedTorque<f32>,
    /// The axis as constructed (each cascade call starts from a copy of it).
    template: Cascade,
    /// The same axis with a notch and a low-pass on its velocity loop's output and a
    /// disturbance observer ([`Bench::filtered_tick`]), and its constructed state.
    filtered: Cascade,
    filtered_template: Cascade,
    /// The same axis in current mode (computed torque's drives: the current-reference chain
    /// and the observer on the current command), and its constructed state.
    filtered_current: Cascade,
    filtered_current_template: Cascade,
    cogging: CoggingTable<COGGING_BINS>,
    motor_id: MotorId,
    /// The identification one tick before: a settle tick, a step tick, a window's close (its
    /// row update), the end of the Resistance state (the 4×4 solve).
    motor_states: [MotorIdState; 4],
    /// A whole short identification on an exact plant, one tick before the end of its Motion
    /// state, and that tick's measurement ([`Bench::motor_id_end`]).
    motor_end: (MotorId, MotorIdState, MotorIdInputs),
    /// The default circle, and a points list (its profiles some 1.3 kB: after the small
    /// objects).
    reference: TickReference,
    points: TickReference,
    /// The anticogging calibration's accumulator (the stack's 512 bins over 16384 counts, 4 KiB),
    /// last: only [`Bench::cogging_record`] reads it.
    calibration: CoggingCalibration<COGGING_BINS>,
    /// Accumulates every result so that no call is optimised away.
    pub sink: f32,
}

/// The measurement and setpoint of a case.
pub fn measurement(case: u32) -> (Measurement, Setpoint) {
    let m = |w: f32, i: f32| Measurement {
        position: 0.1,
        velocity: Some(w),
        current: i,
        bus_voltage: 48.0,
    };
    match case {
        0 => (
            m(0.0, 0.0),
            Setpoint {
                position: 0.1,
                ..Setpoint::default()
            },
        ),
        1 => (
            m(0.5, 4.0),
            Setpoint {
                position: 0.12,
                velocity: 0.5,
                torque: 10.0,
                current: 0.0,
                current_feedforward: 0.0,
            },
        ),
        2 => (
            m(0.0, 0.0),
            Setpoint {
                position: 0.5,
                velocity: 5.0,
                torque: 100.0,
                current: 0.0,
                current_feedforward: 0.0,
            },
        ),
        _ => (
            m(0.0, 100.0),
            Setpoint {
                position: 0.1,
                ..Setpoint::default()
            },
        ),
    }
}

impl Bench {
    /// Build every object: the SPEC-default axis with LuGre compensation in position mode, the
    /// observer at the 5 kHz velocity rate, computed torque on the paper arm, the fault
    /// monitor. `Err(n)` names the step that failed.
    pub fn new() -> Result<Self, u32> {
        let mut cfg = CascadeConfig::spec_default();
        let params = LugreParams::stiff_joint(cfg.motor.reflected_inertia());
        cfg.friction = CompensationConfig::lugre(params, 10.0);
        let mut axis = Cascade::new(&cfg).map_err(|_| 1u32)?;
        axis.set_mode(Mode::Position).map_err(|_| 2u32)?;
        let filtered_cfg = CascadeConfig {
            filters: [
                Some(FilterConfig::Notch {
                    frequency: 300.0,
                    width: 100.0,
                    depth: 20.0,
                }),
                Some(FilterConfig::LowPass {
                    frequency: 1000.0,
                    q: core::f32::consts::FRAC_1_SQRT_2,
                }),
            ],
            current_filters: [
                Some(FilterConfig::Notch {
                    frequency: 800.0,
                    width: 300.0,
                    depth: 20.0,
                }),
                Some(FilterConfig::LowPass {
                    frequency: 4000.0,
                    q: core::f32::consts::FRAC_1_SQRT_2,
                }),
            ],
            disturbance_observer: Some(DobConfig {
                inertia: cfg.motor.reflected_inertia(),
                bandwidth: 1000.0,
                limit: 100.0,
            }),
            ..cfg
        };
        let mut filtered = Cascade::new(&filtered_cfg).map_err(|_| 11u32)?;
        let mut filtered_current = filtered;
        filtered.set_mode(Mode::Position).map_err(|_| 12u32)?;
        filtered_current
            .set_mode(Mode::Current)
            .map_err(|_| 13u32)?;
        let observer = LugreObserver::new(
            &ObserverConfig {
                params,
                gain: 10.0,
                scheme: Default::default(),
            },
            2e-4,
        )
        .map_err(|_| 3u32)?;
        let ct =
            ComputedTorque::new(Arm::<f32>::paper(), [987.0; 2], [62.8; 2]).map_err(|_| 4u32)?;
        let monitor = FaultMonitor::new(&cfg.faults).map_err(|_| 5u32)?;
        let circle = ReferenceConfig::Circle(CircleParams::SEED);
        let reference =
            TickReference::new(&circle, &Arm::paper(), REFERENCE_TICK).map_err(|_| 6u32)?;
        let winding = WindingTemperature::new(&THERMAL, cfg.motor.resistance, 20, cfg.tick_period)
            .map_err(|_| 7u32)?;
        let mut amps = [0.0f32; COGGING_BINS];
        for (k, a) in amps.iter_mut().enumerate() {
            // a saw of 43 bins (the values do not change the lookup's path)
            *a = ((k % 43) as f32 - 21.0) / 21.0;
        }
        let cogging = CoggingTable::new(amps, 16384).map_err(|_| 8u32)?;
        let (motor_id, motor_states) = motor_id_cases().ok_or(9u32)?;
        let motor_end = motor_id_end_case().ok_or(10u32)?;
        let calibration = CoggingCalibration::new(16384).map_err(|_| 11u32)?;
        let points =
            TickReference::new(&points_list(), &Arm::paper(), REFERENCE_TICK).map_err(|_| 12u32)?;
        Ok(Self {
            template: axis,
            axis,
            filtered_template: filtered,
            filtered,
            filtered_current_template: filtered_current,
            filtered_current,
            observer,
            observer_state: ObserverState::default(),
            ct,
            monitor,
            reference,
            points,
            winding,
            cogging,
            motor_id,
            motor_states,
            motor_end,
            calibration,
            sink: 0.0,
        })
    }

    /// Restore the axis to its constructed state (measured separately, to subtract).
    #[inline(always)]
    pub fn reset_axis(&mut self) {
        self.axis = self.template;
    }

    /// One `Cascade::tick`: the first tick after a reset runs all three loops (the worst case),
    /// the next ones the current loop only.
    #[inline(always)]
    pub fn cascade_tick(&mut self, case: u32) {
        let (m, sp) = measurement(case);
        let c: Command = self.axis.tick(&m, &sp);
        self.sink += c.duty;
    }

    /// Restore the filtered axis to its constructed state (measured separately, to subtract).
    #[inline(always)]
    pub fn reset_filtered(&mut self) {
        self.filtered = self.filtered_template;
        self.filtered_current = self.filtered_current_template;
    }

    /// One `Cascade::tick` of the axis with two velocity-output filters, two current-reference
    /// filters and the disturbance observer: after [`Bench::reset_filtered`] all three loops
    /// run.
    #[inline(always)]
    pub fn filtered_tick(&mut self, case: u32) {
        let (m, sp) = measurement(case);
        let c: Command = self.filtered.tick(&m, &sp);
        self.sink += c.duty;
    }

    /// One `Cascade::tick` of the same axis in current mode (a computed-torque drive: the
    /// current-reference chain every tick, the observer on the current command at the
    /// velocity rate; after [`Bench::reset_filtered`] the observer's update runs).
    #[inline(always)]
    pub fn filtered_current_tick(&mut self, case: u32) {
        let (m, sp) = measurement(case);
        let c: Command = self.filtered_current.tick(&m, &sp);
        self.sink += c.duty;
    }

    /// The current loop alone (PI, feedforward, bus limit, duty), as an ADC interrupt runs it.
    #[inline(always)]
    pub fn current_loop(&mut self, case: u32) {
        let (m, _) = measurement(case);
        self.sink += self.axis.current_loop(&m, m.velocity.unwrap_or(0.0));
    }

    /// One LuGre observer update (the compensation's step).
    #[inline(always)]
    pub fn lugre_observer(&mut self, case: u32) {
        let (v, e) = match case {
            0 => (0.0, 0.0),
            1 => (0.5, -1e-4),
            2 => (5.0, -0.1),
            _ => (1e-4, 1e-5),
        };
        self.sink += self.observer.update(&mut self.observer_state, v, e).force;
    }

    /// One computed-torque evaluation (eq. 11) on the paper arm.
    #[inline(always)]
    pub fn computed_torque(&mut self, case: u32) {
        let k = case as f32;
        let r = JointReference {
            q: Vector2::new(-0.4, 1.1),
            qd: Vector2::new(0.2, -0.3),
            qdd: Vector2::new(0.5, 0.1),
        };
        let q = Vector2::new(-0.4 + 0.01 * k, 1.1);
        let tau = self
            .ct
            .torque(&q, &Vector2::new(0.21, -0.3), &r, &Vector2::new(0.3, 0.3));
        self.sink += tau.x + tau.y;
    }

    /// One fault-monitor check.
    #[inline(always)]
    pub fn fault_monitor(&mut self, case: u32) {
        let (m, _) = measurement(case);
        let x = FaultInputs {
            measurement_finite: true,
            setpoint_finite: true,
            current: m.current,
            velocity: m.velocity.unwrap_or(0.0),
            position: m.position,
            bus_voltage: m.bus_voltage,
            following_error: Some(0.01),
            driving: true,
        };
        self.sink += if self.monitor.check(&x).is_some() {
            1.0
        } else {
            0.0
        };
    }

    /// The arm task's reference: the default circle (IK, joint velocity and acceleration) at
    /// reference case `case`'s tick.
    #[inline(always)]
    pub fn arm_reference(&mut self, case: u32) {
        let k = REFERENCE_TICKS[(case & 3) as usize];
        let r = self.reference.joint(k);
        self.sink += r.q.x + r.qd.y + r.qdd.x;
    }

    /// The winding-temperature estimator as an axis runs it each tick: case 0 takes the
    /// tick's current in (most ticks), the others also update the estimate and read the
    /// derating and the trip (one tick of the position period).
    #[inline(always)]
    pub fn winding_temperature(&mut self, case: u32) {
        let (m, _) = measurement(case);
        self.winding.accumulate(m.current);
        self.winding.tick(case != 0);
        self.sink += self.winding.limit_scale();
        if self.winding.over_maximum() {
            self.sink += 1.0;
        }
    }

    /// The anticogging feedforward's lookup (the stack's 512 bins over 16384 counts) at a count of the
    /// case's.
    #[inline(always)]
    pub fn cogging_lookup(&mut self, case: u32) {
        let count = [0u32, 5_000, 16_383, 70_000][(case & 3) as usize];
        self.sink += self.cogging.current_at(count);
    }

    /// One sample of the anticogging calibration ([`CoggingCalibration::record`], per tick
    /// while a board calibrates) at a count of the case's (as `cogging_lookup`: 70000 is past
    /// the revolution) with a current of 0.5 A.
    #[inline(always)]
    pub fn cogging_record(&mut self, case: u32) {
        let count = [0u32, 5_000, 16_383, 70_000][(case & 3) as usize];
        self.calibration.record(count, 0.5);
    }

    /// One motor-identification tick ([`MotorId::step`]) from the case's state (copied in:
    /// the count includes the copy): 0 a settle tick, 1 a current-step tick, 2 the tick that
    /// closes a window (its least-squares row), 3 the last tick of the Resistance state (the
    /// 4×4 Cholesky solve), the worst.
    #[inline(always)]
    pub fn motor_id_step(&mut self, case: u32) {
        let mut st = self.motor_states[(case & 3) as usize];
        let c = self
            .motor_id
            .step(&mut st, &motor_input(MOTOR_ID_AT[(case & 3) as usize]));
        self.sink += c.setpoint.current + c.setpoint.velocity;
    }

    /// The last tick of the Motion state ([`MotorId::step`] from a copied state): its three
    /// window rows, the back-EMF 2×2 and the mechanical 4×4 solves and the friction from the
    /// runs, the identification's costliest tick (`case` unused).
    #[inline(always)]
    pub fn motor_id_end(&mut self, case: u32) {
        let (id, mut st, x) = self.motor_end;
        let c = id.step(&mut st, &x);
        self.sink += c.setpoint.position + case as f32;
    }

    /// The trajectory generator: 0 a plan from rest over 1 rad (a cruise: no bisection), 1 a
    /// plan from a moving, braking start to a near target (the braking family's bisection), 2
    /// both joints synchronised from moving starts (two plans and the duration's bisection: a
    /// re-target of [`Online`]), 3 a points list's reference mid-leg
    /// ([`TickReference::joint`], as the arm task samples it), 4 a plan from an accelerating
    /// start to a near target (the peak's bisection), 5 both joints synchronised, the slower
    /// one from rest, the faster from the braking start of case 1 (its stretch searches the
    /// band of peaks: the costliest re-target).
    #[inline(always)]
    pub fn trajectory(&mut self, case: u32) {
        let l = &PLAN_LIMITS;
        let plan = |c: usize| {
            let (st, target) = PLAN_CASES[c];
            Profile::plan(&st, target, &l[0]).map_or(0.0, |p| p.duration())
        };
        let sync = |starts: &[MotionState<f32>; 2], targets: [f32; 2]| {
            plan_joints(starts, targets, l, true).map_or(0.0, |p| p[0].duration() + p[1].duration())
        };
        self.sink += match case {
            0 => plan(0),
            1 => plan(1),
            2 => sync(&SYNC_STARTS, SYNC_TARGETS),
            4 => plan(2),
            5 => sync(
                &[MotionState::rest(0.0), PLAN_CASES[1].0],
                [2.0, PLAN_CASES[1].1],
            ),
            _ => {
                let r = self.points.joint(POINTS_TICK);
                r.q.x + r.qd.y + r.qdd.x
            }
        };
    }

    /// Nothing but the sink: the call overhead a counter subtracts.
    #[inline(always)]
    pub fn empty(&mut self, case: u32) {
        self.sink += case as f32;
    }
}

/// The planner cases' limits (shoulder, elbow): rad/s, rad/s², rad/s³.
const PLAN_LIMITS: [Limits<f32>; 2] = [
    Limits {
        velocity: 1.2,
        acceleration: 4.0,
        jerk: 40.0,
    },
    Limits {
        velocity: 2.0,
        acceleration: 8.0,
        jerk: 100.0,
    },
];

/// [`Bench::trajectory`]'s cases 0, 1 and 4: a start and a target.
const PLAN_CASES: [(MotionState<f32>, f32); 3] = [
    (
        MotionState {
            position: 0.0,
            velocity: 0.0,
            acceleration: 0.0,
        },
        1.0,
    ),
    (
        MotionState {
            position: 0.0,
            velocity: 0.8,
            acceleration: -2.0,
        },
        0.1,
    ),
    (
        MotionState {
            position: 0.0,
            velocity: 0.3,
            acceleration: 3.8,
        },
        0.4,
    ),
];

/// Case 2: both joints moving.
const SYNC_STARTS: [MotionState<f32>; 2] = [
    MotionState {
        position: 0.0,
        velocity: 0.5,
        acceleration: 1.0,
    },
    MotionState {
        position: 0.2,
        velocity: -0.3,
        acceleration: 0.5,
    },
];
const SYNC_TARGETS: [f32; 2] = [1.0, -0.4];

/// Case 3's tick: 0.5 s, in the list's first leg.
const POINTS_TICK: u64 = 10_000;

/// A joint-space list of two points, synchronised ([`Bench::trajectory`] case 3).
fn points_list() -> ReferenceConfig<f32> {
    let mut points = [Waypoint {
        time: 0.0,
        target: [0.0; 2],
    }; MAX_POINTS];
    points[0] = Waypoint {
        time: 0.2,
        target: [0.8, 1.2],
    };
    points[1] = Waypoint {
        time: 0.8,
        target: [-0.3, 0.2],
    };
    ReferenceConfig::Points(PointsConfig {
        start: [0.0, 0.5],
        space: PointSpace::Joint {
            limits: PLAN_LIMITS,
            synchronised: true,
        },
        points,
        count: 2,
    })
}

/// The tick of each motor-identification case ([`Bench::motor_id_step`]).
const MOTOR_ID_AT: [u32; 4] = [5, 35, 59, 99];

/// A synthetic measurement at tick `k`: saw waves of unrelated periods (the fit is not
/// singular; the values do not change the step's path).
fn motor_input(k: u32) -> MotorIdInputs {
    let saw = |n: u32| (k % n) as f32 - 0.5 * (n - 1) as f32;
    MotorIdInputs {
        position: 1e-3 * saw(11),
        velocity: 1e-2 * saw(13),
        current: saw(7),
        voltage: 0.6 * saw(7) + 0.1 * saw(5),
        gravity: 0.0,
        temperature: None,
    }
}

/// The counted identification (the SPEC motor on a 1 kg m^2 joint, a short sequence: 20
/// settle ticks, two pairs of 20-tick steps) and its states one tick before each case.
fn motor_id_cases() -> Option<(MotorId, [MotorIdState; 4])> {
    let cfg = MotorIdConfig {
        settle_time: 1e-3,
        step_time: 1e-3,
        step_pairs: 2,
        ..MotorIdConfig::spec_default(1.0)
    };
    let id = MotorId::new(&cfg).ok()?;
    let mut st = id.start();
    let mut states = [st; 4];
    for k in 0..MOTOR_ID_AT[3] {
        if let Some(n) = MOTOR_ID_AT.iter().position(|&a| a == k) {
            states[n] = st;
        }
        id.step(&mut st, &motor_input(k));
    }
    states[3] = st;
    (st.phase() == Phase::Resistance).then_some((id, states))
}

/// A short identification (the SPEC motor, 1 kg m^2 nominal, 20 settle ticks, two pairs of
/// 20-tick steps, runs of 30 ms at 0.3 and 0.8 rad/s, 2 ms windows) on an exact plant: the
/// armature stepped by its zero-order-hold factor, a 1.2 kg m^2 joint under 5 N m of
/// gravity, 0.3 N m Coulomb and 0.5 N m s/rad, a PI current loop, P velocity and PD position
/// loops. The state one tick before the Motion state ends, with an estimate to come (checked:
/// the tick after it is `Done`), and that tick's measurement.
fn motor_id_end_case() -> Option<(MotorId, MotorIdState, MotorIdInputs)> {
    let cfg = MotorIdConfig {
        settle_time: 1e-3,
        step_time: 1e-3,
        step_pairs: 2,
        run_time: 0.03,
        transient_time: 2e-3,
        run_margin: 2e-3,
        mechanical_window: 40,
        ..MotorIdConfig::spec_default(1.0)
    };
    let id = MotorId::new(&cfg).ok()?;
    let joint = ExactJoint {
        resistance: 0.6,
        inductance: 1.4e-3,
        back_emf_constant: 0.056,
        torque_constant: 0.056,
        gear_ratio: 100.0,
        inertia: 1.2,
        viscous: 0.5,
        coulomb: 0.3,
        gravity: (5.0, 0.0, 0.0),
    };
    let h = cfg.tick_period;
    let nkt0 = cfg.nominal.joint_torque_constant();
    let mut st = id.start();
    let mut x = ExactJointState::default();
    let last = id.total_ticks();
    for k in 0..=last {
        let m = joint.step(&mut x, h);
        if k == last - 1 {
            let mut probe = st;
            id.step(&mut probe, &m);
            return (probe.phase() == Phase::Done).then_some((id, st, m));
        }
        let c = id.step(&mut st, &m);
        joint.control(&mut x, &c, nkt0, h);
    }
    None
}

/// Bins of the counted cogging table.
const COGGING_BINS: usize = firmware_core::cogging::STACK_BINS;

/// The counted winding model: a 20 A-class motor's winding (2 K/W, 50 J/K) protected at
/// 80 °C / 110 °C.
const THERMAL: ThermalConfig = ThermalConfig {
    thermal_resistance: 2.0,
    heat_capacity: 50.0,
    ambient: 25.0,
    reference_temperature: 20.0,
    alpha: 0.00393,
    warning: 80.0,
    maximum: 110.0,
    derated_fraction: 0.3,
};

/// RAM of one axis' state (the `Cascade`: validated coefficients and loop states), bytes.
pub const AXIS_BYTES: usize = core::mem::size_of::<Cascade>();

#[cfg(test)]
mod tests {
    /// Every counted case builds: the identification's states (the end-of-Motion one with its
    /// estimate to come, as `motor_id_end_case` checks) and the rest of the bench.
    #[test]
    fn the_bench_builds() {
        assert!(super::motor_id_end_case().is_some());
        assert!(super::Bench::new().is_ok());
    }
}
