//! The `[trajectory]` section: the reference the arm follows.

use firmware_core::trajectory::points::MAX_POINTS;
use serde::{Deserialize, Serialize};

use super::PerJoint;

/// Elbow branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ElbowArg {
    /// sin q2 >= 0.
    #[default]
    Positive,
    /// sin q2 <= 0.
    Negative,
}

/// Where a `points` list's targets are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SpaceArg {
    /// Joint angles, rad.
    #[default]
    Joint,
    /// End-effector positions, m, joined by straight lines.
    Task,
}

/// A `points` target: `{ time = 0.5, target = [0.6, 1.1] }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PointArg {
    /// When it becomes active, s from the start.
    pub time: f64,
    /// Joint angles (rad) or end-effector position (m).
    pub target: [f64; 2],
}

/// Reference trajectory.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(
    deny_unknown_fields,
    tag = "type",
    rename_all = "kebab-case",
    try_from = "TrajectoryTable"
)]
pub enum Trajectory {
    /// Task-space circle.
    Circle {
        /// Centre, m.
        centre: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Period, s.
        period: f64,
        /// Start phase, rad.
        #[serde(default)]
        start_phase: f64,
        /// Ramp-in time, s.
        #[serde(default = "ramp")]
        ramp_time: f64,
        /// Elbow branch.
        #[serde(default)]
        elbow: ElbowArg,
    },
    /// Joint-space step.
    Step {
        /// Start (and hold before `at`), rad.
        from: [f64; 2],
        /// Target, rad.
        to: [f64; 2],
        /// Time of the step, s.
        at: f64,
    },
    /// Joint-space minimum-jerk move.
    MinJerk {
        /// Start, rad.
        from: [f64; 2],
        /// Target, rad.
        to: [f64; 2],
        /// Start time, s.
        start: f64,
        /// Duration, s.
        duration: f64,
    },
    /// Timed targets, each followed with a jerk-limited time-optimal profile from the state
    /// the arm is in when it becomes active (firmware_core::trajectory::points).
    Points {
        /// Joint or task space.
        space: SpaceArg,
        /// Rest before the first point: joint angles (rad) or end-effector position (m).
        from: [f64; 2],
        /// Velocity limit: per joint (rad/s) or along the path (m/s, one value).
        velocity: PerJoint,
        /// Acceleration limit (rad/s² or m/s²).
        acceleration: PerJoint,
        /// Jerk limit (rad/s³ or m/s³).
        jerk: PerJoint,
        /// Joint space: both joints arrive together (default true).
        synchronised: bool,
        /// Task space: the inverse kinematics' branch.
        elbow: ElbowArg,
        /// Task space: each joint's rate limit along the lines, rad/s (default
        /// firmware-core's `JointDesign::velocity_limit`, 0.8 of the no-load speed); a line
        /// that would turn a joint faster moves slower.
        #[serde(skip_serializing_if = "Option::is_none")]
        joint_velocity: Option<[f64; 2]>,
        /// The targets, at most `MAX_POINTS`, their times increasing (the rest of their
        /// checks are firmware-core's `Points::new`, at setup).
        points: Vec<PointArg>,
    },
}

fn ramp() -> f64 {
    1.0
}

/// The `[trajectory]` table as written: every field of every type, so that a wrong value is
/// refused under its own key (serde's internally tagged enums lose the key of a mistyped field),
/// then [`Trajectory`] by its `type`, refusing a missing field or one of another type by name.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TrajectoryTable {
    #[serde(rename = "type")]
    kind: TrajectoryKind,
    centre: Option<[f64; 2]>,
    radius: Option<f64>,
    period: Option<f64>,
    start_phase: Option<f64>,
    ramp_time: Option<f64>,
    elbow: Option<ElbowArg>,
    from: Option<[f64; 2]>,
    to: Option<[f64; 2]>,
    at: Option<f64>,
    start: Option<f64>,
    duration: Option<f64>,
    space: Option<SpaceArg>,
    velocity: Option<PerJoint>,
    acceleration: Option<PerJoint>,
    jerk: Option<PerJoint>,
    synchronised: Option<bool>,
    joint_velocity: Option<[f64; 2]>,
    points: Option<Vec<PointArg>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum TrajectoryKind {
    Circle,
    Step,
    MinJerk,
    Points,
}

impl TryFrom<TrajectoryTable> for Trajectory {
    type Error = String;

    fn try_from(t: TrajectoryTable) -> Result<Self, String> {
        let name = match t.kind {
            TrajectoryKind::Circle => "circle",
            TrajectoryKind::Step => "step",
            TrajectoryKind::MinJerk => "min-jerk",
            TrajectoryKind::Points => "points",
        };
        fn need<T>(v: Option<T>, field: &str, name: &str) -> Result<T, String> {
            v.ok_or_else(|| format!("trajectory.{field}: missing (type = \"{name}\" needs it)"))
        }
        // the fields the type does not take
        let given = [
            ("centre", t.centre.is_some()),
            ("radius", t.radius.is_some()),
            ("period", t.period.is_some()),
            ("start_phase", t.start_phase.is_some()),
            ("ramp_time", t.ramp_time.is_some()),
            ("elbow", t.elbow.is_some()),
            ("from", t.from.is_some()),
            ("to", t.to.is_some()),
            ("at", t.at.is_some()),
            ("start", t.start.is_some()),
            ("duration", t.duration.is_some()),
            ("space", t.space.is_some()),
            ("velocity", t.velocity.is_some()),
            ("acceleration", t.acceleration.is_some()),
            ("jerk", t.jerk.is_some()),
            ("synchronised", t.synchronised.is_some()),
            ("points", t.points.is_some()),
        ];
        let takes: &[&str] = match t.kind {
            TrajectoryKind::Circle => &[
                "centre",
                "radius",
                "period",
                "start_phase",
                "ramp_time",
                "elbow",
            ],
            TrajectoryKind::Step => &["from", "to", "at"],
            TrajectoryKind::MinJerk => &["from", "to", "start", "duration"],
            TrajectoryKind::Points => &[
                "space",
                "from",
                "velocity",
                "acceleration",
                "jerk",
                "synchronised",
                "elbow",
                "points",
            ],
        };
        if let Some((field, _)) = given.iter().find(|(f, g)| *g && !takes.contains(f)) {
            return Err(format!(
                "trajectory.{field}: not a field of type = \"{name}\""
            ));
        }
        Ok(match t.kind {
            TrajectoryKind::Circle => Self::Circle {
                centre: need(t.centre, "centre", name)?,
                radius: need(t.radius, "radius", name)?,
                period: need(t.period, "period", name)?,
                start_phase: t.start_phase.unwrap_or(0.0),
                ramp_time: t.ramp_time.unwrap_or_else(ramp),
                elbow: t.elbow.unwrap_or_default(),
            },
            TrajectoryKind::Step => Self::Step {
                from: need(t.from, "from", name)?,
                to: need(t.to, "to", name)?,
                at: need(t.at, "at", name)?,
            },
            TrajectoryKind::MinJerk => Self::MinJerk {
                from: need(t.from, "from", name)?,
                to: need(t.to, "to", name)?,
                start: need(t.start, "start", name)?,
                duration: need(t.duration, "duration", name)?,
            },
            TrajectoryKind::Points => {
                let space = t.space.unwrap_or_default();
                let task = space == SpaceArg::Task;
                if !task && t.elbow.is_some() {
                    return Err("trajectory.elbow: only for space = \"task\"".into());
                }
                if task && t.synchronised.is_some() {
                    return Err(
                        "trajectory.synchronised: only for space = \"joint\" (a line moves \
                         both joints together)"
                            .into(),
                    );
                }
                if !task && t.joint_velocity.is_some() {
                    return Err(
                        "trajectory.joint_velocity: only for space = \"task\" (in joint space \
                         `velocity` is each joint's)"
                            .into(),
                    );
                }
                // the values' checks are firmware-core's (Limits::new, Points::new, at setup,
                // named there); here what the table's shape decides
                let limit = |v: Option<PerJoint>, field: &str| -> Result<PerJoint, String> {
                    let v = need(v, field, name)?;
                    if let (true, PerJoint::Each(x)) = (task, v) {
                        return Err(format!(
                            "trajectory.{field} = {x:?}: one value along the path in task space"
                        ));
                    }
                    Ok(v)
                };
                let points = need(t.points, "points", name)?;
                if points.is_empty() || points.len() > MAX_POINTS {
                    return Err(format!(
                        "trajectory.points: {} points; a list holds 1 to {MAX_POINTS}",
                        points.len()
                    ));
                }
                let from = need(t.from, "from", name)?;
                Self::Points {
                    space,
                    from,
                    velocity: limit(t.velocity, "velocity")?,
                    acceleration: limit(t.acceleration, "acceleration")?,
                    jerk: limit(t.jerk, "jerk")?,
                    synchronised: t.synchronised.unwrap_or(true),
                    elbow: t.elbow.unwrap_or_default(),
                    joint_velocity: t.joint_velocity,
                    points,
                }
            }
        })
    }
}
