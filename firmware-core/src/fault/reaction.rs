//! What each fault makes the axes do (SPEC section 6): chosen by what is still trustworthy.
//!
//! * **Quick stop** where the axis' own measurements are valid: the velocity reference ramps
//!   from the measured speed to zero at the quick-stop deceleration, on the axis' own encoder
//!   and current loop, then the axis holds its position or brakes.
//! * **Dynamic braking** (both low sides on, chopped at the brake current, see
//!   [`crate::bridge`]) where the feedback itself is in doubt: it needs no sensor and no bus,
//!   and a joint under the paper arm's 80 N m gravity load sinks at about 1.5 rad/s.
//! * **All off** only where braking is unsafe: a measured over-current (possibly a shorted
//!   switch, which the other low side would turn into a shoot-through). A bus over-voltage
//!   brakes: with both low sides on no current reaches the bus, while all off would let the
//!   back-EMF regenerate into it through the diodes whenever it exceeds the bus (SPEC section 6
//!   names over-voltage as an example for all off; braking is the reaction that does not feed
//!   the over-voltage).
//!
//! | fault | faulted axis | every other axis |
//! |---|---|---|
//! | non-finite measurement | brake | quick stop, hold |
//! | non-finite setpoint | quick stop, hold | quick stop, hold |
//! | over-current | off | quick stop, hold |
//! | sustained over-current | quick stop, brake | quick stop, hold |
//! | following error | quick stop, brake | quick stop, hold |
//! | over-speed | quick stop, brake | quick stop, hold |
//! | under-voltage | brake | brake (the bus is shared: each axis sees it itself) |
//! | over-voltage | brake | brake (shared bus) |
//! | position limit | quick stop, brake | quick stop, hold |
//! | numeric | brake | quick stop, hold |
//! | watchdog | quick stop, hold | quick stop, hold |
//! | armature residual | brake | quick stop, hold |
//! | current tracking | brake | quick stop, hold |
//! | motion residual | quick stop, brake | quick stop, hold |
//! | tick overrun | brake | brake (the processor's timing is shared: no loop can be trusted) |
//! | over-temperature | quick stop, brake | quick stop, hold |
//!
//! "Hold" keeps the position with the axis' own loops (the other axis' fault does not make
//! this one's control untrustworthy); "brake" after a quick stop lets an axis whose control
//! failed (a stall, a collision, a lost track) yield slowly instead of pushing on. An
//! over-temperature axis stops at its full current limit (a quick stop lasts a fraction of a
//! second, against thermal time constants of seconds to minutes), then brakes rather than
//! holds: the holding current is what heats it, and a braked joint under gravity sinks (about
//! 1.5 rad/s under the paper arm's load) instead of falling.

use super::Fault;

/// How an axis reacts to a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum Reaction {
    /// Quick stop on the axis' own feedback, then hold the position reached.
    QuickStopHold = 1,
    /// Quick stop on the axis' own feedback, then dynamic braking.
    QuickStopBrake = 2,
    /// Dynamic braking at once, chopped at the brake current.
    Brake = 3,
    /// Every switch off at once (the motor coasts against the body diodes).
    Off = 4,
}

impl Reaction {
    /// A short stable name for logs and tables.
    pub const fn name(self) -> &'static str {
        match self {
            Reaction::QuickStopHold => "quick stop, hold",
            Reaction::QuickStopBrake => "quick stop, brake",
            Reaction::Brake => "brake",
            Reaction::Off => "off",
        }
    }
}

impl Fault {
    /// The faulted axis' reaction (the table of [`crate::fault::reaction`]).
    ///
    /// ```
    /// use firmware_core::fault::{Fault, Reaction};
    /// assert_eq!(Fault::ArmatureResidual.reaction(), Reaction::Brake);
    /// assert_eq!(Fault::OverCurrent.reaction(), Reaction::Off);
    /// assert_eq!(Fault::Watchdog.reaction(), Reaction::QuickStopHold);
    /// ```
    pub const fn reaction(self) -> Reaction {
        match self {
            Fault::NonFiniteMeasurement
            | Fault::UnderVoltage
            | Fault::OverVoltage
            | Fault::Numeric
            | Fault::ArmatureResidual
            | Fault::CurrentTracking
            | Fault::TickOverrun
            | Fault::LinkEncoder => Reaction::Brake,
            Fault::OverCurrent => Reaction::Off,
            Fault::NonFiniteSetpoint | Fault::Watchdog => Reaction::QuickStopHold,
            Fault::SustainedOverCurrent
            | Fault::FollowingError
            | Fault::OverSpeed
            | Fault::PositionLimit
            | Fault::MotionResidual
            | Fault::OverTemperature => Reaction::QuickStopBrake,
        }
    }

    /// The reaction of an axis whose own monitor did not trip when another axis faulted
    /// with `self`: a quick stop and hold, except for what the axes share: the bus, which every
    /// axis sees itself, and the processor's tick, on which every axis' loops run.
    pub const fn reaction_elsewhere(self) -> Reaction {
        match self {
            Fault::UnderVoltage | Fault::OverVoltage | Fault::TickOverrun => Reaction::Brake,
            _ => Reaction::QuickStopHold,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Only the fault where braking is unsafe (a possibly shorted switch) coasts; the faults
    /// that put the feedback or the current path in doubt brake without a quick stop (which
    /// would run on that feedback).
    #[test]
    fn coasting_only_where_braking_is_unsafe() {
        let off: heapless::Vec<Fault, 17> = Fault::ALL
            .into_iter()
            .filter(|f| f.reaction() == Reaction::Off)
            .collect();
        assert_eq!(off.as_slice(), &[Fault::OverCurrent]);
        for f in [
            Fault::NonFiniteMeasurement,
            Fault::ArmatureResidual,
            Fault::CurrentTracking,
        ] {
            assert_eq!(f.reaction(), Reaction::Brake, "{f:?}");
        }
        for f in Fault::ALL {
            if !matches!(
                f,
                Fault::UnderVoltage | Fault::OverVoltage | Fault::TickOverrun
            ) {
                assert_eq!(f.reaction_elsewhere(), Reaction::QuickStopHold, "{f:?}");
            }
        }
    }
}
