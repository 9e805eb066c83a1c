//! The compliant elbow (`compliant.toml`, SPEC section 8: k = 3e4 N m/rad at the joint, the
//! encoder on the motor side) under the default loop bandwidths: its resonance measured
//! through the drive by a chirp ([`host_sim::frequency_response`]), before and after a notch
//! on the velocity loop's output, and the circle's error with and without the notch.

use firmware_core::joint::Joint;
use host_sim::frequency_response::{Chirp, measure, plot};
use host_sim::runner::setup::Setup;
use host_sim::runner::{Metrics, Runner, TraceRow};
use host_sim::scenario::{Filter, Scenario};
use nalgebra::Vector2;

fn scenario(file: &str) -> Scenario {
    Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../host-sim/scenarios")
            .join(file),
    )
    .unwrap()
}

fn run(sc: &Scenario) -> (Vec<TraceRow>, Metrics) {
    Runner::new(sc).unwrap().run(|_| {})
}

/// The elbow's two-mass frequency at the scenario's starting pose, Hz:
/// `sqrt(k (1/(N² Jm) + 1/J_e)) / 2π` with `J_e = D22 - D12² / (D11 + N² Jm)` (the link
/// inertia the spring sees with the shoulder free), from firmware-core's `D(q)`.
fn two_mass_frequency(sc: &Scenario) -> f64 {
    let setup = Setup::new(sc).unwrap();
    let q = setup.reference.joint(0.0).q;
    let d = setup.arm.inertia(&Vector2::new(q.x, q.y));
    let jm = |j: Joint| f64::from(sc.motor.params(j).reflected_inertia());
    let je = d[(1, 1)] - d[(0, 1)] * d[(0, 1)] / (d[(0, 0)] + jm(Joint::Shoulder));
    let k = sc.compliance.elbow.unwrap().stiffness;
    (k * (1.0 / jm(Joint::Elbow) + 1.0 / je)).sqrt() / std::f64::consts::TAU
}

/// The default bandwidths on the compliant elbow: the velocity loop crosses 0 dB at about
/// 27 Hz, dips at the antiresonance and rises again to a resonance peak above 0 dB at the
/// two-mass frequency (measured +19.5 dB at 58.7 Hz; the plant's |G| peak within 8 % of the
/// analytic 58.9 Hz). A 20 dB notch at the measured resonance, 0.6 of it wide, takes that peak
/// down by at least 10 dB (measured 12.9 dB) with the crossover within 5 % (27.4 -> 27.0 Hz);
/// the circle's error does not grow (0.190 mm RMS either way: the link's static lag behind the
/// motor-side encoder, `tau / k`, dominates it).
#[test]
fn a_notch_takes_the_compliant_elbow_resonance_down_at_unchanged_bandwidth() {
    let sc = scenario("compliant.toml");
    let chirp = Chirp::elbow();
    let before = measure(&sc, &chirp).unwrap();
    let fc = before
        .crossover(15.0, 45.0)
        .expect("a crossover below the antiresonance");
    let fr = before.resonance_above(45.0);
    let analytic = two_mass_frequency(&sc);
    let (peak, at) = before.peak_above(45.0);
    println!(
        "before: crossover {fc:.2} Hz, resonance {fr:.2} Hz (two-mass {analytic:.2} Hz), \
         |L| peak {peak:.2} dB at {at:.2} Hz"
    );
    assert!((20.0..35.0).contains(&fc), "crossover {fc} Hz");
    assert!(
        (fr / analytic - 1.0).abs() < 0.08,
        "resonance {fr} Hz, two-mass {analytic} Hz"
    );
    assert!(peak > 10.0, "the resonance lifts |L| to {peak} dB only");

    let mut notched = sc.clone();
    notched.filters.push(Filter::Notch {
        joint: Joint::Elbow,
        frequency: fr,
        width: 0.6 * fr,
        depth: 20.0,
    });
    let after = measure(&notched, &chirp).unwrap();
    let fc2 = after
        .crossover(15.0, 45.0)
        .expect("a crossover with the notch");
    let (peak2, at2) = after.peak_above(45.0);
    println!(
        "notch: crossover {fc2:.2} Hz, |L| peak {peak2:.2} dB at {at2:.2} Hz, reduced by {:.2} dB",
        peak - peak2
    );
    assert!(peak - peak2 >= 10.0, "peak {peak} -> {peak2} dB");
    assert!((fc2 / fc - 1.0).abs() < 0.05, "crossover {fc} -> {fc2} Hz");
    let png = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("compliant_frf.png");
    plot(&png, &[("no notch", &before), ("notch", &after)]).unwrap();
    println!("wrote {}", png.display());

    let (_, m0) = run(&sc);
    let (_, m1) = run(&notched);
    println!(
        "circle: rms {:.4} mm (max {:.4}) without, {:.4} mm (max {:.4}) with the notch",
        m0.rms_task_error_mm, m0.max_task_error_mm, m1.rms_task_error_mm, m1.max_task_error_mm
    );
    assert!(m0.faults.is_empty() && m1.faults.is_empty());
    assert!(m1.rms_task_error_mm < 1.05 * m0.rms_task_error_mm);
}

/// With the same harmonic-drive stiffness at the shoulder instead (its link 27 times the
/// reflected rotor), the default velocity loop, designed on the total inertia, crosses far
/// above the resonance once the link decouples: the arm diverges within 0.1 s (the momentum
/// residual trips), a notch cannot fix that, lower bandwidths must.
#[test]
fn a_compliant_shoulder_at_the_default_bandwidths_diverges() {
    let mut sc = scenario("compliant.toml");
    sc.compliance.shoulder = sc.compliance.elbow.take();
    sc.simulation.duration = 0.5;
    let (_, m) = run(&sc);
    println!("{:?}", m.faults);
    assert!(!m.faults.is_empty(), "no fault: {:?}", m.rms_task_error_mm);
}
