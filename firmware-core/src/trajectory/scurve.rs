//! Time-optimal jerk-limited motion of one axis (the S-curve), planned from any admissible
//! state to rest at a target, in O(1).
//!
//! The jerk is piecewise constant, `j ∈ {-J, 0, +J}`, over at most seven segments: a velocity
//! change from the start state `(v0, a0)` to a peak velocity `v_p` with zero acceleration
//! (jerk `s J`, a hold at `s A` if the change needs it, jerk `-s J`), a cruise at `v_p`, and
//! the velocity change from `(v_p, 0)` to rest. Each velocity change is the time-optimal one
//! of the double integrator `v'' = j` under `|a| <= A`, `|j| <= J`:
//!
//! ```text
//! s   = sign(v1 - v_stop),  v_stop = v0 + a0 |a0| / (2 J)  (where a ramp of a to 0 ends)
//! a_p = sqrt((2 J s (v1 - v0) + a0²) / 2),                 (triangle in a)
//!       else a_p = A with a hold t2 = (s (v1 - v0) - (2 A² - a0²) / (2 J)) / A  (trapezoid)
//! t1  = (a_p - s a0) / J,   t3 = a_p / J
//! ```
//!
//! The displacement `D(v_p)` of the two changes grows with `v_p`; the time-optimal profile has
//! the largest `|v_p| <= V` the distance allows: `v_p = ±V` with a cruise of
//! `(Δ - D(±V)) / (±V)` where `D(-V) <= Δ <= D(V)` fails, else the root of `D(v_p) = Δ` by
//! bisection (a fixed number of halvings: O(1)). A profile of a longer, given duration `T`
//! (to synchronise axes) takes the peak between the optimum's and 0 whose profile, with the
//! cruise its displacement needs, lasts `T_c(v_p) + (Δ - D(v_p)) / v_p = T`, where `T_c` is
//! the two changes' time.
//!
//! A state is *admissible* when the limits can hold from it: `|v| <= V`, `|a| <= A` and
//! `|v_stop| <= V`. Every state of a planned profile is admissible, so a re-plan from any
//! point of one (a target changed mid-motion) keeps every limit.
//!
//! ```
//! use firmware_core::trajectory::scurve::{Limits, MotionState, Profile};
//! let l = Limits::new(1.0f64, 2.0, 10.0).unwrap();
//! let p = Profile::plan(&MotionState::rest(0.0), 3.0, &l).unwrap();
//! // rest to rest over 3 rad: accelerate to V in V/A + A/J = 0.7 s, brake as long; the two
//! // cover V 0.7 = 0.7 rad, the cruise the other 2.3 rad in 2.3 s
//! assert!((p.duration() - (2.0 * 0.7 + 2.3)).abs() < 1e-9);
//! assert!((p.sample(1.5).velocity - 1.0).abs() < 1e-9);
//! assert_eq!(p.sample(5.0).position, 3.0);
//! ```

use crate::arm::{ArmScalar, lit, positive};
use crate::error::{ConfigError, ErrorKind};

/// Halvings of the peak-velocity bracket: `2 V / 2^48` is far below an f64 position's
/// resolution; in f32 the bracket stops shrinking after some 30 (the loop ends there).
const BISECTIONS: u32 = 48;

/// Peaks a synchronised profile tries between the optimum's and 0 where its first search
/// lands on a crossing that needs a negative cruise ([`Profile::plan_for_duration`]).
const GRID: u32 = 32;

/// The limits of one axis: `|v| <= velocity`, `|a| <= acceleration`, `|j| <= jerk` (rad/s,
/// rad/s², rad/s³ for a joint; m/s, m/s², m/s³ along a task-space path).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Limits<T> {
    /// Velocity limit V, `> 0`.
    pub velocity: T,
    /// Acceleration limit A, `> 0`.
    pub acceleration: T,
    /// Jerk limit J, `> 0`.
    pub jerk: T,
}

impl<T: ArmScalar> Limits<T> {
    /// Validated limits (each finite and `> 0`, named `velocity`, `acceleration`, `jerk`).
    pub fn new(velocity: T, acceleration: T, jerk: T) -> Result<Self, ConfigError> {
        Ok(Self {
            velocity: positive(velocity, "velocity")?,
            acceleration: positive(acceleration, "acceleration")?,
            jerk: positive(jerk, "jerk")?,
        })
    }

    /// These limits validated ([`Limits::new`]).
    pub fn validated(&self) -> Result<Self, ConfigError> {
        Self::new(self.velocity, self.acceleration, self.jerk)
    }
}

/// Position, velocity, acceleration of one axis (rad, rad/s, rad/s²; or m, m/s, m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MotionState<T> {
    /// Position.
    pub position: T,
    /// Velocity.
    pub velocity: T,
    /// Acceleration.
    pub acceleration: T,
}

impl<T: ArmScalar> MotionState<T> {
    /// At rest at `position`.
    pub fn rest(position: T) -> Self {
        Self {
            position,
            velocity: T::zero(),
            acceleration: T::zero(),
        }
    }

    /// The state `t` s later at constant jerk `j`:
    /// `p + v t + a t²/2 + j t³/6`, `v + a t + j t²/2`, `a + j t`.
    pub fn advance(&self, jerk: T, t: T) -> Self {
        let (half, sixth) = (lit::<T>(0.5), lit::<T>(1.0 / 6.0));
        let (p, v, a) = (self.position, self.velocity, self.acceleration);
        Self {
            position: p + t * (v + t * (half * a + sixth * jerk * t)),
            velocity: v + t * (a + half * jerk * t),
            acceleration: a + jerk * t,
        }
    }

    /// `v + a |a| / (2 J)`: the velocity at which bringing the acceleration to zero at full
    /// jerk ends.
    pub fn stop_velocity(&self, limits: &Limits<T>) -> T {
        let a = self.acceleration;
        self.velocity + a * a.abs() / (lit::<T>(2.0) * limits.jerk)
    }

    /// Whether every limit can hold from here: finite, `|v| <= V`, `|a| <= A`,
    /// `|v + a |a| / (2 J)| <= V` (each with a relative slack of `1e-5` for rounding).
    pub fn admissible(&self, limits: &Limits<T>) -> bool {
        let slack = lit::<T>(1.0 + 1e-5);
        let (v, a) = (limits.velocity * slack, limits.acceleration * slack);
        self.position.is_finite()
            && self.velocity.abs() <= v
            && self.acceleration.abs() <= a
            && self.stop_velocity(limits).abs() <= v
    }
}

/// Why a profile was not planned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum PlanError {
    /// The target (or a duration) is not finite.
    NonFinite,
    /// The start state is not admissible under the limits ([`MotionState::admissible`]).
    Inadmissible,
}

impl From<PlanError> for ConfigError {
    fn from(e: PlanError) -> Self {
        match e {
            PlanError::NonFinite => ConfigError::new(ErrorKind::NonFinite, "target"),
            PlanError::Inadmissible => ConfigError::new(ErrorKind::OutOfRange, "state"),
        }
    }
}

/// A piece of constant jerk.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct Segment<T> {
    jerk: T,
    duration: T,
}

/// The time-optimal velocity change `(v0, a0) -> (v1, 0)` (module docs).
fn velocity_change<T: ArmScalar>(v0: T, a0: T, v1: T, l: &Limits<T>) -> [Segment<T>; 3] {
    let (zero, two) = (T::zero(), lit::<T>(2.0));
    let (amax, jmax) = (l.acceleration, l.jerk);
    let v_stop = v0 + a0 * a0.abs() / (two * jmax);
    let s = if v1 >= v_stop { T::one() } else { -T::one() };
    let (a0s, dv) = (s * a0, s * (v1 - v0));
    let mut ap = ((two * jmax * dv + a0s * a0s) / two)
        .max(zero)
        .sqrt_portable();
    let mut hold = zero;
    if ap > amax {
        ap = amax;
        hold = ((dv - (two * amax * amax - a0s * a0s) / (two * jmax)) / amax).max(zero);
    }
    [
        Segment {
            jerk: s * jmax,
            duration: ((ap - a0s) / jmax).max(zero),
        },
        Segment {
            jerk: zero,
            duration: hold,
        },
        Segment {
            jerk: -s * jmax,
            duration: ap / jmax,
        },
    ]
}

/// The two velocity changes through `v_p` (no cruise), their displacement and time.
fn through<T: ArmScalar>(st: &MotionState<T>, vp: T, l: &Limits<T>) -> ([Segment<T>; 6], T, T) {
    let a = velocity_change(st.velocity, st.acceleration, vp, l);
    let b = velocity_change(vp, T::zero(), T::zero(), l);
    let segs = [a[0], a[1], a[2], b[0], b[1], b[2]];
    let (d, time) = displacement(st, &segs);
    (segs, d, time)
}

/// The displacement of `segs` from `st` and their time, integrated from position 0 (a
/// displacement, free of the start position's rounding at large `|p|`).
fn displacement<T: ArmScalar>(st: &MotionState<T>, segs: &[Segment<T>]) -> (T, T) {
    let (mut x, mut time) = (
        MotionState {
            position: T::zero(),
            ..*st
        },
        T::zero(),
    );
    for g in segs {
        x = x.advance(g.jerk, g.duration);
        time += g.duration;
    }
    (x.position, time)
}

/// A braking start's bump: jerk `σ J` for `τ` s from `st` (its acceleration towards 0, not
/// past it), then the quickest stop from there; its displacement and time.
fn bump<T: ArmScalar>(
    st: &MotionState<T>,
    sigma: T,
    tau: T,
    l: &Limits<T>,
) -> ([Segment<T>; 4], T) {
    let up = Segment {
        jerk: sigma * l.jerk,
        duration: tau,
    };
    let x = st.advance(up.jerk, tau);
    let [b0, b1, b2] = velocity_change(x.velocity, x.acceleration, T::zero(), l);
    let segs = [up, b0, b1, b2];
    (segs, displacement(st, &segs).0)
}

/// A planned motion: seven pieces of constant jerk from a start state to rest at a target.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Profile<T> {
    start: MotionState<T>,
    target: T,
    segments: [Segment<T>; 7],
    /// The cruise's velocity `v_p`: the state is set to `(v_p, 0)` at the cruise's start, so
    /// that the rounding of the first change (its acceleration ends near `1e-7 A` in f32, not
    /// 0) is not integrated over a long cruise. None for a braking start's profile
    /// ([`Profile::braking`]), whose acceleration is not zero there.
    peak: Option<T>,
    duration: T,
}

impl<T: ArmScalar> Profile<T> {
    /// At rest at `position` (duration 0).
    pub fn hold(position: T) -> Self {
        let zero = Segment {
            jerk: T::zero(),
            duration: T::zero(),
        };
        Self {
            start: MotionState::rest(position),
            target: position,
            segments: [zero; 7],
            peak: Some(T::zero()),
            duration: T::zero(),
        }
    }

    /// The time-optimal profile from `start` to rest at `target` under `limits` (module docs).
    ///
    /// Errors: [`PlanError::NonFinite`] for a non-finite target, [`PlanError::Inadmissible`]
    /// for a start state the limits cannot hold from.
    pub fn plan(start: &MotionState<T>, target: T, limits: &Limits<T>) -> Result<Self, PlanError> {
        Self::check(start, target, limits)?;
        let delta = target - start.position;
        let v = limits.velocity;
        let (segs, d_up, _) = through(start, v, limits);
        if d_up <= delta {
            return Ok(Self::with_cruise(
                start,
                target,
                segs,
                v,
                (delta - d_up) / v,
            ));
        }
        let (segs, d_down, _) = through(start, -v, limits);
        if d_down >= delta {
            return Ok(Self::with_cruise(
                start,
                target,
                segs,
                -v,
                (d_down - delta) / v,
            ));
        }
        // D(-V) < Δ < D(V): the peak velocity by bisection of D(v_p) - Δ. A peak between 0
        // and v_stop is a velocity the motion passes with its acceleration touching zero and
        // turning back (a dip, not a peak): such profiles are longer than one without the
        // touch, and D is not monotone over them. The search takes the peaks outside that
        // band, on whichever side reaches Δ. A Δ between the band's two ends, D(0) (the
        // quickest stop) and D(v_stop), is a braking start's: its acceleration rises towards
        // zero without reaching it and falls again ([`Profile::braking`]).
        let stop = start.stop_velocity(limits).max(-v).min(v);
        let (band_lo, band_hi) = (stop.min(T::zero()), stop.max(T::zero()));
        let (lo, hi) = if delta <= through(start, band_lo, limits).1 {
            (-v, band_lo)
        } else if delta >= through(start, band_hi, limits).1 {
            (band_hi, v)
        } else {
            return Ok(Self::braking(start, target, limits));
        };
        let vp = Self::peak_between(start, delta, limits, lo, hi);
        let (segs, _, _) = through(start, vp, limits);
        Ok(Self::with_cruise(start, target, segs, vp, T::zero()))
    }

    /// The root of `D(v_p) = Δ` in `[lo, hi]` (D growing there), by bisection.
    fn peak_between(start: &MotionState<T>, delta: T, limits: &Limits<T>, lo: T, hi: T) -> T {
        let (mut lo, mut hi) = (lo, hi);
        for _ in 0..BISECTIONS {
            let mid = lit::<T>(0.5) * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if through(start, mid, limits).1 < delta {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lit::<T>(0.5) * (lo + hi)
    }

    /// A braking start (`a0` against `v_stop`) to a target between the quickest stop's end
    /// `D(0)` and the end of the stop through `v_stop`, `D(v_stop)`: jerk `σ J`, `σ = sign
    /// v_stop`, for `τ` in `[0, |a0| / J]` (the acceleration rises towards zero, `v_stop`
    /// unchanged), then the quickest stop from there (`-σ J`, a hold at `-σ A` if it needs
    /// one, `σ J`). `D_b(0) = D(0)`, `D_b(|a0| / J) = D(v_stop)`, and braking later covers
    /// more ground: `σ D_b` grows with `τ`; its root `D_b(τ) = Δ` by bisection. No cruise,
    /// no zero of the acceleration before the end (Pontryagin: the jerk is `±J` off the
    /// limits, so the one switch inside `(a0, 0)` is the free parameter).
    fn braking(start: &MotionState<T>, target: T, limits: &Limits<T>) -> Self {
        let delta = target - start.position;
        let a0 = start.acceleration;
        let sigma = if start.stop_velocity(limits) >= T::zero() {
            T::one()
        } else {
            -T::one()
        };
        // only an acceleration against v_stop rises towards zero (with it, the band is empty)
        let tau_max = if sigma * a0 < T::zero() {
            a0.abs() / limits.jerk
        } else {
            T::zero()
        };
        let (mut lo, mut hi) = (T::zero(), tau_max);
        for _ in 0..BISECTIONS {
            let mid = lit::<T>(0.5) * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if sigma * bump(start, sigma, mid, limits).1 < sigma * delta {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (b, _) = bump(start, sigma, lit::<T>(0.5) * (lo + hi), limits);
        let none = Segment {
            jerk: T::zero(),
            duration: T::zero(),
        };
        Self::assemble(
            start,
            target,
            [b[0], none, none, none, b[1], b[2], b[3]],
            None,
        )
    }

    /// A profile from `start` to rest at `target` that lasts `duration` s, or the
    /// time-optimal one where that is longer (synchronised axes: each takes the slowest's
    /// time). Its peak velocity is the root of `T_c(v_p) + (Δ - D(v_p)) / v_p = T` between the
    /// optimum's and 0 (module docs).
    pub fn plan_for_duration(
        start: &MotionState<T>,
        target: T,
        limits: &Limits<T>,
        duration: T,
    ) -> Result<Self, PlanError> {
        if !duration.is_finite() {
            return Err(PlanError::NonFinite);
        }
        Ok(Self::plan(start, target, limits)?.stretched(limits, duration))
    }

    /// This time-optimal profile ([`Profile::plan`] under `limits`, the same) made to last
    /// `duration` s ([`Profile::plan_for_duration`], without planning the fastest again);
    /// itself for a duration not longer (or not finite).
    pub fn stretched(&self, limits: &Limits<T>, duration: T) -> Self {
        let fastest = *self;
        if duration <= fastest.duration || !duration.is_finite() {
            return fastest;
        }
        let (start, target) = (&fastest.start, fastest.target);
        let delta = target - start.position;
        // The profiles through a peak v_p between the optimum's and 0, each with the cruise
        // its displacement needs, last T(v_p) = T_c(v_p) + (Δ - D(v_p)) / v_p: T_min at the
        // optimum, growing without bound towards v_p = 0 (the cruise `(Δ - D) / v_p` is >= 0
        // there, D growing with v_p). Bisect for T(v_p) = T, keeping `fast` with T(fast) <= T.
        let v_opt = match fastest.peak {
            Some(v) => v,
            // a braking start's: no peak; the profiles through one in the band between
            // v_stop and 0 (each longer) start the search, and a duration between the two
            // gets the braking one, early
            None => {
                let stop = start.stop_velocity(limits);
                let (lo, hi) = (stop.min(T::zero()), stop.max(T::zero()));
                Self::peak_between(start, delta, limits, lo, hi)
            }
        };
        let late = |vp: T| {
            let (_, d, t) = through(start, vp, limits);
            t + (delta - d) / vp > duration
        };
        let (mut fast, mut slow) = (v_opt, T::zero());
        for _ in 0..BISECTIONS {
            let mid = lit::<T>(0.5) * (fast + slow);
            if mid == fast || mid == slow {
                break;
            }
            if late(mid) {
                slow = mid;
            } else {
                fast = mid;
            }
        }
        // the cruise fills the duration, `T - T_c(v_p)`; the displacement then misses Δ by
        // `v_p (T - T(v_p))`, the bisection's residual (`(Δ - D) / v_p` itself is
        // ill-conditioned for a peak near zero, as in a joint that waits for the other)
        let mut vp = fast;
        let ok = |vp: T| {
            let (_, d, t) = through(start, vp, limits);
            let tol = lit::<T>(1e-5) * duration;
            t <= duration + tol && (vp == T::zero() || (delta - d) / vp >= -tol)
        };
        if !ok(vp) {
            // The crossing found needs a negative cruise: T(v_p) crosses T more than once
            // where the peak lies between 0 and v_stop (see `plan`). The first crossing from
            // the optimum between valid peaks on a grid of GRID, then bisected; none: the
            // time-optimal profile, which arrives early rather than late.
            let mut a = v_opt;
            let mut found = None;
            for k in 1..GRID {
                let b = v_opt * (T::one() - lit::<T>(f64::from(k) / f64::from(GRID)));
                if ok(b) {
                    if late(b) {
                        found = Some((a, b));
                        break;
                    }
                    a = b;
                }
            }
            let Some((mut a, mut b)) = found else {
                return fastest;
            };
            for _ in 0..BISECTIONS {
                let mid = lit::<T>(0.5) * (a + b);
                if mid == a || mid == b {
                    break;
                }
                if late(mid) || !ok(mid) {
                    b = mid;
                } else {
                    a = mid;
                }
            }
            // the bracket may have closed on the loss of validity rather than on T
            let (_, d, t) = through(start, a, limits);
            if (t + (delta - d) / a - duration).abs() > lit::<T>(1e-6) * duration {
                return fastest;
            }
            vp = a;
        }
        let (segs, _, t) = through(start, vp, limits);
        Self::with_cruise(start, target, segs, vp, (duration - t).max(T::zero()))
    }

    fn check(start: &MotionState<T>, target: T, limits: &Limits<T>) -> Result<(), PlanError> {
        if !target.is_finite() {
            return Err(PlanError::NonFinite);
        }
        if !start.admissible(limits) {
            return Err(PlanError::Inadmissible);
        }
        Ok(())
    }

    fn with_cruise(
        start: &MotionState<T>,
        target: T,
        s: [Segment<T>; 6],
        peak: T,
        cruise: T,
    ) -> Self {
        let cruise = Segment {
            jerk: T::zero(),
            duration: cruise,
        };
        Self::assemble(
            start,
            target,
            [s[0], s[1], s[2], cruise, s[3], s[4], s[5]],
            Some(peak),
        )
    }

    fn assemble(
        start: &MotionState<T>,
        target: T,
        segments: [Segment<T>; 7],
        peak: Option<T>,
    ) -> Self {
        let duration = segments.iter().fold(T::zero(), |acc, g| acc + g.duration);
        Self {
            start: *start,
            target,
            segments,
            peak,
            duration,
        }
    }

    /// Duration, s.
    pub fn duration(&self) -> T {
        self.duration
    }

    /// The target it ends at rest at.
    pub fn target(&self) -> T {
        self.target
    }

    /// The start state.
    pub fn start(&self) -> MotionState<T> {
        self.start
    }

    /// The state `t` s after the start: the start before it, rest at the target from the
    /// duration on (the end is the target exactly). O(1): at most seven pieces.
    pub fn sample(&self, t: T) -> MotionState<T> {
        if t >= self.duration {
            return MotionState::rest(self.target);
        }
        let mut x = self.start;
        // before the start, and NaN, fall through to the start
        if t > T::zero() {
            let mut left = t;
            for (i, g) in self.segments.iter().enumerate() {
                if left <= g.duration {
                    return x.advance(g.jerk, left);
                }
                x = x.advance(g.jerk, g.duration);
                if let Some(peak) = self.peak {
                    if i == 2 {
                        // the first change ends at (v_p, 0) exactly
                        x.velocity = peak;
                        x.acceleration = T::zero();
                    } else if i == 3 {
                        x.acceleration = T::zero();
                    }
                }
                left -= g.duration;
            }
            x = MotionState::rest(self.target);
        }
        x
    }

    /// The jerk `t` s after the start (0 outside the motion).
    pub fn jerk(&self, t: T) -> T {
        let mut left = t;
        if t >= T::zero() && t < self.duration {
            for g in &self.segments {
                if left < g.duration {
                    return g.jerk;
                }
                left -= g.duration;
            }
        }
        T::zero()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_inadmissible_state_is_refused() {
        let l = Limits::new(1.0f64, 2.0, 10.0).unwrap();
        // v 0.9 with a 2: a ramp of a to zero ends at 0.9 + 4/20 = 1.1 > V
        let st = MotionState {
            position: 0.0,
            velocity: 0.9,
            acceleration: 2.0,
        };
        assert_eq!(Profile::plan(&st, 1.0, &l), Err(PlanError::Inadmissible));
        assert_eq!(
            Profile::plan(&MotionState::rest(0.0), f64::NAN, &l),
            Err(PlanError::NonFinite)
        );
    }

    #[test]
    fn a_longer_duration_is_met_exactly() {
        let l = Limits::new(1.0f64, 2.0, 10.0).unwrap();
        let st = MotionState {
            position: 0.0,
            velocity: 0.4,
            acceleration: -0.5,
        };
        let fastest = Profile::plan(&st, 1.0, &l).unwrap().duration();
        for stretch in [1.0, 1.3, 2.0, 5.0] {
            let p = Profile::plan_for_duration(&st, 1.0, &l, stretch * fastest).unwrap();
            assert!(
                (p.duration() / (stretch * fastest) - 1.0).abs() < 1e-6,
                "{stretch}"
            );
            let end = p.sample(p.duration() * (1.0 - 1e-12));
            assert!((end.position - 1.0).abs() < 1e-6);
        }
    }
}
