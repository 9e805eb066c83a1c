//! `servo-sim run`: simulate one scenario, write DIR/trace.csv, DIR/summary.json and the PNG
//! plots and print the metrics; with `--pil`, run the firmware stack in QEMU instead and check
//! it against the same scenario run in this process.

use std::path::PathBuf;

use clap::ValueEnum;

use super::Failure;
use super::common::{
    comp_name, load_scenario, print_case, print_written, progress, record, set_name, simulate,
    table_header, write_json, written,
};
use crate::pil;
use crate::report::{self, Staging};
use crate::scenario::CompensationKind;

/// Arguments of `servo-sim run`.
#[derive(clap::Args, Clone)]
pub struct RunArgs {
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

#[derive(Clone, Copy, ValueEnum)]
enum CompArg3 {
    None,
    Static,
    Lugre,
}

/// Run `servo-sim run`: simulate the scenario (or run it processor in the loop), write the
/// trace, summary and plots into `--out` and print the metrics.
pub fn run(a: &RunArgs) -> Result<(), Failure> {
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
        return Err(Failure::Refused(format!(
            "--pil-tolerance {}: must be finite and >= 0",
            a.pil_tolerance
        )));
    }
    let mut staging = Staging::new(&a.out)?;
    let trace = staging.path("trace.csv");
    let (rows, m, wall, pil) = if a.pil {
        let firmware = a.firmware.clone().unwrap_or_else(pil::default_firmware);
        // about 0.75 ms per tick through QEMU's UART
        let pb = progress(sc.ticks() as f64 * 0.75e-3, a.quiet, "pil");
        let (rows, (m, r)) = record(sc.trace_rows(), Some(&trace), |sink| {
            pil::compare_streaming(
                &sc,
                &a.qemu,
                &firmware,
                |f| pb.set_position((f * 1000.0) as u64),
                sink,
            )
        })?;
        pb.finish_and_clear();
        let wall = r.wall_seconds;
        (rows, m, wall, Some(r))
    } else {
        let (rows, m, wall) = simulate(&sc, a.quiet, "run", Some(&trace))?;
        (rows, m, wall, None)
    };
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
    if let Some(d) = &m.diverged {
        case["diverged"] = d.json();
    }
    write_json(&mut staging, "summary.json", &case)?;
    if let Some(d) = &m.diverged {
        // no plots of it: the trace holds the rows up to the last tick within the bounds
        let files = staging.commit()?;
        return Err(Failure::Diverged(format!(
            "{d}; the run stopped there: {} (no plots)",
            written(&files)
        )));
    }
    report::run_plots(&mut staging, &rows)?;
    crate::motion_profile::plot(&mut staging, &sc)?;
    let files = staging.commit()?;
    let uptime = match sc.simulation.start_time {
        0.0 => String::new(),
        t => format!(" from an uptime of {t} s"),
    };
    println!(
        "servo-sim run: {} ({:?}, {} s{uptime}, plant friction {}, compensation {})",
        sc.name,
        sc.control.structure,
        sc.simulation.duration,
        set_name(sc.friction.plant),
        comp_name(sc.friction.compensation)
    );
    table_header();
    print_case(comp_name(sc.friction.compensation), &m, wall);
    print_written(&files);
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
            return Err(Failure::Refused(format!(
                "PIL: the joint trajectories differ by {worst:.3e} rad, over --pil-tolerance {:e}",
                a.pil_tolerance
            )));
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

#[cfg(test)]
mod tests {
    use super::super::Command;
    use super::super::common::testing::{is_png, parse_out, read_json, short_scenario, tmpdir};
    use super::*;

    /// 0.2 s of the default scenario with the static compensation: the trace at 1 kHz, the
    /// summary and the plots (the binary prints 0.0138 mm RMS for it; the 10 s run 0.036).
    #[test]
    fn run_writes_trace_summary_and_plots() {
        let d = tmpdir("run");
        let scen = short_scenario(&d, "default.toml", "0.2");
        let scen = scen.to_str().unwrap();
        let args = ["run", scen, "--compensation", "static", "--quiet"];
        let (Command::Run(a), out) = parse_out(&d, &args) else {
            panic!("not run");
        };
        run(&a).unwrap();
        let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
        assert_eq!(trace.lines().count(), 1 + 200, "0.2 s at 1 kHz");
        let v = read_json(&out.join("summary.json"));
        assert_eq!(v["compensation"], "static");
        assert_eq!(v["sim_seconds"].as_f64(), Some(0.2));
        let rms = v["rms_task_error_mm"].as_f64().unwrap();
        // measured 0.0138 mm (the binary prints the same): within 20 %
        assert!((rms / 0.0138 - 1.0).abs() < 0.2, "rms {rms} mm");
        for f in ["path.png", "errors.png", "currents.png"] {
            assert!(is_png(&out.join(f)), "{f}");
        }
    }

    /// A bad tolerance is refused with its value named before anything is written.
    #[test]
    fn bad_pil_tolerance_writes_nothing() {
        let d = tmpdir("run-bad");
        let (Command::Run(a), out) = parse_out(&d, &["run", "--pil", "--pil-tolerance=-1"]) else {
            panic!("not run");
        };
        let err = "--pil-tolerance -1: must be finite and >= 0";
        assert_eq!(run(&a), Err(Failure::Refused(err.to_string())));
        assert!(!out.exists());
    }
}
