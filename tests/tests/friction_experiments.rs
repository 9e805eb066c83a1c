//! The 1995 paper's LuGre experiments (host-sim's friction lab: a unit mass with firmware-core's
//! discrete friction at 1 ms) against the published behaviour.

use firmware_core::friction::lugre::{LugreParams, Scheme};
use host_sim::friction_lab::{self as lab, Compensation, Lab};

const CLASSIC: Lab = Lab {
    params: LugreParams::CLASSIC_1995,
    mass: 1.0,
    dt: 1e-3,
    scheme: Scheme::Zoh,
};

/// m = 1 kg on a spring k = 2 N/m pulled at 0.1 m/s: the stick-slip period of a stiff solver is
/// 6.36 s; the ZOH friction at 1 ms must be within 2 % (measured 6.366 s, +0.09 %). The peak
/// spring force is the break-away level, below Fs = 1.5 N plus a little overshoot.
#[test]
fn stick_slip_period_matches_the_stiff_solver() {
    let out = lab::stick_slip(&CLASSIC).unwrap();
    let period = out.figures["period"].as_f64().unwrap();
    assert!((period - 6.36).abs() < 0.02 * 6.36, "period {period}");
    assert!(out.figures["slip_events"].as_u64().unwrap() >= 4);
    let peak = out.figures["peak_spring_force"].as_f64().unwrap();
    let min = out.figures["min_spring_force"].as_f64().unwrap();
    assert!(peak > 1.4 && peak < 1.55, "peak {peak}");
    assert!(min > 0.5 && min < 1.0, "min {min}");
    // backward Euler is first order in the transient but has the same limit cycle
    let be = lab::stick_slip(&Lab {
        scheme: Scheme::BackwardEuler,
        ..CLASSIC
    })
    .unwrap();
    let p_be = be.figures["period"].as_f64().unwrap();
    assert!(
        (p_be - 6.36).abs() < 0.02 * 6.36,
        "backward Euler period {p_be}"
    );
}

/// The break-away force (first maximum of friction under F = R t) falls as the force rate
/// rises: 1.485 N at 0.1 N/s down to 1.006 N at 50 N/s.
#[test]
fn breakaway_force_decreases_with_force_rate() {
    let rates = [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0];
    let forces: Vec<f64> = rates
        .iter()
        .map(|&r| lab::breakaway_force(&CLASSIC, r).unwrap().0)
        .collect();
    for (w, r) in forces.windows(2).zip(rates.windows(2)) {
        assert!(
            w[1] < w[0],
            "break-away {} at {} N/s not below {} at {} N/s",
            w[1],
            r[1],
            w[0],
            r[0]
        );
    }
    // slow loading approaches Fs, fast loading approaches Fc
    assert!(forces[0] > 1.45 && forces[0] <= 1.5, "{forces:?}");
    assert!(forces[8] < 1.1 && forces[8] >= 1.0, "{forces:?}");
}

/// PID (Kp = 3, Ki = 4, Kv = 6) on the unit mass towards x_d = 1: uncompensated, the integral
/// action and stiction make a stick-slip limit cycle (hunting); the LuGre observer
/// compensation removes it.
#[test]
fn hunting_without_compensation_and_convergence_with_the_observer() {
    let none = lab::hunting(&CLASSIC, Compensation::None).unwrap();
    let amp = none.figures["max_error_after_30s"].as_f64().unwrap();
    // measured 0.074 and 7.1e-5: bounds 0.06 and 1e-4
    assert!(amp > 0.06, "uncompensated error after 30 s: {amp}");
    let lugre = lab::hunting(&CLASSIC, Compensation::Lugre).unwrap();
    let err = lugre.figures["max_error_after_10s"].as_f64().unwrap();
    assert!(err < 1e-4, "compensated error after 10 s: {err}");
}

/// Presliding: below Fs the mass moves by micrometres (the bristle scale Fs/sigma0 = 15 µm);
/// reversing the force reverses the displacement (hysteresis), and nothing slides away.
#[test]
fn presliding_displacement_is_on_the_bristle_scale() {
    let out = lab::presliding(&CLASSIC).unwrap();
    let f = |k: &str| out.figures[k].as_f64().unwrap();
    // measured x_max = 45.3 µm (3 bristle scales) and x(40 s) = -10.0 µm: bounds 20 % either
    // side
    assert!(f("x_max") < 54e-6 && f("x_max") > 36e-6, "{}", out.figures);
    assert!(
        f("x_at_40s") < -8e-6 && f("x_at_40s") > -12e-6,
        "{}",
        out.figures
    );
    assert!(f("x_final") > f("x_at_40s"));
}

/// Friction lags velocity: at the same velocity it is higher while accelerating than while
/// decelerating, and the loop widens with frequency.
#[test]
fn frictional_lag_widens_with_frequency() {
    let w1 = lab::lag(&CLASSIC, 1.0).unwrap().figures["loop_width"]
        .as_f64()
        .unwrap();
    let w25 = lab::lag(&CLASSIC, 25.0).unwrap().figures["loop_width"]
        .as_f64()
        .unwrap();
    // measured 9.2e-4 and 0.0298 N (32x): bound 25x
    assert!(
        w25 > 0.0 && w25 > 25.0 * w1.abs(),
        "width at 1 rad/s {w1}, at 25 rad/s {w25}"
    );
}

#[test]
fn simulated_stribeck_curve_matches_the_formula() {
    for params in [LugreParams::CLASSIC_1995, LugreParams::stiff_joint(1.0)] {
        let out = lab::stribeck(&Lab { params, ..CLASSIC }).unwrap();
        let worst = out.figures["max_relative_error"].as_f64().unwrap();
        assert!(worst < 1e-4, "{worst}");
    }
}
