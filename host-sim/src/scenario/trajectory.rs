//! The `[trajectory]` section: the reference the arm follows.

use serde::{Deserialize, Serialize};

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

/// Reference trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, tag = "type", rename_all = "kebab-case")]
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
}

fn ramp() -> f64 {
    1.0
}
