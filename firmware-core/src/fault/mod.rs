//! Per-tick fault detection with a latched fault, and what each fault makes the axes do.
//!
//! [`FaultMonitor::check`] runs once per control tick, before any loop. The first fault found
//! latches: the cascade starts the fault's [`reaction`] in that same tick and keeps it until
//! [`FaultMonitor::clear`] is called *and* the condition is gone. Checks, in priority order:
//!
//! | fault | condition |
//! |---|---|
//! | [`Fault::NonFiniteMeasurement`] | a measured value is NaN or ±∞ |
//! | [`Fault::NonFiniteSetpoint`] | a setpoint value is NaN or ±∞ |
//! | [`Fault::OverCurrent`] | `|i| > current_trip` (instant hard limit) |
//! | [`Fault::UnderVoltage`] / [`Fault::OverVoltage`] | bus voltage outside `bus_voltage` |
//! | [`Fault::PositionLimit`] | joint position outside `position_limits` |
//! | [`Fault::OverSpeed`] | `|w| > overspeed` |
//! | [`Fault::FollowingError`] | position mode and `|q_ref - q| > following_error` |
//! | [`Fault::SustainedOverCurrent`] | `|i| > current_sustained` for `sustained_ticks` consecutive ticks |
//! | [`Fault::Numeric`] | a computed command turned non-finite (reported by the cascade) |
//! | [`Fault::Watchdog`] | inputs stopped arriving (raised by the caller) |
//! | [`Fault::ArmatureResidual`] | the low-passed `u - R i - L di/dt - Ke N w` above its threshold ([`residual`]) |
//! | [`Fault::CurrentTracking`] | the low-passed `i_ref - i` above its threshold while the voltage is not saturated |
//! | [`Fault::MotionResidual`] | the arm's momentum residual above its threshold (raised by the stack) |
//! | [`Fault::TickOverrun`] | a tick started late or ran over its budget ([`timing`], raised by the board) |

pub mod reaction;
pub mod residual;
pub mod timing;

pub use reaction::Reaction;
pub use residual::{ResidualConfig, ResidualFilter};
pub use timing::TickTiming;

use crate::error::{ConfigError, check};
use crate::math::abs;

/// Why an axis is in its safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[repr(u8)]
pub enum Fault {
    /// A measurement (position, velocity, current, bus voltage) was NaN or infinite.
    NonFiniteMeasurement = 1,
    /// A setpoint value was NaN or infinite.
    NonFiniteSetpoint = 2,
    /// Instantaneous current above the hard trip level.
    OverCurrent = 3,
    /// Current above the sustained limit for too many consecutive ticks.
    SustainedOverCurrent = 4,
    /// Tracking error above its limit: the axis' own in position mode, or the stack's arm-level
    /// monitor in every structure.
    FollowingError = 5,
    /// Joint speed above the overspeed limit.
    OverSpeed = 6,
    /// Bus voltage below its minimum.
    UnderVoltage = 7,
    /// Bus voltage above its maximum.
    OverVoltage = 8,
    /// Joint position outside its soft limits.
    PositionLimit = 9,
    /// A computed command was non-finite (never applied).
    Numeric = 10,
    /// No valid measurement or command arrived within the watchdog period (raised by the
    /// caller through [`crate::cascade::Cascade::trip`], e.g. when a link to a host goes silent).
    Watchdog = 11,
    /// The armature equation does not hold: the electrical residual
    /// `u - R i - L di/dt - Ke N w` (low-passed) exceeded its threshold. The encoder and the
    /// current sensor disagree with the voltage applied: a frozen or slipping encoder, a
    /// current-sensor offset, an open winding.
    ArmatureResidual = 12,
    /// The measured current does not follow its reference while the voltage is not saturated
    /// (a dead gate driver, an open phase, a current-sensor gain error).
    CurrentTracking = 13,
    /// The motion the encoders see does not match the torque applied: the arm's
    /// generalised-momentum residual exceeded its threshold (a stall against an obstacle, a
    /// collision, a lost load, a frozen encoder). Raised by the stack.
    MotionResidual = 14,
    /// The control tick ran late, was missed, or stopped long enough for the hardware
    /// watchdog to reset the processor (raised by the board through
    /// [`crate::servo::ArmServo::trip`]: every loop's discretisation assumes the tick).
    TickOverrun = 15,
    /// The winding-temperature estimate exceeded its maximum ([`crate::thermal`]): the
    /// current the axis drew heated its motor past what the winding is rated for. A fault reset
    /// waits until the estimate has cooled to the warning temperature.
    OverTemperature = 16,
    /// The link-side encoder a position loop closes on and the motor encoder disagree by more
    /// than [`LINK_TWIST_LIMIT`](crate::design::LINK_TWIST_LIMIT), `|q_link - θ_m / N| >
    /// 0.02 rad`, or the link angle is not finite: a stuck, slipping or miswired link
    /// encoder, a broken gearbox (raised by the stack in the tick it is seen).
    LinkEncoder = 17,
}

impl Fault {
    /// Every fault, in code order.
    pub const ALL: [Fault; 17] = [
        Fault::NonFiniteMeasurement,
        Fault::NonFiniteSetpoint,
        Fault::OverCurrent,
        Fault::SustainedOverCurrent,
        Fault::FollowingError,
        Fault::OverSpeed,
        Fault::UnderVoltage,
        Fault::OverVoltage,
        Fault::PositionLimit,
        Fault::Numeric,
        Fault::Watchdog,
        Fault::ArmatureResidual,
        Fault::CurrentTracking,
        Fault::MotionResidual,
        Fault::TickOverrun,
        Fault::OverTemperature,
        Fault::LinkEncoder,
    ];

    /// A stable one-byte code for links and logs: the explicit discriminant, `1 + ` the index
    /// in [`Fault::ALL`] (0 is left for "no fault"). Codes are never reused.
    ///
    /// ```
    /// use firmware_core::fault::Fault;
    /// assert_eq!(Fault::OverCurrent.code(), 3);
    /// assert_eq!(Fault::from_code(3), Some(Fault::OverCurrent));
    /// assert_eq!(Fault::from_code(0), None);
    /// ```
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// A short stable name for logs and reports (kebab case, no formatting machinery needed).
    ///
    /// ```
    /// use firmware_core::fault::Fault;
    /// assert_eq!(Fault::SustainedOverCurrent.name(), "sustained-over-current");
    /// ```
    pub const fn name(self) -> &'static str {
        match self {
            Fault::NonFiniteMeasurement => "non-finite-measurement",
            Fault::NonFiniteSetpoint => "non-finite-setpoint",
            Fault::OverCurrent => "over-current",
            Fault::SustainedOverCurrent => "sustained-over-current",
            Fault::FollowingError => "following-error",
            Fault::OverSpeed => "over-speed",
            Fault::UnderVoltage => "under-voltage",
            Fault::OverVoltage => "over-voltage",
            Fault::PositionLimit => "position-limit",
            Fault::Numeric => "numeric",
            Fault::Watchdog => "watchdog",
            Fault::ArmatureResidual => "armature-residual",
            Fault::CurrentTracking => "current-tracking",
            Fault::MotionResidual => "motion-residual",
            Fault::TickOverrun => "tick-overrun",
            Fault::OverTemperature => "over-temperature",
            Fault::LinkEncoder => "link-encoder",
        }
    }

    /// The fault with `code`, `None` for 0 or an unknown code.
    pub const fn from_code(code: u8) -> Option<Fault> {
        Some(match code {
            1 => Fault::NonFiniteMeasurement,
            2 => Fault::NonFiniteSetpoint,
            3 => Fault::OverCurrent,
            4 => Fault::SustainedOverCurrent,
            5 => Fault::FollowingError,
            6 => Fault::OverSpeed,
            7 => Fault::UnderVoltage,
            8 => Fault::OverVoltage,
            9 => Fault::PositionLimit,
            10 => Fault::Numeric,
            11 => Fault::Watchdog,
            12 => Fault::ArmatureResidual,
            13 => Fault::CurrentTracking,
            14 => Fault::MotionResidual,
            15 => Fault::TickOverrun,
            16 => Fault::OverTemperature,
            17 => Fault::LinkEncoder,
            _ => return None,
        })
    }
}

/// Fault thresholds. SI units, joint side.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FaultConfig {
    /// Instant trip level on `|i|`, A, `> 0`.
    pub current_trip: f32,
    /// Sustained limit on `|i|`, A, `> 0` and `<= current_trip`.
    pub current_sustained: f32,
    /// Consecutive ticks above `current_sustained` that trip, `>= 1`.
    pub sustained_ticks: u32,
    /// Position-mode following-error limit on `|q_ref - q|`, rad, `> 0`.
    pub following_error: f32,
    /// Overspeed limit on `|w|`, rad/s, `> 0`.
    pub overspeed: f32,
    /// Allowed bus voltage `(min, max)`, V, `0 < min <= max`.
    pub bus_voltage: (f32, f32),
    /// Allowed joint position `(min, max)`, rad.
    pub position_limits: (f32, f32),
    /// Deceleration of the velocity reference in a quick stop, rad/s^2, `> 0`.
    pub quick_stop_deceleration: f32,
    /// Speed below which a quick stop is complete, rad/s, `> 0`.
    pub standstill_speed: f32,
    /// Dynamic-braking current limit: the bridge chops between braking and off above it, A,
    /// `> 0`.
    pub brake_current: f32,
    /// The electrical-residual monitor (threshold in V), `None` to leave it out.
    pub armature_residual: Option<ResidualConfig>,
    /// The current-tracking monitor on `i_ref - i` (threshold in A), `None` to leave it out.
    pub current_tracking: Option<ResidualConfig>,
}

impl FaultConfig {
    /// Validate every field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let trip = check::positive(self.current_trip, "current_trip")?;
        check::positive(self.current_sustained, "current_sustained")?;
        check::require(self.current_sustained <= trip, "current_sustained")?;
        check::nonzero(self.sustained_ticks, "sustained_ticks")?;
        check::positive(self.following_error, "following_error")?;
        check::positive(self.overspeed, "overspeed")?;
        let (vmin, _) = check::range(self.bus_voltage, "bus_voltage")?;
        check::positive(vmin, "bus_voltage")?;
        check::range(self.position_limits, "position_limits")?;
        check::positive(self.quick_stop_deceleration, "quick_stop_deceleration")?;
        check::positive(self.standstill_speed, "standstill_speed")?;
        check::positive(self.brake_current, "brake_current")?;
        if let Some(r) = &self.armature_residual {
            r.validate().map_err(|e| e.within("armature_residual"))?;
        }
        if let Some(r) = &self.current_tracking {
            r.validate().map_err(|e| e.within("current_tracking"))?;
        }
        Ok(())
    }
}

/// What the monitor looks at in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FaultInputs {
    /// Every measured value is finite.
    pub measurement_finite: bool,
    /// Every setpoint value is finite.
    pub setpoint_finite: bool,
    /// Measured current, A.
    pub current: f32,
    /// Joint speed in use (measured or estimated), rad/s.
    pub velocity: f32,
    /// Joint position, rad.
    pub position: f32,
    /// Bus voltage, V.
    pub bus_voltage: f32,
    /// `q_ref - q` in position mode, `None` otherwise.
    pub following_error: Option<f32>,
    /// The axis drives its bridge (a loop or a reaction runs). The bus window is checked only
    /// then: an idle axis waits for the bus instead of latching a fault while it comes up.
    pub driving: bool,
}

/// Latching fault monitor: validated thresholds plus the latch and the sustained counter.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FaultMonitor {
    cfg: FaultConfig,
    latched: Option<Fault>,
    over_ticks: u32,
}

impl FaultMonitor {
    /// Validate `cfg` and build an armed monitor.
    pub fn new(cfg: &FaultConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self {
            cfg: *cfg,
            latched: None,
            over_ticks: 0,
        })
    }

    /// The thresholds.
    pub const fn config(&self) -> &FaultConfig {
        &self.cfg
    }

    /// The latched fault, if any.
    pub const fn fault(&self) -> Option<Fault> {
        self.latched
    }

    /// The instantaneous conditions (every check but the sustained counter) for `x`, latched
    /// or not: what an axis still driving in a fault's reaction keeps checking.
    pub fn condition(&self, x: &FaultInputs) -> Option<Fault> {
        let c = &self.cfg;
        if !x.measurement_finite {
            Some(Fault::NonFiniteMeasurement)
        } else if !x.setpoint_finite {
            Some(Fault::NonFiniteSetpoint)
        } else if abs(x.current) > c.current_trip {
            Some(Fault::OverCurrent)
        } else if x.driving && x.bus_voltage < c.bus_voltage.0 {
            Some(Fault::UnderVoltage)
        } else if x.driving && x.bus_voltage > c.bus_voltage.1 {
            Some(Fault::OverVoltage)
        } else if x.position < c.position_limits.0 || x.position > c.position_limits.1 {
            Some(Fault::PositionLimit)
        } else if abs(x.velocity) > c.overspeed {
            Some(Fault::OverSpeed)
        } else if matches!(x.following_error, Some(e) if abs(e) > c.following_error) {
            Some(Fault::FollowingError)
        } else {
            None
        }
    }

    /// Run the checks for one tick; returns the latched fault (new or old). O(1).
    ///
    /// ```
    /// use firmware_core::fault::{Fault, FaultConfig, FaultInputs, FaultMonitor};
    /// let cfg = FaultConfig {
    ///     current_trip: 30.0, current_sustained: 16.0, sustained_ticks: 3, following_error: 0.5,
    ///     overspeed: 10.0, bus_voltage: (20.0, 60.0), position_limits: (-10.0, 10.0),
    ///     quick_stop_deceleration: 20.0, standstill_speed: 0.05, brake_current: 20.0,
    ///     armature_residual: None, current_tracking: None,
    /// };
    /// let mut mon = FaultMonitor::new(&cfg).unwrap();
    /// let mut x = FaultInputs { measurement_finite: true, setpoint_finite: true, current: 17.0,
    ///     velocity: 0.0, position: 0.0, bus_voltage: 48.0, following_error: None, driving: true };
    /// assert_eq!(mon.check(&x), None);
    /// assert_eq!(mon.check(&x), None);
    /// assert_eq!(mon.check(&x), Some(Fault::SustainedOverCurrent)); // third tick over 16 A
    /// assert_eq!(mon.clear(&x), Err(Fault::SustainedOverCurrent));   // still over: refused
    /// x.current = 1.0;
    /// assert_eq!(mon.clear(&x), Ok(()));
    /// ```
    pub fn check(&mut self, x: &FaultInputs) -> Option<Fault> {
        if self.latched.is_some() {
            return self.latched;
        }
        let mut found = self.condition(x);
        if x.measurement_finite && abs(x.current) > self.cfg.current_sustained {
            self.over_ticks = self.over_ticks.saturating_add(1);
            if found.is_none() && self.over_ticks >= self.cfg.sustained_ticks {
                found = Some(Fault::SustainedOverCurrent);
            }
        } else {
            self.over_ticks = 0;
        }
        self.latched = found;
        found
    }

    /// Latch `fault` (for faults found outside the monitor, e.g. [`Fault::Numeric`]).
    pub fn latch(&mut self, fault: Fault) {
        if self.latched.is_none() {
            self.latched = Some(fault);
        }
    }

    /// Whether `v` (V) is within the bus window.
    pub fn bus_ok(&self, v: f32) -> bool {
        v >= self.cfg.bus_voltage.0 && v <= self.cfg.bus_voltage.1
    }

    /// Re-arm, only if no fault condition holds for `x`; else the condition still present.
    pub fn clear(&mut self, x: &FaultInputs) -> Result<(), Fault> {
        let sustained = (abs(x.current) > self.cfg.current_sustained || !x.current.is_finite())
            .then_some(Fault::SustainedOverCurrent);
        match self.condition(x).or(sustained) {
            Some(f) => Err(f),
            None => {
                self.latched = None;
                self.over_ticks = 0;
                Ok(())
            }
        }
    }
}
