//! Two-link arm: kinematics, dynamics structure, energy, trajectories and computed torque,
//! against finite differences, analytic identities and an independent RK4 integration.

use firmware_core::ErrorKind;
use firmware_core::arm::computed_torque::{ComputedTorque, JointReference};
use firmware_core::arm::kinematics::{Conditioning, Elbow, KinematicsError};
use firmware_core::arm::{Arm, PhysicalParams};
use firmware_core::trajectory::{Circle, CircleParams, MinimumJerk, Step};
use nalgebra::{Matrix2, Vector2};

fn physical() -> Arm<f64> {
    Arm::from_physical(&PhysicalParams {
        mass: [10.0, 5.0],
        length: [1.0, 0.8],
        com: [0.5, 0.4],
        inertia: [10.0 / 12.0, 5.0 * 0.64 / 12.0],
        gravity: 9.8,
    })
    .unwrap()
}

fn arms() -> [Arm<f64>; 3] {
    [
        Arm::paper(),
        physical(),
        Arm::paper().with_reflected_inertia([0.366, 0.366]).unwrap(),
    ]
}

fn workspace_grid(arm: &Arm<f64>) -> Vec<Vector2<f64>> {
    let [a1, a2] = arm.lengths();
    let (rmin, rmax) = ((a1 - a2).abs(), a1 + a2);
    let mut pts = Vec::new();
    for i in 0..=40 {
        let r = rmin + (rmax - rmin) * (0.001 + 0.998 * i as f64 / 40.0);
        for k in 0..36 {
            let th = k as f64 * std::f64::consts::TAU / 36.0;
            pts.push(Vector2::new(r * th.cos(), r * th.sin()));
        }
    }
    pts
}

#[test]
fn fk_of_ik_is_the_identity_on_both_branches_in_f32_and_f64() {
    for arm in [Arm::<f64>::paper(), physical()] {
        let [a1, a2] = arm.lengths();
        let arm32 =
            Arm::<f32>::from_coefficients([1.0, 0.1, 0.2, 0.3], [0.0, 0.0], [a1 as f32, a2 as f32])
                .unwrap();
        for p in workspace_grid(&arm) {
            for elbow in [Elbow::Positive, Elbow::Negative] {
                let q = arm.inverse_kinematics(&p, elbow).unwrap();
                assert!((arm.forward_kinematics(&q) - p).norm() < 1e-12, "{p:?}");
                assert!(match elbow {
                    Elbow::Positive => q.y.sin() >= 0.0,
                    Elbow::Negative => q.y.sin() <= 0.0,
                });
                let p32 = Vector2::new(p.x as f32, p.y as f32);
                let q32 = arm32.inverse_kinematics(&p32, elbow).unwrap();
                let back = arm32.forward_kinematics(&q32);
                assert!(((back - p32).norm() as f64) < 1e-5, "f32 {p:?}: {back:?}");
            }
        }
        // outside the annulus: an error, never NaN
        let [a1, a2] = arm.lengths();
        assert_eq!(
            arm.inverse_kinematics(&Vector2::new(a1 + a2 + 1e-6, 0.0), Elbow::Positive),
            Err(KinematicsError::Unreachable)
        );
        if a1 != a2 {
            assert_eq!(
                arm.inverse_kinematics(&Vector2::new(0.0, 0.0), Elbow::Positive),
                Err(KinematicsError::Unreachable)
            );
        }
        assert_eq!(
            arm.inverse_kinematics(&Vector2::new(f64::NAN, 0.0), Elbow::Positive),
            Err(KinematicsError::NonFinite)
        );
    }
}

#[test]
fn singular_configurations_stay_finite_and_are_reported() {
    let arm = Arm::<f64>::paper();
    // on the outer boundary: stretched out, q2 = 0
    let q = arm
        .inverse_kinematics(&Vector2::new(2.0, 0.0), Elbow::Positive)
        .unwrap();
    assert!(q.x.abs() < 1e-7 && q.y.abs() < 1e-7, "{q:?}");
    // the origin (a1 = a2): folded, q2 = π
    let q = arm
        .inverse_kinematics(&Vector2::new(0.0, 0.0), Elbow::Positive)
        .unwrap();
    assert!((q.y - std::f64::consts::PI).abs() < 1e-7);
    for q2 in [0.0, 1e-9, -1e-5, std::f64::consts::PI] {
        let (qd, cond) = arm.joint_velocity(&Vector2::new(0.3, q2), &Vector2::new(0.1, -0.2));
        assert_eq!(cond, Conditioning::NearSingular);
        assert!(
            qd.x.is_finite() && qd.y.is_finite() && qd.norm() < 1e3,
            "{qd:?}"
        );
    }
    let (qd, cond) = arm.joint_velocity(&Vector2::new(0.3, 0.5), &Vector2::new(0.1, -0.2));
    assert_eq!(cond, Conditioning::Regular);
    let j = arm.jacobian(&Vector2::new(0.3, 0.5));
    assert!((j * qd - Vector2::new(0.1, -0.2)).norm() < 1e-12);
}

fn fd_jacobian(arm: &Arm<f64>, q: &Vector2<f64>) -> Matrix2<f64> {
    let h = 1e-6;
    let mut j = Matrix2::zeros();
    for k in 0..2 {
        let mut dq = Vector2::zeros();
        dq[k] = h;
        let col =
            (arm.forward_kinematics(&(q + dq)) - arm.forward_kinematics(&(q - dq))) / (2.0 * h);
        j.set_column(k, &col);
    }
    j
}

#[test]
fn jacobian_and_its_rate_match_finite_differences() {
    let arm = physical();
    for &(q1, q2, w1, w2) in &[
        (0.3, 0.7, 1.0, -2.0),
        (-1.2, 2.5, -0.4, 0.3),
        (2.0, -0.2, 3.0, 1.5),
    ] {
        let q = Vector2::new(q1, q2);
        let qd = Vector2::new(w1, w2);
        // central differences: error O(h^2) = 1e-12 plus rounding 1e-16/1e-6 = 1e-10
        assert!((arm.jacobian(&q) - fd_jacobian(&arm, &q)).norm() < 1e-8);
        let h = 1e-6;
        let jdot_fd = (arm.jacobian(&(q + qd * h)) - arm.jacobian(&(q - qd * h))) / (2.0 * h);
        assert!((arm.jacobian_rate(&q, &qd) - jdot_fd).norm() < 1e-8);
        let ddot_fd = (arm.inertia(&(q + qd * h)) - arm.inertia(&(q - qd * h))) / (2.0 * h);
        assert!((arm.inertia_rate(&q, &qd) - ddot_fd).norm() < 1e-7);
    }
}

#[test]
fn inertia_is_symmetric_positive_definite_and_ddot_minus_2c_is_skew() {
    for arm in arms() {
        for i in 0..=72 {
            let q = Vector2::new(
                0.4,
                -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 72.0,
            );
            let d = arm.inertia(&q);
            assert_eq!(d, d.transpose());
            let eig = d.symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "q2 = {}: {eig:?}", q.y);
            for qd in [Vector2::new(1.3, -0.7), Vector2::new(-2.0, 4.0)] {
                let n = arm.inertia_rate(&q, &qd) - arm.coriolis(&q, &qd) * 2.0;
                assert!((n + n.transpose()).norm() < 1e-12, "{n}");
            }
        }
    }
    // a rigid arm has D12's constant part equal to D22; the paper's numbers do not
    let p = physical().coefficients();
    assert_eq!(p[2], p[3]);
    assert_ne!(
        Arm::<f64>::paper().coefficients()[2],
        Arm::<f64>::paper().coefficients()[3]
    );
}

/// RK4 on `qdd = D^-1 (tau - C qd - g)` in the test (an integrator independent of the code
/// under test, which supplies only D, C and g).
fn rk4(arm: &Arm<f64>, q: &mut Vector2<f64>, qd: &mut Vector2<f64>, tau: &Vector2<f64>, h: f64) {
    let f = |q: &Vector2<f64>, qd: &Vector2<f64>| {
        let d = arm.inertia(q);
        let rhs = tau - arm.coriolis(q, qd) * qd - arm.gravity(q);
        d.lu().solve(&rhs).unwrap()
    };
    let (q0, v0) = (*q, *qd);
    let a1 = f(&q0, &v0);
    let (q1, v1) = (q0 + v0 * (h / 2.0), v0 + a1 * (h / 2.0));
    let a2 = f(&q1, &v1);
    let (q2, v2) = (q0 + v1 * (h / 2.0), v0 + a2 * (h / 2.0));
    let a3 = f(&q2, &v2);
    let (q3, v3) = (q0 + v2 * h, v0 + a3 * h);
    let a4 = f(&q3, &v3);
    *q = q0 + (v0 + v1 * 2.0 + v2 * 2.0 + v3) * (h / 6.0);
    *qd = v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
}

#[test]
fn unforced_physical_arm_conserves_energy() {
    let arm = physical();
    let (mut q, mut qd) = (Vector2::new(1.0, 0.5), Vector2::new(0.0, 1.0));
    let energy =
        |q: &Vector2<f64>, qd: &Vector2<f64>| arm.kinetic_energy(q, qd) + arm.potential_energy(q);
    let e0 = energy(&q, &qd);
    let mut worst = 0.0f64;
    for _ in 0..10_000 {
        rk4(&arm, &mut q, &mut qd, &Vector2::zeros(), 1e-3);
        worst = worst.max((energy(&q, &qd) - e0).abs() / e0);
    }
    eprintln!("relative energy drift over 10 s: {worst:e}");
    assert!(worst < 1e-6, "relative energy drift {worst:e}");
}

fn seed_circle<T: firmware_core::arm::ArmScalar>(arm: &Arm<T>) -> Circle<T> {
    let c = |x: f64| nalgebra::convert::<f64, T>(x);
    Circle::new(
        arm,
        &CircleParams {
            centre: [c(1.2), c(0.4)],
            radius: c(0.25),
            period: c(5.0),
            start_phase: c(0.0),
            ramp_time: c(1.0),
            elbow: Elbow::Positive,
            margin: c(0.01),
        },
    )
    .unwrap()
}

#[test]
fn circle_stays_on_the_circle_and_its_derivatives_match_finite_differences() {
    let arm = Arm::<f64>::paper();
    let circle = seed_circle(&arm);
    let arm32 = Arm::<f32>::paper();
    let circle32 = seed_circle(&arm32);
    let h = 1e-5;
    for k in 0..=1000 {
        let t = k as f64 * 0.01; // 10 s, ramp included
        let r = circle.joint(t);
        let p = arm.forward_kinematics(&r.q);
        assert!(((p.x - 1.2).hypot(p.y - 0.4) - 0.25).abs() < 1e-12);
        let r32 = circle32.joint(t as f32);
        let p32 = arm32.forward_kinematics(&r32.q);
        assert!(
            ((f64::from(p32.x) - 1.2).hypot(f64::from(p32.y) - 0.4) - 0.25).abs() < 1e-5,
            "t={t}"
        );
        // (skip t = ramp_time, where the third derivative of the phase jumps)
        if t > h && (t - 1.0).abs() > 2.0 * h {
            let (a, b) = (circle.joint(t - h), circle.joint(t + h));
            // central differences: O(h^2 |q'''|) ~ 1e-10 with rounding 1e-16/1e-5
            assert!(((b.q - a.q) / (2.0 * h) - r.qd).norm() < 1e-7, "t={t}");
            assert!(((b.qd - a.qd) / (2.0 * h) - r.qdd).norm() < 1e-6, "t={t}");
            let (ta, tb) = (circle.task(t - h), circle.task(t + h));
            assert!(((tb.p - ta.p) / (2.0 * h) - circle.task(t).pd).norm() < 1e-8);
        }
    }
    // from rest, and at full speed 2π r / T after the ramp
    assert!(circle.joint(0.0).qd.norm() < 1e-12 && circle.task(0.0).pdd.norm() < 1e-12);
    assert!((circle.task(4.0).pd.norm() - std::f64::consts::TAU * 0.25 / 5.0).abs() < 1e-12);
}

#[test]
fn trajectories_refuse_bad_parameters() {
    let arm = Arm::<f64>::paper();
    let ok = CircleParams {
        centre: [1.2, 0.4],
        radius: 0.25,
        period: 5.0,
        start_phase: 0.0,
        ramp_time: 1.0,
        elbow: Elbow::Positive,
        margin: 0.01,
    };
    let e = |c: CircleParams<f64>| {
        let e = Circle::new(&arm, &c).unwrap_err();
        (e.kind, e.field)
    };
    assert_eq!(
        e(CircleParams { radius: 0.8, ..ok }),
        (ErrorKind::OutOfRange, "radius")
    ); // leaves the workspace
    assert_eq!(
        e(CircleParams {
            centre: [0.03, 0.0],
            radius: 0.025,
            ..ok
        }),
        (ErrorKind::OutOfRange, "radius")
    ); // inner singularity
    assert_eq!(
        e(CircleParams { radius: 0.0, ..ok }),
        (ErrorKind::NonPositive, "radius")
    );
    assert_eq!(
        e(CircleParams { period: -1.0, ..ok }),
        (ErrorKind::NonPositive, "period")
    );
    assert_eq!(
        e(CircleParams {
            ramp_time: f64::NAN,
            ..ok
        }),
        (ErrorKind::NonFinite, "ramp_time")
    );
    assert_eq!(
        e(CircleParams {
            centre: [f64::INFINITY, 0.0],
            ..ok
        }),
        (ErrorKind::NonFinite, "centre")
    );
    assert_eq!(
        MinimumJerk::new(Vector2::zeros(), Vector2::new(1.0, 1.0), 0.0, 0.0)
            .unwrap_err()
            .field,
        "duration"
    );
    // physical parameters
    let pp = PhysicalParams {
        mass: [1.0, 1.0],
        length: [1.0, 1.0],
        com: [0.5, 1.5],
        inertia: [0.1, 0.1],
        gravity: 9.8,
    };
    assert_eq!(Arm::from_physical(&pp).unwrap_err().field, "com");
    assert_eq!(
        Arm::from_physical(&PhysicalParams {
            mass: [0.0, 1.0],
            ..pp
        })
        .unwrap_err()
        .field,
        "mass"
    );
    // coefficients whose D is indefinite for some q2
    assert_eq!(
        Arm::<f64>::from_coefficients([1.0, 0.6, 0.1, 0.5], [0.0; 2], [1.0; 2])
            .unwrap_err()
            .field,
        "p"
    );
}

#[test]
fn minimum_jerk_and_step_references() {
    let m = MinimumJerk::new(Vector2::new(0.2, -0.1), Vector2::new(1.0, 0.5), 1.0, 2.0).unwrap();
    assert_eq!(m.sample(0.0).q, Vector2::new(0.2, -0.1));
    assert!((m.sample(3.5).q - Vector2::new(1.0, 0.5)).norm() < 1e-15);
    let h = 1e-6;
    for k in 1..200 {
        let t = 1.0 + k as f64 * 0.01;
        let (a, b, r) = (m.sample(t - h), m.sample(t + h), m.sample(t));
        assert!(((b.q - a.q) / (2.0 * h) - r.qd).norm() < 1e-8);
        assert!(((b.qd - a.qd) / (2.0 * h) - r.qdd).norm() < 1e-6);
    }
    // rest at both ends: zero velocity and acceleration
    assert!(m.sample(1.0).qd.norm() < 1e-15 && m.sample(3.0).qdd.norm() < 1e-12);
    let s = Step {
        from: Vector2::zeros(),
        to: Vector2::new(0.1, 0.2),
        at: 0.5,
    };
    assert_eq!(s.sample(0.49).q, Vector2::zeros());
    assert_eq!(s.sample(0.5).q, Vector2::new(0.1, 0.2));
}

/// Computed torque in f32 (as on the MCU) at 1 kHz on the exact f64 model (RK4, torque held):
/// from a 0.1 rad / -0.05 rad perturbed start on the circle, the error obeys
/// ë + 2ω ė + ω^2 e = 0 with ω = 10 rad/s, i.e. (1 + ω t) e^{-ω t}: 2e-9 of the start at 2 s.
/// Bound 1e-4 rad, far above the f32 rounding (~1e-6).
#[test]
fn computed_torque_on_the_exact_model_removes_a_start_error() {
    let plant = Arm::<f64>::paper();
    let ctl = ComputedTorque::new(Arm::<f32>::paper(), [100.0; 2], [20.0; 2]).unwrap();
    let circle = seed_circle(&Arm::<f32>::paper());
    let r0 = circle.joint(0.0);
    let mut q = Vector2::new(f64::from(r0.q.x) + 0.1, f64::from(r0.q.y) - 0.05);
    let mut qd = Vector2::zeros();
    let h = 1e-3;
    let mut err_at_2s = f64::MAX;
    let mut peak_late = 0.0f64;
    for k in 0..3000 {
        let t = k as f64 * h;
        let r: JointReference<f32> = circle.joint(t as f32);
        let q32 = Vector2::new(q.x as f32, q.y as f32);
        let qd32 = Vector2::new(qd.x as f32, qd.y as f32);
        let tau = ctl.torque(&q32, &qd32, &r, &Vector2::zeros());
        let e = (q - Vector2::new(f64::from(r.q.x), f64::from(r.q.y)))
            .abs()
            .max();
        if k == 2000 {
            err_at_2s = e;
        }
        if k >= 2000 {
            peak_late = peak_late.max(e);
        }
        rk4(
            &plant,
            &mut q,
            &mut qd,
            &Vector2::new(f64::from(tau.x), f64::from(tau.y)),
            h,
        );
    }
    eprintln!("computed torque: error at 2 s {err_at_2s:e} rad, max after {peak_late:e} rad");
    assert!(
        err_at_2s < 1e-4 && peak_late < 1e-4,
        "error at 2 s {err_at_2s:e}, after {peak_late:e}"
    );
    // the feedforward alone equals inverse dynamics on the reference
    let r = circle.joint(3.0);
    let ff = ctl.feedforward(&r);
    let ff64 = plant.inverse_dynamics(
        &Vector2::new(f64::from(r.q.x), f64::from(r.q.y)),
        &Vector2::new(f64::from(r.qd.x), f64::from(r.qd.y)),
        &Vector2::new(f64::from(r.qdd.x), f64::from(r.qdd.y)),
    );
    assert!(
        (f64::from(ff.x) - ff64.x).abs() < 1e-4 * ff64.norm()
            && (f64::from(ff.y) - ff64.y).abs() < 1e-4 * ff64.norm()
    );
}
