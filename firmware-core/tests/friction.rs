//! LuGre model and observer against the closed-form solution and the steady-state formula.

use firmware_core::ErrorKind;
use firmware_core::friction::adaptation::{LevelAdaptation, LevelAdaptationConfig};
use firmware_core::friction::lugre::{Lugre, LugreParams, LugreState, Scheme};
use firmware_core::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
use firmware_core::friction::{StaticFriction, Stribeck};
use proptest::prelude::*;

const CLASSIC: LugreParams = LugreParams::CLASSIC_1995;

/// Relative accuracy of one ZOH step: f32 with libm is good to a few ulp (1e-6 leaves margin);
/// micromath's `exp` is an approximation (about 1e-3 relative), which enters through g(v) and
/// `exp(-a h)` and is amplified where z_{k+1} passes near zero (measured 5e-3 at a h = 0.6,
/// z0 = -z_ss/2): 1e-2. The bounds on z hold either way (see the proptest).
#[cfg(not(feature = "micromath"))]
const ZOH_TOLERANCE: f64 = 1e-6;
#[cfg(feature = "micromath")]
const ZOH_TOLERANCE: f64 = 1e-2;

fn velocities() -> Vec<f32> {
    let mags = [1e-4f32, 3e-4, 1e-3, 2e-3, 5e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0];
    mags.iter().flat_map(|&m| [m, -m]).collect()
}

/// f64 Stribeck curve from the same (f32) parameters: the independent reference.
fn g64(p: &LugreParams, v: f64) -> f64 {
    let c = &p.curve;
    let (fc, fs, vs, al) = (
        f64::from(c.coulomb),
        f64::from(c.stiction),
        f64::from(c.stribeck_velocity),
        f64::from(c.alpha),
    );
    fc + (fs - fc) * (-(v / vs).abs().powf(al)).exp()
}

#[test]
fn steady_state_force_matches_the_formula() {
    for params in [
        CLASSIC,
        LugreParams::PAPER_JOINT,
        LugreParams::stiff_joint(1.0),
    ] {
        for scheme in [Scheme::Zoh, Scheme::BackwardEuler] {
            for v in velocities() {
                // both schemes are stable at any step: take h ~ 1/a (the paper set at 1e-4 rad/s
                // has a = 1.5e-4 /s, i.e. hours to settle) and 200 steps, from rest
                let a = params.sigma0 * v.abs() / params.curve.g(v);
                let h = (1.0 / a).max(1e-3);
                let m = Lugre::new(&params, h, scheme).unwrap();
                let mut s = LugreState::default();
                let steps = 200;
                let mut f = 0.0;
                for _ in 0..steps {
                    f = m.step(&mut s, v).force;
                }
                let v64 = f64::from(v);
                let expected = g64(&params, v64) * v64.signum() + f64::from(params.sigma2) * v64;
                let rel = (f64::from(f) - expected).abs() / expected.abs();
                assert!(
                    rel < 1e-4,
                    "{scheme:?} sigma0={} v={v}: {f} vs {expected} (rel {rel:e})",
                    params.sigma0
                );
                assert!((f - m.steady_state_force(v)).abs() <= 1e-4 * expected.abs() as f32);
            }
        }
    }
}

/// One ZOH step against `z1 = z_ss + (z0 - z_ss) exp(-a h)` computed in f64, for a h from 1e-8
/// to 1e3 (velocities from 1e-11 to 10 m/s at h = 1 ms with the classic set).
#[test]
fn zoh_step_matches_the_closed_form_from_tiny_to_huge_a_h() {
    let h = 1e-3f32;
    let m = Lugre::new(&CLASSIC, h, Scheme::Zoh).unwrap();
    let mut checked = 0;
    for exp10 in -8..=3 {
        for mant in [1.0f64, 2.5, 6.0] {
            let ah = mant * 10f64.powi(exp10);
            if ah > 1e3 {
                continue;
            }
            // solve a h = sigma0 |v| h / g(v) for v (g varies with v: fixed-point iteration)
            let mut v = ah * 1.5 / (1e5 * f64::from(h));
            for _ in 0..50 {
                v = ah * g64(&CLASSIC, v) / (1e5 * f64::from(h));
            }
            for sign in [1.0f64, -1.0] {
                let v32 = (sign * v) as f32;
                let v64 = f64::from(v32);
                let g = g64(&CLASSIC, v64);
                let a = 1e5 * v64.abs() / g;
                let z_ss = v64.signum() * g / 1e5;
                for z0 in [0.0f64, -0.5 * z_ss, 1.2e-5 * sign] {
                    let mut s = LugreState { z: z0 as f32 };
                    let z1 = f64::from(m.step(&mut s, v32).z);
                    let exact = z_ss + (f64::from(z0 as f32) - z_ss) * (-a * f64::from(h)).exp();
                    let rel = (z1 - exact).abs() / exact.abs();
                    assert!(
                        rel < ZOH_TOLERANCE,
                        "a h = {ah:e}, z0 = {z0:e}: {z1:e} vs {exact:e} (rel {rel:e})"
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked >= 60);
}

/// Classic set, h = 1 ms, sliding at 0.1 m/s: a h = 10. Explicit Euler multiplies the deviation
/// from z_ss by (1 - a h) = -9 per step and diverges; the ZOH update lands on z_ss.
#[test]
fn explicit_euler_diverges_where_zoh_stays_bounded() {
    let (h, v) = (1e-3f64, 0.1f64);
    let g = g64(&CLASSIC, v);
    let a = 1e5 * v / g;
    let mut z_euler = 0.0f64;
    for _ in 0..20 {
        z_euler += h * (v - a * z_euler);
    }
    let z_max = f64::from(CLASSIC.max_deflection());
    assert!(z_euler.abs() > 1e10 * z_max, "explicit Euler: {z_euler:e}");
    let m = Lugre::new(&CLASSIC, h as f32, Scheme::Zoh).unwrap();
    let mut s = LugreState::default();
    for _ in 0..20 {
        let out = m.step(&mut s, v as f32);
        assert!(f64::from(out.z).abs() <= z_max);
    }
    assert!((f64::from(s.z) - g / 1e5).abs() < 1e-6 * g / 1e5);
}

#[test]
fn passivity_is_reported_not_enforced() {
    assert!((CLASSIC.passivity_margin() - (0.4 - 316.227_77 * 0.5)).abs() < 1e-3);
    assert!(!CLASSIC.is_passive());
    assert!(Lugre::new(&CLASSIC, 1e-3, Scheme::Zoh).is_ok());
    assert!(LugreParams::PAPER_JOINT.is_passive());
    // stiff joint with J = 1: sigma1 = 2 sqrt(1e4) - 0.3
    assert!((LugreParams::stiff_joint(1.0).sigma1 - 199.7).abs() < 1e-3);
}

#[test]
fn velocity_dependent_damping_rolls_off() {
    let p = LugreParams {
        damping_velocity: Some(0.01),
        ..CLASSIC
    };
    let m = Lugre::new(&p, 1e-4, Scheme::Zoh).unwrap();
    let m0 = Lugre::new(&CLASSIC, 1e-4, Scheme::Zoh).unwrap();
    // at v = vd the damping term is scaled by e^-1
    let (mut s, mut s0) = (LugreState::default(), LugreState::default());
    let a = m.step(&mut s, 0.01);
    let b = m0.step(&mut s0, 0.01);
    assert_eq!(a.z, b.z);
    let damping = (b.force - a.force) / b.zdot;
    assert!((damping - CLASSIC.sigma1 * (1.0 - (-1.0f32).exp())).abs() < 1e-2 * CLASSIC.sigma1);
}

/// The exact step of `dz/dt = u - a z` over `h` with `u`, `a` held, in f64:
/// `z_ss + (z0 - z_ss) e^{-a h}` with `z_ss = u / a`, or `z0 + h u` at `a = 0`.
fn zoh64(z0: f64, u: f64, a: f64, h: f64) -> f64 {
    if a == 0.0 {
        z0 + h * u
    } else {
        u / a + (z0 - u / a) * (-a * h).exp()
    }
}

/// With k = 0 the observer is the LuGre model: checked against the model's solution computed
/// here in f64 (the closed-form ZOH step with `a = sigma0 |v| / g(v)` and
/// `F = sigma0 z + sigma1 (v - a z) + sigma2 v`), along a slow sine through zero (0.02 m/s
/// amplitude, so a h runs from 0 through the Stribeck region up to 2 at 1 ms).
///
/// Tolerance: the ZOH step contracts errors (`e^{-a h} <= 1`), so the f32 state stays within a
/// few rounding steps of the f64 one instead of accumulating: measured 2.7e-12 m on z
/// (1.8e-7 of z_max = 1.5e-5 m) and 3.2e-7 N on F (2.1e-7 of Fs). Bound: `ZOH_TOLERANCE`
/// relative to z_max and to Fs (1e-6 with libm, 1e-2 with micromath's exp).
#[test]
fn observer_without_gain_follows_the_model_solution() {
    let h = 1e-3f32;
    let obs = LugreObserver::new(
        &ObserverConfig {
            params: CLASSIC,
            gain: 0.0,
            scheme: Scheme::Zoh,
        },
        h,
    )
    .unwrap();
    let (s0, s1, s2) = (
        f64::from(CLASSIC.sigma0),
        f64::from(CLASSIC.sigma1),
        f64::from(CLASSIC.sigma2),
    );
    let z_max = f64::from(CLASSIC.max_deflection());
    let fs = f64::from(CLASSIC.curve.stiction);
    let mut o = ObserverState::default();
    let mut z = 0.0f64;
    let (mut worst_z, mut worst_f) = (0.0f64, 0.0f64);
    for k in 0..3000 {
        let v32 = 0.02 * (k as f32 * 0.01).sin();
        let v = f64::from(v32);
        let a = s0 * v.abs() / g64(&CLASSIC, v);
        z = zoh64(z, v, a, f64::from(h));
        let f = s0 * z + s1 * (v - a * z) + s2 * v;
        let out = obs.update(&mut o, v32, 0.0);
        worst_z = worst_z.max((f64::from(out.z) - z).abs());
        worst_f = worst_f.max((f64::from(out.force) - f).abs());
    }
    println!("worst |dz| = {worst_z:e} m, |dF| = {worst_f:e} N");
    assert!(worst_z < ZOH_TOLERANCE * z_max, "z off by {worst_z:e}");
    assert!(worst_f < ZOH_TOLERANCE * fs, "F off by {worst_f:e}");
}

/// With k > 0 the error enters as the ZOH input `u = v - k e` while the rate `a` stays that of
/// the measured `v`. One step by hand: classic set, h = 1 ms, v = 5 mm/s (|v/vs| = 5, so
/// g = Fc + 0.5 e^-25 = 1 N to f32 precision and a = 1e5 · 5e-3 / 1 = 500 /s, a h = 0.5),
/// k = 20 /s, e = 1e-4 m: u = 5e-3 - 2e-3 = 3e-3 m/s, z_ss(u) = u / a = 6e-6 m, and from
/// z0 = 1e-6 m: `z1 = 6e-6 - 5e-6 e^-0.5 = 2.967347e-6 m`,
/// `F = 1e5 z1 + 316.23 (3e-3 - 500 z1) + 0.4 · 5e-3 = 0.2967347 + 0.4795046 + 0.002 = 0.7782393 N`.
/// (Without the correction, z1 = 1e-5 - 9e-6 e^-0.5 = 4.541224e-6 m: the two differ by
/// 1.6e-6 m, half of z1, against the 1e-5 relative tolerance.) Tolerance 1e-5 relative with libm: a handful of
/// f32 roundings in `exp` and the sums, with F a difference of terms of 0.3 and 0.5 N.
#[test]
fn observer_gain_enters_the_state_update_as_minus_k_e() {
    let obs = LugreObserver::new(
        &ObserverConfig {
            params: CLASSIC,
            gain: 20.0,
            scheme: Scheme::Zoh,
        },
        1e-3,
    )
    .unwrap();
    let mut o = ObserverState { zhat: 1e-6 };
    let out = obs.update(&mut o, 5e-3, 1e-4);
    let z1 = 6e-6 - 5e-6 * (-0.5f64).exp();
    assert!((z1 - 2.967_347e-6).abs() < 1e-12);
    let f = 1e5 * z1 + 316.227_77 * (3e-3 - 500.0 * z1) + 0.4 * 5e-3;
    assert!((f - 0.778_239_3).abs() < 1e-6);
    let tol = ZOH_TOLERANCE.max(1e-5);
    assert!(
        (f64::from(out.z) - z1).abs() < tol * z1,
        "z1 = {:e}, expected {z1:e}",
        out.z
    );
    assert!(
        (f64::from(o.zhat) - z1).abs() < tol * z1,
        "state {:e}",
        o.zhat
    );
    assert!(
        (f64::from(out.force) - f).abs() < tol * f,
        "F = {}, expected {f}",
        out.force
    );
    // dz/dt reported at the new state, u - a z1
    let zdot = 3e-3 - 500.0 * z1;
    assert!((f64::from(out.zdot) - zdot).abs() < tol * zdot.abs());

    // at rest (a = 0) with a constant error the estimate integrates -k e exactly:
    // 100 steps of h k |e| = 1e-3 · 2 · 1e-5 = 2e-8 m make 2e-6 m
    let obs = LugreObserver::new(
        &ObserverConfig {
            params: CLASSIC,
            gain: 2.0,
            scheme: Scheme::Zoh,
        },
        1e-3,
    )
    .unwrap();
    let mut o = ObserverState::default();
    for _ in 0..100 {
        obs.update(&mut o, 0.0, -1e-5);
    }
    // f32 sum of 100 equal increments: relative rounding below 100 · 6e-8
    assert!((f64::from(o.zhat) - 2e-6).abs() < 1e-5 * 2e-6, "{}", o.zhat);
    // a persistent error drives the estimate to the physical bound Fs/sigma0 and no further
    for _ in 0..1_000_000 {
        obs.update(&mut o, 0.0, -1.0);
    }
    assert_eq!(o.zhat, CLASSIC.max_deflection());
    // and the opposite error brings it back off at once, by h k e = 1e-3 · 2 · 1e-3 = 2e-6 m
    // (no memory of the million steps spent pushing against the bound)
    obs.update(&mut o, 0.0, 1e-3);
    let back = f64::from(CLASSIC.max_deflection()) - 2e-6;
    assert!((f64::from(o.zhat) - back).abs() < 1e-11, "{:e}", o.zhat);
}

#[test]
fn every_friction_field_is_validated() {
    let e = |p: LugreParams| {
        let e = Lugre::new(&p, 1e-3, Scheme::Zoh).unwrap_err();
        (e.kind, e.field)
    };
    let c = CLASSIC.curve;
    assert_eq!(
        e(LugreParams {
            sigma0: 0.0,
            ..CLASSIC
        }),
        (ErrorKind::NonPositive, "sigma0")
    );
    assert_eq!(
        e(LugreParams {
            sigma1: -1.0,
            ..CLASSIC
        }),
        (ErrorKind::Negative, "sigma1")
    );
    assert_eq!(
        e(LugreParams {
            sigma2: f32::NAN,
            ..CLASSIC
        }),
        (ErrorKind::NonFinite, "sigma2")
    );
    assert_eq!(
        e(LugreParams {
            curve: Stribeck { coulomb: 0.0, ..c },
            ..CLASSIC
        }),
        (ErrorKind::NonPositive, "coulomb")
    );
    assert_eq!(
        e(LugreParams {
            curve: Stribeck { stiction: 0.5, ..c },
            ..CLASSIC
        }),
        (ErrorKind::OutOfRange, "stiction")
    );
    assert_eq!(
        e(LugreParams {
            curve: Stribeck {
                stribeck_velocity: 0.0,
                ..c
            },
            ..CLASSIC
        }),
        (ErrorKind::NonPositive, "stribeck_velocity")
    );
    assert_eq!(
        e(LugreParams {
            curve: Stribeck { alpha: -2.0, ..c },
            ..CLASSIC
        }),
        (ErrorKind::NonPositive, "alpha")
    );
    assert_eq!(
        e(LugreParams {
            damping_velocity: Some(0.0),
            ..CLASSIC
        }),
        (ErrorKind::NonPositive, "damping_velocity")
    );
    assert_eq!(
        Lugre::new(&CLASSIC, 0.0, Scheme::Zoh).unwrap_err().field,
        "sample_time"
    );
    let s = StaticFriction::CoulombViscous {
        coulomb: 1.0,
        viscous: 0.1,
        band: 0.0,
    };
    assert_eq!(s.validate().unwrap_err().field, "band");
    let obs = ObserverConfig {
        params: CLASSIC,
        gain: -1.0,
        scheme: Scheme::Zoh,
    };
    assert_eq!(LugreObserver::new(&obs, 1e-3).unwrap_err().field, "gain");
}

#[test]
fn static_models_approach_the_steady_state_curve_outside_the_band() {
    let s = StaticFriction::Stribeck {
        curve: CLASSIC.curve,
        viscous: 0.4,
        band: 1e-5,
    };
    // against the f64 curve (not the model's own steady_state, which shares g with the static
    // model): outside the band tanh(v/band) >= tanh(10) = 1 - 4e-9, so the difference is f32
    // rounding of a force below 2 N (2e-7); bound 1e-5. micromath's exp (about 1e-3 relative)
    // enters through Fs - Fc = 0.5 N: bound 1e-3 there
    let tol = if cfg!(feature = "micromath") {
        1e-3
    } else {
        1e-5
    };
    for v in velocities() {
        let v64 = f64::from(v);
        let expected = g64(&CLASSIC, v64) * v64.signum() + 0.4 * v64;
        assert!(
            (f64::from(s.force(v)) - expected).abs() < tol,
            "v={v}: {} vs {expected}",
            s.force(v)
        );
    }
    // smooth through zero: no jump bigger than Fs over one band
    assert!(s.force(1e-6).abs() < 0.2 && s.force(0.0) == 0.0);
}

proptest! {
    /// Any velocity sequence, any scheme, any step: |z| <= Fs/sigma0, and each step stays within
    /// max(|z_k|, g(v)/sigma0) (up to rounding).
    #[test]
    fn bristle_state_stays_bounded(vs in prop::collection::vec(prop_oneof![-10.0f32..10.0, -1e-3f32..1e-3,
                                        Just(f32::NAN), Just(f32::INFINITY), Just(1e30f32)], 1..200),
                                   h in prop_oneof![1e-6f32..1e-4, 1e-4f32..1e-1],
                                   set in 0usize..3, be in any::<bool>()) {
        let params = [CLASSIC, LugreParams::PAPER_JOINT, LugreParams::stiff_joint(0.4)][set];
        let scheme = if be { Scheme::BackwardEuler } else { Scheme::Zoh };
        let m = Lugre::new(&params, h, scheme).unwrap();
        let mut s = LugreState::default();
        let z_max = params.max_deflection();
        for v in vs {
            let z0 = s.z;
            let out = m.step(&mut s, v);
            prop_assert!(out.force.is_finite() && out.z.is_finite());
            prop_assert!(out.z.abs() <= z_max);
            let vv = if v.is_finite() { v } else { 0.0 };
            let bound = z0.abs().max(params.curve.g(vv) / params.sigma0);
            prop_assert!(out.z.abs() <= bound * (1.0 + 1e-6), "{} > {}", out.z, bound);
        }
    }
}

fn adaptation(gain: f32, lambda: f32, max: f32, initial: f32, h: f32) -> LevelAdaptation {
    LevelAdaptation::new(
        &LevelAdaptationConfig {
            gain,
            lambda,
            max,
            initial,
        },
        h,
    )
    .unwrap()
}

/// `dθ/dt = -γ (ė + λ e) F̂` by forward Euler, three steps written out by hand (γ = 100,
/// λ = 10, h = 1 ms, so γ h = 0.1):
///
/// | step | F̂ (N m) | e (rad) | ė (rad/s) | s = ė + λ e | Δθ = -γ h s F̂ | θ      |
/// |------|---------|---------|-----------|-------------|---------------|--------|
/// | 0    |         |         |           |             |               | 1      |
/// | 1    | 2       | 1e-3    | 0         | 0.01        | -0.002        | 0.998  |
/// | 2    | -1      | 2e-3    | 0.05      | 0.07        | +0.007        | 1.005  |
/// | 3    | 0.5     | -1e-3   | -0.02     | -0.03       | +0.0015       | 1.0065 |
///
/// Step 1: the joint runs ahead (e > 0) while the model pushes forward: too much compensation,
/// the level drops. Steps 2 and 3: the model pushes back while the joint is ahead, or forward
/// while it lags: too little, the level rises. The output is the updated level times F̂
/// (2 · 0.998, -1.005, 0.5 · 1.0065). Tolerance 1e-6: f32 rounding of sums near 1 (6e-8 each).
#[test]
fn level_adaptation_follows_the_gradient_law_step_by_step() {
    let a = adaptation(100.0, 10.0, 2.0, 1.0, 1e-3);
    let mut theta = a.initial();
    assert_eq!(theta, 1.0);
    for (f, e, ed, theta_hand, out_hand) in [
        (2.0f32, 1e-3f32, 0.0f32, 0.998f32, 1.996f32),
        (-1.0, 2e-3, 0.05, 1.005, -1.005),
        (0.5, -1e-3, -0.02, 1.0065, 0.503_25),
    ] {
        let out = a.update(&mut theta, f, e, ed);
        assert!(
            (theta - theta_hand).abs() < 1e-6,
            "theta {theta} vs {theta_hand}"
        );
        assert!((out - out_hand).abs() < 1e-6, "out {out} vs {out_hand}");
    }
    // no error, or no model force: the level holds exactly
    for (f, e, ed) in [(3.0, 0.0, 0.0), (0.0, 0.2, -0.5)] {
        let before = theta;
        a.update(&mut theta, f, e, ed);
        assert_eq!(theta, before);
    }
    // with lambda = 0 only the velocity error counts: s = ė = 0.1, Δθ = -0.1 · 0.1 · 2 = -0.02
    let a0 = adaptation(100.0, 0.0, 2.0, 1.0, 1e-3);
    let mut theta = a0.initial();
    a0.update(&mut theta, 2.0, 5.0, 0.1);
    assert!((theta - 0.98).abs() < 1e-6, "{theta}");
}

/// The projection onto [0, θ_max]: driven against a bound the level stops exactly on it, stays
/// there however long the push lasts, and comes off by exactly one Euler step as soon as the
/// push reverses (no windup: the steps spent against the bound are not remembered).
/// γ h = 1e4 · 2e-4 = 2, λ = 0, ė = ±0.01, F̂ = ∓1: |Δθ| = 2 · 0.01 · 1 = 0.02 per step.
#[test]
fn level_adaptation_stops_at_its_bounds_and_comes_straight_back() {
    let a = adaptation(1e4, 0.0, 2.0, 1.95, 2e-4);
    let mut theta = a.initial();
    // upwards: s F̂ = 0.01 · (-1) < 0 raises theta: 1.95 -> 1.97 -> 1.99 -> 2 (not 2.01) -> 2 ...
    for expected in [1.97f32, 1.99, 2.0, 2.0, 2.0] {
        a.update(&mut theta, -1.0, 0.0, 0.01);
        assert!((theta - expected).abs() < 1e-6, "{theta} vs {expected}");
    }
    assert_eq!(theta, 2.0);
    for _ in 0..10_000 {
        a.update(&mut theta, -1.0, 0.0, 0.01);
    }
    assert_eq!(theta, 2.0);
    // reversed: one step off the bound, 2 - 0.02 = 1.98
    a.update(&mut theta, -1.0, 0.0, -0.01);
    assert!((theta - 1.98).abs() < 1e-6, "{theta}");
    // the same at 0, from 0.03: -> 0.01 -> 0 (not -0.01) -> 0, then back up to 0.02
    let a = adaptation(1e4, 0.0, 2.0, 0.03, 2e-4);
    let mut theta = a.initial();
    for expected in [0.01f32, 0.0, 0.0] {
        let out = a.update(&mut theta, 1.0, 0.0, 0.01);
        assert!((theta - expected).abs() < 1e-6, "{theta} vs {expected}");
        assert!((out - expected).abs() < 1e-6, "output {out}");
    }
    assert_eq!(theta, 0.0);
    a.update(&mut theta, 1.0, 0.0, -0.01);
    assert!((theta - 0.02).abs() < 1e-6, "{theta}");
    // an update that is not finite (overflowing or NaN input) leaves the level where it was
    for (f, e, ed) in [
        (f32::INFINITY, 0.0, 0.0),
        (f32::NAN, 0.0, 0.01),
        (1.0, f32::NAN, 0.0),
        (1e30, 0.0, 1e30),
    ] {
        a.update(&mut theta, f, e, ed);
        assert!((theta - 0.02).abs() < 1e-6, "{f} {e} {ed}: {theta}");
    }
}

/// The adaptation's configuration errors name the field.
#[test]
fn level_adaptation_rejects_bad_configuration() {
    let ok = LevelAdaptationConfig {
        gain: 1e4,
        lambda: 30.0,
        max: 2.0,
        initial: 1.0,
    };
    let err = |c: LevelAdaptationConfig| LevelAdaptation::new(&c, 1e-3).unwrap_err();
    assert_eq!(err(LevelAdaptationConfig { gain: 0.0, ..ok }).field, "gain");
    assert_eq!(
        err(LevelAdaptationConfig { lambda: -1.0, ..ok }).field,
        "lambda"
    );
    assert_eq!(
        err(LevelAdaptationConfig {
            max: f32::NAN,
            ..ok
        })
        .field,
        "max"
    );
    assert_eq!(
        err(LevelAdaptationConfig { initial: 3.0, ..ok }).field,
        "initial"
    );
    assert_eq!(LevelAdaptation::new(&ok, 0.0).unwrap_err().field, "step");
}
