//! `servo-sim calibrate-cogging`: measure a joint's anticogging table through the drive
//! ([`crate::anticogging`]), print its residual against the plant's true cogging and the
//! velocity ripple at 0.05 rad/s with and without it, and write DIR/anticogging.toml (the
//! `[anticogging]` block a scenario takes as is: this joint's new table and the other joint's
//! from the scenario, if it has one), DIR/anticogging.json and DIR/cogging.png.

use std::path::PathBuf;

use firmware_core::joint::Joint;
use plotters::style::{BLUE, RED};

use super::Failure;
use super::common::{load_scenario, print_written, write_file, write_json};
use crate::anticogging::{self, RIPPLE_SPEED};
use crate::report::{self, Staging};

/// Arguments of `servo-sim calibrate-cogging`.
#[derive(clap::Args, Clone)]
pub struct CalibrateCoggingArgs {
    /// Scenario file (TOML); the embedded default if omitted.
    scenario: Option<PathBuf>,
    /// Joint index (0: shoulder, 1: elbow).
    #[arg(long)]
    joint: usize,
    /// Motor speed of the calibration runs, rad/s.
    #[arg(long, default_value_t = 0.5)]
    motor_speed: f64,
    /// Output directory (anticogging.toml, anticogging.json, cogging.png).
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

/// Run `servo-sim calibrate-cogging`. A refused input or a faulted run writes nothing.
pub fn calibrate_cogging(a: &CalibrateCoggingArgs) -> Result<(), Failure> {
    let sc = load_scenario(&a.scenario)?;
    let Some(joint) = Joint::from_index(a.joint) else {
        return Err(Failure::Refused(format!(
            "--joint {}: must be 0 or 1",
            a.joint
        )));
    };
    // every refusal of the arguments before the header
    anticogging::check_motor_speed(a.motor_speed)?;
    let mut staging = Staging::new(&a.out)?;
    println!(
        "servo-sim calibrate-cogging: {} joint {} at {} rad/s motor speed",
        sc.name, a.joint, a.motor_speed
    );
    let c = anticogging::calibrate(&sc, joint, a.motor_speed)?;
    let without = anticogging::with_table(&sc, joint, None);
    let with = anticogging::with_table(&sc, joint, Some(&c.table));
    let ripple = [
        anticogging::velocity_ripple(&without, joint)?,
        anticogging::velocity_ripple(&with, joint)?,
    ];
    let truth = anticogging::true_table(&sc, joint);
    let amps: Vec<f64> = c.table.amps().iter().map(|a| f64::from(*a)).collect();
    let table_peak = amps.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    println!(
        "  table: {} bins, peak {table_peak:.4} A, {:.1} s simulated",
        amps.len(),
        c.duration
    );
    let residual = truth.as_ref().map(|t| anticogging::residual(&c.table, t));
    if let Some((rms, peak, size)) = residual {
        println!(
            "  against the plant's cogging (peak {size:.4} A): residual RMS {rms:.2e} A, \
             peak {peak:.2e} A ({:.2} % of the cogging's peak)",
            100.0 * peak / size
        );
    }
    println!(
        "  velocity ripple at {RIPPLE_SPEED} rad/s (RMS): {:.3e} rad/s without, {:.3e} with \
         ({:.1}x lower)",
        ripple[0],
        ripple[1],
        ripple[0] / ripple[1]
    );
    // the scenario's other table, if it has one, goes on in the block
    let other = sc.anticogging_tables()?;
    let mut tables = other.each_ref().map(Option::as_ref);
    *joint.of_mut(&mut tables) = Some(&c.table);
    write_file(
        &mut staging,
        "anticogging.toml",
        anticogging::toml_block(tables),
    )?;
    let json = serde_json::json!({
        "joint": a.joint, "motor_speed": a.motor_speed, "simulated_time": c.duration,
        "table": amps, "counts_per_rev": c.table.counts_per_rev(),
        "residual": residual.map(|(rms, peak, size)|
            serde_json::json!({"rms": rms, "peak": peak, "cogging_peak": size})),
        "velocity_ripple": {"speed": RIPPLE_SPEED, "without": ripple[0], "with": ripple[1]},
    });
    write_json(&mut staging, "anticogging.json", &json)?;
    let deg = |k: usize| 360.0 * k as f64 / amps.len() as f64;
    let mut series = vec![(
        "table (through the drive)",
        BLUE,
        amps.iter().enumerate().map(|(k, a)| (deg(k), *a)).collect(),
    )];
    if let Some(t) = &truth {
        series.push((
            "plant's cogging / Kt",
            RED,
            t.iter().enumerate().map(|(k, a)| (deg(k), *a)).collect(),
        ));
    }
    report::figure(
        &staging.path("cogging.png"),
        (900, 600),
        &[(
            "Anticogging table over one motor revolution",
            "motor angle [deg]",
            "current [A]",
            series,
            false,
        )],
    )?;
    print_written(&staging.commit()?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::Command;
    use super::super::common::testing::{is_png, parse_out, read_json, tmpdir};
    use super::*;
    use crate::scenario::Scenario;

    const COGGING: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/anticogging.toml");

    fn args(d: &std::path::Path, joint: &str) -> (CalibrateCoggingArgs, PathBuf) {
        let (Command::CalibrateCogging(a), out) =
            parse_out(d, &["calibrate-cogging", COGGING, "--joint", joint])
        else {
            panic!("not calibrate-cogging");
        };
        (a, out)
    }

    /// The elbow's table: 512 bins within 2 % of the plant's cogging at their peak (0.7 %
    /// measured), the ripple lower with it, and the block a scenario takes as is (its table the
    /// JSON's); a bad joint is refused with nothing written.
    #[test]
    fn calibrate_cogging_writes_a_block_a_scenario_takes() {
        let d = tmpdir("calibrate-cogging");
        let (a, out) = args(&d, "1");
        calibrate_cogging(&a).unwrap();
        let v = read_json(&out.join("anticogging.json"));
        let table = v["table"].as_array().unwrap();
        assert_eq!(table.len(), 512);
        let r = &v["residual"];
        let (peak, size) = (
            r["peak"].as_f64().unwrap(),
            r["cogging_peak"].as_f64().unwrap(),
        );
        assert!(peak < 0.02 * size, "{peak} of {size}");
        let ripple = &v["velocity_ripple"];
        assert!(ripple["without"].as_f64().unwrap() > 20.0 * ripple["with"].as_f64().unwrap());
        assert!(is_png(&out.join("cogging.png")));
        let block = std::fs::read_to_string(out.join("anticogging.toml")).unwrap();
        let text = std::fs::read_to_string(COGGING).unwrap() + &block;
        let sc = Scenario::from_toml(&text).unwrap();
        let t = sc.anticogging.table(Joint::Elbow, 16384).unwrap().unwrap();
        let first = table[0].as_f64().unwrap();
        assert!((f64::from(t.amps()[0]) - first).abs() < 1e-6 * first.abs().max(1e-3));
        assert!(sc.anticogging.shoulder.is_none());

        let d = tmpdir("calibrate-cogging-bad");
        let (a, out) = args(&d, "2");
        assert!(
            matches!(calibrate_cogging(&a), Err(Failure::Refused(m)) if m.contains("--joint 2"))
        );
        assert!(!out.exists());
    }
}
