//! The discrete PID against analytic and independently computed results.

use firmware_core::ErrorKind;
use firmware_core::pid::{AntiWindup, Gains, PidCoefficients, PidConfig, PidState};
use proptest::prelude::*;

fn pid(gains: Gains, limits: (f32, f32), h: f32) -> PidCoefficients {
    PidCoefficients::new(&PidConfig::new(gains, limits), h).unwrap()
}

/// PI with Ti = τ on the first-order plant K/(τ s + 1) (pole-zero cancellation): the loop gain
/// is K kp/(τ s), so the closed loop is first order with time constant τ/(K kp). The plant is
/// discretised exactly (ZOH); the discrete loop differs from the continuous one by O(h/Tcl).
#[test]
fn pi_on_a_first_order_plant_matches_the_analytic_closed_loop() {
    let (k, tau, h) = (2.0f64, 0.05f64, 1e-4f32);
    let kp = 2.5f32; // Tcl = τ/(K kp) = 10 ms
    let tcl = tau / (k * f64::from(kp));
    let c = pid(
        Gains::Ideal {
            kp,
            ti: Some(tau as f32),
            td: 0.0,
        },
        (-100.0, 100.0),
        h,
    );
    let mut s = PidState::new();
    let a = (-f64::from(h) / tau).exp();
    let mut y = 0.0f64;
    let mut worst = 0.0f64;
    for n in 0..2000 {
        let t = f64::from(n) * f64::from(h);
        // the controller output is applied over [t, t + h]: compare y(t) with the delayed lag
        let u = c.update(&mut s, 1.0, y as f32, 0.0);
        let expected = 1.0 - (-(t - f64::from(h)).max(0.0) / tcl).exp();
        worst = worst.max((y - expected).abs());
        y = a * y + (1.0 - a) * k * f64::from(u);
    }
    // O(h / Tcl) = 1 %: the measured deviation is 0.5 %
    assert!(worst < 0.01, "worst {worst}");
    // f32 controller: the integral sums 2000 increments, ~1e-5 of rounding
    assert!((y - 1.0).abs() < 2e-5, "final {y}");
}

/// Derivative on the measurement through Tf = Td/N, backward Euler: for a measured ramp
/// y = -s t the derivative term is D_k = kd s (1 - a^k), a = Tf/(Tf + h), the discrete image of
/// kd s (1 - exp(-t/Tf)). No setpoint kick: r steps at the same time and D ignores it.
#[test]
fn derivative_filter_on_a_ramp() {
    let (kp, td, n, h) = (2.0f32, 0.01f32, 8.0f32, 1e-4f32);
    let cfg = PidConfig {
        derivative_filter: n,
        ..PidConfig::new(Gains::Ideal { kp, ti: None, td }, (-1e3, 1e3))
    };
    let c = PidCoefficients::new(&cfg, h).unwrap();
    let mut st = PidState::new();
    let (kd, tf, slope) = (kp * td, td / n, 3.0f32);
    let a = f64::from(tf / (tf + h));
    for k in 0..200u32 {
        let y = -slope * k as f32 * h;
        let u = c.update(&mut st, 1.0, y, 0.0);
        let d_exact = f64::from(kd * slope) * (1.0 - a.powi(k as i32));
        assert!((f64::from(st.derivative()) - d_exact).abs() < 1e-4, "k={k}");
        // u = kp (r - y) + D: the setpoint step at k = 0 gave no derivative kick
        assert!((u - (kp * (1.0 - y) + st.derivative())).abs() < 1e-4);
        let t = f64::from(k) * f64::from(h);
        let d_cont = f64::from(kd * slope) * (1.0 - (-t / f64::from(tf)).exp());
        // backward Euler lags the continuous filter by at most ~h/Tf of the final value
        assert!((f64::from(st.derivative()) - d_cont).abs() < 0.1 * f64::from(kd * slope));
    }
}

/// PI on an integrator plant with a saturating actuator, setpoint step that saturates for a
/// long time. Without anti-windup the integrator winds up and the output overshoots far and
/// recovers late; back-calculation and clamping both recover within a few Ti.
#[test]
fn windup_recovery_with_and_without_anti_windup() {
    let h = 1e-3f32;
    let run = |aw: AntiWindup| {
        let cfg = PidConfig {
            anti_windup: aw,
            integrator_limits: (-100.0, 100.0),
            ..PidConfig::new(
                Gains::Ideal {
                    kp: 2.0,
                    ti: Some(1.0),
                    td: 0.0,
                },
                (-0.5, 0.5),
            )
        };
        let c = PidCoefficients::new(&cfg, h).unwrap();
        let mut s = PidState::new();
        let mut y = 0.0f32;
        let mut peak = 0.0f32;
        let mut settle = 0.0f32;
        for k in 0..40_000 {
            let u = c.update(&mut s, 1.0, y, 0.0);
            y += h * u; // dy/dt = u
            peak = peak.max(y);
            if (y - 1.0).abs() > 0.02 {
                settle = k as f32 * h;
            }
        }
        (peak - 1.0, settle)
    };
    let (os_none, t_none) = run(AntiWindup::None);
    let (os_bc, t_bc) = run(AntiWindup::BackCalculation { tracking_time: 1.0 });
    let (os_cl, t_cl) = run(AntiWindup::Clamping);
    // The unsaturated loop is s^2 + 2 s + 2 with a zero at -1 (21 % overshoot). Saturated at
    // 0.5 the rise takes ~2 s, over which the unprotected integrator gathers ~1 extra unit:
    // measured 57.4 % overshoot and 6.99 s to settle, against 13.9 % / 4.53 s
    // (back-calculation) and 5.2 % / 4.28 s (clamping).
    // Bounds about 20 % from the measured 57.4 %, 13.9 % and 5.2 %.
    assert!(os_none > 0.5, "no anti-windup overshoot {os_none}");
    assert!(os_bc < 0.17 && os_cl < 0.065, "bc {os_bc} cl {os_cl}");
    assert!(
        t_bc < 0.7 * t_none && t_cl < 0.7 * t_none,
        "settle none {t_none} bc {t_bc} cl {t_cl}"
    );
}

#[test]
fn integrator_limits_clamp_the_integral() {
    let cfg = PidConfig {
        integrator_limits: (-0.2, 0.3),
        anti_windup: AntiWindup::None,
        ..PidConfig::new(
            Gains::Parallel {
                kp: 0.0,
                ki: 100.0,
                kd: 0.0,
            },
            (-10.0, 10.0),
        )
    };
    let c = PidCoefficients::new(&cfg, 1e-3).unwrap();
    let mut s = PidState::new();
    for _ in 0..100 {
        c.update(&mut s, 1.0, 0.0, 0.0);
    }
    assert_eq!(s.integral(), 0.3);
    for _ in 0..100 {
        c.update(&mut s, -1.0, 0.0, 0.0);
    }
    assert_eq!(s.integral(), -0.2);
}

#[test]
fn setpoint_weight_and_feedforward() {
    let cfg = PidConfig {
        setpoint_weight: 0.25,
        ..PidConfig::new(
            Gains::Parallel {
                kp: 4.0,
                ki: 0.0,
                kd: 0.0,
            },
            (-10.0, 10.0),
        )
    };
    let c = PidCoefficients::new(&cfg, 1e-3).unwrap();
    let mut s = PidState::new();
    // P = kp (b r - y) = 4 (0.25 · 2 - 0.5) = 0, plus ff 1.5
    assert!((c.update(&mut s, 2.0, 0.5, 1.5) - 1.5).abs() < 1e-6);
    // output limits apply to the sum
    assert_eq!(c.update(&mut s, 2.0, -5.0, 1.5), 10.0);
}

/// Both gain forms against the discrete law worked by hand. Ideal kp = 2, Ti = 0.5 s,
/// Td = 0.1 s is parallel kp = 2, ki = kp/Ti = 4 /s, kd = kp Td = 0.2 s; with N = 10 and
/// h = 10 ms: Tf = Td/N = 0.01 s, ad = Tf/(Tf + h) = 0.5, bd = kd/(Tf + h) = 10, ki h = 0.04.
/// Setpoint r = 1 (b = 1), no feedforward, limits far away, measurements y = 0, 0.1, 0.3, 0.4,
/// 0.4 (the first update primes the derivative, so D_0 = 0):
///
/// | k | y   | P = kp (r - y) | D = ad D' - bd Δy        | I (before) | u = P + I + D |
/// |---|-----|----------------|--------------------------|------------|---------------|
/// | 0 | 0   | 2.0            | 0                        | 0          | 2.0           |
/// | 1 | 0.1 | 1.8            | 0 - 10 · 0.1 = -1.0      | 0.04       | 0.84          |
/// | 2 | 0.3 | 1.4            | -0.5 - 10 · 0.2 = -2.5   | 0.076      | -1.024        |
/// | 3 | 0.4 | 1.2            | -1.25 - 10 · 0.1 = -2.25 | 0.104      | -0.946        |
/// | 4 | 0.4 | 1.2            | -1.125 - 0 = -1.125      | 0.128      | 0.203         |
///
/// (I gains ki h e = 0.04 (1 - y) after each update.) Tolerance 1e-5: f32 rounding of terms of
/// a few units (about 1e-6 after five steps); an error in any one coefficient (ad, bd, ki h or
/// the Ti/Td conversion) moves some output by at least 0.01.
#[test]
fn ideal_and_parallel_forms_give_the_hand_computed_outputs() {
    let ys = [0.0f32, 0.1, 0.3, 0.4, 0.4];
    let u_hand = [2.0f32, 0.84, -1.024, -0.946, 0.203];
    let d_hand = [0.0f32, -1.0, -2.5, -2.25, -1.125];
    let i_after = [0.04f32, 0.076, 0.104, 0.128, 0.152];
    for gains in [
        Gains::Ideal {
            kp: 2.0,
            ti: Some(0.5),
            td: 0.1,
        },
        Gains::Parallel {
            kp: 2.0,
            ki: 4.0,
            kd: 0.2,
        },
    ] {
        let cfg = PidConfig {
            derivative_filter: 10.0,
            ..PidConfig::new(gains, (-50.0, 50.0))
        };
        let c = PidCoefficients::new(&cfg, 0.01).unwrap();
        let mut s = PidState::new();
        for k in 0..ys.len() {
            let u = c.update(&mut s, 1.0, ys[k], 0.0);
            assert!(
                (u - u_hand[k]).abs() < 1e-5,
                "{gains:?} k={k}: u {u} vs {}",
                u_hand[k]
            );
            assert!(
                (s.derivative() - d_hand[k]).abs() < 1e-5,
                "{gains:?} k={k}: D {} vs {}",
                s.derivative(),
                d_hand[k]
            );
            assert!(
                (s.integral() - i_after[k]).abs() < 1e-5,
                "{gains:?} k={k}: I {} vs {}",
                s.integral(),
                i_after[k]
            );
        }
    }
}

#[test]
fn runtime_limits_intersect_the_configured_ones() {
    let c = pid(
        Gains::Parallel {
            kp: 100.0,
            ki: 0.0,
            kd: 0.0,
        },
        (-10.0, 10.0),
        1e-3,
    );
    let mut s = PidState::new();
    assert_eq!(c.update_limited(&mut s, 1.0, 0.0, 0.0, (-3.0, 3.0)), 3.0);
    assert_eq!(c.update_limited(&mut s, 1.0, 0.0, 0.0, (-30.0, 30.0)), 10.0);
}

#[test]
fn every_field_is_validated() {
    let ok = PidConfig::new(
        Gains::Ideal {
            kp: 1.0,
            ti: Some(0.1),
            td: 0.01,
        },
        (-1.0, 1.0),
    );
    let h = 1e-3;
    assert!(PidCoefficients::new(&ok, h).is_ok());
    let err = |cfg: PidConfig, h: f32| PidCoefficients::new(&cfg, h).unwrap_err();
    let e = err(ok, 0.0);
    assert_eq!((e.kind, e.field), (ErrorKind::NonPositive, "sample_time"));
    assert_eq!(err(ok, f32::NAN).kind, ErrorKind::NonFinite);
    let g = |gains| PidConfig { gains, ..ok };
    let cases: [(PidConfig, ErrorKind, &str); 14] = [
        (
            g(Gains::Ideal {
                kp: -1.0,
                ti: Some(0.1),
                td: 0.0,
            }),
            ErrorKind::Negative,
            "kp",
        ),
        (
            g(Gains::Ideal {
                kp: f32::NAN,
                ti: Some(0.1),
                td: 0.0,
            }),
            ErrorKind::NonFinite,
            "kp",
        ),
        (
            g(Gains::Ideal {
                kp: 1.0,
                ti: Some(0.0),
                td: 0.0,
            }),
            ErrorKind::NonPositive,
            "ti",
        ),
        (
            g(Gains::Ideal {
                kp: 1.0,
                ti: Some(f32::NAN),
                td: 0.0,
            }),
            ErrorKind::NonFinite,
            "ti",
        ),
        (
            g(Gains::Ideal {
                kp: 1.0,
                ti: Some(0.1),
                td: -0.1,
            }),
            ErrorKind::Negative,
            "td",
        ),
        (
            g(Gains::Parallel {
                kp: 1.0,
                ki: -1.0,
                kd: 0.0,
            }),
            ErrorKind::Negative,
            "ki",
        ),
        (
            g(Gains::Parallel {
                kp: 1.0,
                ki: 0.0,
                kd: f32::INFINITY,
            }),
            ErrorKind::NonFinite,
            "kd",
        ),
        (
            g(Gains::Parallel {
                kp: 0.0,
                ki: 0.0,
                kd: 1.0,
            }),
            ErrorKind::OutOfRange,
            "kd",
        ),
        (
            PidConfig {
                derivative_filter: 0.5,
                ..ok
            },
            ErrorKind::OutOfRange,
            "derivative_filter",
        ),
        (
            PidConfig {
                setpoint_weight: -0.1,
                ..ok
            },
            ErrorKind::OutOfRange,
            "setpoint_weight",
        ),
        (
            PidConfig {
                output_limits: (1.0, -1.0),
                ..ok
            },
            ErrorKind::InvertedRange,
            "output_limits",
        ),
        (
            PidConfig {
                integrator_limits: (0.5, 1.0),
                ..ok
            },
            ErrorKind::OutOfRange,
            "integrator_limits",
        ),
        (
            PidConfig {
                anti_windup: AntiWindup::BackCalculation {
                    tracking_time: 1e-4,
                },
                ..ok
            },
            ErrorKind::OutOfRange,
            "tracking_time",
        ),
        (
            PidConfig {
                anti_windup: AntiWindup::BackCalculation {
                    tracking_time: -1.0,
                },
                ..ok
            },
            ErrorKind::NonPositive,
            "tracking_time",
        ),
    ];
    for (cfg, kind, field) in cases {
        let e = err(cfg, h);
        assert_eq!((e.kind, e.field), (kind, field), "{cfg:?}");
    }
}

proptest! {
    /// Preload makes the next output equal the requested one whenever the integrator can hold
    /// the difference (the bumpless-transfer property).
    #[test]
    fn preload_is_bumpless(r in -5.0f32..5.0, y in -5.0f32..5.0, ff in -2.0f32..2.0, u in -9.0f32..9.0,
                           kp in 0.0f32..5.0, ki in 0.1f32..50.0, kd in 0.0f32..0.5) {
        let kp = if kd > 0.0 { kp.max(0.1) } else { kp };
        let c = pid(Gains::Parallel { kp, ki, kd }, (-10.0, 10.0), 1e-3);
        let mut s = PidState::new();
        c.update(&mut s, 0.3, -0.7, 0.0);
        c.preload(&mut s, r, y, ff, u);
        let i_needed = u - kp * (r - y) - ff;
        prop_assume!(i_needed.abs() <= 10.0);
        prop_assert!((c.update(&mut s, r, y, ff) - u).abs() < 1e-4);
    }

    /// No input sequence takes the output outside its limits or the integrator outside its own.
    #[test]
    fn output_and_integrator_stay_in_limits(seq in prop::collection::vec((-1e30f32..1e30, -1e30f32..1e30), 1..50),
                                            aw in 0u8..3) {
        let anti_windup = match aw { 0 => AntiWindup::None, 1 => AntiWindup::Clamping,
            _ => AntiWindup::BackCalculation { tracking_time: 0.01 } };
        let cfg = PidConfig { anti_windup, integrator_limits: (-1.0, 2.0),
            ..PidConfig::new(Gains::Ideal { kp: 2.0, ti: Some(0.05), td: 0.01 }, (-3.0, 4.0)) };
        let c = PidCoefficients::new(&cfg, 1e-3).unwrap();
        let mut s = PidState::new();
        // Finite inputs cannot make a NaN: |r|, |y| <= 1e30 give |e| <= 2e30, |P| <= 4e30,
        // |D| <= bd |Δy| / (1 - ad) = 10 · 2e30 / 0.5 = 4e31 (kd = 0.02, Tf = 1e-3 s), and the
        // integrator increments ki h e and (h/Tt)(u - v) stay below 1e32: all far from f32::MAX,
        // so v is finite and the clamps apply.
        for (r, y) in seq {
            let u = c.update(&mut s, r, y, 0.0);
            prop_assert!((-3.0..=4.0).contains(&u), "u = {}", u);
            prop_assert!((-1.0..=2.0).contains(&s.integral()), "I = {}", s.integral());
        }
    }
}

/// A NaN measurement is passed through, not hidden behind a limit (`math::clamp` keeps NaN so
/// that the caller can detect it; the cascade's fault monitor rejects non-finite measurements
/// before its loops run): the output of that update is NaN, and so is every later one, since
/// the derivative and the integrator hold it, until `reset`.
#[test]
fn a_nan_measurement_gives_a_nan_output_until_reset() {
    let c = pid(
        Gains::Ideal {
            kp: 2.0,
            ti: Some(0.05),
            td: 0.01,
        },
        (-3.0, 4.0),
        1e-3,
    );
    let mut s = PidState::new();
    for _ in 0..5 {
        assert!(c.update(&mut s, 0.5, 0.1, 0.0).is_finite());
    }
    assert!(c.update(&mut s, 0.5, f32::NAN, 0.0).is_nan());
    assert!(c.update(&mut s, 0.5, 0.1, 0.0).is_nan());
    assert!(s.integral().is_nan() && s.derivative().is_nan());
    s.reset();
    // after reset: u = kp (r - y) = 2 · 0.4 = 0.8 (no derivative kick on the first update)
    assert!((c.update(&mut s, 0.5, 0.1, 0.0) - 0.8).abs() < 1e-6);
}
