//! What the subcommands share: loading a scenario, the names of compensations and friction
//! sets, the progress bar, simulating a scenario with it, the metrics table and CSV output.

use std::path::{Path, PathBuf};

use crate::output;
use crate::report::{PlotRows, Staging, TraceWriter};
use crate::runner::{Metrics, Runner, TraceRow};
use crate::scenario::{CompensationKind, FrictionSet, Scenario};
use indicatif::{ProgressBar, ProgressStyle};

/// The scenario at `path`, or the embedded default.
pub(super) fn load_scenario(path: &Option<PathBuf>) -> Result<Scenario, String> {
    match path {
        Some(p) => Scenario::load(p),
        None => Ok(Scenario::default_scenario()),
    }
}

/// The scenario name of compensation `c`.
pub fn comp_name(c: CompensationKind) -> &'static str {
    match c {
        CompensationKind::None => "none",
        CompensationKind::Static => "static",
        CompensationKind::Lugre => "lugre",
    }
}

/// The scenario name of friction set `s`.
pub fn set_name(s: FrictionSet) -> &'static str {
    match s {
        FrictionSet::None => "none",
        FrictionSet::Paper => "paper",
        FrictionSet::Stiff => "stiff",
    }
}

/// A progress bar for a run of `seconds` expected wall time (none under a second, with --quiet,
/// or when stderr is not a terminal, which indicatif detects).
pub(super) fn progress(seconds: f64, quiet: bool, label: &str) -> ProgressBar {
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

/// A progress bar over `cases` cases with the time left (hidden with --quiet or when stderr
/// is not a terminal).
pub(super) fn progress_cases(cases: u64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(cases);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix:>8} [{bar:40}] {pos}/{len} cases, {elapsed} elapsed, {eta} left",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_prefix("sweep");
    pb
}

/// Simulate one scenario, its rows streamed into the CSV file `trace` if given; returns the
/// rows kept for the plots ([`PlotRows`]: at most 20 001 whatever the run's length), the
/// metrics (with [`Metrics::diverged`] if the run diverged) and the wall time.
pub(super) fn simulate(
    sc: &Scenario,
    quiet: bool,
    label: &str,
    trace: Option<&Path>,
) -> Result<(Vec<TraceRow>, Metrics, f64), String> {
    let mut runner = Runner::new(sc)?;
    // about 1.5 µs per simulated tick
    let pb = progress(runner.total_ticks() as f64 * 1.5e-6, quiet, label);
    let t0 = std::time::Instant::now();
    let (rows, m) = record(runner.expected_rows(), trace, |sink| {
        runner.run_streaming(|f| pb.set_position((f * 1000.0) as u64), sink)
    })?;
    pb.finish_and_clear();
    // a run a signal stopped is not finished: nothing more is made of it
    crate::interrupt::check().map_err(|i| i.to_string())?;
    Ok((rows, m, t0.elapsed().as_secs_f64()))
}

/// Run `run`, whose rows (about `expected_rows` of them) go to the sink it is given: streamed
/// into the CSV file `trace` if given and decimated for the plots ([`PlotRows`]); returns the
/// plot rows and what `run` returned.
pub(super) fn record<T>(
    expected_rows: u64,
    trace: Option<&Path>,
    run: impl FnOnce(&mut dyn FnMut(&TraceRow) -> Result<(), String>) -> Result<T, String>,
) -> Result<(Vec<TraceRow>, T), String> {
    let mut plot = PlotRows::new(expected_rows);
    let mut writer = trace.map(TraceWriter::create).transpose()?;
    let out = run(&mut |row| {
        plot.push(row);
        writer.as_mut().map_or(Ok(()), |w| w.row(row))
    })?;
    if let Some(w) = writer {
        w.finish()?;
    }
    Ok((plot.finish(), out))
}

/// One row of the metrics table (see [`table_header`]).
pub(super) fn print_case(name: &str, m: &Metrics, wall: f64) {
    let faults: Vec<String> = m
        .faults
        .iter()
        .map(|f| format!("j{} {:?} @{:.3}s", f.joint.index() + 1, f.fault, f.t))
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

/// The header of the metrics table.
pub(super) fn table_header() {
    println!(
        "  {:<24} {:>10} {:>10} {:>11} {:>11} {:>7} {:>7} {:>8}  faults",
        "case", "rms [mm]", "max [mm]", "rms q1", "rms q2", "i1 [A]", "i2 [A]", "ns/tick"
    );
}

/// Write `contents` to the file `name` of `staging`.
pub(super) fn write_file(
    staging: &mut Staging,
    name: &str,
    contents: impl AsRef<[u8]>,
) -> Result<(), String> {
    std::fs::write(staging.path(name), contents).map_err(|e| e.to_string())
}

/// Write `value` as pretty-printed JSON with a final newline to the file `name` of `staging`.
pub(super) fn write_json(
    staging: &mut Staging,
    name: &str,
    value: &serde_json::Value,
) -> Result<(), String> {
    let text = serde_json::to_string_pretty(value).map_err(|e| e.to_string())? + "\n";
    write_file(staging, name, text)
}

/// The files written, as `wrote A, B`.
pub(super) fn written(files: &[PathBuf]) -> String {
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    format!("wrote {}", names.join(", "))
}

/// One `  wrote PATH` line per file written.
pub(super) fn print_written(files: &[PathBuf]) {
    for f in files {
        println!("  wrote {}", f.display());
    }
}

/// Write rows to the CSV file `path` as a whole ([`output::write_atomically`]): a failure
/// leaves no partial output.
pub(super) fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl Iterator<Item = Vec<String>>,
) -> Result<(), String> {
    output::write_atomically(path, |tmp| {
        let result = (|| -> Result<(), Box<dyn std::error::Error>> {
            let mut w = csv::Writer::from_path(tmp)?;
            w.write_record(header)?;
            for r in rows {
                w.write_record(&r)?;
            }
            w.flush()?;
            Ok(())
        })();
        result.map_err(|e| format!("{}: {e}", path.display()))
    })
}

#[cfg(test)]
pub(super) mod testing {
    //! Helpers of the subcommands' tests.

    use std::path::{Path, PathBuf};

    use super::super::{Cli, Command};
    use clap::Parser;

    /// A fresh, empty directory for test `name`.
    pub(in crate::cli) fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("servo-sim-unit-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// The scenario file `name` of the crate's `scenarios/` with its `duration = 10.0` cut to
    /// `duration` s, written into `dir`.
    pub(in crate::cli) fn short_scenario(dir: &Path, name: &str, duration: &str) -> PathBuf {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("scenarios")
                .join(name),
        )
        .unwrap();
        assert!(text.contains("duration = 10.0"));
        let path = dir.join(name);
        std::fs::write(
            &path,
            text.replace("duration = 10.0", &format!("duration = {duration}")),
        )
        .unwrap();
        path
    }

    /// The subcommand `args` (after the program name) parse to.
    pub(in crate::cli) fn parse(args: &[&str]) -> Command {
        Cli::try_parse_from(std::iter::once("servo-sim").chain(args.iter().copied()))
            .unwrap()
            .command
            .unwrap()
    }

    /// The command line `args` (after the program name) with `--out DIR/out` appended, and
    /// that output directory.
    pub(in crate::cli) fn parse_out(dir: &Path, args: &[&str]) -> (Command, PathBuf) {
        let out = dir.join("out");
        let with_out = [args, &["--out", out.to_str().unwrap()]].concat();
        (parse(&with_out), out)
    }

    /// The crate's step scenario (1 s, stiff friction).
    pub(in crate::cli) const STEP_SCENARIO: &str =
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/step.toml");

    /// The JSON file at `path`.
    pub(in crate::cli) fn read_json(path: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    /// `path` is a PNG image of some size.
    pub(in crate::cli) fn is_png(path: &Path) -> bool {
        std::fs::read(path).is_ok_and(|b| b.len() > 1000 && b.starts_with(b"\x89PNG\r\n\x1a\n"))
    }
}
