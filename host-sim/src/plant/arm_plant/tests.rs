//! Tests of the arm plant: RK4's order of convergence, the embedded error estimate's order and
//! the substeps it sets, the kept end derivative, the call-free stage against the general one,
//! the stiff friction set's substeps, and the thermal and cogging effects.

use firmware_core::friction::lugre::LugreParams;
use firmware_core::motor::MotorParams;
use nalgebra::Vector2;

use super::*;

fn plant(friction: Option<LugreParams>, h: f64, substeps: u32) -> ArmPlant {
    let motor = MotorParams::SPEC_DEFAULT;
    let j = JointPlant {
        motor,
        friction,
        cogging: None,
        thermal: None,
        hard_stop: None,
        compliance: None,
    };
    let mut p = ArmPlant::new(&Arm::paper(), &[j, j], h, substeps).unwrap();
    p.set_state([0.5, 0.3], [0.4, -0.3]);
    p
}

fn run(p: &mut ArmPlant, ticks: usize) -> [f64; 6] {
    for _ in 0..ticks {
        p.step([Some(12.0), Some(-6.0)], 48.0);
    }
    let x = p.state();
    [x[0], x[1], x[2], x[3], x[4], x[5]]
}

fn err(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Step halving against a 256-substep reference over 0.2 s of open-loop motion (12 V and
/// -6 V on the armatures, paper friction): RK4's global error falls 16x per halving
/// (accepted: 12..20). A 2 ms tick (h/τe = 0.86 at one substep) so that truncation, not
/// rounding, dominates; at the real 50 µs tick the error is already ~1e-13.
#[test]
fn rk4_converges_at_fourth_order() {
    let (h, ticks) = (2e-3, 100);
    let reference = run(&mut plant(Some(LugreParams::PAPER_JOINT), h, 256), ticks);
    let e: Vec<f64> = [1, 2, 4, 8]
        .iter()
        .map(|&n| {
            err(
                &run(&mut plant(Some(LugreParams::PAPER_JOINT), h, n), ticks),
                &reference,
            )
        })
        .collect();
    for w in e.windows(2) {
        let ratio = w[0] / w[1];
        assert!((12.0..20.0).contains(&ratio), "errors {e:?}");
    }
}

/// The embedded error estimate of a tick, `sum dt/6 |k4 - k5|` over its steps, is third order:
/// it falls 8x per halving of the substep (accepted: 6..11), over one 2 ms tick (the
/// convergence test's), and it drives the count: asked for less than 16 substeps give, the
/// plant takes more than 16, and with a tolerance of 1e300 rad only its floors.
#[test]
fn error_estimate_is_third_order_and_sets_the_substeps() {
    let h = 2e-3;
    let p = plant(Some(LugreParams::PAPER_JOINT), h, 1);
    let u = Pair::from([12.0, -6.0]);
    let base = Base::of(p.x.q);
    let mut seen = Seen::default();
    let k1 = p.derivative::<false>(&p.x, u, &base, &mut seen);
    let e: Vec<f64> = [2u32, 4, 8, 16]
        .iter()
        .map(|&n| {
            p.integrate::<false>(p.x, k1, u, &base, n, h / f64::from(n), &mut seen)
                .2
        })
        .collect();
    for w in e.windows(2) {
        let ratio = w[0] / w[1];
        assert!((6.0..11.0).contains(&ratio), "estimates {e:?}");
    }
    let substeps = |tolerance: f64| {
        let mut a = plant(Some(LugreParams::PAPER_JOINT), h, 1).with_tolerance(tolerance);
        a.step([Some(12.0), Some(-6.0)], 48.0);
        a.last_substeps()
    };
    assert!(substeps(0.5 * e[3]) > 16, "{}", substeps(0.5 * e[3]));
    assert!(substeps(1e300) <= REVERSAL_SUBSTEPS);
}

/// The derivative kept from a tick's end is the next tick's first stage bit for bit: 2000
/// adaptive ticks (stiff friction, the elbow driven one way, then the other) with it and with it
/// dropped before every tick give the same states.
#[test]
fn kept_end_derivative_is_the_next_first_stage() {
    let stiff = Some(LugreParams::stiff_joint(10.0));
    let mut a = plant(stiff, 50e-6, 1).with_tolerance(1e-14);
    let mut b = a.clone();
    let mut kept = 0;
    for k in 0..2000 {
        let u = [Some(12.0), Some(if k < 1000 { -6.0 } else { 20.0 })];
        kept += usize::from(a.ahead.is_some());
        a.step(u, 48.0);
        b.ahead = None;
        b.step(u, 48.0);
        assert_eq!(a.x, b.x, "tick {k}");
        assert_eq!(a.last_substeps(), b.last_substeps(), "tick {k}");
    }
    assert!(kept > 1900, "kept {kept}");
}

/// The call-free stage computes exactly what the general stage does when its assumptions
/// hold (bit for bit, at 0.4 rad/s), reports when they do not (at 2 mrad/s a joint is in
/// the Stribeck region), and the tick then falls back to the general stage: the plant's
/// tick equals the general integration in both cases.
#[test]
fn call_free_stage_is_the_general_stage() {
    for (w, held) in [([0.4, -0.3], true), ([0.002, -0.3], false)] {
        let mut p = plant(Some(LugreParams::stiff_joint(10.0)), 50e-6, 4);
        p.set_state([0.5, 0.3], w);
        let u = Pair::from([12.0, -6.0]);
        let base = Base::of(p.x.q);
        let (mut fast, mut general) = (Seen::default(), Seen::default());
        let k1 = p.derivative::<true>(&p.x, u, &base, &mut fast);
        let a = p
            .integrate::<true>(p.x, k1, u, &base, 4, 12.5e-6, &mut fast)
            .0;
        let k1 = p.derivative::<false>(&p.x, u, &base, &mut general);
        let b = p
            .integrate::<false>(p.x, k1, u, &base, 4, 12.5e-6, &mut general)
            .0;
        assert_eq!(fast.held(p.lanes.frictionless), held);
        if held {
            assert_eq!(a, b);
        }
        p.step([Some(12.0), Some(-6.0)], 48.0);
        let mut z = b;
        z.z *= p.lanes.friction;
        assert_eq!(p.x, z, "w = {w:?}");
    }
}

/// The stiff set: the substep count rises with the bristle rate (a dt <= 0.5), and the
/// default 4 substeps agree with a 64-substep reference to 1e-9.
#[test]
fn stiff_friction_is_stable_and_accurate() {
    let stiff = Some(LugreParams::stiff_joint(10.0));
    let (h, ticks) = (50e-6, 4000);
    let reference = run(&mut plant(stiff, h, 64), ticks);
    let mut p = plant(stiff, h, 4);
    let x = run(&mut p, ticks);
    assert!(err(&x, &reference) < 1e-9, "{:e}", err(&x, &reference));
    assert!(x.iter().all(|v| v.is_finite()));
    // at 0.4 rad/s: a = 1e4 · 0.4 / 0.285 = 1.4e4 /s, 2 a h = 1.4: 4 substeps suffice;
    // at 10 rad/s the plant takes ceil(2 a h) = 36
    let mut fast = plant(stiff, h, 4);
    fast.set_state([0.5, 0.3], [10.0, 0.0]);
    fast.step([Some(0.0), Some(0.0)], 48.0);
    assert_eq!(fast.last_substeps(), 36);
}

mod thermal_and_cogging {
    use super::*;

    /// Joint 1 stalled against a hard stop at q = 0 with 6 V on its armature: the current
    /// settles to u / R(T) and the winding to the fixed point
    /// `T - T_a = R_th u^2 / (R0 (1 + alpha (T - T_a)))`, solved here by Newton's method.
    #[test]
    fn winding_heats_to_the_analytic_steady_state() {
        let motor = MotorParams::SPEC_DEFAULT;
        let th = Thermal {
            resistance: 2.0,
            capacitance: 0.5,
            ambient: 25.0,
            alpha: 0.00393,
        };
        let stop = HardStop {
            position: 0.0,
            direction: 1.0,
            stiffness: 1e5,
            damping: 1e3,
        };
        let j1 = JointPlant {
            motor,
            friction: None,
            cogging: None,
            thermal: Some(th),
            hard_stop: Some(stop),
            compliance: None,
        };
        let j2 = JointPlant {
            thermal: None,
            hard_stop: None,
            compliance: None,
            ..j1
        };
        let mut p = ArmPlant::new(&Arm::paper(), &[j1, j2], 1e-3, 4).unwrap();
        for _ in 0..8000 {
            p.step([Some(6.0), Some(0.0)], 48.0);
        }
        let (u, r0) = (6.0f64, f64::from(motor.resistance));
        let mut d = 0.0f64; // T - T_a
        for _ in 0..50 {
            let f = d - th.resistance * u * u / (r0 * (1.0 + th.alpha * d));
            let df = 1.0 + th.resistance * u * u * th.alpha / (r0 * (1.0 + th.alpha * d).powi(2));
            d -= f / df;
        }
        let s = p.joint(firmware_core::joint::Joint::Shoulder);
        // 8 s = 8 thermal time constants: within e^-8 = 3e-4 of the steady state
        assert!(
            (s.temperature - 25.0 - d).abs() < 1e-3 * d,
            "T = {}, expected {}",
            s.temperature,
            25.0 + d
        );
        assert!(
            (s.i - u / (r0 * (1.0 + th.alpha * d))).abs() < 1e-3,
            "i = {}",
            s.i
        );
        assert!(s.q.abs() < 1e-2, "the stop holds: q = {}", s.q);
    }

    /// Cogging on the motor shaft, `A sin(P theta_m + phase)` with `theta_m = N q`, reaches the
    /// joint as `N A sin(...)`: the plant's acceleration differs from the cogging-free plant's by
    /// exactly `D^-1` of that torque on both joints.
    #[test]
    fn cogging_torque_appears_at_the_joint() {
        let motor = MotorParams::SPEC_DEFAULT;
        let cog = Cogging::new(&[
            CoggingHarmonic {
                amplitude: 0.01,
                poles: 6.0,
                phase: 0.3,
            },
            CoggingHarmonic {
                amplitude: 0.004,
                poles: 12.0,
                phase: -1.0,
            },
        ])
        .unwrap();
        let j = JointPlant {
            motor,
            friction: None,
            cogging: Some(cog),
            thermal: None,
            hard_stop: None,
            compliance: None,
        };
        let p = ArmPlant::new(&Arm::paper(), &[j, j], 1e-3, 4).unwrap();
        let none = ArmPlant::new(
            &Arm::paper(),
            &[JointPlant { cogging: None, ..j }; 2],
            1e-3,
            4,
        )
        .unwrap();
        let x = State {
            q: Pair::from([0.01, 0.0]),
            w: Pair::ZERO,
            ql: Pair::ZERO,
            wl: Pair::ZERO,
            i: Pair::ZERO,
            z: Pair::ZERO,
            t: Pair::splat(25.0),
        };
        let q0 = Vector2::new(0.01, 0.0);
        let base = Base::of(x.q);
        let seen = &mut Seen::default();
        let a = p
            .derivative::<false>(&x, Pair::ZERO, &base, seen)
            .w
            .to_array();
        let b = none
            .derivative::<false>(&x, Pair::ZERO, &base, seen)
            .w
            .to_array();
        // the difference in joint acceleration is D^-1 [-N Σ A_k sin(P_k N q + phase_k)]
        let cog_at = |q: f64| {
            0.01 * (6.0 * 100.0 * q + 0.3f64).sin() + 0.004 * (12.0 * 100.0 * q - 1.0f64).sin()
        };
        let tau = Vector2::new(-100.0 * cog_at(0.01), -100.0 * cog_at(0.0));
        let fd =
            |tau| crate::plant::dynamics::forward_dynamics(p.arm(), &q0, &Vector2::zeros(), &tau);
        let qdd = fd(tau) - fd(Vector2::zeros());
        assert!((a[0] - b[0] - qdd.x).abs() < 1e-12 && (a[1] - b[1] - qdd.y).abs() < 1e-12);
    }
}

/// SPEC section 8 on the elbow: a compliant elbow (k = 3e4 N m/rad, no damping) beside a rigid
/// shoulder, no gravity, no motor torque (Kt = Ke = 1e-12), released with its spring wound up by 1e-4
/// rad: the deflection rings at `ω² = k (1/(N² Jm) + 1/J_e)`, `J_e = D22 - D12²/D11'` the
/// link inertia the elbow's spring sees with the shoulder free (`D11'` with the shoulder's
/// rotor), from firmware-core's `D(q)`; the period within 0.2 %, the amplitude kept within
/// 1 % (RK4 at 50 µs on a 60 Hz mode).
#[test]
fn a_compliant_joint_rings_at_the_two_mass_frequency() {
    let arm = Arm::from_physical(&firmware_core::arm::PhysicalParams {
        mass: [10.0, 5.0],
        length: [1.0, 1.0],
        com: [0.5, 0.5],
        inertia: [0.8, 0.4],
        gravity: 0.0,
    })
    .unwrap();
    let motor = MotorParams {
        torque_constant: 1e-12,
        back_emf_constant: 1e-12,
        ..MotorParams::SPEC_DEFAULT
    };
    let rigid = JointPlant {
        motor,
        friction: None,
        cogging: None,
        thermal: None,
        hard_stop: None,
        compliance: None,
    };
    let k = 3e4;
    let elbow = JointPlant {
        compliance: Some(Compliance {
            stiffness: k,
            damping: 0.0,
        }),
        ..rigid
    };
    let h = 50e-6;
    let mut p = ArmPlant::new(&arm, &[rigid, elbow], h, 1).unwrap();
    let q = [0.3, 0.5];
    p.set_state(q, [0.0; 2]);
    p.set_link_state([0.0, q[1] - 1e-4], [0.0; 2]);
    let d = arm.inertia(&Vector2::new(q[0], q[1]));
    let jm = f64::from(motor.reflected_inertia());
    let d11 = d[(0, 0)] + jm;
    let je = d[(1, 1)] - d[(0, 1)] * d[(0, 1)] / d11;
    let omega = (k * (1.0 / jm + 1.0 / je)).sqrt();
    // upward zero crossings of the deflection qm - ql over 0.5 s
    let deflection = |p: &ArmPlant| {
        let s = p.joint(Joint::Elbow);
        s.qm - s.q
    };
    let (mut prev, mut crossings, mut peak) = (deflection(&p), Vec::new(), 0.0f64);
    for n in 1..=10_000 {
        p.step([Some(0.0), Some(0.0)], 48.0);
        let x = deflection(&p);
        peak = peak.max(x.abs());
        if prev < 0.0 && x >= 0.0 {
            // linear interpolation of the crossing time
            crossings.push((n as f64 - x / (x - prev)) * h);
        }
        prev = x;
    }
    let periods = crossings.len() - 1;
    let period = (crossings[periods] - crossings[0]) / periods as f64;
    let expected = std::f64::consts::TAU / omega;
    assert!(
        (period / expected - 1.0).abs() < 2e-3,
        "period {period:.6} s against {expected:.6} s ({periods} periods)"
    );
    assert!((peak / 1e-4 - 1.0).abs() < 1e-2, "amplitude {peak:e}");
    assert_eq!(p.link_angle(Joint::Elbow), p.joint(Joint::Elbow).q);
}
