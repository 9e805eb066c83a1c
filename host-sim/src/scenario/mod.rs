//! Scenarios: what `servo-sim run` simulates, as TOML (unknown keys rejected).
//!
//! The embedded default ([`Scenario::default_scenario`], `scenarios/default.toml`) is the first
//! seed's experiment: 10 s of a circle (centre (1.2, 0.4) m, radius 0.25 m, period 5 s) drawn by
//! the paper arm with SPEC motors (N = 100, 48 V, 20 A) and `stiff` LuGre joint friction.
//! [`Scenario::validate`] checks every value and names the field and value it rejects: the
//! simulator's own fields here, the drive's by firmware-core's design
//! ([`crate::runner::setup`]).

mod anticogging;
mod faults;
mod filters;
mod friction;
mod motor;
mod per_joint;
mod protection;
mod trajectory;

use firmware_core::design::JointDesign;
use firmware_core::dob::DisturbanceObserver;
use firmware_core::joint::Joint;
use serde::{Deserialize, Serialize};

pub use anticogging::Anticogging;
pub use faults::{CommandName, FaultInjection, HostCommand};
pub use filters::{Filter, Filters, PlacedFilter, Placement};
pub use friction::{Adaptation, CompensationKind, Friction, FrictionSet, IdentifiedFriction};
pub use motor::{IdentifiedMotor, IdentifiedMotors, Motor};
pub use per_joint::{PerJoint, joint_index};
pub use protection::ThermalProtection;
pub use trajectory::{ElbowArg, PointArg, SpaceArg, Trajectory};

use crate::friction_lab::num;
pub use crate::plant::deviation::Deviation;
use crate::sensors::SensorConfig;

/// The embedded default scenario's text.
pub const DEFAULT_TOML: &str = include_str!("../../scenarios/default.toml");

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Display name.
    #[serde(default = "default_name")]
    pub name: String,
    /// Timing and integration.
    pub simulation: Simulation,
    /// Arm model.
    #[serde(default)]
    pub arm: ArmModel,
    /// Motors and gearboxes (each value for both joints or per joint).
    #[serde(default)]
    pub motor: Motor,
    /// Friction: the plant's truth set and the firmware's compensation.
    pub friction: Friction,
    /// Control structure and loop bandwidths.
    #[serde(default)]
    pub control: Control,
    /// Reference trajectory.
    pub trajectory: Trajectory,
    /// Sensors.
    #[serde(default)]
    pub sensors: SensorConfig,
    /// Injected faults.
    #[serde(default)]
    pub faults: Vec<FaultInjection>,
    /// Host commands to the drives (CiA 402: enable, disable, quick stop, fault reset).
    #[serde(default)]
    pub commands: Vec<HostCommand>,
    /// Hand-set (or tuned) gains replacing the bandwidth-derived ones of one loop.
    #[serde(default)]
    pub gains: Vec<GainOverride>,
    /// Filters in the drives (`[[filters]]`: notch, low-pass, on the velocity loop's output
    /// or on the current reference: [`Filters`]); none by default.
    #[serde(default, skip_serializing_if = "Filters::is_empty")]
    pub filters: Filters,
    /// Gearbox compliance per joint (`[compliance]`, the plant's two-mass model); rigid
    /// joints by default.
    #[serde(default)]
    pub compliance: GearCompliance,
    /// How the plant departs from what the drive models (`[plant]`: payload, link-mass and
    /// friction factors, [`Deviation`]); none by default.
    #[serde(default, skip_serializing_if = "Deviation::is_none")]
    pub plant: Deviation,
    /// The drives' anticogging tables (`servo-sim calibrate-cogging`); none by default.
    #[serde(default, skip_serializing_if = "Anticogging::is_empty")]
    pub anticogging: Anticogging,
}

/// One of a drive's loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopKind {
    /// Current PI.
    Current,
    /// Velocity PI.
    Velocity,
    /// Position P/PID.
    Position,
}

/// Ideal-form gains `kp (1 + 1/(Ti s) + Td s)` for one loop of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GainOverride {
    /// The joint, by index (0 shoulder, 1 elbow).
    #[serde(with = "joint_index")]
    pub joint: Joint,
    /// Which loop.
    #[serde(rename = "loop")]
    pub loop_kind: LoopKind,
    /// Proportional gain (V/A, A/(rad/s) or (rad/s)/rad).
    pub kp: f64,
    /// Integral time, s; omitted for no integral action.
    pub ti: Option<f64>,
    /// Derivative time, s.
    #[serde(default)]
    pub td: f64,
    /// Setpoint weight of the proportional term, in `[0, 1]`; omitted: the design's for the
    /// velocity and position loops, 1 for the current loop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setpoint_weight: Option<f64>,
}

/// `[compliance]`: the plant's gearbox compliance per joint (SPEC section 8), e.g.
/// `shoulder = { stiffness = 3e4, damping = 30 }` (N m/rad and N m s/rad at the joint); a
/// joint not named is rigid. The drive's encoder is on the motor side; a link-side one is
/// `sensors.link_encoder_counts`, and `control.position_feedback` closes the position loop on it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GearCompliance {
    /// The shoulder's gearbox.
    pub shoulder: Option<crate::plant::arm_plant::Compliance>,
    /// The elbow's gearbox.
    pub elbow: Option<crate::plant::arm_plant::Compliance>,
}

impl GearCompliance {
    /// Joint `j`'s compliance.
    pub const fn get(&self, j: Joint) -> Option<crate::plant::arm_plant::Compliance> {
        match j {
            Joint::Shoulder => self.shoulder,
            Joint::Elbow => self.elbow,
        }
    }
}

/// Largest gearbox stiffness, N m/rad (10x a stiff harmonic drive; the plant substeps for it).
pub const MAX_GEAR_STIFFNESS: f64 = 1e7;
/// Largest gearbox damping, N m s/rad.
pub const MAX_GEAR_DAMPING: f64 = 1e5;

fn default_name() -> String {
    "unnamed".into()
}

/// Timing and integration.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// Simulated time, s.
    pub duration: f64,
    /// The drive's uptime when the run starts, s, finite and `>= 0` (default 0): its tick
    /// counter starts at `round(start_time / tick)` (the link's sequence numbers with it, mod
    /// 2^32). The motion starts with the run: the trajectory, the injected faults' `at`, the
    /// duration and the trace's times are all relative to the run's start.
    #[serde(default)]
    pub start_time: f64,
    /// Control tick, s.
    #[serde(default = "tick")]
    pub tick: f64,
    /// Velocity loop divider.
    #[serde(default = "four")]
    pub velocity_divider: u32,
    /// Position loop divider (also the arm-level rate).
    #[serde(default = "twenty")]
    pub position_divider: u32,
    /// RK4 substeps per tick, at least (default 1): the plant takes more where the bristle
    /// rule `a dt <= 0.5` or the tolerance asks for them.
    #[serde(default = "one_u32")]
    pub substeps: u32,
    /// Error tolerance of the plant's adaptive substeps, rad per tick (default 1e-14): each
    /// tick takes substeps until its embedded error estimate, the sum over its RK4 steps of
    /// `max(|dq|, h |dw|)` (angle and speed error of a step, `h` the tick), is within it
    /// (`plant::arm_plant`'s doc). Finite and at least [`MIN_TOLERANCE`].
    #[serde(default = "tolerance")]
    pub tolerance: f64,
    /// Seed of the sensor noise.
    #[serde(default = "one")]
    pub seed: u64,
    /// Write every n-th tick to the trace.
    #[serde(default = "twenty")]
    pub trace_decimation: u32,
}

fn tick() -> f64 {
    50e-6
}
fn four() -> u32 {
    4
}
fn one_u32() -> u32 {
    1
}
fn tolerance() -> f64 {
    crate::plant::arm_plant::DEFAULT_TOLERANCE
}
fn twenty() -> u32 {
    20
}
fn one() -> u64 {
    1
}

/// Arm model.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, tag = "model", rename_all = "kebab-case")]
pub enum ArmModel {
    /// The paper's coefficients (SPEC section 2). A struct variant without fields, so that
    /// serde refuses an unknown key beside `model = "paper"` (a unit variant of an internally
    /// tagged enum ignores them).
    Paper {},
    /// A rigid arm from physical parameters.
    Physical {
        /// Link masses, kg.
        mass: [f64; 2],
        /// Link lengths, m.
        length: [f64; 2],
        /// Joint-to-centre-of-mass distances, m.
        com: [f64; 2],
        /// Link inertias about their centres of mass, kg m^2.
        inertia: [f64; 2],
        /// Gravity, m/s^2.
        #[serde(default = "gravity")]
        gravity: f64,
    },
}

impl Default for ArmModel {
    /// The paper's arm.
    fn default() -> Self {
        Self::Paper {}
    }
}

fn gravity() -> f64 {
    9.8
}

/// Control structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Structure {
    /// Per-joint position cascades with computed-torque model feedforward.
    #[default]
    Cascade,
    /// Seed-1 eq. 11 computed torque at the position rate, joints in current mode.
    ComputedTorque,
}

/// Control section (any field may be omitted).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Control {
    /// Structure.
    #[serde(default)]
    pub structure: Structure,
    /// Current-loop bandwidth, Hz.
    pub current_bandwidth_hz: f64,
    /// Velocity-loop bandwidth, Hz.
    pub velocity_bandwidth_hz: f64,
    /// Position-loop bandwidth, Hz.
    pub position_bandwidth_hz: f64,
    /// Computed-torque error bandwidth ω (kp = ω^2, kv = 2ω), Hz.
    pub computed_torque_bandwidth_hz: f64,
    /// Encoder PLL bandwidth, rad/s.
    pub pll_bandwidth: f64,
    /// Position-mode following-error trip per joint, rad.
    pub following_error: PerJoint,
    /// Soft joint limits `±position_limit` per joint, rad.
    pub position_limit: PerJoint,
    /// The drive's winding-temperature protection (`[control.thermal]`, one table for both
    /// joints or `[shoulder, elbow]`); none by default.
    #[serde(default)]
    pub thermal: Option<PerJoint<ThermalProtection>>,
    /// Bandwidth of a disturbance observer in each drive (firmware-core's `dob`, at the
    /// velocity-loop rate), Hz, in `(0, 0.5 / (2 pi tick velocity_divider)]` (firmware-core's
    /// check); none by default. On the velocity loop in the cascade structure; on the current
    /// command in computed torque, told the model's part of the command and `q̇_d`.
    #[serde(default)]
    pub disturbance_observer_hz: Option<f64>,
    /// The encoder each joint's position loop closes on, `"motor"` (the default) or `"link"`
    /// (dual loop: position on the joint's `sensors.link_encoder_counts` encoder, velocity on
    /// the motor encoder), once for both joints or `[shoulder, elbow]`.
    #[serde(default = "motor_feedback")]
    pub position_feedback: PerJoint<PositionFeedback>,
    /// The payload the arm carries and the drive is told of (a point mass at the end of link
    /// 2, in the computed-torque model and in the plant), kg, in [0, 100]; 0 by default. One
    /// the drive is not told of is `plant.payload`.
    pub payload: f64,
}

/// The encoder a joint's position loop closes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PositionFeedback {
    /// The motor encoder, `theta_m / N`: a twisted gearbox's `tau / k` stays in the link.
    #[default]
    Motor,
    /// The link-side encoder, `q_link`.
    Link,
}

impl std::fmt::Display for PositionFeedback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Motor => "\"motor\"",
            Self::Link => "\"link\"",
        })
    }
}

fn motor_feedback() -> PerJoint<PositionFeedback> {
    PerJoint::Both(PositionFeedback::Motor)
}

impl Default for Control {
    fn default() -> Self {
        Self {
            structure: Structure::Cascade,
            current_bandwidth_hz: 1000.0,
            velocity_bandwidth_hz: 50.0,
            position_bandwidth_hz: 10.0,
            following_error: f64::from(JointDesign::SPEC_DEFAULT.following_error).into(),
            position_limit: f64::from(JointDesign::SPEC_DEFAULT.position_limits.1).into(),
            computed_torque_bandwidth_hz: 5.0,
            pll_bandwidth: 1000.0,
            thermal: None,
            disturbance_observer_hz: None,
            position_feedback: motor_feedback(),
            payload: 0.0,
        }
    }
}

fn check(cond: bool, field: &str, value: impl std::fmt::Display, what: &str) -> Result<(), String> {
    if cond {
        Ok(())
    } else {
        Err(format!("{field} = {value}: {what}"))
    }
}

fn positive(x: f64, field: &str) -> Result<(), String> {
    check(x.is_finite() && x > 0.0, field, x, "must be finite and > 0")
}

fn finite(x: f64, field: &str) -> Result<(), String> {
    check(x.is_finite(), field, x, "must be finite")
}

/// `x` survives the drive's f32: finite there, and not flushed to zero.
pub(crate) fn in_f32(x: f64) -> bool {
    let y = x as f32;
    y.is_finite() && (x == 0.0 || y != 0.0)
}

/// `v` for a message, each number as [`num`].
fn per_joint_text(v: &PerJoint) -> String {
    match v {
        PerJoint::Both(x) => num(*x),
        PerJoint::Each([a, b]) => format!("[{}, {}]", num(*a), num(*b)),
    }
}

/// The f32 check of [`in_f32`] on each joint's value of `v`.
fn per_joint_f32(v: &PerJoint, field: &str) -> Result<(), String> {
    for x in v.values() {
        check(
            in_f32(x),
            field,
            per_joint_text(v),
            "must be representable in the drive's f32 (magnitude in [1.2e-38, 3.4e38] or 0)",
        )?;
    }
    Ok(())
}

/// The smallest `simulation.tolerance`, rad: an angle of order 1 rad has an f64 spacing of
/// 2.2e-16, so a tighter tolerance is never met and every tick would take the plant's most
/// substeps (10 000: measured 1.74 ms a tick at 1e-300, against 1.3 µs at the default).
pub const MIN_TOLERANCE: f64 = 1e-16;

/// Most control ticks in one run: a billion (about 10 min of wall time at 600 ns a tick).
pub const MAX_TICKS: u64 = 1_000_000_000;
/// Largest trace file a run may write, bytes (4 GiB).
pub const MAX_TRACE_BYTES: u64 = 1 << 32;
/// The size of one trace row in the CSV, bytes (measured 310 on the default scenario).
pub const TRACE_ROW_BYTES: u64 = 310;
/// The coarsest current-ADC step accepted, as a fraction of `sensors.current_range`.
pub const MAX_ADC_STEP: f64 = 0.01;
/// The most a 16-bit encoder counter may move in one tick at the over-speed limit: half its
/// range, beyond which the difference of two readings aliases.
pub const MAX_COUNTS_PER_TICK: f64 = 32768.0;
/// Largest hard-stop contact stiffness, N m/rad: its natural frequency against the SPEC
/// reflected inertia (N^2 Jm = 0.366 kg m^2), 1.65e4 rad/s, is resolved by the plant's RK4 at
/// its 12.5 µs substep (omega h = 0.21, stable below 2.8).
pub const MAX_STOP_STIFFNESS: f64 = 1e8;
/// Largest hard-stop contact damping, N m s/rad: `c h / J` = 0.34 at the 12.5 µs substep.
pub const MAX_STOP_DAMPING: f64 = 1e4;
/// An injected bus voltage may rise to this multiple of `motor.bus_voltage`.
pub const MAX_BUS_FAULT_RATIO: f64 = 2.0;

impl Scenario {
    /// Control ticks in the run: `duration / tick`, rounded.
    pub fn ticks(&self) -> u64 {
        (self.simulation.duration / self.simulation.tick).round() as u64
    }

    /// The rows the run's trace records, `ticks / trace_decimation`.
    pub fn trace_rows(&self) -> u64 {
        self.ticks() / u64::from(self.simulation.trace_decimation)
    }

    /// The drive's tick count when the run starts: `start_time / tick`, rounded.
    pub fn start_tick(&self) -> u64 {
        (self.simulation.start_time / self.simulation.tick).round() as u64
    }

    /// The embedded default.
    pub fn default_scenario() -> Self {
        Self::from_toml(DEFAULT_TOML).unwrap_or_else(|e| panic!("embedded default scenario: {e}"))
    }

    /// Parse and validate.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        let s: Scenario = toml::from_str(text).map_err(|e| e.to_string())?;
        s.validate()?;
        Ok(s)
    }

    /// Read, parse and validate a file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Check every value that serde's types do not already constrain: the simulator's own
    /// fields here, the drive's through firmware-core's design
    /// ([`ArmDesign::config`](firmware_core::design::ArmDesign::config)), its errors named as
    /// this scenario's fields.
    pub fn validate(&self) -> Result<(), String> {
        self.validate_simulator()?;
        crate::runner::setup::Setup::new(self)?;
        self.anticogging_tables()?;
        Ok(())
    }

    /// The drives' anticogging tables, checked against the encoders.
    pub fn anticogging_tables(
        &self,
    ) -> Result<[Option<firmware_core::cogging::StackTable>; 2], String> {
        self.anticogging
            .tables(Joint::ALL.map(|j| self.sensors.encoder_counts.get(j)))
    }

    /// Check the simulator's own fields only (timing, plant effects, indices, injected faults).
    pub fn validate_simulator(&self) -> Result<(), String> {
        let s = &self.simulation;
        check(
            s.duration.is_finite() && s.duration > 0.0 && s.duration <= 3600.0,
            "simulation.duration",
            s.duration,
            "must be in (0, 3600] s",
        )?;
        check(
            s.tick.is_finite() && s.tick > 0.0 && s.tick <= 1e-2,
            "simulation.tick",
            s.tick,
            "must be in (0, 0.01] s",
        )?;
        check(
            s.start_time.is_finite() && s.start_time >= 0.0,
            "simulation.start_time",
            s.start_time,
            "must be finite and >= 0",
        )?;
        // 2^53 ticks: exact in f64, and no overflow of the u64 tick count
        let max_ticks = 2f64.powi(53);
        check(
            s.start_time / s.tick <= max_ticks,
            "simulation.start_time",
            s.start_time,
            &format!("must be at most 2^53 ticks ({:e} s)", max_ticks * s.tick),
        )?;
        for (v, f) in [
            (s.velocity_divider, "simulation.velocity_divider"),
            (s.position_divider, "simulation.position_divider"),
            (s.substeps, "simulation.substeps"),
            (s.trace_decimation, "simulation.trace_decimation"),
        ] {
            check(v >= 1, f, v, "must be >= 1")?;
        }
        check(
            s.substeps <= 1000,
            "simulation.substeps",
            s.substeps,
            "must be <= 1000",
        )?;
        check(
            s.tolerance.is_finite() && s.tolerance >= MIN_TOLERANCE,
            "simulation.tolerance",
            num(s.tolerance),
            "must be finite and >= 1e-16 (below it the estimate is f64 rounding and every tick \
             would take the most substeps)",
        )?;
        let ticks = s.duration / s.tick;
        check(
            ticks <= MAX_TICKS as f64,
            "simulation.tick",
            num(s.tick),
            &format!(
                "simulation.duration = {} s at this tick is {ticks:.3e} ticks, more than the \
                 limit of {MAX_TICKS:.0e}",
                s.duration
            ),
        )?;
        let rows = self.trace_rows();
        let trace = rows * TRACE_ROW_BYTES;
        check(
            trace <= MAX_TRACE_BYTES,
            "simulation.trace_decimation",
            s.trace_decimation,
            &format!(
                "the trace would be {:.1} GB ({} rows of about {TRACE_ROW_BYTES} bytes), over \
                 the limit of {:.1} GB: record fewer rows",
                trace as f64 / 1e9,
                rows,
                MAX_TRACE_BYTES as f64 / 1e9
            ),
        )?;
        let m = &self.motor;
        // finite: the plant takes them in f64 before the design sees them in f32
        positive(m.bus_voltage, "motor.bus_voltage")?;
        check(
            in_f32(m.bus_voltage),
            "motor.bus_voltage",
            num(m.bus_voltage),
            "must be representable in the drive's f32 (magnitude in [1.2e-38, 3.4e38])",
        )?;
        for (v, f) in [
            (&m.resistance, "motor.resistance"),
            (&m.inductance, "motor.inductance"),
            (&m.torque_constant, "motor.torque_constant"),
            (&m.back_emf_constant, "motor.back_emf_constant"),
            (&m.rotor_inertia, "motor.rotor_inertia"),
            (&m.viscous_friction, "motor.viscous_friction"),
            (&m.gear_ratio, "motor.gear_ratio"),
            (&m.current_limit, "motor.current_limit"),
            (&self.sensors.current_range, "sensors.current_range"),
        ] {
            per_joint_f32(v, f)?;
        }
        crate::sensors::Sensors::new(&self.sensors, s.seed)?;
        self.validate_drive_rules()?;
        for c in m.cogging.iter().flat_map(|c| c.values()) {
            for (k, h) in c.harmonics().iter().enumerate() {
                let at = |f: &str| format!("motor.cogging.harmonics[{k}].{f}");
                finite(h.amplitude, &at("amplitude"))?;
                finite(h.poles, &at("poles"))?;
                finite(h.phase, &at("phase"))?;
            }
        }
        for t in m.thermal.iter().flat_map(|t| t.values()) {
            positive(t.resistance, "motor.thermal.resistance")?;
            positive(t.capacitance, "motor.thermal.capacitance")?;
            finite(t.ambient, "motor.thermal.ambient")?;
            finite(t.alpha, "motor.thermal.alpha")?;
        }
        if let Some(f) = self.control.disturbance_observer_hz {
            // firmware-core's limit, g Δ <= 0.5 at the velocity-loop period Δ
            let period = s.tick * f64::from(s.velocity_divider);
            let g = std::f64::consts::TAU * f;
            let top = f64::from(DisturbanceObserver::max_bandwidth(period as f32))
                / std::f64::consts::TAU;
            check(
                f.is_finite()
                    && DisturbanceObserver::check_bandwidth(g as f32, period as f32).is_ok(),
                "control.disturbance_observer_hz",
                num(f),
                &format!("must be in (0, {top:.1}] Hz (0.5 / (2 pi velocity-loop period))"),
            )?;
        }
        // velocity-output filters sit on the velocity loop's output, which computed torque
        // (the drives in current mode) does not run; current-reference filters and the
        // observer act in current mode too
        if self.control.structure == Structure::ComputedTorque {
            for (k, f) in self.filters.iter() {
                check(
                    f.placement != Placement::VelocityOutput,
                    &format!("filters[{k}].placement"),
                    format!("\"{}\"", f.placement.name()),
                    "only with structure = \"cascade\" (computed torque runs no velocity \
                     loop): use placement = \"current-reference\"",
                )?;
            }
        }
        for j in Joint::ALL {
            let feedback = self.control.position_feedback;
            check(
                feedback.get(j) == PositionFeedback::Motor
                    || self.sensors.link_encoder_counts.get(j).is_some(),
                "control.position_feedback",
                feedback,
                &format!(
                    "the {j}'s position loop on the link needs sensors.link_encoder_counts.{j}"
                ),
            )?;
            if let Some(c) = self.compliance.get(j) {
                let field = |f: &str| format!("compliance.{j}.{f}");
                check(
                    c.stiffness.is_finite()
                        && c.stiffness > 0.0
                        && c.stiffness <= MAX_GEAR_STIFFNESS,
                    &field("stiffness"),
                    num(c.stiffness),
                    &format!("must be in (0, {MAX_GEAR_STIFFNESS:e}] N m/rad"),
                )?;
                check(
                    c.damping.is_finite() && c.damping >= 0.0 && c.damping <= MAX_GEAR_DAMPING,
                    &field("damping"),
                    num(c.damping),
                    &format!("must be in [0, {MAX_GEAR_DAMPING:e}] N m s/rad"),
                )?;
            }
        }
        for (k, c) in self.commands.iter().enumerate() {
            check(
                c.at.is_finite() && c.at >= 0.0,
                &format!("commands[{k}].at"),
                c.at,
                "must be finite and >= 0",
            )?;
        }
        for (k, f) in self.faults.iter().enumerate() {
            finite(f.at(), &format!("faults[{k}].at"))?;
            if let FaultInjection::BusUndervoltage { voltage, .. } = *f {
                let top = MAX_BUS_FAULT_RATIO * m.bus_voltage;
                check(
                    voltage.is_finite() && (0.0..=top).contains(&voltage),
                    &format!("faults[{k}].voltage"),
                    num(voltage),
                    &format!("must be in [0, {top}] V ({MAX_BUS_FAULT_RATIO} x motor.bus_voltage)"),
                )?;
            }
            if let FaultInjection::HardStop { stop, .. } = *f {
                let field = |name: &str| format!("faults[{k}].stop.{name}");
                finite(stop.position, &field("position"))?;
                check(
                    stop.stiffness.is_finite()
                        && stop.stiffness > 0.0
                        && stop.stiffness <= MAX_STOP_STIFFNESS,
                    &field("stiffness"),
                    num(stop.stiffness),
                    &format!("must be in (0, {MAX_STOP_STIFFNESS:e}] N m/rad"),
                )?;
                check(
                    stop.damping.is_finite()
                        && stop.damping >= 0.0
                        && stop.damping <= MAX_STOP_DAMPING,
                    &field("damping"),
                    num(stop.damping),
                    &format!("must be in [0, {MAX_STOP_DAMPING:e}] N m s/rad"),
                )?;
            }
            if let FaultInjection::CurrentOffset { offset, .. } = *f {
                finite(offset, &format!("faults[{k}].offset"))?;
            }
            if let FaultInjection::LinkLoss { silence, .. } = *f {
                check(
                    (0.0..=10.0).contains(&silence),
                    &format!("faults[{k}].silence"),
                    silence,
                    "must be in [0, 10] s",
                )?;
            }
        }
        Ok(())
    }

    /// The cross-field rules that protect the drive, in the scenario's own names (firmware-core's
    /// design would refuse most of them later, as its internal loop fields): per joint
    ///
    /// * the current PI's integral time `L / R` (its anti-windup tracking time) is at least one
    ///   tick, and its bandwidth exceeds the electrical pole `R / L` (the setpoint weight
    ///   `1 - R / (L wc)` in [0, 1]);
    /// * the ADC step is at most [`MAX_ADC_STEP`] of the current range (a coarser one reads 0 A
    ///   while the trip current flows);
    /// * the encoder counter moves at most [`MAX_COUNTS_PER_TICK`] in one tick at the
    ///   over-speed limit, `counts N w_top h / 2 pi` with `w_top = 0.95 V / (Ke N)` (more
    ///   aliases the 16-bit counter).
    fn validate_drive_rules(&self) -> Result<(), String> {
        let m = &self.motor;
        let h = self.simulation.tick;
        let wc = std::f64::consts::TAU * self.control.current_bandwidth_hz;
        let each = |v: &PerJoint| match v {
            PerJoint::Both(_) => String::new(),
            PerJoint::Each(_) => " (each joint)".to_string(),
        };
        for j in Joint::ALL {
            let (r, l) = (m.resistance.get(j), m.inductance.get(j));
            if !(r > 0.0 && l > 0.0) {
                continue; // firmware-core's design names these
            }
            check(
                wc.is_nan() || wc >= r / l,
                "motor.inductance",
                per_joint_text(&m.inductance),
                &format!(
                    "with motor.resistance = {r} gives an electrical pole R/L = {:.4e} rad/s ({j}) \
                     above the current loop's bandwidth 2 pi control.current_bandwidth_hz = \
                     {wc:.4e} rad/s",
                    r / l
                ),
            )?;
            check(
                l / r >= h,
                "simulation.tick",
                h,
                &format!(
                    "must not exceed the motor's electrical time constant L/R = {:.4e} s ({j}; \
                     motor.inductance / motor.resistance), the current loop's integral time",
                    l / r
                ),
            )?;
            let range = self.sensors.current_range.get(j);
            check(
                self.sensors.adc_resolution <= MAX_ADC_STEP * range,
                "sensors.adc_resolution",
                num(self.sensors.adc_resolution),
                &format!(
                    "must be at most {} % of sensors.current_range = {range} A ({j}): a coarser \
                     step reads 0 A while the over-current trip's current flows",
                    MAX_ADC_STEP * 100.0
                ),
            )?;
            let counts = f64::from(self.sensors.encoder_counts.get(j));
            let ke = m.back_emf_constant.get(j);
            if !(ke > 0.0 && ke.is_finite()) {
                continue; // firmware-core's design names it
            }
            let motor_top = firmware_core::design::OVERSPEED_RATIO as f64 * m.bus_voltage / ke;
            let per_tick = counts * motor_top * h / std::f64::consts::TAU;
            check(
                per_tick.is_nan() || per_tick < MAX_COUNTS_PER_TICK,
                "sensors.encoder_counts",
                self.sensors.encoder_counts,
                &format!(
                    "moves the 16-bit counter {per_tick:.4e} counts in one tick at the \
                     over-speed limit ({j}, {motor_top:.1} rad/s at the motor from \
                     motor.bus_voltage = {} and motor.back_emf_constant = {ke}): must be below \
                     {MAX_COUNTS_PER_TICK} (half its range) or the count aliases{}",
                    m.bus_voltage,
                    each(&m.back_emf_constant)
                ),
            )?;
        }
        Ok(())
    }
}
