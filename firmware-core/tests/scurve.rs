//! The S-curve planner and the online generator under random limits, states, targets and
//! re-targets: every tick within the limits, no overshoot of a target it can reach (one the
//! quickest stop does not sweep over), the end exactly at the target, synchronised joints
//! arriving together.

use firmware_core::arm::Arm;
use firmware_core::trajectory::online::{Online, plan_joints};
use firmware_core::trajectory::points::{MAX_POINTS, PointSpace, Points, PointsConfig, Waypoint};
use firmware_core::trajectory::scurve::{Limits, MotionState, Profile};
use firmware_core::trajectory::{Reference, ReferenceConfig, TickReference};
use proptest::prelude::*;

/// The rest-to-rest duration in closed form (written out apart from the planner):
/// `t_a = V/A + A/J` (or `2 sqrt(V/J)` where `V J < A²`) to reach V; beyond the distance
/// `V t_a` a cruise; below it the peak velocity of `D = v_p t_a(v_p)`:
/// `T = 4 (D / (2J))^(1/3)` under `2 A³/J²`, else `v_p = A/2 (sqrt(A²/J² + 4D/A) - A/J)`,
/// `T = 2 (v_p/A + A/J)`.
fn rest_to_rest(d: f64, l: &Limits<f64>) -> f64 {
    let (v, a, j) = (l.velocity, l.acceleration, l.jerk);
    let t_acc = |vp: f64| {
        if vp * j >= a * a {
            vp / a + a / j
        } else {
            2.0 * (vp / j).sqrt()
        }
    };
    let d = d.abs();
    if d >= v * t_acc(v) {
        return 2.0 * t_acc(v) + (d - v * t_acc(v)) / v;
    }
    if d < 2.0 * a * a * a / (j * j) {
        4.0 * (d / (2.0 * j)).cbrt()
    } else {
        let vp = 0.5 * a * (-a / j + (a * a / (j * j) + 4.0 * d / a).sqrt());
        2.0 * (vp / a + a / j)
    }
}

#[test]
fn rest_to_rest_matches_the_closed_form_in_each_regime() {
    let l = Limits::new(1.0f64, 2.0, 10.0).unwrap();
    // 0.01 rad: triangle in a (2 A³/J² = 0.16); 0.3 rad: trapezoid in a, no cruise (V t_a
    // = 0.7); 3 rad: cruise; and backwards
    for d in [0.01, 0.3, 0.69, 3.0, -2.0] {
        let p = Profile::plan(&MotionState::rest(0.5), 0.5 + d, &l).unwrap();
        let want = rest_to_rest(d, &l);
        assert!(
            (p.duration() / want - 1.0).abs() < 1e-9,
            "{d}: {} vs {want}",
            p.duration()
        );
        let end = p.sample(p.duration() * (1.0 - 1e-12));
        assert!((end.position - 0.5 - d).abs() < 1e-9 && end.velocity.abs() < 1e-6);
    }
}

/// `points.toml`'s list (host-sim/scenarios): its first leg, from rest, takes the slower
/// joint's closed-form time; the drive's f32 reference, sampled per 50 µs tick, follows the
/// host's f64 one within f32 rounding over the whole 7 s.
#[test]
fn a_points_list_takes_the_closed_form_time_and_the_tick_reference_follows_it() {
    let l = [
        Limits::new(1.2f64, 4.0, 40.0).unwrap(),
        Limits::new(2.0, 8.0, 100.0).unwrap(),
    ];
    let pts = [
        (0.2, [0.8, 1.2]),
        (0.8, [-0.3, 0.2]),
        (2.5, [0.5, -0.6]),
        (3.1, [0.6, 0.9]),
        (5.0, [0.0, 0.5]),
    ];
    let mut points = [Waypoint {
        time: 0.0,
        target: [0.0; 2],
    }; MAX_POINTS];
    for (w, &(time, target)) in points.iter_mut().zip(&pts) {
        *w = Waypoint { time, target };
    }
    let cfg = PointsConfig {
        start: [0.0, 0.5],
        space: PointSpace::Joint {
            limits: l,
            synchronised: true,
        },
        points,
        count: pts.len(),
    };
    let arm = Arm::<f64>::paper();
    let p = Points::new(&cfg, &arm).unwrap();
    // the first leg: 0.8 rad (shoulder) and 0.7 rad (elbow) from rest
    let want = rest_to_rest(0.8, &l[0]).max(rest_to_rest(0.7, &l[1]));
    assert!(
        (p.leg_duration(0) / want - 1.0).abs() < 1e-9,
        "{} vs {want}",
        p.leg_duration(0)
    );
    // the third leg starts at rest (the second has ended by 2.5 s): closed form again
    let want = rest_to_rest(0.8, &l[0]).max(rest_to_rest(0.8, &l[1]));
    assert!((p.leg_duration(2) / want - 1.0).abs() < 1e-9);
    let h = 50e-6f32;
    let host = Reference::new(&ReferenceConfig::Points(cfg), &arm).unwrap();
    let cfg32 = ReferenceConfig::Points(cfg).map(|x| x as f32);
    let arm32 = Arm::<f32>::paper();
    let drive = TickReference::new(&cfg32, &arm32, h).unwrap();
    let mut worst = (0.0f64, 0.0f64);
    for k in (0..140_000u64).step_by(7) {
        let (a, b) = (host.joint(k as f64 * f64::from(h)), drive.joint(k));
        for j in 0..2 {
            worst.0 = worst.0.max((a.q[j] - f64::from(b.q[j])).abs());
            worst.1 = worst.1.max((a.qd[j] - f64::from(b.qd[j])).abs());
        }
    }
    println!(
        "drive's f32 reference against the host's f64: {:.2e} rad, {:.2e} rad/s",
        worst.0, worst.1
    );
    // f32 holds 0.9 rad to 6e-8; a leg's start rounded to its tick (`k_s h + δ` in f32)
    // shifts it by ~1e-7 s, some 1e-7 rad at 1.2 rad/s (measured 4.2e-7 rad, 2.2e-6 rad/s)
    assert!(worst.0 < 1e-6 && worst.1 < 1e-5, "{worst:?}");
}

/// The sampling step of the checks, s.
const H: f64 = 1e-3;

/// Random limits over three decades each.
fn limits() -> impl Strategy<Value = Limits<f64>> {
    (-1.0f64..0.7, -0.7f64..1.7, 0.0f64..3.0)
        .prop_map(|(v, a, j)| Limits::new(10f64.powf(v), 10f64.powf(a), 10f64.powf(j)).unwrap())
}

/// A random admissible state: `|a| <= A` and `a²/(2J) <= 2V` (else no `v` is admissible), then
/// `v` with `|v| <= V` and `|v + a|a|/(2J)| <= V`.
fn admissible(l: &Limits<f64>, p: f64, v: f64, a: f64) -> Option<MotionState<f64>> {
    let a = a * l.acceleration.min((4.0 * l.jerk * l.velocity).sqrt());
    let shift = a * a.abs() / (2.0 * l.jerk);
    let (lo, hi) = (
        (-l.velocity).max(-l.velocity - shift),
        l.velocity.min(l.velocity - shift),
    );
    (lo <= hi).then_some(MotionState {
        position: p,
        velocity: lo + (hi - lo) * (0.5 + 0.5 * v),
        acceleration: a,
    })
}

/// The interval of positions the time-optimal stop from `s` sweeps (the test's own closed
/// form: bring `a` to the braking side, hold `-A` if needed, release to zero at rest; each
/// piece sampled 200 times).
fn stop_sweep(s: &MotionState<f64>, l: &Limits<f64>) -> (f64, f64) {
    let (j, amax) = (l.jerk, l.acceleration);
    let v_stop = s.velocity + s.acceleration * s.acceleration.abs() / (2.0 * j);
    let d = if v_stop > 0.0 { -1.0 } else { 1.0 };
    // in the braking direction d: peak acceleration d ap
    let (a0, dv) = (d * s.acceleration, -d * s.velocity);
    let mut ap = ((2.0 * j * dv + a0 * a0) / 2.0).max(0.0).sqrt();
    let mut hold = 0.0;
    if ap > amax {
        ap = amax;
        hold = ((dv - (2.0 * amax * amax - a0 * a0) / (2.0 * j)) / amax).max(0.0);
    }
    let mut x = (s.position, s.velocity, s.acceleration);
    let mut sweep = (x.0, x.0);
    for (jerk, t) in [
        (d * j, ((ap - a0) / j).max(0.0)),
        (0.0, hold),
        (-d * j, ap / j),
    ] {
        let (p, v, a) = x;
        let at = |t: f64| {
            (
                p + v * t + a * t * t / 2.0 + jerk * t * t * t / 6.0,
                v + a * t + jerk * t * t / 2.0,
                a + jerk * t,
            )
        };
        for k in 1..=200 {
            let y = at(t * f64::from(k) / 200.0).0;
            sweep = (sweep.0.min(y), sweep.1.max(y));
        }
        x = at(t);
    }
    sweep
}

/// Sample `p` every `H` from `0` to its end; check the limits and return the positions.
fn check_limits(p: &Profile<f64>, l: &Limits<f64>, until: f64) -> Result<Vec<f64>, TestCaseError> {
    let tol = 1.0 + 1e-6;
    let n = (until / H).ceil() as usize;
    let mut last = p.sample(0.0);
    let mut out = vec![last.position];
    for k in 1..=n {
        let s = p.sample(k as f64 * H);
        prop_assert!(
            s.velocity.abs() <= l.velocity * tol + 1e-12,
            "v {} at {k}",
            s.velocity
        );
        prop_assert!(
            s.acceleration.abs() <= l.acceleration * tol + 1e-12,
            "a {}",
            s.acceleration
        );
        prop_assert!(
            (s.acceleration - last.acceleration).abs() <= l.jerk * H * tol + 1e-12,
            "jerk {} at {k}",
            (s.acceleration - last.acceleration) / H
        );
        out.push(s.position);
        last = s;
    }
    Ok(out)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// From any admissible state: the limits on every tick, rest exactly at the target at the
    /// end, and no overshoot of a target not between the start and the stopping point.
    #[test]
    fn every_tick_within_the_limits_and_no_overshoot(
        l in limits(),
        (p, v, a) in (-5.0f64..5.0, -1.0f64..1.0, -1.0f64..1.0),
        target in -5.0f64..5.0,
    ) {
        let Some(st) = admissible(&l, p, v, a) else { return Ok(()) };
        let prof = Profile::plan(&st, target, &l).unwrap();
        prop_assume!(prof.duration() < 200.0);
        let pos = check_limits(&prof, &l, prof.duration())?;
        let end = prof.sample(prof.duration());
        prop_assert_eq!((end.position, end.velocity, end.acceleration), (target, 0.0, 0.0));
        // the last grid point before the end is within a step of it
        let near = prof.sample((prof.duration() - 1e-9).max(0.0));
        prop_assert!((near.position - target).abs() < 1e-6 * (1.0 + target.abs()));
        // a target the quickest stop does not sweep over can be reached without passing it
        let (lo, hi) = stop_sweep(&st, &l);
        if target > hi || target < lo {
            let side = (st.position - target).signum();
            let worst = pos.iter().map(|&x| (x - target) * side).fold(f64::INFINITY, f64::min);
            prop_assert!(worst >= -1e-9, "passed the target by {worst} (the stop sweeps {lo}..{hi})");
        }
    }

    /// Re-targets at random times: the generator's state stays continuous (one step's motion
    /// at most), within the limits, and ends at the last target.
    #[test]
    fn retargets_mid_motion_keep_the_limits(
        l in limits(),
        targets in prop::collection::vec((-3.0f64..3.0, -3.0f64..3.0, 0.0f64..1.0), 1..5),
    ) {
        let mut g = Online::new([l, l], [0.0, 0.0], false, H).unwrap();
        let tol = 1.0 + 1e-6;
        let mut last = g.state();
        for (t0, t1, when) in &targets {
            g.retarget([*t0, *t1]).unwrap();
            let steps = ((when * g.duration()) / H).ceil() as usize + 1;
            for _ in 0..steps.min(200_000) {
                g.advance();
                let now = g.state();
                for (s, b) in now.iter().zip(&last) {
                    prop_assert!(s.velocity.abs() <= l.velocity * tol + 1e-12);
                    prop_assert!(s.acceleration.abs() <= l.acceleration * tol + 1e-12);
                    prop_assert!((s.acceleration - b.acceleration).abs() <= l.jerk * H * tol + 1e-12);
                    prop_assert!((s.position - b.position).abs() <= l.velocity * H * tol + 1e-12);
                }
                last = now;
            }
        }
        let (t0, t1, _) = targets[targets.len() - 1];
        let mut n = 0;
        while !g.done() && n < 1_000_000 {
            g.advance();
            n += 1;
        }
        prop_assert!(g.done());
        prop_assert_eq!(g.reference().q.x, t0);
        prop_assert_eq!(g.reference().q.y, t1);
    }

    /// Synchronised: both joints take the slower one's time, each within its own limits.
    #[test]
    fn synchronised_joints_arrive_together(
        l0 in limits(),
        l1 in limits(),
        s0 in (-1.0f64..1.0, -1.0f64..1.0),
        s1 in (-1.0f64..1.0, -1.0f64..1.0),
        targets in (-3.0f64..3.0, -3.0f64..3.0),
    ) {
        let (Some(a), Some(b)) = (admissible(&l0, 0.0, s0.0, s0.1), admissible(&l1, 0.0, s1.0, s1.1)) else {
            return Ok(());
        };
        let ls = [l0, l1];
        let each = plan_joints(&[a, b], [targets.0, targets.1], &ls, false).unwrap();
        let both = plan_joints(&[a, b], [targets.0, targets.1], &ls, true).unwrap();
        let t = each[0].duration().max(each[1].duration());
        prop_assume!(t < 100.0);
        for j in 0..2 {
            // never late; on time but for the rare starts the grid finds no profile for
            // (counted in `synchronisation_misses_are_rare`)
            prop_assert!(both[j].duration() <= t * (1.0 + 1e-6), "{j}: {} vs {t}", both[j].duration());
            check_limits(&both[j], &ls[j], t)?;
            let end = both[j].sample(t * (1.0 - 1e-12));
            prop_assert!((end.position - [targets.0, targets.1][j]).abs() < 1e-6);
        }
    }

    /// In f32, as a drive runs it: the limits within f32 rounding, the end at the target.
    #[test]
    fn in_f32_the_limits_hold(
        l in limits(),
        (p, v, a) in (-3.0f64..3.0, -1.0f64..1.0, -1.0f64..1.0),
        target in -3.0f32..3.0,
    ) {
        let Some(st) = admissible(&l, p, v, a) else { return Ok(()) };
        let l32 = Limits::new(l.velocity as f32, l.acceleration as f32, l.jerk as f32).unwrap();
        let st32 = MotionState {
            position: st.position as f32,
            velocity: (st.velocity * (1.0 - 1e-6)) as f32,
            acceleration: (st.acceleration * (1.0 - 1e-6)) as f32,
        };
        let prof = Profile::plan(&st32, target, &l32).unwrap();
        prop_assume!(prof.duration() < 100.0);
        let tol = 1.0 + 1e-4;
        let n = (prof.duration() / 1e-3).ceil() as usize;
        for k in 0..=n {
            let s = prof.sample(k as f32 * 1e-3);
            prop_assert!(s.velocity.abs() <= l32.velocity * tol);
            prop_assert!(s.acceleration.abs() <= l32.acceleration * tol);
        }
        // just before the end (8 ulp of the duration; the jerk-limited motion left in that
        // time is below 1e-15 rad): at the target within the f32 planning residual
        let near = prof.sample(prof.duration() * (1.0 - 1e-6));
        let miss = (near.position - target).abs();
        prop_assert!(miss <= 2e-5 * (1.0 + target.abs()), "{miss} rad short of {target}");
    }

    /// Re-targets at random times in f32 at a drive's 50 µs tick: within the limits (f32
    /// rounding), continuous, and at the last target when done.
    #[test]
    fn in_f32_retargets_keep_the_limits(
        l in limits(),
        targets in prop::collection::vec((-3.0f32..3.0, -3.0f32..3.0, 0.0f32..1.0), 1..4),
    ) {
        let l32 = Limits::new(l.velocity as f32, l.acceleration as f32, l.jerk as f32).unwrap();
        let h = 50e-6f32;
        let mut g = Online::new([l32, l32], [0.0, 0.0], true, h).unwrap();
        let tol = 1.0 + 1e-4;
        let mut last = g.state();
        for (t0, t1, when) in &targets {
            g.retarget([*t0, *t1]).unwrap();
            let steps = ((when * g.duration()) / h).ceil() as usize + 1;
            for _ in 0..steps.min(400_000) {
                g.advance();
                let now = g.state();
                // a tick's time is k h rounded to f32: h within 2 ulp of the time into the move
                let dt = h + 2.0 * g.elapsed() * f32::EPSILON;
                for (s, b) in now.iter().zip(&last) {
                    prop_assert!(s.velocity.abs() <= l32.velocity * tol);
                    prop_assert!(s.acceleration.abs() <= l32.acceleration * tol);
                    prop_assert!((s.acceleration - b.acceleration).abs() <= l32.jerk * dt * tol + 1e-4 * l32.acceleration);
                    prop_assert!((s.position - b.position).abs() <= l32.velocity * dt * tol + 1e-5);
                }
                last = now;
            }
        }
        let (t0, t1, _) = targets[targets.len() - 1];
        let mut n = 0;
        while !g.done() && n < 4_000_000 {
            g.advance();
            n += 1;
        }
        prop_assert!(g.done());
        prop_assert_eq!((g.reference().q.x, g.reference().q.y), (t0, t1));
        // the tick count's time: k h to f32 rounding, not a sum drifting with k
        prop_assert!((g.elapsed() - g.duration()).abs() <= h);
    }
}

/// How often a synchronised profile misses its duration (arrives early: the start's
/// acceleration carrying its velocity past zero towards a target the family cannot stretch
/// to, or a braking start given a duration between its fastest profile and the quickest
/// through a peak): 20 000 random starts, limits and targets, counted. Measured 12 of 20 000
/// (seed 1), bound 1 in 1000.
#[test]
fn synchronisation_misses_are_rare() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &[1; 32]),
    );
    let cases = (
        limits(),
        limits(),
        (-1.0f64..1.0, -1.0f64..1.0),
        (-1.0f64..1.0, -1.0f64..1.0),
        (-3.0f64..3.0, -3.0f64..3.0),
    );
    let (mut misses, mut total) = (0, 0);
    for _ in 0..20_000 {
        let (l0, l1, s0, s1, targets) = cases.new_tree(&mut runner).unwrap().current();
        let (Some(a), Some(b)) = (
            admissible(&l0, 0.0, s0.0, s0.1),
            admissible(&l1, 0.0, s1.0, s1.1),
        ) else {
            continue;
        };
        let ls = [l0, l1];
        let both = plan_joints(&[a, b], [targets.0, targets.1], &ls, true).unwrap();
        let t = both[0].duration().max(both[1].duration());
        total += 1;
        if (both[0].duration() - both[1].duration()).abs() > 1e-6 * t.max(1e-3) {
            misses += 1;
        }
    }
    println!("synchronised: {misses} of {total} missed their duration");
    assert!(
        total > 19_000 && misses * 1000 < total,
        "{misses} of {total}"
    );
}

/// Time is the tick count times the period: a move of several minutes in f32 at a drive's
/// 50 µs tick follows the f64 profile sampled at `k h` within f32 rounding (the position
/// within 2e-5 rad at every 100 000th tick; the time resolution at 300 s, 3e-5 s, moves it
/// 3e-7 rad at 0.01 rad/s; measured 3.0e-7). A sum of `h` in f32 drifts instead: after the
/// 6 million ticks of this 300.2 s move it reads 299.966 s, 0.23 s (0.078 %) behind, which
/// at the cruise's 0.01 rad/s is 2.3e-3 rad, a hundred times the bound.
#[test]
fn a_long_f32_move_keeps_the_tick_clock() {
    let (h, l) = (50e-6f32, Limits::new(0.01f32, 0.1, 1.0).unwrap());
    let mut g = Online::new([l, l], [0.0, 0.0], false, h).unwrap();
    g.retarget([3.0, -2.0]).unwrap();
    let l64 = Limits::new(0.01f64, 0.1, 1.0).unwrap();
    let p64 = [
        Profile::plan(&MotionState::rest(0.0), 3.0, &l64).unwrap(),
        Profile::plan(&MotionState::rest(0.0), -2.0, &l64).unwrap(),
    ];
    assert!(p64[0].duration() > 300.0, "{}", p64[0].duration());
    let mut sum = 0.0f32;
    let mut worst = 0.0f64;
    let mut k = 0u64;
    while !g.done() {
        g.advance();
        sum += h;
        k += 1;
        if k.is_multiple_of(100_000) {
            let t = k as f64 * f64::from(h);
            for (s, p) in g.state().iter().zip(&p64) {
                worst = worst.max((f64::from(s.position) - p.sample(t).position).abs());
            }
        }
    }
    println!(
        "{k} ticks: worst {worst:.2e} rad against f64; an f32 sum of h reads {sum} s for {} s",
        k as f64 * f64::from(h)
    );
    assert!(worst < 2e-5, "{worst}");
    assert_eq!(g.reference().q.x, 3.0);
    // the sum the generator no longer keeps would be this far off the tick clock
    assert!((f64::from(sum) / (k as f64 * f64::from(h)) - 1.0).abs() > 5e-4);
}
