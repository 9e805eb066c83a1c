//! The `servo-sim` command line as a library: the clap types ([`Cli`], [`Command`]) and one
//! module per subcommand, each with a `pub fn` that takes its parsed arguments and returns a
//! `Result`, so that the subcommands run (and are tested) in process. The binary is
//! [`main_with`] on the process arguments.
//!
//! | module | subcommand |
//! |---|---|
//! | [`run`] | simulate a scenario: trace, summary, plots; optionally processor in the loop |
//! | [`compare`] | the compensations side by side on the friction plant |
//! | [`tune`] | tune one loop's gains by gradient descent |
//! | [`identify`] | identify a joint's LuGre friction through the drive |
//! | [`cogging`] | calibrate a joint's anticogging table through the drive |
//! | [`step`] | step response of one joint |
//! | [`frequency_response`] | a chirp through one joint's drive: open loop, plant, resonance |
//! | [`friction`] | the classic LuGre experiments on a unit mass |
//! | [`sweep`] | a scenario over a grid or Monte Carlo draws of its fields; shards merged |

use std::ffi::OsString;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::interrupt::{self, Interrupted};

pub mod cogging;
mod common;
pub mod compare;
pub mod frequency_response;
pub mod friction;
pub mod identify;
mod motor_id;
pub mod run;
pub mod step;
pub mod sweep;
pub mod tune;

pub use cogging::CalibrateCoggingArgs;
pub use common::{comp_name, set_name};
pub use compare::CompareArgs;
pub use frequency_response::FrequencyResponseArgs;
pub use friction::FrictionArgs;
pub use identify::IdentifyArgs;
pub use run::RunArgs;
pub use step::StepArgs;
pub use sweep::{MergeArgs, SweepArgs};
pub use tune::TuneArgs;

/// The parsed command line.
#[derive(Parser)]
#[command(
    name = "servo-sim",
    version,
    about = "Closed-loop servo simulator for firmware-core"
)]
pub struct Cli {
    #[command(subcommand)]
    /// The subcommand; `compare` if none.
    pub command: Option<Command>,
}

/// A subcommand.
#[derive(Subcommand)]
pub enum Command {
    /// Simulate a scenario: summary, DIR/trace.csv, DIR/summary.json and PNG plots.
    Run(RunArgs),
    /// Compensation none, static and lugre on the friction plant plus a friction-free reference.
    Compare(CompareArgs),
    /// Tune one loop's (kp, Ti, Td) by gradient descent on a step-response cost (second seed).
    Tune(TuneArgs),
    /// Identify a joint's LuGre friction (Stribeck curve, sigma0, sigma1) through the drive.
    Identify(IdentifyArgs),
    /// Calibrate a joint's anticogging table through the drive (written as a scenario block).
    CalibrateCogging(CalibrateCoggingArgs),
    /// Step response of one joint (SPEC motor, default cascade tuning).
    Step(StepArgs),
    /// A chirp through one joint's drive: the velocity loop's open loop and the plant as the
    /// drive measures them, the resonance of a compliant joint; DIR/frequency_response.csv,
    /// .json and .png.
    FrequencyResponse(FrequencyResponseArgs),
    /// Run a scenario over a grid or Monte Carlo draws of its fields on every core:
    /// DIR/cases.csv, summary.json, plots and the worst cases as scenario files.
    Sweep(SweepArgs),
    /// Join sweep shards' directories (`sweep --shard I/N`) into what one run would write.
    Merge(MergeArgs),
    /// The classic LuGre experiments (1995 paper) on a unit mass with firmware-core's discrete
    /// friction model.
    Friction(FrictionArgs),
}

/// Exit code of a refused input (a bad scenario, parameter file or flag): nothing written.
pub const EXIT_REFUSED: u8 = 2;
/// Exit code of a run that diverged (its state left the physical bounds): the summary marked
/// `"diverged"` written, no plots.
pub const EXIT_DIVERGED: u8 = 3;

/// Why a subcommand failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failure {
    /// Bad input or an I/O error: exit [`EXIT_REFUSED`].
    Refused(String),
    /// The simulation diverged: exit [`EXIT_DIVERGED`].
    Diverged(String),
    /// A signal stopped it ([`interrupt`]): exit 128 + the signal number, nothing written.
    Interrupted(Interrupted),
}

impl Failure {
    /// The process exit code.
    pub const fn exit_code(&self) -> u8 {
        match self {
            Self::Refused(_) => EXIT_REFUSED,
            Self::Diverged(_) => EXIT_DIVERGED,
            Self::Interrupted(i) => i.exit_code(),
        }
    }
}

impl Failure {
    /// The outcome of an experiment's run (`what`: "identification", "anticogging"): a
    /// pending signal, a divergence or the first fault as the failure it is.
    pub fn from_run(m: &crate::runner::Metrics, what: &str) -> Result<(), Self> {
        interrupt::check().map_err(Self::Interrupted)?;
        if let Some(d) = &m.diverged {
            return Err(Self::Diverged(format!("the {what} run: {d}")));
        }
        if let Some(f) = m.faults.first() {
            return Err(Self::Refused(format!(
                "{what} run faulted: {} {:?} at {:.3} s",
                f.joint, f.fault, f.t
            )));
        }
        Ok(())
    }
}

impl From<String> for Failure {
    fn from(msg: String) -> Self {
        Self::Refused(msg)
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Refused(m) => f.write_str(m),
            Self::Diverged(m) => write!(f, "diverged: {m}"),
            Self::Interrupted(i) => write!(f, "{i}: stopped, nothing written"),
        }
    }
}

/// Parse `args` (the program name first) and run the subcommand: exit code 0 on success,
/// [`EXIT_REFUSED`] (2) with `servo-sim: <message>` on stderr for bad input,
/// [`EXIT_DIVERGED`] (3) with `servo-sim: diverged: <what, where, when>` for a run that
/// diverged, 128 + N for signal N ([`interrupt`]; 130 for SIGINT) (and clap's own codes for
/// bad usage).
pub fn main_with<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = Cli::parse_from(args);
    if let Err(e) = interrupt::install() {
        eprintln!("servo-sim: {e}");
        return ExitCode::from(EXIT_REFUSED);
    }
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            // what was refused once a signal was pending was refused because of it (a
            // divergence is the run's own, and its summary was written)
            let f = match (f, interrupt::pending()) {
                (Failure::Refused(_), Some(i)) => Failure::Interrupted(i),
                (f, _) => f,
            };
            eprintln!("servo-sim: {f}");
            ExitCode::from(f.exit_code())
        }
    }
}

/// Run the subcommand of `cli`; with none, `compare` on the embedded default into `./out`.
pub fn dispatch(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Some(Command::Run(a)) => run::run(&a),
        Some(Command::Compare(a)) => compare::compare(&a),
        Some(Command::Tune(a)) => tune::tune(&a),
        Some(Command::Identify(a)) => identify::identify(&a),
        Some(Command::CalibrateCogging(a)) => cogging::calibrate_cogging(&a),
        Some(Command::Step(a)) => step::step(&a).map(drop).map_err(Failure::from),
        Some(Command::FrequencyResponse(a)) => frequency_response::frequency_response(&a).map(drop),
        Some(Command::Friction(a)) => friction::friction(&a).map(drop),
        Some(Command::Sweep(a)) => sweep::sweep(&a),
        Some(Command::Merge(a)) => sweep::merge(&a),
        None => compare::compare(&CompareArgs::default()),
    }
}
