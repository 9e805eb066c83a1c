//! The S-curve planner's durations against an independent computation: for a few general
//! start states (moving, accelerating, towards and away from the target, a target too near to
//! stop at without reversing), the shortest duration for which a jerk-limited motion to rest at
//! the target exists, found by bisection on the duration of a linear feasibility problem.
//!
//! The problem at duration `T`: `N` steps of `h = T/N` with a constant jerk `u_k` in `[-J, J]`
//! each; `a_{k+1} = a_k + u_k h`, `v_{k+1} = v_k + a_k h + u_k h²/2`,
//! `p_N = p_0 + Σ (v_k h + a_k h²/2 + u_k h³/6)`; `|a_k| <= A`, `|v_k| <= V`; `a_N = v_N = 0`,
//! `p_N` the target. It knows nothing of the planner's structure (no segments, no peak velocity).
//! Its optimum differs from the continuous one by the grid: a switch of the jerk between grid
//! points is approximated by an intermediate jerk over one step, and `|v| <= V` is held only
//! on the grid; with `N = 240` both are well under the 1 % the issue asks for (the ten cases
//! measured within 0.04 %, the program above the planner in each). A random sample of
//! states checks the same within 0.5 %.

use firmware_core::trajectory::scurve::{Limits, MotionState, Profile};
use microlp::{ComparisonOp, OptimizationDirection, Problem};

const STEPS: usize = 240;

fn feasible(st: &MotionState<f64>, target: f64, l: &Limits<f64>, t: f64) -> bool {
    let h = t / STEPS as f64;
    let mut lp = Problem::new(OptimizationDirection::Minimize);
    let u: Vec<_> = (0..STEPS)
        .map(|_| lp.add_var(0.0, (-l.jerk, l.jerk)))
        .collect();
    // a_k, v_k for k = 1..=N; the last ones fixed at rest
    let a: Vec<_> = (1..=STEPS)
        .map(|k| {
            let b = if k == STEPS { 0.0 } else { l.acceleration };
            lp.add_var(0.0, (-b, b))
        })
        .collect();
    let v: Vec<_> = (1..=STEPS)
        .map(|k| {
            let b = if k == STEPS { 0.0 } else { l.velocity };
            lp.add_var(0.0, (-b, b))
        })
        .collect();
    // the displacement row: Σ u_k h³/6 + Σ_{k>=1} (v_k h + a_k h²/2) = Δ - v_0 h - a_0 h²/2
    let mut disp: Vec<_> = u.iter().map(|&x| (x, h * h * h / 6.0)).collect();
    for k in 0..STEPS - 1 {
        disp.push((v[k], h));
        disp.push((a[k], h * h / 2.0));
    }
    let rhs = target - st.position - st.velocity * h - st.acceleration * h * h / 2.0;
    lp.add_constraint(disp.as_slice(), ComparisonOp::Eq, rhs);
    for k in 0..STEPS {
        // a_{k+1} - a_k - u_k h = 0, v_{k+1} - v_k - a_k h - u_k h²/2 = 0 (k = 0: the start's)
        let mut ra = vec![(a[k], 1.0), (u[k], -h)];
        let mut rv = vec![(v[k], 1.0), (u[k], -h * h / 2.0)];
        let (ca, cv) = if k == 0 {
            (st.acceleration, st.velocity + st.acceleration * h)
        } else {
            ra.push((a[k - 1], -1.0));
            rv.push((v[k - 1], -1.0));
            rv.push((a[k - 1], -h));
            (0.0, 0.0)
        };
        lp.add_constraint(ra.as_slice(), ComparisonOp::Eq, ca);
        lp.add_constraint(rv.as_slice(), ComparisonOp::Eq, cv);
    }
    lp.solve().is_ok()
}

/// The shortest feasible duration, by bisection between an infeasible and a feasible one.
fn shortest(st: &MotionState<f64>, target: f64, l: &Limits<f64>, guess: f64) -> f64 {
    let (mut lo, mut hi) = (0.6 * guess, 1.6 * guess);
    assert!(!feasible(st, target, l, lo) && feasible(st, target, l, hi));
    for _ in 0..11 {
        let mid = 0.5 * (lo + hi);
        if feasible(st, target, l, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

#[test]
fn general_states_take_the_time_optimal_duration() {
    let l = Limits::new(1.0, 2.0, 10.0).unwrap();
    let cases = [
        // (p, v, a), target
        ((0.0, 0.5, 1.0), 2.0),   // accelerating towards a far target
        ((0.0, 0.8, -1.5), -0.5), // moving away from it: reverse
        ((0.0, -0.6, 1.8), 0.05), // near, braking the wrong way
        ((0.0, 0.9, 0.0), 0.2),   // too near to stop at: overshoot and come back
        ((0.0, 0.3, 1.9), 0.4),   // a limit-high acceleration towards a near target
        ((0.0, 0.3, 1.9), 0.19),  // the same, the target just past where braking at once ends
        ((0.0, 0.3, 1.9), 0.23),
        // braking starts to a target between the quickest stop's end and the end of the stop
        // through v_stop: the acceleration rises towards zero and falls again
        ((0.0, 0.8, -1.5), 0.2),
        ((0.0, -0.6, 1.0), -0.15),
        ((0.0, 0.95, -1.9), 0.28),
    ];
    for ((p, v, a), target) in cases {
        let st = MotionState {
            position: p,
            velocity: v,
            acceleration: a,
        };
        let plan = Profile::plan(&st, target, &l).unwrap().duration();
        let lp = shortest(&st, target, &l, plan);
        println!("({p}, {v}, {a}) -> {target}: planner {plan:.5} s, linear program {lp:.5} s");
        // within 0.1 % (the issue asks 1 %; measured 0.04 % at most, the bisection's resolution
        // 0.05 %); and not shorter than the grid's own optimum allows (the planner keeping a
        // limit the program sees, but faster: the grid relaxes |v| <= V between its points
        // only, by far less than 0.1 %)
        assert!((lp / plan - 1.0).abs() < 0.001, "{lp} vs {plan}");
        assert!(
            plan > lp * 0.999,
            "the planner is faster than the limits allow: {plan} vs {lp}"
        );
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig {
        cases: 100,
        ..proptest::prelude::ProptestConfig::default()
    })]

    /// Random admissible states and targets under the limits above: no motion 0.5 % shorter
    /// than the planner's exists, and one 0.3 % longer does (the grid's own error is under
    /// 0.05 %, the ten cases above). The planner's former gap (a braking start towards a
    /// target between its two stop points, up to 24 % slow) was 21 of 1500 such draws.
    #[test]
    fn random_states_take_the_time_optimal_duration(
        v in -1.0f64..1.0,
        a in -2.0f64..2.0,
        target in -1.5f64..1.5,
    ) {
        let l = Limits::new(1.0, 2.0, 10.0).unwrap();
        let st = MotionState { position: 0.0, velocity: v, acceleration: a };
        proptest::prop_assume!(st.admissible(&l));
        let plan = Profile::plan(&st, target, &l).unwrap().duration();
        proptest::prop_assert!(!feasible(&st, target, &l, 0.995 * plan), "{plan} s is slow");
        proptest::prop_assert!(feasible(&st, target, &l, 1.003 * plan), "{plan} s breaks a limit");
    }
}
