//! One joint's servo cascade, multi-rate from a single control tick (SPEC section 5).
//!
//! ```text
//! position PID  (every Np ticks):  w_ref = PID_p(q_ref - q) + w_ff                  rad/s
//! velocity PI   (every Nv ticks):  i_ref = PI_v(w_ref - w) + tau_ff / (N Kt)        A
//! current PI    (every tick):      u     = PI_i(i_ref - i) + R i_ref + Ke N w       V
//! duty = sat(u, ±duty_max V_bus) / V_bus
//! ```
//!
//! The loop limits are the loops' output limits: `position_loop.output_limits` is the velocity
//! limit, `velocity_loop.output_limits` the current limit and `current_loop.output_limits` the
//! voltage limit (further limited each tick to what the bus delivers). The modes are
//! [`Mode::Disabled`], [`Mode::Current`], [`Mode::Velocity`] and [`Mode::Position`]; a switch is
//! bumpless: the loop a switch brings in is preloaded so that its first output equals the
//! reference the previous mode was holding. The fault monitor runs first in every tick; a fault
//! disables the axis in that tick (duty 0) until [`Cascade::clear_fault`] succeeds.

use crate::error::{ConfigError, check};
use crate::estimate::{PllConfig, TrackingPll};
use crate::fault::{Fault, FaultConfig, FaultInputs, FaultMonitor};
use crate::friction::compensation::{CompensationConfig, CompensationInputs, Compensator};
use crate::friction::observer::ObserverState;
use crate::math::clamp;
use crate::motor::MotorParams;
use crate::pid::{AntiWindup, Gains, PidCoefficients, PidConfig, PidState};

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

/// Cascade configuration. Validated by [`Cascade::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CascadeConfig {
    /// Control tick period (current-loop sample time), s.
    pub tick_period: f32,
    /// Velocity loop runs every `velocity_divider` ticks, `>= 1`.
    pub velocity_divider: u32,
    /// Position loop runs every `position_divider` ticks, `>= 1`.
    pub position_divider: u32,
    /// Motor and gearbox.
    pub motor: MotorParams,
    /// Current PI, volts per ampere; its output limits are the voltage limit, V.
    pub current_loop: PidConfig,
    /// Velocity PI, amperes per rad/s; its output limits are the current limit, A.
    pub velocity_loop: PidConfig,
    /// Position P/PID, rad/s per rad; its output limits are the velocity limit, rad/s.
    pub position_loop: PidConfig,
    /// Largest |duty| applied, in `(0, 1]`.
    pub duty_max: f32,
    /// Bandwidth of the tracking PLL that estimates velocity from position when the
    /// measurement carries none, rad/s (at most `0.5 / tick_period`).
    pub velocity_estimator_bandwidth: f32,
    /// Fault thresholds.
    pub faults: FaultConfig,
    /// Friction compensation added to the torque feedforward, updated at the velocity-loop
    /// rate (see [`crate::friction::compensation`]).
    pub friction: CompensationConfig,
}

/// Loop bandwidths and limits from which [`CascadeConfig::tuned`] derives the gains.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Tuning {
    /// Current-loop crossover ωc, rad/s.
    pub current_bandwidth: f32,
    /// Velocity-loop crossover ωv, rad/s.
    pub velocity_bandwidth: f32,
    /// Position-loop bandwidth ωp, rad/s.
    pub position_bandwidth: f32,
    /// Total inertia seen at the joint, including the reflected rotor `N^2 Jm`, kg m^2.
    pub joint_inertia: f32,
    /// Current limit, A.
    pub current_limit: f32,
    /// Joint velocity limit, rad/s.
    pub velocity_limit: f32,
    /// Armature voltage limit, V.
    pub voltage_limit: f32,
}

impl Tuning {
    /// SPEC defaults on a bare joint (inertia `N^2 Jm` only): ωc = 2π·1 kHz, ωv = 2π·100 Hz,
    /// ωp = 2π·10 Hz, 20 A, 6 rad/s, 48 V.
    pub fn spec_default(motor: &MotorParams) -> Self {
        use core::f32::consts::TAU;
        Self {
            current_bandwidth: TAU * 1000.0,
            velocity_bandwidth: TAU * 100.0,
            position_bandwidth: TAU * 10.0,
            joint_inertia: motor.reflected_inertia(),
            current_limit: 20.0,
            velocity_limit: 6.0,
            voltage_limit: 48.0,
        }
    }
}

impl CascadeConfig {
    /// Gains by loop shaping, each loop treated as the plant of the one outside it:
    ///
    /// * current PI, pole-zero cancellation of the armature `1/(L s + R)`: `kp = L ωc`,
    ///   `ki = R ωc`, so that `PI · plant = ωc / s`. The cascade adds `R i_ref` feedforward, which
    ///   alone would add `R s / ((L s + R)(s + ωc))` to the closed loop: a bump decaying with the
    ///   slow electrical pole `R/L` (7 % and 3 ms to settle for the defaults). Setpoint weight
    ///   `b = 1 - R/(L ωc)` takes exactly that out of the proportional path, so the reference
    ///   response is `ωc/(s + ωc)` again while the integrator only carries the model error
    ///   (needs `ωc > R/L`);
    /// * velocity PI on the inertia `N Kt / (J s)`: `kp = J ωv / (N Kt)`, `Ti = 4/ωv` (closed-loop
    ///   poles double at `ωv/2`, 13.5 % overshoot to a step with setpoint weight 1);
    /// * position P: `kp = ωp`, with velocity feedforward.
    ///
    /// Back-calculation anti-windup with `Tt = Ti` on both PI loops. Dividers 4 and 20 (20 kHz /
    /// 5 kHz / 1 kHz at a 50 µs tick).
    pub fn tuned(motor: &MotorParams, t: &Tuning, tick_period: f32, faults: FaultConfig) -> Self {
        let pi = |kp: f32, ti: f32, lim: f32| PidConfig {
            anti_windup: AntiWindup::BackCalculation { tracking_time: ti },
            ..PidConfig::new(
                Gains::Ideal {
                    kp,
                    ti: Some(ti),
                    td: 0.0,
                },
                (-lim, lim),
            )
        };
        let kp_i = motor.inductance * t.current_bandwidth;
        let current_loop = PidConfig {
            setpoint_weight: 1.0 - motor.resistance / kp_i,
            ..pi(kp_i, motor.inductance / motor.resistance, t.voltage_limit)
        };
        let velocity_loop = pi(
            t.joint_inertia * t.velocity_bandwidth / motor.joint_torque_constant(),
            4.0 / t.velocity_bandwidth,
            t.current_limit,
        );
        let position_loop = PidConfig::new(
            Gains::Parallel {
                kp: t.position_bandwidth,
                ki: 0.0,
                kd: 0.0,
            },
            (-t.velocity_limit, t.velocity_limit),
        );
        Self {
            tick_period,
            velocity_divider: 4,
            position_divider: 20,
            motor: *motor,
            current_loop,
            velocity_loop,
            position_loop,
            duty_max: 0.95,
            velocity_estimator_bandwidth: core::f32::consts::TAU * 300.0,
            faults,
            friction: CompensationConfig::None,
        }
    }

    /// The SPEC motor on a bare joint at 20 kHz with [`Tuning::spec_default`] and faults at
    /// 30 A trip, 16 A sustained for 1 s, 0.5 rad following error, 7.5 rad/s, 20..60 V and
    /// ±50 rad (inside the 64 rad below which f32 resolves one count of the SPEC encoder,
    /// 16384 counts per motor revolution behind N = 100:
    /// [`resolved_angle`](crate::estimate::resolved_angle)).
    pub fn spec_default() -> Self {
        let motor = MotorParams::SPEC_DEFAULT;
        let faults = FaultConfig {
            current_trip: 30.0,
            current_sustained: 16.0,
            sustained_ticks: 20_000,
            following_error: 0.5,
            overspeed: 7.5,
            bus_voltage: (20.0, 60.0),
            position_limits: (-50.0, 50.0),
        };
        Self::tuned(&motor, &Tuning::spec_default(&motor), 50e-6, faults)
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
    /// Velocity reference (velocity mode) or feedforward (position mode), rad/s.
    pub velocity: f32,
    /// Joint torque feedforward, N m (velocity and position modes).
    pub torque: f32,
    /// Current reference, A (current mode).
    pub current: f32,
}

/// What one tick produced: the duty to apply and the internal references, for telemetry.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Command {
    /// PWM duty in `[-duty_max, duty_max]`; 0 when disabled or faulted.
    pub duty: f32,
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
    /// Mode after this tick.
    pub mode: Mode,
    /// Latched fault, if any.
    pub fault: Option<Fault>,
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
    /// Friction compensation held between velocity-loop updates, N m.
    friction: f32,
    mode: Mode,
    /// Mode of the previous tick (a difference triggers the bumpless transfer).
    active: Mode,
    /// Ticks until the velocity / position loop is next due.
    velocity_countdown: u32,
    position_countdown: u32,
    /// Held references (the outputs of the slower loops between their updates).
    current_ref: f32,
    velocity_ref: f32,
    voltage: f32,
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
    /// ```
    pub fn new(cfg: &CascadeConfig) -> Result<Self, ConfigError> {
        let h = check::positive(cfg.tick_period, "tick_period")?;
        let nv = check::nonzero(cfg.velocity_divider, "velocity_divider")?;
        let np = check::nonzero(cfg.position_divider, "position_divider")?;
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
        let m = &cfg.motor;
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
            },
            current: PidState::new(),
            velocity: PidState::new(),
            position: PidState::new(),
            pll,
            faults,
            observer: ObserverState::default(),
            friction: 0.0,
            mode: Mode::Disabled,
            active: Mode::Disabled,
            velocity_countdown: 0,
            position_countdown: 0,
            current_ref: 0.0,
            velocity_ref: 0.0,
            voltage: 0.0,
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
    /// [`Mode::Disabled`].
    pub fn clear_fault(&mut self, m: &Measurement, sp: &Setpoint) -> Result<(), Fault> {
        let w = m.velocity.unwrap_or(self.pll.velocity());
        let mut x = self.fault_inputs(m, sp, w, self.position_ref(sp));
        x.following_error = Some(sp.position - m.position);
        self.faults.clear(&x)?;
        self.disable();
        Ok(())
    }

    /// Latch `fault` from outside the monitor (e.g. [`Fault::Watchdog`]) and go to the safe
    /// state at once: the axis is disabled and every tick outputs duty 0 until
    /// [`Cascade::clear_fault`]. A fault already latched is kept.
    pub fn trip(&mut self, fault: Fault) {
        self.faults.latch(fault);
        self.disable();
    }

    /// The position reference after the position limits.
    fn position_ref(&self, sp: &Setpoint) -> f32 {
        clamp(
            sp.position,
            self.coef.position_limits.0,
            self.coef.position_limits.1,
        )
    }

    fn fault_inputs(&self, m: &Measurement, sp: &Setpoint, w: f32, q_ref: f32) -> FaultInputs {
        FaultInputs {
            measurement_finite: m.position.is_finite()
                && w.is_finite()
                && m.current.is_finite()
                && m.bus_voltage.is_finite(),
            setpoint_finite: sp.position.is_finite()
                && sp.velocity.is_finite()
                && sp.torque.is_finite()
                && sp.current.is_finite(),
            current: m.current,
            velocity: w,
            position: m.position,
            bus_voltage: m.bus_voltage,
            following_error: (self.mode == Mode::Position).then_some(q_ref - m.position),
        }
    }

    fn disable(&mut self) {
        self.mode = Mode::Disabled;
        self.active = Mode::Disabled;
        self.current.reset();
        self.velocity.reset();
        self.position.reset();
        self.current_ref = 0.0;
        self.velocity_ref = 0.0;
        self.voltage = 0.0;
        self.observer = ObserverState::default();
        self.friction = 0.0;
        self.velocity_countdown = 0;
        self.position_countdown = 0;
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
        let w_pll = self.pll.update(m.position);
        let w = m.velocity.unwrap_or(w_pll);
        let q_ref = self.position_ref(sp);
        let x = self.fault_inputs(m, sp, w, q_ref);
        if self.faults.check(&x).is_some() {
            self.disable();
            return self.command(0.0, q_ref, w);
        }
        if self.mode == Mode::Disabled {
            self.disable();
            return self.command(0.0, q_ref, w);
        }
        let (w_lo, w_hi) = self.coef.position.output_limits();
        let (i_lo, i_hi) = self.coef.velocity.output_limits();
        let mut torque_ff = clamp(
            (sp.torque + self.friction) * self.coef.amps_per_nm,
            i_lo,
            i_hi,
        );
        let w_ff = clamp(sp.velocity, w_lo, w_hi);
        if self.mode != self.active {
            self.transfer(m, q_ref, w_ff, torque_ff, w);
        }
        // borrowed, not copied: the coefficients are a few hundred bytes
        let c = &self.coef;
        let duty_max = c.duty_max;

        let position_due = self.position_countdown == 0;
        self.position_countdown = if position_due {
            c.position_divider
        } else {
            self.position_countdown
        }
        .saturating_sub(1);
        let velocity_due = self.velocity_countdown == 0;
        self.velocity_countdown = if velocity_due {
            c.velocity_divider
        } else {
            self.velocity_countdown
        }
        .saturating_sub(1);

        match self.mode {
            Mode::Position if position_due => {
                self.velocity_ref = c
                    .position
                    .update(&mut self.position, q_ref, m.position, w_ff);
            }
            Mode::Velocity => self.velocity_ref = w_ff,
            _ => {}
        }
        match self.mode {
            Mode::Position | Mode::Velocity if velocity_due => {
                self.friction = c.friction.update(
                    &mut self.observer,
                    &CompensationInputs {
                        measured: w,
                        estimated: w_pll,
                        reference: self.velocity_ref,
                        position_error: x.following_error.map_or(0.0, |e| -e),
                        velocity_error: w - self.velocity_ref,
                    },
                );
                torque_ff = clamp((sp.torque + self.friction) * c.amps_per_nm, i_lo, i_hi);
                self.current_ref =
                    c.velocity
                        .update(&mut self.velocity, self.velocity_ref, w, torque_ff);
            }
            Mode::Current => self.current_ref = clamp(sp.current, i_lo, i_hi),
            _ => {}
        }
        let duty = self.current_loop(m, w);
        if !duty.is_finite() {
            self.faults.latch(Fault::Numeric);
            self.disable();
            return self.command(0.0, q_ref, w);
        }
        self.active = self.mode;
        self.command(clamp(duty, -duty_max, duty_max), q_ref, w)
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
    fn transfer(&mut self, m: &Measurement, q_ref: f32, w_ff: f32, torque_ff: f32, w: f32) {
        let c = &self.coef;
        if self.active == Mode::Disabled {
            // from rest: the loops start from zero; nothing is being held
            self.current.reset();
            self.velocity.reset();
            self.position.reset();
            self.current_ref = 0.0;
            self.velocity_ref = w;
            self.velocity_countdown = 0;
            self.position_countdown = 0;
            return;
        }
        let brings_velocity = self.active == Mode::Current;
        let brings_position = self.mode == Mode::Position;
        if self.active == Mode::Current {
            // the velocity reference being "held" is the present speed
            self.velocity_ref = w;
        }
        if brings_velocity && matches!(self.mode, Mode::Velocity | Mode::Position) {
            let r = if self.mode == Mode::Velocity {
                w_ff
            } else {
                self.velocity_ref
            };
            c.velocity
                .preload(&mut self.velocity, r, w, torque_ff, self.current_ref);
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

    fn command(&self, duty: f32, q_ref: f32, w: f32) -> Command {
        Command {
            duty,
            voltage: self.voltage,
            current_ref: self.current_ref,
            velocity_ref: self.velocity_ref,
            position_ref: q_ref,
            velocity: w,
            friction: self.friction,
            mode: self.mode,
            fault: self.faults.fault(),
        }
    }
}
