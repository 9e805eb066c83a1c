//! Motor identification: the excitation sequence a drive runs on one joint, and the least
//! squares that turn its own measurements (encoder angle, speed estimate, ADC current, applied
//! voltage) into the motor's R, L, Ke, Kt, the joint's inertia and damping.
//!
//! The sequence, one state after the other, each a fixed number of ticks:
//!
//! ```text
//! Settle      position mode, hold the angle of the first tick                settle_time
//! Resistance  current mode, i_ref = i_hold ± ΔI alternating every             2 step_pairs step_time
//!             step_time, the first and the last step half length: voltage
//!             steps at (near) standstill, both directions
//! Motion      velocity mode, per speed v in `speeds`: 0 → +v at `acceleration`, hold run_time,
//!             +v → -v, hold run_time, -v → 0 (constant-speed runs, acceleration and
//!             deceleration; the net displacement is zero)
//! Done        position mode, hold the starting angle; the estimate is ready
//! ```
//!
//! (`g` is the model's gravity torque at the measured pose, passed in every tick, and the
//! feedforward of every position hold; `i_hold` the mean measured current over the second
//! half of Settle, what the position loop needed to hold the joint, gravity, payload and
//! ADC offset included, `g/(N Kt0)` only if that half had no tick).
//!
//! **The steps' swing.** With the first step half length, the speed swings symmetrically,
//! between `±a t_s/2` (`a = N Kt ΔI / J`, `t_s` = `step_time`) instead of between 0 and
//! `a t_s`, and the angle between `q0` and `q0 + a t_s²/4` (7.5e-5 rad on a 9.3 kg m² joint,
//! 0.7 mrad on a 1 kg m² one at 5 A and 10 ms) instead of creeping by `a t_s²/2` per pair;
//! the last half step brings the speed back to zero. A hold-current error `δi` adds
//! `N Kt δi t²/(2 J)` (Settle's current is off by what friction took in that hold, up to the
//! Coulomb level), so after each pair the hold current is trimmed by a PD on the pair's mean
//! angle and speed ([`MotorId::step`]; it leaves `N Kt δi / (J0 ω_h²)`, `ω_h = 0.2 / T_pair`).
//! Nothing else holds position in current mode, so the state ends the run in
//! [`MotorIdFault::Excursion`] (a position hold) once the angle leaves the origin by more than
//! [`MotorIdConfig::max_excursion`] or the speed exceeds [`MotorIdConfig::max_speed`].
//!
//! Everything is fitted in windows of `K` ticks from running sums, in
//! the integral form of the equations, so that no measurement is differentiated:
//!
//! * electrical, `u = R i + L di/dt + Ke N ω`, over a window of length `T = K h`:
//!   `ū = R ī + L Δi/T + Ke N Δq/T + c` (`ū` the mean applied voltage, `ī` the trapezoidal mean
//!   current, `Δi`, `Δq` the window's changes; `c = -R i_off` takes out the ADC offset
//!   `i_off`). The Resistance state fits `(R, L, k, c)`; the Motion state then fits
//!   `ū - R ī - L Δi/T = Ke N ω̄ + c'` for the back-EMF constant;
//! * mechanical, `J ω̇ = N Kt i - g(q) - Fc sgn ω - b ω` above `min_speed` (no reversal inside
//!   the window): `N (ī - i_off) = (J Δω/T + b ω̄ + Fc sgn ω + ḡ) / Kt`, linear in
//!   `(J/Kt, b/Kt, Fc/Kt, 1/Kt)`: the model gravity is the known torque that scales Kt.
//!   Windows that begin within `transient_time` of a corner of the speed profile are left
//!   out: in the speed loop's transient the speed estimate lags the speed, and `J Δω/T` with
//!   the lagged `Δω` is wrong by several N m on a 9 kg m² joint, more than the friction;
//! * friction, from the four constant-speed runs (`run_margin` off both ends: the speed has
//!   settled, and a level's two runs cover the same angles): per run the integral balance
//!   `ȳ = Kt/Kt0 mean(N Kt0 (ī - i_off) - g) + (Kt/Kt0 - 1) ḡ - J Δω/T = Fc sgn v + b v̄ + G(q)`
//!   with the fitted Kt and J (`G` what the gravity model misses), and per level the half
//!   difference of the `+v` and `-v` runs `(ȳ₊ - ȳ₋)/2 = Fc + b (v̄₊ - v̄₋)/2`, where gravity
//!   and its model's error cancel; the two levels give b and Fc.
//!
//! Each window adds one row `x` and target `y` to the normal equations `Σ x xᵀ θ = Σ x y`
//! (regressors scaled by the nominal motor so that every column is of order one in f32), solved
//! by Cholesky when a state ends. A tick is O(1): a few sums, a row update every `K` ticks, a
//! 4×4 solve at the two state changes.
//!
//! **Winding temperature.** R is fitted from the Resistance state alone (0.4 s by default,
//! which at the rated current heats a winding by a fraction of a kelvin), so it is the
//! resistance at the temperature of that moment; with a drive's winding estimate in the inputs
//! and [`MotorIdConfig::thermal`] set, it is also referred to the thermal model's reference
//! temperature, `R_ref = R / (1 + α (T̄ - T_ref))` (`T̄` the estimate's mean over the state).
//! The winding keeps heating in the speed runs that follow; there the back-EMF fit takes
//! each window's R from the estimate too, `R_ref (1 + α (T̂_w - T_ref))` (`T̂_w` the window's
//! mean), so that `ū - R ī` does not carry the rise `ΔR ī` into Ke.
//!
//! ```
//! use firmware_core::motor_id::{MotorId, MotorIdConfig, MotorIdInputs, Phase};
//! // an exact armature on a rotor turning slowly at a known speed w (joint side): i follows
//! // u - Ke N w through 1/(L s + R)
//! let cfg = MotorIdConfig { settle_time: 0.01, ..MotorIdConfig::spec_default(1.0) };
//! let id = MotorId::new(&cfg).unwrap();
//! let mut st = id.start();
//! let (r, l, h, ke_n) = (0.6f32, 1.4e-3f32, 50e-6f32, 5.6f32);
//! let a = (-h * r / l).exp();
//! let (mut i, mut u, mut q) = (0.0f32, 0.0f32, 0.0f32);
//! for k in 0..20_000 {
//!     if st.phase() != Phase::Settle && st.phase() != Phase::Resistance {
//!         break;
//!     }
//!     let w = 0.02 * (core::f32::consts::TAU * 2.0 * k as f32 * h).sin();
//!     i = a * i + (1.0 - a) * (u - ke_n * w) / r; // exact zero-order-hold step
//!     q += w * h;
//!     let x = MotorIdInputs { current: i, voltage: u, velocity: w, ..MotorIdInputs::at_rest(q) };
//!     let c = id.step(&mut st, &x);
//!     u = 20.0 * (c.setpoint.current - i) + r * c.setpoint.current; // a current PI's P part
//! }
//! assert_eq!(st.phase(), Phase::Motion);
//! let e = st.electrical().unwrap();
//! assert!((e.resistance - 0.6).abs() < 1e-3 * 0.6);
//! assert!((e.inductance - 1.4e-3).abs() < 1e-2 * 1.4e-3);
//! ```

use nalgebra::Vector2;

use crate::cascade::{CascadeConfig, Mode, Setpoint};
use crate::design::ArmDesign;
use crate::error::{ConfigError, check};
use crate::joint::Joint;
use crate::motor::MotorParams;
use crate::pid::PidConfig;

pub mod commissioning;

/// How the fitted R is referred to a reference temperature.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ResistanceReference {
    /// Temperature coefficient α, 1/K, in `[0, 0.01]`.
    pub alpha: f32,
    /// Reference temperature `T_ref`, °C, in `[-60, 150]`.
    pub reference_temperature: f32,
}

/// The identification's parameters (immutable; validated by [`MotorId::new`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MotorIdConfig {
    /// Control tick `h`, s, `> 0`.
    pub tick_period: f32,
    /// The motor's nominal parameters: the fallback hold current `g/(N Kt0)`, the trim's scale and the scales of the
    /// regressors (validated as [`MotorParams::validate`]).
    pub nominal: MotorParams,
    /// Nominal joint inertia `J0`, kg m^2, `> 0` (a regressor scale only).
    pub joint_inertia: f32,
    /// Current limit, A, `> 0`: every current reference is within `±current_limit`.
    pub current_limit: f32,
    /// Position hold before the excitation, s, `> 0`.
    pub settle_time: f32,
    /// Current step `ΔI` of the Resistance state, A, in `(0, current_limit]`.
    pub step_current: f32,
    /// Duration of each current step, s, `> 0`.
    pub step_time: f32,
    /// Number of `+ΔI, -ΔI` pairs, `>= 2`.
    pub step_pairs: u32,
    /// The constant speeds of the Motion state, rad/s, each `> min_speed`.
    pub speeds: [f32; 2],
    /// Acceleration of the speed ramps, rad/s^2, `> 0`.
    pub acceleration: f32,
    /// Time at each constant speed, s, `> 0`.
    pub run_time: f32,
    /// Speed below which a window is left out of the mechanical fit, rad/s, `> 0`.
    pub min_speed: f32,
    /// Time after each corner of the speed profile (a ramp's start and end) that the
    /// mechanical fit leaves out, s, in `[0, run_time / 4]`: the speed loop's transient, in
    /// which the speed estimate's lag makes `Δω` wrong.
    pub transient_time: f32,
    /// Time off each end of a constant-speed run that the friction estimate leaves out, s, in
    /// `[0, run_time / 4]`: what is left is the part of the run where the speed has settled,
    /// and a level's two runs cover the same angles.
    pub run_margin: f32,
    /// Ticks per electrical window, `>= 2`.
    pub electrical_window: u32,
    /// Ticks per mechanical window, `>= 2`.
    pub mechanical_window: u32,
    /// Refer R to a reference temperature with the drive's winding estimate; `None` reports
    /// R at the winding's temperature only.
    pub thermal: Option<ResistanceReference>,
    /// Largest angle away from the origin in the Resistance state, rad, `> 0`: beyond it the
    /// run ends in [`MotorIdFault::Excursion`].
    pub max_excursion: f32,
    /// Largest speed in the Resistance state, rad/s, `> 0`: beyond it the run ends in
    /// [`MotorIdFault::Excursion`].
    pub max_speed: f32,
}

impl MotorIdConfig {
    /// The SPEC motor on a joint of inertia `joint_inertia` (kg m^2) at 20 kHz: 20 A, hold
    /// 0.2 s, 20 pairs of ±5 A steps of 10 ms, runs at 0.3 and 0.8 rad/s for 0.5 s each with
    /// ramps at `0.25 N Kt I_max / J0` (at most 30 rad/s^2), windows of 1 ms (electrical)
    /// and 10 ms (mechanical), fit above 0.05 rad/s and 20 ms past each corner of the speed
    /// profile, friction from the runs' middle 0.3 s, no temperature reference; the steps'
    /// watch at [`MotorIdConfig::swing_limits`].
    pub fn spec_default(joint_inertia: f32) -> Self {
        let nominal = MotorParams::SPEC_DEFAULT;
        let cfg = Self {
            tick_period: 50e-6,
            nominal,
            joint_inertia,
            current_limit: 20.0,
            settle_time: 0.2,
            step_current: 5.0,
            step_time: 0.01,
            step_pairs: 20,
            speeds: [0.3, 0.8],
            acceleration: Self::ramp_acceleration(&nominal, 20.0, joint_inertia),
            run_time: 0.5,
            min_speed: 0.05,
            transient_time: 0.02,
            run_margin: 0.1,
            electrical_window: 20,
            mechanical_window: 200,
            thermal: None,
            max_excursion: 0.02,
            max_speed: 0.5,
        };
        let (max_excursion, max_speed) = cfg.swing_limits();
        Self {
            max_excursion,
            max_speed,
            ..cfg
        }
    }

    /// The speed ramps' acceleration for a joint of nominal inertia `joint_inertia` (kg m^2)
    /// driven by `nominal` within `±current_limit` (A): a quarter of the torque limit over the
    /// inertia, `a = 0.25 N Kt0 I_max / J0`, at most 30 rad/s^2 (rad/s^2; the speed loop keeps
    /// three quarters of its torque for the transient, friction and the gravity model's error).
    pub fn ramp_acceleration(nominal: &MotorParams, current_limit: f32, joint_inertia: f32) -> f32 {
        let a = 0.25 * nominal.joint_torque_constant() * current_limit / joint_inertia;
        if a < 30.0 { a } else { 30.0 }
    }

    /// The steps' nominal swing with margins, `(max_excursion, max_speed)` in rad and rad/s:
    /// with `a = N Kt0 step_current / joint_inertia` the steps swing the speed by `±a t_s/2`
    /// and the angle by `a t_s²/4` ([module docs](self)); the limits are
    /// `0.02 rad + 4 a t_s²/4` and `0.2 rad/s + 3 a t_s/2`, room for a hold-current error of
    /// a few % of `ΔI` over the state but not for a creep of its length.
    pub fn swing_limits(&self) -> (f32, f32) {
        let a = self.nominal.joint_torque_constant() * self.step_current / self.joint_inertia;
        let ts = self.step_time;
        (0.02 + a * ts * ts, 0.2 + 1.5 * a * ts)
    }

    /// The identification of `joint` on a drive of design `design` at the pose `pose` (rad),
    /// with the nominal motor `nominal` (the design's own, `design.joints[j].motor`, if
    /// `None`): the design's tick, the inertia scale `J0 = D_jj(pose) + N² Jm` (the links'
    /// model at the pose plus the nominal rotor), the design's current limit `I_max`, steps of
    /// `ΔI = I_max / 4`, ramps at `0.25 N Kt0 I_max / J0` (at most 30 rad/s²), R referred to
    /// the design's thermal model where it has one, the steps' watch at
    /// [`MotorIdConfig::swing_limits`] and [`MotorIdConfig::spec_default`] for the rest. Host
    /// and drive derive the configuration by this one function.
    ///
    /// `Err`: `NonFinite("pose")`; every other field is validated by [`MotorId::new`].
    ///
    /// ```
    /// use firmware_core::design::ArmDesign;
    /// use firmware_core::joint::Joint;
    /// use firmware_core::motor_id::{MotorId, MotorIdConfig};
    /// let d = ArmDesign::spec_default();
    /// let cfg = MotorIdConfig::for_design(&d, Joint::Elbow, None, d.origin).unwrap();
    /// assert_eq!((cfg.current_limit, cfg.step_current), (20.0, 5.0));
    /// assert!(MotorId::new(&cfg).is_ok());
    /// assert!(MotorIdConfig::for_design(&d, Joint::Elbow, None, [f32::NAN, 0.0]).is_err());
    /// ```
    pub fn for_design(
        design: &ArmDesign,
        joint: Joint,
        nominal: Option<MotorParams>,
        pose: [f32; 2],
    ) -> Result<Self, ConfigError> {
        check::finite(pose[0], "pose")?;
        check::finite(pose[1], "pose")?;
        let d = joint.of(&design.joints);
        let nominal = nominal.unwrap_or(d.motor);
        let m = design.arm.inertia(&Vector2::new(pose[0], pose[1]));
        let links = match joint {
            Joint::Shoulder => m.m11,
            Joint::Elbow => m.m22,
        };
        let inertia = links + nominal.reflected_inertia();
        let limit = d.current_limit;
        let cfg = Self {
            tick_period: design.tick_period,
            nominal,
            joint_inertia: inertia,
            current_limit: limit,
            step_current: 0.25 * limit,
            acceleration: Self::ramp_acceleration(&nominal, limit, inertia),
            thermal: d.thermal.map(|t| ResistanceReference {
                alpha: t.alpha,
                reference_temperature: t.reference_temperature,
            }),
            ..Self::spec_default(inertia)
        };
        let (max_excursion, max_speed) = cfg.swing_limits();
        Ok(Self {
            max_excursion,
            max_speed,
            ..cfg
        })
    }
}

/// The state the sequence is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Phase {
    /// Position hold before the excitation.
    Settle,
    /// Current steps at standstill.
    Resistance,
    /// Speed runs and ramps.
    Motion,
    /// Finished: the estimate is ready; holding the starting angle.
    Done,
    /// Stopped: holding the starting angle, no estimate.
    Failed(MotorIdFault),
}

impl Phase {
    /// The phase's code on a link: Settle 1, Resistance 2, Motion 3, Done 4, `Failed(f)`
    /// `16 + f.code()` (explicit: a code keeps its meaning when variants are added).
    ///
    /// ```
    /// use firmware_core::motor_id::{MotorIdFault, Phase};
    /// assert_eq!(Phase::Done.code(), 4);
    /// assert_eq!(Phase::Failed(MotorIdFault::Excursion).code(), 20);
    /// for c in 0..=255 {
    ///     assert!(Phase::from_code(c).is_none_or(|p| p.code() == c));
    /// }
    /// ```
    pub const fn code(self) -> u8 {
        match self {
            Self::Settle => 1,
            Self::Resistance => 2,
            Self::Motion => 3,
            Self::Done => 4,
            Self::Failed(f) => 16 + f as u8,
        }
    }

    /// The phase with `code`, `None` for a code this build does not know.
    pub const fn from_code(code: u8) -> Option<Self> {
        Some(match code {
            1 => Self::Settle,
            2 => Self::Resistance,
            3 => Self::Motion,
            4 => Self::Done,
            16 => Self::Failed(MotorIdFault::NonFiniteInput),
            17 => Self::Failed(MotorIdFault::Electrical),
            18 => Self::Failed(MotorIdFault::BackEmf),
            19 => Self::Failed(MotorIdFault::Mechanical),
            20 => Self::Failed(MotorIdFault::Excursion),
            _ => return None,
        })
    }
}

/// Why the sequence stopped without an estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
#[repr(u8)]
pub enum MotorIdFault {
    /// A measurement was NaN or infinite.
    NonFiniteInput = 0,
    /// The electrical fit was singular or gave a non-positive R or L.
    Electrical = 1,
    /// The back-EMF fit was singular or gave a non-positive Ke.
    BackEmf = 2,
    /// The mechanical fit was singular or gave a non-positive Kt or J, or a constant-speed
    /// run was empty.
    Mechanical = 3,
    /// In the Resistance state (current mode) the angle left the origin by more than
    /// [`MotorIdConfig::max_excursion`] or the speed exceeded [`MotorIdConfig::max_speed`].
    Excursion = 4,
}

/// One tick's measurements.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotorIdInputs {
    /// Joint angle (encoder), rad.
    pub position: f32,
    /// Joint speed (the drive's estimate), rad/s.
    pub velocity: f32,
    /// Armature current (ADC), A.
    pub current: f32,
    /// The armature voltage applied since the last tick, V (`d_{k-1} V_bus`).
    pub voltage: f32,
    /// The model's gravity torque at the measured pose, N m (0 without a load model).
    pub gravity: f32,
    /// The drive's winding-temperature estimate, °C, if it has one.
    pub temperature: Option<f32>,
}

impl MotorIdInputs {
    /// At rest at `position`: no speed, current, voltage, gravity or temperature.
    pub const fn at_rest(position: f32) -> Self {
        Self {
            position,
            velocity: 0.0,
            current: 0.0,
            voltage: 0.0,
            gravity: 0.0,
            temperature: None,
        }
    }
}

/// What the axis is to do this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotorIdCommand {
    /// The cascade's mode.
    pub mode: Mode,
    /// Its setpoint (current within `±current_limit`, speed within `±max(speeds)`).
    pub setpoint: Setpoint,
    /// The state after this tick.
    pub phase: Phase,
}

/// The Resistance state's fit.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ElectricalEstimate {
    /// Armature resistance at the winding's temperature during the steps, ohm.
    pub resistance: f32,
    /// Armature inductance, H.
    pub inductance: f32,
    /// The current sensor's offset, A (measured minus true).
    pub current_offset: f32,
    /// The drive's mean winding estimate over the steps, °C, if it gave one.
    pub temperature: Option<f32>,
    /// R referred to [`ResistanceReference::reference_temperature`], ohm, if configured and
    /// the temperature was given.
    pub reference_resistance: Option<f32>,
}

/// The whole estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MotorEstimate {
    /// The electrical part.
    pub electrical: ElectricalEstimate,
    /// Back-EMF constant Ke (motor side), V s/rad.
    pub back_emf_constant: f32,
    /// Torque constant Kt, N m/A.
    pub torque_constant: f32,
    /// Inertia at the joint (links and reflected rotor, the other joint held), kg m^2.
    pub joint_inertia: f32,
    /// Viscous damping at the joint, N m s/rad (from the constant-speed runs).
    pub damping: f32,
    /// Coulomb friction at the joint, N m (from the constant-speed runs).
    pub coulomb: f32,
}

impl MotorEstimate {
    /// The current PI for crossover `bandwidth` (rad/s) and `±voltage_limit` (V), by
    /// [`CascadeConfig::current_loop_design`] from the identified R and L.
    pub fn current_loop(&self, bandwidth: f32, voltage_limit: f32) -> PidConfig {
        CascadeConfig::current_loop_design(
            self.electrical.resistance,
            self.electrical.inductance,
            bandwidth,
            voltage_limit,
        )
    }
}

/// The rotor inertia behind gear ratio `n` from the identified joint inertia `joint_inertia`
/// and the link inertia `links` the drive's arm model gives at the pose, `D_jj(q)` (kg m^2):
/// the joint sees `J = D_jj(q) + N² Jm`, so
///
/// ```text
/// Jm = (J - D_jj(q)) / N²
/// ```
///
/// kg m^2, `Some` only where `J - D_jj` is clearly positive: more than 2 % of `J` (the
/// difference carries J's relative error times `J / (N² Jm)`, 25-fold on a joint whose links
/// are 96 % of its inertia, so a J a few % low makes it zero or negative); `None` otherwise, or
/// if the result is not finite (the caller keeps its nominal rotor).
///
/// ```
/// use firmware_core::motor_id::rotor_inertia;
/// // a 100:1 joint of 9.27 kg m^2, 8.90 of it the links: Jm = 0.37 / 1e4
/// assert!((rotor_inertia(9.27, 8.90, 100.0).unwrap() - 3.7e-5).abs() < 1e-9);
/// // a J 4 % low (8.90) leaves nothing for the rotor
/// assert_eq!(rotor_inertia(8.90, 8.90, 100.0), None);
/// ```
pub fn rotor_inertia(joint_inertia: f32, links: f32, gear_ratio: f32) -> Option<f32> {
    let d = joint_inertia - links;
    let jm = d / (gear_ratio * gear_ratio);
    (d > 0.02 * joint_inertia && jm.is_finite()).then_some(jm)
}

/// The motor-side viscous friction behind gear ratio `n` from the identified joint damping
/// `damping` (N m s/rad) and the viscous term `sigma2` of the drive's friction model at the
/// joint (N m s/rad, 0 without one): the joint sees `b = sigma2 + N² bm`, so
///
/// ```text
/// bm = max((b - sigma2) / N², 0)
/// ```
///
/// N m s/rad (a damping below the model's sigma2 leaves the motor none; a non-finite result
/// is 0).
///
/// ```
/// use firmware_core::motor_id::viscous_friction;
/// assert!((viscous_friction(0.5, 0.3, 100.0) - 2e-5).abs() < 1e-10);
/// assert_eq!(viscous_friction(0.29, 0.3, 100.0), 0.0);
/// ```
pub fn viscous_friction(damping: f32, sigma2: f32, gear_ratio: f32) -> f32 {
    let bm = (damping - sigma2) / (gear_ratio * gear_ratio);
    if bm > 0.0 && bm.is_finite() { bm } else { 0.0 }
}

/// Normal equations `A θ = b` of a least-squares fit with `P` parameters, in running sums.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LeastSquares<const P: usize> {
    a: [[f32; P]; P],
    b: [f32; P],
}

impl<const P: usize> LeastSquares<P> {
    const EMPTY: Self = Self {
        a: [[0.0; P]; P],
        b: [0.0; P],
    };

    /// Add row `x` with target `y` (the caller passes finite values).
    fn add(&mut self, x: &[f32; P], y: f32) {
        for (i, xi) in x.iter().enumerate() {
            for (aij, xj) in self.a[i].iter_mut().zip(x.iter()) {
                *aij += xi * xj;
            }
            self.b[i] += xi * y;
        }
    }

    /// θ by Cholesky; `None` when a pivot is not positive (relative to its diagonal) or a
    /// result is not finite.
    #[allow(clippy::needless_range_loop)] // the triangular loops read best by index
    fn solve(&self) -> Option<[f32; P]> {
        let mut l = [[0.0f32; P]; P];
        for i in 0..P {
            for j in 0..=i {
                let mut s = self.a[i][j];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                if i == j {
                    if s.is_nan() || s <= 1e-6 * self.a[i][i] {
                        return None;
                    }
                    l[i][i] = libm::sqrtf(s);
                } else {
                    l[i][j] = s / l[j][j];
                }
            }
        }
        let mut z = [0.0f32; P];
        for i in 0..P {
            let mut s = self.b[i];
            for k in 0..i {
                s -= l[i][k] * z[k];
            }
            z[i] = s / l[i][i];
        }
        let mut x = [0.0f32; P];
        for i in (0..P).rev() {
            let mut s = z[i];
            for k in i + 1..P {
                s -= l[k][i] * x[k];
            }
            x[i] = s / l[i][i];
        }
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

/// One window's running sums.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Window {
    ticks: u32,
    voltage: f32,
    current: f32,
    gravity: f32,
    start_current: f32,
    start_position: f32,
    start_velocity: f32,
    /// `None` until a tick's speed is seen; `Some(false)` after a tick below `min_speed` or a
    /// reversal.
    sign: Option<f32>,
    moving: bool,
}

/// A closed window, as the fits use it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Closed {
    /// Mean voltage, V.
    voltage: f32,
    /// Mean current, A.
    current: f32,
    /// Mean gravity, N m.
    gravity: f32,
    /// Current change over the window divided by its length, A/s.
    current_rate: f32,
    /// Mean speed `Δq/T`, rad/s.
    speed: f32,
    /// Speed change over its length, rad/s^2.
    acceleration: f32,
    /// Sign of the speed where every tick was above `min_speed` in one direction.
    sign: Option<f32>,
}

/// One constant-speed run's sums: the torque residual and gravity per tick, the run's first
/// and last angle, and the speed summed over its first and its last mechanical window.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    /// Ticks summed (after the first).
    ticks: u32,
    /// `Σ N Kt0 (ī - i_off) - g`, N m.
    residual: f32,
    /// `Σ g`, N m.
    gravity: f32,
    started: bool,
    start_position: f32,
    position: f32,
    /// `Σ ω` over the first window, rad/s, and its ticks.
    start_speed: f32,
    start_ticks: u32,
    /// `Σ ω` over the last window, rad/s, and its ticks.
    end_speed: f32,
    end_ticks: u32,
}

impl Run {
    const EMPTY: Self = Self {
        ticks: 0,
        residual: 0.0,
        gravity: 0.0,
        started: false,
        start_position: 0.0,
        position: 0.0,
        start_speed: 0.0,
        start_ticks: 0,
        end_speed: 0.0,
        end_ticks: 0,
    };

    /// Add the interval ending at `x` with residual `e` (N m); the first call only marks the
    /// start. `first`, `last`: the tick is in the run's first, last window.
    fn add(&mut self, x: &MotorIdInputs, e: f32, first: bool, last: bool) {
        if self.started {
            self.ticks = self.ticks.saturating_add(1);
            self.residual += e;
            self.gravity += x.gravity;
        } else {
            self.started = true;
            self.start_position = x.position;
        }
        self.position = x.position;
        if first {
            self.start_speed += x.velocity;
            self.start_ticks = self.start_ticks.saturating_add(1);
        }
        if last {
            self.end_speed += x.velocity;
            self.end_ticks = self.end_ticks.saturating_add(1);
        }
    }

    /// `(mean residual, mean gravity, Δω, mean speed Δq/T)` over the run at tick `h` (s):
    /// N m, N m, rad/s, rad/s; `None` if it is empty.
    fn means(&self, h: f32) -> Option<(f32, f32, f32, f32)> {
        if self.ticks == 0 || self.start_ticks == 0 || self.end_ticks == 0 {
            return None;
        }
        let n = self.ticks as f32;
        let dw =
            self.end_speed / self.end_ticks as f32 - self.start_speed / self.start_ticks as f32;
        let v = (self.position - self.start_position) / (n * h);
        Some((self.residual / n, self.gravity / n, dw, v))
    }
}

impl Window {
    const fn at(x: &MotorIdInputs) -> Self {
        Self {
            ticks: 0,
            voltage: 0.0,
            current: 0.0,
            gravity: 0.0,
            start_current: x.current,
            start_position: x.position,
            start_velocity: x.velocity,
            sign: None,
            moving: true,
        }
    }

    /// Add the interval ending at `x` (previous current `i0`); the closed window after `len`
    /// ticks (then restarted at `x`).
    fn add(&mut self, x: &MotorIdInputs, i0: f32, len: u32, h: f32, min: f32) -> Option<Closed> {
        self.ticks += 1;
        self.voltage += x.voltage;
        self.current += 0.5 * (i0 + x.current);
        self.gravity += x.gravity;
        let s = if x.velocity >= 0.0 { 1.0 } else { -1.0 };
        if x.velocity.abs() < min || self.sign.is_some_and(|p| p != s) {
            self.moving = false;
        }
        self.sign = Some(s);
        if self.ticks < len {
            return None;
        }
        let n = self.ticks as f32;
        let t = n * h;
        let c = Closed {
            voltage: self.voltage / n,
            current: self.current / n,
            gravity: self.gravity / n,
            current_rate: (x.current - self.start_current) / t,
            speed: (x.position - self.start_position) / t,
            acceleration: (x.velocity - self.start_velocity) / t,
            sign: if self.moving { self.sign } else { None },
        };
        *self = Self::at(x);
        Some(c)
    }
}

/// The validated identification: configuration and the tick counts derived from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorId {
    cfg: MotorIdConfig,
    settle_ticks: u32,
    step_ticks: u32,
    resistance_ticks: u32,
    /// Per speed: ramp ticks `v/(a h)` and the ticks of the whole level.
    ramp_ticks: [u32; 2],
    level_ticks: [u32; 2],
    run_ticks: u32,
    /// `transient_time` in ticks.
    guard_ticks: u32,
    /// `run_margin` in ticks.
    margin_ticks: u32,
}

/// Ticks in `t` seconds at tick `h`, rounded; `None` outside `[1, 2^24]` (the f32 profile is
/// exact up to there).
fn ticks(t: f32, h: f32) -> Option<u32> {
    let n = libm::roundf(t / h);
    (1.0..=16_777_216.0).contains(&n).then_some(n as u32)
}

impl MotorId {
    /// Validate `cfg` (every field as documented; the whole sequence within 2^24 ticks).
    pub fn new(cfg: &MotorIdConfig) -> Result<Self, ConfigError> {
        let h = check::positive(cfg.tick_period, "tick_period")?;
        cfg.nominal.validate().map_err(|e| e.within("nominal"))?;
        check::positive(cfg.joint_inertia, "joint_inertia")?;
        let limit = check::positive(cfg.current_limit, "current_limit")?;
        let step = check::positive(cfg.step_current, "step_current")?;
        check::require(step <= limit, "step_current")?;
        check::positive(cfg.acceleration, "acceleration")?;
        let min = check::positive(cfg.min_speed, "min_speed")?;
        for v in cfg.speeds {
            check::positive(v, "speeds")?;
            check::require(v > min, "speeds")?;
        }
        // b and Fc are separated by the two run speeds
        let [v0, v1] = cfg.speeds;
        check::require((v1 - v0).abs() >= 0.1 * v0.max(v1), "speeds")?;
        let n = |t: f32, name| {
            check::positive(t, name)?;
            ticks(t, h).ok_or(ConfigError::new(crate::ErrorKind::OutOfRange, name))
        };
        let settle_ticks = n(cfg.settle_time, "settle_time")?;
        let step_ticks = n(cfg.step_time, "step_time")?;
        let run_ticks = n(cfg.run_time, "run_time")?;
        check::within(
            cfg.transient_time,
            0.0,
            0.25 * cfg.run_time,
            "transient_time",
        )?;
        check::within(cfg.run_margin, 0.0, 0.25 * cfg.run_time, "run_margin")?;
        // each at most run_ticks / 4 + 1 <= 2^22 + 1: exact in u32
        let guard_ticks = libm::roundf(cfg.transient_time / h) as u32;
        let margin_ticks = libm::roundf(cfg.run_margin / h) as u32;
        check::require(
            cfg.step_pairs >= 2 && cfg.step_pairs <= 1 << 16,
            "step_pairs",
        )?;
        let resistance_ticks = step_ticks
            .checked_mul(2 * cfg.step_pairs)
            .filter(|&t| t <= 1 << 24)
            .ok_or(ConfigError::new(crate::ErrorKind::OutOfRange, "step_pairs"))?;
        check::require(
            (2..=1 << 16).contains(&cfg.electrical_window),
            "electrical_window",
        )?;
        check::require(
            (2..=1 << 16).contains(&cfg.mechanical_window),
            "mechanical_window",
        )?;
        check::positive(cfg.max_excursion, "max_excursion")?;
        check::positive(cfg.max_speed, "max_speed")?;
        if let Some(r) = cfg.thermal {
            check::within(r.alpha, 0.0, 0.01, "alpha").map_err(|e| e.within("thermal"))?;
            check::within(
                r.reference_temperature,
                -60.0,
                150.0,
                "reference_temperature",
            )
            .map_err(|e| e.within("thermal"))?;
        }
        let ramp = |v: f32| {
            ticks(v / cfg.acceleration, h).ok_or(ConfigError::new(
                crate::ErrorKind::OutOfRange,
                "acceleration",
            ))
        };
        let ramp_ticks = [ramp(cfg.speeds[0])?, ramp(cfg.speeds[1])?];
        let level =
            |r: u32| -> Option<u32> { r.checked_mul(4)?.checked_add(run_ticks.checked_mul(2)?) };
        let level_ticks = [level(ramp_ticks[0]), level(ramp_ticks[1])];
        let [Some(l0), Some(l1)] = level_ticks else {
            return Err(ConfigError::new(crate::ErrorKind::OutOfRange, "run_time"));
        };
        let total =
            u64::from(settle_ticks) + u64::from(resistance_ticks) + u64::from(l0) + u64::from(l1);
        check::require(total <= 1 << 24, "run_time")?;
        Ok(Self {
            cfg: *cfg,
            settle_ticks,
            step_ticks,
            resistance_ticks,
            ramp_ticks,
            level_ticks: [l0, l1],
            run_ticks,
            guard_ticks,
            margin_ticks,
        })
    }

    /// The configuration.
    pub const fn config(&self) -> &MotorIdConfig {
        &self.cfg
    }

    /// Ticks from the start to [`Phase::Done`].
    pub const fn total_ticks(&self) -> u32 {
        self.settle_ticks + self.resistance_ticks + self.level_ticks[0] + self.level_ticks[1]
    }

    /// A new run, in [`Phase::Settle`].
    pub const fn start(&self) -> MotorIdState {
        MotorIdState {
            phase: Phase::Settle,
            tick: 0,
            origin: None,
            last_current: 0.0,
            electrical_window: None,
            mechanical_window: None,
            electrical: LeastSquares::EMPTY,
            back_emf: LeastSquares::EMPTY,
            mechanical: LeastSquares::EMPTY,
            piece: 0,
            corner: 0,
            runs: [Run::EMPTY; 4],
            temperature_sum: 0.0,
            temperature_ticks: 0,
            window_temperature: 0.0,
            window_temperature_ticks: 0,
            hold_sum: 0.0,
            hold_ticks: 0,
            hold_current: 0.0,
            trim: 0.0,
            pair_sum: 0.0,
            pair_start: 0.0,
            fit: None,
            estimate: None,
        }
    }

    /// The velocity reference `tick` ticks into the Motion state, rad/s (0 past its end).
    ///
    /// Per level `v` with ramp `r = v/(a h)` ticks and run `n` ticks: `a h τ` up to `r`, `v`
    /// for `n`, `v - a h τ'` over `2r` (to `-v`), `-v` for `n`, `-v + a h τ''` over `r`.
    pub fn speed_reference(&self, tick: u32) -> f32 {
        let (mut t, mut k) = (tick, 0);
        if t >= self.level_ticks[0] {
            t -= self.level_ticks[0];
            k = 1;
            if t >= self.level_ticks[1] {
                return 0.0;
            }
        }
        let v = self.cfg.speeds[k];
        let r = self.ramp_ticks[k];
        let n = self.run_ticks;
        let dv = v / r as f32; // per tick
        if t < r {
            dv * t as f32
        } else if t < r + n {
            v
        } else if t < 3 * r + n {
            v - dv * (t - r - n) as f32
        } else if t < 3 * r + 2 * n {
            -v
        } else {
            let x = -v + dv * (t - 3 * r - 2 * n) as f32;
            if x > 0.0 { 0.0 } else { x }
        }
    }

    /// Where `tick` (ticks into the Motion state) is on the profile of
    /// [`MotorId::speed_reference`]: `(level, piece, ticks to the piece's end)`, pieces `0..=4`
    /// (ramp to `+v`, run at `+v`, ramp to `-v`, run at `-v`, ramp to 0); level 2 past the end.
    fn piece(&self, tick: u32) -> (u32, u32, u32) {
        let (mut t, mut k) = (tick, 0usize);
        if t >= self.level_ticks[0] {
            t -= self.level_ticks[0];
            k = 1;
            if t >= self.level_ticks[1] {
                return (2, 0, 0);
            }
        }
        let (r, n) = (self.ramp_ticks[k], self.run_ticks);
        // the level's corners; 4 r + 2 n fits u32 (validated)
        let ends = [r, r + n, 3 * r + n, 3 * r + 2 * n, 4 * r + 2 * n];
        let mut piece = 0;
        let mut end = ends[4];
        for (p, &e) in ends.iter().enumerate().rev() {
            if t < e {
                piece = p as u32;
                end = e;
            }
        }
        (k as u32, piece, end.saturating_sub(t))
    }

    /// Damping and Coulomb level from the four constant-speed runs, `(b, Fc)`, N m s/rad and
    /// N m, with the fitted `κ = Kt/Kt0` and `J` (kg m^2). Per run, with the residual
    /// `e = N Kt0 (ī - i_off) - g` summed over it, the torque balance in integral form over its
    /// length `T`:
    ///
    /// `ȳ = κ ē + (κ - 1) ḡ - J Δω/T = Fc sgn v + b v̄ + G(q)`
    ///
    /// (`G` what the gravity model misses at the pose; `Δω` between the mean speeds of the
    /// run's first and last mechanical windows, which averages the estimate's noise: once the
    /// speed has settled the term is a correction of a few mN m). A level's two runs cover the same
    /// angles at opposite speeds, so `G` cancels in their half difference:
    /// `D = (ȳ₊ - ȳ₋)/2 = Fc + b V`, `V = (v̄₊ - v̄₋)/2`, and the two levels give
    /// `b = (D₁ - D₀)/(V₁ - V₀)`, `Fc = D₀ - b V₀`. `None` if a run is empty or the result is
    /// not finite.
    fn friction(&self, runs: &[Run; 4], kappa: f32, j: f32) -> Option<(f32, f32)> {
        let h = self.cfg.tick_period;
        let mean = |r: &Run| -> Option<(f32, f32)> {
            let (e, g, dw, v) = r.means(h)?;
            let t = r.ticks as f32 * h;
            Some((kappa * e + (kappa - 1.0) * g - j * dw / t, v))
        };
        let [p0, m0, p1, m1] = runs;
        let level = |p: &Run, m: &Run| -> Option<(f32, f32)> {
            let ((yp, vp), (ym, vm)) = (mean(p)?, mean(m)?);
            Some((0.5 * (yp - ym), 0.5 * (vp - vm)))
        };
        let ((d0, w0), (d1, w1)) = (level(p0, m0)?, level(p1, m1)?);
        let b = (d1 - d0) / (w1 - w0);
        let fc = d0 - b * w0;
        (b.is_finite() && fc.is_finite()).then_some((b, fc))
    }

    /// The hold current's trim after a pair of steps, A: with `T` the pair's length (`pair`
    /// ticks), `q̄` its mean angle from the origin (`sum / pair`) and `v̄ = dq/T` its mean
    /// speed, a PD on the pair means,
    /// `δi = -J0 (ω_h² q̄ + 2 ω_h v̄) / (N Kt0)`, `ω_h = 0.2 / T` (10 rad/s at 20 ms pairs).
    /// The hold current from Settle is off by what friction took in that hold (up to the
    /// static level: 0.29 N m is 23 mrad over 0.4 s on a 1 kg m² joint); the trim leaves
    /// `δτ / (J0 ω_h²)` of it (2.9 mrad there). Piecewise constant over a pair, it is one more
    /// level of `ī` to the electrical fit.
    fn trim(&self, sum: f32, dq: f32, pair: u32) -> f32 {
        let t = pair as f32 * self.cfg.tick_period;
        let wh = 0.2 / t;
        let q = sum / pair as f32;
        let v = dq / t;
        let i = -self.cfg.joint_inertia * (wh * wh * q + 2.0 * wh * v)
            / self.cfg.nominal.joint_torque_constant();
        let lim = self.cfg.current_limit;
        crate::math::clamp(i, -lim, lim)
    }

    /// The armature resistance over the electrical window just closed in the Motion state,
    /// ohm: with a temperature reference and the drive's winding estimate, the fitted R carried
    /// to the window's mean estimate `T̂_w`, `R_ref (1 + α (T̂_w - T_ref))` (the winding keeps
    /// heating in the runs after R was fitted; with R held, `ū - R ī` would carry `ΔR ī` into
    /// the back-EMF fit); else, or if that is not a positive number, the fitted R.
    fn window_resistance(&self, fit: &ElectricalEstimate, st: &MotorIdState) -> f32 {
        if let (Some(t), Some(r_ref)) = (self.cfg.thermal, fit.reference_resistance)
            && st.window_temperature_ticks > 0
        {
            let tw = st.window_temperature / st.window_temperature_ticks as f32;
            let r = r_ref * (1.0 + t.alpha * (tw - t.reference_temperature));
            if r > 0.0 && r.is_finite() {
                return r;
            }
        }
        fit.resistance
    }

    fn hold_torque(&self, gravity: f32) -> f32 {
        let lim = self.cfg.nominal.joint_torque_constant() * self.cfg.current_limit;
        crate::math::clamp(gravity, -lim, lim)
    }

    /// One tick (O(1), no panic for any input): account `x`, advance the state, and say what
    /// the axis is to do. A non-finite measurement ends the run in [`Phase::Failed`].
    pub fn step(&self, st: &mut MotorIdState, x: &MotorIdInputs) -> MotorIdCommand {
        let finite = x.position.is_finite()
            && x.velocity.is_finite()
            && x.current.is_finite()
            && x.voltage.is_finite()
            && x.gravity.is_finite()
            && x.temperature.is_none_or(f32::is_finite);
        let running = matches!(st.phase, Phase::Settle | Phase::Resistance | Phase::Motion);
        if running && !finite {
            st.phase = Phase::Failed(MotorIdFault::NonFiniteInput);
        }
        if st.origin.is_none() && x.position.is_finite() {
            st.origin = Some(x.position);
        }
        if finite && running {
            self.account(st, x);
        }
        let g = if x.gravity.is_finite() {
            self.hold_torque(x.gravity)
        } else {
            0.0
        };
        // every hold with the gravity feedforward; no origin yet (no finite angle seen): no
        // angle to hold, the axis disabled
        let hold = match st.origin {
            Some(q0) => (
                Mode::Position,
                Setpoint {
                    position: q0,
                    torque: g,
                    ..Setpoint::default()
                },
            ),
            None => (Mode::Disabled, Setpoint::default()),
        };
        let (mode, setpoint) = match st.phase {
            Phase::Settle | Phase::Done | Phase::Failed(_) => hold,
            Phase::Resistance => {
                // the first step half length: + over [0, s/2), - over [s/2, 3s/2), ...;
                // step_ticks >= 1 (validated), checked_div keeps the divide-by-zero path out
                // of the link
                let t = st.tick.saturating_add(self.step_ticks / 2);
                let up = t
                    .checked_div(self.step_ticks)
                    .is_none_or(|n| n.is_multiple_of(2));
                let step = if up {
                    self.cfg.step_current
                } else {
                    -self.cfg.step_current
                };
                let i = st.hold_current + st.trim + step;
                let lim = self.cfg.current_limit;
                let current = crate::math::clamp(i, -lim, lim);
                (
                    Mode::Current,
                    Setpoint {
                        current,
                        ..Setpoint::default()
                    },
                )
            }
            Phase::Motion => (
                Mode::Velocity,
                Setpoint {
                    velocity: self.speed_reference(st.tick),
                    torque: g,
                    ..Setpoint::default()
                },
            ),
        };
        MotorIdCommand {
            mode,
            setpoint,
            phase: st.phase,
        }
    }

    /// Sums, window rows and state changes for a finite `x`.
    fn account(&self, st: &mut MotorIdState, x: &MotorIdInputs) {
        let h = self.cfg.tick_period;
        let m = &self.cfg.nominal;
        let r0 = m.resistance;
        let ke_n = m.back_emf_constant * m.gear_ratio;
        let nkt = m.joint_torque_constant();
        let i0 = st.last_current;
        st.last_current = x.current;
        st.tick = st.tick.saturating_add(1);
        match st.phase {
            Phase::Settle => {
                // the second half: the position loop has settled
                if st.tick > self.settle_ticks / 2 {
                    st.hold_sum += x.current;
                    st.hold_ticks = st.hold_ticks.saturating_add(1);
                }
                if st.tick >= self.settle_ticks {
                    let mean = st.hold_sum / st.hold_ticks as f32;
                    st.hold_current = if st.hold_ticks > 0 && mean.is_finite() {
                        mean
                    } else {
                        self.hold_torque(x.gravity) / nkt
                    };
                    st.phase = Phase::Resistance;
                    st.tick = 0;
                    st.pair_start = x.position;
                    st.electrical_window = Some(Window::at(x));
                }
            }
            Phase::Resistance => {
                let away = st.origin.map_or(0.0, |q0| x.position - q0);
                // (a NaN from an overflowing difference is not within either)
                if !(away.abs() <= self.cfg.max_excursion && x.velocity.abs() <= self.cfg.max_speed)
                {
                    st.phase = Phase::Failed(MotorIdFault::Excursion);
                    return;
                }
                st.pair_sum += away;
                let pair = self.step_ticks.saturating_mul(2);
                if st.tick.checked_rem(pair) == Some(0) {
                    st.trim = self.trim(st.pair_sum, x.position - st.pair_start, pair);
                    st.pair_sum = 0.0;
                    st.pair_start = x.position;
                }
                if let Some(t) = x.temperature {
                    st.temperature_sum += t;
                    st.temperature_ticks += 1;
                }
                let closed = st
                    .electrical_window
                    .as_mut()
                    .and_then(|w| w.add(x, i0, self.cfg.electrical_window, h, self.cfg.min_speed));
                if let Some(c) = closed {
                    // ū = R ī + L Δi/T + k ω̄ + c, columns in amperes
                    let row = [
                        c.current,
                        m.electrical_time_constant() * c.current_rate,
                        ke_n / r0 * c.speed,
                        1.0,
                    ];
                    st.electrical.add(&row, c.voltage);
                }
                if st.tick >= self.resistance_ticks {
                    self.finish_resistance(st);
                    st.tick = 0;
                    st.electrical_window = Some(Window::at(x));
                    st.mechanical_window = Some(Window::at(x));
                    st.piece = 0;
                    st.corner = 0;
                }
            }
            Phase::Motion => {
                let Some(fit) = st.fit else {
                    st.phase = Phase::Failed(MotorIdFault::Electrical);
                    return;
                };
                let min = self.cfg.min_speed;
                let (level, piece, left) = self.piece(st.tick);
                let at = 5 * level + piece;
                if at != st.piece {
                    st.piece = at;
                    st.corner = st.tick;
                }
                let since = st.tick.saturating_sub(st.corner);
                let closed = st
                    .electrical_window
                    .as_mut()
                    .and_then(|w| w.add(x, i0, self.cfg.electrical_window, h, min));
                if let Some(t) = x.temperature {
                    st.window_temperature += t;
                    st.window_temperature_ticks = st.window_temperature_ticks.saturating_add(1);
                }
                if let Some(c) = closed {
                    let r = self.window_resistance(&fit, st);
                    st.window_temperature = 0.0;
                    st.window_temperature_ticks = 0;
                    let y = c.voltage - r * c.current - fit.inductance * c.current_rate;
                    st.back_emf.add(&[ke_n / r0 * c.speed, 1.0], y);
                }
                let closed = st
                    .mechanical_window
                    .as_mut()
                    .and_then(|w| w.add(x, i0, self.cfg.mechanical_window, h, min));
                // the window began after the last corner's transient
                let settled = since >= self.guard_ticks.saturating_add(self.cfg.mechanical_window);
                if let Some(Closed {
                    sign: Some(s),
                    current,
                    gravity,
                    speed,
                    acceleration,
                    ..
                }) = closed.filter(|_| settled)
                {
                    // ī - i_off = (J Δω/T + b ω̄ + Fc sgn + ḡ) / (N Kt), columns in amperes
                    let j0 = self.cfg.joint_inertia;
                    let row = [j0 * acceleration / nkt, speed / nkt, s / nkt, gravity / nkt];
                    st.mechanical.add(&row, current - fit.current_offset);
                }
                // the runs at constant speed, run_margin off both ends:
                // e = N Kt0 (ī - i_off) - g per tick
                let inside = since >= self.margin_ticks && left > self.margin_ticks;
                if (piece == 1 || piece == 3) && inside {
                    let e = nkt * (0.5 * (i0 + x.current) - fit.current_offset) - x.gravity;
                    let k = (2 * level + piece / 2) as usize;
                    let w = self.cfg.mechanical_window;
                    let first = since < self.margin_ticks.saturating_add(w);
                    let last = left <= self.margin_ticks.saturating_add(w);
                    if let Some(r) = st.runs.get_mut(k) {
                        r.add(x, e, first, last);
                    }
                }
                let total = self.level_ticks[0] + self.level_ticks[1];
                if st.tick >= total {
                    self.finish_motion(st, fit);
                }
            }
            Phase::Done | Phase::Failed(_) => {}
        }
    }

    fn finish_resistance(&self, st: &mut MotorIdState) {
        let m = &self.cfg.nominal;
        // a rotor that did not turn leaves the back-EMF column at zero (its row and target
        // too): a unit pivot there gives k = 0 and leaves R, L and c as without the column
        let mut ls = st.electrical;
        if ls.a[2][2] == 0.0 {
            ls.a[2][2] = 1.0;
        }
        let Some([r, l_scaled, _, c]) = ls.solve() else {
            st.phase = Phase::Failed(MotorIdFault::Electrical);
            return;
        };
        let l = l_scaled * m.electrical_time_constant();
        if r.is_nan() || l.is_nan() || r <= 0.0 || l <= 0.0 {
            st.phase = Phase::Failed(MotorIdFault::Electrical);
            return;
        }
        let temperature =
            (st.temperature_ticks > 0).then(|| st.temperature_sum / st.temperature_ticks as f32);
        let reference_resistance = match (self.cfg.thermal, temperature) {
            (Some(t), Some(tw)) => {
                let k = 1.0 + t.alpha * (tw - t.reference_temperature);
                (k > 0.0).then(|| r / k)
            }
            _ => None,
        };
        st.fit = Some(ElectricalEstimate {
            resistance: r,
            inductance: l,
            current_offset: -c / r,
            temperature,
            reference_resistance,
        });
        st.phase = Phase::Motion;
    }

    fn finish_motion(&self, st: &mut MotorIdState, fit: ElectricalEstimate) {
        let m = &self.cfg.nominal;
        let Some([k_scaled, _]) = st.back_emf.solve() else {
            st.phase = Phase::Failed(MotorIdFault::BackEmf);
            return;
        };
        let ke = k_scaled * m.back_emf_constant / m.resistance;
        if ke.is_nan() || ke <= 0.0 {
            st.phase = Phase::Failed(MotorIdFault::BackEmf);
            return;
        }
        // b and Fc of this fit carry the acceleration's errors; the runs' are kept
        let Some([a, _, _, g]) = st.mechanical.solve() else {
            st.phase = Phase::Failed(MotorIdFault::Mechanical);
            return;
        };
        // target (N Kt0 / N Kt) x θ: θ = Kt0/Kt [J/J0, b, Fc, 1]
        let kt = m.torque_constant / g;
        let j = a / g * self.cfg.joint_inertia;
        if !(kt > 0.0 && j > 0.0 && kt.is_finite() && j.is_finite()) {
            st.phase = Phase::Failed(MotorIdFault::Mechanical);
            return;
        }
        let Some((b, fc)) = self.friction(&st.runs, 1.0 / g, j) else {
            st.phase = Phase::Failed(MotorIdFault::Mechanical);
            return;
        };
        st.estimate = Some(MotorEstimate {
            electrical: fit,
            back_emf_constant: ke,
            torque_constant: kt,
            joint_inertia: j,
            damping: b,
            coulomb: fc,
        });
        st.phase = Phase::Done;
    }
}

/// A run's mutable state (fixed size; [`MotorId::start`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorIdState {
    phase: Phase,
    tick: u32,
    origin: Option<f32>,
    last_current: f32,
    electrical_window: Option<Window>,
    mechanical_window: Option<Window>,
    electrical: LeastSquares<4>,
    back_emf: LeastSquares<2>,
    mechanical: LeastSquares<4>,
    /// The profile piece of the last tick, `5 level + piece` ([`MotorId::piece`]).
    piece: u32,
    /// The tick of the profile's last corner.
    corner: u32,
    /// The constant-speed runs: `+v0, -v0, +v1, -v1`.
    runs: [Run; 4],
    temperature_sum: f32,
    temperature_ticks: u32,
    /// The drive's winding estimate summed over the Motion state's current electrical window,
    /// °C, and the ticks that gave one ([`MotorId::window_resistance`]).
    window_temperature: f32,
    window_temperature_ticks: u32,
    /// `Σ i` over the second half of Settle, A, and its ticks.
    hold_sum: f32,
    hold_ticks: u32,
    /// The Resistance state's hold current, A.
    hold_current: f32,
    /// The trim of the hold current, A, from the last pair (`MotorId::trim`).
    trim: f32,
    /// `Σ (q - q0)` over the current pair, rad, and the pair's first angle, rad.
    pair_sum: f32,
    pair_start: f32,
    fit: Option<ElectricalEstimate>,
    estimate: Option<MotorEstimate>,
}

impl MotorIdState {
    /// The state the run is in.
    pub const fn phase(&self) -> Phase {
        self.phase
    }

    /// The electrical fit, once the Resistance state is over.
    pub const fn electrical(&self) -> Option<ElectricalEstimate> {
        self.fit
    }

    /// The estimate, once [`Phase::Done`].
    pub const fn estimate(&self) -> Option<MotorEstimate> {
        self.estimate
    }

    /// The angle the run holds (its first finite position), rad.
    pub const fn origin(&self) -> Option<f32> {
        self.origin
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorKind;
    use proptest::prelude::*;

    /// The ramp rule `0.25 N Kt0 I_max / J0`, capped at 30 rad/s^2, is spec_default's.
    #[test]
    fn ramp_acceleration_is_a_quarter_of_the_torque_limit_over_the_inertia() {
        let m = MotorParams::SPEC_DEFAULT;
        // 0.25 * 5.6 N m/A * 20 A / 9.27 kg m^2 = 3.0205 rad/s^2
        let a = MotorIdConfig::ramp_acceleration(&m, 20.0, 9.27);
        assert!((a - 0.25 * 5.6 * 20.0 / 9.27).abs() < 1e-5, "{a}");
        assert_eq!(MotorIdConfig::spec_default(9.27).acceleration, a);
        // 28 rad/s^2 at 1 kg m^2 stays; 0.1 kg m^2 (280) is capped
        assert!((MotorIdConfig::ramp_acceleration(&m, 20.0, 1.0) - 28.0).abs() < 1e-4);
        assert_eq!(MotorIdConfig::ramp_acceleration(&m, 20.0, 0.1), 30.0);
    }

    /// `(J - D_jj)/N²` and `max((b - sigma2)/N², 0)` against hand values, and the 2 % margin:
    /// a J - D_jj of 2 % of J or less, or a non-finite result, is no rotor inertia.
    #[test]
    fn rotor_inertia_and_viscous_friction_from_the_joint() {
        let jm = rotor_inertia(0.986, 0.62, 100.0).unwrap();
        assert!((jm - 3.66e-5).abs() < 1e-9, "{jm}");
        assert_eq!(rotor_inertia(1.0, 0.985, 100.0), None);
        assert!(rotor_inertia(1.0, 0.975, 100.0).is_some());
        assert_eq!(rotor_inertia(1.0, 1.1, 100.0), None);
        assert_eq!(rotor_inertia(1.0, 0.5, 0.0), None);
        assert_eq!(rotor_inertia(f32::NAN, 0.5, 100.0), None);
        let bm = viscous_friction(0.31, 0.3, 100.0);
        assert!((bm - 1e-6).abs() < 1e-9, "{bm}");
        assert_eq!(viscous_friction(0.2, 0.3, 100.0), 0.0);
        assert_eq!(viscous_friction(0.2, 0.0, 0.0), 0.0);
        assert_eq!(viscous_friction(f32::NAN, 0.0, 100.0), 0.0);
    }

    #[test]
    fn refused_fields_are_named() {
        let base = MotorIdConfig::spec_default(1.0);
        let field = |c: MotorIdConfig| MotorId::new(&c).unwrap_err();
        let e = field(MotorIdConfig {
            step_pairs: 1,
            ..base
        });
        assert_eq!((e.field, e.kind), ("step_pairs", ErrorKind::OutOfRange));
        let e = field(MotorIdConfig {
            min_speed: 0.5,
            ..base
        });
        assert_eq!(e.field, "speeds");
        let e = field(MotorIdConfig {
            tick_period: f32::NAN,
            ..base
        });
        assert_eq!((e.field, e.kind), ("tick_period", ErrorKind::NonFinite));
        let e = field(MotorIdConfig {
            step_current: 30.0,
            ..base
        });
        assert_eq!(e.field, "step_current");
        let e = field(MotorIdConfig {
            run_time: 1e4,
            ..base
        });
        assert_eq!((e.field, e.kind), ("run_time", ErrorKind::OutOfRange));
        let e = field(MotorIdConfig {
            speeds: [0.8, 0.78],
            ..base
        });
        assert_eq!((e.field, e.kind), ("speeds", ErrorKind::OutOfRange));
        let e = field(MotorIdConfig {
            transient_time: -1e-3,
            ..base
        });
        assert_eq!((e.field, e.kind), ("transient_time", ErrorKind::OutOfRange));
        let e = field(MotorIdConfig {
            run_margin: 0.2,
            ..base
        });
        assert_eq!((e.field, e.kind), ("run_margin", ErrorKind::OutOfRange));
        let e = field(MotorIdConfig {
            run_margin: f32::NAN,
            ..base
        });
        assert_eq!((e.field, e.kind), ("run_margin", ErrorKind::NonFinite));
        let e = field(MotorIdConfig {
            max_excursion: 0.0,
            ..base
        });
        assert_eq!(e.field, "max_excursion");
        let e = field(MotorIdConfig {
            max_speed: f32::NAN,
            ..base
        });
        assert_eq!((e.field, e.kind), ("max_speed", ErrorKind::NonFinite));
        let mut n = base;
        n.nominal.inductance = -1.0;
        assert_eq!(field(n).scope, Some("nominal"));
    }

    /// A joint that runs away in current mode ends the run in `Excursion`, holding the origin
    /// with the gravity feedforward.
    #[test]
    fn a_runaway_in_current_mode_ends_the_run() {
        let cfg = MotorIdConfig {
            settle_time: 1e-3,
            ..MotorIdConfig::spec_default(1.0)
        };
        let id = MotorId::new(&cfg).unwrap();
        let mut st = id.start();
        let mut c = id.step(&mut st, &MotorIdInputs::at_rest(0.1));
        let mut q = 0.1;
        for _ in 0..10_000 {
            if st.phase() == Phase::Resistance {
                q += 1e-5;
            }
            let x = MotorIdInputs {
                gravity: 3.0,
                ..MotorIdInputs::at_rest(q)
            };
            c = id.step(&mut st, &x);
            if matches!(st.phase(), Phase::Failed(_)) {
                break;
            }
        }
        assert_eq!(st.phase(), Phase::Failed(MotorIdFault::Excursion));
        assert!((q - 0.1 - cfg.max_excursion).abs() < 2e-5, "{q}");
        assert_eq!(c.mode, Mode::Position);
        assert_eq!((c.setpoint.position, c.setpoint.torque), (0.1, 3.0));
        // and a speed above max_speed
        let mut st = id.start();
        for _ in 0..100 {
            let x = MotorIdInputs {
                velocity: if st.phase() == Phase::Resistance {
                    2.0 * cfg.max_speed
                } else {
                    0.0
                },
                ..MotorIdInputs::at_rest(0.0)
            };
            id.step(&mut st, &x);
        }
        assert_eq!(st.phase(), Phase::Failed(MotorIdFault::Excursion));
    }

    /// Every hold carries the gravity feedforward; with no finite angle seen yet there is
    /// nothing to hold and the axis is disabled (not held at 0 rad).
    #[test]
    fn holds_carry_gravity_and_no_origin_disables() {
        let id = MotorId::new(&MotorIdConfig::spec_default(1.0)).unwrap();
        let mut st = id.start();
        let x = MotorIdInputs {
            gravity: 2.5,
            ..MotorIdInputs::at_rest(f32::NAN)
        };
        let c = id.step(&mut st, &x);
        assert_eq!(c.mode, Mode::Disabled);
        assert_eq!(st.origin(), None);
        assert_eq!(st.phase(), Phase::Failed(MotorIdFault::NonFiniteInput));
        let mut st = id.start();
        let c = id.step(
            &mut st,
            &MotorIdInputs {
                gravity: 2.5,
                ..MotorIdInputs::at_rest(0.3)
            },
        );
        assert_eq!(c.mode, Mode::Position);
        assert_eq!((c.setpoint.position, c.setpoint.torque), (0.3, 2.5));
        // a later non-finite measurement fails the run; that tick's gravity is finite, so the
        // hold feeds it forward
        let c = id.step(
            &mut st,
            &MotorIdInputs {
                gravity: -1.5,
                current: f32::INFINITY,
                ..MotorIdInputs::at_rest(0.3)
            },
        );
        assert_eq!(st.phase(), Phase::Failed(MotorIdFault::NonFiniteInput));
        assert_eq!((c.mode, c.setpoint.torque), (Mode::Position, -1.5));
    }

    /// The Resistance state holds at the current measured over the second half of Settle
    /// (here 1.7 A, gravity model 0), not at the model's `g/(N Kt0)`, and its first step is
    /// half length.
    #[test]
    fn the_hold_current_is_the_measured_one() {
        let cfg = MotorIdConfig {
            settle_time: 0.01,
            ..MotorIdConfig::spec_default(1.0)
        };
        let id = MotorId::new(&cfg).unwrap();
        let mut st = id.start();
        let x = MotorIdInputs {
            current: 1.7,
            ..MotorIdInputs::at_rest(0.0)
        };
        let mut refs = [0.0f32; 400];
        let mut k = 0;
        for _ in 0..1000 {
            let c = id.step(&mut st, &x);
            if c.mode == Mode::Current && k < refs.len() {
                refs[k] = c.setpoint.current;
                k += 1;
            }
        }
        assert_eq!(k, refs.len());
        // 200 ticks per step: 100 at +, then 200 at -, then +
        assert!(
            refs[..100].iter().all(|&i| (i - 6.7).abs() < 1e-5),
            "{}",
            refs[0]
        );
        assert!(refs[100..300].iter().all(|&i| (i + 3.3).abs() < 1e-5));
        assert!(refs[300..].iter().all(|&i| (i - 6.7).abs() < 1e-5));
    }

    proptest! {
        /// Any measurement, finite or not, at any point of a short sequence: no panic, every
        /// current reference within the limit, every speed within the largest run speed.
        #[test]
        fn no_input_leaves_the_limits(
            seed in prop::collection::vec((any::<f32>(), any::<f32>(), any::<f32>(), any::<f32>(), any::<f32>()), 1..400),
        ) {
            let cfg = MotorIdConfig {
                settle_time: 1e-3,
                step_time: 1e-3,
                step_pairs: 2,
                run_time: 1e-3,
                transient_time: 2e-4,
                run_margin: 2e-4,
                ..MotorIdConfig::spec_default(1.0)
            };
            let id = MotorId::new(&cfg).unwrap();
            let mut st = id.start();
            for (p, v, i, u, g) in seed {
                let c = id.step(&mut st, &MotorIdInputs { position: p, velocity: v, current: i, voltage: u, gravity: g, temperature: Some(u) });
                prop_assert!(c.setpoint.current.abs() <= cfg.current_limit);
                prop_assert!(c.setpoint.velocity.abs() <= 0.8);
                prop_assert!(c.setpoint.torque.is_finite() && c.setpoint.position.is_finite());
            }
        }
    }
}
