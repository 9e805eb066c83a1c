//! Position and velocity estimation from a quantised incremental encoder.
//!
//! A timer counter of `counter_bits` bits wraps; [`Encoder`] sign-extends the difference of two
//! raw readings (`Δ = sext(raw_k - raw_{k-1})`, wrap-safe as long as the shaft moves less than
//! half the counter range per sample) and accumulates a 64-bit count.
//!
//! Differentiating a quantised angle gives a velocity that jumps by one count per sample
//! (`2π/(cpr h)`: 7.7 rad/s at 16384 counts/rev and 20 kHz). A tracking PLL (ODrive-style
//! second-order observer) estimates angle and speed instead:
//!
//! ```text
//! p⁻ = p + h v ;   e = θ_meas - p⁻ ;   p = p⁻ + 2 ω h e ;   v = v + ω² h e
//! ```
//!
//! whose continuous equivalent has the characteristic polynomial `s² + 2ω s + ω²`: critically
//! damped with bandwidth ω (rad/s), the one tuning parameter. It tracks a ramp with zero
//! steady-state error.

use crate::error::{ConfigError, check};
use crate::math::{f32_to_i64, i64_to_f32};

/// Tracking-PLL configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PllConfig {
    /// Bandwidth ω in rad/s, `> 0` and at most `0.5 / sample_time`.
    pub bandwidth: f32,
    /// Sample time h in s, `> 0`.
    pub sample_time: f32,
}

/// Tracking PLL on an angle in any unit (rad or counts); velocity in that unit per second.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TrackingPll {
    h: f32,
    /// `2 ω h`
    kp_h: f32,
    /// `ω² h`
    ki_h: f32,
    pos: f32,
    vel: f32,
    primed: bool,
}

impl TrackingPll {
    /// The largest bandwidth the PLL takes at sample time `h` (s): `ω h <= 0.5`, rad/s.
    ///
    /// ```
    /// assert_eq!(firmware_core::estimate::TrackingPll::max_bandwidth(50e-6), 10_000.0);
    /// ```
    pub fn max_bandwidth(h: f32) -> f32 {
        0.5 / h
    }

    /// Validate `cfg` and build a PLL whose first update snaps to the measurement.
    pub fn new(cfg: &PllConfig) -> Result<Self, ConfigError> {
        let h = check::positive(cfg.sample_time, "sample_time")?;
        let w = check::positive(cfg.bandwidth, "bandwidth")?;
        check::require(w * h <= 0.5, "bandwidth")?;
        Ok(Self {
            h,
            kp_h: 2.0 * w * h,
            ki_h: w * w * h,
            pos: 0.0,
            vel: 0.0,
            primed: false,
        })
    }

    /// One sample: advance the estimate and correct it towards `measured`. Returns the velocity.
    /// A non-finite measurement is ignored (the estimate coasts) and, should the state ever turn
    /// non-finite, the PLL restarts at the next finite measurement.
    ///
    /// ```
    /// use firmware_core::estimate::{PllConfig, TrackingPll};
    /// let mut pll = TrackingPll::new(&PllConfig { bandwidth: 200.0, sample_time: 1e-3 }).unwrap();
    /// // a ramp of 3 units/s: after 0.2 s (40 time constants) the estimate has locked
    /// for k in 0..200 { pll.update(3.0 * k as f32 * 1e-3); }
    /// assert!((pll.velocity() - 3.0).abs() < 1e-3);
    /// ```
    pub fn update(&mut self, measured: f32) -> f32 {
        if !measured.is_finite() {
            return self.vel;
        }
        if !(self.primed && self.pos.is_finite() && self.vel.is_finite()) {
            self.snap(measured);
            return self.vel;
        }
        let predicted = self.pos + self.h * self.vel;
        let e = measured - predicted;
        self.pos = predicted + self.kp_h * e;
        self.vel += self.ki_h * e;
        self.vel
    }

    /// Restart at `position` with zero velocity.
    pub fn snap(&mut self, position: f32) {
        self.pos = position;
        self.vel = 0.0;
        self.primed = true;
    }

    /// Forget the state; the next update snaps to its measurement.
    pub fn reset(&mut self) {
        self.primed = false;
        self.pos = 0.0;
        self.vel = 0.0;
    }

    /// Estimated angle.
    pub const fn position(&self) -> f32 {
        self.pos
    }

    /// Estimated velocity, angle unit per second.
    pub const fn velocity(&self) -> f32 {
        self.vel
    }

    /// Move the estimate's origin by `offset` (same unit), keeping the velocity.
    fn shift(&mut self, offset: f32) {
        self.pos -= offset;
    }
}

/// Incremental-encoder configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct EncoderConfig {
    /// Counts per revolution of the shaft the encoder sits on (quadrature edges), `>= 1`.
    pub counts_per_rev: u32,
    /// Width of the hardware counter in bits, `1..=32` (16 for a 16-bit timer).
    pub counter_bits: u32,
    /// Ratio shaft angle / output angle (the gear ratio N for an encoder on the motor shaft of a
    /// geared joint, 1 on the output), `> 0`.
    pub ratio: f32,
    /// PLL bandwidth in rad/s (see [`PllConfig`]).
    pub bandwidth: f32,
    /// Sample time in s.
    pub sample_time: f32,
}

impl EncoderConfig {
    /// Output radians per count as the decoder uses them, `2π / (cpr · ratio)` in f32.
    pub fn rad_per_count(&self) -> f32 {
        core::f32::consts::TAU / (self.counts_per_rev as f32 * self.ratio)
    }
}

/// The spacing of f32 values at `|x|`: `next_up(|x|) - |x|` (`ulp(1) = 2^-23`; infinite or NaN
/// for a non-finite `x` or `f32::MAX`).
///
/// ```
/// use firmware_core::estimate::ulp;
/// assert_eq!(ulp(1000.0), 6.103_515_6e-5); // 2^-14: 16 counts of 3.8e-6 rad
/// assert_eq!(ulp(-10.0), 9.536_743e-7); // 2^-20
/// ```
pub fn ulp(x: f32) -> f32 {
    let a = crate::math::abs(x);
    if !a.is_finite() {
        return f32::NAN;
    }
    f32::from_bits(a.to_bits() + 1) - a
}

/// The bound `B` (rad) below which f32 resolves an angle to `rad_per_count` (`> 0`) or
/// better: `ulp(θ) <= rad_per_count` exactly when `|θ| < B`, `B = 2^(floor(log2 rpc) + 24)`
/// (64 rad for 16384 counts per motor revolution behind a 100:1 gear, 3.83e-6 rad per count).
///
/// ```
/// use firmware_core::estimate::{resolved_angle, ulp};
/// let rpc = core::f32::consts::TAU / (16384.0 * 100.0);
/// assert_eq!(resolved_angle(rpc), 64.0);
/// assert!(ulp(63.999_996) <= rpc && ulp(64.0) > rpc);
/// ```
pub fn resolved_angle(rad_per_count: f32) -> f32 {
    // rpc = m 2^e with m in [0.5, 1): floor(log2 rpc) = e - 1
    let (_, e) = libm::frexpf(rad_per_count);
    libm::ldexpf(1.0, e + 23)
}

/// Output angle and speed from an [`Encoder`] update.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct EncoderEstimate {
    /// Quantised output angle of the accumulated count, `counts · rad_per_count`, rad (f32:
    /// one count or finer while `|position| <` [`resolved_angle`]; [`EncoderEstimate::counts`]
    /// is exact at any angle).
    pub position: f32,
    /// PLL-estimated output angle, rad (smooth, sub-count).
    pub position_estimate: f32,
    /// PLL-estimated output speed, rad/s.
    pub velocity: f32,
    /// Accumulated count since construction (multi-turn): the exact angle, `counts` times
    /// [`EncoderConfig::rad_per_count`] from the first reading.
    pub counts: i64,
}

/// Wrap-safe multi-turn encoder decoder with a tracking-PLL velocity estimator.
///
/// The PLL runs in counts relative to an integer base that follows it, so its `f32` state never
/// grows with the distance travelled.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Encoder {
    /// Output radians per count: `2π / (cpr · ratio)`.
    rad_per_count: f32,
    shift: u32,
    last_raw: u32,
    count: i64,
    base: i64,
    pll: TrackingPll,
    primed: bool,
}

impl Encoder {
    /// Validate `cfg` and build a decoder; the first update sets the zero of the count.
    pub fn new(cfg: &EncoderConfig) -> Result<Self, ConfigError> {
        check::nonzero(cfg.counts_per_rev, "counts_per_rev")?;
        check::require((1..=32).contains(&cfg.counter_bits), "counter_bits")?;
        check::positive(cfg.ratio, "ratio")?;
        let pll = TrackingPll::new(&PllConfig {
            bandwidth: cfg.bandwidth,
            sample_time: cfg.sample_time,
        })?;
        let rad_per_count = check::positive(cfg.rad_per_count(), "ratio")?;
        Ok(Self {
            rad_per_count,
            shift: 32 - cfg.counter_bits,
            last_raw: 0,
            count: 0,
            base: 0,
            pll,
            primed: false,
        })
    }

    /// Feed the raw hardware counter value (only its low `counter_bits` bits count).
    ///
    /// ```
    /// use firmware_core::estimate::{Encoder, EncoderConfig};
    /// let mut enc = Encoder::new(&EncoderConfig {
    ///     counts_per_rev: 4096, counter_bits: 16, ratio: 1.0, bandwidth: 500.0, sample_time: 1e-4,
    /// }).unwrap();
    /// enc.update(65_530);
    /// // the 16-bit counter wraps: 65530 -> 10 is +16 counts, not -65520
    /// let est = enc.update(10);
    /// assert_eq!(est.counts, 16);
    /// assert!((est.position - 16.0 * core::f32::consts::TAU / 4096.0).abs() < 1e-6);
    /// ```
    pub fn update(&mut self, raw: u32) -> EncoderEstimate {
        if self.primed {
            let d = (raw.wrapping_sub(self.last_raw).wrapping_shl(self.shift) as i32)
                .wrapping_shr(self.shift);
            self.count = self.count.wrapping_add(i64::from(d));
        } else {
            self.primed = true;
        }
        self.last_raw = raw;
        let rel = i64_to_f32(self.count.wrapping_sub(self.base));
        let vel = self.pll.update(rel);
        // keep the PLL near its origin: move whole counts into the integer base
        let whole = libm::floorf(self.pll.position());
        if whole != 0.0 && whole.is_finite() {
            self.base = self.base.wrapping_add(f32_to_i64(whole));
            self.pll.shift(whole);
        }
        EncoderEstimate {
            position: i64_to_f32(self.count) * self.rad_per_count,
            position_estimate: (i64_to_f32(self.base) + self.pll.position()) * self.rad_per_count,
            velocity: vel * self.rad_per_count,
            counts: self.count,
        }
    }
}

/// An absolute encoder on a joint's output, behind the gearbox (a link-side or secondary
/// encoder): its position word is the link angle in counts from the joint's zero, two's
/// complement in 32 bits, and the angle is
///
/// ```text
/// q_link = count · 2π / cpr   (rad; cpr counts per link revolution)
/// ```
///
/// with no gear ratio: the motor encoder's joint angle is `θ_m / N` ([`EncoderConfig::ratio`]),
/// this one reads the link itself, the gearbox's twist `θ_m / N - q_link` included. Being
/// absolute it needs no homing and no state: a drive with one closes its position loop on the
/// link from the first tick.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkEncoder {
    /// `2π / cpr`, rad per count.
    rad_per_count: f32,
}

impl LinkEncoder {
    /// Validate `counts_per_rev` (`>= 1`; `NonPositive("counts_per_rev")` otherwise).
    pub fn new(counts_per_rev: u32) -> Result<Self, ConfigError> {
        check::nonzero(counts_per_rev, "counts_per_rev")?;
        Ok(Self {
            rad_per_count: core::f32::consts::TAU / counts_per_rev as f32,
        })
    }

    /// Radians per count, `2π / cpr` in f32.
    pub const fn rad_per_count(&self) -> f32 {
        self.rad_per_count
    }

    /// The link angle of position word `raw`, rad.
    ///
    /// ```
    /// use firmware_core::estimate::LinkEncoder;
    /// let e = LinkEncoder::new(1 << 20).unwrap();
    /// assert_eq!(e.angle(1 << 18), core::f32::consts::FRAC_PI_2);
    /// // -1 count in two's complement
    /// assert!((e.angle(u32::MAX) + core::f32::consts::TAU / (1 << 20) as f32).abs() < 1e-12);
    /// ```
    pub fn angle(&self, raw: u32) -> f32 {
        i64_to_f32(i64::from(raw as i32)) * self.rad_per_count
    }
}
