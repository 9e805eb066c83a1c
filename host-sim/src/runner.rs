//! The closed loop of the whole arm: two firmware-core drives (encoder decoding, cascade) at the
//! control tick, the arm-level trajectory and computed-torque work at the position rate, the
//! [`ArmPlant`] and the [`Sensors`] between them, with the one-tick computation delay of a real
//! drive (the duty computed from tick k's samples drives tick k+1).

#![allow(clippy::needless_range_loop)] // per-joint arrays side by side read best by index

use firmware_core::arm::Arm;
use firmware_core::arm::computed_torque::{ComputedTorque, JointReference};
use firmware_core::arm::kinematics::Elbow;
use firmware_core::cascade::{
    Cascade, CascadeConfig, Command, Measurement, Mode, Setpoint, Tuning,
};
use firmware_core::estimate::{Encoder, EncoderConfig};
use firmware_core::fault::{Fault, FaultConfig};
use firmware_core::friction::StaticFriction;
use firmware_core::friction::compensation::CompensationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
use firmware_core::motor::MotorParams;
use firmware_core::pid::{AntiWindup, Gains};
use firmware_core::trajectory::{Circle, CircleParams, MinimumJerk, Step};
use nalgebra::Vector2;

use crate::plant::arm_plant::{ArmPlant, JointPlant};
use crate::scenario::{
    ArmModel, CompensationKind, ElbowArg, FaultInjection, FrictionSet, LoopKind, Scenario,
    Structure, Trajectory,
};
use crate::sensors::Sensors;

/// One recorded row of the trace.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceRow {
    /// Time, s.
    pub t: f64,
    /// Per joint: reference angle, rad.
    pub q_d: [f64; 2],
    /// Per joint: true angle, rad.
    pub q: [f64; 2],
    /// Per joint: true speed, rad/s.
    pub qd: [f64; 2],
    /// Per joint: true current, A.
    pub i: [f64; 2],
    /// Per joint: duty.
    pub duty: [f64; 2],
    /// Per joint: motor torque N Kt i, N m.
    pub tau: [f64; 2],
    /// Per joint: true friction torque, N m.
    pub friction: [f64; 2],
    /// Per joint: the firmware's friction estimate, N m.
    pub friction_estimate: [f64; 2],
    /// End effector reference, m.
    pub p_d: [f64; 2],
    /// End effector actual, m.
    pub p: [f64; 2],
    /// Per joint, what the drive measured: encoder angle (rad), PLL speed (rad/s), ADC
    /// current (A). Not part of trace.csv.
    pub measured: [[f64; 3]; 2],
}

/// A reference signal on one loop of one joint (A, rad/s, or rad from the start position), the
/// other joint holding its position: the experiments of `servo-sim tune` and `identify`.
pub struct Excitation {
    /// Joint index.
    pub joint: usize,
    /// The loop the signal drives.
    pub loop_kind: LoopKind,
    /// The reference at time t (s).
    pub signal: Box<dyn Fn(f64) -> f64>,
}

/// A step on one loop of one joint, the other joint holding its position: the experiment
/// `servo-sim tune` optimises.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepExperiment {
    /// Joint index.
    pub joint: usize,
    /// The loop whose reference steps.
    pub loop_kind: LoopKind,
    /// Step size: A, rad/s or rad.
    pub size: f64,
    /// Time of the step, s.
    pub at: f64,
}

/// A fault as observed by a drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultEvent {
    /// Joint index.
    pub joint: usize,
    /// The fault.
    pub fault: Fault,
    /// Time the drive latched it, s.
    pub t: f64,
    /// Duty that drive applied in the tick that latched it.
    pub duty: f64,
}

/// Run metrics.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Metrics {
    /// RMS end-effector error, mm.
    pub rms_task_error_mm: f64,
    /// Max end-effector error, mm.
    pub max_task_error_mm: f64,
    /// Per joint RMS angle error, rad.
    pub rms_joint_error_rad: [f64; 2],
    /// Per joint peak |current|, A.
    pub peak_current_a: [f64; 2],
    /// Faults, in order.
    pub faults: Vec<FaultEvent>,
    /// Simulated time, s.
    pub sim_seconds: f64,
    /// Ticks simulated.
    pub ticks: u64,
}

enum Reference<T: nalgebra::Scalar> {
    Circle(Circle<T>),
    Step(Step<T>),
    MinJerk(MinimumJerk<T>),
}

impl<T: firmware_core::arm::ArmScalar> Reference<T> {
    fn joint(&self, t: T) -> JointReference<T> {
        match self {
            Self::Circle(c) => c.joint(t),
            Self::Step(s) => s.sample(t),
            Self::MinJerk(m) => m.sample(t),
        }
    }

    /// The scenario's trajectory on `arm`, in scalar `T`.
    fn new(tr: &Trajectory, arm: &Arm<T>) -> Result<Self, String> {
        let c = |x: f64| nalgebra::convert::<f64, T>(x);
        let v = |a: [f64; 2]| Vector2::new(c(a[0]), c(a[1]));
        Ok(match *tr {
            Trajectory::Circle {
                centre,
                radius,
                period,
                start_phase,
                ramp_time,
                elbow,
            } => {
                let params = CircleParams {
                    centre: centre.map(c),
                    radius: c(radius),
                    period: c(period),
                    start_phase: c(start_phase),
                    ramp_time: c(ramp_time),
                    elbow: match elbow {
                        ElbowArg::Positive => Elbow::Positive,
                        ElbowArg::Negative => Elbow::Negative,
                    },
                    margin: c(0.02),
                };
                Self::Circle(Circle::new(arm, &params).map_err(|e| {
                    format!(
                        "trajectory.{}: {e} (the circle must stay 2 cm inside the workspace)",
                        e.field
                    )
                })?)
            }
            Trajectory::Step { from, to, at } => Self::Step(Step {
                from: v(from),
                to: v(to),
                at: c(at),
            }),
            Trajectory::MinJerk {
                from,
                to,
                start,
                duration,
            } => Self::MinJerk(
                MinimumJerk::new(v(from), v(to), c(start), c(duration))
                    .map_err(|e| format!("trajectory.{}: {e}", e.field))?,
            ),
        })
    }
}

/// The friction set as LuGre parameters (joint inertia for the `stiff` damping: the arm's
/// largest D_jj plus the reflected rotor inertia).
pub fn friction_params(set: FrictionSet, inertia: f32) -> Option<LugreParams> {
    match set {
        FrictionSet::None => None,
        FrictionSet::Paper => Some(LugreParams::PAPER_JOINT),
        FrictionSet::Stiff => Some(LugreParams::stiff_joint(inertia)),
    }
}

/// Everything one simulation needs.
pub struct Runner {
    scenario: Scenario,
    plant: ArmPlant,
    sensors: Sensors,
    drives: [Cascade; 2],
    encoders: [Encoder; 2],
    reference: Reference<f32>,
    truth: Reference<f64>,
    samples: u64,
    ct: ComputedTorque<f32>,
    observers: [Option<LugreObserver>; 2],
    observer_state: [ObserverState; 2],
    static_model: [Option<StaticFriction>; 2],
    motor: MotorParams,
    duty: [f32; 2],
    bus: f64,
    tick: u64,
    h: f64,
    setpoints: [Setpoint; 2],
    reference_now: JointReference<f32>,
    friction_estimate: [f32; 2],
    pending: Vec<FaultInjection>,
    metrics: Metrics,
    err_sq: f64,
    joint_err_sq: [f64; 2],
    latched: [bool; 2],
    /// Whether each H-bridge is switching (false: all gates off, the motor coasts).
    bridge_on: [bool; 2],
    /// Joint angles at start: the encoders count from zero there (homing supplies the offset on
    /// hardware).
    origin: [f32; 2],
    experiment: Option<Excitation>,
    last_measured: [[f64; 3]; 2],
    configs: [CascadeConfig; 2],
    truth_friction: [Option<LugreParams>; 2],
}

impl Runner {
    /// Build the plant, sensors and firmware for `scenario` (validated).
    pub fn new(scenario: &Scenario) -> Result<Self, String> {
        Self::build(scenario, None)
    }

    /// As [`Runner::new`], but instead of the scenario's trajectory run a step on one loop of
    /// one joint (cascade structure) while the other joint holds its starting position.
    pub fn with_step(scenario: &Scenario, step: StepExperiment) -> Result<Self, String> {
        if !step.size.is_finite() || !step.at.is_finite() {
            return Err(format!(
                "step experiment: size {} at {}",
                step.size, step.at
            ));
        }
        let StepExperiment {
            joint,
            loop_kind,
            size,
            at,
        } = step;
        Self::with_excitation(
            scenario,
            Excitation {
                joint,
                loop_kind,
                signal: Box::new(move |t| if t >= at { size } else { 0.0 }),
            },
        )
    }

    /// As [`Runner::new`], but drive one loop of one joint with `e.signal(t)` (cascade
    /// structure; evaluated at the position rate) while the other joint holds its position.
    pub fn with_excitation(scenario: &Scenario, e: Excitation) -> Result<Self, String> {
        if e.joint > 1 {
            return Err(format!("excitation: joint {} must be 0 or 1", e.joint));
        }
        let mut sc = scenario.clone();
        sc.control.structure = Structure::Cascade;
        Self::build(&sc, Some(e))
    }

    fn build(scenario: &Scenario, experiment: Option<Excitation>) -> Result<Self, String> {
        scenario.validate()?;
        let sc = scenario;
        let m = &sc.motor;
        let motor = MotorParams {
            resistance: m.resistance as f32,
            inductance: m.inductance as f32,
            torque_constant: m.torque_constant as f32,
            back_emf_constant: m.back_emf_constant as f32,
            rotor_inertia: m.rotor_inertia as f32,
            viscous_friction: m.viscous_friction as f32,
            gear_ratio: m.gear_ratio as f32,
        };
        motor
            .validate()
            .map_err(|e| format!("motor.{}: {e}", e.field))?;
        let arm64 = match sc.arm {
            ArmModel::Paper => Arm::<f64>::paper(),
            ArmModel::Physical {
                mass,
                length,
                com,
                inertia,
                gravity,
            } => Arm::from_physical(&firmware_core::arm::PhysicalParams {
                mass,
                length,
                com,
                inertia,
                gravity,
            })
            .map_err(|e| format!("arm.{}: {e}", e.field))?,
        };
        let reflected = f64::from(motor.reflected_inertia());
        let arm32 = Arm::<f32>::from_coefficients(
            arm64.coefficients().map(|x| x as f32),
            arm64.gravity_coefficients().map(|x| x as f32),
            arm64.lengths().map(|x| x as f32),
        )
        .and_then(|a| a.with_reflected_inertia([reflected as f32; 2]))
        .map_err(|e| format!("arm: {e}"))?;
        // inertia seen by each joint's velocity loop: the largest D_jj, rotor included
        let [p1, p2, _, p4] = arm64.coefficients();
        let inertia = [p1 + 2.0 * p2.abs() + reflected, p4 + reflected];
        let truth: [Option<LugreParams>; 2] =
            [0, 1].map(|j| friction_params(sc.friction.plant, inertia[j] as f32));
        let model_set = sc.friction.model.unwrap_or(match sc.friction.plant {
            FrictionSet::None => FrictionSet::Stiff,
            s => s,
        });
        let model: [Option<LugreParams>; 2] =
            [0, 1].map(
                |j| match sc.friction.identified.iter().find(|f| f.joint == j) {
                    Some(f) => Some(f.params()),
                    None => friction_params(model_set, inertia[j] as f32),
                },
            );
        let joints = [0, 1].map(|j| JointPlant {
            motor,
            friction: truth[j],
            cogging: m.cogging,
            thermal: m.thermal,
            hard_stop: None,
        });
        let h = sc.simulation.tick;
        let mut plant = ArmPlant::new(&arm64, &joints, h, sc.simulation.substeps)?;
        let sensors = Sensors::new(&sc.sensors, sc.simulation.seed)?;
        let c = &sc.control;
        let tau = std::f64::consts::TAU;
        let faults = FaultConfig {
            current_trip: (1.5 * m.current_limit) as f32,
            current_sustained: (0.9 * m.current_limit) as f32,
            sustained_ticks: (1.0 / h) as u32,
            following_error: 0.2,
            overspeed: (0.95 * m.bus_voltage / (m.back_emf_constant * m.gear_ratio)) as f32,
            bus_voltage: ((0.5 * m.bus_voltage) as f32, (1.25 * m.bus_voltage) as f32),
            position_limits: (-10.0, 10.0),
        };
        let mut drives = Vec::new();
        let mut configs = Vec::new();
        let mut observers = [None, None];
        let mut static_model = [None, None];
        for j in 0..2 {
            let tuning = Tuning {
                current_bandwidth: (tau * c.current_bandwidth_hz) as f32,
                velocity_bandwidth: (tau * c.velocity_bandwidth_hz) as f32,
                position_bandwidth: (tau * c.position_bandwidth_hz) as f32,
                joint_inertia: inertia[j] as f32,
                current_limit: m.current_limit as f32,
                velocity_limit: (0.8 * m.bus_voltage / (m.back_emf_constant * m.gear_ratio)) as f32,
                voltage_limit: m.bus_voltage as f32,
            };
            let mut cfg = CascadeConfig::tuned(&motor, &tuning, h as f32, faults);
            for g in sc.gains.iter().filter(|g| g.joint == j) {
                let pid = match g.loop_kind {
                    LoopKind::Current => &mut cfg.current_loop,
                    LoopKind::Velocity => &mut cfg.velocity_loop,
                    LoopKind::Position => &mut cfg.position_loop,
                };
                let ti = g.ti.unwrap_or(f64::INFINITY) as f32;
                pid.gains = Gains::Ideal {
                    kp: g.kp as f32,
                    ti,
                    td: g.td as f32,
                };
                pid.anti_windup = if ti.is_finite() {
                    AntiWindup::BackCalculation {
                        tracking_time: ti.max(h as f32 * 20.0),
                    }
                } else {
                    AntiWindup::Clamping
                };
                if g.loop_kind == LoopKind::Current {
                    // the setpoint weight cancels R i_ref for the bandwidth design only
                    pid.setpoint_weight = 1.0;
                }
            }
            cfg.velocity_divider = sc.simulation.velocity_divider;
            cfg.position_divider = sc.simulation.position_divider;
            let static_fr = model[j].map(|p| StaticFriction::Stribeck {
                curve: p.curve,
                viscous: p.sigma2,
                band: 1e-3,
            });
            let cascade_comp = match (sc.control.structure, sc.friction.compensation, model[j]) {
                (Structure::Cascade, CompensationKind::Lugre, Some(p)) => {
                    CompensationConfig::lugre(p, sc.friction.observer_gain as f32)
                }
                (Structure::Cascade, CompensationKind::Static, Some(_)) => {
                    static_fr.map_or(CompensationConfig::None, CompensationConfig::static_model)
                }
                _ => CompensationConfig::None,
            };
            cfg.friction = cascade_comp;
            if sc.control.structure == Structure::ComputedTorque {
                let hp = (h * f64::from(sc.simulation.position_divider)) as f32;
                match (sc.friction.compensation, model[j]) {
                    (CompensationKind::Lugre, Some(p)) => {
                        observers[j] = Some(
                            LugreObserver::new(
                                &ObserverConfig {
                                    params: p,
                                    gain: sc.friction.observer_gain as f32,
                                    scheme: Default::default(),
                                },
                                hp,
                            )
                            .map_err(|e| format!("friction: {e}"))?,
                        );
                    }
                    (CompensationKind::Static, Some(_)) => static_model[j] = static_fr,
                    _ => {}
                }
            }
            drives.push(Cascade::new(&cfg).map_err(|e| format!("control: {e}"))?);
            configs.push(cfg);
        }
        let encoders = [0, 1].map(|_| {
            Encoder::new(&EncoderConfig {
                counts_per_rev: sc.sensors.encoder_counts,
                counter_bits: 16,
                ratio: motor.gear_ratio,
                bandwidth: c.pll_bandwidth as f32,
                sample_time: h as f32,
            })
        });
        let [Ok(e0), Ok(e1)] = encoders else {
            return Err(format!(
                "control.pll_bandwidth = {}: must be at most {} rad/s",
                c.pll_bandwidth,
                0.5 / h
            ));
        };
        let reference = Reference::new(&sc.trajectory, &arm32)?;
        let truth_reference = Reference::new(&sc.trajectory, plant.arm())?;
        let w = (tau * c.computed_torque_bandwidth_hz) as f32;
        let ct = ComputedTorque::new(arm32, [w * w; 2], [2.0 * w; 2])
            .map_err(|e| format!("control: {e}"))?;
        // start at rest on the reference
        let r0 = reference.joint(0.0);
        plant.set_state([f64::from(r0.q.x), f64::from(r0.q.y)], [0.0; 2]);
        let [d0, d1]: [Cascade; 2] = drives.try_into().map_err(|_| "drives".to_string())?;
        let mut me = Self {
            scenario: sc.clone(),
            plant,
            sensors,
            drives: [d0, d1],
            encoders: [e0, e1],
            reference,
            truth: truth_reference,
            samples: 0,
            ct,
            observers,
            observer_state: [ObserverState::default(); 2],
            static_model,
            motor,
            duty: [0.0; 2],
            bus: m.bus_voltage,
            tick: 0,
            h,
            setpoints: [Setpoint::default(); 2],
            reference_now: r0,
            friction_estimate: [0.0; 2],
            pending: sc.faults.clone(),
            metrics: Metrics::default(),
            err_sq: 0.0,
            joint_err_sq: [0.0; 2],
            latched: [false; 2],
            bridge_on: [true; 2],
            origin: [r0.q.x, r0.q.y],
            experiment,
            last_measured: [[0.0; 3]; 2],
            configs: [configs[0], configs[1]],
            truth_friction: truth,
        };
        me.pending.sort_by(|a, b| a.at().total_cmp(&b.at()));
        let mode = match sc.control.structure {
            Structure::Cascade => Mode::Position,
            Structure::ComputedTorque => Mode::Current,
        };
        for (j, d) in me.drives.iter_mut().enumerate() {
            let mode = match &me.experiment {
                Some(e) if e.joint == j => match e.loop_kind {
                    LoopKind::Current => Mode::Current,
                    LoopKind::Velocity => Mode::Velocity,
                    LoopKind::Position => Mode::Position,
                },
                _ => mode,
            };
            d.set_mode(mode).map_err(|f| format!("{f:?}"))?;
        }
        Ok(me)
    }

    /// The plant's true friction parameters at joint `j` (`None` for a friction-free plant).
    pub fn true_friction(&self, j: usize) -> Option<LugreParams> {
        self.truth_friction[j.min(1)]
    }

    /// The cascade configuration of joint `j`'s drive (gains as designed or overridden).
    pub fn cascade_config(&self, j: usize) -> &CascadeConfig {
        &self.configs[j.min(1)]
    }

    /// Ticks in the scenario.
    pub fn total_ticks(&self) -> u64 {
        (self.scenario.simulation.duration / self.h).round() as u64
    }

    /// The plant (for inspection).
    pub fn plant(&self) -> &ArmPlant {
        &self.plant
    }

    fn inject(&mut self, t: f64) {
        while self.pending.first().is_some_and(|f| f.at() <= t) {
            let f = self.pending.remove(0);
            match f {
                FaultInjection::EncoderFreeze { joint, .. } => {
                    let a = self.plant.motor_angle(joint);
                    self.sensors.freeze_encoder(joint, a);
                }
                FaultInjection::CurrentOffset { joint, offset, .. } => {
                    self.sensors.add_current_offset(joint, offset)
                }
                FaultInjection::HardStop { joint, stop, .. } => {
                    let js = self.plant.joint(joint);
                    let q = js.q;
                    // in the joint's path: ahead of it in its direction of motion
                    let direction = if js.w < 0.0 { -1.0 } else { 1.0 };
                    let stop = crate::plant::arm_plant::HardStop {
                        direction,
                        position: direction * stop.position.abs(),
                        ..stop
                    };
                    self.plant.set_hard_stop(
                        joint,
                        crate::plant::arm_plant::HardStop {
                            position: q + stop.position,
                            ..stop
                        },
                    );
                }
                FaultInjection::BusUndervoltage { voltage, .. } => self.bus = voltage,
            }
        }
    }

    /// The arm-level work at the position rate: reference, model torque, friction estimate.
    fn arm_task(&mut self, t: f64, meas: &[Measurement; 2]) {
        if let Some(e) = &self.experiment {
            let on = (e.signal)(t) as f32;
            let hold = |q: f32| Setpoint {
                position: q,
                ..Setpoint::default()
            };
            let mut sp = [hold(self.origin[0]), hold(self.origin[1])];
            sp[e.joint] = match e.loop_kind {
                LoopKind::Current => Setpoint {
                    current: on,
                    ..Setpoint::default()
                },
                LoopKind::Velocity => Setpoint {
                    velocity: on,
                    ..Setpoint::default()
                },
                LoopKind::Position => hold(self.origin[e.joint] + on),
            };
            self.setpoints = sp;
            return;
        }
        let r = self.reference.joint(t as f32);
        self.reference_now = r;
        match self.scenario.control.structure {
            Structure::Cascade => {
                let ff = self.ct.feedforward(&r);
                self.setpoints = [
                    Setpoint {
                        position: r.q.x,
                        velocity: r.qd.x,
                        torque: ff.x,
                        current: 0.0,
                    },
                    Setpoint {
                        position: r.q.y,
                        velocity: r.qd.y,
                        torque: ff.y,
                        current: 0.0,
                    },
                ];
            }
            Structure::ComputedTorque => {
                let q = Vector2::new(meas[0].position, meas[1].position);
                let qd = Vector2::new(
                    meas[0].velocity.unwrap_or(0.0),
                    meas[1].velocity.unwrap_or(0.0),
                );
                let mut fhat = [0.0f32; 2];
                for j in 0..2 {
                    fhat[j] = if let Some(obs) = &self.observers[j] {
                        obs.update(&mut self.observer_state[j], qd[j], q[j] - r.q[j])
                            .force
                    } else if let Some(sm) = &self.static_model[j] {
                        sm.force(r.qd[j])
                    } else {
                        0.0
                    };
                }
                self.friction_estimate = fhat;
                let tau = self.ct.torque(&q, &qd, &r, &Vector2::new(fhat[0], fhat[1]));
                let kt = self.motor.joint_torque_constant();
                self.setpoints = [
                    Setpoint {
                        position: r.q.x,
                        current: tau.x / kt,
                        ..Setpoint::default()
                    },
                    Setpoint {
                        position: r.q.y,
                        current: tau.y / kt,
                        ..Setpoint::default()
                    },
                ];
            }
        }
    }

    /// One control tick; returns the row when the tick is recorded.
    pub fn step(&mut self) -> Option<TraceRow> {
        let t = (self.tick + 1) as f64 * self.h;
        // plant over [t - h, t] under the duty of the previous tick
        let u = [0, 1].map(|j| self.bridge_on[j].then_some(f64::from(self.duty[j]) * self.bus));
        self.plant.step(u, self.bus);
        self.tick += 1;
        self.inject(t);
        // sample
        let mut meas = [Measurement {
            position: 0.0,
            velocity: None,
            current: 0.0,
            bus_voltage: 0.0,
        }; 2];
        for j in 0..2 {
            let raw = self.sensors.encoder(j, self.plant.motor_angle(j));
            let est = self.encoders[j].update(raw);
            let st = self.plant.joint(j);
            meas[j] = Measurement {
                position: self.origin[j] + est.position,
                velocity: Some(est.velocity),
                current: self.sensors.current(j, st.i),
                bus_voltage: self.sensors.bus(self.bus),
            };
        }
        self.last_measured = meas.map(|m| {
            [
                f64::from(m.position),
                f64::from(m.velocity.unwrap_or(0.0)),
                f64::from(m.current),
            ]
        });
        let np = u64::from(self.scenario.simulation.position_divider);
        if (self.tick - 1).is_multiple_of(np) {
            self.arm_task(t, &meas);
        }
        let mut cmds = [Command::default(); 2];
        for j in 0..2 {
            cmds[j] = self.drives[j].tick(&meas[j], &self.setpoints[j]);
            self.duty[j] = cmds[j].duty;
            if let (Some(f), false) = (cmds[j].fault, self.latched[j]) {
                self.latched[j] = true;
                self.metrics.faults.push(FaultEvent {
                    joint: j,
                    fault: f,
                    t,
                    duty: f64::from(cmds[j].duty),
                });
            }
        }
        // the arm supervisor: a fault on one axis disables the other too (one joint alone
        // cannot hold the arm's motion); a disabled axis turns its bridge off (coasts)
        if self.latched.iter().any(|&l| l) {
            for d in &mut self.drives {
                if d.fault().is_none() && d.mode() != Mode::Disabled {
                    let _ = d.set_mode(Mode::Disabled);
                }
            }
        }
        self.bridge_on = [0, 1].map(|j| cmds[j].mode != Mode::Disabled);
        if self.scenario.control.structure == Structure::Cascade {
            self.friction_estimate = [cmds[0].friction, cmds[1].friction];
        }
        self.account(t, &cmds)
    }

    /// Errors are measured on the recorded ticks (every `trace_decimation`), against the
    /// reference evaluated in f64 at the same instant: the true continuous reference, not the
    /// firmware's sampled one.
    fn account(&mut self, t: f64, cmds: &[Command; 2]) -> Option<TraceRow> {
        let st = [self.plant.joint(0), self.plant.joint(1)];
        let m = &mut self.metrics;
        m.ticks = self.tick;
        m.sim_seconds = t;
        for j in 0..2 {
            m.peak_current_a[j] = m.peak_current_a[j].max(st[j].i.abs());
        }
        if !self
            .tick
            .is_multiple_of(u64::from(self.scenario.simulation.trace_decimation))
        {
            return None;
        }
        let arm = self.plant.arm();
        let q = Vector2::new(st[0].q, st[1].q);
        let r = self.truth.joint(t);
        let p = arm.forward_kinematics(&q);
        let p_d = arm.forward_kinematics(&r.q);
        let e = (p - p_d).norm() * 1e3;
        self.samples += 1;
        self.err_sq += e * e;
        m.max_task_error_mm = m.max_task_error_mm.max(e);
        for j in 0..2 {
            let ej = st[j].q - r.q[j];
            self.joint_err_sq[j] += ej * ej;
        }
        let n = self.samples as f64;
        m.rms_task_error_mm = (self.err_sq / n).sqrt();
        m.rms_joint_error_rad = self.joint_err_sq.map(|s| (s / n).sqrt());
        Some(TraceRow {
            t,
            q_d: [r.q.x, r.q.y],
            q: [q.x, q.y],
            qd: [st[0].w, st[1].w],
            i: [st[0].i, st[1].i],
            duty: [f64::from(cmds[0].duty), f64::from(cmds[1].duty)],
            tau: [st[0].torque, st[1].torque],
            friction: [st[0].friction, st[1].friction],
            friction_estimate: self.friction_estimate.map(f64::from),
            p_d: [p_d.x, p_d.y],
            p: [p.x, p.y],
            measured: self.last_measured,
        })
    }

    /// Run to the end; `progress` is called with the fraction done every 1 % or so.
    pub fn run(&mut self, mut progress: impl FnMut(f64)) -> (Vec<TraceRow>, Metrics) {
        let total = self.total_ticks();
        let mut rows = Vec::with_capacity(
            (total / u64::from(self.scenario.simulation.trace_decimation)) as usize + 1,
        );
        let chunk = (total / 100).max(1);
        while self.tick < total {
            if let Some(r) = self.step() {
                rows.push(r);
            }
            if self.tick.is_multiple_of(chunk) {
                progress(self.tick as f64 / total as f64);
            }
        }
        (rows, self.metrics.clone())
    }
}
