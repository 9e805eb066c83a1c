//! The closed loop of the whole arm: two firmware-core drives (encoder decoding, cascade) at the
//! control tick, the arm-level trajectory and computed-torque work at the position rate, the
//! [`ArmPlant`] and the [`Sensors`] between them, with the one-tick computation delay of a real
//! drive (the duty computed from tick k's samples drives tick k+1).
//!
//! [`setup`] translates the scenario (firmware-core's design, the plant, the truth), [`metrics`]
//! accumulates the figures, [`accuracy`] checks the plant's adaptive substeps against a fixed
//! count, and the drive side is the [`Drive`] trait: the in-process stack,
//! the PIL link or a controller of your own.

#![allow(clippy::needless_range_loop)] // per-joint arrays side by side read best by index

pub mod accuracy;
pub mod divergence;
pub mod experiment;
pub mod metrics;
pub mod setup;

use firmware_core::cascade::{CascadeConfig, Mode, Setpoint};
use firmware_core::design::{ArmDesign, LINK_WATCHDOG_TIME};
use std::convert::Infallible;

use firmware_core::fault::Fault;

use firmware_core::friction::lugre::LugreParams;
use firmware_core::joint::Joint;
use firmware_core::servo::{ArmServo, ServoInputs, ServoOutputs};
use firmware_core::trajectory::Reference;
use nalgebra::Vector2;
use servo_link::frame::Stats;
use servo_link::message::{CommandFrame, MeasurementFrame, Setup as LinkSetup};

use crate::interrupt;
use crate::plant::arm_plant::ArmPlant;
use crate::plant::bridge;
use crate::scenario::{FaultInjection, HostCommand, LoopKind, Scenario};
use crate::sensors::Sensors;
pub use divergence::{Bounds, Divergence};
pub use experiment::{Excitation, StepExperiment};
use firmware_core::bridge::Bridge;
use firmware_core::drive_state::DriveState;
pub use metrics::{FaultEvent, Metrics, MetricsAccumulator};
pub use setup::{Setup, friction_params};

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
    /// Per joint: the plant's winding temperature, °C, where it models one.
    pub temperature: [Option<f64>; 2],
    /// Per joint: the drive's winding-temperature estimate, °C, where it has a thermal model.
    pub temperature_estimate: [Option<f64>; 2],
    /// Per joint, what the drive measured: encoder angle (rad), PLL speed (rad/s), ADC
    /// current (A). Not part of trace.csv.
    pub measured: [[f64; 3]; 2],
    /// Per joint, the encoder's counter register as the drive read it. Not part of trace.csv.
    pub encoder: [u16; 2],
}

/// The drive side of a simulation: each control tick, the raw samples a drive measures
/// (encoder counters, ADC currents, bus voltage) in, the commands out (duties and bridge
/// states, [`Bridge`]; modes, drive states, faults and decoded angles for the record). firmware-core's stack ([`ArmServo`]), the PIL link
/// ([`QemuDrive`](crate::pil::QemuDrive)) and a controller of your own implement it; `Err` ends
/// the run (e.g. a link that failed).
///
/// A hand-written joint PD (voltage mode) holding the arm where the default scenario starts,
/// against the simulated arm with its gravity, friction and sensors:
///
/// ```
/// use firmware_core::bridge::Bridge;
/// use firmware_core::cascade::Mode;
/// use firmware_core::estimate::{Encoder, EncoderConfig};
/// use host_sim::runner::{Drive, Runner};
/// use host_sim::scenario::Scenario;
/// use servo_link::message::{CommandFrame, MeasurementFrame};
///
/// struct Pd { encoders: [Encoder; 2], hold: [f32; 2] }
///
/// impl Drive for Pd {
///     fn tick(&mut self, m: &MeasurementFrame) -> Result<CommandFrame, String> {
///         let mut c = CommandFrame { seq: m.seq, mode: [Mode::Current.code(); 2],
///             bridge: [Bridge::Switching.code(); 2], ..CommandFrame::default() };
///         for j in 0..2 {
///             let e = self.encoders[j].update(m.encoder[j].into());
///             let q = self.hold[j] + e.position; // the encoders read 0 at the start
///             let volts = 2000.0 * (self.hold[j] - q) - 40.0 * e.velocity;
///             c.duty[j] = (volts / m.bus_voltage).clamp(-0.95, 0.95);
///             (c.position[j], c.velocity[j]) = (q, Some(e.velocity));
///         }
///         Ok(c)
///     }
/// }
///
/// let mut sc = Scenario::default_scenario();
/// sc.simulation.duration = 0.5;
/// let mut runner = Runner::new(&sc)?;
/// let cfg = EncoderConfig { counts_per_rev: 16384, counter_bits: 16, ratio: 100.0, bandwidth: 1000.0, sample_time: 50e-6 };
/// let encoder = Encoder::new(&cfg).unwrap();
/// let mut pd = Pd { encoders: [encoder; 2], hold: runner.design().origin };
/// let (rows, metrics) = runner.run_with(&mut pd, |_| {})?;
/// let last = rows.last().unwrap();
/// // gravity (about 60 N m at the shoulder) held with a few mrad of droop
/// for j in 0..2 {
///     assert!((last.q[j] - f64::from(pd.hold[j])).abs() < 5e-3, "{:?}", last.q);
/// }
/// assert!(metrics.faults.is_empty());
/// # Ok::<(), String>(())
/// ```
pub trait Drive {
    /// Answer tick `m.seq`'s measurement.
    fn tick(&mut self, m: &MeasurementFrame) -> Result<CommandFrame, String>;

    /// The host stays silent for `seconds` before its next measurement (a lost link; the
    /// simulated plant pauses with it). By default nothing happens: a drive without a link
    /// watchdog.
    fn silence(&mut self, seconds: f64) -> Result<(), String> {
        let _ = seconds;
        Ok(())
    }
}

/// The in-process stack's answer to `m`: no link, so its link counters stay at zero.
fn in_process_answer(m: &MeasurementFrame, out: &ServoOutputs) -> CommandFrame {
    CommandFrame::from_outputs(m.seq, out, Stats::default(), 0, 0)
}

/// firmware-core's stack in this process.
impl Drive for ArmServo {
    fn tick(&mut self, m: &MeasurementFrame) -> Result<CommandFrame, String> {
        let (out, refused) = servo_link::message::serve(self, m);
        Ok(CommandFrame {
            refused,
            ..in_process_answer(m, &out)
        })
    }

    /// The boards' link watchdog: a silence longer than [`LINK_WATCHDOG_TIME`] trips
    /// [`Fault::Watchdog`] on both axes (the QEMU firmware times it with its own timer).
    fn silence(&mut self, seconds: f64) -> Result<(), String> {
        if seconds > f64::from(LINK_WATCHDOG_TIME) {
            self.trip(Fault::Watchdog);
        }
        Ok(())
    }
}

/// The drive's end of the link in this process (the code the PIL firmware runs): the stack and
/// the motor identification a host may start on it.
impl Drive for servo_link::drive::DriveEnd {
    fn tick(&mut self, m: &MeasurementFrame) -> Result<CommandFrame, String> {
        Ok(self.answer(m, Stats::default(), 0, 0))
    }

    /// As the in-process stack's ([`LINK_WATCHDOG_TIME`]).
    fn silence(&mut self, seconds: f64) -> Result<(), String> {
        Drive::silence(self.servo_mut(), seconds)
    }
}

/// Everything one simulation needs.
pub struct Runner {
    scenario: Scenario,
    plant: ArmPlant,
    sensors: Sensors,
    /// The firmware stack, built in this process (also when a remote drive runs it: that
    /// validates the setup and keeps the configuration for inspection).
    servo: ArmServo,
    design: ArmDesign,
    truth: Reference<f64>,
    duty: [f32; 2],
    bus: f64,
    /// Ticks done in this run.
    tick: u64,
    /// The drive's tick count when the run started (`simulation.start_time`).
    start_tick: u64,
    h: f64,
    /// Experiment setpoints, refreshed at the position rate.
    setpoints: [Setpoint; 2],
    friction_estimate: [f32; 2],
    winding_estimate: [Option<f32>; 2],
    pending: Vec<FaultInjection>,
    metrics: MetricsAccumulator,
    /// Each H-bridge's state over the next tick.
    bridge: [Bridge; 2],
    experiment: Option<Excitation>,
    /// A host silence due before the next measurement, s.
    silence: Option<f64>,
    /// The host commands still to send, in time order.
    commands: Vec<HostCommand>,
    last_measured: [[f64; 3]; 2],
    last_encoder: [u16; 2],
    configs: [CascadeConfig; 2],
    truth_friction: [Option<LugreParams>; 2],
    /// The physical bounds a run stops outside of.
    bounds: Bounds,
}

impl Runner {
    /// Build the plant, sensors and firmware for `scenario` (validated).
    pub fn new(scenario: &Scenario) -> Result<Self, String> {
        Self::build(scenario, None)
    }

    fn build(scenario: &Scenario, experiment: Option<Excitation>) -> Result<Self, String> {
        scenario.validate_simulator()?;
        let sc = scenario;
        let setup = Setup::new(sc)?;
        let h = sc.simulation.tick;
        let mut plant = ArmPlant::new(&setup.arm, &setup.joints, h, sc.simulation.substeps)?
            .with_tolerance(sc.simulation.tolerance);
        let sensors = Sensors::new(&sc.sensors, sc.simulation.seed)?;
        let start_tick = sc.start_tick();
        let mut servo = ArmServo::starting_at(&setup.config, start_tick).map_err(|e| {
            format!(
                "control: {e} (the stack derived from control.structure, \
                 control.computed_torque_bandwidth_hz = {}, simulation.tick = {} and \
                 simulation.position_divider = {} (the arm task's period), and the joints' \
                 drives)",
                sc.control.computed_torque_bandwidth_hz,
                sc.simulation.tick,
                sc.simulation.position_divider
            )
        })?;
        for (j, t) in Joint::ALL.into_iter().zip(sc.anticogging_tables()?) {
            servo.set_anticogging(j, t).map_err(|e| {
                format!(
                    "anticogging.{j}: {e} (the drive's {}-bit encoder counter must wrap at \
                     whole revolutions of sensors.encoder_counts = {} counts, and a table's peak \
                     be at most half of motor.current_limit)",
                    setup.config.encoders[j.index()].counter_bits,
                    sc.sensors.encoder_counts.get(j)
                )
            })?;
        }
        // start at rest on the reference
        let r0 = setup.reference.joint(0.0);
        plant.set_state([r0.q.x, r0.q.y], [0.0; 2]);
        if let Some(e) = &experiment {
            for j in Joint::ALL {
                let mode = if e.joint == j {
                    match e.loop_kind {
                        LoopKind::Current => Mode::Current,
                        LoopKind::Velocity => Mode::Velocity,
                        LoopKind::Position => Mode::Position,
                    }
                } else {
                    Mode::Position
                };
                servo.set_mode(j, mode).map_err(|f| format!("{f:?}"))?;
            }
        }
        let mut commands = sc.commands.clone();
        commands.sort_by(|a, b| a.at.total_cmp(&b.at));
        let mut pending = sc.faults.clone();
        pending.sort_by(|a, b| a.at().total_cmp(&b.at()));
        Ok(Self {
            scenario: sc.clone(),
            plant,
            sensors,
            servo,
            design: setup.design,
            truth: setup.reference,
            duty: [0.0; 2],
            bus: sc.motor.bus_voltage,
            tick: 0,
            start_tick,
            h,
            setpoints: [Setpoint::default(); 2],
            friction_estimate: [0.0; 2],
            winding_estimate: [None; 2],
            pending,
            metrics: MetricsAccumulator::default(),
            bridge: [Bridge::Off; 2],
            experiment,
            silence: None,
            commands,
            last_measured: [[0.0; 3]; 2],
            last_encoder: [0; 2],
            configs: setup.config.drives,
            truth_friction: setup.truth_friction,
            bounds: Bounds::of(sc),
        })
    }

    /// The drive's design.
    pub fn design(&self) -> &ArmDesign {
        &self.design
    }

    /// What a drive over the link is sent at start: the design and the uptime to start at.
    pub fn link_setup(&self) -> LinkSetup {
        LinkSetup {
            design: self.design,
            uptime: self.start_tick,
        }
    }

    /// The plant's true friction parameters at joint `j` (`None` for a friction-free plant).
    pub const fn true_friction(&self, j: Joint) -> Option<LugreParams> {
        *j.of(&self.truth_friction)
    }

    /// The cascade configuration of joint `j`'s drive (gains as designed or overridden).
    pub const fn cascade_config(&self, j: Joint) -> &CascadeConfig {
        j.of(&self.configs)
    }

    /// Ticks in the scenario.
    pub fn total_ticks(&self) -> u64 {
        self.scenario.ticks()
    }

    /// The physical bounds the run is checked against every tick.
    pub const fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// The plant (for inspection).
    pub fn plant(&self) -> &ArmPlant {
        &self.plant
    }

    /// Change the plant's substep rule from the next tick on ([`ArmPlant::set_substeps`]: at
    /// least `substeps`, `tolerance` in rad, infinite for a fixed count), e.g. for a reference
    /// run.
    pub fn set_plant_substeps(&mut self, substeps: u32, tolerance: f64) {
        self.plant.set_substeps(substeps, tolerance);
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
                    // in the joint's path: ahead of it in its direction of motion
                    let direction = if js.w < 0.0 { -1.0 } else { 1.0 };
                    self.plant.set_hard_stop(
                        joint,
                        crate::plant::arm_plant::HardStop {
                            position: js.q + direction * stop.position.abs(),
                            direction,
                            stiffness: stop.stiffness,
                            damping: stop.damping,
                        },
                    );
                }
                FaultInjection::BusUndervoltage { voltage, .. } => self.bus = voltage,
                FaultInjection::LinkLoss { silence, .. } => self.silence = Some(silence),
            }
        }
    }

    /// One control tick; returns the row when the tick is recorded.
    pub fn step(&mut self) -> Option<TraceRow> {
        let (t, frame) = self.sample();
        if let Some(s) = self.silence.take() {
            // the in-process stack cannot fail to be silent
            let _ = Drive::silence(&mut self.servo, s);
        }
        let refused = match frame.command() {
            Ok(Some(c)) => self
                .servo
                .control(c)
                .err()
                .map(|r| CommandFrame::refusal_codes(&r)),
            _ => None,
        };
        let x = ServoInputs::from(&frame);
        let out = if self.experiment.is_some() {
            self.servo.tick_with(&x, &self.setpoints)
        } else {
            self.servo.tick(&x)
        };
        let cmd = CommandFrame {
            refused: refused.unwrap_or([None; 2]),
            ..in_process_answer(&frame, &out)
        };
        let [c0, c1] = &out.commands;
        self.apply(
            t,
            &frame,
            &cmd,
            [c0.bridge, c1.bridge],
            [c0.fault, c1.fault],
        )
    }

    /// One control tick with `drive` instead of the in-process stack; `Err` when the drive
    /// fails. Not for experiments.
    pub fn step_with(&mut self, drive: &mut dyn Drive) -> Result<Option<TraceRow>, String> {
        if self.experiment.is_some() {
            return Err("another drive runs scenarios, not experiments".into());
        }
        let (t, frame) = self.sample();
        if let Some(s) = self.silence.take() {
            drive.silence(s)?;
        }
        let cmd = drive.tick(&frame)?;
        let unknown = |e: servo_link::message::UnknownCode| format!("tick {}: {e}", frame.seq);
        for j in Joint::ALL {
            cmd.mode(j).map_err(unknown)?;
            cmd.state(j).map_err(unknown)?;
        }
        let [b0, b1] = Joint::ALL.map(|j| cmd.bridge(j));
        let [f0, f1] = Joint::ALL.map(|j| cmd.fault(j));
        let bridges = [b0.map_err(unknown)?, b1.map_err(unknown)?];
        let faults = [f0.map_err(unknown)?, f1.map_err(unknown)?];
        Ok(self.apply(t, &frame, &cmd, bridges, faults))
    }

    /// The in-process firmware stack (for inspection, e.g. its adapted friction levels).
    pub fn servo(&self) -> &ArmServo {
        &self.servo
    }

    /// The duties the drives computed in the last tick.
    pub fn last_duty(&self) -> [f32; 2] {
        self.duty
    }

    /// Metrics so far.
    pub const fn metrics(&self) -> &Metrics {
        self.metrics.metrics()
    }

    /// The plant over `[t - h, t]` under the duty of the previous tick, the faults due by `t`,
    /// and the drives' measurement at `t` (with the experiment's setpoints refreshed at the
    /// position rate).
    fn sample(&mut self) -> (f64, MeasurementFrame) {
        let t = (self.tick + 1) as f64 * self.h;
        // the bridge states of SPEC section 6: switching d V_bus, braking 0 V, off the diodes
        let u = [0, 1].map(|j| bridge::input(self.bridge[j], f64::from(self.duty[j]), self.bus));
        self.plant.step(u, self.bus);
        self.tick += 1;
        self.inject(t);
        let bus = self.sensors.bus(self.bus);
        // the first host command due, one per tick
        let control = match self.commands.first() {
            Some(c) if c.at <= t => Some(self.commands.remove(0).command.control().code()),
            _ => None,
        };
        let mut frame = MeasurementFrame {
            control,
            // the drive's tick since power-up, mod 2^32 (it wraps after 2.5 days at 20 kHz)
            seq: self.start_tick.wrapping_add(self.tick) as u32,
            bus_voltage: bus,
            ..MeasurementFrame::default()
        };
        for j in Joint::ALL {
            let encoder = self.sensors.encoder(j, self.plant.motor_angle(j));
            *j.of_mut(&mut frame.encoder) = encoder as u16;
            *j.of_mut(&mut frame.link_encoder) =
                self.sensors.link_encoder(j, self.plant.link_angle(j));
            *j.of_mut(&mut frame.current) = self.sensors.current(j, self.plant.current(j));
        }
        let np = u64::from(self.scenario.simulation.position_divider);
        if self.experiment.is_some() && (self.tick - 1).is_multiple_of(np) {
            self.experiment_setpoints(t);
        }
        (t, frame)
    }

    /// The drives' answer `cmd` to `frame` taken at `t`: duties for the next tick, latched
    /// faults, bridge states; the row when the tick is recorded.
    fn apply(
        &mut self,
        t: f64,
        frame: &MeasurementFrame,
        cmd: &CommandFrame,
        bridges: [Bridge; 2],
        faults: [Option<Fault>; 2],
    ) -> Option<TraceRow> {
        // a plant or duty outside its bounds ends the run here, with the metrics of the last
        // tick within them
        let diverged = self
            .bounds
            .check(t, self.tick, &self.plant.joints(), cmd.duty);
        if diverged.is_some() {
            self.metrics.diverged(diverged);
            return None;
        }
        self.last_measured = [0, 1].map(|j| {
            [
                f64::from(cmd.position[j]),
                cmd.velocity[j].map_or(f64::NAN, f64::from),
                f64::from(frame.current[j]),
            ]
        });
        self.last_encoder = frame.encoder;
        self.duty = cmd.duty;
        for j in Joint::ALL {
            let duty = f64::from(*j.of(&cmd.duty));
            self.metrics.fault(j, *j.of(&faults), t, duty);
        }
        self.bridge = bridges;
        if let Ok(Some(c)) = frame.command() {
            self.metrics.command(t, c, cmd.refused);
        }
        let speed = Joint::ALL.map(|j| self.plant.joint(j).w);
        let enabled = Joint::ALL.map(|j| cmd.state(j) == Ok(DriveState::OperationEnabled));
        let contact = Joint::ALL.into_iter().any(|j| self.plant.in_contact(j));
        self.metrics.after_tick(t, speed, enabled, contact);
        self.metrics.states(Joint::ALL.map(|j| cmd.state(j).ok()));
        self.friction_estimate = cmd.friction;
        self.winding_estimate = cmd.winding_temperature;
        let truth = self.winding_temperatures();
        self.metrics.thermal(truth, cmd.winding_temperature);
        self.account(t, cmd)
    }

    /// Errors are measured on the recorded ticks (every `trace_decimation`), against the
    /// reference evaluated in f64 at the same instant: the true continuous reference, not the
    /// firmware's sampled one.
    fn account(&mut self, t: f64, cmd: &CommandFrame) -> Option<TraceRow> {
        let current = Joint::ALL.map(|j| self.plant.current(j));
        self.metrics.tick(self.tick, t, current);
        if !self
            .tick
            .is_multiple_of(u64::from(self.scenario.simulation.trace_decimation))
        {
            return None;
        }
        let st = self.plant.joints();
        let arm = self.plant.arm();
        let q = Vector2::new(st[0].q, st[1].q);
        let r = self.truth.joint(t);
        let p = arm.forward_kinematics(&q);
        let p_d = arm.forward_kinematics(&r.q);
        self.metrics
            .record((p - p_d).norm() * 1e3, [0, 1].map(|j| st[j].q - r.q[j]));
        Some(TraceRow {
            t,
            q_d: [r.q.x, r.q.y],
            q: [q.x, q.y],
            qd: [st[0].w, st[1].w],
            i: [st[0].i, st[1].i],
            duty: cmd.duty.map(f64::from),
            tau: [st[0].torque, st[1].torque],
            friction: [st[0].friction, st[1].friction],
            friction_estimate: self.friction_estimate.map(f64::from),
            p_d: [p_d.x, p_d.y],
            p: [p.x, p.y],
            temperature: self.winding_temperatures(),
            temperature_estimate: self.winding_estimate.map(|e| e.map(f64::from)),
            measured: self.last_measured,
            encoder: self.last_encoder,
        })
    }

    /// The plant's winding temperatures, °C, on the joints whose motor has a thermal model.
    fn winding_temperatures(&self) -> [Option<f64>; 2] {
        Joint::ALL.map(|j| {
            let modelled = self.scenario.motor.thermal.is_some();
            modelled.then(|| self.plant.joint(j).temperature)
        })
    }

    /// Run to the end (or to the tick the run diverged, [`Metrics::diverged`]); `progress` is
    /// called with the fraction done every 1 % or so. The rows are collected in memory: a
    /// convenience for tests and short runs; long runs stream them ([`Runner::run_streaming`]).
    pub fn run(&mut self, progress: impl FnMut(f64)) -> (Vec<TraceRow>, Metrics) {
        let mut rows = self.row_buffer();
        match self.run_ticks(
            progress,
            |r| Ok::<_, Infallible>(r.step()),
            |row| {
                rows.push(*row);
                Ok(())
            },
        ) {
            Ok(m) => (rows, m),
            Err(never) => match never {},
        }
    }

    /// Run to the end with `drive` instead of the in-process stack ([`Runner::step_with`]),
    /// rows collected in memory.
    pub fn run_with(
        &mut self,
        drive: &mut dyn Drive,
        progress: impl FnMut(f64),
    ) -> Result<(Vec<TraceRow>, Metrics), String> {
        let mut rows = self.row_buffer();
        let m = self.run_ticks(
            progress,
            |r| r.step_with(drive),
            |row| {
                rows.push(*row);
                Ok(())
            },
        )?;
        Ok((rows, m))
    }

    /// Run to the end (or to the tick the run diverged, [`Metrics::diverged`]), handing each
    /// recorded row to `sink` as it is produced: memory does not grow with the run's length. An
    /// `Err` from `sink` ends the run with it. The diverging tick's row is not handed on: every
    /// row `sink` sees is within [`Bounds`].
    pub fn run_streaming<E>(
        &mut self,
        progress: impl FnMut(f64),
        sink: impl FnMut(&TraceRow) -> Result<(), E>,
    ) -> Result<Metrics, E> {
        self.run_ticks(progress, |r| Ok(r.step()), sink)
    }

    /// [`Runner::run_streaming`] with `drive` instead of the in-process stack.
    pub fn run_streaming_with(
        &mut self,
        drive: &mut dyn Drive,
        progress: impl FnMut(f64),
        sink: impl FnMut(&TraceRow) -> Result<(), String>,
    ) -> Result<Metrics, String> {
        self.run_ticks(progress, |r| r.step_with(drive), sink)
    }

    /// The rows the run records ([`Scenario::trace_rows`]).
    pub fn expected_rows(&self) -> u64 {
        self.scenario.trace_rows()
    }

    /// A row vector for [`Runner::run`]: reserved for the whole trace up to 2^16 rows (14 MB),
    /// grown as needed past that.
    fn row_buffer(&self) -> Vec<TraceRow> {
        Vec::with_capacity(self.expected_rows().min(1 << 16) as usize)
    }

    /// The tick loop of every `run*`. It also stops, within [`interrupt::POLL_TICKS`] ticks,
    /// when a signal asked servo-sim to stop ([`interrupt::pending`]; never without
    /// [`interrupt::install`]): the caller then commits nothing.
    fn run_ticks<E>(
        &mut self,
        mut progress: impl FnMut(f64),
        mut step: impl FnMut(&mut Self) -> Result<Option<TraceRow>, E>,
        mut sink: impl FnMut(&TraceRow) -> Result<(), E>,
    ) -> Result<Metrics, E> {
        let total = self.total_ticks();
        let chunk = (total / 100).max(1);
        while self.tick < total {
            if self.tick.is_multiple_of(interrupt::POLL_TICKS) && interrupt::pending().is_some() {
                break;
            }
            let row = step(self)?;
            if self.metrics().diverged.is_some() {
                break;
            }
            if let Some(r) = row {
                sink(&r)?;
            }
            if self.tick.is_multiple_of(chunk) {
                progress(self.tick as f64 / total as f64);
            }
        }
        Ok(self.metrics().clone())
    }
}
