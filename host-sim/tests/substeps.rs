//! The plant's adaptive substeps (`simulation.tolerance`, default 1e-14 rad per tick) against a
//! plant of 16 fixed substeps on every shipped scenario (`host_sim::runner::accuracy`):
//!
//! 1. open loop: the armature inputs a closed-loop run applied, replayed through the 16-substep
//!    plant, give joint angles within [`BOUND`] of the adaptive plant's at every tick;
//! 2. closed loop: the scenario run with either plant agrees within [`BOUND`] up to the first
//!    tick whose plant inputs differ (an encoder count or ADC code that a 1e-11 rad difference
//!    moved across a threshold; from there the runs part legitimately, by about 1e-6 rad).
//!
//! The goal is 1e-8 rad; the adaptive plant keeps within 2.4e-11 rad of the reference
//! on every shipped scenario without cogging, and [`BOUND`] is 1e-9 so that the first check fails for a plant
//! at one substep a tick without the tolerance (`fault-hard-stop`: 9e-9 rad). Both check that
//! the reference took its 16 substeps in every tick, so that a plant ignoring its substep
//! count fails too.
//!
//! A plant with cogging is checked apart (3.): the arm in the cogging field (a joint stiffness of
//! up to `N² Σ A P` = 19 200 N m/rad that changes sign every few encoder counts) amplifies any
//! difference, f64 rounding included. Fixed 4 against 8, 8 against 16 and 16 against 32 substeps
//! differ by 3.7e-13, 4.9e-11 and 2.7e-12 rad over 2 s of `anticogging` (no convergence with
//! the count), 16 against 32 by 6.2e-8 rad over its 10 s, so no plant meets [`BOUND`] there,
//! however fine. What is checked is that the closed loop keeps the two runs within a few
//! encoder counts of each other.

use host_sim::runner::accuracy;
use host_sim::scenario::Scenario;

/// The bound on the deviation from the 16-substep plant, rad: 10x inside the goal of 1e-8.
const BOUND: f64 = 1e-9;

/// The shipped scenarios without cogging.
fn scenarios() -> Vec<(String, Scenario)> {
    let (smooth, _) = shipped();
    smooth
}

/// Named scenarios.
type Named = Vec<(String, Scenario)>;

/// The shipped scenarios, (without cogging, with), sorted by name.
fn shipped() -> (Named, Named) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut v: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            (name, Scenario::load(&p).unwrap())
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    assert!(v.len() >= 21, "shipped scenarios: {}", v.len());
    v.into_iter()
        .partition(|(_, sc)| sc.motor.cogging.is_none())
}

/// With cogging (check 3 of the module's doc), the closed loop holds the adaptive and the
/// 16-substep runs within 30 encoder counts (1.2e-4 rad) over the whole run: measured 4.4e-6
/// rad on `anticogging`.
#[test]
fn with_cogging_the_closed_loop_keeps_the_runs_together() {
    let (_, cogging) = shipped();
    assert!(!cogging.is_empty());
    for (name, sc) in cogging {
        let a = accuracy::closed_loop(&sc, 16).unwrap();
        eprintln!("{name}: {:.2e} rad over the run", a.max_deviation);
        assert_eq!(a.ticks, sc.ticks(), "{name}: a run diverged");
        assert!(a.max_deviation < 1.2e-4, "{name}: {a:?}");
    }
}

#[test]
fn open_loop_replay_agrees_with_sixteen_substeps() {
    let mut failed = Vec::new();
    for (name, sc) in scenarios() {
        let r = accuracy::replay(&sc, 16).unwrap();
        eprintln!(
            "{name:48} max |dq| {:.2e} rad at tick {:7}, substeps mean {:.3} max {}",
            r.max_deviation, r.at_tick, r.mean_substeps, r.max_substeps
        );
        assert_eq!(r.ticks, sc.ticks(), "{name}: the run diverged");
        assert!(r.reference_min_substeps >= 16, "{name}: reference {r:?}");
        if r.max_deviation.is_nan() || r.max_deviation > BOUND {
            failed.push(name);
        }
    }
    assert!(failed.is_empty(), "beyond {BOUND:e} rad: {failed:?}");
}

#[test]
fn closed_loop_agrees_with_sixteen_substeps_until_the_inputs_differ() {
    let mut failed = Vec::new();
    for (name, sc) in scenarios() {
        let a = accuracy::closed_loop(&sc, 16).unwrap();
        eprintln!(
            "{name:48} max |dq| {:.2e} rad before tick {:?} of {}, {:.2e} over the run",
            a.max_deviation_before, a.first_input_difference, a.ticks, a.max_deviation
        );
        assert_eq!(a.ticks, sc.ticks(), "{name}: a run diverged");
        assert!(a.reference_min_substeps >= 16, "{name}: reference {a:?}");
        if a.max_deviation_before.is_nan() || a.max_deviation_before > BOUND {
            failed.push(name);
        }
    }
    assert!(failed.is_empty(), "beyond {BOUND:e} rad: {failed:?}");
}

/// `simulation.tolerance` must be finite and at least 1e-16 (a tighter one is f64 rounding, never
/// met); the error names the field and the value.
#[test]
fn tolerance_is_validated() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml");
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains("tolerance = 1e-14\n"));
    for bad in ["0.0", "-1e-14", "nan", "inf", "1e-300", "9e-17"] {
        let e = Scenario::from_toml(
            &text.replace("tolerance = 1e-14\n", &format!("tolerance = {bad}\n")),
        )
        .unwrap_err();
        assert!(
            e.contains("simulation.tolerance") && e.contains("must be finite and >= 1e-16"),
            "{bad}: {e}"
        );
    }
    assert!(
        Scenario::from_toml(&text.replace("tolerance = 1e-14\n", "tolerance = 1e-16\n")).is_ok()
    );
    let sc = Scenario::from_toml(&text.replace("tolerance = 1e-14\n", "")).unwrap();
    assert_eq!(sc.simulation.tolerance, 1e-14);
    assert_eq!(sc.simulation.substeps, 1);
}
