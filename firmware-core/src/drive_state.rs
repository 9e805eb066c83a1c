//! The drive state machine of CiA 402 (IEC 61800-7-201), per axis and for the stack.
//!
//! ```text
//!                 power on
//!                    │ 0
//!                    ▼
//!       ┌──── NotReadyToSwitchOn ◀───────────────┐ bus outside its window
//!       │            │ 1  bus within its window  │ (bridge idle: nothing latched)
//!       │            ▼                           │
//!       │     SwitchOnDisabled ◀──────────────────────────────┐ 15 fault reset
//!       │        │ 2 ▲ 7, 9, 10, 12                           │   (cause gone)
//!       │        ▼   │                                        │
//!       │     ReadyToSwitchOn ◀── 8 ──┐                    Fault
//!       │        │ 3 ▲ 6              │                       ▲ 14 reaction done
//!       │        ▼   │                │                       │
//!       │     SwitchedOn ◀── 5 ──┐    │            FaultReactionActive
//!       │        │ 4             │    │                       ▲ 13 any fault
//!       │        ▼               │    │                       │ (every state)
//!       │     OperationEnabled ──┴────┘
//!       │        │ 11 quick stop ▲ 16 enable operation
//!       │        ▼               │
//!       │     QuickStopActive ───┘
//! ```
//!
//! | # | from | command or event | to |
//! |---|---|---|---|
//! | 1 | not ready to switch on | the bus within its window (the drive) | switch on disabled |
//! | 2 | switch on disabled | shutdown | ready to switch on |
//! | 3 | ready to switch on | switch on | switched on |
//! | 4 | switched on | enable operation | operation enabled |
//! | 5 | operation enabled | disable operation | switched on |
//! | 6 | switched on | shutdown | ready to switch on |
//! | 7 | ready to switch on | disable voltage, quick stop | switch on disabled |
//! | 8 | operation enabled | shutdown | ready to switch on |
//! | 9 | operation enabled | disable voltage | switch on disabled |
//! | 10 | switched on | disable voltage, quick stop | switch on disabled |
//! | 11 | operation enabled | quick stop | quick stop active |
//! | 12 | quick stop active | disable voltage | switch on disabled |
//! | 13 | any | a fault (the drive) | fault reaction active |
//! | 14 | fault reaction active | the reaction done (the drive) | fault |
//! | 15 | fault | fault reset, accepted only when the cause is gone | switch on disabled |
//! | 16 | quick stop active | enable operation | operation enabled |
//!
//! Leaving operation enabled by a command (5, 8, 9) is a quick stop followed by dynamic
//! braking, never a coast: the joint does not fall when the host disables it. Entering it
//! again (4, 16) after the motion was interrupted restarts the stack's reference from its
//! start, and is refused ([`Refused::OffReference`]) while a joint is farther from that start
//! than its following-error limit; no axis is enabled while another is faulted. In every state
//! below operation enabled an axis drives no torque; one that was driving keeps braking.

use crate::fault::Fault;

/// A CiA 402 drive state. The code goes on the wire ([`DriveState::code`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum DriveState {
    /// Initialising; the bus is not yet within its window.
    NotReadyToSwitchOn = 0,
    /// Ready for the host; no torque.
    SwitchOnDisabled = 1,
    /// Shut down, waiting to be switched on; no torque.
    ReadyToSwitchOn = 2,
    /// Power stage ready; no torque.
    SwitchedOn = 3,
    /// Driving the mode.
    OperationEnabled = 4,
    /// A commanded quick stop: ramping down, then holding.
    QuickStopActive = 5,
    /// A fault's reaction is running (a quick stop ramp).
    FaultReactionActive = 6,
    /// Faulted: holding, braking or off per the fault's reaction, until a fault reset.
    Fault = 7,
}

/// A host's command to a drive (the CiA 402 controlword's commands). The code goes on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum Control {
    /// To ready to switch on (2, 6, 8).
    Shutdown = 1,
    /// To switched on (3).
    SwitchOn = 2,
    /// To operation enabled (4, 16).
    EnableOperation = 3,
    /// From operation enabled to switched on (5).
    DisableOperation = 4,
    /// To switch on disabled (7, 9, 10, 12).
    DisableVoltage = 5,
    /// Quick stop (7, 10, 11).
    QuickStop = 6,
    /// Leave the fault state if its cause is gone (15).
    FaultReset = 7,
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Refused {
    /// The command has no transition from the state the axis is in.
    NotAllowed {
        /// The axis' state.
        state: DriveState,
        /// The command.
        control: Control,
    },
    /// A fault reset while the fault's cause still holds (the condition named).
    CauseRemains(Fault),
    /// Enabling operation again after the motion was interrupted restarts the reference from
    /// its start; refused while the joint is farther from it than its following-error limit
    /// (the arm would lurch to it).
    OffReference,
}

impl DriveState {
    /// Every state, in code order.
    pub const ALL: [DriveState; 8] = [
        DriveState::NotReadyToSwitchOn,
        DriveState::SwitchOnDisabled,
        DriveState::ReadyToSwitchOn,
        DriveState::SwitchedOn,
        DriveState::OperationEnabled,
        DriveState::QuickStopActive,
        DriveState::FaultReactionActive,
        DriveState::Fault,
    ];

    /// A stable one-byte code: the explicit discriminant.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The state with `code`, `None` for an unknown code.
    ///
    /// ```
    /// use firmware_core::drive_state::DriveState;
    /// for s in DriveState::ALL {
    ///     assert_eq!(DriveState::from_code(s.code()), Some(s));
    /// }
    /// assert_eq!(DriveState::from_code(8), None);
    /// ```
    pub const fn from_code(code: u8) -> Option<DriveState> {
        if (code as usize) < Self::ALL.len() {
            Some(Self::ALL[code as usize])
        } else {
            None
        }
    }

    /// A short stable name for logs and reports.
    pub const fn name(self) -> &'static str {
        match self {
            DriveState::NotReadyToSwitchOn => "not-ready-to-switch-on",
            DriveState::SwitchOnDisabled => "switch-on-disabled",
            DriveState::ReadyToSwitchOn => "ready-to-switch-on",
            DriveState::SwitchedOn => "switched-on",
            DriveState::OperationEnabled => "operation-enabled",
            DriveState::QuickStopActive => "quick-stop-active",
            DriveState::FaultReactionActive => "fault-reaction-active",
            DriveState::Fault => "fault",
        }
    }

    /// Whether the axis may drive torque in this state.
    pub const fn drives(self) -> bool {
        matches!(
            self,
            DriveState::OperationEnabled
                | DriveState::QuickStopActive
                | DriveState::FaultReactionActive
        )
    }

    /// The state a host command leads to from `self` (transitions 2-12 and 16 of the table);
    /// `None` where the command has no transition. A fault reset (15) is decided by the caller,
    /// which knows whether the cause is gone.
    ///
    /// ```
    /// use firmware_core::drive_state::{Control, DriveState};
    /// let s = DriveState::SwitchOnDisabled;
    /// assert_eq!(s.after(Control::Shutdown), Some(DriveState::ReadyToSwitchOn));
    /// assert_eq!(s.after(Control::EnableOperation), None); // not in one step
    /// ```
    pub const fn after(self, c: Control) -> Option<DriveState> {
        use Control as C;
        use DriveState as S;
        Some(match (self, c) {
            (S::SwitchOnDisabled, C::Shutdown) => S::ReadyToSwitchOn,
            (S::ReadyToSwitchOn, C::SwitchOn) => S::SwitchedOn,
            (S::SwitchedOn, C::EnableOperation) => S::OperationEnabled,
            (S::OperationEnabled, C::DisableOperation) => S::SwitchedOn,
            (S::SwitchedOn | S::OperationEnabled, C::Shutdown) => S::ReadyToSwitchOn,
            (S::ReadyToSwitchOn | S::SwitchedOn, C::DisableVoltage | C::QuickStop) => {
                S::SwitchOnDisabled
            }
            (S::OperationEnabled | S::QuickStopActive, C::DisableVoltage) => S::SwitchOnDisabled,
            (S::OperationEnabled, C::QuickStop) => S::QuickStopActive,
            (S::QuickStopActive, C::EnableOperation) => S::OperationEnabled,
            // repeating the state's own command is accepted and changes nothing
            (S::ReadyToSwitchOn, C::Shutdown) => S::ReadyToSwitchOn,
            (S::SwitchOnDisabled, C::DisableVoltage) => S::SwitchOnDisabled,
            (S::QuickStopActive, C::QuickStop) => S::QuickStopActive,
            (S::OperationEnabled, C::EnableOperation) => S::OperationEnabled,
            _ => return None,
        })
    }
}

impl Control {
    /// Every command, in code order.
    pub const ALL: [Control; 7] = [
        Control::Shutdown,
        Control::SwitchOn,
        Control::EnableOperation,
        Control::DisableOperation,
        Control::DisableVoltage,
        Control::QuickStop,
        Control::FaultReset,
    ];

    /// A stable one-byte code: the explicit discriminant (0 is left for "no command").
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The command with `code`, `None` for 0 or an unknown code.
    pub const fn from_code(code: u8) -> Option<Control> {
        if code >= 1 && (code as usize) <= Self::ALL.len() {
            Some(Self::ALL[code as usize - 1])
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table of the module doc, transition by transition, and nothing else: every
    /// (state, command) pair not listed is refused.
    #[test]
    fn transitions_are_exactly_the_table() {
        use Control as C;
        use DriveState as S;
        let table = [
            (S::SwitchOnDisabled, C::Shutdown, S::ReadyToSwitchOn), // 2
            (S::ReadyToSwitchOn, C::SwitchOn, S::SwitchedOn),       // 3
            (S::SwitchedOn, C::EnableOperation, S::OperationEnabled), // 4
            (S::OperationEnabled, C::DisableOperation, S::SwitchedOn), // 5
            (S::SwitchedOn, C::Shutdown, S::ReadyToSwitchOn),       // 6
            (S::ReadyToSwitchOn, C::DisableVoltage, S::SwitchOnDisabled), // 7
            (S::ReadyToSwitchOn, C::QuickStop, S::SwitchOnDisabled), // 7
            (S::OperationEnabled, C::Shutdown, S::ReadyToSwitchOn), // 8
            (S::OperationEnabled, C::DisableVoltage, S::SwitchOnDisabled), // 9
            (S::SwitchedOn, C::DisableVoltage, S::SwitchOnDisabled), // 10
            (S::SwitchedOn, C::QuickStop, S::SwitchOnDisabled),     // 10
            (S::OperationEnabled, C::QuickStop, S::QuickStopActive), // 11
            (S::QuickStopActive, C::DisableVoltage, S::SwitchOnDisabled), // 12
            (S::QuickStopActive, C::EnableOperation, S::OperationEnabled), // 16
            // idempotent repeats
            (S::ReadyToSwitchOn, C::Shutdown, S::ReadyToSwitchOn),
            (S::SwitchOnDisabled, C::DisableVoltage, S::SwitchOnDisabled),
            (S::QuickStopActive, C::QuickStop, S::QuickStopActive),
            (S::OperationEnabled, C::EnableOperation, S::OperationEnabled),
        ];
        let mut allowed = 0;
        for s in S::ALL {
            for c in C::ALL {
                let expected = table
                    .iter()
                    .find(|(a, b, _)| *a == s && *b == c)
                    .map(|t| t.2);
                assert_eq!(s.after(c), expected, "{s:?} {c:?}");
                allowed += usize::from(expected.is_some());
            }
        }
        assert_eq!(allowed, table.len());
        // nothing leaves the fault states by a plain command, nothing enters them by one
        for c in C::ALL {
            assert_eq!(S::Fault.after(c), None);
            assert_eq!(S::FaultReactionActive.after(c), None);
            assert_eq!(S::NotReadyToSwitchOn.after(c), None);
        }
    }

    #[test]
    fn codes_round_trip_and_zero_is_no_command() {
        for c in Control::ALL {
            assert_eq!(Control::from_code(c.code()), Some(c));
        }
        assert_eq!(Control::from_code(0), None);
        assert_eq!(Control::from_code(8), None);
    }
}
