//! A motor identification on the two-joint stack, as a board's commissioning task runs it:
//! [`Commissioning`] owns the [`MotorId`] state machine of one joint, and each control tick
//! puts that joint in the machine's mode with its setpoint, holds the other joint in position
//! mode at its angle of the start, runs the stack ([`ArmServo::tick_with`]) and feeds the
//! tick's own measurements to the machine: the decoded angle, the PLL speed, the ADC current,
//! the duty of the previous tick times that tick's measured bus voltage, the links' gravity
//! model at the measured pose and the winding estimate. The command the machine returns is
//! applied from the next tick on (the drive's one-tick computation delay).
//!
//! A tick is the stack's tick, one gravity evaluation (two `sin`) and one [`MotorId::step`]:
//! O(1), no allocation. On a latched fault the axes stay in their fault reaction (the stack
//! refuses the mode; the machine runs on, its commands ignored), and the host sees the fault
//! in the command frame.
//!
//! ```
//! use firmware_core::design::ArmDesign;
//! use firmware_core::joint::Joint;
//! use firmware_core::motor_id::Phase;
//! use firmware_core::motor_id::commissioning::Commissioning;
//! use firmware_core::servo::ServoInputs;
//! let d = ArmDesign::spec_default();
//! let mut servo = d.servo().unwrap();
//! let mut c = Commissioning::start(&d, Joint::Elbow, None, d.origin).unwrap();
//! let x = ServoInputs { encoder: [0; 2], link_encoder: [0; 2], current: [0.0; 2], bus_voltage: 48.0 };
//! for _ in 0..10 {
//!     c.tick(&mut servo, &x);
//! }
//! assert_eq!(c.phase(), Phase::Settle);
//! assert!(c.ticks() > 10);
//! ```

use nalgebra::Vector2;

use super::{
    MotorEstimate, MotorId, MotorIdCommand, MotorIdConfig, MotorIdInputs, MotorIdState, Phase,
};
use crate::arm::Arm;
use crate::cascade::{Mode, Setpoint};
use crate::design::ArmDesign;
use crate::error::ConfigError;
use crate::joint::Joint;
use crate::motor::MotorParams;
use crate::servo::{ArmServo, ServoInputs, ServoOutputs};

/// One joint's motor identification on the stack (fixed size; [`Commissioning::start`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commissioning {
    joint: Joint,
    id: MotorId,
    state: MotorIdState,
    /// The command for the next tick.
    command: MotorIdCommand,
    /// The other joint's setpoint: a position hold at its angle of the start.
    hold: Setpoint,
    /// The identified joint's duty of the last tick times that tick's bus voltage, V.
    voltage: f32,
    /// The links, for the gravity model at the measured pose.
    arm: Arm<f32>,
}

impl Commissioning {
    /// Start identifying `joint` on a stack of design `design` whose joints are at `pose`
    /// (rad; the angles of the last tick, the design's origin before the first): the
    /// configuration by [`MotorIdConfig::for_design`] (with the nominal motor `nominal`, the
    /// design's if `None`), validated by [`MotorId::new`]; the first command a hold of
    /// `pose[j]`.
    pub fn start(
        design: &ArmDesign,
        joint: Joint,
        nominal: Option<MotorParams>,
        pose: [f32; 2],
    ) -> Result<Self, ConfigError> {
        let cfg = MotorIdConfig::for_design(design, joint, nominal, pose)?;
        let id = MotorId::new(&cfg)?;
        let mut state = id.start();
        let command = id.step(&mut state, &MotorIdInputs::at_rest(*joint.of(&pose)));
        Ok(Self {
            joint,
            id,
            state,
            command,
            hold: Setpoint {
                position: *joint.other().of(&pose),
                ..Setpoint::default()
            },
            voltage: 0.0,
            arm: design.arm,
        })
    }

    /// One control tick of `servo` on the samples `x` with the identification's setpoints;
    /// returns the stack's outputs.
    pub fn tick(&mut self, servo: &mut ArmServo, x: &ServoInputs) -> ServoOutputs {
        let j = self.joint;
        // a latched fault refuses the mode: the axis stays in its reaction
        let _ = servo.set_mode(j, self.command.mode);
        let _ = servo.set_mode(j.other(), Mode::Position);
        let mut setpoints = [self.hold; 2];
        *j.of_mut(&mut setpoints) = self.command.setpoint;
        let out = servo.tick_with(x, &setpoints);
        let [m0, m1] = &out.measurements;
        let g = self.arm.gravity(&Vector2::new(m0.position, m1.position));
        let m = j.of(&out.measurements);
        let c = j.of(&out.commands);
        let inputs = MotorIdInputs {
            position: m.position,
            velocity: m.velocity.unwrap_or(0.0),
            current: *j.of(&x.current),
            voltage: self.voltage,
            gravity: match j {
                Joint::Shoulder => g.x,
                Joint::Elbow => g.y,
            },
            temperature: c.winding_temperature,
        };
        self.voltage = c.duty * x.bus_voltage;
        self.command = self.id.step(&mut self.state, &inputs);
        out
    }

    /// The joint being identified.
    pub const fn joint(&self) -> Joint {
        self.joint
    }

    /// The state the sequence is in (after the last tick).
    pub const fn phase(&self) -> Phase {
        self.state.phase()
    }

    /// The estimate, once [`Phase::Done`].
    pub const fn estimate(&self) -> Option<MotorEstimate> {
        self.state.estimate()
    }

    /// Ticks from the start to [`Phase::Done`] ([`MotorId::total_ticks`]).
    pub const fn ticks(&self) -> u32 {
        self.id.total_ticks()
    }

    /// The identification's configuration.
    pub const fn config(&self) -> &MotorIdConfig {
        self.id.config()
    }
}
