//! `servo-sim identify --motor`: identify a joint's motor through the drive
//! ([`crate::motor_id`]), print it against the plant's truth with the current-loop gains, and
//! write DIR/motor.toml (`[motor.identified.<joint>]`, a block a scenario takes as is),
//! DIR/motor.json and DIR/motor.png.

use std::path::Path;

use firmware_core::joint::Joint;
use plotters::style::{BLUE, RED};

use super::Failure;
use super::common::{print_written, write_file, write_json};
use crate::motor_id;
use crate::report::{self, Staging};
use crate::scenario::Scenario;

/// Run `identify --motor` on `joint` of `sc` and write its files into `out`; with `pil`
/// (QEMU, firmware ELF) on the firmware in QEMU.
pub(super) fn identify_motor(
    sc: &Scenario,
    joint: Joint,
    bandwidth_hz: Option<f64>,
    out: &Path,
    pil: Option<(&str, &Path)>,
) -> Result<(), Failure> {
    let hz = bandwidth_hz.unwrap_or(sc.control.current_bandwidth_hz);
    if !(hz.is_finite() && hz > 0.0 && hz * std::f64::consts::TAU <= 0.5 / sc.simulation.tick) {
        return Err(Failure::Refused(format!(
            "--current-bandwidth-hz {hz}: must be finite and > 0 and 2π f at most 0.5 / \
             simulation.tick = {} rad/s",
            0.5 / sc.simulation.tick
        )));
    }
    // the design needs ωc >= R/L: checked against the nominal motor the run starts from, and
    // again against the identified one after it
    let nominal = sc.motor.params(joint);
    let below_rl = |rl: f64, which: &str| {
        Failure::Refused(format!(
            "--current-bandwidth-hz {hz}: 2π f = {:.1} rad/s must be at least the {which} \
             R/L = {rl:.1} rad/s",
            hz * std::f64::consts::TAU
        ))
    };
    let rl0 = f64::from(nominal.resistance) / f64::from(nominal.inductance);
    if hz * std::f64::consts::TAU < rl0 {
        return Err(below_rl(rl0, "nominal motor's"));
    }
    let mut staging = Staging::new(out)?;
    println!(
        "servo-sim identify --motor: {} joint {}{}",
        sc.name,
        joint.index(),
        if pil.is_some() {
            " (PIL: the firmware in QEMU)"
        } else {
            ""
        }
    );
    let progress = |f: f64| eprint!("\r  {:3.0} %", 100.0 * f);
    let started = std::time::Instant::now();
    let m = match pil {
        None => motor_id::identify(sc, joint, None, hz, progress)?,
        Some((qemu, firmware)) => {
            let (m, log) = motor_id::identify_pil(sc, joint, None, hz, qemu, firmware, progress)?;
            let ticks = (m.duration / sc.simulation.tick).round();
            eprintln!();
            println!(
                "  PIL: {:.0} ticks in {:.1} s ({:.0} us/tick); the firmware: {}",
                ticks,
                started.elapsed().as_secs_f64(),
                1e6 * started.elapsed().as_secs_f64() / ticks,
                log.lines().last().unwrap_or("")
            );
            m
        }
    };
    eprintln!();
    let e = &m.estimate;
    let rl = f64::from(e.electrical.resistance) / f64::from(e.electrical.inductance);
    if hz * std::f64::consts::TAU < rl {
        return Err(below_rl(rl, "identified"));
    }
    let t = &m.truth;
    let rows = [
        ("R [ohm]", f64::from(e.electrical.resistance), t.resistance),
        ("L [H]", f64::from(e.electrical.inductance), t.inductance),
        (
            "Ke [V s/rad]",
            f64::from(e.back_emf_constant),
            t.back_emf_constant,
        ),
        (
            "Kt [N m/A]",
            f64::from(e.torque_constant),
            t.torque_constant,
        ),
        ("J [kg m^2]", f64::from(e.joint_inertia), t.joint_inertia),
        ("b [N m s/rad]", f64::from(e.damping), t.damping),
        ("Fc [N m]", f64::from(e.coulomb), t.coulomb),
    ];
    println!(
        "  {:<16} {:>12} {:>12} {:>9}",
        "parameter", "identified", "true", "error"
    );
    for (name, v, t) in rows {
        println!(
            "  {name:<16} {v:>12.5e} {t:>12.5e} {:>8.2} %",
            100.0 * (v / t - 1.0)
        );
    }
    println!(
        "  ADC offset {:.4} A; current loop at {hz} Hz: kp {:.4} V/A, Ti {:.4e} s (true R, L: {:.4}, {:.4e})",
        e.electrical.current_offset, m.gains.kp, m.gains.ti, m.true_gains.kp, m.true_gains.ti
    );
    println!(
        "  the joint moved at most {:.3} mrad from where the current steps began",
        1e3 * m.resistance_excursion
    );
    if let (Some(tw), Some(r)) = (e.electrical.temperature, e.electrical.reference_resistance) {
        println!(
            "  winding estimate {tw:.2} °C during the steps: R at the model's reference {r:.5} ohm"
        );
    }
    if !m.rotor_inertia_identified {
        println!(
            "  rotor inertia: J - D_jj is not clearly positive (under 2 % of J): the block keeps \
             the nominal {:.4e} kg m^2",
            m.rotor_inertia
        );
    }
    let block = motor_id::checked_block(&m, sc).map_err(Failure::Refused)?;
    write_file(&mut staging, "motor.toml", block)?;
    let err = |v: f64, t: f64| v / t - 1.0;
    let json = serde_json::json!({
        "joint": joint.index(),
        "pil": pil.is_some(),
        "pose": m.pose,
        "duration": m.duration,
        "resistance_excursion": m.resistance_excursion,
        "identified": {
            "resistance": e.electrical.resistance,
            "reference_resistance": e.electrical.reference_resistance,
            "temperature": e.electrical.temperature,
            "inductance": e.electrical.inductance,
            "current_offset": e.electrical.current_offset,
            "back_emf_constant": e.back_emf_constant,
            "torque_constant": e.torque_constant,
            "joint_inertia": e.joint_inertia,
            "damping": e.damping,
            "coulomb": e.coulomb,
            "rotor_inertia": m.rotor_inertia,
            "rotor_inertia_identified": m.rotor_inertia_identified,
            "viscous_friction": m.viscous_friction,
        },
        "true": t,
        "relative_error": rows.iter().map(|(n, v, t)| ((*n).to_string(), err(*v, *t))).collect::<std::collections::BTreeMap<_, _>>(),
        "current_loop": m.gains,
        "current_loop_true": m.true_gains,
    });
    write_json(&mut staging, "motor.json", &json)?;
    let iv: Vec<(f64, f64)> = m.samples.iter().map(|s| (s.t, s.current)).collect();
    let uv: Vec<(f64, f64)> = m.samples.iter().map(|s| (s.t, s.voltage)).collect();
    let wv: Vec<(f64, f64)> = m.samples.iter().map(|s| (s.t, s.speed)).collect();
    report::figure(
        &staging.path("motor.png"),
        (1000, 900),
        &[
            (
                "motor identification: measured current and applied voltage",
                "t [s]",
                "A, V",
                vec![("current [A]", BLUE, iv), ("voltage [V]", RED, uv)],
                false,
            ),
            (
                "measured joint speed",
                "t [s]",
                "rad/s",
                vec![("speed", BLUE, wv)],
                false,
            ),
        ],
    )?;
    print_written(&staging.commit()?);
    Ok(())
}
