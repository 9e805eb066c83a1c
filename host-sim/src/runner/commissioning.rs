//! One joint commanded tick by tick from outside the runner (mode and setpoint each tick), the
//! other holding its position: the path firmware-core's motor identification
//! ([`firmware_core::motor_id`]) drives the simulated plant by, as a board's commissioning
//! task drives its cascade.

use firmware_core::cascade::{Mode, Setpoint};
use firmware_core::joint::Joint;
use firmware_core::servo::{ServoInputs, ServoOutputs};
use servo_link::message::MeasurementFrame;

use super::{Excitation, Runner, TraceRow, in_process_answer};
use crate::scenario::{LoopKind, Scenario};

impl Runner {
    /// As [`Runner::new`], but with both axes in position mode holding their starting angles
    /// (cascade structure, the scenario's trajectory unused), ready for
    /// [`Runner::step_commanded`] on `joint`.
    pub fn commanded(scenario: &Scenario, joint: Joint) -> Result<Self, String> {
        Self::with_excitation(
            scenario,
            Excitation {
                joint,
                loop_kind: LoopKind::Position,
                signal: Box::new(|_| 0.0),
            },
        )
    }

    /// One control tick with `joint` in `mode` following `setpoint` (from this tick on), the
    /// other axis holding its starting angle. Returns the recorded row (if the tick is
    /// recorded), the measurement the drives took and what they made of it (decoded angles,
    /// PLL speeds, duties). `Err` when the axis refuses the mode (a latched fault).
    pub fn step_commanded(
        &mut self,
        joint: Joint,
        mode: Mode,
        setpoint: Setpoint,
    ) -> Result<(Option<TraceRow>, MeasurementFrame, ServoOutputs), String> {
        self.servo
            .set_mode(joint, mode)
            .map_err(|f| format!("{joint}: mode {mode:?} refused: {f:?}"))?;
        let (t, frame) = self.sample();
        *joint.of_mut(&mut self.setpoints) = setpoint;
        let x = ServoInputs::from(&frame);
        let out = self.servo.tick_with(&x, &self.setpoints);
        let cmd = in_process_answer(&frame, &out);
        let [c0, c1] = &out.commands;
        let row = self.apply(
            t,
            &frame,
            &cmd,
            [c0.bridge, c1.bridge],
            [c0.fault, c1.fault],
        );
        Ok((row, frame, out))
    }
}
