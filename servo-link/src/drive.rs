//! The drive's end of a session, on every platform (the QEMU PIL firmware and, in this
//! process, the host's mirror of it): the stack built from the [`Setup`], and the motor
//! identification the host may start on it ([`MotorIdRequest`]).
//!
//! Each measurement is served as [`serve`] does (the host's command, then one tick), with the
//! tick run by the identification while one is started
//! ([`Commissioning::tick`]: its mode and setpoint on the joint, a position hold on the other)
//! and by the stack's own arm task otherwise. The identification runs on after
//! [`Phase::Done`] or a failure, holding the joint where it started, until a new setup or a
//! new start.
//!
//! ```
//! use firmware_core::design::ArmDesign;
//! use firmware_core::motor_id::Phase;
//! use servo_link::drive::DriveEnd;
//! use servo_link::frame::Stats;
//! use servo_link::message::{MeasurementFrame, MotorIdRequest, Setup};
//! let setup = Setup { design: ArmDesign::spec_default(), uptime: 0 };
//! let mut d = DriveEnd::new(&setup).unwrap();
//! assert_eq!(d.motor_id(&MotorIdRequest::Report).result, Ok(None));
//! let start = MotorIdRequest::Start { joint: 1, nominal: None };
//! let status = d.motor_id(&start).result.unwrap().unwrap();
//! assert_eq!((status.joint, status.phase()), (1, Some(Phase::Settle)));
//! let m = MeasurementFrame { seq: 1, bus_voltage: 48.0, ..MeasurementFrame::default() };
//! let c = d.answer(&m, Stats::default(), 0, 0);
//! assert_eq!(c.motor_id, Some(Phase::Settle.code()));
//! // an unknown joint is refused by name
//! let bad = MotorIdRequest::Start { joint: 2, nominal: None };
//! assert_eq!(d.motor_id(&bad).result.unwrap_err().field, "joint");
//! ```

use firmware_core::design::{ArmDesign, DesignError};
use firmware_core::error::{ConfigError, ErrorKind};
use firmware_core::joint::Joint;
use firmware_core::motor_id::Phase;
use firmware_core::motor_id::commissioning::Commissioning;
use firmware_core::servo::{ArmServo, ServoInputs, ServoOutputs};

use crate::frame::Stats;
#[cfg(doc)]
use crate::message::serve;
use crate::message::{
    CommandFrame, MeasurementFrame, MotorIdReply, MotorIdRequest, MotorIdStatus, Setup,
    apply_control,
};

/// The stack, its design and the identification running on it (fixed size).
#[derive(Debug, Clone)]
pub struct DriveEnd {
    servo: ArmServo,
    design: ArmDesign,
    commissioning: Option<Commissioning>,
    /// Each joint's decoded angle after the last tick, rad (the design's origin before the
    /// first).
    position: [f32; 2],
}

impl DriveEnd {
    /// Build the stack of `setup` ([`ArmDesign::servo_at`]); `Err` names the refused field.
    pub fn new(setup: &Setup) -> Result<Self, DesignError> {
        Ok(Self {
            servo: setup.design.servo_at(setup.uptime)?,
            design: setup.design,
            commissioning: None,
            position: setup.design.origin,
        })
    }

    /// The stack.
    pub const fn servo(&self) -> &ArmServo {
        &self.servo
    }

    /// The stack, e.g. to trip it on a link watchdog.
    pub fn servo_mut(&mut self) -> &mut ArmServo {
        &mut self.servo
    }

    /// The identification, if one was started.
    pub const fn commissioning(&self) -> Option<&Commissioning> {
        self.commissioning.as_ref()
    }

    /// One measurement: its command to both axes ([`apply_control`]), then the tick (the
    /// identification's while one runs). Returns the tick's outputs and the command's
    /// refusals in their wire form.
    pub fn serve(&mut self, m: &MeasurementFrame) -> (ServoOutputs, [Option<u8>; 2]) {
        let refused = apply_control(&mut self.servo, m.control);
        let x = ServoInputs::from(m);
        let out = match &mut self.commissioning {
            Some(c) => c.tick(&mut self.servo, &x),
            None => self.servo.tick(&x),
        };
        let [m0, m1] = &out.measurements;
        self.position = [m0.position, m1.position];
        (out, refused)
    }

    /// [`DriveEnd::serve`], answered as the [`CommandFrame`] of `m.seq` (`link`, `late`,
    /// `malformed`: the drive's receive counters), with the identification's phase.
    pub fn answer(
        &mut self,
        m: &MeasurementFrame,
        link: Stats,
        late: u32,
        malformed: u32,
    ) -> CommandFrame {
        let (o, refused) = self.serve(m);
        CommandFrame {
            refused,
            motor_id: self.commissioning.as_ref().map(|c| c.phase().code()),
            ..CommandFrame::from_outputs(m.seq, &o, link, late, malformed)
        }
    }

    /// Where the identification stands (`None`: none was started).
    pub fn motor_id_status(&self) -> Option<MotorIdStatus> {
        self.commissioning.as_ref().map(|c| MotorIdStatus {
            joint: c.joint().index() as u8,
            phase: c.phase().code(),
            ticks: c.ticks(),
            estimate: c.estimate(),
        })
    }

    /// Answer a host's [`MotorIdRequest`]: a `Start` validated and started at the joints'
    /// angles of the last tick (a refused one changes nothing), then the status.
    pub fn motor_id(&mut self, r: &MotorIdRequest) -> MotorIdReply<'static> {
        if let MotorIdRequest::Start { joint, nominal } = *r {
            let started = Joint::from_index(usize::from(joint))
                .ok_or(ConfigError::new(ErrorKind::OutOfRange, "joint"))
                .and_then(|j| Commissioning::start(&self.design, j, nominal, self.position));
            match started {
                Ok(c) => self.commissioning = Some(c),
                Err(e) => {
                    return MotorIdReply {
                        result: Err(e.into()),
                    };
                }
            }
        }
        MotorIdReply {
            result: Ok(self.motor_id_status()),
        }
    }

    /// The phase of the identification, if one was started.
    pub fn motor_id_phase(&self) -> Option<Phase> {
        self.commissioning.as_ref().map(Commissioning::phase)
    }
}
