//! The cascade's configuration and the loop-shaping design of its gains
//! ([`CascadeConfig::tuned`]).

use crate::dob::DobConfig;
use crate::fault::FaultConfig;
use crate::filter::{FilterConfig, MAX_FILTERS};
use crate::motor::MotorParams;
use crate::pid::{AntiWindup, Gains, PidConfig};
use crate::schedule::LoopPhases;
use crate::thermal::ThermalConfig;

use crate::friction::compensation::CompensationConfig;

/// Cascade configuration. Validated by [`Cascade::new`](super::Cascade::new).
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
    /// The ticks within their periods at which the velocity and position loops run
    /// ([`crate::schedule`]; the tick count starts at the axis' construction), each below its
    /// divider. The schedule runs on in every state: after an enable the velocity loop's first
    /// update comes within `velocity_divider - 1` ticks and the position loop's within
    /// `position_divider - 1`; until then the current reference is the torque feedforward.
    pub phases: LoopPhases,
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
    /// The winding's thermal model, its current derating and over-temperature trip
    /// ([`crate::thermal`], updated at the position-loop rate); `None` for no thermal
    /// protection.
    #[cfg_attr(feature = "serde", serde(default))]
    pub thermal: Option<ThermalConfig>,
    /// Filters on the velocity loop's output, the current reference before its limit
    /// ([`crate::filter`], run in series at the velocity-loop rate, designed for its sample
    /// time `velocity_divider · tick_period`): e.g. a notch on a gearbox resonance. `None`
    /// slots pass; all `None` by default. Velocity and position modes only.
    #[cfg_attr(feature = "serde", serde(default))]
    pub filters: [Option<FilterConfig>; MAX_FILTERS],
    /// Filters on the current reference the current loop receives, in every mode that runs
    /// the loops (current mode included, so a computed-torque command is filtered too): run in
    /// series every tick, designed for `tick_period`, before the current limit; errors scoped
    /// `current_filters[k]`. All `None` by default.
    #[cfg_attr(feature = "serde", serde(default))]
    pub current_filters: [Option<FilterConfig>; MAX_FILTERS],
    /// A disturbance observer ([`crate::dob`], at the velocity-loop rate), its estimate
    /// added to the torque feedforward in velocity and position modes (beside, or instead
    /// of, the friction compensation) and to the current command in current mode (see
    /// [`super`]); `None` by default.
    #[cfg_attr(feature = "serde", serde(default))]
    pub disturbance_observer: Option<DobConfig>,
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
        let current_loop = Self::current_loop_design(
            motor.resistance,
            motor.inductance,
            t.current_bandwidth,
            t.voltage_limit,
        );
        let velocity_loop = tuned_pi(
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
            phases: LoopPhases::ALIGNED,
            motor: *motor,
            current_loop,
            velocity_loop,
            position_loop,
            duty_max: 0.95,
            velocity_estimator_bandwidth: core::f32::consts::TAU * 300.0,
            faults,
            friction: CompensationConfig::None,
            thermal: None,
            filters: [None; MAX_FILTERS],
            current_filters: [None; MAX_FILTERS],
            disturbance_observer: None,
        }
    }

    /// The current PI of [`CascadeConfig::tuned`] for an armature of resistance `R` (ohm) and
    /// inductance `L` (H) at crossover `ωc` (rad/s), output limited to `±voltage_limit` (V):
    /// `kp = L ωc`, `Ti = L/R` (so `ki = R ωc`), setpoint weight `b = 1 - R/(L ωc)`,
    /// back-calculation anti-windup with `Tt = Ti`. The one formula both the design and motor
    /// identification ([`crate::motor_id`]) derive the current loop with.
    ///
    /// ```
    /// use firmware_core::cascade::CascadeConfig;
    /// use firmware_core::pid::Gains;
    /// let c = CascadeConfig::current_loop_design(0.6, 1.4e-3, 6283.185, 48.0);
    /// let Gains::Ideal { kp, ti, .. } = c.gains else { panic!() };
    /// assert!((kp - 8.796_459).abs() < 1e-4); // 1.4e-3 H * 2π 1 kHz
    /// assert!((ti.unwrap() - 2.333_333e-3).abs() < 1e-8); // L/R
    /// assert!((c.setpoint_weight - (1.0 - 0.6 / 8.796_459)).abs() < 1e-6);
    /// ```
    pub fn current_loop_design(
        resistance: f32,
        inductance: f32,
        bandwidth: f32,
        voltage_limit: f32,
    ) -> PidConfig {
        let kp = inductance * bandwidth;
        PidConfig {
            setpoint_weight: 1.0 - resistance / kp,
            ..tuned_pi(kp, inductance / resistance, voltage_limit)
        }
    }

    /// The SPEC motor on a bare joint at 20 kHz with [`Tuning::spec_default`] and faults at
    /// 30 A trip, 16 A sustained for 1 s, 0.5 rad following error, 7.5 rad/s, 20..60 V and
    /// ±50 rad (inside the 64 rad below which f32 resolves one count of the SPEC encoder,
    /// 16384 counts per motor revolution behind N = 100:
    /// [`resolved_angle`](crate::estimate::resolved_angle)); quick stop at 50 rad/s^2 to 0.05 rad/s, braking chopped at 20 A, no residual
    /// monitors.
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
            quick_stop_deceleration: 50.0,
            standstill_speed: 0.05,
            brake_current: 20.0,
            armature_residual: None,
            current_tracking: None,
        };
        Self::tuned(&motor, &Tuning::spec_default(&motor), 50e-6, faults)
    }
}

/// A PI of [`CascadeConfig::tuned`]: gain `kp`, integral time `ti` (s), output within `±limit`,
/// back-calculation anti-windup with `Tt = Ti`.
fn tuned_pi(kp: f32, ti: f32, limit: f32) -> PidConfig {
    PidConfig {
        anti_windup: AntiWindup::BackCalculation { tracking_time: ti },
        ..PidConfig::new(
            Gains::Ideal {
                kp,
                ti: Some(ti),
                td: 0.0,
            },
            (-limit, limit),
        )
    }
}
