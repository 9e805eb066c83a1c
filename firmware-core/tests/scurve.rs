//! The S-curve planner and the online generator under random limits, states, targets and
//! re-targets: every tick within the limits, no overshoot of a target it can reach (one the
//! quickest stop does not sweep over), the end exactly at the target, synchronised joints
//! arriving together.

use firmware_core::trajectory::online::{Online, plan_joints};
use firmware_core::trajectory::scurve::{Limits, MotionState, Profile};
use proptest::prelude::*;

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
    (lo <= hi).then(|| MotionState {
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
        let mut g = Online::new([l, l], [0.0, 0.0], false).unwrap();
        let tol = 1.0 + 1e-6;
        let mut last = g.state();
        for (t0, t1, when) in &targets {
            g.retarget([*t0, *t1]).unwrap();
            let steps = ((when * g.duration()) / H).ceil() as usize + 1;
            for _ in 0..steps.min(200_000) {
                g.advance(H);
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
            g.advance(H);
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
            prop_assert!((both[j].duration() - t).abs() <= 1e-6 * t.max(1e-3), "{j}: {} vs {t}", both[j].duration());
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
        prop_assert_eq!(prof.sample(prof.duration()).position, target);
    }
}
