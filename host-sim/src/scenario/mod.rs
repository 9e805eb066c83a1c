//! Scenarios: what `servo-sim run` simulates, as TOML (unknown keys rejected).
//!
//! The embedded default ([`Scenario::default_scenario`], `scenarios/default.toml`) is the first
//! seed's experiment: 10 s of a circle (centre (1.2, 0.4) m, radius 0.25 m, period 5 s) drawn by
//! the paper arm with SPEC motors (N = 100, 48 V, 20 A) and `stiff` LuGre joint friction.
//! [`Scenario::validate`] checks every value and names the field and value it rejects: the
//! simulator's own fields here, the drive's by firmware-core's design
//! ([`crate::runner::setup`]).

mod faults;
mod friction;
mod motor;
mod per_joint;
mod trajectory;

use firmware_core::design::JointDesign;
use firmware_core::joint::Joint;
use serde::{Deserialize, Serialize};

pub use faults::{CommandName, FaultInjection, HostCommand};
pub use friction::{Adaptation, CompensationKind, Friction, FrictionSet, IdentifiedFriction};
pub use motor::Motor;
pub use per_joint::{PerJoint, joint_index};
pub use trajectory::{ElbowArg, Trajectory};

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
}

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
    /// RK4 substeps per tick (at least; raised when the bristle dynamics need it).
    #[serde(default = "four")]
    pub substeps: u32,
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
fn twenty() -> u32 {
    20
}
fn one() -> u64 {
    1
}

/// Arm model.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, tag = "model", rename_all = "kebab-case")]
pub enum ArmModel {
    /// The paper's coefficients (SPEC section 2).
    #[default]
    Paper,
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

impl Scenario {
    /// Control ticks in the run: `duration / tick`, rounded.
    pub fn ticks(&self) -> u64 {
        (self.simulation.duration / self.simulation.tick).round() as u64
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
        Ok(())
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
        let m = &self.motor;
        // finite: the plant takes them in f64 before the design sees them in f32
        positive(m.bus_voltage, "motor.bus_voltage")?;
        for c in m.cogging.iter().flat_map(|c| c.values()) {
            finite(c.amplitude, "motor.cogging.amplitude")?;
            finite(c.poles, "motor.cogging.poles")?;
            finite(c.phase, "motor.cogging.phase")?;
        }
        for t in m.thermal.iter().flat_map(|t| t.values()) {
            positive(t.resistance, "motor.thermal.resistance")?;
            positive(t.capacitance, "motor.thermal.capacitance")?;
            finite(t.ambient, "motor.thermal.ambient")?;
            finite(t.alpha, "motor.thermal.alpha")?;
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
                check(
                    voltage.is_finite() && voltage >= 0.0,
                    &format!("faults[{k}].voltage"),
                    voltage,
                    "must be >= 0",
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
}
