//! A list of timed targets (`points`), each followed with the jerk-limited time-optimal
//! profile ([`scurve`](super::scurve)) from the moment it becomes active.
//!
//! * Joint space: at a point's time the joints re-plan from the state they are in (mid-motion
//!   if the previous move has not ended: the online re-target of [`Online`](super::online)),
//!   synchronised or not ([`plan_joints`]).
//! * Task space: straight lines between the points, the S-curve on the path length
//!   `s` with path limits (m/s, m/s², m/s³), mapped through the inverse kinematics:
//!   `p = p_a + s û`, `ṗ = ṡ û`, `p̈ = s̈ û`, then `q = IK(p)`, `q̇ = J⁻¹ ṗ`,
//!   `q̈ = J⁻¹ (p̈ - J̇ q̇)`. A line starts at its point's time or when the line before it ends,
//!   whichever is later (a line is not bent mid-way). Every line is checked against the
//!   workspace with the margin, its closest approach to the base included, and moves no
//!   faster than its joints' rate limits allow: `|q̇_j| = |(J⁻¹ û)_j| ṡ <= ω_j` on
//!   [`RATE_SAMPLES`] points of the line, dense about the closest approach (where the rates
//!   peak: the shoulder's grows as `ṡ / r` near the base), lowering the line's velocity
//!   limit to `min ω_j / |(J⁻¹ û)_j|` where that is below the path's.
//!
//! The profiles are planned once, at construction ([`Points::new`]); sampling is O(1) (at most
//! [`MAX_POINTS`] start times compared, seven pieces of one profile per joint evaluated).
//!
//! ```
//! use firmware_core::arm::Arm;
//! use firmware_core::trajectory::points::{PointSpace, Points, PointsConfig, Waypoint, MAX_POINTS};
//! use firmware_core::trajectory::scurve::Limits;
//! let l = Limits::new(1.0f64, 4.0, 40.0).unwrap();
//! let mut points = [Waypoint { time: 0.0, target: [0.0, 0.0] }; MAX_POINTS];
//! points[0] = Waypoint { time: 0.5, target: [1.0, 0.5] };
//! let cfg = PointsConfig { start: [0.0, 0.0], space: PointSpace::Joint { limits: [l, l],
//!     synchronised: true }, points, count: 1 };
//! let p = Points::new(&cfg, &Arm::paper()).unwrap();
//! // both joints arrive together, 1.35 s after the start (the shoulder's 1 rad sets it)
//! assert!((p.leg_duration(0) - 1.35).abs() < 1e-9);
//! assert!((p.joint(1.0).qd.y / p.joint(1.0).qd.x - 0.5).abs() < 0.2);
//! assert_eq!(p.joint(2.0).q.y, 0.5);
//! ```

use nalgebra::Vector2;

use super::TaskReference;
use super::online::{joint_reference, plan_joints};
use super::scurve::{Limits, MotionState, Profile};
use crate::arm::computed_torque::JointReference;
use crate::arm::kinematics::Elbow;
use crate::arm::{Arm, ArmScalar, lit, positive};
use crate::error::{ConfigError, ErrorKind};

/// The most points a list holds.
pub const MAX_POINTS: usize = 8;

/// Offsets from a line's closest approach to the base at which its joint rates are checked,
/// in units of that distance `r_min` (each on both sides), besides [`UNIFORM_SAMPLES`] + 1
/// evenly spaced points: near the base `(J⁻¹ û)` varies on the scale `r_min`.
const NEAR_OFFSETS: [f64; 13] = [
    0.125, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0,
];

/// Intervals of the evenly spaced joint-rate checks along a line.
const UNIFORM_SAMPLES: usize = 32;

/// The share of the joint-rate limits a line's speed keeps below the sampled bound: the
/// peak between samples is higher (measured 1.5e-4 over, 5 cm from the base).
const RATE_MARGIN: f64 = 1e-3;

/// How many points of a task-space line its joint rates are checked on.
pub const RATE_SAMPLES: usize = UNIFORM_SAMPLES + 2 + 2 * NEAR_OFFSETS.len();

/// A target and the time it becomes active.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Waypoint<T> {
    /// Time from the reference's start, s, `>= 0`, increasing along the list.
    pub time: T,
    /// Joint angles (rad) or the end effector's position (m).
    pub target: [T; 2],
}

/// Where the points are and the limits their moves keep.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum PointSpace<T> {
    /// Joint angles, each joint under its own limits (rad/s, rad/s², rad/s³).
    Joint {
        /// Shoulder, elbow.
        limits: [Limits<T>; 2],
        /// Both joints arrive together.
        synchronised: bool,
    },
    /// End-effector positions joined by straight lines under path limits (m/s, m/s², m/s³).
    Task {
        /// Along the path.
        limits: Limits<T>,
        /// Each joint's rate limit along the lines, rad/s, `> 0` (shoulder, elbow): a line
        /// whose path speed would turn a joint faster moves slower.
        joint_velocity: [T; 2],
        /// The inverse kinematics' branch.
        elbow: Elbow,
        /// Clearance from the workspace's boundaries, m, `> 0`.
        margin: T,
    },
}

/// The configured list: a start at rest, then up to [`MAX_POINTS`] timed targets.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PointsConfig<T> {
    /// Rest before the first point: joint angles (rad) or end-effector position (m).
    pub start: [T; 2],
    /// Joint or task space, and the limits.
    pub space: PointSpace<T>,
    /// The targets; the first `count` are used.
    pub points: [Waypoint<T>; MAX_POINTS],
    /// How many, `1..=MAX_POINTS`.
    pub count: usize,
}

/// A straight line of the task-space list.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
struct Line<T> {
    from: [T; 2],
    /// Unit vector along the line (zero for a line of no length).
    direction: [T; 2],
    /// The path length's profile, from rest at 0.
    profile: Profile<T>,
    /// The joint angles at `from`, at rest: the reference should the inverse kinematics fail
    /// on the line. It cannot for a validated line (every point of it at least the margin
    /// inside the workspace, far beyond rounding; a NaN time samples the line's start), so
    /// this only keeps `leg` total.
    from_joint: [T; 2],
}

#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
enum Legs<T> {
    Joint([[Profile<T>; 2]; MAX_POINTS]),
    Task {
        lines: [Line<T>; MAX_POINTS],
        arm: Arm<T>,
        elbow: Elbow,
    },
}

/// A validated, planned list of points.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Points<T> {
    /// The start's joint angles, at rest before the first leg.
    rest: [T; 2],
    /// Each leg's start time, s.
    starts: [T; MAX_POINTS],
    legs: Legs<T>,
    count: usize,
}

fn finite2<T: ArmScalar>(x: [T; 2], name: &'static str) -> Result<[T; 2], ConfigError> {
    if x[0].is_finite() && x[1].is_finite() {
        Ok(x)
    } else {
        Err(ConfigError::new(ErrorKind::NonFinite, name))
    }
}

fn norm<T: ArmScalar>(x: [T; 2]) -> T {
    (x[0] * x[0] + x[1] * x[1]).sqrt_portable()
}

/// The highest path speed, m/s, at which no joint of `arm` turns faster than `rates` (rad/s)
/// on the line `p = from + s u`, `s` in `[0, length]`, checked at [`RATE_SAMPLES`] points:
/// `(1 - RATE_MARGIN) min_k min_j ω_j / |(J⁻¹(q(s_k)) u)_j|`, the samples evenly spaced and
/// about the closest approach to the base `closest` (m along the line); at most `cap` (the
/// path's limit, also for a line of no length).
#[allow(clippy::too_many_arguments)]
fn rate_limited_speed<T: ArmScalar>(
    arm: &Arm<T>,
    elbow: Elbow,
    from: [T; 2],
    u: [T; 2],
    length: T,
    closest: T,
    rates: [T; 2],
    cap: T,
) -> T {
    let mut speed = cap;
    let r_min = norm([from[0] + closest * u[0], from[1] + closest * u[1]]);
    let uniform =
        (0..=UNIFORM_SAMPLES).map(|k| length * lit::<T>(k as f64 / UNIFORM_SAMPLES as f64));
    let near = NEAR_OFFSETS
        .iter()
        .flat_map(|&c| [closest - r_min * lit::<T>(c), closest + r_min * lit::<T>(c)]);
    let at = uniform.chain(core::iter::once(closest)).chain(near);
    for s in at.map(|s| s.max(T::zero()).min(length)) {
        let p = Vector2::new(from[0] + s * u[0], from[1] + s * u[1]);
        // every point of a validated line is in reach; one that is not is skipped by the
        // check and refused by the validation of the line itself
        if let Ok(q) = arm.inverse_kinematics(&p, elbow) {
            let (per_speed, _) = arm.joint_velocity(&q, &Vector2::new(u[0], u[1]));
            for (w, limit) in [per_speed.x, per_speed.y].iter().zip(rates) {
                if w.abs() > T::zero() {
                    speed = speed.min(lit::<T>(1.0 - RATE_MARGIN) * limit / w.abs());
                }
            }
        }
    }
    speed
}

impl<T: ArmScalar> Points<T> {
    /// Validate and plan. Errors (within `points` for a point's fields): `OutOfRange("count")`
    /// outside `1..=MAX_POINTS`; `NonFinite("start")`, `NonFinite("target")`,
    /// `NonFinite("time")`, `Negative("time")`, `OutOfRange("time")` for a time not after the
    /// one before; the limits' own (within `shoulder`, `elbow` or `limits`); in task space
    /// `OutOfRange("start")` or `OutOfRange("target")` for a point or a line closer than the
    /// margin to the workspace's boundaries, `NonPositive("margin")`,
    /// `NonPositive("joint_velocity")`.
    pub fn new(cfg: &PointsConfig<T>, arm: &Arm<T>) -> Result<Self, ConfigError> {
        if cfg.count == 0 || cfg.count > MAX_POINTS {
            return Err(ConfigError::new(ErrorKind::OutOfRange, "count"));
        }
        let start = finite2(cfg.start, "start")?;
        let mut previous = T::zero();
        for (i, w) in cfg.points.iter().take(cfg.count).enumerate() {
            let e = |kind| Err(ConfigError::new(kind, "time").within("points"));
            if !w.time.is_finite() {
                return e(ErrorKind::NonFinite);
            }
            if w.time < T::zero() {
                return e(ErrorKind::Negative);
            }
            if i > 0 && w.time <= previous {
                return e(ErrorKind::OutOfRange);
            }
            previous = w.time;
            finite2(w.target, "target").map_err(|e| e.within("points"))?;
        }
        let mut starts = [T::zero(); MAX_POINTS];
        let (rest, legs) = match cfg.space {
            PointSpace::Joint {
                limits,
                synchronised,
            } => {
                let limits = [
                    limits[0].validated().map_err(|e| e.within("shoulder"))?,
                    limits[1].validated().map_err(|e| e.within("elbow"))?,
                ];
                let mut legs = [start.map(Profile::hold); MAX_POINTS];
                // the leg before (its start, its profiles): the state each re-plan starts from
                let mut before: Option<(T, [Profile<T>; 2])> = None;
                let each = cfg
                    .points
                    .iter()
                    .zip(starts.iter_mut())
                    .zip(legs.iter_mut());
                for ((w, leg_start), leg) in each.take(cfg.count) {
                    let now = match before {
                        Some((t0, p)) => p.map(|p| p.sample(w.time - t0)),
                        None => start.map(MotionState::rest),
                    };
                    *leg_start = w.time;
                    *leg = plan_joints(&now, w.target, &limits, synchronised)
                        .map_err(|e| ConfigError::from(e).within("points"))?;
                    before = Some((w.time, *leg));
                }
                (start, Legs::Joint(legs))
            }
            PointSpace::Task {
                limits,
                joint_velocity,
                elbow,
                margin,
            } => {
                let limits = limits.validated().map_err(|e| e.within("limits"))?;
                let margin = positive(margin, "margin")?;
                let rates = [
                    positive(joint_velocity[0], "joint_velocity")?,
                    positive(joint_velocity[1], "joint_velocity")?,
                ];
                let [a1, a2] = arm.lengths();
                let (inner, outer) = ((a1 - a2).abs() + margin, a1 + a2 - margin);
                let inside = |p: [T; 2]| {
                    let r = norm(p);
                    r >= inner && r <= outer
                };
                if !inside(start) {
                    return Err(ConfigError::new(ErrorKind::OutOfRange, "start"));
                }
                let ik = |p: [T; 2]| {
                    arm.inverse_kinematics(&Vector2::new(p[0], p[1]), elbow)
                        .map(|q| [q.x, q.y])
                        .map_err(|_| ConfigError::new(ErrorKind::OutOfRange, "start"))
                };
                let rest = ik(start)?;
                let blank = Line {
                    from: start,
                    direction: [T::zero(); 2],
                    profile: Profile::hold(T::zero()),
                    from_joint: rest,
                };
                let mut lines = [blank; MAX_POINTS];
                let (mut from, mut from_joint, mut free) = (start, rest, T::zero());
                let each = cfg
                    .points
                    .iter()
                    .zip(starts.iter_mut())
                    .zip(lines.iter_mut());
                for ((w, leg_start), line) in each.take(cfg.count) {
                    let out = || ConfigError::new(ErrorKind::OutOfRange, "target").within("points");
                    let d = [w.target[0] - from[0], w.target[1] - from[1]];
                    let length = norm(d);
                    // the closest approach to the base: p_a + t d at t = clamp(-p_a.d / |d|², 0, 1)
                    let dd = d[0] * d[0] + d[1] * d[1];
                    let t = if dd > T::zero() {
                        (-(from[0] * d[0] + from[1] * d[1]) / dd)
                            .max(T::zero())
                            .min(T::one())
                    } else {
                        T::zero()
                    };
                    if !inside(w.target) || norm([from[0] + t * d[0], from[1] + t * d[1]]) < inner {
                        return Err(out());
                    }
                    let direction = if length > T::zero() {
                        [d[0] / length, d[1] / length]
                    } else {
                        [T::zero(); 2]
                    };
                    let closest = t * length;
                    let line_limits = Limits {
                        velocity: rate_limited_speed(
                            arm,
                            elbow,
                            from,
                            direction,
                            length,
                            closest,
                            rates,
                            limits.velocity,
                        ),
                        ..limits
                    };
                    let profile =
                        Profile::plan(&MotionState::rest(T::zero()), length, &line_limits)
                            .map_err(|_| out())?;
                    *leg_start = w.time.max(free);
                    free = *leg_start + profile.duration();
                    *line = Line {
                        from,
                        direction,
                        profile,
                        from_joint,
                    };
                    from = w.target;
                    from_joint = ik(w.target).map_err(|_| out())?;
                }
                (
                    rest,
                    Legs::Task {
                        lines,
                        arm: *arm,
                        elbow,
                    },
                )
            }
        };
        Ok(Self {
            rest,
            starts,
            legs,
            count: cfg.count,
        })
    }

    /// The reference at `t` s: at rest at the start before the first point's time.
    pub fn joint(&self, t: T) -> JointReference<T> {
        match self.active(t) {
            Some(i) => self.leg(i, t - self.leg_start(i)),
            None => self.at_rest(),
        }
    }

    /// The last leg started at or before `t` (none before the first, or for a NaN `t`).
    pub fn active(&self, t: T) -> Option<usize> {
        self.starts.iter().take(self.count).rposition(|&s| t >= s)
    }

    /// Number of legs (points).
    pub fn legs(&self) -> usize {
        self.count
    }

    /// Leg `i`'s start, s (0 past the last).
    pub fn leg_start(&self, i: usize) -> T {
        self.starts.get(i).copied().unwrap_or(T::zero())
    }

    /// Leg `i`'s duration, s (0 past the last).
    pub fn leg_duration(&self, i: usize) -> T {
        match &self.legs {
            Legs::Joint(p) => p
                .get(i)
                .map_or(T::zero(), |p| p[0].duration().max(p[1].duration())),
            Legs::Task { lines, .. } => lines.get(i).map_or(T::zero(), |l| l.profile.duration()),
        }
    }

    /// At rest at the start.
    pub fn at_rest(&self) -> JointReference<T> {
        joint_reference(&self.rest.map(MotionState::rest))
    }

    /// Leg `i`, `elapsed` s after its start (the start before it, its end after it; the
    /// start at rest past the last leg).
    pub fn leg(&self, i: usize, elapsed: T) -> JointReference<T> {
        match &self.legs {
            Legs::Joint(p) => match p.get(i).filter(|_| i < self.count) {
                Some(p) => joint_reference(&p.map(|p| p.sample(elapsed))),
                None => self.at_rest(),
            },
            Legs::Task { lines, arm, elbow } => match lines.get(i).filter(|_| i < self.count) {
                Some(l) => {
                    let s = l.profile.sample(elapsed);
                    let (u, a) = (Vector2::new(l.direction[0], l.direction[1]), l.from);
                    TaskReference {
                        p: Vector2::new(a[0], a[1]) + u * s.position,
                        pd: u * s.velocity,
                        pdd: u * s.acceleration,
                    }
                    .to_joint(arm, *elbow)
                    .unwrap_or_else(|| joint_reference(&l.from_joint.map(MotionState::rest)))
                }
                None => self.at_rest(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;

    fn list(space: PointSpace<f64>, start: [f64; 2], pts: &[(f64, [f64; 2])]) -> PointsConfig<f64> {
        let mut points = [Waypoint {
            time: 0.0,
            target: [0.0; 2],
        }; MAX_POINTS];
        for (w, &(time, target)) in points.iter_mut().zip(pts) {
            *w = Waypoint { time, target };
        }
        PointsConfig {
            start,
            space,
            points,
            count: pts.len(),
        }
    }

    #[test]
    fn a_task_line_is_straight_and_keeps_its_path_limits() {
        let arm = Arm::<f64>::paper();
        let l = Limits::new(0.5, 2.0, 20.0).unwrap();
        let space = PointSpace::Task {
            limits: l,
            joint_velocity: [6.0, 6.0],
            elbow: Elbow::Positive,
            margin: 0.02,
        };
        // two lines; the second becomes active before the first has ended, and waits
        let cfg = list(space, [1.2, 0.4], &[(0.0, [1.0, 0.8]), (0.3, [1.4, 0.6])]);
        let p = Points::new(&cfg, &arm).unwrap();
        let first = p.leg_duration(0);
        assert!((p.leg_start(1) - first).abs() < 1e-12);
        let mut t = 0.0;
        while t < first {
            let r = p.joint(t);
            let x = arm.forward_kinematics(&r.q);
            // on the line from (1.2, 0.4) to (1.0, 0.8): (x - 1.2) * 0.4 + (y - 0.4) * 0.2 = 0
            assert!(((x.x - 1.2) * 0.4 + (x.y - 0.4) * 0.2).abs() < 1e-9, "{t}");
            let speed = (arm.jacobian(&r.q) * r.qd).norm();
            assert!(speed <= 0.5 * (1.0 + 1e-9), "{t}: {speed}");
            t += 1e-3;
        }
        let end = arm.forward_kinematics(&p.joint(first + 1e-9).q);
        assert!((end - Vector2::new(1.0, 0.8)).norm() < 1e-9);
    }

    #[test]
    fn a_line_through_the_hole_is_refused() {
        let arm = Arm::<f64>::paper();
        let space = PointSpace::Task {
            limits: Limits::new(0.5, 2.0, 20.0).unwrap(),
            joint_velocity: [6.0, 6.0],
            elbow: Elbow::Positive,
            margin: 0.02,
        };
        // the paper arm's links are equal: the hole is the base itself, +/- the margin
        let cfg = list(space, [1.0, 0.0], &[(0.0, [-1.0, 0.0])]);
        let e = Points::new(&cfg, &arm).unwrap_err();
        assert_eq!(
            (e.kind, e.field, e.scope),
            (ErrorKind::OutOfRange, "target", Some("points"))
        );
        let cfg = list(space, [1.0, 0.0], &[(0.5, [1.0, 0.5]), (0.5, [1.0, 0.6])]);
        let e = Points::new(&cfg, &arm).unwrap_err();
        assert_eq!((e.kind, e.field), (ErrorKind::OutOfRange, "time"));
    }

    #[test]
    fn a_line_past_the_base_slows_to_its_joint_rate_limits() {
        let arm = Arm::<f64>::paper();
        let (v, w_max) = (0.8, [6.857, 6.857]);
        let space = PointSpace::Task {
            limits: Limits::new(v, 3.0, 30.0).unwrap(),
            joint_velocity: w_max,
            elbow: Elbow::Positive,
            margin: 0.02,
        };
        // 5 cm from the base at its closest: at 0.8 m/s the shoulder would turn at about
        // v / r = 16 rad/s there
        let cfg = list(space, [0.6, 0.05], &[(0.0, [-0.6, 0.05])]);
        let p = Points::new(&cfg, &arm).unwrap();
        let (mut peak, mut t) = ([0.0f64; 2], 0.0);
        while t < p.leg_duration(0) {
            let r = p.joint(t);
            peak = [peak[0].max(r.qd.x.abs()), peak[1].max(r.qd.y.abs())];
            t += 1e-4;
        }
        let worst = peak[0].max(peak[1]);
        std::println!(
            "past the base: peak joint rates {peak:?} rad/s, {} s",
            p.leg_duration(0)
        );
        // the limit held (without the margin the peak between samples is 1.5e-4 over), and
        // met: the line no slower than the limit needs (within 1 %: the margin's 0.1 % and
        // the 0.1 ms scan's resolution)
        assert!(worst <= w_max[0], "{peak:?}");
        assert!(worst >= w_max[0] * 0.99, "{peak:?}");
        // and longer than the path limit alone would take (1.2 m at 0.8 m/s: under 1.9 s)
        assert!(p.leg_duration(0) > 2.5, "{}", p.leg_duration(0));
        // a line far from the base keeps its path limit
        let cfg = list(space, [1.2, 0.4], &[(0.0, [1.0, 0.8])]);
        let q = Points::new(&cfg, &arm).unwrap();
        let rest_to_rest = Profile::plan(
            &MotionState::rest(0.0),
            0.2f64.hypot(0.4),
            &Limits::new(v, 3.0, 30.0).unwrap(),
        )
        .unwrap()
        .duration();
        assert!((q.leg_duration(0) - rest_to_rest).abs() < 1e-12);
        let e = Points::new(
            &list(
                PointSpace::Task {
                    limits: Limits::new(v, 3.0, 30.0).unwrap(),
                    joint_velocity: [6.0, 0.0],
                    elbow: Elbow::Positive,
                    margin: 0.02,
                },
                [1.2, 0.4],
                &[(0.0, [1.0, 0.8])],
            ),
            &arm,
        )
        .unwrap_err();
        assert_eq!(
            (e.kind, e.field),
            (ErrorKind::NonPositive, "joint_velocity")
        );
    }
}
