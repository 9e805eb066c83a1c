//! The filters against their analytic responses, evaluated here independently of
//! [`Biquad::magnitude`], and in the time domain through [`Biquad::update`].

use super::*;
use crate::error::ErrorKind;
use proptest::prelude::*;
use std::f64::consts::PI;

/// Velocity-loop sample time of the default cascade (5 kHz), s.
const H: f32 = 200e-6;

/// `|H(e^{jωT})|` in dB from the coefficients, by complex arithmetic on `z^-1 = e^{-jωT}`.
fn gain_db(f: &Biquad, hz: f64, h: f64) -> f64 {
    let (b, a) = f.coefficients();
    let w = 2.0 * PI * hz * h;
    // powers of z^-1 as (re, im)
    let z = |k: f64| ((k * w).cos(), -(k * w).sin());
    let poly = |c: [f64; 3]| {
        let (mut re, mut im) = (0.0, 0.0);
        for (k, ck) in c.iter().enumerate() {
            let (zr, zi) = z(k as f64);
            re += ck * zr;
            im += ck * zi;
        }
        re * re + im * im
    };
    let num = poly(b.map(f64::from));
    let den = poly([1.0, f64::from(a[0]), f64::from(a[1])]);
    10.0 * (num / den).log10()
}

/// The frequency in `(lo, hi)` where `gain_db` crosses `level`, by bisection (the gain is
/// monotonic there).
fn crossing(f: &Biquad, level: f64, mut lo: f64, mut hi: f64) -> f64 {
    let side = |x: f64| gain_db(f, x, f64::from(H)) > level;
    let lo_side = side(lo);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if side(mid) == lo_side {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

fn notch(frequency: f32, width: f32, depth: f32) -> Biquad {
    Biquad::new(
        &FilterConfig::Notch {
            frequency,
            width,
            depth,
        },
        H,
    )
    .unwrap()
}

#[test]
fn notch_depth_dc_and_width() {
    // gearbox-resonance notches: low, middle and near Nyquist (2.5 kHz), shallow and deep
    for &(f0, width, depth) in &[
        (80.0, 30.0, 10.0),
        (250.0, 100.0, 20.0),
        (400.0, 200.0, 30.0),
        (1800.0, 400.0, 40.0),
        (1000.0, 50.0, 6.0),
    ] {
        let n = notch(f0, width, depth);
        let centre = gain_db(&n, f64::from(f0), f64::from(H));
        assert!(
            (centre + f64::from(depth)).abs() < 0.1,
            "{f0} Hz: centre {centre:.3} dB, depth {depth}"
        );
        assert!(
            gain_db(&n, 0.0, f64::from(H)).abs() < 1e-4,
            "DC gain of {f0} Hz"
        );
        // the -3 dB points found on the response, f1 below and f2 above the centre
        let level = -10.0 * 2f64.log10();
        let f1 = crossing(&n, level, 0.0, f64::from(f0));
        let f2 = crossing(&n, level, f64::from(f0), 2500.0);
        let w = f2 - f1;
        assert!(
            (w - f64::from(width)).abs() < 0.01 * f64::from(width),
            "{f0} Hz: -3 dB points {f1:.2} and {f2:.2} Hz, {w:.2} Hz apart instead of {width}"
        );
    }
}

#[test]
fn notch_in_the_time_domain() {
    // a sine at the centre through update(): amplitude g = 10^(-20/20) = 0.1 after the
    // transient; one at 20 Hz passes (|H| within 0.5 % of 1 for a 100 Hz wide notch at 250 Hz)
    let n = notch(250.0, 100.0, 20.0);
    for &(f, expected, tol) in &[(250.0, 0.1, 0.002), (20.0, 1.0, 0.005)] {
        let mut s = BiquadState::default();
        let mut peak: f32 = 0.0;
        for k in 0..50_000 {
            let t = k as f64 * f64::from(H);
            let y = n.update(&mut s, (2.0 * PI * f * t).sin() as f32);
            if k > 40_000 {
                peak = peak.max(y.abs());
            }
        }
        assert!(
            (f64::from(peak) - expected).abs() < tol,
            "{f} Hz: amplitude {peak}, expected {expected}"
        );
    }
}

#[test]
fn butterworth_low_pass_matches_its_analytic_response() {
    // bilinear Butterworth: |H|² = 1 / (1 + (t/t0)^4), t = tan(π f T) (prewarped); -3.01 dB
    // at the corner
    let f0 = 400.0;
    let lp = Biquad::new(
        &FilterConfig::LowPass {
            frequency: f0,
            q: std::f32::consts::FRAC_1_SQRT_2,
        },
        H,
    )
    .unwrap();
    let t0 = (PI * f64::from(f0) * f64::from(H)).tan();
    for &f in &[0.0, 50.0, 200.0, 400.0, 800.0, 1600.0, 2400.0] {
        let t = (PI * f * f64::from(H)).tan();
        let expected = -10.0 * (1.0 + (t / t0).powi(4)).log10();
        let got = gain_db(&lp, f, f64::from(H));
        assert!(
            (got - expected).abs() < 0.01,
            "{f} Hz: {got:.4} dB, expected {expected:.4}"
        );
    }
    let corner = gain_db(&lp, f64::from(f0), f64::from(H));
    assert!((corner + 3.0103).abs() < 0.01, "corner {corner} dB");
    // another Q: |H(f0)| = Q exactly
    let peaky = Biquad::new(
        &FilterConfig::LowPass {
            frequency: f0,
            q: 2.0,
        },
        H,
    )
    .unwrap();
    let at = gain_db(&peaky, f64::from(f0), f64::from(H));
    assert!((at - 20.0 * 2f64.log10()).abs() < 0.01, "Q = 2: {at} dB");
}

#[test]
fn settle_holds_a_constant_and_identity_passes() {
    let n = notch(250.0, 100.0, 20.0);
    let mut s = BiquadState::new();
    n.settle(&mut s, -3.5);
    for _ in 0..100 {
        assert!((n.update(&mut s, -3.5) + 3.5).abs() < 1e-4);
    }
    let mut s = BiquadState::new();
    assert_eq!(Biquad::IDENTITY.update(&mut s, 7.25), 7.25);
}

#[test]
fn a_non_finite_input_resets_instead_of_poisoning() {
    let n = notch(250.0, 100.0, 20.0);
    let (mut s, mut fresh) = (BiquadState::new(), BiquadState::new());
    for k in 0..100 {
        n.update(&mut s, (k as f32 * 0.1).sin());
    }
    assert!(n.update(&mut s, f32::NAN).is_nan());
    assert_eq!(s, BiquadState::new());
    assert!(n.update(&mut s, f32::INFINITY).is_infinite());
    for k in 0..100 {
        let x = (k as f32 * 0.3).cos();
        assert_eq!(n.update(&mut s, x), n.update(&mut fresh, x));
    }
    n.settle(&mut s, f32::NAN);
    assert_eq!(s, BiquadState::new());
}

#[test]
fn invalid_configurations_name_their_field() {
    let err = |cfg: FilterConfig, h: f32| Biquad::new(&cfg, h).expect_err(&std::format!("{cfg:?}"));
    let nf = |frequency, width, depth| FilterConfig::Notch {
        frequency,
        width,
        depth,
    };
    assert_eq!(err(nf(2500.0, 10.0, 20.0), H).field, "frequency"); // at Nyquist
    assert_eq!(err(nf(-1.0, 10.0, 20.0), H).kind, ErrorKind::NonPositive);
    assert_eq!(err(nf(250.0, 0.0, 20.0), H).field, "width");
    assert_eq!(err(nf(2000.0, 2500.0, 20.0), H).field, "width"); // wider than Nyquist
    assert_eq!(err(nf(250.0, 100.0, 3.0), H).field, "depth"); // no -3 dB points
    assert_eq!(
        err(nf(250.0, 100.0, f32::NAN), H).kind,
        ErrorKind::NonFinite
    );
    assert_eq!(err(nf(250.0, 100.0, 20.0), 0.0).field, "sample_time");
    let lp = |frequency, q| FilterConfig::LowPass { frequency, q };
    assert_eq!(err(lp(100.0, 0.0), H).field, "q");
    assert_eq!(err(lp(f32::INFINITY, 0.7), H).field, "frequency");
}

/// `tan(π f T)`'s inverse: the frequency, Hz, at which the prewarped `t` is reached.
fn frequency_of(t: f64, h: f64) -> f64 {
    t.atan() / (PI * h)
}

/// A Butterworth low-pass's `1 + a1 + a2 = 4 t0² / (1 + t0/Q + t0²)` reaches the margin at
/// `t0 = 5.0177e-3` (Q = 1/√2): 7.99 Hz at 5 kHz. 2 % above it the design is accepted and
/// its f32 DC gain is 1 within 0.12 % (module doc); 2 % below it is refused naming the
/// corner, and so is the 0.1 Hz low-pass that f32 rounds to an integrator.
#[test]
fn a_low_corner_is_refused_where_f32_loses_the_dc_gain() {
    let q = std::f64::consts::FRAC_1_SQRT_2;
    let m = STABILITY_MARGIN;
    // 4 t² = m (1 + t/q + t²), solved for t
    let (a, b, c) = (4.0 - m, -m / q, -m);
    let t = (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
    let fb = frequency_of(t, f64::from(H));
    assert!((fb - 7.99).abs() < 0.01, "boundary {fb} Hz");
    let lp = |f: f64| FilterConfig::LowPass {
        frequency: f as f32,
        q: q as f32,
    };
    let above = Biquad::new(&lp(1.02 * fb), H).unwrap();
    assert!(
        (above.dc_gain() - 1.0).abs() < 1.2e-3,
        "DC gain {}",
        above.dc_gain()
    );
    for f in [0.98 * fb, 0.1] {
        let e = Biquad::new(&lp(f), H).unwrap_err();
        assert_eq!(
            (e.field, e.kind),
            ("frequency", ErrorKind::OutOfRange),
            "{f} Hz"
        );
    }
}

/// Near Nyquist the poles' distance from `z = -1` is `4 / a0 ≈ 4 / t0²`: the margin holds
/// up to `t0 = 200`, `f = fs (1/2 - 1/(200 π))` = 2492.04 Hz at 5 kHz, for a low-pass or a
/// notch alike.
#[test]
fn a_centre_near_nyquist_is_refused_at_the_margin() {
    let fb = frequency_of(2.0 / STABILITY_MARGIN.sqrt(), f64::from(H));
    assert!((fb - 2492.04).abs() < 0.05, "boundary {fb} Hz");
    let lp = |f: f64| FilterConfig::LowPass {
        frequency: f as f32,
        q: 0.707,
    };
    assert!(Biquad::new(&lp(fb - 2.0), H).is_ok());
    assert_eq!(
        Biquad::new(&lp(fb + 2.0), H).unwrap_err().field,
        "frequency"
    );
    let nf = |f: f64| FilterConfig::Notch {
        frequency: f as f32,
        width: 20.0,
        depth: 20.0,
    };
    assert!(Biquad::new(&nf(fb - 2.0), H).is_ok());
    assert_eq!(
        Biquad::new(&nf(fb + 2.0), H).unwrap_err().field,
        "frequency"
    );
}

/// A notch's pole radius: `1 - a2 ≈ 2π W T / √(1 - 2 g²)`, so the narrowest notch the
/// margin admits is `W = 1e-4 √(1 - 2 g²) / (2π T)`, 0.0788 Hz for 20 dB at 5 kHz: 5 %
/// wider is accepted, 5 % narrower refused naming the width (at 250 Hz and at 1 kHz).
#[test]
fn a_narrow_notch_is_refused_at_the_margin() {
    let g: f64 = 0.1;
    let wb = STABILITY_MARGIN * (1.0 - 2.0 * g * g).sqrt() / (2.0 * PI * f64::from(H));
    assert!((wb - 0.0788).abs() < 1e-4, "boundary {wb} Hz");
    for f0 in [250.0, 1000.0] {
        let nf = |w: f64| FilterConfig::Notch {
            frequency: f0,
            width: w as f32,
            depth: 20.0,
        };
        assert!(Biquad::new(&nf(1.05 * wb), H).is_ok(), "{f0} Hz");
        let e = Biquad::new(&nf(0.95 * wb), H).unwrap_err();
        assert_eq!(
            (e.field, e.kind),
            ("width", ErrorKind::OutOfRange),
            "{f0} Hz"
        );
    }
}

/// The quality factor's range is `[MIN_Q, MAX_Q]` = `[0.1, 50]`, both ends included.
#[test]
fn q_is_bounded_at_both_ends() {
    let lp = |q| FilterConfig::LowPass {
        frequency: 500.0,
        q,
    };
    assert!(Biquad::new(&lp(MIN_Q), H).is_ok());
    assert!(Biquad::new(&lp(MAX_Q), H).is_ok());
    assert_eq!(Biquad::new(&lp(0.099), H).unwrap_err().field, "q");
    assert_eq!(Biquad::new(&lp(50.01), H).unwrap_err().field, "q");
}

proptest! {
    /// No configuration makes the design panic; a valid filter stays finite and bounded on
    /// any bounded input, and a non-finite one leaves it at rest.
    #[test]
    fn no_input_panics_or_runs_away(
        f0 in -100.0f32..3000.0,
        width in -10.0f32..3000.0,
        depth in -10.0f32..150.0,
        q in -1.0f32..60.0,
        low_pass in any::<bool>(),
        xs in proptest::collection::vec(prop_oneof![
            8 => -1e3f32..1e3,
            1 => Just(f32::NAN),
            1 => Just(f32::INFINITY),
        ], 1..300),
    ) {
        let cfg = if low_pass {
            FilterConfig::LowPass { frequency: f0, q }
        } else {
            FilterConfig::Notch { frequency: f0, width, depth }
        };
        if let Ok(f) = Biquad::new(&cfg, H) {
            let mut s = BiquadState::new();
            for &x in &xs {
                let y = f.update(&mut s, x);
                if x.is_finite() {
                    // stable poles: the impulse response's l1 norm bounds the gain; 1e3 is
                    // far above any design here (Q <= 50)
                    prop_assert!(y.is_finite() && y.abs() < 1e3 * 1e3);
                } else {
                    prop_assert_eq!(s, BiquadState::new());
                }
            }
        }
    }
}
