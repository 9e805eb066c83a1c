//! The two-joint servo stack: everything a two-axis arm drive runs in one control tick.
//!
//! [`ArmServo::tick`] takes the raw samples of one tick (two encoder counters, the link-side
//! encoders' position words where a joint has one, two phase currents, the bus voltage) and
//! returns both axes' commands:
//!
//! 1. encoders: wrap-safe count decoding and the tracking PLL, `q = q0 + θ_m / N`; a joint
//!    whose position loop closes on its link encoder ([`LinkEncoderDesign`]) takes
//!    `q = q_link` ([`LinkEncoder::angle`]) and keeps the motor encoder's speed `θ̇_m / N`;
//! 2. every `position_divider` ticks, the arm task at `t_k = k h` (`k` = 1 for the first tick):
//!    the reference `r(t_k)` and
//!    * [`Structure::Cascade`]: position, velocity and the model torque
//!      `τ_ff = D(q_d) q̈_d + C(q_d, q̇_d) q̇_d + g(q_d)` as each joint's position-mode setpoint;
//!    * [`Structure::ComputedTorque`]: eq. 11 of the first seed,
//!      `τ = D(q)(q̈_d + Kv ė + Kp e) + C q̇ + g + F̂` with `F̂` from a LuGre observer or a static
//!      model (per joint), sent to each drive's current loop as `i_ref = τ / (N Kt)`, with
//!      the model's part of `τ` (less the PD term) and `q̇_d` for a drive's disturbance
//!      observer ([`crate::cascade`]);
//!    * the arm-level supervision ([`supervisor`]: tracking in every structure, the
//!      generalised-momentum residual);
//! 3. both [`Cascade`]s in two halves: first both sense (estimators, monitors, the start of a
//!    fault's reaction), then, if either axis faulted in this tick, every other axis starts
//!    its own reaction to it (a quick stop and hold, see [`crate::fault::reaction`]), then
//!    both act: every axis reacts in the tick the fault is seen;
//! 4. the CiA 402 state of each axis ([`crate::drive_state`]): power-up waits for the bus; the
//!    host's commands ([`ArmServo::control`]) enable, disable, quick-stop and fault-reset the
//!    axes, here, over servo-link and on the boards alike.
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
use crate::cascade::{Cascade, CascadeConfig, Command, Measurement, Mode, Phase, Setpoint};
use crate::cogging::{CoggingTable, STACK_BINS};
use crate::design::{LINK_TWIST_LIMIT, LinkEncoderDesign};
use crate::drive_state::{Control, DriveState, Refused};
use crate::error::{ConfigError, ErrorKind, check};
use crate::estimate::{Encoder, EncoderConfig, LinkEncoder};
use crate::fault::Fault;
use crate::fault::reaction::Reaction;
use crate::friction::StaticFriction;
use crate::friction::adaptation::{LevelAdaptation, LevelAdaptationConfig};
use crate::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
use crate::joint::Joint;
use crate::schedule::Countdown;
use crate::trajectory::{ReferenceConfig, TickReference};

pub mod supervisor;

use supervisor::{SupervisionConfig, Supervisor};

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
    /// Each joint's link-side encoder, if it has one ([`LinkEncoder`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub link_encoders: [Option<LinkEncoderDesign>; 2],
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
    /// Arm-level supervision.
    pub supervision: SupervisionConfig,
    /// Enable both axes in the structure's mode as soon as the bus is within its window
    /// (like ODrive's `startup_closed_loop_control`); otherwise they wait in switch on
    /// disabled for the host's commands.
    pub enable_at_power_up: bool,
}

/// The raw samples of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ServoInputs {
    /// Each encoder's counter register as read (only the configured counter bits are used).
    pub encoder: [u32; 2],
    /// Each link-side encoder's position word ([`LinkEncoder::angle`]); ignored on a joint
    /// without one.
    pub link_encoder: [u32; 2],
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
    /// The measurements the drives saw (decoded angle, PLL speed), SI: the angle is the link
    /// encoder's where the position loop closes on it.
    pub measurements: [Measurement; 2],
    /// Each link-side encoder's angle `q_link`, rad (`None` without one).
    pub link_position: [Option<f32>; 2],
    /// Friction estimate per joint, N m (the cascade's compensation or the computed-torque
    /// term).
    pub friction: [f32; 2],
    /// The reference sampled at the last arm task.
    pub reference: JointReference<f32>,
    /// Each axis' drive state after this tick.
    pub states: [DriveState; 2],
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
    /// Per joint, the link-side encoder and whether the position loop closes on it.
    link_encoders: [Option<(LinkEncoder, bool)>; 2],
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
    /// Ticks until the arm task is next due: it runs in the first tick of each period
    /// ([`crate::schedule`]), whatever happens meanwhile.
    countdown: Countdown,
    setpoints: [Setpoint; 2],
    /// The setpoints of the reference's start (`r(0)` with its model feedforward): held from a
    /// restart of the reference until the arm task's next tick.
    start: [Setpoint; 2],
    /// The reference's start `r(0)` (computed once: a restart does not sample it again).
    start_reference: JointReference<f32>,
    /// Per joint, how long after the arm task its position loop runs, s (its phase times the
    /// tick, [`crate::schedule`]): the cascade structure's position setpoint is the reference
    /// carried that far ahead, `q_d + q̇_d lead`, so that it is compared with the angle of the
    /// tick it is used in.
    lead: [f32; 2],
    now: JointReference<f32>,
    friction: [f32; 2],
    /// Each axis' state below the fault states, as the commands and the power-up left it.
    stage: [DriveState; 2],
    /// The axes' mode in operation.
    mode: Mode,
    enable_at_power_up: bool,
    /// The power-up enable was done (it is done once).
    started: bool,
    /// The axes have not been operating since the reference started (an enable restarts it).
    interrupted: bool,
    supervisor: Supervisor,
    /// Per joint, the anticogging table, if one is loaded ([`ArmServo::set_anticogging`]).
    anticogging: [Option<CoggingTable<STACK_BINS>>; 2],
    /// Per joint, the counter's mask `2^bits - 1` and the counts per motor revolution.
    rotor: [(u32, u32); 2],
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
    /// Validate `cfg` and build the stack, both axes not ready to switch on: the first tick
    /// whose bus voltage is within the window makes them switch on disabled and, with
    /// `enable_at_power_up`, enables them in the structure's mode (position for
    /// [`Structure::Cascade`], current for [`Structure::ComputedTorque`]) in that same tick.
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
        let link = |l: &Option<LinkEncoderDesign>| {
            l.map(|l| {
                LinkEncoder::new(l.counts_per_rev)
                    .map(|e| (e, l.closes_position_loop))
                    .map_err(|e| e.within("link_encoders"))
            })
            .transpose()
        };
        let link_encoders = [link(&cfg.link_encoders[0])?, link(&cfg.link_encoders[1])?];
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
        let supervisor =
            Supervisor::new(&cfg.supervision, kp, hp).map_err(|e| e.within("supervision"))?;
        let now = reference.joint(0);
        let mode = match cfg.structure {
            Structure::Cascade => Mode::Position,
            Structure::ComputedTorque => Mode::Current,
        };
        let mut me = Self {
            drives: [d0, d1],
            encoders: [e0, e1],
            link_encoders,
            origin: cfg.origin,
            reference,
            ct,
            structure: cfg.structure,
            friction_terms,
            amps_per_nm: [c0, c1].map(|c| c.motor.current_for_torque(1.0)),
            position_divider: c0.position_divider,
            tick: uptime,
            reference_start: uptime,
            countdown: Countdown::at(0),
            setpoints: [Setpoint::default(); 2],
            start: [Setpoint::default(); 2],
            start_reference: now,
            lead: [c0, c1].map(|c| c.phases.position as f32 * c.tick_period),
            now,
            friction: [0.0; 2],
            stage: [DriveState::NotReadyToSwitchOn; 2],
            mode,
            enable_at_power_up: cfg.enable_at_power_up,
            started: false,
            interrupted: true,
            supervisor,
            anticogging: [None; 2],
            rotor: cfg
                .encoders
                .map(|e| (u32::MAX >> (32 - e.counter_bits), e.counts_per_rev)),
        };
        let ff = me.ct.feedforward(&now);
        me.start = me.setpoints_for(&now, &ff, &ff);
        me.setpoints = me.start;
        Ok(me)
    }

    /// Load (or, with `None`, remove) joint `j`'s anticogging table ([`crate::cogging`]): from
    /// the next tick its current at the rotor's angle, `i_ff(c mod cpr)` with `c` the encoder's
    /// counter register, is added to the axis' current reference in every mode that runs the
    /// loops (a fault's reaction excepted), on top of any feedforward an external setpoint
    /// carries.
    ///
    /// The counter must tell the angle within the revolution, so it must wrap at whole
    /// revolutions (`2^counter_bits` a multiple of `counts_per_rev`) and be zeroed on the
    /// motor's index or be absolute; the table must span the encoder's `counts_per_rev`.
    ///
    /// Errors: `OutOfRange("anticogging.counts_per_rev")` for either;
    /// `OutOfRange("anticogging.amps")` for a table whose peak exceeds half the axis' current
    /// limit (no motor's cogging needs that: a table that asks it is a wrong one); and
    /// `OutOfRange("anticogging")` while the axis may be driving (operation enabled, a quick
    /// stop, a fault's reaction or a latched fault: a new table would step its current): load
    /// it before enabling.
    pub fn set_anticogging(
        &mut self,
        j: Joint,
        table: Option<CoggingTable<STACK_BINS>>,
    ) -> Result<(), ConfigError> {
        let idle = matches!(
            self.state(j),
            DriveState::NotReadyToSwitchOn
                | DriveState::SwitchOnDisabled
                | DriveState::ReadyToSwitchOn
                | DriveState::SwitchedOn
        );
        if !idle {
            return Err(ConfigError::new(ErrorKind::OutOfRange, "anticogging"));
        }
        let (mask, cpr) = *j.of(&self.rotor);
        if let Some(t) = &table {
            let wraps = (u64::from(mask) + 1).is_multiple_of(u64::from(cpr));
            if t.counts_per_rev() != cpr || !wraps {
                return Err(ConfigError::new(
                    ErrorKind::OutOfRange,
                    "anticogging.counts_per_rev",
                ));
            }
            let limit = 0.5 * j.of(&self.drives).current_limit();
            if t.amps().iter().any(|a| crate::math::abs(*a) > limit) {
                return Err(ConfigError::new(ErrorKind::OutOfRange, "anticogging.amps"));
            }
        }
        *j.of_mut(&mut self.anticogging) = table;
        Ok(())
    }

    /// Joint `j`'s anticogging table, if one is loaded.
    pub const fn anticogging(&self, j: Joint) -> Option<&CoggingTable<STACK_BINS>> {
        j.of(&self.anticogging).as_ref()
    }

    /// Joint `j`'s drive.
    pub const fn drive(&self, j: Joint) -> &Cascade {
        j.of(&self.drives)
    }

    /// Request a mode on joint `j` (as [`Cascade::set_mode`]).
    pub fn set_mode(&mut self, j: Joint, mode: Mode) -> Result<(), Fault> {
        j.of_mut(&mut self.drives).set_mode(mode)
    }

    /// Joint `j`'s CiA 402 state ([`crate::drive_state`]).
    pub fn state(&self, j: Joint) -> DriveState {
        let d = j.of(&self.drives);
        match (d.fault(), d.phase()) {
            (Some(_), Phase::QuickStop) => DriveState::FaultReactionActive,
            (Some(_), _) => DriveState::Fault,
            (None, _) => *j.of(&self.stage),
        }
    }

    /// Both axes' states.
    pub fn states(&self) -> [DriveState; 2] {
        Joint::ALL.map(|j| self.state(j))
    }

    /// A host's command to joint `j`, taking effect at once (in the next tick's output). A fault
    /// reset is accepted only when the cause is gone in the last tick's measurement; leaving
    /// operation enabled is a quick stop followed by dynamic braking. Returns the new state.
    pub fn control_axis(&mut self, j: Joint, c: Control) -> Result<DriveState, Refused> {
        let s = self.state(j);
        let mode = self.mode;
        // one axis alone cannot carry the arm: none is enabled while another is faulted
        let faulted = Joint::ALL
            .into_iter()
            .map(|k| self.state(k))
            .find(|k| matches!(k, DriveState::Fault | DriveState::FaultReactionActive));
        if c == Control::FaultReset {
            let d = j.of_mut(&mut self.drives);
            let stage = j.of_mut(&mut self.stage);
            return match s {
                DriveState::Fault | DriveState::FaultReactionActive => {
                    d.fault_reset().map_err(Refused::CauseRemains)?;
                    // a joint that was braking keeps braking: it must not start to coast
                    d.brake();
                    *stage = DriveState::SwitchOnDisabled;
                    Ok(*stage)
                }
                other => Ok(other),
            };
        }
        let next = s.after(c).ok_or(Refused::NotAllowed {
            state: s,
            control: c,
        })?;
        if let (DriveState::OperationEnabled, Some(state)) = (next, faulted)
            && s != DriveState::OperationEnabled
        {
            return Err(Refused::NotAllowed { state, control: c });
        }
        if next == DriveState::OperationEnabled && s != next && self.interrupted {
            // the reference restarts from its start: refused while the joint is not near it
            let start = self.start_reference;
            let d = j.of(&self.drives);
            let near = d.last_position().is_some_and(|q| {
                crate::math::abs(q - start.q[j.index()]) <= d.following_error_limit()
            });
            if !near {
                return Err(Refused::OffReference);
            }
            // the arm task keeps its tick in the schedule; until it runs (at most
            // position_divider - 1 ticks), the axes hold the reference's start with its model
            // feedforward. In computed torque that is the start's inverse dynamics without the
            // PD term: the joint, within its following-error limit of the start, is held, and
            // pulled onto it from the arm task's tick on.
            self.reference_start = self.tick;
            self.now = self.start_reference;
            self.setpoints = self.start;
        }
        let d = j.of_mut(&mut self.drives);
        let stage = j.of_mut(&mut self.stage);
        match next {
            DriveState::OperationEnabled => {
                // the axis' requested mode, or the structure's if none was requested
                if d.mode() == Mode::Disabled {
                    d.set_mode(mode).map_err(Refused::CauseRemains)?;
                }
                d.resume().map_err(Refused::CauseRemains)?;
            }
            DriveState::QuickStopActive if s == DriveState::OperationEnabled => {
                d.quick_stop();
            }
            _ if s.drives() && !next.drives() => d.stop_and_brake(),
            _ => {}
        }
        *stage = next;
        if self.stage == [DriveState::OperationEnabled; 2] {
            self.interrupted = false;
        }
        Ok(next)
    }

    /// A host's command to both axes ([`ArmServo::control_axis`] on each, both tried); the
    /// refusals per joint.
    pub fn control(&mut self, c: Control) -> Result<(), [Option<Refused>; 2]> {
        let r = Joint::ALL.map(|j| self.control_axis(j, c).err());
        if r.iter().any(Option::is_some) {
            Err(r)
        } else {
            Ok(())
        }
    }

    /// Latch `fault` on both axes (e.g. [`Fault::Watchdog`] when the inputs stop arriving);
    /// each starts the fault's reaction at once.
    pub fn trip(&mut self, fault: Fault) {
        for d in &mut self.drives {
            d.trip(fault);
        }
    }

    /// Latch `fault` on axis `j` alone (e.g. a board's hardware over-current trip, which has
    /// already opened that bridge) with its reaction; every other axis reacts as to any other
    /// axis' fault ([`Fault::reaction_elsewhere`]), in this call. Nothing happens if `j` has a
    /// fault latched already.
    pub fn trip_axis(&mut self, j: Joint, fault: Fault) {
        let d = j.of_mut(&mut self.drives);
        if d.fault().is_none() {
            d.trip(fault);
            self.react_elsewhere(fault);
        }
    }

    /// Every axis without a fault of its own reacts to another axis' `f`.
    fn react_elsewhere(&mut self, f: Fault) {
        for (d, stage) in self.drives.iter_mut().zip(self.stage.iter_mut()) {
            if d.fault().is_none() {
                match f.reaction_elsewhere() {
                    Reaction::QuickStopHold => {
                        d.quick_stop();
                        if *stage == DriveState::OperationEnabled {
                            *stage = DriveState::QuickStopActive;
                        }
                    }
                    _ => d.trip(f),
                }
            }
        }
        self.supervisor.pause();
    }

    /// Fault reset ([`Control::FaultReset`] on both axes): re-arm every joint whose latched
    /// fault's condition is gone in the last tick's measurement (the following error checked
    /// against holding the measured position). A re-armed joint comes back switch on disabled,
    /// braking; enable it with [`ArmServo::control`]. Refused, naming the cause per joint,
    /// while any condition holds (e.g. the bus still below its minimum); the joints whose
    /// cause is gone are re-armed either way.
    pub fn fault_reset(&mut self) -> Result<(), ResetRefused> {
        match self.control(Control::FaultReset) {
            Ok(()) => Ok(()),
            Err(r) => Err(ResetRefused {
                remaining: r.map(|r| match r {
                    Some(Refused::CauseRemains(f)) => Some(f),
                    _ => None,
                }),
            }),
        }
    }

    /// The arm-level momentum residual per joint, N m (0 while not supervised).
    pub fn motion_residual(&self) -> [f32; 2] {
        self.supervisor.residual()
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
        let mut link_position = [None; 2];
        let mut disagree = [false; 2];
        for (((m, q), bad), (link, raw)) in meas
            .iter_mut()
            .zip(link_position.iter_mut())
            .zip(disagree.iter_mut())
            .zip(self.link_encoders.iter().zip(x.link_encoder))
        {
            if let Some((e, closes)) = link {
                let angle = e.angle(raw);
                *q = Some(angle);
                // dual loop: position on the link, speed from the motor encoder; the two
                // angles differ by the gearbox's twist only (a NaN compares false: a fault)
                if *closes {
                    let twist = (angle - m.position).abs();
                    *bad = twist.is_nan() || twist > LINK_TWIST_LIMIT;
                    m.position = angle;
                }
            }
        }
        for (j, bad) in Joint::ALL.into_iter().zip(disagree) {
            if bad {
                // this tick: the axis brakes, the other quick-stops, before either acts
                self.trip_axis(j, Fault::LinkEncoder);
            }
        }
        self.power_up(x.bus_voltage);
        let before = self.drives.map(|d| d.fault());
        let [m0, m1] = meas;
        let due = self.countdown.tick(self.position_divider);
        match external {
            Some(sp) => self.setpoints = *sp,
            None if due => self.arm_task(&meas),
            None => {}
        }
        let mut setpoints = self.setpoints;
        for ((sp, table), ((mask, _), raw)) in setpoints
            .iter_mut()
            .zip(&self.anticogging)
            .zip(self.rotor.into_iter().zip(x.encoder))
        {
            if let Some(t) = table {
                sp.current_feedforward += t.current_at(raw & mask);
            }
        }
        let [s0, s1] = setpoints;
        let sensed = [
            self.drives[0].sense(&m0, &s0),
            self.drives[1].sense(&m1, &s1),
        ];
        let new = Joint::ALL.into_iter().find_map(|j| {
            j.of(&before)
                .is_none()
                .then(|| j.of(&self.drives).fault())?
        });
        if let Some(f) = new {
            // every other axis reacts in this same tick, before any axis acts
            self.react_elsewhere(f);
        }
        let [k0, k1] = sensed;
        let commands = [
            self.drives[0].act(&m0, &s0, &k0),
            self.drives[1].act(&m1, &s1, &k1),
        ];
        if self.structure == Structure::Cascade {
            self.friction = commands.map(|c| c.friction);
        }
        let states = self.states();
        if self.started && states.iter().any(|s| *s != DriveState::OperationEnabled) {
            self.interrupted = true;
        }
        ServoOutputs {
            commands,
            measurements: meas,
            link_position,
            friction: self.friction,
            reference: self.now,
            states,
        }
    }

    /// Power-up: an axis not ready to switch on becomes switch on disabled once the bus is
    /// within its window (and goes back while idle if the bus leaves it); with
    /// `enable_at_power_up` the first such tick also enables both axes.
    fn power_up(&mut self, v_bus: f32) {
        for (d, stage) in self.drives.iter().zip(self.stage.iter_mut()) {
            let ok = d.bus_ok(v_bus);
            match *stage {
                DriveState::NotReadyToSwitchOn if ok => *stage = DriveState::SwitchOnDisabled,
                DriveState::SwitchOnDisabled
                | DriveState::ReadyToSwitchOn
                | DriveState::SwitchedOn
                    if !ok =>
                {
                    *stage = DriveState::NotReadyToSwitchOn
                }
                _ => {}
            }
        }
        if self.enable_at_power_up
            && !self.started
            && self.stage == [DriveState::SwitchOnDisabled; 2]
        {
            self.started = true;
            // the reference starts with this tick (its first sample is k = 1, as the arm task
            // sees it); the arm holds the reference's start at power-up, so no pose check
            self.interrupted = false;
            self.reference_start = self.tick.wrapping_sub(1);
            for c in [
                Control::Shutdown,
                Control::SwitchOn,
                Control::EnableOperation,
            ] {
                // from switch on disabled with nothing latched these are the table's 2, 3, 4
                let _ = self.control(c);
            }
        }
    }

    /// Whether the arm is operating normally: both axes enabled, running, nothing latched.
    fn operating(&self) -> bool {
        self.drives
            .iter()
            .all(|d| d.fault().is_none() && d.phase() == Phase::Run)
            && self.stage == [DriveState::OperationEnabled; 2]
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
                self.setpoints = self.setpoints_for(&r, &ff, &ff);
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
                let friction = Vector2::new(fhat[0], fhat[1]);
                let (tau, pd) = self.ct.torque_and_feedback(&q, &qd, &r, &friction);
                let model = tau - pd;
                self.setpoints = self.setpoints_for(&r, &tau, &model);
            }
        }
        self.supervise(m);
    }

    /// The axes' setpoints for reference `r` and joint torque `tau`, N m: in the cascade
    /// structure the position carried ahead to the axis' position-loop tick, the velocity and
    /// `tau` as the torque feedforward; in computed torque the position (for the following
    /// error), the current `tau / (N Kt)` and, for a drive's disturbance observer
    /// ([`crate::cascade`]), the part `model` of `tau` the arm model accounts for (`tau` less
    /// its PD term) with the speed `q̇_d` it is for.
    fn setpoints_for(
        &self,
        r: &JointReference<f32>,
        tau: &Vector2<f32>,
        model: &Vector2<f32>,
    ) -> [Setpoint; 2] {
        let per_joint = [
            (r.q.x, r.qd.x, tau.x, model.x),
            (r.q.y, r.qd.y, tau.y, model.y),
        ];
        let mut sp = [Setpoint::default(); 2];
        for (((s, (position, velocity, torque, model)), k), lead) in sp
            .iter_mut()
            .zip(per_joint)
            .zip(self.amps_per_nm)
            .zip(self.lead)
        {
            *s = match self.structure {
                Structure::Cascade => Setpoint {
                    position: position + velocity * lead,
                    velocity,
                    torque,
                    current: 0.0,
                    current_feedforward: 0.0,
                },
                Structure::ComputedTorque => Setpoint {
                    position,
                    velocity,
                    torque: model,
                    current: torque * k,
                    current_feedforward: 0.0,
                },
            };
        }
        sp
    }

    /// The arm-level supervision of this arm task ([`supervisor`]): on a failure, the joint
    /// trips with its fault and reacts at once (the stack's tick then makes the other react).
    fn supervise(&mut self, m: &[Measurement; 2]) {
        if !self.operating() {
            self.supervisor.pause();
            return;
        }
        let [m0, m1] = m;
        let q = Vector2::new(m0.position, m1.position);
        let qd = Vector2::new(m0.velocity.unwrap_or(0.0), m1.velocity.unwrap_or(0.0));
        let [k0, k1] = self.amps_per_nm;
        // tau = N Kt i from the measured currents (amps_per_nm = 1/(N Kt) > 0, validated)
        let tau = Vector2::new(m0.current / k0, m1.current / k1);
        if let Some((j, fault)) = self
            .supervisor
            .update(self.ct.arm(), &q, &qd, &tau, &self.now)
        {
            self.drives[j].trip(fault);
        }
    }
}
