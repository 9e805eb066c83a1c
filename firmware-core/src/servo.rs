//! The two-joint servo stack: everything a two-axis arm drive runs in one control tick.
//!
//! [`ArmServo::tick`] takes the raw samples of one tick (two encoder counters, two phase
//! currents, the bus voltage) and returns both axes' commands:
//!
//! 1. encoders: wrap-safe count decoding and the tracking PLL, `q = q0 + θ_m / N`;
//! 2. every `position_divider` ticks, the arm task at `t_k = k h` (`k` = 1 for the first tick):
//!    the reference `r(t_k)` and
//!    * [`Structure::Cascade`]: position, velocity and the model torque
//!      `τ_ff = D(q_d) q̈_d + C(q_d, q̇_d) q̇_d + g(q_d)` as each joint's position-mode setpoint;
//!    * [`Structure::ComputedTorque`]: eq. 11 of the first seed,
//!      `τ = D(q)(q̈_d + Kv ė + Kp e) + C q̇ + g + F̂` with `F̂` from a LuGre observer or a static
//!      model (per joint), sent to each drive's current loop as `i_ref = τ / (N Kt)`;
//! 3. both [`Cascade`]s;
//! 4. the supervisor: a fault on one axis withdraws the other's command in the same tick and
//!    disables it (one joint alone cannot hold the arm's motion).
//!
//! [`ArmServo::fault_reset`] re-arms the joints whose fault's cause is gone and names the ones
//! still present.
//!
//! O(1), fixed memory, no panics; construction validates everything.
//!
//! Time is a 64-bit count of ticks since power-up (it does not wrap: 29 million years at
//! 20 kHz); the reference is sampled at the integer tick count since it started
//! ([`TickReference`]: a circle's phase is a 64-bit fraction of a turn, exact at any count),
//! so only bounded quantities reach f32 and the arm behaves the same after any uptime.

use nalgebra::Vector2;

use crate::arm::Arm;
use crate::arm::computed_torque::{ComputedTorque, JointReference};
use crate::cascade::{Cascade, CascadeConfig, Command, Measurement, Mode, Setpoint};
use crate::error::{ConfigError, ErrorKind, check};
use crate::estimate::{Encoder, EncoderConfig};
use crate::fault::Fault;
use crate::friction::StaticFriction;
use crate::friction::adaptation::{LevelAdaptation, LevelAdaptationConfig};
use crate::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
use crate::joint::Joint;
use crate::trajectory::{ReferenceConfig, TickReference};

/// How the arm-level controller drives the two axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Structure {
    /// Each axis in position mode with velocity and model-torque feedforward.
    Cascade,
    /// Eq. 11 computed torque at the position rate; the axes run their current loops only.
    ComputedTorque,
}

/// Joint friction estimate added to the computed torque ([`Structure::ComputedTorque`] only;
/// the cascade structure compensates inside each [`Cascade`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ArmFriction {
    /// No friction term.
    None,
    /// A static model evaluated at the reference velocity.
    Static(StaticFriction),
    /// The LuGre observer, driven by the measured velocity and the position error, updated at
    /// the position rate; with `adaptation`, its force is scaled by an adapted friction level
    /// ([`LevelAdaptation`]).
    Lugre {
        /// The observer.
        observer: ObserverConfig,
        /// Friction-level adaptation, if any.
        adaptation: Option<LevelAdaptationConfig>,
    },
}

/// Configuration of the whole stack (no `defmt::Format`: nalgebra's vectors have none).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ArmServoConfig {
    /// Each joint's drive (its `tick_period` is the stack's tick, its `position_divider` the
    /// arm task's divider).
    pub drives: [CascadeConfig; 2],
    /// Each joint's encoder (motor shaft).
    pub encoders: [EncoderConfig; 2],
    /// Joint angles at which the encoders read zero, rad (homing).
    pub origin: [f32; 2],
    /// Arm model with the reflected rotor inertia.
    pub arm: Arm<f32>,
    /// The reference the arm follows.
    pub reference: ReferenceConfig<f32>,
    /// Control structure.
    pub structure: Structure,
    /// Computed-torque gains `Kp` (1/s^2) and `Kv` (1/s) per joint.
    pub computed_torque_gains: ([f32; 2], [f32; 2]),
    /// Friction terms for [`Structure::ComputedTorque`].
    pub friction: [ArmFriction; 2],
}

/// The raw samples of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ServoInputs {
    /// Each encoder's counter register as read (only the configured counter bits are used).
    pub encoder: [u32; 2],
    /// Each armature current, A.
    pub current: [f32; 2],
    /// Bus voltage, V.
    pub bus_voltage: f32,
}

/// What one tick produced (no `defmt::Format`: nalgebra's vectors have none).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoOutputs {
    /// Each axis' command (duty 0 and the fault when latched).
    pub commands: [Command; 2],
    /// The measurements the drives saw (decoded angle, PLL speed), SI.
    pub measurements: [Measurement; 2],
    /// Friction estimate per joint, N m (the cascade's compensation or the computed-torque
    /// term).
    pub friction: [f32; 2],
    /// The reference sampled at the last arm task.
    pub reference: JointReference<f32>,
}

/// One joint's friction term in the computed torque, built from its [`ArmFriction`].
#[derive(Debug, Clone, Copy)]
enum FrictionTerm {
    None,
    Static(StaticFriction),
    Lugre {
        observer: LugreObserver,
        state: ObserverState,
        adaptation: Option<LevelAdaptation>,
        /// Adapted level θ̂ (1 without adaptation).
        level: f32,
    },
}

impl FrictionTerm {
    /// Validate `f` for the arm task's period `hp` (s).
    fn new(f: &ArmFriction, hp: f32) -> Result<Self, ConfigError> {
        Ok(match f {
            ArmFriction::None => Self::None,
            ArmFriction::Static(m) => {
                m.validate().map_err(|e| e.within("friction"))?;
                Self::Static(*m)
            }
            ArmFriction::Lugre {
                observer,
                adaptation,
            } => {
                let adaptation = adaptation
                    .map(|a| LevelAdaptation::new(&a, hp))
                    .transpose()
                    .map_err(|e| e.within("adaptation"))?;
                Self::Lugre {
                    observer: LugreObserver::new(observer, hp).map_err(|e| e.within("friction"))?,
                    state: ObserverState::default(),
                    level: adaptation.map_or(1.0, |a| a.initial()),
                    adaptation,
                }
            }
        })
    }

    /// `F̂` (N m) from the measured speed `v`, the errors `e = q - q_d`, `ė`, and the reference
    /// speed `vref` (the static model's input).
    fn estimate(&mut self, v: f32, e: f32, ed: f32, vref: f32) -> f32 {
        match self {
            Self::None => 0.0,
            Self::Static(m) => m.force(vref),
            Self::Lugre {
                observer,
                state,
                adaptation,
                level,
            } => {
                let f = observer.update(state, v, e).force;
                match adaptation {
                    Some(a) => a.update(level, f, e, ed),
                    None => f,
                }
            }
        }
    }

    /// The adapted level θ̂ (1 when not adapted).
    fn level(&self) -> f32 {
        match self {
            Self::Lugre { level, .. } => *level,
            _ => 1.0,
        }
    }
}

/// The two-joint stack's state.
#[derive(Debug, Clone)]
pub struct ArmServo {
    drives: [Cascade; 2],
    encoders: [Encoder; 2],
    origin: [f32; 2],
    reference: TickReference,
    ct: ComputedTorque<f32>,
    structure: Structure,
    /// The computed-torque structure's friction term per joint.
    friction_terms: [FrictionTerm; 2],
    /// Per joint `1 / (N Kt)`, A/(N m).
    amps_per_nm: [f32; 2],
    position_divider: u32,
    /// Ticks since power-up.
    tick: u64,
    /// The tick at which the reference started (its time zero).
    reference_start: u64,
    countdown: u32,
    setpoints: [Setpoint; 2],
    now: JointReference<f32>,
    friction: [f32; 2],
    /// What the drives measured in the last tick (a fault reset checks its causes on it).
    last: [Measurement; 2],
}

/// A refused [`ArmServo::fault_reset`]: per joint, the fault condition that still holds in the
/// last tick's measurement (`None` where the joint was re-armed or had nothing latched).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ResetRefused {
    /// The cause still present, per joint.
    pub remaining: [Option<Fault>; 2],
}

impl ArmServo {
    /// Validate `cfg` and build the stack with both axes enabled in the structure's mode
    /// (position for [`Structure::Cascade`], current for [`Structure::ComputedTorque`]),
    /// holding the reference's start.
    ///
    /// Errors: the drive's, encoder's, reference's or observer's own, within `drives`,
    /// `encoders`, `reference`, `friction`; `OutOfRange("drives")` if the joints differ in
    /// tick period or position divider; `NonFinite("origin")`. The joints may differ in motor,
    /// gear and limits.
    pub fn new(cfg: &ArmServoConfig) -> Result<Self, ConfigError> {
        Self::starting_at(cfg, 0)
    }

    /// As [`ArmServo::new`], with the tick counter at `uptime` (ticks since power-up) and the
    /// reference starting there: the first tick is `uptime + 1`, the first arm task samples
    /// the reference at 1 tick.
    pub fn starting_at(cfg: &ArmServoConfig, uptime: u64) -> Result<Self, ConfigError> {
        let [c0, c1] = &cfg.drives;
        let d0 = Cascade::new(c0).map_err(|e| e.within("drives"))?;
        let d1 = Cascade::new(c1).map_err(|e| e.within("drives"))?;
        if c0.tick_period != c1.tick_period || c0.position_divider != c1.position_divider {
            return Err(ConfigError::new(ErrorKind::OutOfRange, "drives"));
        }
        let [e0, e1] = &cfg.encoders;
        let e0 = Encoder::new(e0).map_err(|e| e.within("encoders"))?;
        let e1 = Encoder::new(e1).map_err(|e| e.within("encoders"))?;
        check::finite(cfg.origin[0], "origin")?;
        check::finite(cfg.origin[1], "origin")?;
        let reference = TickReference::new(&cfg.reference, &cfg.arm, c0.tick_period)
            .map_err(|e| e.within("reference"))?;
        let (kp, kv) = cfg.computed_torque_gains;
        let ct = ComputedTorque::new(cfg.arm, kp, kv)?;
        let hp = c0.tick_period * c0.position_divider as f32;
        let term = |f: &ArmFriction| match cfg.structure {
            Structure::ComputedTorque => FrictionTerm::new(f, hp),
            Structure::Cascade => Ok(FrictionTerm::None),
        };
        let [f0, f1] = &cfg.friction;
        let friction_terms = [term(f0)?, term(f1)?];
        let now = reference.joint(0);
        let mut me = Self {
            drives: [d0, d1],
            encoders: [e0, e1],
            origin: cfg.origin,
            reference,
            ct,
            structure: cfg.structure,
            friction_terms,
            amps_per_nm: [c0, c1].map(|c| c.motor.current_for_torque(1.0)),
            position_divider: c0.position_divider,
            tick: uptime,
            reference_start: uptime,
            countdown: 0,
            setpoints: [Setpoint::default(); 2],
            now,
            friction: [0.0; 2],
            last: [Measurement {
                position: 0.0,
                velocity: None,
                current: 0.0,
                bus_voltage: 0.0,
            }; 2],
        };
        let mode = match cfg.structure {
            Structure::Cascade => Mode::Position,
            Structure::ComputedTorque => Mode::Current,
        };
        for d in &mut me.drives {
            // a fresh axis has no fault latched, so this cannot be refused
            let _ = d.set_mode(mode);
        }
        me.setpoints = [now.q.x, now.q.y].map(|q| Setpoint {
            position: q,
            ..Setpoint::default()
        });
        Ok(me)
    }

    /// Joint `j`'s drive.
    pub const fn drive(&self, j: Joint) -> &Cascade {
        j.of(&self.drives)
    }

    /// Request a mode on joint `j` (as [`Cascade::set_mode`]).
    pub fn set_mode(&mut self, j: Joint, mode: Mode) -> Result<(), Fault> {
        j.of_mut(&mut self.drives).set_mode(mode)
    }

    /// Latch `fault` on both axes (e.g. [`Fault::Watchdog`] when the inputs stop arriving).
    pub fn trip(&mut self, fault: Fault) {
        for d in &mut self.drives {
            d.trip(fault);
        }
    }

    /// Fault reset: re-arm every joint whose latched fault's condition is gone in the last tick's
    /// measurement (the following error checked against holding the measured position). A
    /// re-armed joint comes back [`Mode::Disabled`]; enable it with [`ArmServo::set_mode`].
    /// Refused, naming the cause per joint, while any condition holds (e.g. the bus still below
    /// its minimum after a power-up that latched [`Fault::UnderVoltage`]); the joints whose cause
    /// is gone are re-armed either way.
    pub fn fault_reset(&mut self) -> Result<(), ResetRefused> {
        let mut remaining = [None; 2];
        for ((d, m), r) in self.drives.iter_mut().zip(&self.last).zip(&mut remaining) {
            if d.fault().is_some() {
                let hold = Setpoint {
                    position: m.position,
                    ..Setpoint::default()
                };
                *r = d.clear_fault(m, &hold).err();
            }
        }
        if remaining.iter().any(Option::is_some) {
            Err(ResetRefused { remaining })
        } else {
            Ok(())
        }
    }

    /// The adapted friction levels θ̂ (1 without adaptation).
    pub fn friction_level(&self) -> [f32; 2] {
        self.friction_terms.map(|t| t.level())
    }

    /// Ticks since power-up (the `uptime` it was built at plus the ticks done).
    pub const fn ticks(&self) -> u64 {
        self.tick
    }

    /// One tick with the arm task's own setpoints.
    pub fn tick(&mut self, x: &ServoInputs) -> ServoOutputs {
        self.run(x, None)
    }

    /// One tick with the setpoints given instead of the arm task's (experiments, jogging);
    /// the reference is not sampled.
    pub fn tick_with(&mut self, x: &ServoInputs, setpoints: &[Setpoint; 2]) -> ServoOutputs {
        self.run(x, Some(setpoints))
    }

    fn run(&mut self, x: &ServoInputs, external: Option<&[Setpoint; 2]>) -> ServoOutputs {
        self.tick = self.tick.saturating_add(1);
        let mut meas = [Measurement {
            position: 0.0,
            velocity: None,
            current: 0.0,
            bus_voltage: x.bus_voltage,
        }; 2];
        for (((m, enc), origin), (raw, current)) in meas
            .iter_mut()
            .zip(self.encoders.iter_mut())
            .zip(self.origin)
            .zip(x.encoder.into_iter().zip(x.current))
        {
            let est = enc.update(raw);
            m.position = origin + est.position;
            m.velocity = Some(est.velocity);
            m.current = current;
        }
        self.last = meas;
        let [m0, m1] = meas;
        let due = self.countdown == 0;
        self.countdown = if due {
            self.position_divider
        } else {
            self.countdown
        }
        .saturating_sub(1);
        match external {
            Some(sp) => self.setpoints = *sp,
            None if due => self.arm_task(&meas),
            None => {}
        }
        let [s0, s1] = self.setpoints;
        let mut commands = [self.drives[0].tick(&m0, &s0), self.drives[1].tick(&m1, &s1)];
        if commands.iter().any(|c| c.fault.is_some()) {
            // every axis reacts in the tick the fault is seen: the healthy one's command of
            // this tick is withdrawn too, not only its next
            for (d, c) in self.drives.iter_mut().zip(commands.iter_mut()) {
                if d.fault().is_none() && d.mode() != Mode::Disabled {
                    let _ = d.set_mode(Mode::Disabled);
                }
                c.duty = 0.0;
                c.voltage = 0.0;
                c.mode = Mode::Disabled;
            }
        }
        if self.structure == Structure::Cascade {
            self.friction = commands.map(|c| c.friction);
        }
        ServoOutputs {
            commands,
            measurements: meas,
            friction: self.friction,
            reference: self.now,
        }
    }

    /// The arm task at `t_k = k h`, `k` the ticks since the reference started.
    fn arm_task(&mut self, m: &[Measurement; 2]) {
        let r = self
            .reference
            .joint(self.tick.wrapping_sub(self.reference_start));
        self.now = r;
        match self.structure {
            Structure::Cascade => {
                let ff = self.ct.feedforward(&r);
                self.setpoints = [(r.q.x, r.qd.x, ff.x), (r.q.y, r.qd.y, ff.y)].map(
                    |(position, velocity, torque)| Setpoint {
                        position,
                        velocity,
                        torque,
                        current: 0.0,
                    },
                );
            }
            Structure::ComputedTorque => {
                let [m0, m1] = m;
                let q = Vector2::new(m0.position, m1.position);
                let qd = Vector2::new(m0.velocity.unwrap_or(0.0), m1.velocity.unwrap_or(0.0));
                let e = q - r.q;
                let ed = qd - r.qd;
                let per_joint = [(qd.x, e.x, ed.x, r.qd.x), (qd.y, e.y, ed.y, r.qd.y)];
                let mut fhat = [0.0f32; 2];
                for ((f, term), (v, ej, edj, vref)) in fhat
                    .iter_mut()
                    .zip(self.friction_terms.iter_mut())
                    .zip(per_joint)
                {
                    *f = term.estimate(v, ej, edj, vref);
                }
                self.friction = fhat;
                let tau = self.ct.torque(&q, &qd, &r, &Vector2::new(fhat[0], fhat[1]));
                let [k0, k1] = self.amps_per_nm;
                self.setpoints =
                    [(r.q.x, tau.x * k0), (r.q.y, tau.y * k1)].map(|(position, current)| {
                        Setpoint {
                            position,
                            current,
                            ..Setpoint::default()
                        }
                    });
            }
        }
    }
}
