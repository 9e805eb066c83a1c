//! From a [`Scenario`] to what a run needs: firmware-core's [`ArmDesign`] (the drive, as a
//! board would describe itself, validated and derived by [`ArmDesign::config`]), the plant's
//! joints and arm, and the true reference in f64. A refused design is reported as the
//! scenario's own field, from the [`DesignError`]'s typed [`Part`] and joint.

use firmware_core::arm::Arm;
use firmware_core::design::{
    ArmDesign, Bandwidths, CIRCLE_MARGIN, Compensation, DesignError, IdealGains, JointDesign,
    LinkEncoderDesign, Loop, LoopGains, Part, velocity_limit,
};
use firmware_core::error::ErrorKind;
use firmware_core::estimate::{TrackingPll, resolved_angle, ulp};
use firmware_core::friction::adaptation::LevelAdaptationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::joint::Joint;
use firmware_core::servo::{ArmServoConfig, Structure};
use firmware_core::trajectory::points::{MAX_POINTS, PointSpace, PointsConfig, Waypoint};
use firmware_core::trajectory::scurve::Limits;
use firmware_core::trajectory::{CircleParams, Reference, ReferenceConfig, Step};
use firmware_core::{ConfigError, arm::kinematics::Elbow};
use nalgebra::Vector2;
use serde::Serialize;

use crate::plant::arm_plant::JointPlant;
use crate::plant::deviation::{MAX_PAYLOAD, gravity, model_arm, with_payload};
use crate::scenario::{
    CompensationKind, ElbowArg, FrictionSet, LoopKind, Placement, PositionFeedback, Scenario,
    SpaceArg, Structure as Sc, Trajectory,
};

/// A scenario translated: the drive's design and configuration, the plant, the truth.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The drive as described to firmware-core (what a PIL drive is sent).
    pub design: ArmDesign,
    /// [`ArmDesign::config`] of it.
    pub config: ArmServoConfig,
    /// The plant's arm (links only; the plant adds its rotors), f64.
    pub arm: Arm<f64>,
    /// The plant's joints (motor, true friction, cogging, thermal).
    pub joints: [JointPlant; 2],
    /// The plant's true friction per joint.
    pub truth_friction: [Option<LugreParams>; 2],
    /// The reference evaluated in f64: the truth errors are measured against.
    pub reference: Reference<f64>,
}

impl Setup {
    /// Translate and validate `sc` (the simulator's own fields are [`Scenario::validate`]'s).
    pub fn new(sc: &Scenario) -> Result<Self, String> {
        sc.plant.validate()?;
        let payload = sc.control.payload;
        if !(payload.is_finite() && (0.0..=MAX_PAYLOAD).contains(&payload)) {
            return Err(format!(
                "control.payload = {payload}: must be in [0, {MAX_PAYLOAD}] kg"
            ));
        }
        // the drive's arm: the scenario's with the payload it is told of
        let arm = with_payload(&model_arm(&sc.arm)?, payload, gravity(&sc.arm))?;
        let motors = Joint::ALL.map(|j| sc.motor.params(j));
        let reference64 = reference_config(sc);
        let tau = std::f64::consts::TAU;
        let c = &sc.control;
        let hz = |f: f64| (tau * f) as f32;
        let velocity_period = sc.simulation.tick * f64::from(sc.simulation.velocity_divider);
        let placed = |placement: Placement, h: f64| -> Result<_, String> {
            Ok([
                sc.filters.joint(Joint::Shoulder, placement, h)?,
                sc.filters.joint(Joint::Elbow, placement, h)?,
            ])
        };
        let filters = placed(Placement::VelocityOutput, velocity_period)?;
        let current_filters = placed(Placement::CurrentReference, sc.simulation.tick)?;
        let joint =
            |j: Joint| JointDesign {
                motor: *j.of(&motors),
                bus_voltage: sc.motor.bus_voltage as f32,
                current_limit: sc.motor.current_limit.get(j) as f32,
                current_sense_range: sc.sensors.current_range.get(j) as f32,
                bandwidth: Bandwidths {
                    current: hz(c.current_bandwidth_hz),
                    velocity: hz(c.velocity_bandwidth_hz),
                    position: hz(c.position_bandwidth_hz),
                },
                gains: gains(sc, j),
                following_error: c.following_error.get(j) as f32,
                position_limits: {
                    let l = c.position_limit.get(j) as f32;
                    (-l, l)
                },
                encoder_counts: sc.sensors.encoder_counts.get(j),
                friction: None,
                thermal: None,
                filters: *j.of(&filters),
                current_filters: *j.of(&current_filters),
                disturbance_observer: c.disturbance_observer_hz.map(hz),
                link_encoder: sc.sensors.link_encoder_counts.get(j).map(|counts| {
                    LinkEncoderDesign {
                        counts_per_rev: counts,
                        closes_position_loop: c.position_feedback.get(j) == PositionFeedback::Link,
                    }
                }),
            };
        let arm32 = Arm::from_coefficients(
            arm.coefficients().map(|x| x as f32),
            arm.gravity_coefficients().map(|x| x as f32),
            arm.lengths().map(|x| x as f32),
        )
        .map_err(|e| format!("arm.{}: {e}", e.field))?;
        let mut design = ArmDesign {
            tick_period: sc.simulation.tick as f32,
            velocity_divider: sc.simulation.velocity_divider,
            position_divider: sc.simulation.position_divider,
            joints: Joint::ALL.map(joint),
            arm: arm32,
            structure: match c.structure {
                Sc::Cascade => Structure::Cascade,
                Sc::ComputedTorque => Structure::ComputedTorque,
            },
            computed_torque_bandwidth: hz(c.computed_torque_bandwidth_hz),
            compensation: match sc.friction.compensation {
                CompensationKind::None => Compensation::None,
                CompensationKind::Static => Compensation::Static,
                CompensationKind::Lugre => Compensation::Lugre {
                    observer_gain: sc.friction.observer_gain as f32,
                    adaptation: sc.friction.adaptation.map(|a| LevelAdaptationConfig {
                        gain: a.gain as f32,
                        lambda: a.lambda as f32,
                        max: a.max as f32,
                        initial: a.initial as f32,
                    }),
                },
            },
            pll_bandwidth: c.pll_bandwidth as f32,
            origin: [0.0; 2],
            reference: reference64.map(|x| x as f32),
        };
        // the stiff set's damping is designed for the velocity loop's inertia
        let inertia = design
            .joint_inertia()
            .map_err(|error| describe(&at(Part::Arm, error), sc))?;
        let truth = Joint::ALL.map(|j| {
            sc.plant
                .friction(j, friction_params(sc.friction.plant, *j.of(&inertia)))
        });
        let model_set = sc.friction.model.unwrap_or(match sc.friction.plant {
            FrictionSet::None => FrictionSet::Stiff,
            s => s,
        });
        for j in Joint::ALL {
            if let Some(p) = &c.thermal {
                let model = sc.motor.thermal.map(|t| t.get(j));
                j.of_mut(&mut design.joints).thermal = Some(p.get(j).config(model.as_ref())?);
            }
            j.of_mut(&mut design.joints).friction =
                match sc.friction.identified.iter().find(|f| f.joint == j) {
                    Some(f) => Some(f.params()),
                    None => friction_params(model_set, *j.of(&inertia)),
                };
        }
        let plant_arm = arm
            .with_reflected_inertia(motors.map(|m| f64::from(m.reflected_inertia())))
            .map_err(|error| describe(&at(Part::Arm, error), sc))?;
        let reference = Reference::new(&reference64, &plant_arm)
            .map_err(|error| describe(&at(Part::Reference, error), sc))?;
        // the drive's motors as identified, where the scenario gives them (the plant and the
        // friction sets keep the true ones)
        for j in Joint::ALL {
            j.of_mut(&mut design.joints).motor = sc.motor.drive_params(j);
        }
        let r0 = reference.joint(0.0);
        design.origin = [r0.q.x as f32, r0.q.y as f32];
        let config = design.config().map_err(|e| describe(&e, sc))?;
        // the true arm: the drive's with the plant's departures
        let arm = sc.plant.arm(&sc.arm, payload)?;
        Ok(Self {
            design,
            config,
            arm,
            joints: Joint::ALL.map(|j| JointPlant {
                motor: *j.of(&motors),
                friction: *j.of(&truth),
                cogging: sc.motor.cogging.map(|c| c.get(j)),
                thermal: sc.motor.thermal.map(|t| t.get(j)),
                hard_stop: None,
                compliance: sc.compliance.get(j),
            }),
            truth_friction: truth,
            reference,
        })
    }
}

/// An arm-wide design error.
const fn at(part: Part, error: ConfigError) -> DesignError {
    DesignError {
        joint: None,
        part,
        error,
    }
}

/// Each joint's velocity limit, rad/s (firmware-core's [`velocity_limit`] of the drive's motor
/// at the bus): a task-space line's joint-rate limit where the scenario gives none.
///
/// A motor that gives no usable limit (a negative gear ratio gives a negative one) is refused
/// by the design's own checks, naming its field; the default here must not be what is
/// refused first, so it is the limit's magnitude, and the largest f64 where that is not
/// finite and > 0.
fn velocity_limits(sc: &Scenario) -> [f64; 2] {
    Joint::ALL.map(|j| {
        let limit = f64::from(velocity_limit(
            &sc.motor.drive_params(j),
            sc.motor.bus_voltage as f32,
        ))
        .abs();
        if limit.is_finite() && limit > 0.0 {
            limit
        } else {
            f64::MAX
        }
    })
}

/// The trajectory as firmware-core's reference, in f64 (a circle keeps [`CIRCLE_MARGIN`]).
fn reference_config(sc: &Scenario) -> ReferenceConfig<f64> {
    let v = |a: [f64; 2]| Vector2::new(a[0], a[1]);
    match sc.trajectory {
        Trajectory::Circle {
            centre,
            radius,
            period,
            start_phase,
            ramp_time,
            elbow,
        } => ReferenceConfig::Circle(CircleParams {
            centre,
            radius,
            period,
            start_phase,
            ramp_time,
            elbow: elbow_of(elbow),
            margin: f64::from(CIRCLE_MARGIN),
        }),
        Trajectory::Step { from, to, at } => ReferenceConfig::Step(Step {
            from: v(from),
            to: v(to),
            at,
        }),
        Trajectory::MinJerk {
            from,
            to,
            start,
            duration,
        } => ReferenceConfig::MinimumJerk {
            from: v(from),
            to: v(to),
            start,
            duration,
        },
        Trajectory::Points {
            space,
            from,
            velocity,
            acceleration,
            jerk,
            synchronised,
            elbow,
            joint_velocity,
            ref points,
        } => {
            let limits = |j: usize| Limits {
                velocity: velocity.values()[j],
                acceleration: acceleration.values()[j],
                jerk: jerk.values()[j],
            };
            let mut list = [Waypoint {
                time: 0.0,
                target: [0.0; 2],
            }; MAX_POINTS];
            for (w, p) in list.iter_mut().zip(points) {
                *w = Waypoint {
                    time: p.time,
                    target: p.target,
                };
            }
            ReferenceConfig::Points(PointsConfig {
                start: from,
                space: match space {
                    SpaceArg::Joint => PointSpace::Joint {
                        limits: [limits(0), limits(1)],
                        synchronised,
                    },
                    SpaceArg::Task => PointSpace::Task {
                        limits: limits(0),
                        joint_velocity: joint_velocity.unwrap_or_else(|| velocity_limits(sc)),
                        elbow: elbow_of(elbow),
                        margin: f64::from(CIRCLE_MARGIN),
                    },
                },
                points: list,
                count: points.len().min(MAX_POINTS),
            })
        }
    }
}

/// The scenario's elbow branch as firmware-core's.
const fn elbow_of(e: ElbowArg) -> Elbow {
    match e {
        ElbowArg::Positive => Elbow::Positive,
        ElbowArg::Negative => Elbow::Negative,
    }
}

/// The scenario's loop kind as firmware-core's.
pub const fn design_loop(k: LoopKind) -> Loop {
    match k {
        LoopKind::Current => Loop::Current,
        LoopKind::Velocity => Loop::Velocity,
        LoopKind::Position => Loop::Position,
    }
}

/// Joint `j`'s gain overrides (a later entry for the same loop replaces an earlier one; the
/// identified friction sets take the first entry per joint).
fn gains(sc: &Scenario, j: Joint) -> LoopGains {
    let mut g = LoopGains::default();
    for o in sc.gains.iter().filter(|o| o.joint == j) {
        *g.get_mut(design_loop(o.loop_kind)) = Some(IdealGains {
            kp: o.kp as f32,
            ti: o.ti.map(|t| t as f32),
            td: o.td as f32,
            setpoint_weight: o.setpoint_weight.map(|w| w as f32),
        });
    }
    g
}

/// The friction set as LuGre parameters (`inertia`: the joint inertia the `stiff` set's
/// damping is designed for, kg m²).
pub fn friction_params(set: FrictionSet, inertia: f32) -> Option<LugreParams> {
    match set {
        FrictionSet::None => None,
        FrictionSet::Paper => Some(LugreParams::PAPER_JOINT),
        FrictionSet::Stiff => Some(LugreParams::stiff_joint(inertia)),
    }
}

/// `section.field` of a scenario section, as written.
fn value_of(section: &impl Serialize, field: &str) -> Option<String> {
    toml::Value::try_from(section)
        .ok()?
        .get(field)
        .map(|v| v.to_string())
}

/// A `points` list's refusal as the point it came from: the first list prefix the reference
/// refuses ends at it.
fn describe_points(e: &DesignError, sc: &Scenario) -> String {
    let field = e.error.field;
    let requirement = e.error.kind.requirement();
    let (
        Trajectory::Points {
            from,
            points,
            velocity,
            acceleration,
            jerk,
            ..
        },
        ReferenceConfig::Points(mut cfg),
    ) = (&sc.trajectory, reference_config(sc))
    else {
        return format!("trajectory.{field}: {requirement}");
    };
    let margin = format!(
        " (each point, and the line to it, must stay {} cm inside the workspace)",
        CIRCLE_MARGIN * 100.0
    );
    let out_of_reach = if e.error.kind == ErrorKind::OutOfRange {
        margin.as_str()
    } else {
        ""
    };
    match field {
        "start" => return format!("trajectory.from = {from:?}: {requirement}{out_of_reach}"),
        "velocity" | "acceleration" | "jerk" => {
            let values = match field {
                "velocity" => velocity,
                "acceleration" => acceleration,
                _ => jerk,
            }
            .values();
            let value = match e.error.scope {
                Some("elbow") => values[1],
                _ => values[0],
            };
            return format!("trajectory.{field} = {value}: {requirement}");
        }
        "joint_velocity" => {
            if let PointSpace::Task { joint_velocity, .. } = cfg.space {
                return format!("trajectory.joint_velocity = {joint_velocity:?}: {requirement}");
            }
        }
        _ => {}
    }
    let first = model_arm(&sc.arm).ok().and_then(|arm| {
        (1..=cfg.count).find(|&n| {
            cfg.count = n;
            Reference::new(&ReferenceConfig::Points(cfg), &arm).is_err()
        })
    });
    match first.and_then(|n| points.get(n - 1).map(|p| (n - 1, p))) {
        Some((i, p)) if field == "target" => format!(
            "trajectory.points[{i}].target = {:?}: {requirement}{out_of_reach}",
            p.target
        ),
        Some((i, p)) if field == "time" && e.error.kind == ErrorKind::OutOfRange && i > 0 => {
            format!(
                "trajectory.points[{i}].time = {}: must be after the point before ({})",
                p.time,
                points[i - 1].time
            )
        }
        Some((i, p)) if field == "time" => {
            format!("trajectory.points[{i}].time = {}: {requirement}", p.time)
        }
        Some((i, _)) => format!("trajectory.points[{i}]: {}", e.error),
        None => format!("trajectory: {}", e.error),
    }
}

/// A design error as the scenario field it came from: `path = value: requirement`.
fn describe(e: &DesignError, sc: &Scenario) -> String {
    let field = e.error.field;
    let c = &sc.control;
    let s = &sc.simulation;
    let first = |pred: &dyn Fn(usize) -> bool, n: usize| (0..n).find(|&k| pred(k));
    let (path, value): (String, Option<String>) = match e.part {
        Part::TickPeriod => ("simulation.tick".into(), Some(s.tick.to_string())),
        Part::VelocityDivider => (
            "simulation.velocity_divider".into(),
            Some(s.velocity_divider.to_string()),
        ),
        Part::PositionDivider => (
            "simulation.position_divider".into(),
            Some(s.position_divider.to_string()),
        ),
        Part::Motor => match e
            .joint
            .and_then(|j| sc.motor.identified.get(j).map(|m| (j, m)))
        {
            Some((j, m)) => (format!("motor.identified.{j}.{field}"), value_of(&m, field)),
            None => (format!("motor.{field}"), value_of(&sc.motor, field)),
        },
        Part::BusVoltage => (
            "motor.bus_voltage".into(),
            Some(sc.motor.bus_voltage.to_string()),
        ),
        Part::CurrentLimit => (
            "motor.current_limit".into(),
            Some(sc.motor.current_limit.to_string()),
        ),
        Part::Bandwidth(l) => {
            let (name, v) = match l {
                Loop::Current => ("current", c.current_bandwidth_hz),
                Loop::Velocity => ("velocity", c.velocity_bandwidth_hz),
                Loop::Position => ("position", c.position_bandwidth_hz),
            };
            (format!("control.{name}_bandwidth_hz"), Some(v.to_string()))
        }
        Part::Gains(l) => {
            let is = |k: usize| {
                Some(sc.gains[k].joint) == e.joint && design_loop(sc.gains[k].loop_kind) == l
            };
            match (0..sc.gains.len()).rev().find(|&k| is(k)) {
                Some(k) => (format!("gains[{k}].{field}"), value_of(&sc.gains[k], field)),
                None => ("gains".into(), None),
            }
        }
        Part::EncoderCounts => (
            "sensors.encoder_counts".into(),
            Some(sc.sensors.encoder_counts.to_string()),
        ),
        Part::CurrentSenseRange => {
            let j = e.joint.unwrap_or(Joint::Shoulder);
            return format!(
                "sensors.current_range = {}: must exceed the instant over-current trip, {} \
                 motor.current_limit = {} A ({j}), or a saturated reading hides the over-current",
                sc.sensors.current_range,
                firmware_core::design::CURRENT_TRIP_RATIO,
                f64::from(firmware_core::design::CURRENT_TRIP_RATIO)
                    * sc.motor.current_limit.get(j)
            );
        }
        Part::FollowingError => (
            "control.following_error".into(),
            Some(c.following_error.to_string()),
        ),
        Part::PositionLimits if e.error.kind == ErrorKind::OutOfRange => {
            let j = e.joint.unwrap_or(Joint::Shoulder);
            let rpc = std::f32::consts::TAU
                / (sc.sensors.encoder_counts.get(j) as f32 * sc.motor.gear_ratio.get(j) as f32);
            let value =
                value_of(c, "position_limit").unwrap_or_else(|| c.position_limit.to_string());
            let joint = if value.starts_with('[') {
                format!(" ({j})")
            } else {
                String::new()
            };
            return format!(
                "control.position_limit = {value}{joint}: must be below {} rad, where the f32 \
                 joint angle still resolves one encoder count ({rpc:.3e} rad, from \
                 sensors.encoder_counts = {} and motor.gear_ratio = {})",
                resolved_angle(rpc),
                sc.sensors.encoder_counts.get(j),
                sc.motor.gear_ratio.get(j)
            );
        }
        Part::PositionLimits => (
            "control.position_limit".into(),
            Some(c.position_limit.to_string()),
        ),
        Part::Friction => {
            let ids = &sc.friction.identified;
            match first(&|k| Some(ids[k].joint) == e.joint, ids.len()) {
                Some(k) => (
                    format!("friction.identified[{k}].{field}"),
                    value_of(&ids[k], field),
                ),
                None => {
                    return format!(
                        "friction.model = {:?}: {} {} (its parameters scale with the joint's \
                         inertia: motor.rotor_inertia = {}, motor.gear_ratio = {})",
                        sc.friction.plant,
                        field,
                        e.error.kind.requirement(),
                        sc.motor.rotor_inertia,
                        sc.motor.gear_ratio
                    );
                }
            }
        }
        Part::Arm => {
            return format!(
                "arm.{field}: {} (the arm model with each rotor's reflected inertia N^2 Jm, \
                 motor.gear_ratio = {} and motor.rotor_inertia = {})",
                e.error.kind.requirement(),
                sc.motor.gear_ratio,
                sc.motor.rotor_inertia
            );
        }
        Part::ComputedTorqueBandwidth => (
            "control.computed_torque_bandwidth_hz".into(),
            Some(c.computed_torque_bandwidth_hz.to_string()),
        ),
        Part::LinkEncoder => {
            let j = e.joint.unwrap_or(Joint::Shoulder);
            let counts = sc.sensors.link_encoder_counts.get(j).unwrap_or(0);
            if field == "position_limits" {
                let rpc = std::f32::consts::TAU / counts as f32;
                return format!(
                    "sensors.link_encoder_counts.{j} = {counts}: a count of {rpc:.3e} rad is \
                     finer than the f32 joint angle resolves at control.position_limit = {} \
                     (at most {:.0} counts per revolution there; or lower the limit below {} \
                     rad)",
                    c.position_limit.get(j),
                    std::f64::consts::TAU / f64::from(ulp(c.position_limit.get(j) as f32)),
                    resolved_angle(rpc),
                );
            }
            (
                format!("sensors.link_encoder_counts.{j}"),
                Some(counts.to_string()),
            )
        }
        Part::ObserverGain => (
            "friction.observer_gain".into(),
            Some(sc.friction.observer_gain.to_string()),
        ),
        Part::Thermal => {
            let p = c.thermal.map(|t| t.get(e.joint.unwrap_or(Joint::Shoulder)));
            let own = p.and_then(|p| value_of(&p, field));
            // a model field the table leaves to [motor.thermal] is named there
            let plant = match field {
                "thermal_resistance" => Some("resistance"),
                "heat_capacity" => Some("capacitance"),
                "ambient" | "reference_temperature" => Some("ambient"),
                "alpha" => Some("alpha"),
                _ => None,
            };
            match (own, plant, sc.motor.thermal) {
                (None, Some(name), Some(t)) => (
                    format!("motor.thermal.{name}"),
                    value_of(&t.get(e.joint.unwrap_or(Joint::Shoulder)), name),
                ),
                (own, _, _) => (format!("control.thermal.{field}"), own),
            }
        }
        Part::Adaptation => (
            format!("friction.adaptation.{field}"),
            sc.friction.adaptation.and_then(|a| value_of(&a, field)),
        ),
        Part::PllBandwidth if e.error.kind == ErrorKind::OutOfRange => {
            return format!(
                "control.pll_bandwidth = {}: must be at most {} rad/s (half the tick rate)",
                c.pll_bandwidth,
                TrackingPll::max_bandwidth(s.tick as f32)
            );
        }
        Part::PllBandwidth => (
            "control.pll_bandwidth".into(),
            Some(c.pll_bandwidth.to_string()),
        ),
        Part::Reference if matches!(sc.trajectory, Trajectory::Points { .. }) => {
            return describe_points(e, sc);
        }
        Part::Reference => {
            let hint = if e.error.kind == ErrorKind::OutOfRange {
                format!(
                    " (the circle must stay {} cm inside the workspace)",
                    CIRCLE_MARGIN * 100.0
                )
            } else {
                String::new()
            };
            let v = value_of(&sc.trajectory, field).map_or(String::new(), |v| format!(" = {v}"));
            return format!(
                "trajectory.{field}{v}: {}{hint}",
                e.error.kind.requirement()
            );
        }
        // the simulator's own constants, or a loop the bandwidths and tick cannot realise:
        // name every input the drive's loops are derived from
        _ => {
            let joint = e.joint.map_or(String::new(), |j| format!(" ({j} drive)"));
            let m = &sc.motor;
            return format!(
                "control{joint}: {}; the loops are derived from motor.resistance = {}, \
                 motor.inductance = {}, motor.torque_constant = {}, motor.back_emf_constant = {}, \
                 motor.rotor_inertia = {}, motor.gear_ratio = {}, motor.bus_voltage = {}, \
                 control.current_bandwidth_hz = {}, control.velocity_bandwidth_hz = {}, \
                 control.position_bandwidth_hz = {}, simulation.tick = {}, \
                 simulation.velocity_divider = {}, simulation.position_divider = {}",
                e.error,
                m.resistance,
                m.inductance,
                m.torque_constant,
                m.back_emf_constant,
                m.rotor_inertia,
                m.gear_ratio,
                m.bus_voltage,
                c.current_bandwidth_hz,
                c.velocity_bandwidth_hz,
                c.position_bandwidth_hz,
                s.tick,
                s.velocity_divider,
                s.position_divider
            );
        }
    };
    let joint = match (e.joint, &value) {
        (Some(j), Some(v)) if v.starts_with('[') => format!(" ({j})"),
        _ => String::new(),
    };
    match value {
        Some(v) => format!("{path} = {v}{joint}: {}", e.error.kind.requirement()),
        None => format!("{path}: {}", e.error.kind.requirement()),
    }
}

#[cfg(test)]
mod tests {
    use crate::scenario::{DEFAULT_TOML, Scenario};

    /// `control.payload` is in the drive's model and in the plant; `plant.payload` in the
    /// plant only. 2 kg at the tip of the paper arm's 1 m links add 2 * 9.8 * 1 N m to each
    /// gravity term (SPEC section 2: g1 = 74.48, g2 = 6.174 N m).
    #[test]
    fn a_told_payload_is_in_the_drive_and_the_plant_an_untold_one_in_the_plant_only() {
        let mut sc = Scenario::default_scenario();
        sc.control.payload = 2.0;
        let told = super::Setup::new(&sc).unwrap();
        sc.control.payload = 0.0;
        sc.plant.payload = 2.0;
        let untold = super::Setup::new(&sc).unwrap();
        let plant = |s: &super::Setup| s.arm.gravity_coefficients();
        let drive = |s: &super::Setup| s.design.arm.gravity_coefficients().map(f64::from);
        let loaded = [74.48 + 19.6, 6.174 + 19.6];
        for k in 0..2 {
            assert!(
                (plant(&told)[k] - loaded[k]).abs() < 1e-9,
                "{:?}",
                plant(&told)
            );
            assert!(
                (drive(&told)[k] - loaded[k]).abs() < 1e-4,
                "{:?}",
                drive(&told)
            );
            assert!(
                (plant(&untold)[k] - loaded[k]).abs() < 1e-9,
                "{:?}",
                plant(&untold)
            );
        }
        assert!(
            (drive(&untold)[0] - 74.48).abs() < 1e-4 && (drive(&untold)[1] - 6.174).abs() < 1e-4
        );
    }

    /// The default scenario with `from` replaced by `to`, refused with exactly `message`.
    fn refused(from: &str, to: &str, message: &str) {
        assert!(DEFAULT_TOML.contains(from), "{from}");
        let e = Scenario::from_toml(&DEFAULT_TOML.replace(from, to)).unwrap_err();
        assert_eq!(e, message);
    }

    #[test]
    fn design_errors_come_back_as_the_scenario_field_and_value() {
        refused(
            "resistance = 0.6",
            "resistance = [0.6, -0.6]",
            "motor.resistance = [0.6, -0.6] (elbow): must be finite and > 0",
        );
        refused(
            "current_limit = 20.0",
            "current_limit = 0.0",
            "motor.current_limit = 0: must be finite and > 0",
        );
        refused(
            "pll_bandwidth = 1000.0",
            "pll_bandwidth = 20000.0",
            "control.pll_bandwidth = 20000: must be at most 10000 rad/s (half the tick rate)",
        );
        refused(
            "radius = 0.25",
            "radius = -0.25",
            "trajectory.radius = -0.25: must be finite and > 0",
        );
        refused(
            "radius = 0.25",
            "radius = 0.9",
            "trajectory.radius = 0.9: is out of range (the circle must stay 2 cm inside the workspace)",
        );
        // f32 resolves one count of 16384 x 100 (3.835e-6 rad) below 64 rad only
        refused(
            "[control]\n",
            "[control]\nposition_limit = 64.0\n",
            "control.position_limit = 64.0: must be below 64 rad, where the f32 joint angle \
             still resolves one encoder count (3.835e-6 rad, from sensors.encoder_counts = 16384 and \
             motor.gear_ratio = 100)",
        );
        refused(
            "[control]\n",
            "[control]\nposition_limit = [10.0, 100.0]\n",
            "control.position_limit = [10.0, 100.0] (elbow): must be below 64 rad, where the f32 \
             joint angle still resolves one encoder count (3.835e-6 rad, from sensors.encoder_counts = 16384 and \
             motor.gear_ratio = 100)",
        );
        refused(
            "lambda = 30.0",
            "lambda = -30.0",
            "friction.adaptation.lambda = -30.0: must be finite and >= 0",
        );
        refused(
            "velocity_bandwidth_hz = 50.0",
            "velocity_bandwidth_hz = nan",
            "control.velocity_bandwidth_hz = NaN: must be finite",
        );
        // no sentinel: an integral time of NaN is refused, not read as "no integral action"
        refused(
            "[sensors]",
            "[[gains]]\njoint = 1\nloop = \"position\"\nkp = 20.0\nti = nan\n\n[sensors]",
            "gains[0].ti = nan: must be finite",
        );
    }

    #[test]
    fn a_link_encoder_is_refused_naming_its_field_and_value() {
        refused(
            "[sensors]\n",
            "[sensors]\nlink_encoder_counts = { elbow = 0 }\n",
            "sensors.link_encoder_counts.elbow = 0: must be >= 1",
        );
        refused(
            "[control]\n",
            "[control]\nposition_feedback = [\"motor\", \"link\"]\n",
            "control.position_feedback = [\"motor\", \"link\"]: the elbow's position loop on \
             the link needs sensors.link_encoder_counts.elbow",
        );
        // 2^24 counts: 3.7e-7 rad, finer than f32 resolves at 10 rad (9.5e-7 rad)
        refused(
            "[sensors]\n",
            "[sensors]\nlink_encoder_counts = { elbow = 16777216 }\n",
            "sensors.link_encoder_counts.elbow = 16777216: a count of 3.745e-7 rad is finer \
             than the f32 joint angle resolves at control.position_limit = 10 (at most 6588397 \
             counts per revolution there; or lower the limit below 4 rad)",
        );
        let ok = DEFAULT_TOML.replace(
            "[sensors]\n",
            "[sensors]\nlink_encoder_counts = { elbow = 1048576 }\n",
        );
        let ok = ok.replace(
            "[control]\n",
            "[control]\nposition_feedback = [\"motor\", \"link\"]\n",
        );
        Scenario::from_toml(&ok).unwrap();
    }
}
