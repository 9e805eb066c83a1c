//! Encoder decoding and the tracking PLL against analytic results.

use firmware_core::ErrorKind;
use firmware_core::estimate::{Encoder, EncoderConfig, PllConfig, TrackingPll};
use proptest::prelude::*;
use std::f64::consts::TAU;

/// Position step into the PLL: the continuous equivalent s^2 + 2ω s + ω^2 has the velocity
/// response v(t) = A ω^2 t exp(-ω t) to a step of size A (peak A ω / e at t = 1/ω), and the
/// position error e(t) = A (1 + ω t) exp(-ω t). The discrete PLL at ω h = 0.05 matches to O(ω h).
#[test]
fn pll_step_response_is_critically_damped_at_its_bandwidth() {
    let (w, h, a) = (500.0f32, 1e-4f32, 2.0f32);
    let mut pll = TrackingPll::new(&PllConfig {
        bandwidth: w,
        sample_time: h,
    })
    .unwrap();
    pll.update(0.0);
    let mut worst = 0.0f64;
    for k in 1..400 {
        let v = pll.update(a);
        let t = f64::from(k) * f64::from(h);
        let wt = f64::from(w) * t;
        let v_exact = f64::from(a) * f64::from(w) * f64::from(w) * t * (-wt).exp();
        worst = worst.max((f64::from(v) - v_exact).abs());
    }
    let peak = f64::from(a * w) / std::f64::consts::E; // 368 /s
    // O(ω h) = 5 % of the peak; measured 2.4 % (8.9 of 368 /s): bound 3 %
    assert!(worst < 0.03 * peak, "worst {worst} of peak {peak}");
}

#[test]
fn pll_tracks_a_ramp_without_steady_error() {
    let mut pll = TrackingPll::new(&PllConfig {
        bandwidth: 300.0,
        sample_time: 1e-4,
    })
    .unwrap();
    for k in 0..5000 {
        pll.update(-7.5 * k as f32 * 1e-4);
    }
    assert!((pll.velocity() + 7.5).abs() < 1e-3, "{}", pll.velocity());
    assert!((pll.position() - (-7.5 * 4999.0 * 1e-4)).abs() < 1e-4);
}

/// A motor at constant speed through a 16384-count encoder: the raw difference quantises to
/// 2π/(cpr h) = 7.7 rad/s steps at 20 kHz, the PLL averages to the true speed.
#[test]
fn encoder_velocity_at_constant_speed() {
    let cpr = 16384u32;
    let h = 50e-6f64;
    let enc = Encoder::new(&EncoderConfig {
        counts_per_rev: cpr,
        counter_bits: 16,
        ratio: 1.0,
        bandwidth: 1000.0,
        sample_time: h as f32,
    })
    .unwrap();
    for speed in [-300.0f64, -2.3, 0.7, 55.0, 800.0] {
        let mut enc = enc;
        let mut sum = 0.0;
        let n = 40_000;
        for k in 0..n {
            let theta = speed * k as f64 * h;
            let counts = (theta / TAU * f64::from(cpr)).floor() as i64;
            let est = enc.update(counts as u32);
            // the accumulated count is exact, however often the 16-bit counter wrapped
            assert_eq!(est.counts, counts);
            if k >= n / 2 {
                sum += f64::from(est.velocity);
            }
        }
        let mean = sum / (n / 2) as f64;
        assert!(
            (mean - speed).abs() < 1e-3 * speed.abs().max(1.0),
            "speed {speed}: {mean}"
        );
    }
}

#[test]
fn encoder_config_is_validated() {
    let ok = EncoderConfig {
        counts_per_rev: 4096,
        counter_bits: 16,
        ratio: 100.0,
        bandwidth: 1000.0,
        sample_time: 5e-5,
    };
    assert!(Encoder::new(&ok).is_ok());
    let e = |c: EncoderConfig| {
        let e = Encoder::new(&c).unwrap_err();
        (e.kind, e.field)
    };
    assert_eq!(
        e(EncoderConfig {
            counts_per_rev: 0,
            ..ok
        }),
        (ErrorKind::NonPositive, "counts_per_rev")
    );
    assert_eq!(
        e(EncoderConfig {
            counter_bits: 0,
            ..ok
        }),
        (ErrorKind::OutOfRange, "counter_bits")
    );
    assert_eq!(
        e(EncoderConfig {
            counter_bits: 33,
            ..ok
        }),
        (ErrorKind::OutOfRange, "counter_bits")
    );
    assert_eq!(
        e(EncoderConfig { ratio: -1.0, ..ok }),
        (ErrorKind::NonPositive, "ratio")
    );
    assert_eq!(
        e(EncoderConfig {
            bandwidth: 2e4,
            ..ok
        }),
        (ErrorKind::OutOfRange, "bandwidth")
    );
    assert_eq!(
        e(EncoderConfig {
            sample_time: f32::NAN,
            ..ok
        }),
        (ErrorKind::NonFinite, "sample_time")
    );
}

proptest! {
    /// Any sequence of moves smaller than half the counter range per sample, on any counter
    /// width: the accumulated count equals the true count.
    #[test]
    fn encoder_count_is_wrap_safe(bits in 1u32..=32, start in any::<i64>(),
                                  moves in prop::collection::vec(any::<i64>(), 1..300)) {
        let half = 1i64 << (bits - 1);
        let mut enc = Encoder::new(&EncoderConfig {
            counts_per_rev: 1000, counter_bits: bits, ratio: 1.0, bandwidth: 100.0, sample_time: 1e-3,
        }).unwrap();
        let mut truth = start;
        enc.update(truth as u32);
        for m in moves {
            let step = m.rem_euclid(2 * half - 1) - (half - 1); // |step| < half
            truth = truth.wrapping_add(step);
            let est = enc.update(truth as u32);
            prop_assert_eq!(est.counts, truth.wrapping_sub(start));
            prop_assert!(est.velocity.is_finite() && est.position_estimate.is_finite());
        }
    }

    /// NaN and infinities never reach the PLL state.
    #[test]
    fn pll_ignores_non_finite_input(xs in prop::collection::vec(prop_oneof![
        -1e3f32..1e3, Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)], 1..100)) {
        let mut pll = TrackingPll::new(&PllConfig { bandwidth: 100.0, sample_time: 1e-3 }).unwrap();
        for x in xs {
            pll.update(x);
            prop_assert!(pll.position().is_finite() && pll.velocity().is_finite());
        }
    }
}
