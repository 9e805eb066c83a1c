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
//!   workspace with the margin, its closest approach to the base included.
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
use crate::arm::{Arm, ArmScalar, positive};
use crate::error::{ConfigError, ErrorKind};

/// The most points a list holds.
pub const MAX_POINTS: usize = 8;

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
    /// The joint angles at `from`, held should the inverse kinematics ever fail by rounding.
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

impl<T: ArmScalar> Points<T> {
    /// Validate and plan. Errors (within `points` for a point's fields): `OutOfRange("count")`
    /// outside `1..=MAX_POINTS`; `NonFinite("start")`, `NonFinite("target")`,
    /// `NonFinite("time")`, `Negative("time")`, `OutOfRange("time")` for a time not after the
    /// one before; the limits' own (within `shoulder`, `elbow` or `limits`); in task space
    /// `OutOfRange("start")` or `OutOfRange("target")` for a point or a line closer than the
    /// margin to the workspace's boundaries, `NonPositive("margin")`.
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
                elbow,
                margin,
            } => {
                let limits = limits.validated().map_err(|e| e.within("limits"))?;
                let margin = positive(margin, "margin")?;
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
                    let profile = Profile::plan(&MotionState::rest(T::zero()), length, &limits)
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
}
