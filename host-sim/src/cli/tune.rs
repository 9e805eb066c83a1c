//! `servo-sim tune`: tune one loop's `(kp, Ti, Td)` by gradient descent on a step-response
//! cost, printing the iterations and writing DIR/tuned.toml, DIR/tune.json and DIR/tune.png.
//! The independent simulations (each gradient's, the final two) run on `--jobs` threads
//! ([`crate::pool`]); the speedup is printed and written as `"parallel"` in tune.json, the one
//! field that depends on `--jobs`.

use std::path::PathBuf;

use clap::ValueEnum;
use plotters::style::{BLACK, BLUE, RED};

use super::Failure;
use super::common::{load_scenario, print_written, write_file, write_json};
use crate::report::{self, Staging};
use crate::scenario::LoopKind;

/// Arguments of `servo-sim tune`.
#[derive(clap::Args, Clone)]
pub struct TuneArgs {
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
    /// Threads for the independent simulations [default: one per core]; the result is the
    /// same whatever their number.
    #[arg(long)]
    jobs: Option<usize>,
}

#[derive(Clone, Copy, ValueEnum)]
enum LoopArg {
    Current,
    Velocity,
    Position,
}

/// Run `servo-sim tune`: the loop tuned, tuned.toml, tune.json and tune.png written into `--out`.
///
/// A search that ends on gains whose step response diverged (the start diverged and no
/// neighbour did better) is [`Failure::Diverged`], with nothing written.
pub fn tune(a: &TuneArgs) -> Result<(), Failure> {
    use crate::tuning::{self, LoopGains};
    let sc = load_scenario(&a.scenario)?;
    let Some(joint) = firmware_core::joint::Joint::from_index(a.joint) else {
        return Err(Failure::Refused(format!(
            "--joint {}: must be 0 or 1",
            a.joint
        )));
    };
    if !(a.start_scale.is_finite() && a.start_scale > 0.0) {
        return Err(Failure::Refused(format!(
            "--start-scale {}: must be > 0",
            a.start_scale
        )));
    }
    let lk = match a.loop_kind {
        LoopArg::Current => LoopKind::Current,
        LoopArg::Velocity => LoopKind::Velocity,
        LoopArg::Position => LoopKind::Position,
    };
    let pool = crate::pool::Pool::new(a.jobs)?;
    let design = tuning::scenario_gains(&sc, joint, lk)?;
    // a P-only loop gets an integral time to tune too: 10 time constants of its bandwidth
    let ti = design.ti.unwrap_or(10.0 / design.kp);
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
    let (t, speedup) = tuning::tune(&sc, joint, lk, start, &pool, |it| {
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
    if let Some(d) = &t.tuned.1.diverged {
        return Err(Failure::Diverged(format!(
            "the step response of the best gains found diverged: {d}; nothing written"
        )));
    }
    println!(
        "  cost {:.4} -> {:.4} ({:.1} % lower) in {} simulations",
        t.initial.1.cost,
        t.tuned.1.cost,
        100.0 * (1.0 - t.tuned.1.cost / t.initial.1.cost),
        t.simulations
    );
    let parallel = format!("of the {} simulations", t.simulations);
    println!("  parallel: {}", speedup.describe(&parallel));
    write_file(
        &mut staging,
        "tuned.toml",
        tuning::toml_block(joint, lk, &t.tuned.0),
    )?;
    let summary = serde_json::json!({"joint": a.joint, "loop": format!("{lk:?}").to_lowercase(),
        "iterations": t.iterations, "initial": {"gains": t.initial.0, "indicators": t.initial.1},
        "tuned": {"gains": t.tuned.0, "indicators": t.tuned.1}, "simulations": t.simulations,
        "parallel": speedup.json()});
    write_json(&mut staging, "tune.json", &summary)?;
    let (e, _) = tuning::experiment(joint, lk);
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
    print_written(&staging.commit()?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::Command;
    use super::super::common::testing::{STEP_SCENARIO, is_png, parse_out, read_json, tmpdir};
    use super::*;
    use crate::scenario::Scenario;

    /// Joint 1's current loop from the deliberately poor start (cost 1.036, as the binary
    /// reports): a lower cost, a gain block the scenario accepts, and the plot.
    #[test]
    fn tune_lowers_the_cost_and_writes_a_block() {
        let d = tmpdir("tune");
        let args = ["tune", STEP_SCENARIO, "--loop", "current", "--joint", "1"];
        let (Command::Tune(a), out) = parse_out(&d, &args) else {
            panic!("not tune");
        };
        tune(&a).unwrap();
        let v = read_json(&out.join("tune.json"));
        assert_eq!(v["loop"], "current");
        let cost = |k: &str| v[k]["indicators"]["cost"].as_f64().unwrap();
        assert!(
            (cost("initial") - 1.036).abs() < 0.01,
            "{}",
            cost("initial")
        );
        assert!(cost("tuned") < cost("initial"));
        let block = std::fs::read_to_string(out.join("tuned.toml")).unwrap();
        let text = std::fs::read_to_string(STEP_SCENARIO).unwrap() + "\n" + &block;
        Scenario::from_toml(&text).unwrap();
        assert!(is_png(&out.join("tune.png")));
    }

    /// The search is the same bit for bit on one thread and on two: the gains, costs,
    /// indicators and simulation count in tune.json (every float, as the JSON's shortest
    /// round-trip decimal, so to the bit) and the gain block; only `"parallel"` differs. (The
    /// current loop of joint 1, as above: 11 ms steps.)
    #[test]
    fn tune_is_bit_identical_on_one_and_two_threads() {
        let d = tmpdir("tune-jobs");
        let run = |jobs: &str| {
            let args = [
                "tune",
                STEP_SCENARIO,
                "--loop",
                "current",
                "--joint",
                "1",
                "--jobs",
                jobs,
            ];
            let (Command::Tune(a), out) = parse_out(&d.join(jobs), &args) else {
                panic!("not tune");
            };
            tune(&a).unwrap();
            let mut v = read_json(&out.join("tune.json"));
            let parallel = v.as_object_mut().unwrap().remove("parallel").unwrap();
            let block = std::fs::read_to_string(out.join("tuned.toml")).unwrap();
            (v, parallel, block)
        };
        let (one, p1, block1) = run("1");
        let (two, p2, block2) = run("2");
        assert_eq!(one, two);
        assert_eq!(block1, block2);
        let bits = |v: &serde_json::Value| {
            v["iterations"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|it| {
                    ["kp", "ti", "td"]
                        .map(|k| it["gains"][k].as_f64().unwrap().to_bits())
                        .into_iter()
                        .chain([it["cost"].as_f64().unwrap().to_bits()])
                })
                .collect::<Vec<u64>>()
        };
        assert_eq!(bits(&one), bits(&two));
        assert!(bits(&one).len() > 4, "{one}");
        // 6 simulations a gradient and the final two, on the threads asked for
        let tasks = p1["tasks"].as_u64().unwrap();
        assert_eq!(
            (p1["jobs"].as_u64(), p2["jobs"].as_u64()),
            (Some(1), Some(2))
        );
        assert_eq!(p2["tasks"].as_u64(), Some(tasks));
        assert!(
            tasks % 6 == 2 && tasks < one["simulations"].as_u64().unwrap(),
            "{p1}"
        );
    }

    /// `--jobs 0` is refused (exit 2) before anything is written.
    #[test]
    fn zero_jobs_is_refused() {
        let d = tmpdir("tune-jobs0");
        let args = ["tune", "--loop", "current", "--joint", "1", "--jobs", "0"];
        let (Command::Tune(a), out) = parse_out(&d, &args) else {
            panic!("not tune");
        };
        assert_eq!(
            tune(&a),
            Err(Failure::Refused("--jobs 0: must be at least 1".to_string()))
        );
        assert!(!out.exists());
    }

    /// A joint that does not exist is refused before anything is written.
    #[test]
    fn bad_joint_writes_nothing() {
        let d = tmpdir("tune-bad");
        let args = ["tune", "--loop", "velocity", "--joint", "2"];
        let (Command::Tune(a), out) = parse_out(&d, &args) else {
            panic!("not tune");
        };
        assert_eq!(
            tune(&a),
            Err(Failure::Refused("--joint 2: must be 0 or 1".to_string()))
        );
        assert!(!out.exists());
    }

    /// A plant whose step response diverges whatever the gains (a motor viscous friction of
    /// 100 N m s/rad, far stiffer than the plant's explicit substeps can integrate when the
    /// tolerance, at 1e300 rad, lets it take no more than its floors: the shoulder leaves its
    /// bounds in the first tick) is not tuned: exit 3 naming the divergence, nothing written. (At the
    /// default tolerance the plant refines the stiff ticks and does not diverge.)
    #[test]
    fn a_diverging_plant_is_not_tuned() {
        let d = tmpdir("tune-diverged");
        let base = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/cascade.toml");
        let text = std::fs::read_to_string(base).unwrap();
        assert!(text.contains("viscous_friction = 0.0") && text.contains("substeps = 1\n"));
        let sc = d.join("viscous.toml");
        std::fs::write(
            &sc,
            text.replace("viscous_friction = 0.0", "viscous_friction = 100.0")
                .replace("substeps = 1\n", "substeps = 1\ntolerance = 1e300\n"),
        )
        .unwrap();
        let args = [
            "tune",
            sc.to_str().unwrap(),
            "--loop",
            "current",
            "--joint",
            "0",
        ];
        let (Command::Tune(a), out) = parse_out(&d, &args) else {
            panic!("not tune");
        };
        let Err(Failure::Diverged(m)) = tune(&a) else {
            panic!("not diverged");
        };
        assert!(
            m.contains("shoulder joint angle") && m.contains("tick 1"),
            "{m}"
        );
        assert!(!out.exists());
    }
}
