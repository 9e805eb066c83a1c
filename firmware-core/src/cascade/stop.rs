//! The axis' fault reactions and quick stop ([`Phase`]), and its residual supervision.

use super::{Cascade, Measurement, Mode, Setpoint};
use crate::bridge::Bridge;
use crate::fault::Fault;
use crate::fault::reaction::Reaction;
use crate::fault::residual::armature_residual;
use crate::math::{abs, clamp};
use crate::thermal::WindingTemperature;

/// What an axis does besides following its mode (see the module diagram of
/// [`crate::cascade`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(u8)]
pub enum Phase {
    /// Running the requested mode.
    Run = 0,
    /// Quick stop: the velocity reference ramping to zero.
    QuickStop = 1,
    /// Holding the position a quick stop reached.
    Hold = 2,
    /// Dynamic braking, chopped at the brake current.
    Brake = 3,
    /// Every switch off.
    Off = 4,
}

/// What follows a quick stop's ramp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub(super) enum AfterStop {
    Hold,
    Brake,
}

/// The phase with its data.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub(super) enum Stop {
    Run,
    /// The velocity reference, rad/s, and what follows at standstill.
    Ramp {
        speed: f32,
        then: AfterStop,
    },
    /// The position held, rad.
    Hold {
        position: f32,
    },
    Brake,
    Off,
}

impl Cascade {
    /// The axis' phase.
    pub const fn phase(&self) -> Phase {
        match self.stop {
            Stop::Run => Phase::Run,
            Stop::Ramp { .. } => Phase::QuickStop,
            Stop::Hold { .. } => Phase::Hold,
            Stop::Brake => Phase::Brake,
            Stop::Off => Phase::Off,
        }
    }

    /// Quick stop (a host's command, or the stack's reaction to the other axis' fault): ramp
    /// the velocity reference from the last measured speed to zero, then hold the position
    /// reached. An axis that is not driving stays off; one already stopping, braking or
    /// faulted keeps what it does. `true` when a quick stop started.
    pub fn quick_stop(&mut self) -> bool {
        if self.stop != Stop::Run || self.faults.fault().is_some() {
            return false;
        }
        self.react(Reaction::QuickStopHold);
        matches!(self.stop, Stop::Ramp { .. })
    }

    /// Quick stop, then dynamic braking (how an axis leaves operation on a host's command: it
    /// never coasts). An axis that is not driving starts braking at once.
    pub fn stop_and_brake(&mut self) {
        if self.faults.fault().is_none() && self.stop != Stop::Brake {
            self.react(Reaction::QuickStopBrake);
            if self.stop == Stop::Off {
                self.brake();
            }
        }
    }

    /// Dynamic braking at once, without a fault (e.g. after a fault reset, so that a braking
    /// joint does not start to coast).
    pub fn brake(&mut self) {
        self.stop = Stop::Brake;
        self.chopper.start(self.last.map_or(0.0, |m| m.current));
    }

    /// Leave a quick stop, a hold or a brake and run the requested mode again (bumplessly from
    /// a ramp or a hold). Refused with the latched fault while one is latched; `Ok` and
    /// nothing done while running.
    pub fn resume(&mut self) -> Result<(), Fault> {
        if let Some(f) = self.faults.fault() {
            return Err(f);
        }
        self.stop = Stop::Run;
        Ok(())
    }

    /// Start `reaction` from the last tick's speed and current.
    pub(super) fn react(&mut self, reaction: Reaction) {
        let driving = self.active != Mode::Disabled || self.stop != Stop::Run;
        let (w_lo, w_hi) = self.coef.position.output_limits();
        let speed = if self.speed.is_finite() {
            clamp(self.speed, w_lo, w_hi)
        } else {
            0.0
        };
        let feedback = self.speed.is_finite()
            && self
                .last
                .is_some_and(|m| m.position.is_finite() && m.current.is_finite());
        self.stop = match reaction {
            Reaction::QuickStopHold if driving && feedback => Stop::Ramp {
                speed,
                then: AfterStop::Hold,
            },
            Reaction::QuickStopBrake if driving && feedback => Stop::Ramp {
                speed,
                then: AfterStop::Brake,
            },
            Reaction::QuickStopHold if !driving => Stop::Off,
            Reaction::Off => Stop::Off,
            _ => Stop::Brake,
        };
        if self.stop == Stop::Brake {
            self.chopper.start(self.last.map_or(0.0, |m| m.current));
        }
    }

    /// Advance a quick stop by one tick: the reference steps toward zero by the deceleration
    /// times `h`; at zero with `|w| <= standstill_speed` it holds `m.position` or brakes. A
    /// non-finite measurement during a ramp or a hold brakes.
    pub(super) fn advance_stop(&mut self, m: &Measurement, w: f32) {
        let finite = w.is_finite() && m.position.is_finite() && m.current.is_finite();
        match self.stop {
            Stop::Ramp { .. } | Stop::Hold { .. } if !finite => {
                self.stop = Stop::Brake;
                self.chopper.start(m.current);
            }
            Stop::Ramp { speed, then } => {
                let step = self.coef.quick_stop_step;
                let next = if abs(speed) <= step {
                    0.0
                } else {
                    speed - step * speed.signum()
                };
                self.stop = if next == 0.0 && abs(w) <= self.coef.standstill_speed {
                    match then {
                        AfterStop::Hold => Stop::Hold {
                            position: m.position,
                        },
                        AfterStop::Brake => {
                            self.chopper.start(m.current);
                            Stop::Brake
                        }
                    }
                } else {
                    Stop::Ramp { speed: next, then }
                };
            }
            _ => {}
        }
    }

    /// The mode and setpoint the loops run on this tick: the requested ones while running, the
    /// ramp's or the hold's (with the torque feedforward held from the last running tick)
    /// while stopping.
    pub(super) fn effective(&self, sp: &Setpoint) -> (Mode, Setpoint) {
        // the anticogging feedforward is the rotor's, not the motion's: it goes on in a
        // commanded quick stop; a fault's reaction does without it (a frozen encoder would
        // hold the table at one count)
        let trusted = self.faults.fault().is_none() && sp.current_feedforward.is_finite();
        let held = Setpoint {
            torque: self.held_torque,
            current_feedforward: if trusted { sp.current_feedforward } else { 0.0 },
            ..Setpoint::default()
        };
        match self.stop {
            Stop::Run => (self.mode, *sp),
            Stop::Ramp { speed, .. } => (
                Mode::Velocity,
                Setpoint {
                    velocity: speed,
                    ..held
                },
            ),
            Stop::Hold { position } => (Mode::Position, Setpoint { position, ..held }),
            Stop::Brake | Stop::Off => (Mode::Disabled, *sp),
        }
    }

    /// The residual monitors for this tick ([`crate::fault::residual`]); `Some` on a trip.
    /// The electrical residual needs a known armature voltage over the last tick (the bridge
    /// switching or braking); the current tracking a current loop that ran unsaturated.
    pub(super) fn supervise(&mut self, m: &Measurement) -> Option<Fault> {
        let c = &self.coef;
        // R(T̂) where the winding is modelled: the residual is not to read its heating as a fault
        let resistance = self
            .winding
            .as_ref()
            .map_or(c.resistance, WindingTemperature::resistance);
        let mut trip = None;
        if let Some(f) = &mut self.armature {
            match self.previous {
                Some(p) if p.bridge != Bridge::Off => {
                    let u = if p.bridge == Bridge::Switching {
                        p.duty * m.bus_voltage
                    } else {
                        0.0
                    };
                    // the encoder's mean speed over the tick: no PLL lag
                    let w_mean = (m.position - p.position) * c.inv_h;
                    let r = armature_residual(
                        u,
                        (p.current, m.current),
                        w_mean,
                        resistance,
                        c.l_over_h,
                        c.back_emf,
                    );
                    if f.update(r) {
                        trip = Some(Fault::ArmatureResidual);
                    }
                }
                _ => f.reset(),
            }
        }
        if let Some(f) = &mut self.tracking {
            match self.previous {
                Some(p) if p.bridge == Bridge::Switching => {
                    if !p.saturated && f.update(p.current_ref - m.current) {
                        trip = trip.or(Some(Fault::CurrentTracking));
                    }
                }
                _ => f.reset(),
            }
        }
        trip
    }

    /// The residual monitor whose filtered value is above its threshold, if any.
    pub(super) fn residual_above(&self) -> Option<Fault> {
        if self.armature.is_some_and(|f| f.above()) {
            Some(Fault::ArmatureResidual)
        } else if self.tracking.is_some_and(|f| f.above()) {
            Some(Fault::CurrentTracking)
        } else {
            None
        }
    }

    /// Over-temperature while the estimate is above the maximum, and after it was, until it
    /// has cooled to the warning temperature (whatever fault was latched first).
    pub(super) fn still_hot(&self) -> Option<Fault> {
        let t = self.winding?;
        (t.over_maximum() || t.cooling()).then_some(Fault::OverTemperature)
    }

    /// The filtered electrical residual (V) and current-tracking error (A), where monitored.
    pub fn residuals(&self) -> (Option<f32>, Option<f32>) {
        (
            self.armature.map(|f| f.value()),
            self.tracking.map(|f| f.value()),
        )
    }
}
