//! Friction compensation through the cascade's torque feedforward, against a plant whose joint
//! friction is the continuous LuGre ODE (host-sim's `LugreOde`, RK4), not firmware's discrete
//! model.
//!
//! The joint: SPEC motor, bare (inertia N^2 Jm = 0.366 kg m^2), with the `stiff` LuGre set
//! (Fc = 0.285, Fs = 0.335 N m, sigma0 = 1e4 N m/rad, critically damped presliding). Loops tuned
//! soft (velocity 10 Hz, position 2 Hz) so that friction, not the loop lag, dominates the
//! error. Reference: q_d = 0.05 sin(π t) rad with velocity feedforward, 3 s, two reversals.

use firmware_core::cascade::{CascadeConfig, Mode, Setpoint, Tuning};
use firmware_core::friction::StaticFriction;
use firmware_core::friction::compensation::CompensationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::motor::MotorParams;
use host_sim::joint::{Feedback, JointLoop};
use std::f64::consts::PI;

fn truth() -> LugreParams {
    LugreParams::stiff_joint(MotorParams::SPEC_DEFAULT.reflected_inertia())
}

/// RMS and max position error after the first second, and the mean |true - estimated| friction.
fn track(comp: CompensationConfig, plant_friction: bool) -> (f64, f64, f64) {
    let motor = MotorParams::SPEC_DEFAULT;
    let mut t = Tuning::spec_default(&motor);
    t.velocity_bandwidth = std::f32::consts::TAU * 10.0;
    t.position_bandwidth = std::f32::consts::TAU * 2.0;
    let mut cfg = CascadeConfig::tuned(&motor, &t, 50e-6, CascadeConfig::spec_default().faults);
    cfg.friction = comp;
    let mut j = JointLoop::new(&cfg, 0.0, 48.0, Feedback::Exact).unwrap();
    if plant_friction {
        j = j.with_friction(&truth());
    }
    j.cascade.set_mode(Mode::Position).unwrap();
    let (mut se, mut n, mut max, mut fe) = (0.0, 0usize, 0.0f64, 0.0);
    for k in 0..60_000 {
        let time = k as f64 * 50e-6;
        let sp = Setpoint {
            position: (0.05 * (PI * time).sin()) as f32,
            velocity: (0.05 * PI * (PI * time).cos()) as f32,
            ..Setpoint::default()
        };
        let s = j.step(&sp, 0.0);
        assert_eq!(s.command.fault, None);
        if time > 1.0 {
            let e = s.q - 0.05 * (PI * s.t).sin();
            se += e * e;
            max = max.max(e.abs());
            fe += (s.friction - f64::from(s.command.friction)).abs();
            n += 1;
        }
    }
    ((se / n as f64).sqrt(), max, fe / n as f64)
}

#[test]
fn compensation_cuts_the_friction_error() {
    let p = truth();
    let (rms_none, max_none, _) = track(CompensationConfig::None, true);
    let stat = CompensationConfig::static_model(StaticFriction::Stribeck {
        curve: p.curve,
        viscous: p.sigma2,
        band: 1e-3,
    });
    let (rms_static, max_static, _) = track(stat, true);
    let (rms_lugre, max_lugre, f_err) = track(CompensationConfig::lugre(p, 10.0), true);
    let (rms_free, _, _) = track(CompensationConfig::None, false);
    // measured: none 2.84e-4 rad RMS, static 8.4e-5, LuGre 8.02e-5, friction-free plant
    // 8.23e-5 (the lag of a 2 Hz position loop on this reference): ratios 3.54 (LuGre) and 3.36
    // (static), bounds 3.0 each; peak 8.37e-4 against 1.15e-4 / 1.16e-4 (7.2x), bound 6x
    assert!(
        rms_none > 3.0 * rms_lugre,
        "none {rms_none:e}, lugre {rms_lugre:e}"
    );
    assert!(
        rms_none > 3.0 * rms_static,
        "none {rms_none:e}, static {rms_static:e}"
    );
    assert!(
        rms_lugre <= rms_static,
        "lugre {rms_lugre:e}, static {rms_static:e}"
    );
    assert!(
        max_none > 6.0 * max_lugre.max(max_static),
        "{max_none:e} {max_lugre:e} {max_static:e}"
    );
    assert!(
        rms_lugre < 1.05 * rms_free,
        "lugre {rms_lugre:e} vs friction-free {rms_free:e}"
    );
    // the observer's torque tracks the plant's true friction: mean |F - F̂| measured 0.0041 N m,
    // 1.4 % of Fc
    assert!(
        f_err < 0.02 * f64::from(p.curve.coulomb),
        "mean |F - F̂| = {f_err}"
    );
}

/// The price of a wrong model: on a friction-free plant the observer (k = 10) still injects
/// about Fc at every reversal, and with loops this soft the error grows like the uncompensated
/// friction error (measured 2.56e-4 rad RMS against 8.23e-5 uncompensated: 3.1x). Recorded as
/// a characterisation so that a change in either direction is seen.
#[test]
fn compensation_on_a_friction_free_plant_injects_its_model() {
    let (rms_free, _, _) = track(CompensationConfig::None, false);
    let (rms_lugre, _, f_hat) = track(CompensationConfig::lugre(truth(), 10.0), false);
    let ratio = rms_lugre / rms_free;
    assert!(
        ratio > 2.5 && ratio < 3.7,
        "free {rms_free:e}, lugre on free plant {rms_lugre:e}"
    );
    assert!((f_hat - 0.31).abs() < 0.03, "mean injected torque {f_hat}");
}
