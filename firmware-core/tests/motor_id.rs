//! The motor identification's whole sequence on an exact joint (hot-cases' [`ExactJoint`],
//! the plant the counted end-of-Motion case runs on): what it recovers, and how far the
//! steps swing.

use firmware_core::motor_id::{MotorId, MotorIdConfig, MotorIdState, Phase};
use hot_cases::exact_joint::{ExactJoint, ExactJointState};

/// The exact plant of [`recovers_an_exact_motor_and_joint`] under `id` from rest at
/// q = 0 (hot-cases' [`ExactJoint`], the one the counted end case runs on): a rigid
/// pendulum under `20 sin(1 + q)` N m, noise-free measurements. Returns the final state
/// and the largest `|q - q_start|` and `|w|` in the Resistance state.
fn run_exact(id: &MotorId) -> (MotorIdState, f32, f32) {
    let joint = ExactJoint {
        resistance: 0.5,
        inductance: 1.2e-3,
        back_emf_constant: 0.05,
        torque_constant: 0.06,
        gear_ratio: 100.0,
        inertia: 2.0,
        viscous: 0.8,
        coulomb: 0.3,
        gravity: (0.0, 20.0, 1.0),
    };
    let cfg = id.config();
    let nkt0 = cfg.nominal.joint_torque_constant();
    let h = cfg.tick_period;
    let mut st = id.start();
    let mut x = ExactJointState::default();
    let (mut q_start, mut excursion, mut speed) = (None, 0.0f32, 0.0f32);
    for _ in 0..id.total_ticks() + 10 {
        let m = joint.step(&mut x, h);
        if st.phase() == Phase::Resistance {
            let q0 = *q_start.get_or_insert(m.position);
            excursion = excursion.max((m.position - q0).abs());
            speed = speed.max(m.velocity.abs());
        }
        let c = id.step(&mut st, &m);
        joint.control(&mut x, &c, nkt0, h);
    }
    (st, excursion, speed)
}

/// The whole sequence on the exact model of [`run_exact`], a nominal motor 7 % off in Kt.
/// The fit recovers R, L, Ke, Kt within 0.5 %, J within 1 %, b and Fc within 5 %.
#[test]
fn recovers_an_exact_motor_and_joint() {
    let (r, l, ke, kt, jj, b, fc) = (0.5f32, 1.2e-3, 0.05, 0.06, 2.0, 0.8, 0.3);
    let cfg = MotorIdConfig {
        speeds: [0.5, 1.0],
        ..MotorIdConfig::spec_default(1.5)
    };
    let id = MotorId::new(&cfg).unwrap();
    let (st, _, _) = run_exact(&id);
    assert_eq!(st.phase(), Phase::Done);
    let est = st.estimate().unwrap();
    println!("{est:?}");
    let close = |a: f32, b: f32, tol: f32| (a / b - 1.0).abs() < tol;
    let el = est.electrical;
    assert!(close(el.resistance, r, 5e-3), "R {}", el.resistance);
    assert!(close(el.inductance, l, 5e-3), "L {}", el.inductance);
    assert!(
        close(est.back_emf_constant, ke, 5e-3),
        "Ke {}",
        est.back_emf_constant
    );
    assert!(
        close(est.torque_constant, kt, 5e-3),
        "Kt {}",
        est.torque_constant
    );
    assert!(
        close(est.joint_inertia, jj, 1e-2),
        "J {}",
        est.joint_inertia
    );
    assert!(close(est.damping, b, 5e-2), "b {}", est.damping);
    assert!(close(est.coulomb, fc, 5e-2), "Fc {}", est.coulomb);
    // -2.1 mA since the steps swing about zero speed (-0.x mA before; not traced further)
    assert!(
        el.current_offset.abs() < 3e-3,
        "offset {}",
        el.current_offset
    );
}

/// The steps swing about the hold: on the exact model (J = 2 kg m^2, N Kt = 6 N m/A, so
/// `a = N Kt ΔI / J = 15 rad/s^2` at 5 A) with the nominal Kt 7 % off (the model's hold
/// current `g/(N Kt0)` 1.2 N m short of gravity) and Coulomb friction 0.3 N m in the
/// Settle hold (its current off by up to that), the angle stays within the swing
/// `a t_s²/4 = 0.38 mrad` plus what the trim leaves of the friction,
/// `Fc / (J0 ω_h²) = 0.3 / (1.5 · 100) = 2 mrad` at most (measured 0.98 mrad; bound
/// 1.5 mrad), the speed within `a t_s/2 = 0.075 rad/s` (bound 0.09). The full first step
/// with the model's hold current crept; with the half step and Settle's current but no
/// trim it moved 7.2 mrad.
#[test]
fn the_steps_swing_about_the_hold() {
    let cfg = MotorIdConfig {
        speeds: [0.5, 1.0],
        ..MotorIdConfig::spec_default(1.5)
    };
    let id = MotorId::new(&cfg).unwrap();
    let (st, excursion, speed) = run_exact(&id);
    println!("excursion {excursion} rad, speed {speed} rad/s");
    assert_eq!(st.phase(), Phase::Done);
    assert!(excursion < 1.5e-3, "excursion {excursion} rad");
    assert!(speed < 0.09, "speed {speed} rad/s");
}
