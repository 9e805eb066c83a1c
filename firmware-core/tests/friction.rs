//! LuGre model and observer against the closed-form solution and the steady-state formula.

use firmware_core::ErrorKind;
use firmware_core::friction::lugre::{Lugre, LugreParams, LugreState, Scheme};
use firmware_core::friction::observer::{
    LevelAdaptation, LevelAdaptationConfig, LugreObserver, ObserverConfig, ObserverState,
};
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

#[test]
fn observer_without_gain_is_the_model_and_with_gain_corrects_the_error() {
    let h = 1e-3;
    let m = Lugre::new(&CLASSIC, h, Scheme::Zoh).unwrap();
    let obs = LugreObserver::new(
        &ObserverConfig {
            params: CLASSIC,
            gain: 0.0,
            scheme: Scheme::Zoh,
        },
        h,
    )
    .unwrap();
    let (mut s, mut o) = (LugreState::default(), ObserverState::default());
    for k in 0..3000 {
        let v = 0.02 * (k as f32 * 0.01).sin();
        let a = m.step(&mut s, v);
        let b = obs.update(&mut o, v, 0.0);
        assert_eq!((a.force, a.z), (b.force, b.z));
    }
    // at rest with a constant error the estimate integrates -k e (zhat grows against e)
    let obs = LugreObserver::new(
        &ObserverConfig {
            params: CLASSIC,
            gain: 2.0,
            scheme: Scheme::Zoh,
        },
        h,
    )
    .unwrap();
    let mut o = ObserverState::default();
    for _ in 0..100 {
        obs.update(&mut o, 0.0, -1e-5);
    }
    assert!(
        (o.zhat - 100.0 * 1e-3 * 2.0 * 1e-5).abs() < 1e-9,
        "{}",
        o.zhat
    );
    // and never leaves the physical range
    for _ in 0..1_000_000 {
        obs.update(&mut o, 0.0, -1.0);
    }
    assert_eq!(o.zhat, CLASSIC.max_deflection());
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
    let m = Lugre::new(&CLASSIC, 1e-3, Scheme::Zoh).unwrap();
    for v in velocities() {
        assert!((s.force(v) - m.steady_state_force(v)).abs() < 1e-5, "v={v}");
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

fn any_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        -1e3f32..1e3,
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(1e30f32),
        Just(-1e30f32),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    /// The adapted level never leaves [0, max], whatever the inputs, and the output is the
    /// level times the model force.
    #[test]
    fn level_adaptation_stays_in_its_range(
        gain in 1e-3f32..1e6,
        lambda in 0.0f32..100.0,
        max in 0.1f32..5.0,
        steps in proptest::collection::vec((any_f32(), any_f32(), any_f32()), 1..200),
    ) {
        let a = LevelAdaptation::new(
            &LevelAdaptationConfig { gain, lambda, max, initial: max / 2.0 }, 2e-4,
        ).unwrap();
        let mut theta = a.initial();
        for (f, e, ed) in steps {
            let out = a.update(&mut theta, f, e, ed);
            prop_assert!((0.0..=max).contains(&theta), "theta {}", theta);
            if f.is_finite() {
                prop_assert!(out == theta * f);
            }
        }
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
