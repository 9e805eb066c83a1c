//! PID tuning by gradient descent (second seed) on the step scenario, through the drive's own
//! measurements.

use firmware_core::joint::Joint;
use host_sim::pool::Pool;
use host_sim::scenario::{LoopKind, Scenario};
use host_sim::tuning::{LoopGains, scenario_gains, toml_block, tune};

mod common;

fn step_scenario() -> Scenario {
    common::scenario("step.toml")
}

/// A deliberately poor start (kp x0.3, Ti x3.3 of the bandwidth design), position loop of the
/// shoulder: the cost falls to under 25 % of the start (measured 20.6 %: 2.000 -> 0.413), the
/// tuned loop neither faults nor exceeds the current limit, and the tuned kp lands within 20 %
/// of the 3 Hz design's ωp = 18.85 /s (measured 22.2, +18 %). The cost is flat in kp there, so
/// the tuned kp moves with differences of 1e-11 rad in the plant (an encoder count crossed a
/// tick earlier or later): 19.5 with 4 fixed substeps, 20.5 with 16, 20.6 at a tolerance of
/// 1e-16 rad and 22.2 at the default 1e-14, for costs of 0.402 to 0.413.
#[test]
fn tuning_the_position_loop_from_a_poor_start() {
    let sc = step_scenario();
    let design = scenario_gains(&sc, Joint::Shoulder, LoopKind::Position).unwrap();
    assert!((design.kp - std::f64::consts::TAU * 3.0).abs() < 1e-4);
    let ti = 10.0 / design.kp;
    let start = LoopGains {
        kp: 0.3 * design.kp,
        ti: ti / 0.3,
        td: 1e-4 * ti,
    };
    let pool = Pool::new(None).unwrap();
    let (t, _) = tune(
        &sc,
        Joint::Shoulder,
        LoopKind::Position,
        start,
        &pool,
        |_| {},
    )
    .unwrap();
    let (c0, c1) = (t.initial.1.cost, t.tuned.1.cost);
    assert!(c1 < 0.25 * c0, "cost {c0} -> {c1}");
    assert!(
        !t.tuned.1.faulted
            && t.tuned.1.peak_current <= sc.motor.current_limit.get(Joint::Shoulder) * 1.01,
        "{:?}",
        t.tuned.1
    );
    assert!(
        t.tuned.1.settling_time < t.initial.1.settling_time && t.tuned.1.overshoot_pct < 2.0,
        "{:?}",
        t.tuned.1
    );
    assert!(
        (t.tuned.0.kp / design.kp - 1.0).abs() < 0.2,
        "{:?}",
        t.tuned.0
    );
    // iterations never increase the cost
    assert!(t.iterations.windows(2).all(|w| w[1].cost < w[0].cost));
}

/// The current loop from kp x0.3 / Ti x3.3: cost down to under 11 % of the start (measured
/// 8.8 %: 1.036 -> 0.0912, with the adaptive substeps and with 4 fixed ones alike), and the
/// search is deterministic: the same scenario and seed give the same search to the bit, on
/// one thread and on two (every iteration's gains and cost, the indicators, the responses and
/// the simulation count).
#[test]
fn tuning_the_current_loop_is_deterministic_whatever_the_jobs_and_its_block_loads() {
    let sc = step_scenario();
    let design = scenario_gains(&sc, Joint::Elbow, LoopKind::Current).unwrap();
    let start = LoopGains {
        kp: 0.3 * design.kp,
        ti: design.ti.unwrap() / 0.3,
        td: 1e-4 * design.ti.unwrap(),
    };
    let run = |jobs| {
        let pool = Pool::new(Some(jobs)).unwrap();
        let (t, speedup) =
            tune(&sc, Joint::Elbow, LoopKind::Current, start, &pool, |_| {}).unwrap();
        assert_eq!(speedup.jobs, jobs);
        t
    };
    let (a, b) = (run(1), run(2));
    // `==` on the f64s: -0.0 and NaN aside, bit for bit (the bits compared below as well)
    assert_eq!(a.iterations, b.iterations);
    let bits = |t: &host_sim::tuning::Tuned| {
        t.iterations
            .iter()
            .flat_map(|it| [it.gains.kp, it.gains.ti, it.gains.td, it.cost, it.step])
            .chain([t.tuned.0.kp, t.tuned.0.ti, t.tuned.0.td, t.tuned.1.cost])
            .chain([t.initial.1.cost, t.initial.1.itae, t.tuned.1.itae])
            .map(f64::to_bits)
            .collect::<Vec<u64>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!((a.tuned.0, a.tuned.1), (b.tuned.0, b.tuned.1));
    assert_eq!((a.initial.1, &a.initial.2), (b.initial.1, &b.initial.2));
    assert_eq!(a.tuned.2, b.tuned.2);
    assert_eq!(a.simulations, b.simulations);
    assert!(
        a.tuned.1.cost < 0.11 * a.initial.1.cost,
        "{} -> {}",
        a.initial.1.cost,
        a.tuned.1.cost
    );
    assert!(
        !a.tuned.1.faulted
            && a.tuned.1.peak_current <= sc.motor.current_limit.get(Joint::Elbow) * 1.01
    );
    // the TOML block is a scenario fragment as is
    let text = std::fs::read_to_string(common::scenarios_dir().join("step.toml")).unwrap();
    let with = Scenario::from_toml(&format!(
        "{text}\n{}",
        toml_block(Joint::Elbow, LoopKind::Current, &a.tuned.0)
    ))
    .unwrap();
    let g = scenario_gains(&with, Joint::Elbow, LoopKind::Current).unwrap();
    assert!(
        (g.kp / a.tuned.0.kp - 1.0).abs() < 1e-6
            && (g.ti.unwrap() / a.tuned.0.ti - 1.0).abs() < 1e-6,
        "{g:?}"
    );
}
