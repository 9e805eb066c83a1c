//! The compliant elbow (`compliant.toml`, SPEC section 8: k = 3e4 N m/rad at the joint, the
//! encoder on the motor side) under the default loop bandwidths: its resonance measured
//! through the drive by a chirp ([`host_sim::frequency_response`]), before and after a notch
//! on the velocity loop's output, the circle's error with and without the notch, and the
//! static twist a link-side encoder removes.

use firmware_core::joint::Joint;
use host_sim::frequency_response::{Chirp, measure, plot, two_mass_frequency};
use host_sim::runner::setup::Setup;
use host_sim::scenario::{
    CompensationKind, Filter, FrictionSet, PerJoint, Placement, PositionFeedback, Trajectory,
};

mod common;

use common::{run, scenario};

/// The default bandwidths on the compliant elbow: the velocity loop crosses 0 dB at about
/// 27 Hz, dips at the antiresonance and rises again to a resonance peak above 0 dB at the
/// two-mass frequency (measured +19.5 dB at 58.7 Hz; the plant's |G| peak at 58.68 Hz,
/// 0.36 % from the analytic 58.88 Hz, asserted within 2.6 %). A 20 dB notch at the measured
/// resonance, 0.6 of it wide, takes that peak down by at least 10 dB (measured 12.9 dB) with
/// the crossover within 5 % (27.4 -> 27.0 Hz);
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
    let analytic = two_mass_frequency(&sc, Joint::Elbow).unwrap().unwrap();
    let (peak, at) = before.peak_above(45.0);
    println!(
        "before: crossover {fc:.2} Hz, resonance {fr:.2} Hz (two-mass {analytic:.2} Hz), \
         |L| peak {peak:.2} dB at {at:.2} Hz"
    );
    // measured 27.36 Hz and +19.45 dB: the crossover within 3 % (a bandwidth change of the
    // velocity loop moves it more), the peak within 1 dB (a change of the plant's damping or
    // of the loop's phase at 59 Hz moves it more)
    assert!((fc / 27.36 - 1.0).abs() < 0.03, "crossover {fc} Hz");
    // the peak is read off the analysis grid, whose points are a step of 4.2 % apart: half a
    // step (2.1 %) from the response's own peak at most, plus 0.5 % for the two-mass model's
    // idealisation (the PLL's and the current loop's phase, the damping's shift of the peak);
    // measured 0.36 %
    let tolerance = chirp.grid_step().sqrt() - 1.0 + 0.005;
    assert!(
        (fr / analytic - 1.0).abs() < tolerance,
        "resonance {fr} Hz, two-mass {analytic} Hz, tolerance {tolerance}"
    );
    assert!(
        (peak - 19.45).abs() < 1.0,
        "the resonance lifts |L| to {peak} dB"
    );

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
    // the same notch on the current reference (every tick, the loop broken before it)
    let mut on_current = sc.clone();
    on_current.filters.place(
        Filter::Notch {
            joint: Joint::Elbow,
            frequency: fr,
            width: 0.6 * fr,
            depth: 20.0,
        },
        Placement::CurrentReference,
    );
    let current = measure(&on_current, &chirp).unwrap();
    let fc3 = current
        .crossover(15.0, 45.0)
        .expect("a crossover with the current-reference notch");
    let (peak3, at3) = current.peak_above(45.0);
    println!(
        "current-reference notch: crossover {fc3:.2} Hz, |L| peak {peak3:.2} dB at {at3:.2} Hz, \
         reduced by {:.2} dB",
        peak - peak3
    );
    assert!(peak - peak3 >= 10.0, "peak {peak} -> {peak3} dB");
    assert!((fc3 / fc - 1.0).abs() < 0.05, "crossover {fc} -> {fc3} Hz");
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
    // measured 0.1903 mm both: the static lag tau / k dominates; within 0.5 %
    for m in [&m0, &m1] {
        assert!((m.rms_task_error_mm / 0.1903 - 1.0).abs() < 0.005, "{m:?}");
    }

    // the disturbance observer at 10 Hz: alone it excites the resonance (the elbow's current
    // to its limit), behind the notch it does not
    let mut observed = sc.clone();
    observed.control.disturbance_observer_hz = Some(10.0);
    let mut both = notched.clone();
    both.control.disturbance_observer_hz = Some(10.0);
    let (_, m2) = run(&observed);
    let (_, m3) = run(&both);
    for (label, m) in [("observer", &m2), ("notch and observer", &m3)] {
        println!(
            "{label}: rms {:.4} mm (max {:.4}), peak currents {:.2} / {:.2} A",
            m.rms_task_error_mm, m.max_task_error_mm, m.peak_current_a[0], m.peak_current_a[1]
        );
    }
    assert!(
        (m2.rms_task_error_mm / 0.3568 - 1.0).abs() < 0.005,
        "{m2:?}"
    );
    assert!(
        (m3.rms_task_error_mm / 0.1906 - 1.0).abs() < 0.005,
        "{m3:?}"
    );
    // the excited elbow runs into its 20 A limit (measured 19.8 A); behind the notch it stays
    // where the notched run without the observer is
    assert!(m2.peak_current_a[1] > 15.0, "{m2:?}");
    assert!(m3.peak_current_a[1] < 0.5 * m2.peak_current_a[1], "{m3:?}");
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

/// The compliant elbow held at the circle's start against gravity, the plant without
/// friction (friction acts on the motor side and would add its own static offset), run 1 s
/// (the last 0.5 s averaged): with the position loop on the motor encoder the motor side sits
/// on the reference and the spring's twist stays in the link, `q - q_d = -g_2(q) / k`
/// (SPEC section 8 at rest: `k (q_m - q) = g_2(q)`); with it on a 2^20-count link encoder
/// (dual loop: the velocity loop stays on the motor encoder) the error goes. Measured: the
/// twist `-g_2/k = -1.719e-4` rad, the motor-side loop's elbow error -1.711e-4 rad (0.5 %
/// off, 0.2 of a motor count), the link-side loop's 2.9e-6 rad (half a link count, 59x
/// smaller). On the circle, the RMS task error falls from 0.1903 mm to 0.0117 mm.
#[test]
fn a_link_side_encoder_removes_the_compliant_elbows_static_twist() {
    let mut sc = scenario("compliant.toml");
    sc.friction.plant = FrictionSet::None;
    sc.friction.compensation = CompensationKind::None;
    let q0 = Setup::new(&sc).unwrap().reference.joint(0.0).q;
    sc.trajectory = Trajectory::Step {
        from: [q0.x, q0.y],
        to: [q0.x, q0.y],
        at: 0.0,
    };
    sc.simulation.duration = 1.0;
    sc.sensors.link_encoder_counts.elbow = Some(1 << 20);
    let setup = Setup::new(&sc).unwrap();
    let k = sc.compliance.elbow.unwrap().stiffness;
    let twist = setup.arm.gravity(&q0)[1] / k;
    let static_error = |feedback: PositionFeedback| {
        let mut sc = sc.clone();
        sc.control.position_feedback = PerJoint::Each([PositionFeedback::Motor, feedback]);
        let (rows, m) = run(&sc);
        assert!(
            m.faults.is_empty() && m.diverged.is_none(),
            "{:?}",
            m.faults
        );
        let tail: Vec<_> = rows.iter().filter(|r| r.t > 0.5).collect();
        let mean =
            |j: usize| tail.iter().map(|r| r.q[j] - r.q_d[j]).sum::<f64>() / tail.len() as f64;
        [mean(0), mean(1)]
    };
    let motor = static_error(PositionFeedback::Motor);
    let link = static_error(PositionFeedback::Link);
    println!(
        "gravity twist -g2/k = {:.4e} rad; elbow error: motor-side loop {:.4e} rad, link-side \
         {:.4e} rad (shoulder {:.2e}, {:.2e})",
        -twist, motor[1], link[1], motor[0], link[0]
    );
    // the motor side within one motor count (at the joint) of the reference: the link off it
    // by the twist; on the link, within one link count (the floor quantisation leaves half a
    // count on average, pi / 2^20 = 3.0e-6 rad)
    let motor_count = std::f64::consts::TAU
        / (f64::from(sc.sensors.encoder_counts.get(Joint::Elbow))
            * sc.motor.gear_ratio.get(Joint::Elbow));
    let link_count = std::f64::consts::TAU / f64::from(1u32 << 20);
    assert!(
        twist.abs() > 20.0 * link_count,
        "a load too small to tell: {twist}"
    );
    assert!(
        (motor[1] + twist).abs() < motor_count,
        "{motor:?} vs {twist}"
    );
    assert!(link[1].abs() < link_count, "{link:?}");

    // the circle: the twist was most of its error (measured 0.1903 mm RMS on the motor-side
    // loop, 0.0117 mm on the link's; the rigid cascade.toml gives 0.0088 mm)
    let circle = |feedback: PositionFeedback| {
        let mut sc = scenario("compliant.toml");
        sc.sensors.link_encoder_counts.elbow = Some(1 << 20);
        sc.control.position_feedback = PerJoint::Each([PositionFeedback::Motor, feedback]);
        let (_, m) = run(&sc);
        assert!(
            m.faults.is_empty() && m.diverged.is_none(),
            "{:?}",
            m.faults
        );
        m.rms_task_error_mm
    };
    let (on_motor, on_link) = (
        circle(PositionFeedback::Motor),
        circle(PositionFeedback::Link),
    );
    println!("circle rms: {on_motor:.4} mm on the motor encoder, {on_link:.4} mm on the link's");
    assert!(on_link < 0.1 * on_motor, "{on_motor} -> {on_link} mm");
}

/// The chirp bench closes the elbow's position loop on its link encoder as the drive's dual
/// loop does (the link angle, the motor encoder's speed): the plant it measures is the same,
/// its resonance within the grid's tolerance of the two-mass frequency (measured 58.68 Hz, as
/// on the motor-side loop). The open loop at the current reference is not: the position loop
/// now sees the link, which towards the antiresonance (`|G|`'s dip at 34 Hz; the link alone
/// on the spring, `sqrt(k / J_e)`, is 37 Hz) moves more than the motor, so `|L|` rises there
/// and the crossover moves up, from
/// 27.36 to 30.07 Hz (+9.9 %; asserted between +5 and +15 %): the price of non-collocated
/// feedback.
#[test]
fn the_chirp_bench_measures_the_dual_loop_too() {
    let sc = scenario("compliant.toml");
    let mut dual = sc.clone();
    dual.sensors.link_encoder_counts.elbow = Some(1 << 20);
    dual.control.position_feedback =
        PerJoint::Each([PositionFeedback::Motor, PositionFeedback::Link]);
    let chirp = Chirp::elbow();
    let [motor, link] = [&sc, &dual].map(|s| measure(s, &chirp).unwrap());
    let fc = [&motor, &link].map(|r| r.crossover(15.0, 45.0).expect("a crossover"));
    let fr = link.resonance_above(45.0);
    let analytic = two_mass_frequency(&dual, Joint::Elbow).unwrap().unwrap();
    println!(
        "dual loop: crossover {:.2} Hz (motor-side loop {:.2} Hz), resonance {fr:.2} Hz \
         (two-mass {analytic:.2} Hz)",
        fc[1], fc[0]
    );
    let tolerance = chirp.grid_step().sqrt() - 1.0 + 0.005;
    assert!(
        (fr / analytic - 1.0).abs() < tolerance,
        "{fr} vs {analytic}"
    );
    assert!((1.05..1.15).contains(&(fc[1] / fc[0])), "{fc:?}");
}
