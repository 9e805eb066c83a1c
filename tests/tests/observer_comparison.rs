//! The disturbance observer against the friction compensation, in both structures, and a
//! filter on the current reference under computed torque: the circle's RMS task error behind
//! the README's figures ("Compliant joint: notch filters and a disturbance observer"), each
//! asserted here. The runs are deterministic (seeded noise), so the tolerance is 0.5 % of
//! each figure: below the 0.8 % that separates the cascade's uncompensated run from its LuGre
//! one, far below what a change to the observer's feed or model torque moves (without the
//! model torque the computed-torque observer would take gravity out a second time).

use firmware_core::joint::Joint;
use host_sim::runner::setup::Setup;
use host_sim::runner::{Metrics, Runner};
use host_sim::scenario::{CompensationKind, Scenario, Structure};

mod common;

use common::scenario;

/// The run's metrics, printed; it must end without a fault.
fn metrics(label: &str, sc: &Scenario) -> Metrics {
    let (_, m) = Runner::new(sc).unwrap().run(|_| {});
    println!(
        "{label}: RMS {:.5} mm, max {:.5} mm, peak currents {:.2} / {:.2} A",
        m.rms_task_error_mm, m.max_task_error_mm, m.peak_current_a[0], m.peak_current_a[1]
    );
    assert!(
        m.faults.is_empty() && m.diverged.is_none(),
        "{label}: {m:?}"
    );
    m
}

/// `sc` with compensation `comp` and an observer at `hz` Hz.
fn variant(sc: &Scenario, comp: CompensationKind, hz: Option<f64>) -> Scenario {
    let mut v = sc.clone();
    v.friction.compensation = comp;
    v.control.disturbance_observer_hz = hz;
    v
}

/// Each `(label, compensation, observer Hz, RMS task error mm)` run on `sc` within 0.5 % of its
/// figure; the metrics in order.
fn check(sc: &Scenario, cases: &[(&str, CompensationKind, Option<f64>, f64)]) -> Vec<Metrics> {
    let runs: Vec<Metrics> = cases
        .iter()
        .map(|&(label, comp, hz, _)| metrics(label, &variant(sc, comp, hz)))
        .collect();
    for (m, &(label, _, _, rms)) in runs.iter().zip(cases) {
        assert!(
            (m.rms_task_error_mm / rms - 1.0).abs() < 0.005,
            "{label}: {} mm, expected {rms} mm",
            m.rms_task_error_mm
        );
    }
    runs
}

/// `cascade.toml` (plant friction `stiff`): the cascade's integrators already hold this
/// friction, so neither the LuGre compensation nor the observer up to 20 Hz changes the
/// error (0.00872 mm, LuGre 0.00879, observer 5 / 10 / 20 Hz 0.00887 / 0.00884 / 0.00882 mm); at 50 Hz the observer, differentiating the PLL speed,
/// drives the shoulder's current to its 20 A limit and the error grows 7.4 times (0.06493 mm).
#[test]
fn the_observer_on_the_cascade_circle() {
    use CompensationKind::{Lugre, None as Off};
    let runs = check(
        &scenario("cascade.toml"),
        &[
            ("none", Off, None, 0.00872),
            ("LuGre", Lugre, None, 0.00879),
            ("observer 5 Hz", Off, Some(5.0), 0.00887),
            ("observer 10 Hz", Off, Some(10.0), 0.00884),
            ("observer 20 Hz", Off, Some(20.0), 0.00882),
            ("observer 50 Hz", Off, Some(50.0), 0.06493),
        ],
    );
    assert!(
        runs[5].peak_current_a[0] > 19.9,
        "{:?}",
        runs[5].peak_current_a
    );
    assert!(runs[..5].iter().all(|m| m.peak_current_a[0] < 9.0));
}

/// The default scenario (computed torque, plant friction `stiff`): without compensation the
/// friction leaves 0.382 mm; the observer on each drive's current command, told the model's
/// part of it, takes that to 0.04922 mm at 10 Hz (7.8 times less; the friction-free plant
/// gives 0.05077 mm, and 0.05083 mm with the observer: it injects nothing where there is
/// nothing to take out), 0.05160 mm at 5 Hz and 0.04928 mm at 20 Hz, with no
/// LuGre model. The default LuGre compensation with its level adaptation gives 0.03569 mm,
/// and an observer beside it 0.04773 mm (the two estimate the same friction: the observer's lag
/// costs more than it adds).
#[test]
fn the_observer_under_computed_torque_takes_the_friction_error_out() {
    use CompensationKind::{Lugre, None as Off};
    let runs = check(
        &Scenario::default_scenario(),
        &[
            ("none", Off, None, 0.38208),
            ("observer 5 Hz", Off, Some(5.0), 0.05160),
            ("observer 10 Hz", Off, Some(10.0), 0.04922),
            ("observer 20 Hz", Off, Some(20.0), 0.04928),
            ("LuGre (default)", Lugre, None, 0.03569),
            ("LuGre and observer 10 Hz", Lugre, Some(10.0), 0.04773),
        ],
    );
    assert!(runs[0].rms_task_error_mm > 7.0 * runs[2].rms_task_error_mm);
    // on a friction-free plant the observer has nothing to take out, and adds nothing
    let mut free = Scenario::default_scenario();
    free.friction.plant = host_sim::scenario::FrictionSet::None;
    let _ = check(
        &free,
        &[
            ("friction-free, none", Off, None, 0.05077),
            ("friction-free, observer 10 Hz", Off, Some(10.0), 0.05083),
        ],
    );
}

/// `compliant.toml` under computed torque, with a 20 dB notch on the elbow's current
/// reference at the resonance the cascade measures (58.7 Hz, 35.2 Hz wide: `compliant.rs`),
/// written as a scenario does: the scenario is accepted (a velocity-output filter would be
/// refused), the drive has the notch at the tick rate, and the circle runs, 0.19987 mm RMS
/// against 0.19973 mm without (the link's static lag `τ / k` dominates, as in the cascade).
#[test]
fn a_current_reference_notch_runs_under_computed_torque_on_the_compliant_elbow() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../host-sim/scenarios/compliant.toml"),
    )
    .unwrap()
    .replace("structure = \"cascade\"", "structure = \"computed-torque\"");
    let plain = Scenario::from_toml(&text).unwrap();
    assert_eq!(plain.control.structure, Structure::ComputedTorque);
    let notch = "\n[[filters]]\njoint = 1\nkind = \"notch\"\nfrequency = 58.7\nwidth = 35.2\n\
                 depth = 20.0\n";
    let refused = Scenario::from_toml(&format!("{text}{notch}"))
        .and_then(|sc| sc.validate())
        .unwrap_err();
    assert!(refused.contains("filters[0].placement"), "{refused}");
    let notched =
        Scenario::from_toml(&format!("{text}{notch}placement = \"current-reference\"\n")).unwrap();
    notched.validate().unwrap();
    let setup = Setup::new(&notched).unwrap();
    let elbow = setup.config.drives[Joint::Elbow.index()];
    assert!(elbow.current_filters[0].is_some() && elbow.filters[0].is_none());
    let a = metrics("compliant, computed torque", &plain);
    let b = metrics(
        "compliant, computed torque, current-reference notch",
        &notched,
    );
    assert!((a.rms_task_error_mm / 0.19973 - 1.0).abs() < 0.005);
    assert!((b.rms_task_error_mm / 0.19987 - 1.0).abs() < 0.005);
}
