//! Scalar math for the hot path: panic-free clamping and the libm / micromath facade.
//!
//! `f32::clamp` asserts `min <= max` and so carries a panic path; [`clamp`] does not. It lets a
//! NaN through unchanged, so that a caller can detect it instead of applying a silent limit.

/// `x` limited to `[lo, hi]`; NaN stays NaN. With `lo > hi` the result is `hi` or `lo`, never a
/// panic (validated configurations guarantee `lo <= hi`).
///
/// ```
/// use firmware_core::math::clamp;
/// assert_eq!(clamp(3.0, -1.0, 1.0), 1.0);
/// assert_eq!(clamp(-3.0, -1.0, 1.0), -1.0);
/// assert_eq!(clamp(0.25, -1.0, 1.0), 0.25);
/// assert!(clamp(f32::NAN, -1.0, 1.0).is_nan());
/// ```
#[inline]
pub fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    if x > hi {
        hi
    } else if x < lo {
        lo
    } else {
        x
    }
}

/// `|x|`.
#[inline]
pub fn abs(x: f32) -> f32 {
    f32::from_bits(x.to_bits() & 0x7fff_ffff)
}

/// Square root (libm, with or without `micromath`: configuration-time only, where accuracy
/// matters more than speed).
#[inline]
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// `e^x` (`micromath` feature: micromath's approximation, else libm).
#[inline]
pub fn exp(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        micromath::F32Ext::exp(x)
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::expf(x)
    }
}

/// `e^x - 1`, accurate for small `|x|` (libm's `expm1f`; with `micromath`, a degree-6 Taylor
/// polynomial below `|x| = 0.1`, truncation under 2e-9 relative, and `exp(x) - 1` above).
///
/// ```
/// use firmware_core::math::expm1;
/// assert!((expm1(1e-7) - 1e-7).abs() < 1e-13);
/// assert!((expm1(1.0) - 1.718_281_8).abs() < 1e-5);
/// ```
#[inline]
pub fn expm1(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        if abs(x) < 0.1 {
            // x + x^2/2 + x^3/6 + x^4/24 + x^5/120 + x^6/720, Horner
            x * (1.0
                + x * (0.5
                    + x * (1.0 / 6.0 + x * (1.0 / 24.0 + x * (1.0 / 120.0 + x * (1.0 / 720.0))))))
        } else {
            exp(x) - 1.0
        }
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::expm1f(x)
    }
}

/// `x^p` for `x >= 0` (libm's `powf`; with `micromath`, its approximation).
#[inline]
pub fn powf(x: f32, p: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        micromath::F32Ext::powf(x, p)
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::powf(x, p)
    }
}

/// Hyperbolic tangent (libm's `tanhf`; with `micromath`, `1 - 2/(e^{2x} + 1)`).
#[inline]
pub fn tanh(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        let x = clamp(x, -20.0, 20.0);
        1.0 - 2.0 / (exp(2.0 * x) + 1.0)
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::tanhf(x)
    }
}

/// Sign: `1.0` for `x > 0`, `-1.0` for `x < 0`, `0.0` at zero (and NaN).
#[inline]
pub fn signum0(x: f32) -> f32 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}
