//! A periodic phase as a 64-bit fixed-point fraction of a turn, exact at any integer tick.
//!
//! ```text
//! acc(k) = A0 + k · inc   (mod 2^64),   one unit = 2^-64 turn
//! inc    = round(2^64 · frac(h / P)),   A0 = round(2^64 · frac(φ0 / 2π))
//! ```
//!
//! for a phase `φ(t) = φ0 + 2π t / P` sampled at `t = k h` (period `P`, tick `h`, s). The
//! integer product wraps exactly once per turn, so the phase stays bounded however large `k`
//! grows, and `acc(k)` is exact for the `inc` chosen: its only error is that of `inc` itself,
//! `h / P` rounded to f64 and then to 2^-64 turn, at most `2^-65 + 2^-53 frac(h/P)` turn per
//! tick (for a 5 s circle at 20 kHz: 2.8e-20 turn per tick, 6e-10 turn after 10^6 s).
//! [`TurnPhase::radians`] hands f32 code the phase reduced to `[-π, π]`. The increment is
//! computed in f64 once, at construction; a tick costs a 64-bit multiply-add, an `i32 → f32`
//! conversion and one f32 multiply (no f64, no division).

use crate::error::{ConfigError, ErrorKind};

/// `2^64`.
const TWO_64: f64 = 18_446_744_073_709_551_616.0;
/// Radians per unit of the phase's upper 32 bits, `2π / 2^32`.
const RAD_PER_HIGH_UNIT: f32 = core::f32::consts::TAU / 4_294_967_296.0;

/// A phase advancing by a fixed fraction of a turn per tick, as a 64-bit fixed-point turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TurnPhase {
    /// `A0`, 2^-64 turn.
    start: u64,
    /// `inc`, 2^-64 turn per tick.
    increment: u64,
}

/// `round(2^64 · frac(x))` (0 for a fraction that rounds up to a whole turn).
fn fraction_units(x: f64) -> u64 {
    let f = x - libm::floor(x);
    let u = libm::round(f * TWO_64);
    if u >= TWO_64 { 0 } else { u as u64 }
}

impl TurnPhase {
    /// The phase that is `start` turns at tick 0 and advances `per_tick` turns each tick (any
    /// finite values: only their fractions matter, negative ones included). `NonFinite("start")`
    /// or `NonFinite("per_tick")` otherwise.
    ///
    /// ```
    /// use firmware_core::trajectory::TurnPhase;
    /// // a 5 s period sampled at 50 µs: 1e5 ticks per turn
    /// let p = TurnPhase::new(0.25, 50e-6 / 5.0).unwrap();
    /// assert!((p.radians(0) - core::f32::consts::FRAC_PI_2).abs() < 2e-7);
    /// // 10^6 turns (58 days) later, the same quarter turn
    /// assert!((p.radians(100_000 * 1_000_000) - core::f32::consts::FRAC_PI_2).abs() < 2e-7);
    /// ```
    pub fn new(start: f64, per_tick: f64) -> Result<Self, ConfigError> {
        if !start.is_finite() {
            return Err(ConfigError::new(ErrorKind::NonFinite, "start"));
        }
        if !per_tick.is_finite() {
            return Err(ConfigError::new(ErrorKind::NonFinite, "per_tick"));
        }
        Ok(Self {
            start: fraction_units(start),
            increment: fraction_units(per_tick),
        })
    }

    /// `acc(k) = A0 + k inc (mod 2^64)`: the phase at tick `k` in units of 2^-64 turn.
    #[inline]
    pub const fn at(&self, k: u64) -> u64 {
        self.start.wrapping_add(k.wrapping_mul(self.increment))
    }

    /// The phase at tick `k` in `[-π, π]` rad: the upper 32 bits of `acc(k)` as a signed
    /// fraction of a turn, `φ = 2π (acc >> 32) / 2^32`. Error at most 3.0e-7 rad (1.3 ulp of π):
    /// the `i32 → f32` rounding (64 units of 2^-32 turn, 9.4e-8 rad), the f32 value of 2π
    /// (relative 2.8e-8, 8.7e-8 rad at π), the product (half an ulp, 1.2e-7 rad) and the
    /// dropped lower word (1.5e-9 rad).
    #[inline]
    pub fn radians(&self, k: u64) -> f32 {
        // the upper word reinterpreted as signed: the turn's fraction in [-1/2, 1/2)
        let high = (self.at(k) >> 32) as u32 as i32;
        high as f32 * RAD_PER_HIGH_UNIT
    }

    /// Advance per tick, 2^-64 turn.
    pub const fn increment(&self) -> u64 {
        self.increment
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The phase against the exact rational phase `A0 + k inc` evaluated in u128 arithmetic
    /// (the definition), and against f64 `φ0 + 2π k h / P` where that is exact enough.
    #[test]
    fn the_phase_is_exact_at_any_tick() {
        let h = f64::from(50e-6f32);
        let p = TurnPhase::new(0.1, h / 5.0).unwrap();
        for k in [0u64, 1, 99_999, 1_728_000_044, 20_000_000_000, u64::MAX / 3] {
            let exact = (u128::from(p.start) + u128::from(k) * u128::from(p.increment)) as u64;
            assert_eq!(p.at(k), exact);
        }
        // inc = round(2^64 h / P): h / P = 9.999999747e-6 turn per tick
        let inc = p.increment() as f64 / TWO_64;
        assert!((inc - h / 5.0).abs() < 1e-19, "{inc}");
        // at k = 1e6 (10 turns) f64 is exact to 1e-15 turn: the f32 phase within the 3.0e-7 rad
        // of `radians`
        let k = 1_000_000u64;
        let turns = 0.1 + k as f64 * h / 5.0;
        let want = core::f64::consts::TAU * (turns - libm::round(turns));
        assert!((f64::from(p.radians(k)) - want).abs() < 3.0e-7);
    }

    #[test]
    fn negative_and_whole_turns_reduce_to_their_fraction() {
        let a = TurnPhase::new(-0.25, 0.0).unwrap();
        let b = TurnPhase::new(0.75, 0.0).unwrap();
        assert_eq!(a, b);
        assert_eq!(TurnPhase::new(3.0, 0.0).unwrap().at(0), 0);
        assert!((a.radians(7) + core::f32::consts::FRAC_PI_2).abs() < 1e-7);
        assert_eq!(TurnPhase::new(f64::NAN, 0.0).unwrap_err().field, "start");
        assert_eq!(
            TurnPhase::new(0.0, f64::INFINITY).unwrap_err().field,
            "per_tick"
        );
    }
}
