//! Discrete PID controller for servo loops (SPEC section 4).
//!
//! Continuous law, ideal (ISA) form, with setpoint weight `b` on the proportional term and the
//! derivative on the measurement `y` through a first-order filter `Tf = Td / N`:
//!
//! ```text
//! u = kp ( b r - y  +  1/Ti ∫ (r - y) dt  -  Td s / (1 + s Td/N) y )  +  u_ff
//! ```
//!
//! Parallel gains are `ki = kp / Ti`, `kd = kp Td`. Discretised with sample time `h` fixed at
//! construction (Åström & Hägglund, *Advanced PID Control*, ch. 13):
//!
//! ```text
//! P_k   = kp (b r_k - y_k)
//! D_k   = Tf/(Tf + h) D_{k-1}  -  kd/(Tf + h) (y_k - y_{k-1})     (backward Euler, stable for any Tf)
//! v_k   = P_k + I_k + D_k + u_ff,k ;   u_k = sat(v_k)
//! I_k+1 = sat_I( I_k + ki h e_k + h/Tt (u_k - v_k) )              (back-calculation, tracking time Tt)
//! ```
//!
//! With [`AntiWindup::Clamping`] the integrator instead holds (conditional integration) while the
//! output is saturated and the error would drive it further; the integrator limits `sat_I` apply
//! in every mode. [`PidCoefficients`] is the immutable validated configuration, [`PidState`] the
//! mutable state; one set of coefficients may drive several states.

use crate::error::{ConfigError, check};
use crate::math::clamp;

/// Controller gains, in either of the two common forms. Units: output per unit of error.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Gains {
    /// Ideal form `kp (1 + 1/(Ti s) + Td s)`: `ti` in s (`None` for no integral action),
    /// `td` in s (0 for no derivative action).
    Ideal {
        /// Proportional gain, `>= 0`.
        kp: f32,
        /// Integral time Ti in s, finite and `> 0`; `None` for no integral action.
        ti: Option<f32>,
        /// Derivative time Td in s, `>= 0`.
        td: f32,
    },
    /// Parallel form `kp + ki/s + kd s`.
    Parallel {
        /// Proportional gain, `>= 0`.
        kp: f32,
        /// Integral gain (per s), `>= 0`.
        ki: f32,
        /// Derivative gain (s), `>= 0`; needs `kp > 0` because the filter is `Tf = kd/(kp N)`.
        kd: f32,
    },
}

impl Gains {
    /// `(kp, ki, kd)`, parallel form, unvalidated.
    pub fn parallel(&self) -> (f32, f32, f32) {
        match *self {
            Self::Ideal { kp, ti, td } => (kp, ti.map_or(0.0, |ti| kp / ti), kp * td),
            Self::Parallel { kp, ki, kd } => (kp, ki, kd),
        }
    }
}

/// How the integrator is kept from winding up while the output saturates.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum AntiWindup {
    /// Integrate regardless (the integrator limits still apply).
    None,
    /// Conditional integration: hold the integrator while saturated and the error pushes the
    /// output further into the limit.
    Clamping,
    /// Back-calculation: feed `(u - v) / Tt` back into the integrator. `tracking_time` Tt in s,
    /// at least one sample time; Åström's rule of thumb is `Tt = sqrt(Ti Td)`, or `Tt = Ti`
    /// without derivative action.
    BackCalculation {
        /// Tracking time Tt in s.
        tracking_time: f32,
    },
}

/// PID configuration, as a user writes it. Validated by [`PidCoefficients::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PidConfig {
    /// Gains (ideal or parallel form).
    pub gains: Gains,
    /// Derivative filter ratio N (`Tf = Td / N`), in `[1, 1000]`; typical 5..20.
    pub derivative_filter: f32,
    /// Setpoint weight b on the proportional term, in `[0, 1]`.
    pub setpoint_weight: f32,
    /// Output limits `(min, max)`, in output units.
    pub output_limits: (f32, f32),
    /// Integrator limits `(min, max)`, in output units.
    pub integrator_limits: (f32, f32),
    /// Anti-windup scheme.
    pub anti_windup: AntiWindup,
}

impl PidConfig {
    /// A configuration with `N = 10`, `b = 1`, integrator limits equal to the output limits and
    /// conditional-integration anti-windup.
    pub const fn new(gains: Gains, output_limits: (f32, f32)) -> Self {
        Self {
            gains,
            derivative_filter: 10.0,
            setpoint_weight: 1.0,
            output_limits,
            integrator_limits: output_limits,
            anti_windup: AntiWindup::Clamping,
        }
    }
}

/// Validated, immutable discrete PID coefficients for one sample time.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PidCoefficients {
    kp: f32,
    /// `ki h`
    ki_h: f32,
    /// `Tf / (Tf + h)`
    ad: f32,
    /// `kd / (Tf + h)`
    bd: f32,
    b: f32,
    out: (f32, f32),
    int: (f32, f32),
    /// `h / Tt`, or 0 when back-calculation is off.
    kt: f32,
    clamping: bool,
    h: f32,
}

/// Mutable PID state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PidState {
    integral: f32,
    derivative: f32,
    y_prev: f32,
    primed: bool,
}

impl PidState {
    /// A reset state: zero integral, no derivative history.
    pub const fn new() -> Self {
        Self {
            integral: 0.0,
            derivative: 0.0,
            y_prev: 0.0,
            primed: false,
        }
    }

    /// Integrator value, in output units.
    pub const fn integral(&self) -> f32 {
        self.integral
    }

    /// Filtered derivative term of the last update, in output units.
    pub const fn derivative(&self) -> f32 {
        self.derivative
    }

    /// Clear the integrator and the derivative history (the next update has no derivative kick).
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}

impl PidCoefficients {
    /// Validate `cfg` and discretise it for sample time `h` (s).
    ///
    /// Rejects: non-finite values; `h <= 0`; negative gains; `Ti <= 0`; `kd > 0` with `kp = 0`;
    /// `N` outside `[1, 1000]`; `b` outside `[0, 1]`; inverted limits; integrator limits not
    /// containing 0; a tracking time shorter than `h`.
    pub fn new(cfg: &PidConfig, h: f32) -> Result<Self, ConfigError> {
        let h = check::positive(h, "sample_time")?;
        let (kp, ki, kd) = match cfg.gains {
            Gains::Ideal { kp, ti, td } => {
                let kp = check::non_negative(kp, "kp")?;
                let ki = match ti {
                    Some(ti) => kp / check::positive(ti, "ti")?,
                    None => 0.0,
                };
                let td = check::non_negative(td, "td")?;
                (kp, ki, kp * td)
            }
            Gains::Parallel { kp, ki, kd } => (
                check::non_negative(kp, "kp")?,
                check::non_negative(ki, "ki")?,
                check::non_negative(kd, "kd")?,
            ),
        };
        check::finite(ki, "ki")?;
        check::finite(kd, "kd")?;
        check::require(kd == 0.0 || kp > 0.0, "kd")?;
        let n = check::within(cfg.derivative_filter, 1.0, 1000.0, "derivative_filter")?;
        let b = check::within(cfg.setpoint_weight, 0.0, 1.0, "setpoint_weight")?;
        let out = check::range(cfg.output_limits, "output_limits")?;
        let int = check::range(cfg.integrator_limits, "integrator_limits")?;
        check::require(int.0 <= 0.0 && int.1 >= 0.0, "integrator_limits")?;
        let (kt, clamping) = match cfg.anti_windup {
            AntiWindup::None => (0.0, false),
            AntiWindup::Clamping => (0.0, true),
            AntiWindup::BackCalculation { tracking_time } => {
                let tt = check::positive(tracking_time, "tracking_time")?;
                check::require(tt >= h, "tracking_time")?;
                (h / tt, false)
            }
        };
        // Tf = Td / N = kd / (kp N); zero without derivative action.
        let tf = if kd > 0.0 { kd / (kp * n) } else { 0.0 };
        Ok(Self {
            kp,
            ki_h: ki * h,
            ad: tf / (tf + h),
            bd: kd / (tf + h),
            b,
            out,
            int,
            kt,
            clamping,
            h,
        })
    }

    /// Sample time h in s.
    pub const fn sample_time(&self) -> f32 {
        self.h
    }

    /// Output limits `(min, max)`.
    pub const fn output_limits(&self) -> (f32, f32) {
        self.out
    }

    /// One controller update with the configured output limits: setpoint `r`, measurement `y`,
    /// feedforward `ff` (all in consistent units); returns the saturated output `u_k`.
    ///
    /// ```
    /// use firmware_core::pid::{Gains, PidConfig, PidCoefficients, PidState};
    /// // PI, kp = 2, ki = 10 /s, h = 10 ms: u_0 = kp e = 2, then the integral adds ki h e = 0.1.
    /// let pid = PidCoefficients::new(
    ///     &PidConfig::new(Gains::Parallel { kp: 2.0, ki: 10.0, kd: 0.0 }, (-5.0, 5.0)), 0.01).unwrap();
    /// let mut s = PidState::new();
    /// assert!((pid.update(&mut s, 1.0, 0.0, 0.0) - 2.0).abs() < 1e-6);
    /// assert!((pid.update(&mut s, 1.0, 0.0, 0.0) - 2.1).abs() < 1e-6);
    /// ```
    #[inline]
    pub fn update(&self, state: &mut PidState, r: f32, y: f32, ff: f32) -> f32 {
        self.update_limited(state, r, y, ff, self.out)
    }

    /// As [`update`](Self::update), with the output further limited to `limits` (e.g. the
    /// voltage the bus can deliver this tick). The effective range is the intersection with the
    /// configured one; anti-windup acts on whichever limit is hit.
    pub fn update_limited(
        &self,
        state: &mut PidState,
        r: f32,
        y: f32,
        ff: f32,
        limits: (f32, f32),
    ) -> f32 {
        // plain comparisons (f32::max/min carry NaN handling: ~5 instructions each on an M4); a
        // NaN runtime limit leaves the configured one in force
        let lo = if limits.0 > self.out.0 {
            limits.0
        } else {
            self.out.0
        };
        let hi = if limits.1 < self.out.1 {
            limits.1
        } else {
            self.out.1
        };
        let e = r - y;
        let p = self.kp * (self.b * r - y);
        // a PI (bd = 0, hence ad = 0) keeps its derivative at exactly 0: skip its update
        let d = if self.bd != 0.0 {
            if !state.primed {
                state.y_prev = y;
                state.primed = true;
            }
            state.derivative = self.ad * state.derivative - self.bd * (y - state.y_prev);
            state.y_prev = y;
            state.derivative
        } else {
            0.0
        };
        let v = p + state.integral + d + ff;
        let u = clamp(v, lo, hi);
        let di = self.ki_h * e;
        let integral = if self.clamping {
            // hold while saturated and the increment drives further into the limit
            if (v > hi && di > 0.0) || (v < lo && di < 0.0) {
                state.integral
            } else {
                state.integral + di
            }
        } else {
            state.integral + di + self.kt * (u - v)
        };
        state.integral = clamp(integral, self.int.0, self.int.1);
        u
    }

    /// Bumpless transfer: set the state so that the next update with the same `r`, `y` and `ff`
    /// outputs `u` (e.g. the command the previous mode was applying). The integrator absorbs the
    /// difference, within its limits; the derivative restarts without a kick. A controller
    /// without integral action (`ki = 0`) only restarts its derivative.
    ///
    /// ```
    /// use firmware_core::pid::{Gains, PidConfig, PidCoefficients, PidState};
    /// let pid = PidCoefficients::new(
    ///     &PidConfig::new(Gains::Ideal { kp: 4.0, ti: Some(0.05), td: 0.01 }, (-10.0, 10.0)), 1e-3).unwrap();
    /// let mut s = PidState::new();
    /// pid.preload(&mut s, 0.3, 0.1, 0.0, 2.5);
    /// assert!((pid.update(&mut s, 0.3, 0.1, 0.0) - 2.5).abs() < 1e-6);
    /// ```
    pub fn preload(&self, state: &mut PidState, r: f32, y: f32, ff: f32, u: f32) {
        let p = self.kp * (self.b * r - y);
        // Without integral action there is no state to absorb the difference (a held bias
        // would be a permanent offset): the output then follows from r, y and ff alone.
        state.integral = if self.ki_h > 0.0 {
            clamp(u - p - ff, self.int.0, self.int.1)
        } else {
            0.0
        };
        state.derivative = 0.0;
        state.y_prev = y;
        state.primed = true;
    }
}
