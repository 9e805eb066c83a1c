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
