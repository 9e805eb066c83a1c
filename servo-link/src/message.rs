//! The messages the frames carry, and how a [`Setup`] becomes the stack's configuration.
//!
//! Session: the host sends one [`Setup`]; the drive validates it with
//! [`Setup::servo_config`] + [`ArmServo::new`](firmware_core::servo::ArmServo::new) and answers a
//! [`SetupReply`] naming the refused field, if any. Then, once per control tick, the host sends
//! a [`MeasurementFrame`] with sequence number `k` and the drive answers the [`CommandFrame`]
//! of tick `k`. A measurement whose sequence is neither `k` (the next tick) nor `k − 1` (a
//! retransmission: the stored answer is sent again) is counted as late and refused.
//!
//! The setup carries the drive's primitive parameters (motor, bandwidths, limits, friction
//! model, arm, trajectory) rather than the derived gains: the host build and the firmware then
//! derive the same configuration by the same code.

use firmware_core::arm::kinematics::Elbow;
use firmware_core::arm::{Arm, ArmScalar};
use firmware_core::cascade::{CascadeConfig, Mode, Tuning};
use firmware_core::error::{ConfigError, ErrorKind};
use firmware_core::estimate::EncoderConfig;
use firmware_core::fault::{Fault, FaultConfig};
use firmware_core::friction::compensation::CompensationConfig;
use firmware_core::friction::lugre::{LugreParams, Scheme};
use firmware_core::friction::observer::{LevelAdaptationConfig, ObserverConfig};
use firmware_core::friction::{StaticFriction, Stribeck};
use firmware_core::motor::MotorParams;
use firmware_core::pid::{AntiWindup, Gains};
use firmware_core::servo::{ArmFriction, ArmServoConfig, ServoInputs, ServoOutputs, Structure};
use firmware_core::trajectory::{CircleParams, ReferenceConfig, Step};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::frame::Stats;

/// Half-width of the static friction model's linear band around zero speed, rad/s.
pub const STATIC_BAND: f32 = 1e-3;
/// Clearance of a circle from the workspace boundary, m.
pub const CIRCLE_MARGIN: f32 = 0.02;

/// SPEC motor parameters (SI: Ω, H, N m/A, V s/rad, kg m², N m s/rad, gear ratio).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct MotorSetup {
    pub resistance: f32,
    pub inductance: f32,
    pub torque_constant: f32,
    pub back_emf_constant: f32,
    pub rotor_inertia: f32,
    pub viscous_friction: f32,
    pub gear_ratio: f32,
}

impl From<MotorParams> for MotorSetup {
    fn from(m: MotorParams) -> Self {
        Self {
            resistance: m.resistance,
            inductance: m.inductance,
            torque_constant: m.torque_constant,
            back_emf_constant: m.back_emf_constant,
            rotor_inertia: m.rotor_inertia,
            viscous_friction: m.viscous_friction,
            gear_ratio: m.gear_ratio,
        }
    }
}

impl From<MotorSetup> for MotorParams {
    fn from(m: MotorSetup) -> Self {
        Self {
            resistance: m.resistance,
            inductance: m.inductance,
            torque_constant: m.torque_constant,
            back_emf_constant: m.back_emf_constant,
            rotor_inertia: m.rotor_inertia,
            viscous_friction: m.viscous_friction,
            gear_ratio: m.gear_ratio,
        }
    }
}

/// A LuGre parameter set (N m, rad, s); `damping_velocity` ≤ 0 means none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct LugreSetup {
    pub sigma0: f32,
    pub sigma1: f32,
    pub sigma2: f32,
    pub coulomb: f32,
    pub stiction: f32,
    pub stribeck_velocity: f32,
    pub alpha: f32,
    pub damping_velocity: f32,
}

impl From<LugreParams> for LugreSetup {
    fn from(p: LugreParams) -> Self {
        Self {
            sigma0: p.sigma0,
            sigma1: p.sigma1,
            sigma2: p.sigma2,
            coulomb: p.curve.coulomb,
            stiction: p.curve.stiction,
            stribeck_velocity: p.curve.stribeck_velocity,
            alpha: p.curve.alpha,
            damping_velocity: p.damping_velocity.unwrap_or(0.0),
        }
    }
}

impl From<LugreSetup> for LugreParams {
    fn from(p: LugreSetup) -> Self {
        Self {
            sigma0: p.sigma0,
            sigma1: p.sigma1,
            sigma2: p.sigma2,
            curve: Stribeck {
                coulomb: p.coulomb,
                stiction: p.stiction,
                stribeck_velocity: p.stribeck_velocity,
                alpha: p.alpha,
            },
            damping_velocity: (p.damping_velocity > 0.0).then_some(p.damping_velocity),
        }
    }
}

/// Which loop a gain override replaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum LoopSetup {
    Current,
    Velocity,
    Position,
}

/// Ideal-form gains replacing one loop's design: `kp`, `ti` (s, ≤ 0 for no integral), `td` (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct GainSetup {
    pub joint: u8,
    pub loop_kind: LoopSetup,
    pub kp: f32,
    pub ti: f32,
    pub td: f32,
}

/// Friction compensation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum CompensationSetup {
    None,
    Static,
    Lugre,
}

/// The reference (rad, m, s), in scalar `T` (`f32` on the link; the host also builds it in
/// `f64` for its truth reference).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum ReferenceSetup<T> {
    Circle {
        centre: [T; 2],
        radius: T,
        period: T,
        start_phase: T,
        ramp_time: T,
        /// Elbow branch: `true` for positive `q2`.
        elbow_positive: bool,
    },
    Step {
        from: [T; 2],
        to: [T; 2],
        at: T,
    },
    MinimumJerk {
        from: [T; 2],
        to: [T; 2],
        start: T,
        duration: T,
    },
}

/// Everything the drive needs to build its two-joint stack.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    /// Control tick, s.
    pub tick_period: f32,
    /// Velocity-loop divider.
    pub velocity_divider: u32,
    /// Position-loop and arm-task divider.
    pub position_divider: u32,
    /// Motor and gearbox, both joints.
    pub motor: MotorSetup,
    /// Current-loop limit, A.
    pub current_limit: f32,
    /// Nominal bus voltage, V (voltage limit of the current loop).
    pub bus_voltage: f32,
    /// Joint speed limit of the position loop, rad/s.
    pub velocity_limit: f32,
    /// Loop bandwidths: current, velocity, position, rad/s.
    pub bandwidth: [f32; 3],
    /// Inertia each joint's velocity loop is designed for, kg m².
    pub joint_inertia: [f32; 2],
    /// Fault thresholds, both joints.
    pub faults: FaultSetup,
    /// Gain overrides (at most six: three loops of two joints).
    pub gains: [Option<GainSetup>; 6],
    /// Control structure: `true` for computed torque, `false` for the cascade.
    pub computed_torque: bool,
    /// Computed-torque bandwidth, rad/s (`Kp = ω²`, `Kv = 2ω`).
    pub computed_torque_bandwidth: f32,
    /// Friction compensation and its model per joint (`None`: no model for that joint).
    pub compensation: CompensationSetup,
    /// LuGre observer gain k, 1/s.
    pub observer_gain: f32,
    /// Friction model per joint.
    pub friction_model: [Option<LugreSetup>; 2],
    /// Friction-level adaptation of the LuGre compensation (computed torque): γ (1/(N m rad)),
    /// λ (1/s), θ_max, θ(0).
    pub friction_adaptation: Option<[f32; 4]>,
    /// Encoder counts per motor revolution (counter 16 bits).
    pub encoder_counts: u32,
    /// Encoder PLL bandwidth, rad/s.
    pub pll_bandwidth: f32,
    /// Joint angles at the encoders' zero, rad.
    pub origin: [f32; 2],
    /// Arm coefficients `p1..p4` (kg m²), gravity `g1, g2` (N m), lengths `a1, a2` (m).
    pub arm: ([f32; 4], [f32; 2], [f32; 2]),
    /// The reference.
    pub reference: ReferenceSetup<f32>,
}

/// [`FaultConfig`] as sent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct FaultSetup {
    pub current_trip: f32,
    pub current_sustained: f32,
    pub sustained_ticks: u32,
    pub following_error: f32,
    pub overspeed: f32,
    pub bus_voltage: (f32, f32),
    pub position_limits: (f32, f32),
}

impl From<FaultSetup> for FaultConfig {
    fn from(f: FaultSetup) -> Self {
        Self {
            current_trip: f.current_trip,
            current_sustained: f.current_sustained,
            sustained_ticks: f.sustained_ticks,
            following_error: f.following_error,
            overspeed: f.overspeed,
            bus_voltage: f.bus_voltage,
            position_limits: f.position_limits,
        }
    }
}

impl Setup {
    /// The stack's configuration: [`CascadeConfig::tuned`] per joint from the bandwidths, then
    /// the gain overrides (ideal form; back-calculation anti-windup with `Tt = max(Ti, 20 h)`,
    /// clamping without integral; a current-loop override uses setpoint weight 1), the
    /// compensation (inside each cascade for the cascade structure, in the arm task for
    /// computed torque), the encoders, the arm with the reflected rotor inertia `Jm N²` and the
    /// reference. Validation of the result is [`ArmServo::new`](firmware_core::servo::ArmServo::new)'s.
    pub fn servo_config(&self) -> Result<ArmServoConfig, ConfigError> {
        let m = &self.motor;
        let motor = MotorParams::from(*m);
        motor.validate().map_err(|e| e.within("motor"))?;
        let h = self.tick_period;
        let structure = if self.computed_torque {
            Structure::ComputedTorque
        } else {
            Structure::Cascade
        };
        let [wc, wv, wp] = self.bandwidth;
        let models = self.friction_model.map(|m| m.map(LugreParams::from));
        let drive = |j: usize, joint_inertia: f32, model: Option<LugreParams>| {
            let tuning = Tuning {
                current_bandwidth: wc,
                velocity_bandwidth: wv,
                position_bandwidth: wp,
                joint_inertia,
                current_limit: self.current_limit,
                velocity_limit: self.velocity_limit,
                voltage_limit: self.bus_voltage,
            };
            let mut cfg = CascadeConfig::tuned(&motor, &tuning, h, self.faults.into());
            for g in self
                .gains
                .iter()
                .flatten()
                .filter(|g| usize::from(g.joint) == j)
            {
                let pid = match g.loop_kind {
                    LoopSetup::Current => &mut cfg.current_loop,
                    LoopSetup::Velocity => &mut cfg.velocity_loop,
                    LoopSetup::Position => &mut cfg.position_loop,
                };
                let ti = if g.ti > 0.0 { g.ti } else { f32::INFINITY };
                pid.gains = Gains::Ideal {
                    kp: g.kp,
                    ti,
                    td: g.td,
                };
                pid.anti_windup = if ti.is_finite() {
                    AntiWindup::BackCalculation {
                        tracking_time: if ti > 20.0 * h { ti } else { 20.0 * h },
                    }
                } else {
                    AntiWindup::Clamping
                };
                if g.loop_kind == LoopSetup::Current {
                    // the setpoint weight cancels R i_ref for the bandwidth design only
                    pid.setpoint_weight = 1.0;
                }
            }
            cfg.velocity_divider = self.velocity_divider;
            cfg.position_divider = self.position_divider;
            cfg.friction = match (structure, self.compensation, model) {
                (Structure::Cascade, CompensationSetup::Lugre, Some(p)) => {
                    CompensationConfig::lugre(p, self.observer_gain)
                }
                (Structure::Cascade, CompensationSetup::Static, Some(p)) => {
                    CompensationConfig::static_model(static_model(&p))
                }
                _ => CompensationConfig::None,
            };
            cfg
        };
        let friction = models.map(|model| match (self.compensation, model) {
            (CompensationSetup::Lugre, Some(p)) => ArmFriction::Lugre {
                observer: ObserverConfig {
                    params: p,
                    gain: self.observer_gain,
                    scheme: Scheme::default(),
                },
                adaptation: self
                    .friction_adaptation
                    .map(|[gain, lambda, max, initial]| LevelAdaptationConfig {
                        gain,
                        lambda,
                        max,
                        initial,
                    }),
            },
            (CompensationSetup::Static, Some(p)) => ArmFriction::Static(static_model(&p)),
            _ => ArmFriction::None,
        });
        let encoder = EncoderConfig {
            counts_per_rev: self.encoder_counts,
            counter_bits: 16,
            ratio: m.gear_ratio,
            bandwidth: self.pll_bandwidth,
            sample_time: h,
        };
        let (p, g, a) = self.arm;
        let reflected = motor.reflected_inertia();
        let arm = Arm::from_coefficients(p, g, a)
            .and_then(|arm| arm.with_reflected_inertia([reflected; 2]))
            .map_err(|e| e.within("arm"))?;
        let w = self.computed_torque_bandwidth;
        if !(w.is_finite() && w > 0.0) {
            return Err(ConfigError::new(
                ErrorKind::NonPositive,
                "computed_torque_bandwidth",
            ));
        }
        Ok(ArmServoConfig {
            drives: [
                drive(0, self.joint_inertia[0], models[0]),
                drive(1, self.joint_inertia[1], models[1]),
            ],
            encoders: [encoder; 2],
            origin: self.origin,
            arm,
            reference: self.reference.config(),
            structure,
            computed_torque_gains: ([w * w; 2], [2.0 * w; 2]),
            friction,
        })
    }
}

/// The static model the compensation uses: the LuGre set's steady-state Stribeck curve plus
/// its viscous term, linear within ±[`STATIC_BAND`].
pub fn static_model(p: &LugreParams) -> StaticFriction {
    StaticFriction::Stribeck {
        curve: p.curve,
        viscous: p.sigma2,
        band: STATIC_BAND,
    }
}

impl<T: ArmScalar> ReferenceSetup<T> {
    /// The same reference with every number converted by `f`.
    pub fn map<U>(&self, f: impl Fn(T) -> U) -> ReferenceSetup<U> {
        match *self {
            Self::Circle {
                centre,
                radius,
                period,
                start_phase,
                ramp_time,
                elbow_positive,
            } => ReferenceSetup::Circle {
                centre: [f(centre[0]), f(centre[1])],
                radius: f(radius),
                period: f(period),
                start_phase: f(start_phase),
                ramp_time: f(ramp_time),
                elbow_positive,
            },
            Self::Step { from, to, at } => ReferenceSetup::Step {
                from: [f(from[0]), f(from[1])],
                to: [f(to[0]), f(to[1])],
                at: f(at),
            },
            Self::MinimumJerk {
                from,
                to,
                start,
                duration,
            } => ReferenceSetup::MinimumJerk {
                from: [f(from[0]), f(from[1])],
                to: [f(to[0]), f(to[1])],
                start: f(start),
                duration: f(duration),
            },
        }
    }

    /// As the firmware's reference configuration (a circle keeps [`CIRCLE_MARGIN`] from the
    /// workspace boundary).
    pub fn config(&self) -> ReferenceConfig<T> {
        let v = |a: [T; 2]| Vector2::new(a[0], a[1]);
        match *self {
            Self::Circle {
                centre,
                radius,
                period,
                start_phase,
                ramp_time,
                elbow_positive,
            } => ReferenceConfig::Circle(CircleParams {
                centre,
                radius,
                period,
                start_phase,
                ramp_time,
                elbow: if elbow_positive {
                    Elbow::Positive
                } else {
                    Elbow::Negative
                },
                margin: nalgebra::convert(f64::from(CIRCLE_MARGIN)),
            }),
            Self::Step { from, to, at } => ReferenceConfig::Step(Step {
                from: v(from),
                to: v(to),
                at,
            }),
            Self::MinimumJerk {
                from,
                to,
                start,
                duration,
            } => ReferenceConfig::MinimumJerk {
                from: v(from),
                to: v(to),
                start,
                duration,
            },
        }
    }
}

/// A refused setup: the error's kind (as [`ErrorKind`]'s index), scope and field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SetupError<'a> {
    /// 0 non-finite, 1 non-positive, 2 negative, 3 out of range, 4 inverted range.
    pub kind: u8,
    /// The sub-configuration.
    pub scope: &'a str,
    /// The field.
    pub field: &'a str,
}

impl From<ConfigError> for SetupError<'static> {
    fn from(e: ConfigError) -> Self {
        Self {
            kind: e.kind as u8,
            scope: e.scope,
            field: e.field,
        }
    }
}

/// The drive's answer to a [`Setup`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SetupReply<'a> {
    /// `Ok` when the stack was built, else the refused field.
    #[serde(borrow)]
    pub result: Result<(), SetupError<'a>>,
}

/// One tick's samples, host → drive.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MeasurementFrame {
    /// Tick number, from 1.
    pub seq: u32,
    /// Encoder counter registers.
    pub encoder: [u16; 2],
    /// Armature currents, A.
    pub current: [f32; 2],
    /// Bus voltage, V.
    pub bus_voltage: f32,
}

/// One tick's commands, drive → host.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct CommandFrame {
    /// The measurement's sequence number this answers.
    pub seq: u32,
    /// PWM duty per axis, [-1, 1].
    pub duty: [f32; 2],
    /// [`Mode::code`] per axis.
    pub mode: [u8; 2],
    /// [`Fault::code`] per axis, 0 for none.
    pub fault: [u8; 2],
    /// Decoded joint angle, rad, and PLL speed, rad/s, per axis.
    pub position: [f32; 2],
    /// PLL joint speed, rad/s.
    pub velocity: [f32; 2],
    /// Friction estimate, N m.
    pub friction: [f32; 2],
    /// The drive's receive counters.
    pub link: Stats,
    /// Measurements refused as late (sequence out of order).
    pub late: u32,
    /// Frames with a good CRC refused: payload not a valid message, or a kind the drive does
    /// not take.
    pub malformed: u32,
}

impl CommandFrame {
    /// The mode of axis `j`.
    pub fn mode(&self, j: usize) -> Option<Mode> {
        self.mode.get(j).and_then(|&c| Mode::from_code(c))
    }

    /// The fault of axis `j`.
    pub fn fault(&self, j: usize) -> Option<Fault> {
        self.fault.get(j).and_then(|&c| Fault::from_code(c))
    }
}

impl From<&MeasurementFrame> for ServoInputs {
    fn from(m: &MeasurementFrame) -> Self {
        Self {
            encoder: m.encoder.map(u32::from),
            current: m.current,
            bus_voltage: m.bus_voltage,
        }
    }
}

impl CommandFrame {
    /// The answer to measurement `seq` from the stack's outputs (`link`, `late`: the drive's
    /// receive counters).
    pub fn from_outputs(
        seq: u32,
        o: &ServoOutputs,
        link: Stats,
        late: u32,
        malformed: u32,
    ) -> Self {
        let [c0, c1] = &o.commands;
        let [m0, m1] = &o.measurements;
        Self {
            seq,
            duty: [c0.duty, c1.duty],
            mode: [c0.mode.code(), c1.mode.code()],
            fault: [c0.fault, c1.fault].map(|f| f.map_or(0, Fault::code)),
            position: [m0.position, m1.position],
            velocity: [m0.velocity.unwrap_or(0.0), m1.velocity.unwrap_or(0.0)],
            friction: o.friction,
            link,
            late,
            malformed,
        }
    }
}
