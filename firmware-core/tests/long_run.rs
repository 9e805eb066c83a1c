//! Long-run numerics: the drive's reference ([`TickReference`], sampled at the integer tick
//! count since the motion started) after a day and after 10^6 s of motion, against the same
//! reference evaluated in f64 at the same instants; and the tick boundaries of the step and
//! minimum-jerk references at any count.

use firmware_core::arm::Arm;
use firmware_core::trajectory::{
    Circle, CircleParams, MinimumJerk, ReferenceConfig, Step, TickReference,
};
use nalgebra::Vector2;

/// The default scenario's circle (centre (1.2, 0.4) m, radius 0.25 m, period 5 s, 1 s ramp).
fn params() -> CircleParams<f32> {
    CircleParams::SEED
}

/// The same circle in f64, from the f32 values the drive holds.
fn params64() -> CircleParams<f64> {
    let p = params();
    CircleParams {
        centre: p.centre.map(f64::from),
        radius: f64::from(p.radius),
        period: f64::from(p.period),
        start_phase: f64::from(p.start_phase),
        ramp_time: f64::from(p.ramp_time),
        elbow: p.elbow,
        margin: f64::from(p.margin),
    }
}

const H: f32 = 50e-6;

/// Largest task-space error (m) of the drive's tick reference and of the former time base
/// `t = k as f32 * h` against f64, over one period (200 samples 500 ticks apart) from `k0`;
/// and the largest joint-velocity error (rad/s) of the tick reference.
fn errors(k0: u64) -> (f64, f64, f64) {
    let (arm, arm64) = (Arm::<f32>::paper(), Arm::<f64>::paper());
    let tick = TickReference::new(&ReferenceConfig::Circle(params()), &arm, H).unwrap();
    let old = Circle::new(&arm, &params()).unwrap();
    let exact = Circle::new(&arm64, &params64()).unwrap();
    let h = f64::from(H);
    let fk = |q: Vector2<f32>| arm64.forward_kinematics(&q.map(f64::from));
    let (mut new_err, mut old_err, mut qd_err) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..200u64 {
        let k = k0 + 500 * i;
        let want = exact.joint(k as f64 * h);
        let p = arm64.forward_kinematics(&want.q);
        let got = tick.joint(k);
        new_err = new_err.max((fk(got.q) - p).norm());
        qd_err = qd_err.max((got.qd.map(f64::from) - want.qd).norm());
        old_err = old_err.max((fk(old.joint(k as f32 * H).q) - p).norm());
    }
    (new_err, old_err, qd_err)
}

/// Measured (this machine; the f32 code is IEEE, so any machine): the task-space error of the
/// tick reference against f64 is 2.5e-7 m at 10 s, 2.9e-7 m at 86 400 s and 2.3e-7 m at 10^6 s
/// of motion: f32 rounding of the inverse kinematics on a 1.3 m arm (the ulp of 1.2 m is
/// 1.2e-7 m), the same at any time, plus at most 3.0e-7 rad x 0.25 m = 7.5e-8 m of phase. The
/// former `t = k as f32 * h` gives 5.7e-7 m at 10 s, **3.4 mm** at 86 400 s (`k` rounded to
/// 128 ticks, `t` to 7.8 ms, the phase 1.1e5 rad to 7.8e-3 rad) and **43.8 mm** at 10^6 s,
/// against a tracking error of 0.036 mm RMS.
///
/// The bound of 1 um is 3.5x the largest measured and 13x the phase's share: a phase 3e-6 rad
/// off (a 21-bit phase, or `h / P` rounded to f32 and accumulated) fails it; so does the former
/// time base by three orders of magnitude at a day (asserted too, so this test keeps
/// discriminating). Joint speeds: measured 2.2e-7 rad/s (f32 at 0.3 rad/s), bound 1e-6.
#[test]
fn the_circle_after_a_day_and_after_a_million_seconds_matches_f64() {
    let h = f64::from(H);
    for seconds in [10.0, 86_400.0, 1e6] {
        let k0 = (seconds / h).round() as u64;
        let (new, old, qd) = errors(k0);
        println!(
            "t = {seconds} s (k = {k0}): tick reference {new:.3e} m, qd {qd:.3e} rad/s; \
             k as f32 * h {old:.3e} m"
        );
        assert!(new < 1e-6, "{seconds} s: {new:e} m");
        assert!(qd < 1e-6, "{seconds} s: {qd:e} rad/s");
        if seconds >= 86_400.0 {
            assert!(
                old > 1e-3,
                "{seconds} s: the f32 time base gave only {old:e} m"
            );
        }
    }
}

/// A step fires at the first tick at or after its time, `ceil(at / h)`, and stays fired at
/// any later count; a minimum-jerk move a day after the start matches f64 to 1e-6 rad
/// (measured 7.2e-8 rad: `k - k_s` is exact, `h` and the offset are f32) and rests at its
/// end at any later count.
#[test]
fn step_and_minimum_jerk_keep_their_ticks_at_any_count() {
    let arm = Arm::<f32>::paper();
    let (from, to) = (Vector2::new(0.0f32, 0.0), Vector2::new(0.1f32, -0.1));
    let step = ReferenceConfig::Step(Step { from, to, at: 0.1 });
    let r = TickReference::new(&step, &arm, H).unwrap();
    // 0.1 / 4.99999987e-5 = 2000.00005 ticks
    assert_eq!(r.joint(2000).q, from);
    for k in [2001, 1_728_000_044, 20_000_000_505, u64::MAX] {
        assert_eq!(r.joint(k).q, to, "k = {k}");
    }

    let (start, duration) = (86_400.0f32, 2.0f32);
    let cfg = ReferenceConfig::MinimumJerk {
        from,
        to,
        start,
        duration,
    };
    let r = TickReference::new(&cfg, &arm, H).unwrap();
    let exact = MinimumJerk::new(
        from.map(f64::from),
        to.map(f64::from),
        f64::from(start),
        f64::from(duration),
    )
    .unwrap();
    let h = f64::from(H);
    let k_start = (f64::from(start) / h).floor() as u64;
    let mut worst = 0.0f64;
    for i in 0..=45u64 {
        let k = k_start - 2_000 + 1_000 * i;
        let (got, want) = (r.joint(k), exact.sample(k as f64 * h));
        worst = worst.max((got.q.map(f64::from) - want.q).norm());
        assert!((got.qd.map(f64::from) - want.qd).norm() < 1e-5, "k = {k}");
    }
    println!("minimum jerk a day in: largest error {worst:.3e} rad");
    assert!(worst < 1e-6, "{worst:e} rad");
    for k in [20_000_000_505, u64::MAX] {
        let end = r.joint(k);
        assert_eq!(
            (end.q, end.qd, end.qdd),
            (to, Vector2::zeros(), Vector2::zeros())
        );
    }
    assert_eq!(r.joint(0).q, from);
}

/// The stack's uptime never enters its arithmetic: the same measurements give bit-identical
/// outputs whether it starts at power-up, a day in or 10^6 s in (the former `tick as f32 * h`
/// sampled the reference 3.4 mm off the circle a day in).
#[test]
fn the_stack_behaves_the_same_at_any_uptime() {
    use firmware_core::design::ArmDesign;
    use firmware_core::servo::{ArmServo, ServoInputs};
    let mut design = ArmDesign::spec_default();
    design.reference = ReferenceConfig::Circle(params());
    let reference = TickReference::new(&design.reference, &design.arm, H).unwrap();
    let r0 = reference.joint(0);
    design.origin = [r0.q.x, r0.q.y];
    let mut cfg = design.config().unwrap();
    // the measurements below are synthetic (encoders on the reference, constant currents), not
    // an armature's: the model-based monitors, which would rightly refuse them, are left out
    for d in &mut cfg.drives {
        d.faults.armature_residual = None;
        d.faults.current_tracking = None;
    }
    cfg.supervision.momentum = None;
    let h = f64::from(H);
    let mut stacks = [0.0, 86_400.0, 1e6].map(|s: f64| {
        let uptime = (s / h).round() as u64;
        let servo = ArmServo::starting_at(&cfg, uptime).unwrap();
        assert_eq!(servo.ticks(), uptime);
        servo
    });
    // 2 s: the ramp and a second of constant rate, the encoders following the reference
    let counts_per_rad = 16384.0 * 100.0 / std::f64::consts::TAU;
    for k in 1..=40_000u64 {
        let q = reference.joint(k);
        let x = ServoInputs {
            encoder: [0, 1].map(|j| {
                let counts = (f64::from(q.q[j] - design.origin[j]) * counts_per_rad).round();
                counts as i64 as u32
            }),
            link_encoder: [0; 2],
            current: [1.0, -0.5],
            bus_voltage: 48.0,
        };
        let [a, b, c] = stacks.each_mut().map(|s| s.tick(&x));
        assert_eq!(a, b, "tick {k}");
        assert_eq!(a, c, "tick {k}");
        if k == 40_000 {
            // it tracked: the reference moved 0.3 turn along the circle and nothing tripped
            assert!(a.commands.iter().all(|c| c.fault.is_none()), "{a:?}");
            assert!((a.reference.q - r0.q).norm() > 0.1);
        }
    }
}
