//! Reference trajectories, each evaluated at any time in O(1) and validated at construction.
//!
//! * [`Circle`]: a task-space circle with a smooth ramp-in from rest, mapped to joint space
//!   through inverse kinematics: `q_d = IK(p)`, `qd_d = J^-1 pdot`,
//!   `qdd_d = J^-1 (pddot - Jdot qd_d)`.
//! * [`MinimumJerk`]: joint-space point-to-point, `q(τ) = q0 + Δ (10 τ^3 - 15 τ^4 + 6 τ^5)`.
//! * [`Step`]: a joint-space step at a given time.
//! * [`Points`](points::Points): timed targets, each followed with the time-optimal
//!   jerk-limited profile ([`scurve`]) from the state the arm is in when it becomes active;
//!   in joint space (synchronised or not) or as task-space straight lines. The same planner
//!   runs a target that changes at any tick in [`online`].
//!
//! [`Reference`] samples any of them at a time `t` (s). A drive samples [`TickReference`]
//! instead, at the integer count of ticks since the reference started, so that nothing it
//! converts to f32 grows with the time in motion (a circle's phase is a [`TurnPhase`]).

pub mod online;
mod phase;
pub mod points;
pub mod scurve;

use nalgebra::Vector2;

use crate::arm::computed_torque::JointReference;
use crate::arm::kinematics::Elbow;
use crate::arm::{Arm, ArmScalar, lit, non_negative, positive};
use crate::error::{ConfigError, ErrorKind, check};
pub use phase::TurnPhase;
use points::{MAX_POINTS, PointSpace, Points, PointsConfig, Waypoint};
use scurve::Limits;

/// A task-space reference: position, velocity, acceleration (m, m/s, m/s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TaskReference<T: nalgebra::Scalar> {
    /// p_d.
    pub p: Vector2<T>,
    /// pdot_d.
    pub pd: Vector2<T>,
    /// pddot_d.
    pub pdd: Vector2<T>,
}

/// Circle parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CircleParams<T> {
    /// Centre, m.
    pub centre: [T; 2],
    /// Radius, m, `> 0`.
    pub radius: T,
    /// Period of one revolution at full speed, s, `> 0`.
    pub period: T,
    /// Phase of the start point, rad (0: `centre + (r, 0)`).
    pub start_phase: T,
    /// Ramp-in time from rest to full angular speed, s, `>= 0`.
    pub ramp_time: T,
    /// Elbow branch of the inverse kinematics.
    pub elbow: Elbow,
    /// Clearance from the workspace boundary and from the singular configurations: every point
    /// must satisfy `|a1 - a2| + margin <= |p| <= a1 + a2 - margin`, m, `> 0`.
    pub margin: T,
}

impl CircleParams<f32> {
    /// The first seed's circle, as in the default scenario: centre (1.2, 0.4) m, radius 0.25 m,
    /// period 5 s from phase 0, a 1 s ramp-in, elbow positive, 0.02 m margin
    /// ([`crate::design::CIRCLE_MARGIN`]).
    pub const SEED: Self = Self {
        centre: [1.2, 0.4],
        radius: 0.25,
        period: 5.0,
        start_phase: 0.0,
        ramp_time: 1.0,
        elbow: Elbow::Positive,
        margin: crate::design::CIRCLE_MARGIN,
    };
}

/// A circle validated against an arm's workspace.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Circle<T> {
    c: CircleParams<T>,
    arm: Arm<T>,
    omega: T,
}

impl<T: ArmScalar> Circle<T> {
    /// Validate: finite fields, `radius, period, margin > 0`, `ramp_time >= 0`, and the whole
    /// circle inside the arm's workspace with the margin (`OutOfRange("radius")` otherwise).
    pub fn new(arm: &Arm<T>, c: &CircleParams<T>) -> Result<Self, ConfigError> {
        let r = positive(c.radius, "radius")?;
        let period = positive(c.period, "period")?;
        non_negative(c.ramp_time, "ramp_time")?;
        let margin = positive(c.margin, "margin")?;
        for (x, name) in [
            (c.centre[0], "centre"),
            (c.centre[1], "centre"),
            (c.start_phase, "start_phase"),
        ] {
            if !x.is_finite() {
                return Err(ConfigError::new(ErrorKind::NonFinite, name));
            }
        }
        let [a1, a2] = arm.lengths();
        let d = (c.centre[0] * c.centre[0] + c.centre[1] * c.centre[1]).sqrt_portable();
        if d - r < (a1 - a2).abs() + margin || d + r > a1 + a2 - margin {
            return Err(ConfigError::new(ErrorKind::OutOfRange, "radius"));
        }
        Ok(Self {
            c: *c,
            arm: *arm,
            omega: T::two_pi() / period,
        })
    }

    /// Phase φ(t), rate and acceleration. The rate ramps as `ω s(t/Tr)` with the smoothstep
    /// `s(τ) = 3τ^2 - 2τ^3`, so the motion starts from rest with zero acceleration and joins the
    /// constant rate with continuous acceleration; `φ = φ0 + ω Tr (τ^3 - τ^4/2)` on the ramp.
    fn phase(&self, t: T) -> (T, T, T) {
        let (w, tr, phi0) = (self.omega, self.c.ramp_time, self.c.start_phase);
        let t = t.max(T::zero());
        if t >= tr {
            (phi0 + w * (t - tr * lit::<T>(0.5)), w, T::zero())
        } else {
            let tau = t / tr;
            let tau2 = tau * tau;
            let two = lit::<T>(2.0);
            let three = lit::<T>(3.0);
            let phi = phi0 + w * tr * (tau2 * tau - tau2 * tau2 * lit::<T>(0.5));
            (
                phi,
                w * tau2 * (three - two * tau),
                w * lit::<T>(6.0) * tau * (T::one() - tau) / tr,
            )
        }
    }

    /// Task-space reference at time `t` (s; clamped to `t >= 0`).
    pub fn task(&self, t: T) -> TaskReference<T> {
        self.task_at(self.phase(t))
    }

    /// Task-space reference at phase `φ` (rad), rate `ω` (rad/s) and acceleration `α`
    /// (rad/s^2): `p = c + r (cos φ, sin φ)`, `ṗ = r ω t̂`, `p̈ = r α t̂ - r ω² n̂`.
    fn task_at(&self, (phi, w, a): (T, T, T)) -> TaskReference<T> {
        let (s, c) = phi.sin_cos_fast();
        let r = self.c.radius;
        let tangent = Vector2::new(-s, c);
        let radial = Vector2::new(c, s);
        TaskReference {
            p: Vector2::new(self.c.centre[0], self.c.centre[1]) + radial * r,
            pd: tangent * (r * w),
            pdd: tangent * (r * a) - radial * (r * w * w),
        }
    }

    /// Joint-space reference at time `t`. Inside the validated workspace the inverse
    /// kinematics always succeeds; should rounding ever make it fail, the start of the circle
    /// is held at rest.
    ///
    /// ```
    /// use firmware_core::arm::{Arm, kinematics::Elbow};
    /// use firmware_core::trajectory::{Circle, CircleParams};
    /// let arm = Arm::<f64>::paper();
    /// let c = Circle::new(&arm, &CircleParams { centre: [1.2, 0.4], radius: 0.25, period: 5.0,
    ///     start_phase: 0.0, ramp_time: 1.0, elbow: Elbow::Positive, margin: 0.01 }).unwrap();
    /// let r = c.joint(3.0);
    /// let p = arm.forward_kinematics(&r.q);
    /// assert!(((p.x - 1.2).hypot(p.y - 0.4) - 0.25).abs() < 1e-12);
    /// ```
    pub fn joint(&self, t: T) -> JointReference<T> {
        self.joint_at(self.phase(t))
    }

    /// Joint-space reference at phase, rate and acceleration `(φ, ω, α)` (see
    /// [`Circle::joint`]).
    fn joint_at(&self, phase: (T, T, T)) -> JointReference<T> {
        self.task_at(phase)
            .to_joint(&self.arm, self.c.elbow)
            .unwrap_or(JointReference {
                q: Vector2::zeros(),
                qd: Vector2::zeros(),
                qdd: Vector2::zeros(),
            })
    }
}

impl<T: ArmScalar> TaskReference<T> {
    /// The joint reference of this task-space one on `arm`'s `elbow` branch:
    /// `q = IK(p)`, `qd = J^-1 pdot`, `qdd = J^-1 (pddot - Jdot qd)` (`None` where `p` is out of
    /// reach).
    pub fn to_joint(&self, arm: &Arm<T>, elbow: Elbow) -> Option<JointReference<T>> {
        let q = arm.inverse_kinematics(&self.p, elbow).ok()?;
        let (qd, _) = arm.joint_velocity(&q, &self.pd);
        let (qdd, _) = arm.joint_velocity(&q, &(self.pdd - arm.jacobian_rate(&q, &qd) * qd));
        Some(JointReference { q, qd, qdd })
    }
}

/// Minimum-jerk joint-space point-to-point motion.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MinimumJerk<T: nalgebra::Scalar> {
    from: Vector2<T>,
    to: Vector2<T>,
    start: T,
    duration: T,
}

impl<T: ArmScalar> MinimumJerk<T> {
    /// From `from` to `to` (rad) starting at `start` (s) and lasting `duration` (s, `> 0`).
    pub fn new(
        from: Vector2<T>,
        to: Vector2<T>,
        start: T,
        duration: T,
    ) -> Result<Self, ConfigError> {
        positive(duration, "duration")?;
        if !(from.x.is_finite() && from.y.is_finite()) {
            return Err(ConfigError::new(ErrorKind::NonFinite, "from"));
        }
        if !(to.x.is_finite() && to.y.is_finite()) {
            return Err(ConfigError::new(ErrorKind::NonFinite, "to"));
        }
        if !start.is_finite() {
            return Err(ConfigError::new(ErrorKind::NonFinite, "start"));
        }
        Ok(Self {
            from,
            to,
            start,
            duration,
        })
    }

    /// Reference at `t`: rest at `from` before the start, at `to` after the end.
    ///
    /// ```
    /// use firmware_core::trajectory::MinimumJerk;
    /// use nalgebra::Vector2;
    /// let m = MinimumJerk::new(Vector2::new(0.0f64, 0.0), Vector2::new(1.0, -2.0), 0.0, 2.0).unwrap();
    /// let mid = m.sample(1.0);
    /// assert!((mid.q - Vector2::new(0.5, -1.0)).norm() < 1e-12);
    /// // peak speed 15/8 of the mean speed, at the midpoint
    /// assert!((mid.qd.x - 15.0 / 8.0 * 0.5).abs() < 1e-12);
    /// ```
    pub fn sample(&self, t: T) -> JointReference<T> {
        self.sample_elapsed(t - self.start)
    }

    /// Reference `elapsed` s after the start (negative: before it).
    fn sample_elapsed(&self, elapsed: T) -> JointReference<T> {
        let d = self.to - self.from;
        let tau = (elapsed / self.duration).max(T::zero()).min(T::one());
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let c = |x: f64| lit::<T>(x);
        let s = t3 * (c(10.0) - c(15.0) * tau + c(6.0) * t2);
        let sd = t2 * (c(30.0) - c(60.0) * tau + c(30.0) * t2) / self.duration;
        let sdd =
            tau * (c(60.0) - c(180.0) * tau + c(120.0) * t2) / (self.duration * self.duration);
        JointReference {
            q: self.from + d * s,
            qd: d * sd,
            qdd: d * sdd,
        }
    }
}

/// A joint-space step from `from` to `to` at time `at`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Step<T: nalgebra::Scalar> {
    /// Position before the step, rad.
    pub from: Vector2<T>,
    /// Position after the step, rad.
    pub to: Vector2<T>,
    /// Time of the step, s.
    pub at: T,
}

impl<T: ArmScalar> Step<T> {
    /// Reference at `t` (zero velocity and acceleration).
    pub fn sample(&self, t: T) -> JointReference<T> {
        self.sample_after(t >= self.at)
    }

    /// At rest at `to` if `after`, else at `from`.
    fn sample_after(&self, after: bool) -> JointReference<T> {
        let q = if after { self.to } else { self.from };
        JointReference {
            q,
            qd: Vector2::zeros(),
            qdd: Vector2::zeros(),
        }
    }
}

/// Which reference a controller follows, as configured (validated by [`Reference::new`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum ReferenceConfig<T: nalgebra::Scalar> {
    /// A task-space [`Circle`].
    Circle(CircleParams<T>),
    /// A joint-space [`Step`].
    Step(Step<T>),
    /// A joint-space [`MinimumJerk`] move: from, to (rad), start, duration (s).
    MinimumJerk {
        /// Start position, rad.
        from: Vector2<T>,
        /// End position, rad.
        to: Vector2<T>,
        /// Start time, s.
        start: T,
        /// Duration, s, `> 0`.
        duration: T,
    },
    /// Timed targets followed with jerk-limited time-optimal profiles ([`points`]).
    Points(PointsConfig<T>),
}

impl<T: nalgebra::Scalar + Copy> ReferenceConfig<T> {
    /// The same reference with every number converted by `f` (e.g. the host's f64 reference
    /// to the drive's f32).
    ///
    /// ```
    /// use firmware_core::trajectory::{ReferenceConfig, Step};
    /// use nalgebra::Vector2;
    /// let r = ReferenceConfig::Step(Step { from: Vector2::new(0.1f64, 0.2), to: Vector2::new(0.3, 0.4), at: 0.5 });
    /// let ReferenceConfig::Step(s) = r.map(|x| x as f32) else { unreachable!() };
    /// assert_eq!((s.to.y, s.at), (0.4f32, 0.5f32));
    /// ```
    pub fn map<U: nalgebra::Scalar + Copy>(&self, f: impl Fn(T) -> U) -> ReferenceConfig<U> {
        let v = |x: Vector2<T>| Vector2::new(f(x.x), f(x.y));
        match *self {
            Self::Circle(c) => ReferenceConfig::Circle(CircleParams {
                centre: [f(c.centre[0]), f(c.centre[1])],
                radius: f(c.radius),
                period: f(c.period),
                start_phase: f(c.start_phase),
                ramp_time: f(c.ramp_time),
                elbow: c.elbow,
                margin: f(c.margin),
            }),
            Self::Step(s) => ReferenceConfig::Step(Step {
                from: v(s.from),
                to: v(s.to),
                at: f(s.at),
            }),
            Self::MinimumJerk {
                from,
                to,
                start,
                duration,
            } => ReferenceConfig::MinimumJerk {
                from: v(from),
                to: v(to),
                start: f(start),
                duration: f(duration),
            },
            Self::Points(p) => {
                let l = |l: Limits<T>| Limits {
                    velocity: f(l.velocity),
                    acceleration: f(l.acceleration),
                    jerk: f(l.jerk),
                };
                ReferenceConfig::Points(PointsConfig {
                    start: p.start.map(&f),
                    space: match p.space {
                        PointSpace::Joint {
                            limits,
                            synchronised,
                        } => PointSpace::Joint {
                            limits: limits.map(l),
                            synchronised,
                        },
                        PointSpace::Task {
                            limits,
                            joint_velocity,
                            elbow,
                            margin,
                        } => PointSpace::Task {
                            limits: l(limits),
                            joint_velocity: joint_velocity.map(&f),
                            elbow,
                            margin: f(margin),
                        },
                    },
                    points: p.points.map(|w| Waypoint {
                        time: f(w.time),
                        target: w.target.map(&f),
                    }),
                    count: p.count,
                })
            }
        }
    }
}

/// One of the references above, validated; [`Reference::joint`] samples it at any time in O(1).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Reference<T: nalgebra::Scalar> {
    /// A task-space circle through inverse kinematics.
    Circle(Circle<T>),
    /// A joint-space step.
    Step(Step<T>),
    /// A joint-space minimum-jerk move.
    MinimumJerk(MinimumJerk<T>),
    /// Timed targets, planned.
    Points(Points<T>),
}

impl<T: ArmScalar> Reference<T> {
    /// Validate `cfg` (for a circle: against `arm`'s workspace).
    ///
    /// ```
    /// use firmware_core::arm::Arm;
    /// use firmware_core::trajectory::{Reference, ReferenceConfig, Step};
    /// use nalgebra::Vector2;
    /// let step = Step { from: Vector2::new(0.0f64, 0.0), to: Vector2::new(0.1, -0.1), at: 0.5 };
    /// let r = Reference::new(&ReferenceConfig::Step(step), &Arm::paper()).unwrap();
    /// assert_eq!(r.joint(0.4).q.x, 0.0);
    /// assert_eq!(r.joint(0.5).q.y, -0.1);
    /// ```
    pub fn new(cfg: &ReferenceConfig<T>, arm: &Arm<T>) -> Result<Self, ConfigError> {
        Ok(match *cfg {
            ReferenceConfig::Circle(c) => Self::Circle(Circle::new(arm, &c)?),
            ReferenceConfig::Step(s) => {
                for (ok, name) in [
                    (s.from.iter().all(|x| x.is_finite()), "from"),
                    (s.to.iter().all(|x| x.is_finite()), "to"),
                    (s.at.is_finite(), "at"),
                ] {
                    if !ok {
                        return Err(ConfigError::new(ErrorKind::NonFinite, name));
                    }
                }
                Self::Step(s)
            }
            ReferenceConfig::MinimumJerk {
                from,
                to,
                start,
                duration,
            } => Self::MinimumJerk(MinimumJerk::new(from, to, start, duration)?),
            ReferenceConfig::Points(p) => Self::Points(Points::new(&p, arm)?),
        })
    }

    /// Joint reference (position, velocity, acceleration) at `t`, s.
    pub fn joint(&self, t: T) -> JointReference<T> {
        match self {
            Self::Circle(c) => c.joint(t),
            Self::Step(s) => s.sample(t),
            Self::MinimumJerk(m) => m.sample(t),
            Self::Points(p) => p.joint(t),
        }
    }
}

/// A [`Reference`] on a drive's tick: sampled at `k`, the integer count of ticks since the
/// reference started (time `t_k = k h`), so that it behaves the same at any uptime and after
/// any time in motion. Only bounded quantities are converted to f32:
///
/// * circle: on the ramp-in (`k h < T_r`) the ramp's polynomial at `t = k h` in f32 (bounded by
///   the ramp time; exact while `k < 2^24`); after it the phase
///   `φ_k = φ0 + ω (k h - T_r/2)` as a [`TurnPhase`] (64-bit fraction of a turn, exact in `k`),
///   reduced to `[-π, π]` before f32 sees it;
/// * step: `k` against the first tick at or after `at`, `k_at = ceil(at / h)`, in integers;
/// * minimum jerk: the time since the start `(k - k_s) h - δ` with `k_s = floor(start / h)`,
///   `δ = start - k_s h` in `[0, h)`; `k - k_s` is clamped to the move (bounded by its duration);
/// * points: the same per leg, the last leg whose start is at or before `k h`.
///
/// The tick boundaries are computed once in f64 from `h` as f32 holds it.
///
/// ```
/// use firmware_core::arm::{Arm, kinematics::Elbow};
/// use firmware_core::trajectory::{CircleParams, ReferenceConfig, TickReference};
/// let cfg = ReferenceConfig::Circle(CircleParams { centre: [1.2, 0.4], radius: 0.25, period: 5.0,
///     start_phase: 0.0, ramp_time: 1.0, elbow: Elbow::Positive, margin: 0.02 });
/// // a tick of 2^-14 s (16.384 kHz): the 5 s period is 81 920 ticks exactly
/// let r = TickReference::new(&cfg, &Arm::paper(), 1.0 / 16384.0).unwrap();
/// // 10^6 periods (58 days) after 3 s: the same point of the circle
/// let (a, b) = (r.joint(49_152), r.joint(49_152 + 81_920 * 1_000_000));
/// assert!((a.q - b.q).norm() < 1e-6 && (a.qd - b.qd).norm() < 1e-6);
/// ```
///
/// (No `defmt::Format`: nalgebra's vectors in the step and minimum-jerk references have none.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickReference {
    sampled: Sampled,
}

/// Each reference with its tick boundaries.
// a list of points holds its planned profiles (some 1.3 kB in f32) where the others hold a
// few numbers; with no heap there is nothing to box them in, and a drive holds one
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sampled {
    Circle {
        circle: Circle<f32>,
        /// Tick period h, s.
        h: f32,
        /// First tick of the constant rate: `ceil(T_r / h)`.
        ramp_end: u64,
        /// `φ_k / 2π` from `φ0 / 2π - T_r / (2P)` at `k = 0`, `h / P` per tick.
        phase: TurnPhase,
    },
    Step {
        step: Step<f32>,
        /// First tick at or after `at`: `ceil(at / h)` (0 for `at <= 0`).
        at: u64,
    },
    MinimumJerk {
        motion: MinimumJerk<f32>,
        /// Tick period h, s.
        h: f32,
        /// `k_s = floor(start / h)`.
        start: i64,
        /// `δ = start - k_s h`, s, in `[0, h)`.
        offset: f32,
        /// `ceil(duration / h) + 2`: `k - k_s` past it is after the end.
        end: i64,
    },
    Points {
        points: Points<f32>,
        /// Tick period h, s.
        h: f32,
        /// Per leg: `k_s = floor(start / h)`, `δ = start - k_s h` and the end
        /// `ceil(duration / h) + 2`, as for the minimum-jerk move.
        legs: [LegTicks; MAX_POINTS],
    },
}

/// A leg's start and end in ticks (see [`Sampled::Points`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct LegTicks {
    start: i64,
    offset: f32,
    end: i64,
}

/// `start` (s) as a tick `k_s = floor(start / h)` and the rest `δ = start - k_s h` in `[0, h)`.
fn start_tick(start: f32, h: f64) -> (i64, f32) {
    let s = f64::from(start) / h;
    let whole = libm::floor(s);
    (whole as i64, ((s - whole) * h) as f32)
}

/// `ceil(duration / h) + 2` ticks: past it, after the end.
fn end_tick(duration: f32, h: f64) -> i64 {
    (libm::ceil(f64::from(duration) / h) as i64).saturating_add(2)
}

/// `k - k_s` clamped to `[-1, end]` (bounded before it becomes f32).
fn since(k: u64, start: i64, end: i64) -> i64 {
    let since = i64::try_from(k).unwrap_or(i64::MAX).saturating_sub(start);
    since.max(-1).min(end)
}

impl TickReference {
    /// Validate `cfg` as [`Reference::new`] does and the tick period `tick_period` (s, `> 0`;
    /// `NonPositive("tick_period")`).
    pub fn new(
        cfg: &ReferenceConfig<f32>,
        arm: &Arm<f32>,
        tick_period: f32,
    ) -> Result<Self, ConfigError> {
        let h = check::positive(tick_period, "tick_period")?;
        let h64 = f64::from(h);
        // saturating float-to-int: a negative boundary is tick 0, a huge one never comes
        let ceil_ticks = |t: f32| libm::ceil(f64::from(t) / h64) as u64;
        let sampled = match Reference::new(cfg, arm)? {
            Reference::Circle(circle) => {
                let (period, tr) = (f64::from(circle.c.period), f64::from(circle.c.ramp_time));
                let start = f64::from(circle.c.start_phase) / core::f64::consts::TAU;
                Sampled::Circle {
                    circle,
                    h,
                    ramp_end: ceil_ticks(circle.c.ramp_time),
                    phase: TurnPhase::new(start - 0.5 * tr / period, h64 / period)
                        .map_err(|e| e.within("period"))?,
                }
            }
            Reference::Step(step) => Sampled::Step {
                step,
                at: ceil_ticks(step.at),
            },
            Reference::MinimumJerk(motion) => {
                let (start, offset) = start_tick(motion.start, h64);
                Sampled::MinimumJerk {
                    motion,
                    h,
                    start,
                    offset,
                    end: end_tick(motion.duration, h64),
                }
            }
            Reference::Points(points) => {
                let mut legs = [LegTicks::default(); MAX_POINTS];
                for (i, leg) in legs.iter_mut().enumerate().take(points.legs()) {
                    let (start, offset) = start_tick(points.leg_start(i), h64);
                    *leg = LegTicks {
                        start,
                        offset,
                        end: end_tick(points.leg_duration(i), h64),
                    };
                }
                Sampled::Points { points, h, legs }
            }
        };
        Ok(Self { sampled })
    }

    /// Joint reference (position, velocity, acceleration) at tick `k` since the start.
    pub fn joint(&self, k: u64) -> JointReference<f32> {
        match &self.sampled {
            Sampled::Circle {
                circle,
                h,
                ramp_end,
                phase,
            } => {
                if k < *ramp_end {
                    circle.joint(crate::math::u64_to_f32(k) * h)
                } else {
                    // φ_k = φ0 + ω (k h - T_r/2), reduced to [-π, π]; constant rate ω
                    circle.joint_at((phase.radians(k), circle.omega, 0.0))
                }
            }
            Sampled::Step { step, at } => step.sample_after(k >= *at),
            Sampled::MinimumJerk {
                motion,
                h,
                start,
                offset,
                end,
            } => {
                let since = since(k, *start, *end);
                motion.sample_elapsed(crate::math::i64_to_f32(since) * h - offset)
            }
            Sampled::Points { points, h, legs } => {
                // the last leg whose start `k_s h + δ` is at or before `k h`
                for (i, leg) in legs.iter().enumerate().take(points.legs()).rev() {
                    let n = since(k, leg.start, leg.end);
                    if n > 0 || (n == 0 && leg.offset <= 0.0) {
                        return points.leg(i, crate::math::i64_to_f32(n) * h - leg.offset);
                    }
                }
                points.at_rest()
            }
        }
    }
}
