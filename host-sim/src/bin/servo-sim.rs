//! `servo-sim`: run firmware-core's joint cascade against the simulated SPEC motor.
//!
//! With no arguments it runs `servo-sim compare` on the embedded default scenario (the first
//! seed's circle) into `./out`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use firmware_core::cascade::{CascadeConfig, Mode, Setpoint};
use firmware_core::friction::lugre::Scheme;
use host_sim::joint::{Feedback, JointLoop, Sample};
use host_sim::metrics::step_figures;
use host_sim::pil;
use host_sim::report::{self, Staging};
use host_sim::runner::{Metrics, Runner, TraceRow};
use host_sim::scenario::{CompensationKind, FrictionSet, LoopKind, Scenario};
use indicatif::{ProgressBar, ProgressStyle};
use plotters::style::{BLACK, BLUE, GREEN, MAGENTA, RED};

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
    /// Simulate a scenario: summary, DIR/trace.csv, DIR/summary.json and PNG plots.
    Run(RunArgs),
    /// Compensation none, static and lugre on the friction plant plus a friction-free reference.
    Compare(CompareArgs),
    /// Tune one loop's (kp, Ti, Td) by gradient descent on a step-response cost (second seed).
    Tune(TuneArgs),
    /// Identify a joint's LuGre friction (Stribeck curve, sigma0, sigma1) through the drive.
    Identify(IdentifyArgs),
    /// Step response of one joint (SPEC motor, default cascade tuning).
    Step(StepArgs),
    /// The classic LuGre experiments (1995 paper) on a unit mass with firmware-core's discrete
    /// friction model.
    Friction(FrictionArgs),
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// Scenario file (TOML); the embedded default (seed-1 circle) if omitted.
    scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Override the scenario's friction compensation.
    #[arg(long, value_enum)]
    compensation: Option<CompArg3>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Processor in the loop: run the firmware stack inside QEMU (boards/qemu-m4f, binary
    /// `pil`) over the emulated UART, compare with the same scenario run in this process, and
    /// fail if the joint trajectories differ by more than --pil-tolerance.
    #[arg(long)]
    pil: bool,
    /// The PIL firmware ELF [default: the board crate's release build].
    #[arg(long, requires = "pil")]
    firmware: Option<PathBuf>,
    /// The QEMU executable.
    #[arg(long, default_value = "qemu-system-arm", requires = "pil")]
    qemu: String,
    /// Largest joint-angle difference between the PIL and the host run accepted, rad.
    #[arg(long, default_value_t = 1e-5, requires = "pil")]
    pil_tolerance: f64,
}

#[derive(clap::Args, Clone, Default)]
struct CompareArgs {
    /// Scenario file (TOML); the embedded default (seed-1 circle) if omitted.
    scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

#[derive(clap::Args, Clone)]
struct TuneArgs {
    /// Scenario file (TOML); the embedded default if omitted.
    scenario: Option<PathBuf>,
    /// The loop to tune.
    #[arg(long = "loop", value_enum)]
    loop_kind: LoopArg,
    /// Joint index (0: shoulder, 1: elbow).
    #[arg(long)]
    joint: usize,
    /// Output directory (tuned.toml, tune.png, tune.json).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Start from the scenario's gains scaled by this factor on kp (and its inverse on Ti);
    /// the default 0.3 is a deliberately poor start.
    #[arg(long, default_value_t = 0.3)]
    start_scale: f64,
}

#[derive(clap::Args, Clone)]
struct IdentifyArgs {
    /// Scenario file (TOML); the embedded default if omitted.
    scenario: Option<PathBuf>,
    /// Joint index (0: shoulder, 1: elbow).
    #[arg(long)]
    joint: usize,
    /// Output directory (identified.toml, identify.json, stribeck.png).
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

#[derive(Clone, Copy, ValueEnum)]
enum LoopArg {
    Current,
    Velocity,
    Position,
}

#[derive(Clone, Copy, ValueEnum)]
enum CompArg3 {
    None,
    Static,
    Lugre,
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
        Some(Command::Run(a)) => run(&a),
        Some(Command::Compare(a)) => compare(&a),
        Some(Command::Tune(a)) => tune(&a),
        Some(Command::Identify(a)) => identify(&a),
        Some(Command::Step(a)) => step(&a),
        Some(Command::Friction(a)) => friction(&a),
        None => compare(&CompareArgs {
            out: PathBuf::from("out"),
            ..CompareArgs::default()
        }),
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

fn load_scenario(path: &Option<PathBuf>) -> Result<Scenario, String> {
    match path {
        Some(p) => Scenario::load(p),
        None => Ok(Scenario::default_scenario()),
    }
}

fn comp_name(c: CompensationKind) -> &'static str {
    match c {
        CompensationKind::None => "none",
        CompensationKind::Static => "static",
        CompensationKind::Lugre => "lugre",
    }
}

fn set_name(s: FrictionSet) -> &'static str {
    match s {
        FrictionSet::None => "none",
        FrictionSet::Paper => "paper",
        FrictionSet::Stiff => "stiff",
    }
}

/// A progress bar for runs expected to take over about a second (none when stderr is not a
/// terminal, which indicatif detects, or with --quiet).
/// A progress bar for a run of `seconds` expected wall time (none under a second, or quiet).
fn progress(seconds: f64, quiet: bool, label: &str) -> ProgressBar {
    if quiet || seconds < 1.0 {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(1000);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>18} [{bar:40}] {percent:>3}% {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_prefix(label.to_string());
    pb
}

/// Simulate one scenario; returns rows, metrics and wall time.
fn simulate(
    sc: &Scenario,
    quiet: bool,
    label: &str,
) -> Result<(Vec<TraceRow>, Metrics, f64), String> {
    let mut runner = Runner::new(sc)?;
    // about 1.5 µs per simulated tick
    let pb = progress(runner.total_ticks() as f64 * 1.5e-6, quiet, label);
    let t0 = std::time::Instant::now();
    let (rows, m) = runner.run(|f| pb.set_position((f * 1000.0) as u64));
    pb.finish_and_clear();
    Ok((rows, m, t0.elapsed().as_secs_f64()))
}

fn print_case(name: &str, m: &Metrics, wall: f64) {
    let faults: Vec<String> = m
        .faults
        .iter()
        .map(|f| format!("j{} {:?} @{:.3}s", f.joint + 1, f.fault, f.t))
        .collect();
    println!(
        "  {name:<24} {:>10.4} {:>10.4} {:>11.2e} {:>11.2e} {:>7.2} {:>7.2} {:>8.0}  {}",
        m.rms_task_error_mm,
        m.max_task_error_mm,
        m.rms_joint_error_rad[0],
        m.rms_joint_error_rad[1],
        m.peak_current_a[0],
        m.peak_current_a[1],
        wall * 1e9 / m.ticks.max(1) as f64,
        if faults.is_empty() {
            "-".to_string()
        } else {
            faults.join(", ")
        }
    );
}

fn table_header() {
    println!(
        "  {:<24} {:>10} {:>10} {:>11} {:>11} {:>7} {:>7} {:>8}  faults",
        "case", "rms [mm]", "max [mm]", "rms q1", "rms q2", "i1 [A]", "i2 [A]", "ns/tick"
    );
}

fn run(a: &RunArgs) -> Result<(), String> {
    let mut sc = load_scenario(&a.scenario)?;
    if let Some(c) = a.compensation {
        sc.friction.compensation = match c {
            CompArg3::None => CompensationKind::None,
            CompArg3::Static => CompensationKind::Static,
            CompArg3::Lugre => CompensationKind::Lugre,
        };
    }
    sc.validate()?;
    if !(a.pil_tolerance.is_finite() && a.pil_tolerance >= 0.0) {
        return Err(format!(
            "--pil-tolerance {}: must be finite and >= 0",
            a.pil_tolerance
        ));
    }
    let mut staging = Staging::new(&a.out)?;
    let (rows, m, wall, pil) = if a.pil {
        let firmware = a.firmware.clone().unwrap_or_else(pil::default_firmware);
        // about 0.75 ms per tick through QEMU's UART
        let pb = progress(sc.ticks() as f64 * 0.75e-3, a.quiet, "pil");
        let (rows, m, r) = pil::compare(&sc, &a.qemu, &firmware, |f| {
            pb.set_position((f * 1000.0) as u64)
        })?;
        pb.finish_and_clear();
        let wall = r.wall_seconds;
        (rows, m, wall, Some(r))
    } else {
        let (rows, m, wall) = simulate(&sc, a.quiet, "run")?;
        (rows, m, wall, None)
    };
    report::write_trace(&staging.path("trace.csv"), &rows)?;
    let mut case = report::case_json(
        &sc.name,
        comp_name(sc.friction.compensation),
        set_name(sc.friction.plant),
        &m,
        wall,
    );
    if let Some(r) = &pil {
        case["pil"] = pil_json(r, a.pil_tolerance);
    }
    std::fs::write(
        staging.path("summary.json"),
        serde_json::to_string_pretty(&case).map_err(|e| e.to_string())? + "\n",
    )
    .map_err(|e| e.to_string())?;
    report::run_plots(&mut staging, &rows)?;
    let files = staging.commit()?;
    println!(
        "servo-sim run: {} ({:?}, {} s, plant friction {}, compensation {})",
        sc.name,
        sc.control.structure,
        sc.simulation.duration,
        set_name(sc.friction.plant),
        comp_name(sc.friction.compensation)
    );
    table_header();
    print_case(comp_name(sc.friction.compensation), &m, wall);
    for f in files {
        println!("  wrote {}", f.display());
    }
    if let Some(r) = &pil {
        let d = &r.drive;
        println!(
            "  PIL (QEMU mps2-an386, Cortex-M4F): {} ticks in {:.1} s ({:.0} us/tick); \
             max |q_pil - q_host| = {:.3e} / {:.3e} rad, max |duty difference| = {:.3e} / {:.3e}, \
             {} ticks with differing duty",
            r.ticks,
            r.wall_seconds,
            r.wall_seconds * 1e6 / r.ticks.max(1) as f64,
            r.max_joint_difference_rad[0],
            r.max_joint_difference_rad[1],
            r.max_duty_difference[0],
            r.max_duty_difference[1],
            r.differing_ticks
        );
        println!(
            "  link: drive received {} frames (skipped {} bytes, {} bad headers, {} bad CRCs, {} late, \
             {} malformed); host retransmitted {}, dropped {} stale replies",
            d.link.frames,
            d.link.skipped,
            d.link.bad_header,
            d.link.bad_crc,
            d.late,
            d.malformed,
            r.host.retransmissions,
            r.host.stale_replies
        );
        let worst = r.max_joint_difference_rad[0].max(r.max_joint_difference_rad[1]);
        if worst.is_nan() || worst > a.pil_tolerance {
            return Err(format!(
                "PIL: the joint trajectories differ by {worst:.3e} rad, over --pil-tolerance {:e}",
                a.pil_tolerance
            ));
        }
    }
    Ok(())
}

fn pil_json(r: &pil::PilReport, tolerance: f64) -> serde_json::Value {
    let d = &r.drive;
    serde_json::json!({
        "ticks": r.ticks,
        "max_joint_difference_rad": r.max_joint_difference_rad,
        "max_duty_difference": r.max_duty_difference,
        "differing_ticks": r.differing_ticks,
        "tolerance_rad": tolerance,
        "wall_seconds": r.wall_seconds,
        "us_per_tick": r.wall_seconds * 1e6 / r.ticks.max(1) as f64,
        "drive_link": {
            "frames": d.link.frames,
            "skipped_bytes": d.link.skipped,
            "bad_header": d.link.bad_header,
            "bad_crc": d.link.bad_crc,
            "late": d.late,
            "malformed": d.malformed,
        },
        "host_link": {
            "retransmissions": r.host.retransmissions,
            "stale_replies": r.host.stale_replies,
        },
    })
}

fn compare(a: &CompareArgs) -> Result<(), String> {
    let base = load_scenario(&a.scenario)?;
    let plant = if base.friction.plant == FrictionSet::None {
        FrictionSet::Stiff
    } else {
        base.friction.plant
    };
    let mut cases = Vec::new();
    for (name, comp, fr) in [
        ("none", CompensationKind::None, plant),
        ("static", CompensationKind::Static, plant),
        ("lugre", CompensationKind::Lugre, plant),
        (
            "friction-free reference",
            CompensationKind::None,
            FrictionSet::None,
        ),
    ] {
        let mut sc = base.clone();
        sc.friction.compensation = comp;
        sc.friction.plant = fr;
        sc.friction.model = Some(plant);
        cases.push((name, sc));
    }
    for (_, sc) in &cases {
        sc.validate()?;
    }
    let mut staging = Staging::new(&a.out)?;
    let mut results = Vec::new();
    for (name, sc) in &cases {
        let (rows, m, wall) = simulate(sc, a.quiet, name)?;
        results.push((name.to_string(), sc.clone(), rows, m, wall));
    }
    let json_cases: Vec<_> = results
        .iter()
        .map(|(name, sc, _, m, wall)| {
            report::case_json(
                name,
                comp_name(sc.friction.compensation),
                set_name(sc.friction.plant),
                m,
                *wall,
            )
        })
        .collect();
    std::fs::write(
        staging.path("summary.json"),
        serde_json::to_string_pretty(
            &serde_json::json!({"scenario": base.name, "cases": json_cases}),
        )
        .map_err(|e| e.to_string())?
            + "\n",
    )
    .map_err(|e| e.to_string())?;
    let colors = [RED, MAGENTA, GREEN, BLACK];
    let mut series = vec![(
        "ideal",
        BLUE,
        results[0]
            .2
            .iter()
            .map(|r| (r.p_d[0], r.p_d[1]))
            .collect::<Vec<_>>(),
    )];
    for ((name, _, rows, _, _), c) in results.iter().zip(colors) {
        series.push((
            name.as_str(),
            c,
            rows.iter().map(|r| (r.p[0], r.p[1])).collect(),
        ));
    }
    report::figure(
        &staging.path("compare.png"),
        (900, 900),
        &[(
            "End-effector paths by compensation",
            "x [m]",
            "y [m]",
            series,
            true,
        )],
    )?;
    let mut errs = Vec::new();
    for ((name, _, rows, _, _), c) in results.iter().zip(colors) {
        errs.push((
            name.as_str(),
            c,
            rows.iter()
                .map(|r| (r.t, 1e3 * ((r.p[0] - r.p_d[0]).hypot(r.p[1] - r.p_d[1]))))
                .collect(),
        ));
    }
    report::figure(
        &staging.path("compare_errors.png"),
        (1000, 500),
        &[("Task-space error", "t [s]", "|p - p_d| [mm]", errs, false)],
    )?;
    let files = staging.commit()?;
    println!(
        "servo-sim compare: {} ({:?}, {} s, plant friction {})",
        base.name,
        base.control.structure,
        base.simulation.duration,
        set_name(plant)
    );
    table_header();
    for (name, _, _, m, wall) in &results {
        print_case(name, m, *wall);
    }
    for f in files {
        println!("  wrote {}", f.display());
    }
    Ok(())
}

fn tune(a: &TuneArgs) -> Result<(), String> {
    use host_sim::tuning::{self, LoopGains};
    let sc = load_scenario(&a.scenario)?;
    if a.joint > 1 {
        return Err(format!("--joint {}: must be 0 or 1", a.joint));
    }
    if !(a.start_scale.is_finite() && a.start_scale > 0.0) {
        return Err(format!("--start-scale {}: must be > 0", a.start_scale));
    }
    let lk = match a.loop_kind {
        LoopArg::Current => LoopKind::Current,
        LoopArg::Velocity => LoopKind::Velocity,
        LoopArg::Position => LoopKind::Position,
    };
    let design = tuning::scenario_gains(&sc, a.joint, lk)?;
    // a P-only loop gets an integral time to tune too: 10 time constants of its bandwidth
    let ti = if design.ti.is_finite() {
        design.ti
    } else {
        10.0 / design.kp
    };
    let start = LoopGains {
        kp: a.start_scale * design.kp,
        ti: ti / a.start_scale,
        td: 1e-4 * ti,
    };
    let mut staging = Staging::new(&a.out)?;
    println!(
        "servo-sim tune: {} joint {} {:?} loop, from kp {:.4e} Ti {:.4e} Td {:.4e}",
        sc.name, a.joint, lk, start.kp, start.ti, start.td
    );
    println!(
        "  {:>4} {:>12} {:>12} {:>12} {:>10} {:>8}",
        "iter", "kp", "Ti [s]", "Td [s]", "cost", "step"
    );
    let t = tuning::tune(&sc, a.joint, lk, start, |it| {
        println!(
            "  {:>4} {:>12.5e} {:>12.5e} {:>12.5e} {:>10.5} {:>8.4}",
            it.k, it.gains.kp, it.gains.ti, it.gains.td, it.cost, it.step
        );
    })?;
    let show = |name: &str, g: &LoopGains, i: &tuning::Indicators| {
        println!(
            "  {name:<8} overshoot {:>6.2} %  rise {:>8.4} s  settling {:>8.4} s  e_ss {:>9.2e}  ITAE {:>9.3e}  sat {:>5.3}  cost {:.4}  (kp {:.4e}, Ti {:.4e}, Td {:.4e})",
            i.overshoot_pct,
            i.rise_time,
            i.settling_time,
            i.steady_state_error,
            i.itae,
            i.saturation,
            i.cost,
            g.kp,
            g.ti,
            g.td
        );
    };
    show("initial", &t.initial.0, &t.initial.1);
    show("tuned", &t.tuned.0, &t.tuned.1);
    println!(
        "  cost {:.4} -> {:.4} ({:.1} % lower) in {} simulations",
        t.initial.1.cost,
        t.tuned.1.cost,
        100.0 * (1.0 - t.tuned.1.cost / t.initial.1.cost),
        t.simulations
    );
    std::fs::write(
        staging.path("tuned.toml"),
        tuning::toml_block(a.joint, lk, &t.tuned.0),
    )
    .map_err(|e| e.to_string())?;
    let summary = serde_json::json!({"joint": a.joint, "loop": format!("{lk:?}").to_lowercase(),
        "iterations": t.iterations, "initial": {"gains": t.initial.0, "indicators": t.initial.1},
        "tuned": {"gains": t.tuned.0, "indicators": t.tuned.1}, "simulations": t.simulations});
    std::fs::write(
        staging.path("tune.json"),
        serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n",
    )
    .map_err(|e| e.to_string())?;
    let (e, _) = tuning::experiment(a.joint, lk);
    let reference: Vec<(f64, f64)> = t
        .tuned
        .2
        .iter()
        .map(|p| (p.0, if p.0 >= e.at { e.size } else { 0.0 }))
        .collect();
    report::figure(
        &staging.path("tune.png"),
        (1000, 500),
        &[(
            "Step response: initial vs tuned",
            "t [s]",
            "measured",
            vec![
                ("reference", BLACK, reference),
                ("initial", RED, t.initial.2.clone()),
                ("tuned", BLUE, t.tuned.2.clone()),
            ],
            false,
        )],
    )?;
    for f in staging.commit()? {
        println!("  wrote {}", f.display());
    }
    Ok(())
}

fn identify(a: &IdentifyArgs) -> Result<(), String> {
    use host_sim::identify;
    let sc = load_scenario(&a.scenario)?;
    let Some(joint) = firmware_core::joint::Joint::from_index(a.joint) else {
        return Err(format!("--joint {}: must be 0 or 1", a.joint));
    };
    let truth = Runner::new(&sc)?.true_friction(joint);
    let mut staging = Staging::new(&a.out)?;
    println!(
        "servo-sim identify: {} joint {} (plant friction {})",
        sc.name,
        a.joint,
        set_name(sc.friction.plant)
    );
    let id = identify::identify(&sc, a.joint, |k, n| eprint!("\r  experiment {}/{n}", k + 1))?;
    eprintln!();
    let p = id.params;
    let rows = [
        (
            "Fc [N m]",
            f64::from(p.curve.coulomb),
            truth.map(|t| f64::from(t.curve.coulomb)),
        ),
        (
            "Fs [N m]",
            f64::from(p.curve.stiction),
            truth.map(|t| f64::from(t.curve.stiction)),
        ),
        (
            "vs [rad/s]",
            f64::from(p.curve.stribeck_velocity),
            truth.map(|t| f64::from(t.curve.stribeck_velocity)),
        ),
        (
            "sigma2 [N m s/rad]",
            f64::from(p.sigma2),
            truth.map(|t| f64::from(t.sigma2)),
        ),
        (
            "sigma0 [N m/rad]",
            f64::from(p.sigma0),
            truth.map(|t| f64::from(t.sigma0)),
        ),
        (
            "sigma1 [N m s/rad]",
            f64::from(p.sigma1),
            truth.map(|t| f64::from(t.sigma1)),
        ),
    ];
    println!(
        "  {:<20} {:>12} {:>12} {:>9}",
        "parameter", "identified", "true", "error"
    );
    for (name, v, t) in rows {
        match t {
            Some(t) => println!(
                "  {name:<20} {v:>12.5e} {t:>12.5e} {:>8.2} %",
                100.0 * (v / t - 1.0)
            ),
            None => println!("  {name:<20} {v:>12.5e} {:>12} {:>9}", "-", "-"),
        }
    }
    println!(
        "  Stribeck fit: {} points, RMS residual {:.2e} N m",
        id.points.len(),
        id.fit_rms
    );
    std::fs::write(
        staging.path("identified.toml"),
        identify::toml_block(a.joint, &p),
    )
    .map_err(|e| e.to_string())?;
    let json = serde_json::json!({"joint": a.joint, "points": id.points, "fit_rms": id.fit_rms,
        "identified": {"sigma0": p.sigma0, "sigma1": p.sigma1, "sigma2": p.sigma2, "coulomb": p.curve.coulomb,
            "stiction": p.curve.stiction, "stribeck_velocity": p.curve.stribeck_velocity}});
    std::fs::write(
        staging.path("identify.json"),
        serde_json::to_string_pretty(&json).map_err(|e| e.to_string())? + "\n",
    )
    .map_err(|e| e.to_string())?;
    // measured points against the fitted curve, log speed axis as ln(v)
    let pts: Vec<(f64, f64)> = id
        .points
        .iter()
        .map(|c| (c.v.log10(), c.friction))
        .collect();
    let curve: Vec<(f64, f64)> = (0..200)
        .map(|k| {
            let lv = -3.5 + 3.5 * f64::from(k) / 199.0;
            (
                lv,
                f64::from(p.curve.steady_state(10f64.powf(lv) as f32, p.sigma2)),
            )
        })
        .collect();
    report::figure(
        &staging.path("stribeck.png"),
        (900, 600),
        &[(
            "Stribeck curve: measured (through the drive) vs fitted",
            "log10 v [rad/s]",
            "friction [N m]",
            vec![("fitted", BLUE, curve), ("measured", RED, pts)],
            false,
        )],
    )?;
    for f in staging.commit()? {
        println!("  wrote {}", f.display());
    }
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
