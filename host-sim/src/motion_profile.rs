//! The plot of a `points` reference (`profile.png`): what the drive is asked to follow, beside
//! the limits the planner keeps. In joint space each joint's position, velocity, acceleration
//! and jerk against its `±V`, `±A`, `±J`; in task space the path's speed `|ṗ|`, acceleration
//! `|p̈|` and jerk against the path limits (a straight line's are `|ṡ|`, `|s̈|`, `|s⃛|`).
//! The jerk is the difference quotient of the reference's acceleration over the 1 ms grid.

use firmware_core::arm::Arm;
use nalgebra::Vector2;
use plotters::style::RGBColor;

use crate::output::Staging;
use crate::report::figure;
use crate::runner::setup::Setup;
use crate::scenario::{Scenario, SpaceArg, Trajectory};

/// The plot's time step, s.
const STEP: f64 = 1e-3;

/// Draw `sc`'s `points` reference into `profile.png` (nothing for another trajectory).
pub fn plot(staging: &mut Staging, sc: &Scenario) -> Result<(), String> {
    let Trajectory::Points {
        space,
        velocity,
        acceleration,
        jerk,
        ..
    } = &sc.trajectory
    else {
        return Ok(());
    };
    let path = &staging.path("profile.png");
    let setup = Setup::new(sc)?;
    let r = &setup.reference;
    let n = (sc.simulation.duration / STEP).ceil() as usize;
    let t: Vec<f64> = (0..=n).map(|k| k as f64 * STEP).collect();
    let samples: Vec<_> = t.iter().map(|&t| r.joint(t)).collect();
    let (blue, red) = (RGBColor(30, 60, 200), RGBColor(200, 40, 40));
    let (light_blue, light_red) = (RGBColor(140, 160, 240), RGBColor(240, 150, 150));
    let flat = |y: f64| vec![(0.0, y), (sc.simulation.duration, y)];
    match space {
        SpaceArg::Joint => {
            let of = |f: &dyn Fn(usize, usize) -> f64, j: usize| -> Vec<(f64, f64)> {
                (0..t.len()).map(|k| (t[k], f(k, j))).collect()
            };
            let q = |k: usize, j: usize| samples[k].q[j];
            let qd = |k: usize, j: usize| samples[k].qd[j];
            let qdd = |k: usize, j: usize| samples[k].qdd[j];
            let jerk_at = |k: usize, j: usize| {
                let k1 = (k + 1).min(t.len() - 1);
                if k1 == k {
                    0.0
                } else {
                    (samples[k1].qdd[j] - samples[k].qdd[j]) / STEP
                }
            };
            let limited = |title: &'static str,
                           unit: &'static str,
                           f: &dyn Fn(usize, usize) -> f64,
                           lim: [f64; 2]| {
                (
                    title,
                    "t [s]",
                    unit,
                    vec![
                        ("shoulder", blue, of(f, 0)),
                        ("elbow", red, of(f, 1)),
                        ("shoulder limits", light_blue, flat(lim[0])),
                        ("", light_blue, flat(-lim[0])),
                        ("elbow limits", light_red, flat(lim[1])),
                        ("", light_red, flat(-lim[1])),
                    ],
                    false,
                )
            };
            figure(
                path,
                (1000, 1200),
                &[
                    (
                        "Joint reference",
                        "t [s]",
                        "q_d [rad]",
                        vec![("shoulder", blue, of(&q, 0)), ("elbow", red, of(&q, 1))],
                        false,
                    ),
                    limited("Velocity", "qd_d [rad/s]", &qd, velocity.values()),
                    limited(
                        "Acceleration",
                        "qdd_d [rad/s^2]",
                        &qdd,
                        acceleration.values(),
                    ),
                    limited("Jerk", "[rad/s^3]", &jerk_at, jerk.values()),
                ],
            )?;
        }
        SpaceArg::Task => {
            let arm: Arm<f64> = setup.arm;
            let task: Vec<(Vector2<f64>, Vector2<f64>)> = samples
                .iter()
                .map(|s| {
                    let jac = arm.jacobian(&s.q);
                    (
                        jac * s.qd,
                        jac * s.qdd + arm.jacobian_rate(&s.q, &s.qd) * s.qd,
                    )
                })
                .collect();
            let speed: Vec<_> = (0..t.len()).map(|k| (t[k], task[k].0.norm())).collect();
            let accel: Vec<_> = (0..t.len()).map(|k| (t[k], task[k].1.norm())).collect();
            let jerk_path: Vec<_> = (0..t.len().saturating_sub(1))
                .map(|k| (t[k], (task[k + 1].1 - task[k].1).norm() / STEP))
                .collect();
            let p: Vec<_> = samples
                .iter()
                .map(|s| {
                    let x = arm.forward_kinematics(&s.q);
                    (x.x, x.y)
                })
                .collect();
            let lim = |v: &crate::scenario::PerJoint| v.values()[0];
            figure(
                path,
                (1000, 1200),
                &[
                    (
                        "End-effector path",
                        "x [m]",
                        "y [m]",
                        vec![("reference", blue, p)],
                        true,
                    ),
                    (
                        "Path speed",
                        "t [s]",
                        "|pd_d| [m/s]",
                        vec![
                            ("speed", blue, speed),
                            ("limit", light_red, flat(lim(velocity))),
                        ],
                        false,
                    ),
                    (
                        "Path acceleration",
                        "t [s]",
                        "|pdd_d| [m/s^2]",
                        vec![
                            ("acceleration", blue, accel),
                            ("limit", light_red, flat(lim(acceleration))),
                        ],
                        false,
                    ),
                    (
                        "Path jerk",
                        "t [s]",
                        "[m/s^3]",
                        vec![
                            ("jerk", blue, jerk_path),
                            ("limit", light_red, flat(lim(jerk))),
                        ],
                        false,
                    ),
                ],
            )?;
        }
    }
    Ok(())
}
