//! Motor identification on the simulated plant, run by the drive: the host starts it over the
//! link ([`MotorIdRequest::Start`]) and sends one measurement per tick; the drive's end
//! ([`DriveEnd`], in this process, or the PIL firmware in QEMU running the same code) owns
//! firmware-core's state machine ([`firmware_core::motor_id::commissioning`]), which drives
//! one joint's cascade tick by tick with the drive's own measurements (decoded encoder angle,
//! PLL speed, ADC current, the duty it applied times the measured bus voltage) and the
//! drive's gravity model at the measured pose, while the other joint holds its position; the
//! estimate is read back ([`MotorIdRequest::Report`]). The result, against the plant's truth,
//! and the current-loop gains the design derives from it ([`MotorEstimate::current_loop`],
//! the same function [`CascadeConfig::tuned`] uses).
//!
//! [`CascadeConfig::tuned`]: firmware_core::cascade::CascadeConfig::tuned

use std::path::Path;

use firmware_core::joint::Joint;
use firmware_core::motor::MotorParams;
use firmware_core::motor_id::{MotorEstimate, MotorId, MotorIdConfig, Phase};
use firmware_core::pid::Gains;
use nalgebra::Vector2;
use servo_link::drive::DriveEnd;
use servo_link::message::{
    CommandFrame, FieldRefused, MeasurementFrame, MotorIdRequest, MotorIdStatus, Setup as LinkSetup,
};

use crate::cli::Failure;
use crate::pil::QemuDrive;
use crate::runner::{Drive, Runner};
use crate::scenario::{GainOverride, IdentifiedMotor, LoopKind, Scenario, Structure};

/// The plant's true values the identification is measured against.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MotorTruth {
    /// The plant's R at its winding temperature, averaged over the Resistance state, ohm.
    pub resistance: f64,
    /// H.
    pub inductance: f64,
    /// N m/A.
    pub torque_constant: f64,
    /// V s/rad.
    pub back_emf_constant: f64,
    /// `D_jj(q) + N² Jm` at the pose, kg m^2.
    pub joint_inertia: f64,
    /// `sigma2 + N² bm`, N m s/rad.
    pub damping: f64,
    /// Coulomb friction, N m (0 without friction).
    pub coulomb: f64,
    /// The plant's winding temperature, averaged over the Resistance state, °C (where it has
    /// a thermal model).
    pub temperature: Option<f64>,
}

/// Current-loop gains, ideal form.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CurrentGains {
    /// Crossover, Hz.
    pub bandwidth_hz: f64,
    /// V/A.
    pub kp: f64,
    /// s.
    pub ti: f64,
    /// Setpoint weight.
    pub setpoint_weight: f64,
}

/// One sample of the run, for the plot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sample {
    /// s.
    pub t: f64,
    /// Measured current, A.
    pub current: f64,
    /// Applied voltage, V.
    pub voltage: f64,
    /// Measured speed, rad/s.
    pub speed: f64,
}

/// What `identify --motor` found.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorIdentified {
    /// The joint.
    pub joint: Joint,
    /// The estimate.
    pub estimate: MotorEstimate,
    /// The plant's truth.
    pub truth: MotorTruth,
    /// The rotor inertia `(J - D_jj(q)) / N²` with the drive's link model, kg m^2, or the
    /// nominal one where `J - D_jj` is not clearly positive ([`rotor_inertia`]).
    pub rotor_inertia: f64,
    /// Whether [`MotorIdentified::rotor_inertia`] is the identified one (`false`: nominal).
    pub rotor_inertia_identified: bool,
    /// The motor-side viscous friction `(b - sigma2_model) / N²` (the drive's friction model's
    /// sigma2 taken out, at least 0), N m s/rad.
    pub viscous_friction: f64,
    /// The pose, rad.
    pub pose: [f64; 2],
    /// Current-loop gains from the identified R and L.
    pub gains: CurrentGains,
    /// The same gains from the plant's true R and L.
    pub true_gains: CurrentGains,
    /// The plant's largest `|q - q_start|` of the joint in the Resistance state, rad.
    pub resistance_excursion: f64,
    /// Every 10th tick of the run.
    pub samples: Vec<Sample>,
    /// Duration of the run, s.
    pub duration: f64,
}

impl MotorIdentified {
    /// The identified motor as the scenario block `[motor.identified.<joint>]`.
    pub fn block(&self) -> IdentifiedMotor {
        let e = &self.estimate;
        IdentifiedMotor {
            resistance: f64::from(
                e.electrical
                    .reference_resistance
                    .unwrap_or(e.electrical.resistance),
            ),
            inductance: f64::from(e.electrical.inductance),
            torque_constant: f64::from(e.torque_constant),
            back_emf_constant: f64::from(e.back_emf_constant),
            rotor_inertia: self.rotor_inertia,
            viscous_friction: self.viscous_friction,
        }
    }
}

/// The identification's configuration for `joint` of `sc` with the nominal motor `nominal`:
/// [`MotorIdConfig::for_design`] on the scenario's drive design at its origin, the function
/// the drive itself derives it by (the cascade structure, as the identification runs).
pub fn config(sc: &Scenario, joint: Joint, nominal: MotorParams) -> Result<MotorIdConfig, String> {
    let mut sc = sc.clone();
    sc.control.structure = Structure::Cascade;
    let probe = Runner::new(&sc)?;
    let d = probe.design();
    MotorIdConfig::for_design(d, joint, Some(nominal), d.origin)
        .map_err(|e| format!("motor identification: {e}"))
}

/// A drive that runs a motor identification on request ([`servo_link::drive::DriveEnd`] in
/// this process, the PIL firmware in QEMU): each tick is a [`Drive`] tick, the identification
/// is started and read by [`MotorIdRequest`]s.
pub trait Commissioned: Drive {
    /// Send `r`; the drive's status (`None`: no identification started), `Err` with the refused
    /// field or a link failure.
    fn motor_id(&mut self, r: &MotorIdRequest) -> Result<Option<MotorIdStatus>, String>;
}

/// The message of a refused start.
pub fn refused(e: &FieldRefused<'_>) -> String {
    format!(
        "the drive refused the motor identification: {}{}{} {}",
        e.scope.unwrap_or(""),
        if e.scope.is_none() { "" } else { "." },
        e.field,
        e.kind.requirement()
    )
}

impl Commissioned for DriveEnd {
    fn motor_id(&mut self, r: &MotorIdRequest) -> Result<Option<MotorIdStatus>, String> {
        DriveEnd::motor_id(self, r).result.map_err(|e| refused(&e))
    }
}

impl Commissioned for QemuDrive {
    fn motor_id(&mut self, r: &MotorIdRequest) -> Result<Option<MotorIdStatus>, String> {
        QemuDrive::motor_id(self, r)
    }
}

/// A drive whose last frame pair is kept (the identification reads each tick's measurement
/// and answer).
struct Tap<'a, D> {
    drive: &'a mut D,
    last: Option<(MeasurementFrame, CommandFrame)>,
}

impl<D: Drive> Drive for Tap<'_, D> {
    fn tick(&mut self, m: &MeasurementFrame) -> Result<CommandFrame, String> {
        let c = self.drive.tick(m)?;
        self.last = Some((*m, c));
        Ok(c)
    }

    fn silence(&mut self, seconds: f64) -> Result<(), String> {
        self.drive.silence(seconds)
    }
}

fn j_design(r: &Runner, joint: Joint) -> firmware_core::design::JointDesign {
    *joint.of(&r.design().joints)
}

fn gains(e: &firmware_core::pid::PidConfig, hz: f64) -> CurrentGains {
    let (kp, ti) = match e.gains {
        Gains::Ideal { kp, ti, .. } => (f64::from(kp), ti.map_or(f64::INFINITY, f64::from)),
        Gains::Parallel { kp, ki, .. } => (f64::from(kp), f64::from(kp / ki)),
    };
    CurrentGains {
        bandwidth_hz: hz,
        kp,
        ti,
        setpoint_weight: f64::from(e.setpoint_weight),
    }
}

/// Identify `joint`'s motor on `sc` (the scenario's faults dropped) with the drive's end of
/// the link in this process ([`DriveEnd`], the code the PIL firmware runs), with the nominal
/// motor `nominal` (the drive design's if `None`), and derive the current loop for
/// `bandwidth_hz`.
pub fn identify(
    sc: &Scenario,
    joint: Joint,
    nominal: Option<MotorParams>,
    bandwidth_hz: f64,
    progress: impl FnMut(f64),
) -> Result<MotorIdentified, Failure> {
    let connect = |s: &LinkSetup| DriveEnd::new(s).map_err(|e| format!("the drive: {e}"));
    identify_with(sc, joint, nominal, bandwidth_hz, progress, connect).map(|(m, _)| m)
}

/// [`identify`] with the firmware in QEMU (`qemu` on the PIL ELF `firmware`) over the
/// emulated UART; returns also what the firmware printed.
pub fn identify_pil(
    sc: &Scenario,
    joint: Joint,
    nominal: Option<MotorParams>,
    bandwidth_hz: f64,
    qemu: &str,
    firmware: &Path,
    progress: impl FnMut(f64),
) -> Result<(MotorIdentified, String), Failure> {
    let connect = |s: &LinkSetup| QemuDrive::start(qemu, firmware, s);
    let (m, drive) = identify_with(sc, joint, nominal, bandwidth_hz, progress, connect)?;
    let log = drive.stop()?;
    Ok((m, log))
}

/// The identification on the drive `connect` makes of the run's setup: the start requested,
/// then one measurement per tick until 2000 ticks past the sequence's end, the estimate read
/// back.
fn identify_with<D: Commissioned>(
    sc: &Scenario,
    joint: Joint,
    nominal: Option<MotorParams>,
    bandwidth_hz: f64,
    mut progress: impl FnMut(f64),
    connect: impl FnOnce(&LinkSetup) -> Result<D, String>,
) -> Result<(MotorIdentified, D), Failure> {
    let mut sc = sc.clone();
    sc.faults.clear();
    sc.commands.clear();
    // the sequence drives the cascade's own loops (as every experiment does)
    sc.control.structure = Structure::Cascade;
    let probe = Runner::new(&sc)?;
    let design = *probe.design();
    let cfg = MotorIdConfig::for_design(&design, joint, nominal, design.origin)
        .map_err(|e| format!("motor identification: {e}"))?;
    let id = MotorId::new(&cfg).map_err(|e| format!("motor identification: {e}"))?;
    let h = sc.simulation.tick;
    // the sequence, 0.1 s of hold after it
    let duration = f64::from(id.total_ticks()) * h + 0.1;
    sc.simulation.duration = duration;
    let mut runner = Runner::new(&sc)?;
    let mut drive = connect(&runner.link_setup())?;
    let start = MotorIdRequest::Start {
        joint: joint.index() as u8,
        nominal,
    };
    let status = drive
        .motor_id(&start)?
        .ok_or_else(|| Failure::Refused("the drive started no motor identification".into()))?;
    if status.ticks != id.total_ticks() {
        return Err(Failure::Refused(format!(
            "the drive's motor identification takes {} ticks, this side's {}",
            status.ticks,
            id.total_ticks()
        )));
    }
    let j = joint.index();
    let mut phase = status.phase();
    let mut prev_voltage = 0.0f32;
    let (mut r_sum, mut t_sum, mut n_r) = (0.0, 0.0, 0u32);
    let mut samples = Vec::new();
    let total = id.total_ticks() + 2000;
    let mut pose = [0.0; 2];
    let (mut q_start, mut excursion) = (None, 0.0f64);
    for k in 0..total {
        if k % 1024 == 0 {
            crate::interrupt::check().map_err(Failure::Interrupted)?;
            progress(f64::from(k) / f64::from(total));
        }
        let mut tap = Tap {
            drive: &mut drive,
            last: None,
        };
        runner.step_with(&mut tap)?;
        let (frame, cmd) = tap
            .last
            .ok_or_else(|| Failure::Refused("the drive did not answer".into()))?;
        if let Some(d) = &runner.metrics().diverged {
            return Err(Failure::Diverged(format!(
                "the motor identification run: {d}"
            )));
        }
        if let Some(f) = runner.metrics().faults.first() {
            return Err(Failure::Refused(format!(
                "motor identification run faulted: {} {:?} at {:.3} s",
                f.joint, f.fault, f.t
            )));
        }
        // the phase this tick ran in (the last tick's), as the plant's truth is averaged
        if phase == Some(Phase::Resistance) {
            let p = runner.plant();
            let js = p.joint(joint);
            let r0 = sc.motor.resistance.get(joint);
            let r = match sc.motor.thermal.map(|t| t.get(joint)) {
                Some(t) => r0 * (1.0 + t.alpha * (js.temperature - t.ambient)),
                None => r0,
            };
            r_sum += r;
            t_sum += js.temperature;
            n_r += 1;
            pose = [p.joint(Joint::Shoulder).q, p.joint(Joint::Elbow).q];
            let q0 = *q_start.get_or_insert(js.q);
            excursion = excursion.max((js.q - q0).abs());
        }
        phase = cmd.motor_id.and_then(Phase::from_code);
        let Some(now) = phase else {
            return Err(Failure::Refused(format!(
                "tick {}: the drive sent motor identification phase {:?}",
                frame.seq, cmd.motor_id
            )));
        };
        if k % 10 == 0 {
            samples.push(Sample {
                t: f64::from(k) * h,
                current: f64::from(*joint.of(&frame.current)),
                voltage: f64::from(prev_voltage),
                speed: f64::from(joint.of(&cmd.velocity).unwrap_or(0.0)),
            });
        }
        prev_voltage = *joint.of(&cmd.duty) * frame.bus_voltage;
        if let Phase::Failed(f) = now {
            return Err(Failure::Refused(format!(
                "motor identification failed: {f:?}"
            )));
        }
    }
    let status = drive
        .motor_id(&MotorIdRequest::Report)?
        .ok_or_else(|| Failure::Refused("the drive lost the motor identification".into()))?;
    let Some(estimate) = status.estimate else {
        return Err(Failure::Refused(format!(
            "motor identification did not finish ({:?})",
            status.phase()
        )));
    };
    let plant = runner.plant();
    let qv = Vector2::new(pose[0], pose[1]);
    let motor = sc.motor.params(joint);
    let n = f64::from(motor.gear_ratio);
    let true_friction = runner.true_friction(joint);
    let truth = MotorTruth {
        resistance: r_sum / f64::from(n_r.max(1)),
        inductance: sc.motor.inductance.get(joint),
        torque_constant: sc.motor.torque_constant.get(joint),
        back_emf_constant: sc.motor.back_emf_constant.get(joint),
        joint_inertia: plant.arm().inertia(&qv)[(j, j)],
        damping: true_friction.map_or(0.0, |f| f64::from(f.sigma2))
            + n * n * sc.motor.viscous_friction.get(joint),
        coulomb: true_friction.map_or(0.0, |f| f64::from(f.curve.coulomb)),
        temperature: sc
            .motor
            .thermal
            .is_some()
            .then(|| t_sum / f64::from(n_r.max(1))),
    };
    let links = design
        .arm
        .inertia(&Vector2::new(pose[0] as f32, pose[1] as f32))[(j, j)];
    let (rotor_inertia, rotor_inertia_identified) = rotor_inertia(
        f64::from(estimate.joint_inertia),
        f64::from(links),
        n,
        f64::from(cfg.nominal.rotor_inertia),
    );
    let sigma2_model = j_design(&runner, joint).friction.map_or(0.0, |f| f.sigma2);
    let viscous_friction = f64::from(firmware_core::motor_id::viscous_friction(
        estimate.damping,
        sigma2_model,
        motor.gear_ratio,
    ));
    let wc = std::f64::consts::TAU * bandwidth_hz;
    let vmax = j_design(&runner, joint).bus_voltage;
    let ident_gains = gains(&estimate.current_loop(wc as f32, vmax), bandwidth_hz);
    let true_gains = gains(
        &firmware_core::cascade::CascadeConfig::current_loop_design(
            truth.resistance as f32,
            truth.inductance as f32,
            wc as f32,
            vmax,
        ),
        bandwidth_hz,
    );
    let identified = MotorIdentified {
        joint,
        estimate,
        truth,
        rotor_inertia,
        rotor_inertia_identified,
        viscous_friction,
        pose,
        gains: ident_gains,
        true_gains,
        resistance_excursion: excursion,
        samples,
        duration,
    };
    Ok((identified, drive))
}

/// The rotor inertia from the identified joint inertia `j` and the drive's link inertia
/// `links` at the pose (kg m^2) behind gear ratio `n`, by
/// [`firmware_core::motor_id::rotor_inertia`]: `((j - links)/n², true)` where `j - links` is
/// more than 2 % of `j` (J's error over the noise seeds is within 0.8 %; on the shoulder
/// `j - links = N² Jm` is 3.95 % of `j`, so J's error is 25-fold in it and a J 3.95 % low makes
/// it zero), else `(nominal, false)`: the nominal rotor kept.
pub fn rotor_inertia(j: f64, links: f64, n: f64, nominal: f64) -> (f64, bool) {
    match firmware_core::motor_id::rotor_inertia(j as f32, links as f32, n as f32) {
        Some(jm) => (f64::from(jm), true),
        None => (nominal, false),
    }
}

/// [`toml_block`], checked: the scenario with the block appended (its text parsed back, the
/// identified motor and the gains applied) must validate, or `Err` names the value refused.
pub fn checked_block(m: &MotorIdentified, sc: &Scenario) -> Result<String, String> {
    #[derive(serde::Deserialize)]
    struct Identified {
        identified: crate::scenario::IdentifiedMotors,
    }
    #[derive(serde::Deserialize)]
    struct Block {
        motor: Identified,
        #[serde(default)]
        gains: Vec<GainOverride>,
    }
    let text = toml_block(m, sc);
    let b: Block = toml::from_str(&text).map_err(|e| format!("the written block: {e}"))?;
    let mut with = sc.clone();
    let mine = b.motor.identified.get(m.joint);
    match m.joint {
        Joint::Shoulder => with.motor.identified.shoulder = mine,
        Joint::Elbow => with.motor.identified.elbow = mine,
    }
    with.gains.extend(b.gains);
    with.validate().map_err(|e| {
        format!(
            "the identified block refused by the scenario it is for (rotor_inertia = {:e} kg m^2): {e}",
            m.rotor_inertia
        )
    })?;
    Ok(text)
}

/// The scenario text of `m`: `[motor.identified.<joint>]`, and a `[[gains]]` current-loop
/// block when `bandwidth_hz` is not the scenario's (the design derives the gains itself at the
/// scenario's bandwidth).
pub fn toml_block(m: &MotorIdentified, sc: &Scenario) -> String {
    let body = toml::to_string(&m.block()).unwrap_or_default();
    let mut s = format!(
        "# servo-sim identify --motor: {}, the {} (append to the scenario: the drive then designs \
         its loops from these values, the plant keeps [motor])\n[motor.identified.{}]\n{body}",
        sc.name, m.joint, m.joint
    );
    if m.gains.bandwidth_hz != sc.control.current_bandwidth_hz {
        let g = GainOverride {
            joint: m.joint,
            loop_kind: LoopKind::Current,
            kp: m.gains.kp,
            ti: Some(m.gains.ti),
            td: 0.0,
            setpoint_weight: Some(m.gains.setpoint_weight),
        };
        s.push_str(&format!(
            "\n# the current loop at {} Hz (kp = L wc, Ti = L/R, setpoint_weight = 1 - R/(L wc))\n[[gains]]\n{}",
            m.gains.bandwidth_hz,
            toml::to_string(&g).unwrap_or_default()
        ));
    }
    s
}
