//! Experiments instead of the scenario's trajectory: a reference signal on one loop of one joint
//! while the other joint holds its position (the runs of `servo-sim tune` and `identify`).

use firmware_core::cascade::Setpoint;
use firmware_core::joint::Joint;

use super::Runner;
use crate::scenario::{LoopKind, Scenario, Structure};

/// A reference signal on one loop of one joint (A, rad/s, or rad from the start position), the
/// other joint holding its position: the experiments of `servo-sim tune` and `identify`.
pub struct Excitation {
    /// The joint.
    pub joint: Joint,
    /// The loop the signal drives.
    pub loop_kind: LoopKind,
    /// The reference at time t (s).
    pub signal: Box<dyn Fn(f64) -> f64>,
}

/// A step on one loop of one joint, the other joint holding its position: the experiment
/// `servo-sim tune` optimises.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepExperiment {
    /// The joint.
    pub joint: Joint,
    /// The loop whose reference steps.
    pub loop_kind: LoopKind,
    /// Step size: A, rad/s or rad.
    pub size: f64,
    /// Time of the step, s.
    pub at: f64,
}

impl Runner {
    /// As [`Runner::new`], but instead of the scenario's trajectory run a step on one loop of
    /// one joint (cascade structure) while the other joint holds its starting position.
    pub fn with_step(scenario: &Scenario, step: StepExperiment) -> Result<Self, String> {
        if !step.size.is_finite() || !step.at.is_finite() {
            return Err(format!(
                "step experiment: size {} at {}",
                step.size, step.at
            ));
        }
        let StepExperiment {
            joint,
            loop_kind,
            size,
            at,
        } = step;
        Self::with_excitation(
            scenario,
            Excitation {
                joint,
                loop_kind,
                signal: Box::new(move |t| if t >= at { size } else { 0.0 }),
            },
        )
    }

    /// As [`Runner::new`], but drive one loop of one joint with `e.signal(t)` (cascade
    /// structure; evaluated at the position rate) while the other joint holds its position.
    pub fn with_excitation(scenario: &Scenario, e: Excitation) -> Result<Self, String> {
        let mut sc = scenario.clone();
        sc.control.structure = Structure::Cascade;
        Self::build(&sc, Some(e))
    }

    /// The experiment's setpoints at `t` (position rate).
    pub(super) fn experiment_setpoints(&mut self, t: f64) {
        let Some(e) = &self.experiment else { return };
        let on = (e.signal)(t) as f32;
        let hold = |q: f32| Setpoint {
            position: q,
            ..Setpoint::default()
        };
        let origin = self.design.origin;
        let mut sp = [hold(origin[0]), hold(origin[1])];
        *e.joint.of_mut(&mut sp) = match e.loop_kind {
            LoopKind::Current => Setpoint {
                current: on,
                ..Setpoint::default()
            },
            LoopKind::Velocity => Setpoint {
                velocity: on,
                ..Setpoint::default()
            },
            LoopKind::Position => hold(e.joint.of(&origin) + on),
        };
        self.setpoints = sp;
    }
}
