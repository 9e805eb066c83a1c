//! Scenarios: what `servo-sim run` simulates, as TOML (unknown keys rejected).
//!
//! The embedded default ([`Scenario::default_scenario`], `scenarios/default.toml`) is the first
//! seed's experiment: 10 s of a circle (centre (1.2, 0.4) m, radius 0.25 m, period 5 s) drawn by
//! the paper arm with SPEC motors (N = 100, 48 V, 20 A) and `stiff` LuGre joint friction.
//! [`Scenario::validate`] checks every value and names the field and value it rejects: the
//! simulator's own fields here, the drive's by firmware-core's design
//! ([`crate::runner::setup`]).

mod per_joint;

use firmware_core::joint::Joint;
use firmware_core::motor::MotorParams;
use serde::{Deserialize, Serialize};

pub use per_joint::PerJoint;

use crate::plant::arm_plant::{Cogging, HardStop, Thermal};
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
    /// Joint index, 0 or 1.
    pub joint: usize,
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

/// Motor and gearbox parameters (SPEC defaults; any field may be omitted). Each drive
/// parameter is one number for both joints or an array `[shoulder, elbow]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Motor {
    /// Ohm.
    pub resistance: PerJoint,
    /// H.
    pub inductance: PerJoint,
    /// N m/A.
    pub torque_constant: PerJoint,
    /// V s/rad.
    pub back_emf_constant: PerJoint,
    /// kg m^2.
    pub rotor_inertia: PerJoint,
    /// N m s/rad (motor side).
    pub viscous_friction: PerJoint,
    /// Gear ratio.
    pub gear_ratio: PerJoint,
    /// Bus voltage, V (one bus feeds both bridges).
    pub bus_voltage: f64,
    /// Current limit, A.
    pub current_limit: PerJoint,
    /// Cogging, if any (both motors).
    pub cogging: Option<Cogging>,
    /// Winding thermal model, if any (both motors).
    pub thermal: Option<Thermal>,
}

impl Motor {
    /// Joint `j`'s motor and gearbox as firmware-core's parameters (f32).
    pub fn params(&self, j: Joint) -> MotorParams {
        let f = |p: &PerJoint| p.get(j) as f32;
        MotorParams {
            resistance: f(&self.resistance),
            inductance: f(&self.inductance),
            torque_constant: f(&self.torque_constant),
            back_emf_constant: f(&self.back_emf_constant),
            rotor_inertia: f(&self.rotor_inertia),
            viscous_friction: f(&self.viscous_friction),
            gear_ratio: f(&self.gear_ratio),
        }
    }

    /// Joint `j`'s joint torque per ampere `N Kt`, N m/A.
    pub fn joint_torque_constant(&self, j: Joint) -> f64 {
        self.gear_ratio.get(j) * self.torque_constant.get(j)
    }
}

impl Default for Motor {
    /// firmware-core's [`MotorParams::SPEC_DEFAULT`], 48 V, 20 A.
    fn default() -> Self {
        let m = MotorParams::SPEC_DEFAULT;
        let both = |x: f32| PerJoint::Both(x.into());
        Self {
            resistance: both(m.resistance),
            inductance: both(m.inductance),
            torque_constant: both(m.torque_constant),
            back_emf_constant: both(m.back_emf_constant),
            rotor_inertia: both(m.rotor_inertia),
            viscous_friction: both(m.viscous_friction),
            gear_ratio: both(m.gear_ratio),
            bus_voltage: 48.0,
            current_limit: PerJoint::Both(20.0),
            cogging: None,
            thermal: None,
        }
    }
}

/// A named friction set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionSet {
    /// No friction.
    None,
    /// The first seed's joint set (soft bristles).
    Paper,
    /// The paper's levels with sigma0 = 1e4 N m/rad.
    Stiff,
}

/// Friction compensation in the firmware.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CompensationKind {
    /// None.
    None,
    /// Static Stribeck model on the reference velocity.
    Static,
    /// LuGre observer.
    Lugre,
}

/// Friction section.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// The plant's joint friction.
    pub plant: FrictionSet,
    /// The friction set the firmware's compensation assumes (default: the plant's, or `stiff`
    /// for a friction-free plant).
    pub model: Option<FrictionSet>,
    /// Compensation.
    pub compensation: CompensationKind,
    /// LuGre observer gain k, 1/s.
    #[serde(default = "gain")]
    pub observer_gain: f64,
    /// Per-joint parameter sets (e.g. from `servo-sim identify`) that replace `model` for the
    /// compensation of that joint.
    #[serde(default)]
    pub identified: Vec<IdentifiedFriction>,
    /// On-line adaptation of the friction level of the LuGre compensation (computed-torque
    /// structure); none if absent.
    #[serde(default)]
    pub adaptation: Option<Adaptation>,
}

/// Friction-level adaptation: `dθ/dt = -gain (ė + lambda e) F̂`, `θ ∈ [0, max]` from `initial`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Adaptation {
    /// γ, 1/(N m rad).
    pub gain: f64,
    /// λ, 1/s.
    pub lambda: f64,
    /// θ_max.
    #[serde(default = "two")]
    pub max: f64,
    /// θ(0).
    #[serde(default = "unit")]
    pub initial: f64,
}

fn two() -> f64 {
    2.0
}

fn unit() -> f64 {
    1.0
}

/// A joint's LuGre parameters, as `servo-sim identify` writes them.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedFriction {
    /// Joint index.
    pub joint: usize,
    /// sigma0.
    pub sigma0: f64,
    /// sigma1.
    pub sigma1: f64,
    /// sigma2.
    pub sigma2: f64,
    /// Fc.
    pub coulomb: f64,
    /// Fs.
    pub stiction: f64,
    /// vs.
    pub stribeck_velocity: f64,
}

impl IdentifiedFriction {
    /// Joint `joint`'s entry for `p` (alpha 2 and constant damping, as `identify` fits them).
    pub fn from_params(joint: usize, p: &firmware_core::friction::lugre::LugreParams) -> Self {
        let c = &p.curve;
        Self {
            joint,
            sigma0: p.sigma0.into(),
            sigma1: p.sigma1.into(),
            sigma2: p.sigma2.into(),
            coulomb: c.coulomb.into(),
            stiction: c.stiction.into(),
            stribeck_velocity: c.stribeck_velocity.into(),
        }
    }

    /// As firmware-core parameters.
    pub fn params(&self) -> firmware_core::friction::lugre::LugreParams {
        firmware_core::friction::lugre::LugreParams {
            sigma0: self.sigma0 as f32,
            sigma1: self.sigma1 as f32,
            sigma2: self.sigma2 as f32,
            curve: firmware_core::friction::Stribeck {
                coulomb: self.coulomb as f32,
                stiction: self.stiction as f32,
                stribeck_velocity: self.stribeck_velocity as f32,
                alpha: 2.0,
            },
            damping_velocity: None,
        }
    }
}

fn gain() -> f64 {
    10.0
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
}

impl Default for Control {
    fn default() -> Self {
        Self {
            structure: Structure::Cascade,
            current_bandwidth_hz: 1000.0,
            velocity_bandwidth_hz: 50.0,
            position_bandwidth_hz: 10.0,
            computed_torque_bandwidth_hz: 5.0,
            pll_bandwidth: 1000.0,
        }
    }
}

/// Elbow branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ElbowArg {
    /// sin q2 >= 0.
    #[default]
    Positive,
    /// sin q2 <= 0.
    Negative,
}

/// Reference trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "kebab-case")]
pub enum Trajectory {
    /// Task-space circle.
    Circle {
        /// Centre, m.
        centre: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Period, s.
        period: f64,
        /// Start phase, rad.
        #[serde(default)]
        start_phase: f64,
        /// Ramp-in time, s.
        #[serde(default = "ramp")]
        ramp_time: f64,
        /// Elbow branch.
        #[serde(default)]
        elbow: ElbowArg,
    },
    /// Joint-space step.
    Step {
        /// Start (and hold before `at`), rad.
        from: [f64; 2],
        /// Target, rad.
        to: [f64; 2],
        /// Time of the step, s.
        at: f64,
    },
    /// Joint-space minimum-jerk move.
    MinJerk {
        /// Start, rad.
        from: [f64; 2],
        /// Target, rad.
        to: [f64; 2],
        /// Start time, s.
        start: f64,
        /// Duration, s.
        duration: f64,
    },
}

fn ramp() -> f64 {
    1.0
}

/// A fault injected at a time.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "kebab-case")]
pub enum FaultInjection {
    /// Joint's encoder stops counting.
    EncoderFreeze {
        /// Joint index, 0 or 1.
        joint: usize,
        /// Time, s.
        at: f64,
    },
    /// A step offset on the joint's current sensor.
    CurrentOffset {
        /// Joint index.
        joint: usize,
        /// Time, s.
        at: f64,
        /// Offset, A.
        offset: f64,
    },
    /// A hard stop appears in the joint's path (stall).
    HardStop {
        /// Joint index.
        joint: usize,
        /// Time, s.
        at: f64,
        /// The stop, relative to the joint angle at `at` (rad) and its direction.
        stop: HardStop,
    },
    /// The bus voltage drops.
    BusUndervoltage {
        /// Time, s.
        at: f64,
        /// New bus voltage, V.
        voltage: f64,
    },
}

impl FaultInjection {
    /// Injection time, s.
    pub fn at(&self) -> f64 {
        match *self {
            Self::EncoderFreeze { at, .. }
            | Self::CurrentOffset { at, .. }
            | Self::HardStop { at, .. }
            | Self::BusUndervoltage { at, .. } => at,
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
        if let Some(c) = m.cogging {
            finite(c.amplitude, "motor.cogging.amplitude")?;
            finite(c.poles, "motor.cogging.poles")?;
            finite(c.phase, "motor.cogging.phase")?;
        }
        if let Some(t) = m.thermal {
            positive(t.resistance, "motor.thermal.resistance")?;
            positive(t.capacitance, "motor.thermal.capacitance")?;
            finite(t.ambient, "motor.thermal.ambient")?;
            finite(t.alpha, "motor.thermal.alpha")?;
        }
        for (k, f) in self.friction.identified.iter().enumerate() {
            check(
                f.joint < 2,
                &format!("friction.identified[{k}].joint"),
                f.joint,
                "must be 0 or 1",
            )?;
        }
        for (k, g) in self.gains.iter().enumerate() {
            check(
                g.joint < 2,
                &format!("gains[{k}].joint"),
                g.joint,
                "must be 0 or 1",
            )?;
        }
        for (k, f) in self.faults.iter().enumerate() {
            finite(f.at(), &format!("faults[{k}].at"))?;
            match *f {
                FaultInjection::EncoderFreeze { joint, .. }
                | FaultInjection::CurrentOffset { joint, .. }
                | FaultInjection::HardStop { joint, .. } => {
                    check(
                        joint < 2,
                        &format!("faults[{k}].joint"),
                        joint,
                        "must be 0 or 1",
                    )?;
                }
                FaultInjection::BusUndervoltage { voltage, .. } => {
                    check(
                        voltage.is_finite() && voltage >= 0.0,
                        &format!("faults[{k}].voltage"),
                        voltage,
                        "must be >= 0",
                    )?;
                }
            }
            if let FaultInjection::CurrentOffset { offset, .. } = *f {
                finite(offset, &format!("faults[{k}].offset"))?;
            }
        }
        Ok(())
    }
}
