//! Anticogging calibration through the drive's own measurements, and the two experiments that
//! show what the table does.
//!
//! **Calibration.** One joint in velocity mode turns its motor at a constant slow speed
//! `w_m` (the other joint holds), [`REVOLUTIONS`] motor revolutions out and as many back. At
//! constant speed the current the loops need is
//!
//! ```text
//! i(θ_m) = τ_cog(θ_m) / Kt + (F(±w) + g_j(q)) / (N Kt) + J q̈ / (N Kt)
//! ```
//!
//! the cogging, the friction and gravity, and the inertia of what the velocity loop leaves of
//! the ripple (small while the cogging's frequency `P w_m / 2π` is far below the loop's
//! bandwidth: 1.9 Hz for a 24-period harmonic at the default 0.5 rad/s, against 50 Hz).
//! Gravity is removed with the drive's arm model at the measured angle and its `N Kt`; the friction is constant in
//! each direction and goes with the table's mean; the loop's lag shifts the two directions'
//! curves opposite ways, and their average cancels it to first order. Each sample, the ADC
//! current less gravity, goes into the bin of the encoder's counter register
//! ([`CoggingCalibration`], firmware-core's, as a board would run it); the first revolution
//! each way is let go (the start transient).
//!
//! **Velocity ripple**: the joint in velocity mode at [`RIPPLE_SPEED`]; the RMS of the true
//! joint speed's deviation from its mean over whole motor revolutions.
//!
//! **Position hold**: the arm in the scenario's own structure (computed torque by default,
//! whose PD has no integrator: the cogging pushes the arm off until `D Kp e` balances it) holds
//! 16 poses a sixteenth of a motor revolution apart, each from rest; the RMS of the true
//! angle's error over the second half of each hold.

use firmware_core::cogging::{CoggingCalibration, STACK_BINS, StackTable};
use firmware_core::joint::Joint;
use nalgebra::Vector2;

use crate::cli::Failure;
use crate::runner::{Excitation, Runner, TraceRow};
use crate::scenario::{LoopKind, Scenario, Trajectory};

/// Motor revolutions each way of a calibration (the first of each is not recorded).
pub const REVOLUTIONS: f64 = 2.0;

/// Joint speed of the velocity-ripple experiment, rad/s.
pub const RIPPLE_SPEED: f64 = 0.05;

/// A calibration's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrated {
    /// The table (forward and backward averaged), A per bin.
    pub table: StackTable,
    /// Motor speed of the runs, rad/s.
    pub motor_speed: f64,
    /// Simulated time of the runs, s.
    pub duration: f64,
}

/// Run the experiment `e` (the scenario's own reference with `None`) for `duration` s, each row handed to `row` as it is made (memory does
/// not grow with the run: a calibration is 1.5 million ticks).
fn run(
    mut sc: Scenario,
    e: Option<Excitation>,
    duration: f64,
    mut row: impl FnMut(&TraceRow),
) -> Result<(), Failure> {
    sc.simulation.duration = duration;
    sc.simulation.trace_decimation = 1;
    sc.faults.clear();
    sc.commands.clear();
    let mut r = match e {
        Some(e) => Runner::with_excitation(&sc, e)?,
        None => Runner::new(&sc)?,
    };
    let m = r
        .run_streaming(
            |_| {},
            |x| {
                row(x);
                Ok::<(), ()>(())
            },
        )
        .unwrap_or_else(|()| unreachable!("the sink does not fail"));
    Failure::from_run(&m, "anticogging")?;
    Ok(())
}

/// The calibration's motor speed, refused unless finite and > 0 rad/s (naming the flag).
pub fn check_motor_speed(motor_speed: f64) -> Result<(), Failure> {
    if motor_speed.is_finite() && motor_speed > 0.0 {
        Ok(())
    } else {
        Err(Failure::Refused(format!(
            "--motor-speed {motor_speed}: must be finite and > 0 rad/s"
        )))
    }
}

/// Calibrate joint `joint`'s table at motor speed `motor_speed` (rad/s, > 0) on `sc` (the
/// joint's own `[anticogging]` table removed first; the other joint's, if any, holds with it).
pub fn calibrate(sc: &Scenario, joint: Joint, motor_speed: f64) -> Result<Calibrated, Failure> {
    check_motor_speed(motor_speed)?;
    let sc = with_table(sc, joint, None);
    let cpr = sc.sensors.encoder_counts.get(joint);
    // what the drive knows: its own arm model and torque constant, not the plant's
    let setup = crate::runner::Setup::new(&sc)?;
    let arm = setup.config.arm;
    let drive = joint.of(&setup.config.drives).motor;
    let n = f64::from(drive.gear_ratio);
    let kt = f64::from(drive.joint_torque_constant());
    let w = motor_speed / n;
    let t_rev = std::f64::consts::TAU / motor_speed;
    let t_leg = REVOLUTIONS * t_rev;
    let refused = |e: firmware_core::ConfigError| {
        Failure::Refused(format!(
            "anticogging.{joint}: {e} (sensors.encoder_counts = {cpr})"
        ))
    };
    let mut legs = [
        CoggingCalibration::<STACK_BINS>::new(cpr).map_err(refused)?,
        CoggingCalibration::<STACK_BINS>::new(cpr).map_err(refused)?,
    ];
    let j = joint.index();
    run(
        sc.clone(),
        Some(Excitation {
            joint,
            loop_kind: LoopKind::Velocity,
            signal: Box::new(move |t| if t < t_leg { w } else { -w }),
        }),
        2.0 * t_leg,
        |r| {
            let leg = if r.t >= t_rev && r.t < t_leg {
                0
            } else if r.t >= t_leg + t_rev {
                1
            } else {
                return;
            };
            let q = Vector2::new(r.measured[0][0] as f32, r.measured[1][0] as f32);
            let i = r.measured[j][2] - f64::from(arm.gravity(&q)[j]) / kt;
            legs[leg].record(u32::from(r.encoder[j]), i as f32);
        },
    )?;
    let [Some(fwd), Some(bwd)] = legs.map(|l| l.table()) else {
        return Err(Failure::Refused(format!(
            "anticogging.{joint}: a bin got no sample (sensors.encoder_counts = {cpr} must be \
             at least {STACK_BINS})"
        )));
    };
    let mut amps = [0.0f32; STACK_BINS];
    for ((a, f), b) in amps.iter_mut().zip(fwd.amps()).zip(bwd.amps()) {
        *a = 0.5 * (f + b);
    }
    let table = StackTable::new(amps, cpr).map_err(refused)?;
    Ok(Calibrated {
        table,
        motor_speed,
        duration: 2.0 * t_leg,
    })
}

/// The plant's true cogging of joint `joint` as the current that cancels it, A, at each bin's
/// centre (`τ_cog(θ_m) / Kt`, `θ_m = 2π k / STACK_BINS`); `None` if the plant has none.
pub fn true_table(sc: &Scenario, joint: Joint) -> Option<Vec<f64>> {
    let c = sc.motor.cogging?.get(joint);
    let kt = sc.motor.torque_constant.get(joint);
    Some(
        (0..STACK_BINS)
            .map(|k| c.torque(std::f64::consts::TAU * k as f64 / STACK_BINS as f64) / kt)
            .collect(),
    )
}

/// RMS and peak of `table - truth`, and the peak of `truth`, A.
pub fn residual(table: &StackTable, truth: &[f64]) -> (f64, f64, f64) {
    let d: Vec<f64> = table
        .amps()
        .iter()
        .zip(truth)
        .map(|(a, t)| f64::from(*a) - t)
        .collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len().max(1) as f64).sqrt();
    let peak = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let size = truth.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    (rms, peak, size)
}

/// `sc` with joint `joint`'s table set to `table` (`None` removes it).
pub fn with_table(sc: &Scenario, joint: Joint, table: Option<&StackTable>) -> Scenario {
    let mut sc = sc.clone();
    let v = table.map(|t| t.amps().iter().map(|a| f64::from(*a)).collect());
    match joint {
        Joint::Shoulder => sc.anticogging.shoulder = v,
        Joint::Elbow => sc.anticogging.elbow = v,
    }
    sc
}

/// The velocity ripple of joint `joint` at [`RIPPLE_SPEED`] on `sc` (its tables as they are):
/// the RMS of the true joint speed less its mean over whole motor revolutions after the first,
/// rad/s.
pub fn velocity_ripple(sc: &Scenario, joint: Joint) -> Result<f64, Failure> {
    let n = sc.motor.gear_ratio.get(joint);
    let t_rev = std::f64::consts::TAU / (RIPPLE_SPEED * n);
    let revs = 3.0;
    let j = joint.index();
    let mut w = Moments::default();
    run(
        sc.clone(),
        Some(Excitation {
            joint,
            loop_kind: LoopKind::Velocity,
            signal: Box::new(|_| RIPPLE_SPEED),
        }),
        (revs + 1.0) * t_rev,
        |r| {
            if r.t >= t_rev {
                w.add(r.qd[j]);
            }
        },
    )?;
    Ok(w.deviation())
}

/// Poses of the position-hold experiment over one motor revolution.
pub const HOLD_POSES: usize = 16;

/// Length of each hold, s (the error is taken over its second half).
pub const HOLD_TIME: f64 = 0.6;

/// The position-hold error of joint `joint` on `sc` in its own control structure: the arm
/// holds [`HOLD_POSES`] poses, the scenario's start with joint `joint` moved by `k/HOLD_POSES`
/// of a motor revolution, each from rest for [`HOLD_TIME`]; the RMS of the true angle's error
/// over the second half of every hold, rad.
pub fn hold_error(sc: &Scenario, joint: Joint) -> Result<f64, Failure> {
    let n = sc.motor.gear_ratio.get(joint);
    let start = Runner::new(sc)?.plant().joints().map(|s| s.q);
    let mut e = Moments::default();
    for k in 0..HOLD_POSES {
        let mut pose = start;
        pose[joint.index()] += std::f64::consts::TAU * k as f64 / (n * HOLD_POSES as f64);
        let mut sc = sc.clone();
        sc.trajectory = Trajectory::Step {
            from: pose,
            to: pose,
            at: HOLD_TIME,
        };
        let j = joint.index();
        run(sc, None, HOLD_TIME, |r| {
            if r.t >= 0.5 * HOLD_TIME {
                e.add(r.q[j] - r.q_d[j]);
            }
        })?;
    }
    Ok(e.rms())
}

/// Running sums for an RMS and a standard deviation.
#[derive(Debug, Default)]
struct Moments {
    n: f64,
    sum: f64,
    squares: f64,
}

impl Moments {
    fn add(&mut self, x: f64) {
        self.n += 1.0;
        self.sum += x;
        self.squares += x * x;
    }

    /// `sqrt(Σx² / n)`.
    fn rms(&self) -> f64 {
        (self.squares / self.n.max(1.0)).sqrt()
    }

    /// `sqrt(Σx² / n - (Σx / n)²)`.
    fn deviation(&self) -> f64 {
        let n = self.n.max(1.0);
        (self.squares / n - (self.sum / n).powi(2)).max(0.0).sqrt()
    }
}

/// The `[anticogging]` block of the tables `tables` (per joint, `None` left out), as a
/// scenario takes it.
pub fn toml_block(tables: [Option<&StackTable>; 2]) -> String {
    let mut s = String::from(
        "# servo-sim calibrate-cogging: current per bin, A, over one motor revolution\n\
         [anticogging]\n",
    );
    for (j, t) in Joint::ALL.into_iter().zip(tables) {
        if let Some(t) = t {
            let v: Vec<String> = t.amps().iter().map(|a| format!("{a:e}")).collect();
            s.push_str(&format!("{j} = [{}]\n", v.join(", ")));
        }
    }
    s
}
