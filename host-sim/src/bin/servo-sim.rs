//! `servo-sim`: run firmware-core's joint cascade against the simulated SPEC motor.
//!
//! With no arguments it runs `servo-sim step` on the embedded default: the SPEC motor on a bare
//! joint, position mode, a 0.05 rad step, 0.3 s at the 20 kHz tick.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use firmware_core::cascade::{CascadeConfig, Mode, Setpoint};
use host_sim::joint::{Feedback, JointLoop, Sample};

#[derive(Parser)]
#[command(
    name = "servo-sim",
    version,
    about = "Closed-loop servo simulator for firmware-core"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Step response of one joint (SPEC motor, default cascade tuning).
    Step(StepArgs),
}

#[derive(clap::Args, Clone)]
struct StepArgs {
    /// Loop the step is applied to.
    #[arg(long, value_enum, default_value_t = StepMode::Position)]
    mode: StepMode,
    /// Step size: rad (position), rad/s (velocity) or A (current).
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true)]
    target: f64,
    /// Simulated time, s.
    #[arg(long, default_value_t = 0.3, allow_negative_numbers = true)]
    duration: f64,
    /// Constant load torque on the joint, N m.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    load: f64,
    /// Feedback: exact plant state, or a 16384 count/rev motor encoder through the PLL.
    #[arg(long, value_enum, default_value_t = FeedbackArg::Encoder)]
    feedback: FeedbackArg,
    /// Write the trace (t, reference, q, w, i, duty, i_ref, w_ref, fault) to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
}

impl Default for StepArgs {
    fn default() -> Self {
        Self {
            mode: StepMode::Position,
            target: 0.05,
            duration: 0.3,
            load: 0.0,
            feedback: FeedbackArg::Encoder,
            csv: None,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum StepMode {
    Position,
    Velocity,
    Current,
}

#[derive(Clone, Copy, ValueEnum)]
enum FeedbackArg {
    Exact,
    Encoder,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let args = match cli.command {
        Some(Command::Step(a)) => a,
        None => StepArgs::default(),
    };
    match step(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(msg) => {
            eprintln!("servo-sim: {msg}");
            ExitCode::from(2)
        }
    }
}

fn step(a: &StepArgs) -> Result<(), String> {
    if !(a.duration.is_finite() && a.duration > 0.0 && a.duration <= 600.0) {
        return Err(format!("--duration {} must be in (0, 600] s", a.duration));
    }
    if !a.target.is_finite() {
        return Err(format!("--target {} must be finite", a.target));
    }
    if !a.load.is_finite() {
        return Err(format!("--load {} must be finite", a.load));
    }
    let cfg = CascadeConfig::spec_default();
    let feedback = match a.feedback {
        FeedbackArg::Exact => Feedback::Exact,
        FeedbackArg::Encoder => Feedback::Encoder {
            counts_per_rev: 16384,
            bandwidth: 2000.0,
        },
    };
    let mut joint = JointLoop::new(&cfg, 0.0, 48.0, feedback).map_err(|e| e.to_string())?;
    let target = a.target as f32;
    let (mode, sp, unit) = match a.mode {
        StepMode::Position => (
            Mode::Position,
            Setpoint {
                position: target,
                ..Default::default()
            },
            "rad",
        ),
        StepMode::Velocity => (
            Mode::Velocity,
            Setpoint {
                velocity: target,
                ..Default::default()
            },
            "rad/s",
        ),
        StepMode::Current => (
            Mode::Current,
            Setpoint {
                current: target,
                ..Default::default()
            },
            "A",
        ),
    };
    joint
        .cascade
        .set_mode(mode)
        .map_err(|f| format!("fault {f:?}"))?;
    let ticks = (a.duration / f64::from(cfg.tick_period)).round() as usize;
    let samples = joint.run(ticks, &sp, a.load);
    let value = |s: &Sample| match a.mode {
        StepMode::Position => s.q,
        StepMode::Velocity => s.w,
        StepMode::Current => s.i,
    };
    if let Some(path) = &a.csv {
        write_csv(path, &samples, a.target, value)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let pts: Vec<_> = samples.iter().map(|s| (s.t, value(s))).collect();
    let f = servo_figures(&pts, a.target);
    let last = samples.last().copied();
    println!(
        "servo-sim step: {:?} loop, target {} {unit}, {} ticks of {} us",
        mode,
        a.target,
        ticks,
        cfg.tick_period * 1e6
    );
    println!("  overshoot        {:.2} %", 100.0 * f.0);
    println!("  rise time (90 %) {:.2} ms", 1e3 * f.1);
    println!("  settling (2 %)   {:.2} ms", 1e3 * f.2);
    println!(
        "  final value      {:.6} {unit}",
        last.map_or(0.0, |s| value(&s))
    );
    println!(
        "  peak current     {:.3} A",
        samples.iter().map(|s| s.i.abs()).fold(0.0, f64::max)
    );
    println!(
        "  fault            {:?}",
        last.and_then(|s| s.command.fault)
    );
    Ok(())
}

/// (overshoot fraction, 90 % rise time, 2 % settling time) of a step from 0 to `target`.
fn servo_figures(pts: &[(f64, f64)], target: f64) -> (f64, f64, f64) {
    let mut overshoot = 0.0f64;
    let mut rise = f64::NAN;
    let mut settle = 0.0;
    for &(t, y) in pts {
        let x = y / target;
        overshoot = overshoot.max(x - 1.0);
        if x >= 0.9 && rise.is_nan() {
            rise = t;
        }
        if (x - 1.0).abs() > 0.02 {
            settle = t;
        }
    }
    (overshoot, rise, settle)
}

/// Write the trace to a temporary file next to `path` and rename it into place, so a failure
/// leaves no partial output.
fn write_csv(
    path: &PathBuf,
    samples: &[Sample],
    reference: f64,
    value: impl Fn(&Sample) -> f64,
) -> Result<(), String> {
    let tmp = path.with_extension("csv.partial");
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let mut w = csv::Writer::from_path(&tmp)?;
        w.write_record([
            "t",
            "reference",
            "value",
            "q",
            "w",
            "i",
            "duty",
            "i_ref",
            "w_ref",
            "fault",
        ])?;
        for s in samples {
            let c = &s.command;
            w.write_record([
                format!("{:.6}", s.t),
                format!("{reference}"),
                format!("{:.9}", value(s)),
                format!("{:.9}", s.q),
                format!("{:.9}", s.w),
                format!("{:.6}", s.i),
                format!("{:.6}", c.duty),
                format!("{:.6}", c.current_ref),
                format!("{:.6}", c.velocity_ref),
                c.fault.map_or(String::new(), |f| format!("{f:?}")),
            ])?;
        }
        w.flush()?;
        Ok(())
    })();
    match result {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|e| e.to_string()),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e.to_string())
        }
    }
}
