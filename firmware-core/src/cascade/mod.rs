//! One joint's servo cascade, multi-rate from a single control tick (SPEC section 5).
//!
//! ```text
//! position PID  (every Np ticks):  w_ref  = PID_p(q_ref - q) + w_ff                 rad/s
//! velocity PI   (every Nv ticks):  i_loop = F(PI_v(w_ref - w) + tau_ff / (N Kt))    A
//!   (current mode:                 i_loop = i_sp + τ̂_d / (N Kt))
//! every tick:                      i_ref  = sat(F_c(i_loop + i_ff), ±I_max)          A
//! current PI    (every tick):      u      = PI_i(i_ref - i) + R i_ref + Ke N w      V
//! duty = sat(u, ±duty_max V_bus) / V_bus
//! ```
//!
//! With a [`CascadeConfig::disturbance_observer`], `tau_ff` (current mode: the current
//! command) also carries its estimate `τ̂_d` ([`crate::dob`]), fed by the speed error
//! against the speed the model feedforward is for, `w - w_ff` (`w_ff` = `Setpoint::velocity`),
//! and by the torque beyond that feedforward over the last velocity period: the mean of what
//! the current loop received, `i_ref` after its filters and limit, less the current
//! feedforward `i_ff` (the anticogging table compensates what it models, as `F̂` does),
//! times `N Kt`, less the model torque `τ_model` (`Setpoint::torque`) and the friction
//! compensation `F̂`. That is the PI's part (current mode: the part of the command beyond
//! the model, e.g. computed torque's PD term), `τ̂_d` itself and whatever the limit took off,
//! so a saturated current is not read as a disturbance. In current mode with
//! `Setpoint::torque` and `Setpoint::velocity` at 0 this is the classic observer
//! `τ̂_d = Q(s)(N Kt i_ref - J_n s ω)` on the whole command; the arm's computed torque
//! ([`crate::servo`]) sends its model torque and `q̇_d` there instead, so that the estimate is
//! what its model misses, not the gravity and inertia it already commands.
//!
//! `F` is the chain of [`CascadeConfig::filters`] (notch, low-pass: [`crate::filter`]) at the
//! velocity-loop rate, `F_c` that of [`CascadeConfig::current_filters`] at the tick rate,
//! each the identity without a filter. A mode switch settles `F` on the current it starts
//! from; `F_c` runs on through switches (the reference it filters is continuous there). Every
//! reset puts both at rest.
//!
//! The loop limits are the loops' output limits: `position_loop.output_limits` is the velocity
//! limit, `velocity_loop.output_limits` the current limit and `current_loop.output_limits` the
//! voltage limit (further limited each tick to what the bus delivers). The modes are
//! [`Mode::Disabled`], [`Mode::Current`], [`Mode::Velocity`] and [`Mode::Position`]; a switch is
//! bumpless: the loop a switch brings in is preloaded so that its first output equals the
//! reference the previous mode was holding.
//!
//! The fault monitor and the residual monitors ([`crate::fault::residual`]) run first in every
//! tick. A fault starts its [`Reaction`](crate::fault::Reaction) in that same tick and keeps
//! it until [`Cascade::clear_fault`] succeeds:
//!
//! ```text
//! Run ──fault / quick_stop()──▶ Ramp: w_ref from the measured speed to 0 at the quick-stop
//!                                deceleration (velocity loop, torque feedforward held)
//!                                   │ w_ref = 0 and |w| <= standstill
//!                                   ├──▶ Hold: position loop at the position reached
//!                                   └──▶ Brake: both low sides on, chopped at the brake current
//! Run ──fault (feedback in doubt)──▶ Brake          Run ──fault (braking unsafe)──▶ Off
//! ```
//!
//! A [`Command`] carries the [`Bridge`] state with the duty (0 unless switching).

mod config;
mod stop;

pub use config::{CascadeConfig, Tuning};
pub use stop::Phase;

use crate::bridge::{Bridge, Chopper};
use crate::dob::{DisturbanceObserver, DobState};
use crate::error::{ConfigError, check};
use crate::estimate::{PllConfig, TrackingPll};
use crate::fault::{Fault, FaultInputs, FaultMonitor, Reaction, ResidualFilter};
use crate::filter::{FilterChain, FilterChainState};
use crate::friction::compensation::{CompensationInputs, Compensator};
use crate::friction::observer::ObserverState;
use crate::math::clamp;
use crate::pid::{PidCoefficients, PidState};
use crate::schedule::Countdown;
use crate::thermal::WindingTemperature;
use stop::Stop;

/// Operating mode of the axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[repr(u8)]
pub enum Mode {
    /// No drive: duty 0, loops reset.
    #[default]
    Disabled = 0,
    /// Current (torque) control: `Setpoint::current` is the reference.
    Current = 1,
    /// Velocity control: `Setpoint::velocity` the reference, `Setpoint::torque` feedforward.
    Velocity = 2,
    /// Position control: `Setpoint::position` the reference, `velocity` and `torque` feedforward.
    Position = 3,
}

impl Mode {
    /// A stable one-byte code for links and logs (the explicit discriminant): 0 disabled,
    /// 1 current, 2 velocity, 3 position.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The mode with `code`, `None` for an unknown code.
    ///
    /// ```
    /// use firmware_core::cascade::Mode;
    /// assert_eq!(Mode::from_code(Mode::Position.code()), Some(Mode::Position));
    /// assert_eq!(Mode::from_code(4), None);
    /// ```
    pub const fn from_code(code: u8) -> Option<Mode> {
        match code {
            0 => Some(Mode::Disabled),
            1 => Some(Mode::Current),
            2 => Some(Mode::Velocity),
            3 => Some(Mode::Position),
            _ => None,
        }
    }
}

/// One tick's measurement, joint side.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Measurement {
    /// Joint angle, rad.
    pub position: f32,
    /// Joint speed, rad/s; `None` to have the cascade estimate it from `position` (tracking PLL).
    pub velocity: Option<f32>,
    /// Armature current, A.
    pub current: f32,
    /// Bus voltage, V.
    pub bus_voltage: f32,
}

/// References for the current mode; the fields a mode does not use are still checked for
/// finiteness.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Setpoint {
    /// Position reference, rad (position mode; limited to the position limits).
    pub position: f32,
    /// Velocity reference (velocity mode) or feedforward (position mode), rad/s; in current
    /// mode the speed the command's model part is for (the disturbance observer's, module doc).
    pub velocity: f32,
    /// Joint torque feedforward, N m (velocity and position modes); in current mode the part
    /// of the command a model accounts for (the disturbance observer's, module doc; not a
    /// feedforward: not held through a quick stop).
    pub torque: f32,
    /// Current reference, A (current mode).
    pub current: f32,
    /// Current feedforward, A, added to the current reference of every mode that runs the
    /// loops (also in a commanded quick stop, not in a fault's reaction, which runs on the
    /// minimum it trusts) and limited with it: the anticogging table's output at this tick's
    /// rotor angle ([`crate::cogging`]), 0 without one.
    pub current_feedforward: f32,
}

/// What one tick produced: the duty to apply and the internal references, for telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Command {
    /// PWM duty in `[-duty_max, duty_max]` while the bridge is switching; 0 otherwise.
    pub duty: f32,
    /// Bridge state for the next tick.
    pub bridge: Bridge,
    /// Armature voltage command, V.
    pub voltage: f32,
    /// Current reference, A.
    pub current_ref: f32,
    /// Velocity reference, rad/s.
    pub velocity_ref: f32,
    /// Position reference in use (after the position limits), rad.
    pub position_ref: f32,
    /// Joint speed used by the loops (measured or estimated), rad/s.
    pub velocity: f32,
    /// Friction compensation in the torque feedforward, N m.
    pub friction: f32,
    /// The winding-temperature estimate, °C, where the axis has a thermal model.
    pub winding_temperature: Option<f32>,
    /// Mode the loops ran in this tick ([`Mode::Velocity`] in a quick-stop ramp,
    /// [`Mode::Position`] while holding, [`Mode::Disabled`] braking or off).
    pub mode: Mode,
    /// Latched fault, if any.
    pub fault: Option<Fault>,
}

/// What [`Cascade::sense`] found, for [`Cascade::act`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sensed {
    /// Joint speed in use (measured or estimated), rad/s.
    w: f32,
    /// The PLL's speed estimate, rad/s.
    w_pll: f32,
    /// The fault latched in this tick, if one was.
    pub fault: Option<Fault>,
    /// The velocity / position loop is due in this tick ([`crate::schedule`]).
    velocity_due: bool,
    position_due: bool,
}

/// Validated per-loop coefficients and rates.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct Coefficients {
    current: PidCoefficients,
    velocity: PidCoefficients,
    position: PidCoefficients,
    velocity_divider: u32,
    position_divider: u32,
    resistance: f32,
    /// `Ke N`, V s/rad (joint side).
    back_emf: f32,
    /// `1 / (N Kt)`, A/(N m).
    amps_per_nm: f32,
    duty_max: f32,
    position_limits: (f32, f32),
    friction: Compensator,
    /// Filters on the velocity loop's output.
    filters: FilterChain,
    /// Filters on the current reference.
    current_filters: FilterChain,
    /// The disturbance observer, where configured.
    dob: Option<DisturbanceObserver>,
    /// `N Kt`, N m/A.
    nm_per_amp: f32,
    /// `L / h`, ohm.
    l_over_h: f32,
    /// `1 / h`, 1/s.
    inv_h: f32,
    /// Quick-stop speed decrement per tick, rad/s.
    quick_stop_step: f32,
    /// Speed below which a quick stop is complete, rad/s.
    standstill_speed: f32,
}

/// A running mean: a sum and its count, O(1).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct Mean {
    sum: f32,
    n: u32,
}

impl Mean {
    const ZERO: Self = Self { sum: 0.0, n: 0 };

    fn push(&mut self, x: f32) {
        self.sum += x;
        self.n = self.n.saturating_add(1);
    }

    /// The mean since the last `take` (`None` if nothing was pushed), and start again.
    fn take(&mut self) -> Option<f32> {
        let n = self.n;
        let sum = self.sum;
        *self = Self::ZERO;
        (n > 0).then(|| sum / n as f32)
    }
}

/// What the supervision needs of the previous tick.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct Previous {
    current: f32,
    position: f32,
    duty: f32,
    bridge: Bridge,
    current_ref: f32,
    /// The current loop's voltage was at its limit.
    saturated: bool,
}

/// The joint servo: validated configuration plus loop states. Fixed size, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Cascade {
    coef: Coefficients,
    current: PidState,
    velocity: PidState,
    position: PidState,
    pll: TrackingPll,
    faults: FaultMonitor,
    observer: ObserverState,
    /// The velocity-loop output filters' state.
    filter: FilterChainState,
    /// The current-reference filters' state.
    current_filter: FilterChainState,
    /// The current the current loop received beyond the current feedforward, summed over
    /// the ticks since the last velocity-loop tick (the observer's applied torque), A.
    applied: Mean,
    /// The disturbance observer's state and its estimate held between updates, N m.
    dob: DobState,
    disturbance: f32,
    /// Friction compensation held between velocity-loop updates, N m.
    friction: f32,
    mode: Mode,
    /// Mode of the previous tick (a difference triggers the bumpless transfer).
    active: Mode,
    /// Ticks until the velocity / position loop is next due.
    velocity_countdown: Countdown,
    position_countdown: Countdown,
    /// Held references (the outputs of the slower loops between their updates): the velocity
    /// loop's output (or the current mode's reference), A, and the current reference the
    /// current loop tracks, that plus the tick's feedforward, limited, A.
    loop_current: f32,
    current_ref: f32,
    velocity_ref: f32,
    voltage: f32,
    /// Fault reaction or quick stop in progress.
    stop: Stop,
    chopper: Chopper,
    armature: Option<ResidualFilter>,
    tracking: Option<ResidualFilter>,
    /// The previous tick, once there was one.
    previous: Option<Previous>,
    /// The last finite torque feedforward of a running tick, N m (held through a quick stop).
    held_torque: f32,
    /// The last tick's measurement (a fault reset checks its causes on it).
    last: Option<Measurement>,
    /// The last tick's joint speed, rad/s (a quick stop ramps from it).
    speed: f32,
    /// The winding-temperature estimate, where configured.
    winding: Option<WindingTemperature>,
}

impl Cascade {
    /// Validate `cfg` and build a disabled axis.
    ///
    /// ```
    /// use firmware_core::cascade::{Cascade, CascadeConfig};
    /// let mut cfg = CascadeConfig::spec_default();
    /// assert!(Cascade::new(&cfg).is_ok());
    /// cfg.velocity_divider = 0;
    /// assert_eq!(Cascade::new(&cfg).unwrap_err().field, "velocity_divider");
    /// cfg.velocity_divider = 4;
    /// cfg.phases.velocity = 4;
    /// assert_eq!(Cascade::new(&cfg).unwrap_err().field, "phases.velocity");
    /// ```
    pub fn new(cfg: &CascadeConfig) -> Result<Self, ConfigError> {
        let h = check::positive(cfg.tick_period, "tick_period")?;
        let nv = check::nonzero(cfg.velocity_divider, "velocity_divider")?;
        let np = check::nonzero(cfg.position_divider, "position_divider")?;
        check::require(cfg.phases.velocity < nv, "phases.velocity")?;
        check::require(cfg.phases.position < np, "phases.position")?;
        cfg.motor.validate().map_err(|e| e.within("motor"))?;
        let current =
            PidCoefficients::new(&cfg.current_loop, h).map_err(|e| e.within("current_loop"))?;
        let velocity = PidCoefficients::new(&cfg.velocity_loop, h * nv as f32)
            .map_err(|e| e.within("velocity_loop"))?;
        let position = PidCoefficients::new(&cfg.position_loop, h * np as f32)
            .map_err(|e| e.within("position_loop"))?;
        let duty_max = check::within(cfg.duty_max, f32::MIN_POSITIVE, 1.0, "duty_max")?;
        let pll = TrackingPll::new(&PllConfig {
            bandwidth: cfg.velocity_estimator_bandwidth,
            sample_time: h,
        })
        .map_err(|e| ConfigError {
            field: "velocity_estimator_bandwidth",
            ..e
        })?;
        let faults = FaultMonitor::new(&cfg.faults).map_err(|e| e.within("faults"))?;
        let friction =
            Compensator::new(&cfg.friction, h * nv as f32).map_err(|e| e.within("friction"))?;
        let filters = FilterChain::new(&cfg.filters, h * nv as f32)?;
        let current_filters = FilterChain::new_scoped(
            &cfg.current_filters,
            h,
            &["current_filters[0]", "current_filters[1]"],
        )?;
        let dob = cfg
            .disturbance_observer
            .map(|d| DisturbanceObserver::new(&d, h * nv as f32))
            .transpose()
            .map_err(|e| e.within("disturbance_observer"))?;
        let m = &cfg.motor;
        let winding = cfg
            .thermal
            .map(|t| WindingTemperature::new(&t, m.resistance, np, h))
            .transpose()
            .map_err(|e| e.within("thermal"))?;
        let f = &cfg.faults;
        Ok(Self {
            coef: Coefficients {
                current,
                velocity,
                position,
                velocity_divider: nv,
                position_divider: np,
                resistance: m.resistance,
                back_emf: m.back_emf(1.0),
                amps_per_nm: m.current_for_torque(1.0),
                duty_max,
                position_limits: cfg.faults.position_limits,
                friction,
                filters,
                current_filters,
                dob,
                nm_per_amp: m.joint_torque_constant(),
                l_over_h: m.inductance / h,
                inv_h: 1.0 / h,
                quick_stop_step: f.quick_stop_deceleration * h,
                standstill_speed: f.standstill_speed,
            },
            current: PidState::new(),
            velocity: PidState::new(),
            position: PidState::new(),
            pll,
            faults,
            observer: ObserverState::default(),
            filter: FilterChainState::default(),
            current_filter: FilterChainState::default(),
            applied: Mean::ZERO,
            dob: DobState::default(),
            disturbance: 0.0,
            friction: 0.0,
            mode: Mode::Disabled,
            active: Mode::Disabled,
            velocity_countdown: Countdown::at(cfg.phases.velocity),
            position_countdown: Countdown::at(cfg.phases.position),
            loop_current: 0.0,
            current_ref: 0.0,
            velocity_ref: 0.0,
            voltage: 0.0,
            stop: Stop::Run,
            chopper: Chopper::new(
                m.resistance,
                m.inductance,
                m.back_emf(1.0),
                h,
                f.brake_current,
            ),
            armature: f.armature_residual.map(|r| ResidualFilter::new(&r, h)),
            tracking: f.current_tracking.map(|r| ResidualFilter::new(&r, h)),
            previous: None,
            held_torque: 0.0,
            last: None,
            speed: 0.0,
            winding,
        })
    }

    /// Requested mode.
    pub const fn mode(&self) -> Mode {
        self.mode
    }

    /// Latched fault, if any.
    pub const fn fault(&self) -> Option<Fault> {
        self.faults.fault()
    }

    /// The last tick's measured position, rad (`None` before the first tick).
    pub fn last_position(&self) -> Option<f32> {
        self.last.map(|m| m.position)
    }

    /// The configured following-error limit, rad.
    pub const fn following_error_limit(&self) -> f32 {
        self.faults.config().following_error
    }

    /// Whether `v` (V) is within the configured bus window.
    pub fn bus_ok(&self, v: f32) -> bool {
        self.faults.bus_ok(v)
    }

    /// Request a mode; it takes effect, bumplessly, at the next tick. Refused while a fault is
    /// latched (the latched fault is returned).
    pub fn set_mode(&mut self, mode: Mode) -> Result<(), Fault> {
        match self.faults.fault() {
            Some(f) => Err(f),
            None => {
                self.mode = mode;
                Ok(())
            }
        }
    }

    /// Re-arm after a fault, if no fault condition holds for this measurement and setpoint
    /// (the following error is checked against `setpoint.position`). The axis comes back
    /// [`Mode::Disabled`], its bridge off, its reaction ended.
    pub fn clear_fault(&mut self, m: &Measurement, sp: &Setpoint) -> Result<(), Fault> {
        let w = m.velocity.unwrap_or(self.pll.velocity());
        let mut x = self.fault_inputs(m, sp, w, self.position_ref(sp), Mode::Disabled);
        x.following_error = Some(sp.position - m.position);
        // re-armed to drive again: the bus must be within its window
        x.driving = true;
        if let Some(f) = self.residual_above().or(self.still_hot()) {
            // the monitors still see it (e.g. a current-sensor offset while braking)
            return Err(f);
        }
        self.faults.clear(&x)?;
        self.stop = Stop::Run;
        self.disable();
        for f in self.armature.iter_mut().chain(self.tracking.iter_mut()) {
            f.reset();
        }
        Ok(())
    }

    /// [`Cascade::clear_fault`] on the last tick's measurement, holding its position (`Ok` also
    /// when nothing is latched).
    pub fn fault_reset(&mut self) -> Result<(), Fault> {
        match (self.faults.fault(), self.last) {
            (None, _) => Ok(()),
            (Some(f), None) => Err(f),
            (Some(_), Some(m)) => {
                let hold = Setpoint {
                    position: m.position,
                    ..Setpoint::default()
                };
                self.clear_fault(&m, &hold)
            }
        }
    }

    /// Latch `fault` from outside the monitor (e.g. [`Fault::Watchdog`] or the stack's
    /// [`Fault::MotionResidual`]) and start its reaction at once, from the last tick's
    /// measurement. A fault already latched is kept, with its reaction.
    pub fn trip(&mut self, fault: Fault) {
        if self.faults.fault().is_none() {
            self.faults.latch(fault);
            self.react(fault.reaction());
        }
    }

    /// The position reference after the position limits.
    fn position_ref(&self, sp: &Setpoint) -> f32 {
        clamp(
            sp.position,
            self.coef.position_limits.0,
            self.coef.position_limits.1,
        )
    }

    fn fault_inputs(
        &self,
        m: &Measurement,
        sp: &Setpoint,
        w: f32,
        q_ref: f32,
        mode: Mode,
    ) -> FaultInputs {
        FaultInputs {
            measurement_finite: m.position.is_finite()
                && w.is_finite()
                && m.current.is_finite()
                && m.bus_voltage.is_finite(),
            setpoint_finite: sp.position.is_finite()
                && sp.velocity.is_finite()
                && sp.torque.is_finite()
                && sp.current.is_finite()
                && sp.current_feedforward.is_finite(),
            current: m.current,
            velocity: w,
            position: m.position,
            bus_voltage: m.bus_voltage,
            following_error: (mode == Mode::Position).then_some(q_ref - m.position),
            driving: mode != Mode::Disabled || self.stop != Stop::Run,
        }
    }

    fn disable(&mut self) {
        self.mode = Mode::Disabled;
        self.idle();
    }

    /// Reset every loop and stop driving (the requested mode is kept).
    fn idle(&mut self) {
        self.active = Mode::Disabled;
        self.current.reset();
        self.velocity.reset();
        self.position.reset();
        self.loop_current = 0.0;
        self.current_ref = 0.0;
        self.velocity_ref = 0.0;
        self.voltage = 0.0;
        self.observer = ObserverState::default();
        self.filter.reset();
        self.current_filter.reset();
        self.applied = Mean::ZERO;
        self.dob.reset();
        self.disturbance = 0.0;
        self.friction = 0.0;
    }

    /// One control tick. O(1), no allocation, cannot panic.
    ///
    /// ```
    /// use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
    /// let mut axis = Cascade::new(&CascadeConfig::spec_default()).unwrap();
    /// axis.set_mode(Mode::Current).unwrap();
    /// let m = Measurement { position: 0.0, velocity: Some(0.0), current: 0.0, bus_voltage: 48.0 };
    /// let cmd = axis.tick(&m, &Setpoint { current: 2.0, ..Setpoint::default() });
    /// // first tick: kp (b i_ref - i) + R i_ref with b = 1 - R/(L ωc): exactly L ωc · 2 = 17.59 V
    /// assert!((cmd.voltage - 1.4e-3 * 6283.185 * 2.0).abs() < 1e-3);
    /// assert!((cmd.duty - cmd.voltage / 48.0).abs() < 1e-6);
    /// ```
    pub fn tick(&mut self, m: &Measurement, sp: &Setpoint) -> Command {
        let s = self.sense(m, sp);
        self.act(m, sp, &s)
    }

    /// The first half of [`Cascade::tick`]: the speed estimate, the fault and residual
    /// monitors and, on a new fault, the start of its reaction. A stack calls it on every
    /// axis first, so that the other axes react to a fault in the same tick, then
    /// [`Cascade::act`] with the same measurement and setpoint.
    pub fn sense(&mut self, m: &Measurement, sp: &Setpoint) -> Sensed {
        let w_pll = self.pll.update(m.position);
        let w = m.velocity.unwrap_or(w_pll);
        // the schedule runs on in every state, so the phases stay where they were set
        let position_due = self.position_countdown.tick(self.coef.position_divider);
        let velocity_due = self.velocity_countdown.tick(self.coef.velocity_divider);
        self.advance_stop(m, w);
        let (mode, sp) = self.effective(sp);
        let q_ref = self.position_ref(&sp);
        let x = self.fault_inputs(m, &sp, w, q_ref, mode);
        let armed = self.faults.fault().is_none();
        let residual = self.supervise(m);
        // the winding model takes this tick's current; its estimate moves once a position
        // period, and the tick it passes the maximum is the tick the fault is seen
        let residual = residual.or(self.winding.as_mut().and_then(|t| {
            t.accumulate(m.current);
            t.tick(position_due);
            t.over_maximum().then_some(Fault::OverTemperature)
        }));
        self.last = Some(*m);
        self.speed = w;
        let mut fault = None;
        if armed {
            if let Some(f) = self.faults.check(&x).or(residual) {
                self.faults.latch(f);
                self.react(f.reaction());
                fault = Some(f);
            }
        } else if matches!(self.stop, Stop::Ramp { .. } | Stop::Hold { .. }) {
            // still driving in a reaction: a further fault (not the latched one's own cause,
            // which a quick stop from over-speed or beyond a limit still shows) ends it in the
            // brake, or off where braking is unsafe; the first fault stays the one reported
            let latched = self.faults.fault();
            if let Some(f) = self.faults.condition(&x).or(residual)
                && Some(f) != latched
            {
                self.react(match f.reaction() {
                    Reaction::Off => Reaction::Off,
                    _ => Reaction::Brake,
                });
            }
        }
        Sensed {
            w,
            w_pll,
            fault,
            velocity_due,
            position_due,
        }
    }

    /// The second half of [`Cascade::tick`]: the loops (or the reaction) and the command.
    pub fn act(&mut self, m: &Measurement, sp: &Setpoint, s: &Sensed) -> Command {
        let w = s.w;
        let (mode, sp) = self.effective(sp);
        let q_ref = self.position_ref(&sp);
        let following_error = (mode == Mode::Position).then_some(q_ref - m.position);
        let cmd = match self.stop {
            Stop::Brake => {
                self.idle();
                let bridge = self.chopper.next(m.current, w, m.bus_voltage);
                self.command(0.0, bridge, q_ref, w)
            }
            Stop::Off => {
                self.idle();
                self.command(0.0, Bridge::Off, q_ref, w)
            }
            Stop::Run | Stop::Ramp { .. } | Stop::Hold { .. } => {
                self.run_loops(m, &sp, mode, q_ref, s, following_error)
            }
        };
        self.previous = Some(Previous {
            current: m.current,
            position: m.position,
            duty: cmd.duty,
            bridge: cmd.bridge,
            current_ref: self.current_ref,
            saturated: self.saturated(m),
        });
        cmd
    }

    /// The loops in `mode` on the setpoint `sp` (the requested mode and setpoint while
    /// running, the quick stop's or the hold's otherwise).
    #[allow(clippy::too_many_arguments)]
    fn run_loops(
        &mut self,
        m: &Measurement,
        sp: &Setpoint,
        mode: Mode,
        q_ref: f32,
        s: &Sensed,
        following_error: Option<f32>,
    ) -> Command {
        let Sensed {
            w,
            w_pll,
            velocity_due,
            position_due,
            ..
        } = *s;
        if mode == Mode::Disabled {
            self.disable();
            return self.command(0.0, Bridge::Off, q_ref, w);
        }
        if self.stop == Stop::Run && sp.torque.is_finite() {
            // current mode's torque is the observer's model part, not a feedforward: a quick
            // stop from it ramps without one
            self.held_torque = if mode == Mode::Current {
                0.0
            } else {
                sp.torque
            };
        }
        let (w_lo, w_hi) = self.coef.position.output_limits();
        let (i_lo, i_hi) = self.current_limits();
        let mut torque_ff = clamp(
            (sp.torque + self.friction + self.disturbance) * self.coef.amps_per_nm,
            i_lo,
            i_hi,
        );
        let w_ff = clamp(sp.velocity, w_lo, w_hi);
        if mode != self.active {
            self.transfer(mode, m, q_ref, w_ff, torque_ff, w);
            self.coef
                .filters
                .settle(&mut self.filter, self.loop_current);
        }
        // borrowed, not copied: the coefficients are a few hundred bytes
        let c = &self.coef;
        let duty_max = c.duty_max;
        // the torque beyond the model's over the last velocity period (module doc), before
        // this period's friction compensation replaces the one that was applied
        let tau_fb = if velocity_due {
            self.applied
                .take()
                .map_or(0.0, |i| i * c.nm_per_amp - sp.torque - self.friction)
        } else {
            0.0
        };

        match mode {
            Mode::Position if position_due => {
                self.velocity_ref = c
                    .position
                    .update(&mut self.position, q_ref, m.position, w_ff);
            }
            Mode::Velocity => self.velocity_ref = w_ff,
            _ => {}
        }
        match mode {
            Mode::Position | Mode::Velocity if velocity_due => {
                self.friction = c.friction.update(
                    &mut self.observer,
                    &CompensationInputs {
                        measured: w,
                        estimated: w_pll,
                        reference: self.velocity_ref,
                        position_error: following_error.map_or(0.0, |e| -e),
                        velocity_error: w - self.velocity_ref,
                    },
                );
                if let Some(dob) = &c.dob {
                    self.disturbance = dob.update(&mut self.dob, tau_fb, w - w_ff);
                }
                torque_ff = clamp(
                    (sp.torque + self.friction + self.disturbance) * c.amps_per_nm,
                    i_lo,
                    i_hi,
                );
                let i_pi = c.velocity.update_limited(
                    &mut self.velocity,
                    self.velocity_ref,
                    w,
                    torque_ff,
                    (i_lo, i_hi),
                );
                // limited again below, with the feedforward (a notch's transient may overshoot)
                self.loop_current = c.filters.update(&mut self.filter, i_pi);
            }
            Mode::Current => {
                // no friction compensation runs in current mode
                self.friction = 0.0;
                if velocity_due && let Some(dob) = &c.dob {
                    self.disturbance = dob.update(&mut self.dob, tau_fb, w - w_ff);
                }
                self.loop_current =
                    clamp(sp.current + self.disturbance * c.amps_per_nm, i_lo, i_hi);
            }
            _ => {}
        }
        // i_ref = clamp(F_c(i_loop + i_ff)): the feedforward every tick, not held with the loop
        let i_ref = c.current_filters.update(
            &mut self.current_filter,
            self.loop_current + sp.current_feedforward,
        );
        self.current_ref = clamp(i_ref, i_lo, i_hi);
        self.applied.push(self.current_ref - sp.current_feedforward);
        let duty = self.current_loop(m, w);
        if !duty.is_finite() {
            // never applied: the axis brakes, whatever it was doing
            self.faults.latch(Fault::Numeric);
            self.react(Fault::Numeric.reaction());
            self.idle();
            let bridge = self.chopper.next(m.current, w, m.bus_voltage);
            return self.command(0.0, bridge, q_ref, w);
        }
        self.active = mode;
        self.command(
            clamp(duty, -duty_max, duty_max),
            Bridge::Switching,
            q_ref,
            w,
        )
    }

    /// The current limits in force, A: the velocity loop's, derated by the winding
    /// temperature ([`crate::thermal`]) except in a quick-stop ramp, which stops at the full
    /// limit.
    fn current_limits(&self) -> (f32, f32) {
        let (lo, hi) = self.coef.velocity.output_limits();
        match self.winding {
            Some(t) if !matches!(self.stop, Stop::Ramp { .. }) => {
                let k = t.limit_scale();
                (lo * k, hi * k)
            }
            _ => (lo, hi),
        }
    }

    /// The disturbance observer's estimate `τ̂_d` in force, N m (0 without one).
    pub const fn disturbance(&self) -> f32 {
        self.disturbance
    }

    /// The loops' own current reference, A: the velocity loop's output after its filters (or
    /// the current mode's setpoint), held between velocity ticks, before the current
    /// feedforward and the current-reference chain: `i_loop` in
    /// `i_ref = clamp(F_c(i_loop + i_ff))`.
    pub const fn loop_current(&self) -> f32 {
        self.loop_current
    }

    /// The current limit of the loops, A (the velocity loop's output limit, before any
    /// thermal derating).
    pub fn current_limit(&self) -> f32 {
        self.coef.velocity.output_limits().1
    }

    /// The winding-temperature estimate, °C, where the axis has a thermal model.
    pub fn winding_temperature(&self) -> Option<f32> {
        self.winding.map(|t| t.temperature())
    }

    /// Whether the current loop's voltage was at its limit (`±duty_max V_bus`) this tick.
    fn saturated(&self, m: &Measurement) -> bool {
        crate::math::abs(self.voltage) >= 0.999 * self.coef.duty_max * m.bus_voltage
    }

    /// The current loop alone, on the held current reference:
    /// `u = PI(i_ref - i) + R i_ref + Ke N w`, limited to `±duty_max V_bus`; stores the voltage
    /// and returns the duty `u / V_bus` (not yet clamped, NaN only for a non-finite bus
    /// voltage). [`Cascade::tick`] calls it every tick; it carries no fault checks of its own,
    /// so a caller that runs it apart from `tick` (e.g. in a faster interrupt) must only do so
    /// between ticks that passed the fault monitor.
    #[inline]
    pub fn current_loop(&mut self, m: &Measurement, w: f32) -> f32 {
        let c = &self.coef;
        let v_bus = c.duty_max * m.bus_voltage;
        let ff = c.resistance * self.current_ref + c.back_emf * w;
        let u = c.current.update_limited(
            &mut self.current,
            self.current_ref,
            m.current,
            ff,
            (-v_bus, v_bus),
        );
        self.voltage = u;
        u / m.bus_voltage
    }

    /// Bumpless transfer into `self.mode` from `self.active`: preload every loop the new mode
    /// brings in so that its first output equals the reference being held.
    fn transfer(
        &mut self,
        mode: Mode,
        m: &Measurement,
        q_ref: f32,
        w_ff: f32,
        torque_ff: f32,
        w: f32,
    ) {
        let c = &self.coef;
        if self.active == Mode::Disabled {
            // from rest: the loops start from zero, nothing is being held; until the velocity
            // loop's first tick in its phase the current reference is the torque feedforward
            // (what that loop gives for a zero speed error from zero state)
            self.current.reset();
            self.velocity.reset();
            self.position.reset();
            self.loop_current = if matches!(mode, Mode::Position | Mode::Velocity) {
                torque_ff
            } else {
                0.0
            };
            self.velocity_ref = w;
            return;
        }
        let brings_velocity = self.active == Mode::Current;
        let brings_position = mode == Mode::Position && self.active != Mode::Position;
        if self.active == Mode::Current {
            // the velocity reference being "held" is the present speed
            self.velocity_ref = w;
        }
        if brings_velocity && matches!(mode, Mode::Velocity | Mode::Position) {
            let r = if mode == Mode::Velocity {
                w_ff
            } else {
                self.velocity_ref
            };
            c.velocity
                .preload(&mut self.velocity, r, w, torque_ff, self.loop_current);
        }
        if brings_position {
            c.position.preload(
                &mut self.position,
                q_ref,
                m.position,
                w_ff,
                self.velocity_ref,
            );
        }
    }

    fn command(&self, duty: f32, bridge: Bridge, q_ref: f32, w: f32) -> Command {
        Command {
            duty,
            bridge,
            voltage: self.voltage,
            current_ref: self.current_ref,
            velocity_ref: self.velocity_ref,
            position_ref: q_ref,
            velocity: w,
            friction: self.friction,
            winding_temperature: self.winding_temperature(),
            mode: self.active,
            fault: self.faults.fault(),
        }
    }
}
