//! The messages the frames carry.
//!
//! Session: the host sends one [`Setup`], firmware-core's [`ArmDesign`] as it is and the
//! uptime to start at, as a segmented transfer ([`crate::segment`]: postcard-encoded, cut into
//! [`SetupChunk`](crate::segment::SetupChunk)s of at most
//! [`SETUP_CHUNK`](crate::segment::SETUP_CHUNK) bytes, one per frame, checked by a CRC-32C
//! digest of the whole; a setup that fits one chunk is one frame); the drive reassembles it,
//! derives its configuration with [`ArmDesign::config`], builds
//! [`ArmServo`](firmware_core::servo::ArmServo) at that uptime and answers a [`SetupReply`]
//! naming the refused field, if any, or the transfer's refusal
//! ([`SetupRefused::Transfer`]): one reply per transfer. Then, once per control tick, the host sends a
//! [`MeasurementFrame`] with sequence number `k` (the drive's tick since power-up, mod 2^32:
//! the first is `uptime + 1`) and the drive answers the [`CommandFrame`] of tick `k`. A
//! measurement whose sequence is neither `k` (the next tick) nor `k − 1` (a retransmission:
//! the stored answer is sent again), both mod 2^32, is counted as late and refused: the
//! sequence wraps from `2^32 − 1` to 0 (after 2.5 days at 20 kHz) like any other step.
//!
//! A [`MotorIdRequest`] (any time after the setup) starts a motor identification on one joint
//! or asks for its status; the drive answers a [`MotorIdReply`]. While it runs, each
//! measurement advances it by one tick ([`crate::drive::DriveEnd`]) and the command frame
//! carries its phase; the estimate comes in the reply to a `Report`.
//!
//! The setup carries the drive's description (motor, bandwidths, limits, friction model, arm,
//! reference) rather than the derived gains: host and firmware then derive the same
//! configuration by the same code, and nothing of the design lives in this crate.

use firmware_core::bridge::Bridge;
use firmware_core::cascade::Mode;
use firmware_core::design::{ArmDesign, DesignError, Part};
use firmware_core::drive_state::{Control, DriveState, Refused};
use firmware_core::error::ConfigError;
use firmware_core::error::ErrorKind;
use firmware_core::fault::Fault;
use firmware_core::joint::Joint;
use firmware_core::motor::MotorParams;
use firmware_core::motor_id::{MotorEstimate, Phase};
use firmware_core::servo::{ArmServo, ServoInputs, ServoOutputs};
use serde::{Deserialize, Serialize};

use crate::frame::Stats;
use crate::segment::TransferError;

/// Everything the drive needs to build its two-joint stack: the drive's design, and its
/// uptime (for a simulated drive that has been running before the session, e.g. a scenario's
/// `simulation.start_time`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    /// The design, as [`ArmDesign::config`] takes it.
    pub design: ArmDesign,
    /// Ticks since power-up at which the stack starts
    /// ([`ArmServo::starting_at`](firmware_core::servo::ArmServo::starting_at)).
    pub uptime: u64,
}

/// A refused setup: a [`DesignError`] as sent (its strings borrowed from the frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SetupError<'a> {
    /// The joint, for a per-joint field.
    pub joint: Option<Joint>,
    /// The design field.
    pub part: Part,
    /// What is wrong.
    pub kind: ErrorKind,
    /// The sub-configuration inside `part`, if any.
    pub scope: Option<&'a str>,
    /// The leaf field.
    pub field: &'a str,
}

impl From<DesignError> for SetupError<'static> {
    fn from(e: DesignError) -> Self {
        Self {
            joint: e.joint,
            part: e.part,
            kind: e.error.kind,
            scope: e.error.scope,
            field: e.error.field,
        }
    }
}

/// Why the drive refused a setup. On the wire by variant position (`Design` 0, `Transfer` 1;
/// pinned by the `codes` test): new variants go at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SetupRefused<'a> {
    /// The setup arrived whole and its design was refused: the field.
    #[serde(borrow)]
    Design(SetupError<'a>),
    /// The segmented transfer was refused before a setup was complete
    /// ([`crate::segment::SetupAssembly`]); the host may send it again.
    Transfer(TransferError),
}

impl From<DesignError> for SetupRefused<'static> {
    fn from(e: DesignError) -> Self {
        Self::Design(e.into())
    }
}

/// The drive's answer to a [`Setup`] transfer: once, after its last chunk, or at the chunk that
/// refused the transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SetupReply<'a> {
    /// `Ok` when the stack was built, else the refused field or transfer.
    #[serde(borrow)]
    pub result: Result<(), SetupRefused<'a>>,
}

/// One tick's samples, host → drive.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MeasurementFrame {
    /// Tick number: the drive's tick since power-up, mod 2^32 (from `uptime + 1`).
    pub seq: u32,
    /// Encoder counter registers.
    pub encoder: [u16; 2],
    /// Link-side encoders' position words ([`ServoInputs::link_encoder`]; 0 on a joint
    /// without one).
    pub link_encoder: [u32; 2],
    /// Armature currents, A.
    pub current: [f32; 2],
    /// Bus voltage, V.
    pub bus_voltage: f32,
    /// A host command to both axes ([`Control::code`]), applied before this tick; `None` for
    /// none. A retransmitted frame's command is not applied again.
    pub control: Option<u8>,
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
    /// [`Bridge::code`] per axis: the bridge state for the next tick.
    pub bridge: [u8; 2],
    /// [`DriveState::code`] per axis, after this tick.
    pub state: [u8; 2],
    /// The measurement's command refused, per axis: `Some(0)` not allowed in the axis' state,
    /// `Some(f)` a fault reset refused while [`Fault`] `f`'s cause remains,
    /// `Some(`[`OFF_REFERENCE`]`)` an enable refused with the joint off the reference's start;
    /// `None` accepted (or no command).
    pub refused: [Option<u8>; 2],
    /// [`Fault::code`] of the latched fault per axis, if any.
    pub fault: [Option<u8>; 2],
    /// Decoded joint angle per axis, rad.
    pub position: [f32; 2],
    /// Joint speed the loops used per axis (PLL), rad/s, if the drive has one.
    pub velocity: [Option<f32>; 2],
    /// Friction estimate, N m.
    pub friction: [f32; 2],
    /// Winding-temperature estimate per axis, °C, where the axis has a thermal model
    /// ([`firmware_core::thermal`]).
    pub winding_temperature: [Option<f32>; 2],
    /// The drive's receive counters.
    pub link: Stats,
    /// Measurements refused as late (sequence out of order).
    pub late: u32,
    /// Frames with a good CRC refused: payload not a valid message, or a kind the drive does
    /// not take.
    pub malformed: u32,
    /// The motor identification's [`Phase::code`] after this tick, while one runs
    /// ([`MotorIdRequest::Start`]); `None` for none.
    pub motor_id: Option<u8>,
}

/// A mode or fault code this build does not know (a newer drive's): refused, never read as
/// "no fault" or as a mode the bridge may switch in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownCode {
    /// The axis.
    pub joint: Joint,
    /// The code received.
    pub code: u8,
}

impl core::fmt::Display for UnknownCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{} drive sent unknown code {}", self.joint, self.code)
    }
}

impl CommandFrame {
    /// The mode of joint `j`.
    ///
    /// ```
    /// use firmware_core::{cascade::Mode, fault::Fault, Joint};
    /// use servo_link::message::{CommandFrame, UnknownCode};
    /// let c = CommandFrame { mode: [3, 200], fault: [None, Some(11)], ..CommandFrame::default() };
    /// assert_eq!(c.mode(Joint::Shoulder), Ok(Mode::Position));
    /// assert_eq!(c.mode(Joint::Elbow), Err(UnknownCode { joint: Joint::Elbow, code: 200 }));
    /// assert_eq!(c.fault(Joint::Shoulder), Ok(None));
    /// assert_eq!(c.fault(Joint::Elbow), Ok(Some(Fault::Watchdog)));
    /// ```
    pub const fn mode(&self, j: Joint) -> Result<Mode, UnknownCode> {
        let code = *j.of(&self.mode);
        match Mode::from_code(code) {
            Some(m) => Ok(m),
            None => Err(UnknownCode { joint: j, code }),
        }
    }

    /// Joint `j`'s bridge state.
    pub const fn bridge(&self, j: Joint) -> Result<Bridge, UnknownCode> {
        let code = *j.of(&self.bridge);
        match Bridge::from_code(code) {
            Some(b) => Ok(b),
            None => Err(UnknownCode { joint: j, code }),
        }
    }

    /// Joint `j`'s drive state.
    pub const fn state(&self, j: Joint) -> Result<DriveState, UnknownCode> {
        let code = *j.of(&self.state);
        match DriveState::from_code(code) {
            Some(s) => Ok(s),
            None => Err(UnknownCode { joint: j, code }),
        }
    }

    /// The wire form of a command's refusals ([`CommandFrame::refused`]).
    pub fn refusal_codes(r: &[Option<Refused>; 2]) -> [Option<u8>; 2] {
        r.map(|r| {
            r.map(|r| match r {
                Refused::NotAllowed { .. } => 0,
                Refused::CauseRemains(f) => f.code(),
                Refused::OffReference => OFF_REFERENCE,
            })
        })
    }

    /// The latched fault of joint `j`, `Ok(None)` for none.
    pub const fn fault(&self, j: Joint) -> Result<Option<Fault>, UnknownCode> {
        match *j.of(&self.fault) {
            None => Ok(None),
            Some(code) => match Fault::from_code(code) {
                Some(f) => Ok(Some(f)),
                None => Err(UnknownCode { joint: j, code }),
            },
        }
    }
}

/// [`CommandFrame::refused`]'s code for [`Refused::OffReference`].
pub const OFF_REFERENCE: u8 = 255;

/// A host command to a drive that measures for itself (the STM32 board), host → drive, at any
/// time; with `control: None` it is the host's heartbeat. The drive applies it before its next
/// control tick and answers the [`CommandFrame`] of that tick with this `seq`. Once a host has
/// sent one, the drive expects one at least every
/// [`LINK_WATCHDOG_TIME`](firmware_core::design::LINK_WATCHDOG_TIME) and trips
/// [`Fault::Watchdog`] otherwise ([`crate::watchdog`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ControlFrame {
    /// The host's sequence number, echoed in the answer.
    pub seq: u32,
    /// [`Control::code`], or `None` for none.
    pub control: Option<u8>,
}

/// A command code as sent: `Ok(None)` for none, `Err(code)` for a code this build does not know.
pub const fn control_of(code: Option<u8>) -> Result<Option<Control>, u8> {
    match code {
        None => Ok(None),
        Some(code) => match Control::from_code(code) {
            Some(c) => Ok(Some(c)),
            None => Err(code),
        },
    }
}

impl MeasurementFrame {
    /// The host's command, `Err(code)` for an unknown code.
    pub const fn command(&self) -> Result<Option<Control>, u8> {
        control_of(self.control)
    }
}

/// Apply a host's command code to both axes: the refusals in their wire form
/// ([`CommandFrame::refused`]; an unknown code is refused on both axes as not allowed).
///
/// ```
/// use firmware_core::design::ArmDesign;
/// use firmware_core::drive_state::Control;
/// use servo_link::message::apply_control;
/// let mut servo = ArmDesign::spec_default().servo().unwrap();
/// assert_eq!(apply_control(&mut servo, None), [None; 2]);
/// assert_eq!(apply_control(&mut servo, Some(200)), [Some(0); 2]); // unknown code
/// // before the bus is up both axes are not ready to switch on: enabling is not allowed
/// let enable = Control::EnableOperation.code();
/// assert_eq!(apply_control(&mut servo, Some(enable)), [Some(0); 2]);
/// ```
pub fn apply_control(servo: &mut ArmServo, code: Option<u8>) -> [Option<u8>; 2] {
    match control_of(code) {
        Ok(None) => [None; 2],
        Ok(Some(c)) => match servo.control(c) {
            Ok(()) => [None; 2],
            Err(r) => CommandFrame::refusal_codes(&r),
        },
        Err(_) => [Some(0); 2],
    }
}

/// What a drive does with one measurement, on every platform (in-process and the QEMU PIL
/// firmware): apply its command to both axes ([`apply_control`]), then run the tick. Returns
/// the tick's outputs and the command's refusals in their wire form.
pub fn serve(servo: &mut ArmServo, m: &MeasurementFrame) -> (ServoOutputs, [Option<u8>; 2]) {
    let refused = apply_control(servo, m.control);
    (servo.tick(&ServoInputs::from(m)), refused)
}

impl From<&MeasurementFrame> for ServoInputs {
    fn from(m: &MeasurementFrame) -> Self {
        Self {
            encoder: m.encoder.map(u32::from),
            link_encoder: m.link_encoder,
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
            bridge: [c0.bridge.code(), c1.bridge.code()],
            state: o.states.map(DriveState::code),
            refused: [None; 2],
            fault: [c0.fault, c1.fault].map(|f| f.map(Fault::code)),
            position: [m0.position, m1.position],
            velocity: [m0.velocity, m1.velocity],
            friction: o.friction,
            winding_temperature: [c0.winding_temperature, c1.winding_temperature],
            link,
            late,
            malformed,
            motor_id: None,
        }
    }
}

/// A motor identification, host → drive ([`Kind::MotorId`](crate::frame::Kind::MotorId));
/// the drive answers every request with a [`MotorIdReply`]. On the wire by variant position
/// (`Start` 0, `Report` 1; pinned by the `codes` test): new variants go at the end.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MotorIdRequest {
    /// Start identifying joint `joint` ([`Joint::index`]: 0 the shoulder, 1 the elbow) where
    /// the joints are, replacing any identification running: the drive derives the
    /// configuration from its design ([`MotorIdConfig::for_design`](firmware_core::motor_id::MotorIdConfig::for_design)) with the nominal motor
    /// `nominal` (the design's if `None`), and from the next measurement on each tick
    /// advances it by one ([`firmware_core::motor_id::commissioning`]).
    Start {
        /// [`Joint::index`] of the joint.
        joint: u8,
        /// The nominal motor the sequence scales by, if not the design's.
        nominal: Option<MotorParams>,
    },
    /// How the identification stands.
    Report,
}

/// Where an identification stands.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorIdStatus {
    /// [`Joint::index`] of the joint.
    pub joint: u8,
    /// [`Phase::code`] after the last tick.
    pub phase: u8,
    /// Ticks from the start to [`Phase::Done`] ([`MotorId::total_ticks`]).
    ///
    /// [`MotorId::total_ticks`]: firmware_core::motor_id::MotorId::total_ticks
    pub ticks: u32,
    /// The estimate, once [`Phase::Done`].
    pub estimate: Option<MotorEstimate>,
}

impl MotorIdStatus {
    /// The phase, `None` for a code this build does not know.
    pub const fn phase(&self) -> Option<Phase> {
        Phase::from_code(self.phase)
    }
}

/// A refused field: a [`ConfigError`] as sent (its strings borrowed from the frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FieldRefused<'a> {
    /// What is wrong.
    pub kind: ErrorKind,
    /// The sub-configuration, if any.
    pub scope: Option<&'a str>,
    /// The field.
    pub field: &'a str,
}

impl From<ConfigError> for FieldRefused<'static> {
    fn from(e: ConfigError) -> Self {
        Self {
            kind: e.kind,
            scope: e.scope,
            field: e.field,
        }
    }
}

/// The drive's answer to a [`MotorIdRequest`]: where the identification stands (`None`:
/// none was started), or the field of a `Start` refused (`joint` for an unknown joint, else
/// the [`MotorIdConfig`](firmware_core::motor_id::MotorIdConfig) field); a refused start leaves a running identification as it was.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorIdReply<'a> {
    /// The status, or the refused field.
    #[serde(borrow)]
    pub result: Result<Option<MotorIdStatus>, FieldRefused<'a>>,
}
