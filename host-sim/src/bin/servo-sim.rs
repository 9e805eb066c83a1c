//! `servo-sim`: run firmware-core's joint cascade against the simulated SPEC motor.
//!
//! With no arguments it runs `servo-sim step` on the embedded default: the SPEC motor on a bare
//! joint, position mode, a 0.05 rad step, 0.3 s at the 20 kHz tick.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use firmware_core::cascade::{CascadeConfig, Mode, Setpoint};
use firmware_core::friction::lugre::Scheme;
use host_sim::joint::{Feedback, JointLoop, Sample};
use host_sim::metrics::step_figures;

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
    /// The classic LuGre experiments (1995 paper) on a unit mass with firmware-core's discrete
    /// friction model.
    Friction(FrictionArgs),
}

#[derive(clap::Args, Clone)]
struct FrictionArgs {
    /// The experiment.
    #[arg(value_enum)]
    experiment: Experiment,
    /// Friction set: classic (1995, N and m), paper (first seed's joint), stiff, or a TOML file.
    #[arg(long, default_value = "classic")]
    params: String,
    /// Friction update step, s.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    dt: f64,
    /// Bristle-state update scheme.
    #[arg(long, value_enum, default_value_t = SchemeArg::Zoh)]
    scheme: SchemeArg,
    /// `lag`: angular frequency of the velocity oscillation, rad/s.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    omega: f64,
    /// `breakaway`: force rate, N/s.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    rate: f64,
    /// `hunting`: friction compensation.
    #[arg(long, value_enum, default_value_t = CompArg::None)]
    compensation: CompArg,
    /// Write the trace (t,x,v,F,z,u) to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Print the experiment's figures as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum Experiment {
    Stribeck,
    Presliding,
    Lag,
    Breakaway,
    StickSlip,
    Hunting,
}

#[derive(Clone, Copy, ValueEnum)]
enum SchemeArg {
    Zoh,
    BackwardEuler,
}

#[derive(Clone, Copy, ValueEnum)]
enum CompArg {
    None,
    Lugre,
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
    let result = match cli.command {
        Some(Command::Step(a)) => step(&a),
        Some(Command::Friction(a)) => friction(&a),
        None => step(&StepArgs::default()),
    };
    match result {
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
        let header = [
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
        ];
        let rows = samples.iter().map(|s| {
            let c = &s.command;
            vec![
                format!("{:.6}", s.t),
                format!("{}", a.target),
                format!("{:.9}", value(s)),
                format!("{:.9}", s.q),
                format!("{:.9}", s.w),
                format!("{:.6}", s.i),
                format!("{:.6}", c.duty),
                format!("{:.6}", c.current_ref),
                format!("{:.6}", c.velocity_ref),
                c.fault.map_or(String::new(), |f| format!("{f:?}")),
            ]
        });
        write_csv(path, &header, rows)?;
    }
    let pts: Vec<_> = samples.iter().map(|s| (s.t, value(s))).collect();
    let f = step_figures(&pts, 0.0, 0.0, a.target, 0.02);
    let last = samples.last().copied();
    println!(
        "servo-sim step: {:?} loop, target {} {unit}, {} ticks of {} us",
        mode,
        a.target,
        ticks,
        cfg.tick_period * 1e6
    );
    println!("  overshoot        {:.2} %", 100.0 * f.overshoot);
    println!("  rise time (90 %) {:.2} ms", 1e3 * f.rise_time_90);
    println!("  settling (2 %)   {:.2} ms", 1e3 * f.settling_time);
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

fn friction(a: &FrictionArgs) -> Result<(), String> {
    use host_sim::friction_lab::{self as lab, Compensation, Lab};
    if !(a.dt.is_finite() && a.dt > 0.0 && a.dt <= 1.0) {
        return Err(format!("--dt {} must be in (0, 1] s", a.dt));
    }
    let (params, mass) = host_sim::friction_params::resolve(&a.params)?;
    let scheme = match a.scheme {
        SchemeArg::Zoh => Scheme::Zoh,
        SchemeArg::BackwardEuler => Scheme::BackwardEuler,
    };
    let l = Lab {
        params,
        mass,
        dt: a.dt,
        scheme,
    };
    let out = match a.experiment {
        Experiment::Stribeck => lab::stribeck(&l),
        Experiment::Presliding => lab::presliding(&l),
        Experiment::Lag => lab::lag(&l, a.omega),
        Experiment::Breakaway => lab::breakaway(&l, a.rate),
        Experiment::StickSlip => lab::stick_slip(&l),
        Experiment::Hunting => lab::hunting(
            &l,
            match a.compensation {
                CompArg::None => Compensation::None,
                CompArg::Lugre => Compensation::Lugre,
            },
        ),
    }?;
    if let Some(path) = &a.csv {
        let rows = out.rows.iter().map(|r| {
            [r.t, r.x, r.v, r.f, r.z, r.u]
                .iter()
                .map(|x| format!("{x:e}"))
                .collect::<Vec<_>>()
        });
        write_csv(path, &["t", "x", "v", "F", "z", "u"], rows)?;
    }
    if a.json {
        println!("{}", out.figures);
    } else {
        println!(
            "servo-sim friction {}: params {}, dt {} s, {:?}, passivity margin {:.4} ({})",
            out.figures["experiment"].as_str().unwrap_or("?"),
            a.params,
            a.dt,
            scheme,
            params.passivity_margin(),
            if params.is_passive() {
                "passive"
            } else {
                "not passive"
            }
        );
        if let Some(map) = out.figures.as_object() {
            for (k, v) in map.iter().filter(|(k, _)| *k != "experiment") {
                match v {
                    serde_json::Value::Array(rows) => {
                        println!("  {k}:");
                        for r in rows {
                            println!("    {r}");
                        }
                    }
                    v => println!("  {k:<32} {v}"),
                }
            }
        }
    }
    Ok(())
}

/// Write rows to a temporary file next to `path` and rename it into place, so a failure
/// leaves no partial output.
fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl Iterator<Item = Vec<String>>,
) -> Result<(), String> {
    let tmp = path.with_extension("csv.partial");
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let mut w = csv::Writer::from_path(&tmp)?;
        w.write_record(header)?;
        for r in rows {
            w.write_record(&r)?;
        }
        w.flush()?;
        Ok(())
    })();
    match result {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display())),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(format!("{}: {e}", path.display()))
        }
    }
}
