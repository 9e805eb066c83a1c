//! Drive design: from a description of the physical drive (per joint: motor and gearbox,
//! supply, limits, loop bandwidths, encoder, friction model, gain overrides; for the arm: the
//! link model, structure, compensation and reference) to the validated [`ArmServoConfig`].
//!
//! This is the one home of the drive-design rules; the host simulator, the QEMU firmware, the
//! link and the STM32 board all call [`ArmDesign::config`]:
//!
//! | quantity | rule |
//! |---|---|
//! | top speed | `w_top = V_bus / (Ke N)` (no-load joint speed at the nominal bus) |
//! | velocity limit (position loop output; a task-space line's joint-rate limit by default) | `VELOCITY_LIMIT_RATIO w_top` = 0.8 `w_top` |
//! | over-speed trip | `OVERSPEED_RATIO w_top` = 0.95 `w_top` |
//! | instant over-current trip | `CURRENT_TRIP_RATIO I_max` = 1.5 `I_max` |
//! | hardware over-current trip (boards) | `HARDWARE_TRIP_RATIO` × the instant trip = 1.2 × 1.5 `I_max` |
//! | current sensing | the measurable range must exceed the instant trip: `current_sense_range > CURRENT_TRIP_RATIO I_max` (else a saturated reading hides the over-current) |
//! | sustained over-current | `CURRENT_SUSTAINED_RATIO I_max` = 0.9 `I_max` for `SUSTAINED_TIME` = 1 s |
//! | bus window | `[BUS_MIN_RATIO, BUS_MAX_RATIO] V_bus` = `[0.5, 1.25] V_bus` |
//! | quick stop | `QUICK_STOP_TORQUE_RATIO N Kt I_max / J` = 0.5 of the torque-limited deceleration, complete below [`STANDSTILL_SPEED`] = 0.05 rad/s |
//! | dynamic braking | chopped at `I_max` |
//! | electrical residual | trips above `ARMATURE_RESIDUAL_RATIO V_bus` = 0.01 `V_bus` (0.48 V at 48 V), filtered with τ = 2 ms |
//! | current tracking | trips above `CURRENT_TRACKING_RATIO I_max` = 0.25 `I_max`, filtered with τ = 5 ms |
//! | arm tracking | `|q - q_d| <= e_j + |q̈_d| / Kp` (`e_j` the joint's following error) |
//! | momentum residual | gain [`MOMENTUM_GAIN`] = 50 /s, trips above `MOTION_RESIDUAL_RATIO N Kt I_max` = 0.2 of the torque limit |
//! | power-up | both axes enabled in the structure's mode once the bus is within its window |
//! | link-side encoder | trips `LinkEncoder` when `|q_link - θ_m/N| > LINK_TWIST_LIMIT` = 0.02 rad on a joint whose position loop closes on it (brake: the position feedback is in doubt) |
//! | link watchdog | a drive silent for [`LINK_WATCHDOG_TIME`] = 0.5 s trips `Watchdog` (quick stop, hold) |
//! | velocity-loop inertia | shoulder `p1 + 2|p2| + N1² Jm1`, elbow `p4 + N2² Jm2` (the largest `D_jj`) |
//! | arm model | the link coefficients plus `N_j² Jm_j` on `D_jj` |
//! | loop gains | [`CascadeConfig::tuned`] from the bandwidths, then the overrides ([`IdealGains`]) |
//! | static compensation | the LuGre set's Stribeck curve plus `sigma2 v`, linear within ±[`STATIC_BAND`] |
//! | computed-torque gains | `Kp = ω²`, `Kv = 2ω` |
//! | position limits | `ulp(max(|min|, |max|)) <= 2π / (counts N)`: the f32 joint angle resolves one encoder count everywhere inside them ([`resolved_angle`]: below 64 rad for 16384 counts and N = 100); with a link encoder also `<= 2π / link counts` |
//! | link encoder | absolute, `q_link = count 2π / cpr`; with `closes_position_loop` the position loop, following error, limits and arm task use `q_link`, the velocity loop `θ̇_m / N` (dual loop) |
//!
//! ```
//! use firmware_core::design::ArmDesign;
//! use firmware_core::servo::ArmServo;
//! let design = ArmDesign::spec_default();
//! let cfg = design.config().unwrap();
//! // velocity limit 0.8 * 48 V / (0.056 V s/rad * 100) = 6.857 rad/s
//! let (_, w_max) = cfg.drives[0].position_loop.output_limits;
//! assert!((w_max - 6.857_143).abs() < 1e-5);
//! assert!(ArmServo::new(&cfg).is_ok());
//! ```

use crate::arm::Arm;
use crate::cascade::{Cascade, CascadeConfig, Tuning};
use crate::dob::DobConfig;
use crate::error::{ConfigError, check};
#[cfg(doc)]
use crate::estimate::resolved_angle;
use crate::estimate::{Encoder, EncoderConfig, LinkEncoder, PllConfig, TrackingPll, ulp};
use crate::fault::{FaultConfig, ResidualConfig};
use crate::filter::{FilterConfig, MAX_FILTERS};
use crate::friction::StaticFriction;
use crate::friction::adaptation::{LevelAdaptation, LevelAdaptationConfig};
use crate::friction::compensation::CompensationConfig;
use crate::friction::lugre::{LugreParams, Scheme};
use crate::friction::observer::ObserverConfig;
use crate::joint::Joint;
use crate::motor::MotorParams;
use crate::pid::{AntiWindup, Gains, PidConfig};
use crate::schedule::{LoopPhases, staggered};
use crate::servo::supervisor::{MomentumConfig, SupervisionConfig};
use crate::servo::{ArmFriction, ArmServo, ArmServoConfig, Structure};
use crate::thermal::ThermalConfig;
use crate::trajectory::{Reference, ReferenceConfig};

/// Velocity limit of the position loop as a fraction of the top speed.
pub const VELOCITY_LIMIT_RATIO: f32 = 0.8;
/// Over-speed trip as a fraction of the top speed.
pub const OVERSPEED_RATIO: f32 = 0.95;
/// Instant over-current trip as a multiple of the current limit.
pub const CURRENT_TRIP_RATIO: f32 = 1.5;
/// A board's hardware over-current trip (a comparator on the current amplifier into the
/// timer's break input), relative to the instant trip: above it, so that the loops' own trip
/// acts first on a current that rises over ticks, and the comparator catches what rises within
/// one (a short circuit).
pub const HARDWARE_TRIP_RATIO: f32 = 1.2;
/// Sustained over-current level as a fraction of the current limit.
pub const CURRENT_SUSTAINED_RATIO: f32 = 0.9;
/// Time above the sustained level that trips, s.
pub const SUSTAINED_TIME: f32 = 1.0;
/// Lowest allowed bus voltage as a fraction of the nominal.
pub const BUS_MIN_RATIO: f32 = 0.5;
/// Highest allowed bus voltage as a multiple of the nominal.
pub const BUS_MAX_RATIO: f32 = 1.25;
/// Half-width of the static friction model's linear band around zero speed, rad/s.
pub const STATIC_BAND: f32 = 1e-3;
/// Clearance of a circle reference from the workspace boundary, m.
pub const CIRCLE_MARGIN: f32 = 0.02;
/// Width of the encoder counters, bits (the timers of the supported boards).
pub const COUNTER_BITS: u32 = 16;
/// Quick-stop deceleration as a fraction of the joint's torque-limited deceleration
/// `N Kt I_max / J` (the rest is left for gravity and friction).
pub const QUICK_STOP_TORQUE_RATIO: f32 = 0.5;
/// Speed below which a quick stop is complete, rad/s.
pub const STANDSTILL_SPEED: f32 = 0.05;
/// Electrical-residual trip level as a fraction of the nominal bus voltage.
pub const ARMATURE_RESIDUAL_RATIO: f32 = 0.01;
/// Time constant of the electrical-residual filter, s.
pub const ARMATURE_RESIDUAL_TIME: f32 = 2e-3;
/// Current-tracking trip level as a fraction of the current limit.
pub const CURRENT_TRACKING_RATIO: f32 = 0.25;
/// Time constant of the current-tracking filter, s.
pub const CURRENT_TRACKING_TIME: f32 = 5e-3;
/// Silence on a drive's command link after which it trips [`Fault::Watchdog`](crate::fault::Fault::Watchdog), s.
pub const LINK_WATCHDOG_TIME: f32 = 0.5;
/// Gain (bandwidth) of the arm's momentum observer, 1/s.
pub const MOMENTUM_GAIN: f32 = 50.0;
/// Motion-residual trip level as a fraction of the joint's torque limit `N Kt I_max`.
pub const MOTION_RESIDUAL_RATIO: f32 = 0.2;
/// Largest disagreement between a link-side encoder a position loop closes on and the motor
/// encoder, `|q_link - θ_m / N|`, rad, before [`Fault::LinkEncoder`](crate::fault::Fault)
/// trips: 0.02 rad, some 10 times a harmonic drive's twist at its rated torque (the compliant
/// scenario's elbow: 1.7e-4 rad under gravity).
pub const LINK_TWIST_LIMIT: f32 = 0.02;

/// Loop bandwidths, rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Bandwidths {
    /// Current-loop crossover ωc, rad/s, `> R/L`.
    pub current: f32,
    /// Velocity-loop crossover ωv, rad/s, `> 0`.
    pub velocity: f32,
    /// Position-loop bandwidth ωp, rad/s, `> 0`.
    pub position: f32,
}

/// Ideal-form gains `kp (1 + 1/(Ti s) + Td s)` replacing one loop's design.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct IdealGains {
    /// Proportional gain (V/A, A/(rad/s) or (rad/s)/rad), `>= 0`.
    pub kp: f32,
    /// Integral time, s, `> 0`; `None` for no integral action.
    pub ti: Option<f32>,
    /// Derivative time, s, `>= 0`.
    pub td: f32,
    /// Setpoint weight of the proportional term, in `[0, 1]`; `None` keeps the design's for
    /// the velocity and position loops and uses 1 for the current loop (the design's
    /// `b = 1 - R/(L ωc)` cancels `R i_ref` for its own gains only: an override that is the
    /// design at another bandwidth passes its `b`).
    #[cfg_attr(feature = "serde", serde(default))]
    pub setpoint_weight: Option<f32>,
}

impl IdealGains {
    /// The loop `base` with these gains: back-calculation anti-windup with
    /// `Tt = max(Ti, 20 h)` (`h` the loop's tick, s), clamping without integral.
    fn apply(&self, base: PidConfig, tick: f32) -> PidConfig {
        PidConfig {
            gains: Gains::Ideal {
                kp: self.kp,
                ti: self.ti,
                td: self.td,
            },
            anti_windup: match self.ti {
                Some(ti) => AntiWindup::BackCalculation {
                    tracking_time: if ti > 20.0 * tick { ti } else { 20.0 * tick },
                },
                None => AntiWindup::Clamping,
            },
            setpoint_weight: self.setpoint_weight.unwrap_or(base.setpoint_weight),
            ..base
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        check::non_negative(self.kp, "kp")?;
        if let Some(ti) = self.ti {
            check::positive(ti, "ti")?;
        }
        check::non_negative(self.td, "td")?;
        if let Some(w) = self.setpoint_weight {
            check::within(w, 0.0, 1.0, "setpoint_weight")?;
        }
        Ok(())
    }
}

/// One of a drive's three loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum Loop {
    /// The current PI.
    Current = 0,
    /// The velocity PI.
    Velocity = 1,
    /// The position P/PID.
    Position = 2,
}

/// Gain overrides per loop; `None` keeps the bandwidth design.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LoopGains {
    /// Current loop (the override uses setpoint weight 1 unless it gives its own: the design's
    /// weight cancels `R i_ref` for its own gains only).
    pub current: Option<IdealGains>,
    /// Velocity loop.
    pub velocity: Option<IdealGains>,
    /// Position loop.
    pub position: Option<IdealGains>,
}

impl LoopGains {
    /// The override of loop `l`.
    pub const fn get(&self, l: Loop) -> Option<IdealGains> {
        match l {
            Loop::Current => self.current,
            Loop::Velocity => self.velocity,
            Loop::Position => self.position,
        }
    }

    /// The override of loop `l`, to set.
    pub const fn get_mut(&mut self, l: Loop) -> &mut Option<IdealGains> {
        match l {
            Loop::Current => &mut self.current,
            Loop::Velocity => &mut self.velocity,
            Loop::Position => &mut self.position,
        }
    }
}

/// One joint's drive: motor and gearbox, supply and limits, loop design, encoder, friction.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct JointDesign {
    /// Motor and gearbox.
    pub motor: MotorParams,
    /// Nominal bus voltage, V, `> 0` (the current loop's voltage limit).
    pub bus_voltage: f32,
    /// Continuous current limit `I_max`, A, `> 0` (the velocity loop's output limit).
    pub current_limit: f32,
    /// The largest `|i|` the current measurement resolves before it saturates (the ADC's full
    /// scale through the shunt amplifier), A. Must exceed the instant over-current trip
    /// `CURRENT_TRIP_RATIO I_max` ([`JointDesign::current_trip`]), or a saturated reading
    /// would hide the over-current and only the sustained trip could act (`OutOfRange`).
    pub current_sense_range: f32,
    /// Loop bandwidths.
    pub bandwidth: Bandwidths,
    /// Gain overrides.
    pub gains: LoopGains,
    /// Position-mode following-error trip, rad, `> 0`.
    pub following_error: f32,
    /// Soft joint limits `(min, max)`, rad, `min <= max`, with
    /// `ulp(max(|min|, |max|)) <= 2π / (encoder_counts · N)`: inside them the f32 joint angle
    /// resolves one encoder count or better ([`resolved_angle`]; `OutOfRange` otherwise).
    pub position_limits: (f32, f32),
    /// Encoder counts per motor revolution (quadrature edges), `>= 1`.
    pub encoder_counts: u32,
    /// The joint's friction as the compensation models it; `None` for no model (no
    /// compensation on this joint).
    pub friction: Option<LugreParams>,
    /// The winding's thermal model and its derating and trip temperatures
    /// ([`crate::thermal`]; the model's resistance is `motor.resistance` at its reference
    /// temperature); `None` for no thermal protection.
    #[cfg_attr(feature = "serde", serde(default))]
    pub thermal: Option<ThermalConfig>,
    /// Filters on the velocity loop's output ([`CascadeConfig::filters`]); none by default.
    #[cfg_attr(feature = "serde", serde(default))]
    pub filters: [Option<FilterConfig>; MAX_FILTERS],
    /// Filters on the current reference ([`CascadeConfig::current_filters`], every mode,
    /// designed at the tick rate); none by default.
    #[cfg_attr(feature = "serde", serde(default))]
    pub current_filters: [Option<FilterConfig>; MAX_FILTERS],
    /// Bandwidth of a disturbance observer, rad/s ([`crate::dob`], at the velocity-loop rate,
    /// on the velocity loop or, in computed torque, on the current command: its nominal
    /// inertia the velocity loop's, its output limited to the torque at the current limit,
    /// `N Kt I_max`); `None` for none.
    #[cfg_attr(feature = "serde", serde(default))]
    pub disturbance_observer: Option<f32>,
    /// A second, absolute encoder on the link side of the gearbox ([`LinkEncoder`]); `None`
    /// for the motor encoder alone.
    #[cfg_attr(feature = "serde", serde(default))]
    pub link_encoder: Option<LinkEncoderDesign>,
}

/// A joint's link-side encoder: its resolution and whether the position loop closes on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LinkEncoderDesign {
    /// Counts per link revolution, `>= 1`, with `ulp(max |position limit|) <= 2π / counts`
    /// (the f32 angle resolves one count inside the limits; `OutOfRange` otherwise).
    pub counts_per_rev: u32,
    /// Dual loop: the position loop (and the following error, the limits and the arm task)
    /// on the link angle `q_link`, the velocity loop on the motor encoder's `θ̇_m / N`. With
    /// `false` the position loop closes on the motor encoder's `θ_m / N`, which a twisted
    /// gearbox (`τ / k` at the joint) leaves away from the link; the link angle is read and
    /// reported ([`ServoOutputs::link_position`](crate::servo::ServoOutputs::link_position)).
    pub closes_position_loop: bool,
}

/// A joint's velocity limit for `motor` at the bus `bus_voltage` (V),
/// `VELOCITY_LIMIT_RATIO V_bus / (Ke N)`, rad/s ([`JointDesign::velocity_limit`] of a joint with
/// them; what a task-space line's joint-rate limit defaults to).
///
/// ```
/// use firmware_core::design::{JointDesign, velocity_limit};
/// let spec = JointDesign::SPEC_DEFAULT;
/// assert_eq!(velocity_limit(&spec.motor, 24.0), 0.5 * spec.velocity_limit());
/// ```
pub fn velocity_limit(motor: &MotorParams, bus_voltage: f32) -> f32 {
    VELOCITY_LIMIT_RATIO * motor.no_load_speed(bus_voltage)
}

impl JointDesign {
    /// The SPEC joint: SPEC motor (N = 100), 48 V, 20 A, ωc = 2π 1 kHz, ωv = 2π 50 Hz,
    /// ωp = 2π 10 Hz, following error 0.2 rad, ±10 rad, 16384 counts, no friction model.
    pub const SPEC_DEFAULT: Self = Self {
        motor: MotorParams::SPEC_DEFAULT,
        bus_voltage: 48.0,
        current_limit: 20.0,
        current_sense_range: 40.0,
        bandwidth: Bandwidths {
            current: core::f32::consts::TAU * 1000.0,
            velocity: core::f32::consts::TAU * 50.0,
            position: core::f32::consts::TAU * 10.0,
        },
        gains: LoopGains {
            current: None,
            velocity: None,
            position: None,
        },
        following_error: 0.2,
        position_limits: (-10.0, 10.0),
        encoder_counts: 16384,
        friction: None,
        thermal: None,
        filters: [None; MAX_FILTERS],
        current_filters: [None; MAX_FILTERS],
        disturbance_observer: None,
        link_encoder: None,
    };

    /// No-load joint speed at the nominal bus, `V_bus / (Ke N)`, rad/s.
    pub fn top_speed(&self) -> f32 {
        self.motor.no_load_speed(self.bus_voltage)
    }

    /// The joint's velocity limit, `VELOCITY_LIMIT_RATIO w_top`, rad/s: the position loop's
    /// output limit, and the joint-rate limit of a task-space line by default.
    ///
    /// ```
    /// use firmware_core::design::JointDesign;
    /// // 0.8 * 48 V / (0.056 V s/rad * 100)
    /// assert!((JointDesign::SPEC_DEFAULT.velocity_limit() - 6.857_143).abs() < 1e-5);
    /// ```
    pub fn velocity_limit(&self) -> f32 {
        velocity_limit(&self.motor, self.bus_voltage)
    }

    /// The instant over-current trip level, `CURRENT_TRIP_RATIO I_max`, A.
    ///
    /// ```
    /// use firmware_core::design::JointDesign;
    /// assert_eq!(JointDesign::SPEC_DEFAULT.current_trip(), 30.0);
    /// ```
    pub fn current_trip(&self) -> f32 {
        CURRENT_TRIP_RATIO * self.current_limit
    }

    /// The hardware over-current trip level, `HARDWARE_TRIP_RATIO CURRENT_TRIP_RATIO I_max`, A
    /// (36 A for the SPEC joint).
    pub fn hardware_trip(&self) -> f32 {
        HARDWARE_TRIP_RATIO * self.current_trip()
    }

    /// The fault thresholds and reactions of the table above for control tick `h` (s) and the
    /// joint inertia `inertia` (kg m^2, the velocity loop's).
    pub fn faults(&self, h: f32, inertia: f32) -> FaultConfig {
        let top = self.top_speed();
        let torque = self.motor.torque_for_current(self.current_limit);
        FaultConfig {
            current_trip: self.current_trip(),
            current_sustained: CURRENT_SUSTAINED_RATIO * self.current_limit,
            sustained_ticks: sustained_ticks(h),
            following_error: self.following_error,
            overspeed: OVERSPEED_RATIO * top,
            bus_voltage: (
                BUS_MIN_RATIO * self.bus_voltage,
                BUS_MAX_RATIO * self.bus_voltage,
            ),
            position_limits: self.position_limits,
            quick_stop_deceleration: QUICK_STOP_TORQUE_RATIO * torque / inertia,
            standstill_speed: STANDSTILL_SPEED,
            brake_current: self.current_limit,
            armature_residual: Some(ResidualConfig {
                threshold: ARMATURE_RESIDUAL_RATIO * self.bus_voltage,
                time_constant: ARMATURE_RESIDUAL_TIME,
            }),
            current_tracking: Some(ResidualConfig {
                threshold: CURRENT_TRACKING_RATIO * self.current_limit,
                time_constant: CURRENT_TRACKING_TIME,
            }),
        }
    }

    /// Check the fields this type owns (the motor, supply, limits and overrides).
    fn validate(&self) -> Result<(), (Part, ConfigError)> {
        self.motor.validate().map_err(|e| (Part::Motor, e))?;
        let at = |p: Part| move |e: ConfigError| (p, e);
        check::positive(self.bus_voltage, "bus_voltage").map_err(at(Part::BusVoltage))?;
        check::positive(self.current_limit, "current_limit").map_err(at(Part::CurrentLimit))?;
        check::positive(self.current_sense_range, "current_sense_range")
            .and_then(|r| check::require(r > self.current_trip(), "current_sense_range"))
            .map_err(at(Part::CurrentSenseRange))?;
        let b = &self.bandwidth;
        check::positive(b.current, "current").map_err(at(Part::Bandwidth(Loop::Current)))?;
        check::positive(b.velocity, "velocity").map_err(at(Part::Bandwidth(Loop::Velocity)))?;
        check::positive(b.position, "position").map_err(at(Part::Bandwidth(Loop::Position)))?;
        for l in [Loop::Current, Loop::Velocity, Loop::Position] {
            if let Some(g) = self.gains.get(l) {
                g.validate().map_err(at(Part::Gains(l)))?;
            }
        }
        check::positive(self.following_error, "following_error")
            .map_err(at(Part::FollowingError))?;
        check::range(self.position_limits, "position_limits").map_err(at(Part::PositionLimits))?;
        check::nonzero(self.encoder_counts, "encoder_counts").map_err(at(Part::EncoderCounts))?;
        if let Some(p) = &self.friction {
            p.validate().map_err(at(Part::Friction))?;
        }
        if let Some(t) = &self.thermal {
            t.validate().map_err(at(Part::Thermal))?;
        }
        Ok(())
    }
}

/// Ticks of [`SUSTAINED_TIME`] at tick `h`, rounded, at least 1.
fn sustained_ticks(h: f32) -> u32 {
    let n = libm::roundf(SUSTAINED_TIME / h);
    // saturating float-to-int: NaN gives 0, which the max lifts to 1
    (n as u32).max(1)
}

/// The friction compensation the drive applies.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Compensation {
    /// None.
    None,
    /// Each joint's static model ([`static_model`]) at the reference velocity.
    Static,
    /// A LuGre observer per joint.
    Lugre {
        /// Observer gain k, 1/s, `>= 0`.
        observer_gain: f32,
        /// Friction-level adaptation (computed-torque structure), if any.
        adaptation: Option<LevelAdaptationConfig>,
    },
}

/// The whole drive: both joints, the arm, the control structure, the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ArmDesign {
    /// Control tick (current-loop period), s, `> 0`.
    pub tick_period: f32,
    /// The velocity loops run every `velocity_divider` ticks, `>= 1`.
    pub velocity_divider: u32,
    /// The position loops and the arm task run every `position_divider` ticks, `>= 1`.
    pub position_divider: u32,
    /// Per joint, shoulder first.
    pub joints: [JointDesign; 2],
    /// The links (without the motors: the design adds each reflected rotor inertia).
    pub arm: Arm<f32>,
    /// Control structure.
    pub structure: Structure,
    /// Computed-torque error bandwidth ω, rad/s, `> 0` (`Kp = ω²`, `Kv = 2ω`; the cascade
    /// structure uses the controller for its model feedforward only).
    pub computed_torque_bandwidth: f32,
    /// Friction compensation.
    pub compensation: Compensation,
    /// Encoder tracking-PLL bandwidth, rad/s, in `(0, 0.5 / tick_period]`.
    pub pll_bandwidth: f32,
    /// Joint angles at the encoders' zero, rad (homing).
    pub origin: [f32; 2],
    /// The reference the arm follows.
    pub reference: ReferenceConfig<f32>,
}

/// The part of an [`ArmDesign`] a [`DesignError`] is about: one variant per field. A refused
/// setup reports it over the link by its position (pinned by servo-link's tests): new variants
/// go at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum Part {
    /// [`ArmDesign::tick_period`].
    TickPeriod,
    /// [`ArmDesign::velocity_divider`].
    VelocityDivider,
    /// [`ArmDesign::position_divider`].
    PositionDivider,
    /// [`JointDesign::motor`] (the error's field is the [`MotorParams`] field).
    Motor,
    /// [`JointDesign::bus_voltage`].
    BusVoltage,
    /// [`JointDesign::current_limit`].
    CurrentLimit,
    /// One of [`JointDesign::bandwidth`].
    Bandwidth(Loop),
    /// One loop of [`JointDesign::gains`] (the error's field is `kp`, `ti` or `td`).
    Gains(Loop),
    /// [`JointDesign::following_error`].
    FollowingError,
    /// [`JointDesign::position_limits`].
    PositionLimits,
    /// [`JointDesign::encoder_counts`].
    EncoderCounts,
    /// [`JointDesign::friction`] (the error's field is the [`LugreParams`] field).
    Friction,
    /// The joint's cascade as derived (a loop the bandwidths and the tick cannot realise, e.g.
    /// `ωc <= R/L` or a PLL faster than half the tick rate; the error names the loop's field).
    Drive,
    /// [`ArmDesign::arm`] with the reflected rotor inertia.
    Arm,
    /// [`ArmDesign::computed_torque_bandwidth`].
    ComputedTorqueBandwidth,
    /// [`Compensation::Lugre::observer_gain`].
    ObserverGain,
    /// [`Compensation::Lugre::adaptation`] (the error's field is the
    /// [`LevelAdaptationConfig`] field).
    Adaptation,
    /// [`ArmDesign::pll_bandwidth`].
    PllBandwidth,
    /// [`ArmDesign::origin`].
    Origin,
    /// [`ArmDesign::reference`] (the error's field is the reference's).
    Reference,
    /// A configuration [`ArmDesign::config`] derived that the stack still refused (none is
    /// known: the property tests build the stack from every design they generate).
    Stack,
    /// [`JointDesign::current_sense_range`].
    CurrentSenseRange,
    /// [`JointDesign::thermal`] (the error's field is the [`ThermalConfig`] field).
    Thermal,
    /// [`JointDesign::link_encoder`] (the error's field is `counts_per_rev`, or
    /// `position_limits` for limits its f32 angle does not resolve).
    LinkEncoder,
}

/// A refused [`ArmDesign`]: which joint (if the field is per joint), which field, and what is
/// wrong with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct DesignError {
    /// The joint, for a field of [`JointDesign`].
    pub joint: Option<Joint>,
    /// The field.
    pub part: Part,
    /// The check that failed (its `field` is the leaf inside `part`).
    pub error: ConfigError,
}

impl core::fmt::Display for DesignError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if let Some(j) = self.joint {
            write!(f, "{j} ")?;
        }
        write!(f, "{:?}: {}", self.part, self.error)
    }
}

impl core::error::Error for DesignError {}

/// The static model the compensation uses for a LuGre set: its steady-state Stribeck curve plus
/// the viscous term, linear within ±[`STATIC_BAND`].
pub const fn static_model(p: &LugreParams) -> StaticFriction {
    StaticFriction::Stribeck {
        curve: p.curve,
        viscous: p.sigma2,
        band: STATIC_BAND,
    }
}

impl ArmDesign {
    /// The SPEC drive on the paper arm at 20 kHz (dividers 4 and 20), cascade structure, no
    /// compensation, holding the power-up position (a zero step), ω_ct = 2π 5 Hz, PLL 1000 rad/s.
    pub fn spec_default() -> Self {
        use nalgebra::Vector2;
        Self {
            tick_period: 50e-6,
            velocity_divider: 4,
            position_divider: 20,
            joints: [JointDesign::SPEC_DEFAULT; 2],
            arm: Arm::paper(),
            structure: Structure::Cascade,
            computed_torque_bandwidth: core::f32::consts::TAU * 5.0,
            compensation: Compensation::None,
            pll_bandwidth: 1000.0,
            origin: [0.0; 2],
            reference: ReferenceConfig::Step(crate::trajectory::Step {
                from: Vector2::zeros(),
                to: Vector2::zeros(),
                at: 0.0,
            }),
        }
    }

    /// The arm model the stack uses: the links plus each joint's `N² Jm` on `D_jj`.
    pub fn arm_with_rotors(&self) -> Result<Arm<f32>, ConfigError> {
        let [j0, j1] = &self.joints;
        self.arm
            .with_reflected_inertia([j0.motor.reflected_inertia(), j1.motor.reflected_inertia()])
    }

    /// Inertia each joint's velocity loop is designed for, kg m²: the largest `D_jj` over
    /// `q2` with the rotors, shoulder `p1 + 2|p2|`, elbow `p4`.
    pub fn joint_inertia(&self) -> Result<[f32; 2], ConfigError> {
        let [p1, p2, _, p4] = self.arm_with_rotors()?.coefficients();
        Ok([p1 + 2.0 * crate::math::abs(p2), p4])
    }

    /// Validate the design and derive the stack's configuration (the table in the module
    /// docs). A configuration this returns is accepted by
    /// [`ArmServo::new`](crate::servo::ArmServo::new).
    pub fn config(&self) -> Result<ArmServoConfig, DesignError> {
        let top = |part: Part| {
            move |error: ConfigError| DesignError {
                joint: None,
                part,
                error,
            }
        };
        let h = check::positive(self.tick_period, "tick_period").map_err(top(Part::TickPeriod))?;
        let nv = check::nonzero(self.velocity_divider, "velocity_divider")
            .map_err(top(Part::VelocityDivider))?;
        let np = check::nonzero(self.position_divider, "position_divider")
            .map_err(top(Part::PositionDivider))?;
        for j in Joint::ALL {
            j.of(&self.joints)
                .validate()
                .map_err(|(part, error)| DesignError {
                    joint: Some(j),
                    part,
                    error,
                })?;
        }
        let arm = self.arm_with_rotors().map_err(top(Part::Arm))?;
        let inertia = self.joint_inertia().map_err(top(Part::Arm))?;
        let w = check::positive(self.computed_torque_bandwidth, "computed_torque_bandwidth")
            .map_err(top(Part::ComputedTorqueBandwidth))?;
        let hp = h * np as f32;
        if let Compensation::Lugre {
            observer_gain,
            adaptation,
        } = &self.compensation
        {
            check::non_negative(*observer_gain, "observer_gain")
                .map_err(top(Part::ObserverGain))?;
            if let Some(a) = adaptation {
                LevelAdaptation::new(a, hp).map_err(top(Part::Adaptation))?;
            }
        }
        check::finite(self.origin[0], "origin").map_err(top(Part::Origin))?;
        check::finite(self.origin[1], "origin").map_err(top(Part::Origin))?;
        Reference::new(&self.reference, &arm).map_err(top(Part::Reference))?;

        TrackingPll::new(&PllConfig {
            bandwidth: self.pll_bandwidth,
            sample_time: h,
        })
        .map_err(top(Part::PllBandwidth))?;
        // each joint's cascade, encoder and computed-torque friction term, validated
        let joint = |j: Joint| {
            let d = j.of(&self.joints);
            let at = |part: Part| {
                move |error: ConfigError| DesignError {
                    joint: Some(j),
                    part,
                    error,
                }
            };
            let drive = self.drive(d, *j.of(&inertia), h, nv, np, *j.of(&staggered(nv, np)));
            Cascade::new(&drive).map_err(at(Part::Drive))?;
            let encoder = self.encoder(d).map_err(at(Part::EncoderCounts))?;
            // no configuration silently loses counts: at the widest limit the spacing of f32
            // angles is at most one count, ulp(max |limit|) <= rad per count
            let (lo, hi) = d.position_limits;
            let widest = if crate::math::abs(lo) > crate::math::abs(hi) {
                lo
            } else {
                hi
            };
            check::require(ulp(widest) <= encoder.rad_per_count(), "position_limits")
                .map_err(at(Part::PositionLimits))?;
            let link = d
                .link_encoder
                .map(|l| {
                    let e = LinkEncoder::new(l.counts_per_rev)?;
                    check::require(ulp(widest) <= e.rad_per_count(), "position_limits")?;
                    Ok(l)
                })
                .transpose()
                .map_err(at(Part::LinkEncoder))?;
            Ok((drive, encoder, self.arm_friction(d), link))
        };
        let (d0, e0, f0, l0) = joint(Joint::Shoulder)?;
        let (d1, e1, f1, l1) = joint(Joint::Elbow)?;
        Ok(ArmServoConfig {
            drives: [d0, d1],
            encoders: [e0, e1],
            link_encoders: [l0, l1],
            origin: self.origin,
            arm,
            reference: self.reference,
            structure: self.structure,
            computed_torque_gains: ([w * w; 2], [2.0 * w; 2]),
            friction: [f0, f1],
            supervision: SupervisionConfig {
                tracking: Some([d0, d1].map(|d| d.faults.following_error)),
                momentum: Some(MomentumConfig {
                    gain: MOMENTUM_GAIN,
                    threshold: [&self.joints[0], &self.joints[1]].map(|d| {
                        MOTION_RESIDUAL_RATIO * d.motor.torque_for_current(d.current_limit)
                    }),
                    friction: [&self.joints[0], &self.joints[1]]
                        .map(|d| d.friction.as_ref().map(static_model)),
                }),
            },
            enable_at_power_up: true,
        })
    }

    /// [`ArmDesign::config`], then the stack built from it, with every axis enabled in the
    /// structure's mode (see [`ArmServo::new`]).
    pub fn servo(&self) -> Result<ArmServo, DesignError> {
        self.servo_at(0)
    }

    /// [`ArmDesign::servo`] with the stack's tick counter at `uptime` (ticks since power-up;
    /// see [`ArmServo::starting_at`]).
    pub fn servo_at(&self, uptime: u64) -> Result<ArmServo, DesignError> {
        ArmServo::starting_at(&self.config()?, uptime).map_err(|error| DesignError {
            joint: None,
            part: Part::Stack,
            error,
        })
    }

    /// Joint `d`'s cascade: bandwidth design, overrides, the cascade structure's compensation,
    /// the staggered `phases` of its loops ([`crate::schedule`]).
    fn drive(
        &self,
        d: &JointDesign,
        inertia: f32,
        h: f32,
        nv: u32,
        np: u32,
        phases: LoopPhases,
    ) -> CascadeConfig {
        let b = &d.bandwidth;
        let tuning = Tuning {
            current_bandwidth: b.current,
            velocity_bandwidth: b.velocity,
            position_bandwidth: b.position,
            joint_inertia: inertia,
            current_limit: d.current_limit,
            velocity_limit: d.velocity_limit(),
            voltage_limit: d.bus_voltage,
        };
        let mut cfg = CascadeConfig::tuned(&d.motor, &tuning, h, d.faults(h, inertia));
        if let Some(g) = d.gains.current {
            cfg.current_loop = PidConfig {
                setpoint_weight: g.setpoint_weight.unwrap_or(1.0),
                ..g.apply(cfg.current_loop, h)
            };
        }
        if let Some(g) = d.gains.velocity {
            cfg.velocity_loop = g.apply(cfg.velocity_loop, h);
        }
        if let Some(g) = d.gains.position {
            cfg.position_loop = g.apply(cfg.position_loop, h);
        }
        cfg.velocity_divider = nv;
        cfg.position_divider = np;
        cfg.phases = phases;
        cfg.thermal = d.thermal;
        cfg.filters = d.filters;
        cfg.current_filters = d.current_filters;
        cfg.disturbance_observer = d.disturbance_observer.map(|bandwidth| DobConfig {
            inertia,
            bandwidth,
            limit: d.motor.joint_torque_constant() * d.current_limit,
        });
        cfg.friction = match (self.structure, self.compensation, d.friction) {
            (Structure::Cascade, Compensation::Lugre { observer_gain, .. }, Some(p)) => {
                CompensationConfig::lugre(p, observer_gain)
            }
            (Structure::Cascade, Compensation::Static, Some(p)) => {
                CompensationConfig::static_model(static_model(&p))
            }
            _ => CompensationConfig::None,
        };
        cfg
    }

    /// Joint `d`'s term in the computed torque.
    fn arm_friction(&self, d: &JointDesign) -> ArmFriction {
        match (self.structure, self.compensation, d.friction) {
            (
                Structure::ComputedTorque,
                Compensation::Lugre {
                    observer_gain,
                    adaptation,
                },
                Some(p),
            ) => ArmFriction::Lugre {
                observer: ObserverConfig {
                    params: p,
                    gain: observer_gain,
                    scheme: Scheme::default(),
                },
                adaptation,
            },
            (Structure::ComputedTorque, Compensation::Static, Some(p)) => {
                ArmFriction::Static(static_model(&p))
            }
            _ => ArmFriction::None,
        }
    }

    /// Joint `d`'s encoder on the motor shaft, validated (the PLL is checked before, so what
    /// remains is the joint's resolution: counts times gear ratio).
    fn encoder(&self, d: &JointDesign) -> Result<EncoderConfig, ConfigError> {
        let cfg = EncoderConfig {
            counts_per_rev: d.encoder_counts,
            counter_bits: COUNTER_BITS,
            ratio: d.motor.gear_ratio,
            bandwidth: self.pll_bandwidth,
            sample_time: self.tick_period,
        };
        Encoder::new(&cfg)?;
        Ok(cfg)
    }
}
