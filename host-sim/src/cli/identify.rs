//! `servo-sim identify`: identify a joint's LuGre friction (Stribeck curve, sigma0, sigma1)
//! through the drive, print it against the plant's truth and write DIR/identified.toml,
//! DIR/identify.json and DIR/stribeck.png. The independent runs (the Stribeck speeds, the two
//! joints' presliding experiments, the model draws) go on `--jobs` threads ([`crate::pool`]);
//! the speedup is printed and written as `"parallel"` in identify.json, the one field that
//! depends on `--jobs`.

use std::path::PathBuf;

use plotters::style::{BLUE, RED};

use super::Failure;
use super::common::{load_scenario, print_written, set_name, write_file, write_json};
use crate::report::{self, Staging};
use crate::runner::Runner;

/// Arguments of `servo-sim identify`.
#[derive(clap::Args, Clone)]
pub struct IdentifyArgs {
    /// Scenario file (TOML); the embedded default if omitted.
    scenario: Option<PathBuf>,
    /// Joint index (0: shoulder, 1: elbow).
    #[arg(long)]
    joint: usize,
    /// Output directory (identified.toml, identify.json, stribeck.png; with --motor
    /// motor.toml, motor.json, motor.png).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Identify the motor (R, L, Ke, Kt, joint inertia and damping) instead of the friction.
    #[arg(long)]
    pub(super) motor: bool,
    /// With --motor: the current-loop crossover the gains are derived for, Hz (default the
    /// scenario's control.current_bandwidth_hz).
    #[arg(long)]
    pub(super) current_bandwidth_hz: Option<f64>,
    /// With --motor, processor in the loop: the identification runs on the firmware inside
    /// QEMU (boards/qemu-m4f, binary `pil`) over the emulated UART, as `run --pil` runs the
    /// stack.
    #[arg(long, requires = "motor")]
    pub(super) pil: bool,
    /// The PIL firmware ELF [default: the board crate's release build].
    #[arg(long, requires = "pil")]
    pub(super) firmware: Option<PathBuf>,
    /// The QEMU executable.
    #[arg(long, default_value = "qemu-system-arm", requires = "pil")]
    pub(super) qemu: String,
    /// Threads for the friction identification's independent runs [default: one per core];
    /// the result is the same whatever their number. Not with --motor (one run).
    #[arg(long)]
    pub(super) jobs: Option<usize>,
}

/// Run `servo-sim identify`: the friction identified, identified.toml, identify.json and
/// stribeck.png written into `--out`.
///
/// A diverged identification run is [`Failure::Diverged`] (exit 3), nothing written.
pub fn identify(a: &IdentifyArgs) -> Result<(), Failure> {
    use crate::identify;
    let sc = load_scenario(&a.scenario)?;
    let Some(joint) = firmware_core::joint::Joint::from_index(a.joint) else {
        return Err(Failure::Refused(format!(
            "--joint {}: must be 0 or 1",
            a.joint
        )));
    };
    if a.motor {
        if let Some(n) = a.jobs {
            return Err(Failure::Refused(format!(
                "--jobs {n}: only without --motor (the motor identification is one run)"
            )));
        }
        let firmware = a
            .firmware
            .clone()
            .unwrap_or_else(crate::pil::default_firmware);
        let pil = a.pil.then_some((a.qemu.as_str(), firmware.as_path()));
        return super::motor_id::identify_motor(&sc, joint, a.current_bandwidth_hz, &a.out, pil);
    }
    if let Some(b) = a.current_bandwidth_hz {
        return Err(Failure::Refused(format!(
            "--current-bandwidth-hz {b}: only with --motor"
        )));
    }
    let pool = crate::pool::Pool::new(a.jobs)?;
    let truth = Runner::new(&sc)?.true_friction(joint);
    let mut staging = Staging::new(&a.out)?;
    println!(
        "servo-sim identify: {} joint {} (plant friction {})",
        sc.name,
        a.joint,
        set_name(sc.friction.plant)
    );
    let (id, speedup) = identify::identify(&sc, joint, &pool, |k, n| {
        eprint!("\r  experiment {}/{n}", k + 1);
    })?;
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
    let b = &id.bristle;
    println!(
        "  presliding: sigma0 1-sigma {:.2e} N m/rad ({:.1} %), sigma1 1-sigma {:.2e} N m s/rad \
         ({:.1} %): the Cramer-Rao bound of the lines' scatter and the estimator's scatter over \
         the sub-count start, in quadrature (model chi2/dof {:.2}); the linear fit's bias \
         removed {:+.1} % / {:+.1} % (its chi2/dof {:.1}); {} lines, peak z/z_ss {:.2}, angle \
         RMS {:.2} counts of {:.2e} rad, {:.1} s simulated",
        b.sigma0_sd,
        100.0 * b.sigma0_sd / b.sigma0,
        b.damping_sd,
        100.0 * b.damping_sd / f64::from(p.sigma1).max(f64::MIN_POSITIVE),
        b.chi2_dof,
        100.0 * b.bias[0] / b.sigma0,
        100.0 * b.bias[1] / b.damping,
        b.linear_chi2_dof,
        b.points.len(),
        b.peak_ratio,
        b.angle_rms_counts,
        b.count,
        b.duration
    );
    println!("  parallel: {}", speedup.describe("independent runs"));
    write_file(
        &mut staging,
        "identified.toml",
        identify::toml_block(joint, &p),
    )?;
    let json = serde_json::json!({"joint": a.joint, "points": id.points, "fit_rms": id.fit_rms,
        "presliding": id.bristle, "bound": "1-sigma",
        "identified": {"sigma0": p.sigma0, "sigma1": p.sigma1, "sigma2": p.sigma2, "coulomb": p.curve.coulomb,
            "stiction": p.curve.stiction, "stribeck_velocity": p.curve.stribeck_velocity},
        "parallel": speedup.json()});
    write_json(&mut staging, "identify.json", &json)?;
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
    print_written(&staging.commit()?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::Command;
    use super::super::common::testing::{STEP_SCENARIO, is_png, parse_out, read_json, tmpdir};
    use super::*;

    /// Joint 0 of the step scenario (stiff friction): the Stribeck curve's Coulomb level and
    /// viscous term close to the truth (0.285 N m and 0.3 N m s/rad; the binary finds them
    /// within 0.01 % and 1.3 %), the gain block and the plot written.
    #[test]
    fn identify_finds_the_coulomb_level() {
        let d = tmpdir("identify");
        let (Command::Identify(a), out) =
            parse_out(&d, &["identify", STEP_SCENARIO, "--joint", "0"])
        else {
            panic!("not identify");
        };
        identify(&a).unwrap();
        let v = read_json(&out.join("identify.json"));
        let p = &v["identified"];
        let fc = p["coulomb"].as_f64().unwrap();
        assert!((fc / 0.285 - 1.0).abs() < 0.01, "Fc {fc}");
        let s2 = p["sigma2"].as_f64().unwrap();
        assert!((s2 / 0.3 - 1.0).abs() < 0.05, "sigma2 {s2}");
        assert!(v["points"].as_array().unwrap().len() > 10);
        assert!(out.join("identified.toml").exists() && is_png(&out.join("stribeck.png")));
    }

    /// The identification is the same bit for bit on one thread and on two: identify.json
    /// (every float as its shortest round-trip decimal, so to the bit: the curve points, the
    /// presliding lines and bounds, the identified set) and the gain block; only `"parallel"`
    /// differs. (The step scenario at a 200 us tick, to keep it short: the two runs take about
    /// 10 s in the test profile.)
    #[test]
    fn identify_is_bit_identical_on_one_and_two_threads() {
        let d = tmpdir("identify-jobs");
        let text = std::fs::read_to_string(STEP_SCENARIO).unwrap();
        assert!(text.contains("\ntick = 50e-6\n"));
        let sc = d.join("step-200us.toml");
        std::fs::write(&sc, text.replace("\ntick = 50e-6\n", "\ntick = 200e-6\n")).unwrap();
        let run = |jobs: &str| {
            let args = [
                "identify",
                sc.to_str().unwrap(),
                "--joint",
                "0",
                "--jobs",
                jobs,
            ];
            let (Command::Identify(a), out) = parse_out(&d.join(jobs), &args) else {
                panic!("not identify");
            };
            identify(&a).unwrap();
            let mut v = read_json(&out.join("identify.json"));
            let parallel = v.as_object_mut().unwrap().remove("parallel").unwrap();
            let block = std::fs::read_to_string(out.join("identified.toml")).unwrap();
            (v, parallel, block)
        };
        let (one, p1, block1) = run("1");
        let (two, p2, block2) = run("2");
        assert_eq!(one, two);
        assert_eq!(block1, block2);
        let bits = |v: &serde_json::Value| {
            let p = &v["identified"];
            let curve = v["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| &c["friction"]);
            [
                "sigma0",
                "sigma1",
                "sigma2",
                "coulomb",
                "stiction",
                "stribeck_velocity",
            ]
            .iter()
            .map(|k| &p[*k])
            .chain(curve)
            .chain([&v["presliding"]["sigma0_sd"], &v["fit_rms"]])
            .map(|x| x.as_f64().unwrap().to_bits())
            .collect::<Vec<u64>>()
        };
        assert_eq!(bits(&one), bits(&two));
        // 14 speeds, 2 presliding experiments, 2 x 6 model draws
        assert_eq!(
            (p1["jobs"].as_u64(), p2["jobs"].as_u64()),
            (Some(1), Some(2))
        );
        assert_eq!(
            (p1["tasks"].as_u64(), p2["tasks"].as_u64()),
            (Some(28), Some(28))
        );
    }

    /// `--jobs 0` is refused (exit 2), and so is `--jobs` with `--motor`, before anything is
    /// written.
    #[test]
    fn bad_jobs_are_refused() {
        let d = tmpdir("identify-jobs0");
        for (extra, message) in [
            (&[][..], "--jobs 0: must be at least 1"),
            (
                &["--motor"][..],
                "--jobs 0: only without --motor (the motor identification is one run)",
            ),
        ] {
            let args = [&["identify", "--joint", "1", "--jobs", "0"][..], extra].concat();
            let (Command::Identify(a), out) = parse_out(&d, &args) else {
                panic!("not identify");
            };
            assert_eq!(identify(&a), Err(Failure::Refused(message.to_string())));
            assert!(!out.exists());
        }
    }

    /// `--pil` runs only the motor identification, and a PIL firmware that is not there is
    /// refused by name before anything is written.
    #[test]
    fn identify_pil_needs_motor_and_the_firmware() {
        use clap::Parser;
        let argv = ["servo-sim", "identify", "--joint", "1", "--pil"];
        assert!(super::super::Cli::try_parse_from(argv).is_err());
        let d = tmpdir("identify-pil");
        let missing = d.join("no-such-pil");
        let (Command::Identify(a), out) = parse_out(
            &d,
            &[
                "identify",
                "--joint",
                "1",
                "--motor",
                "--pil",
                "--firmware",
                missing.to_str().unwrap(),
            ],
        ) else {
            panic!("not identify");
        };
        let Err(Failure::Refused(e)) = identify(&a) else {
            panic!("not refused");
        };
        assert!(e.contains("PIL firmware") && e.contains("not found"), "{e}");
        assert!(!out.join("motor.toml").exists());
    }
}
