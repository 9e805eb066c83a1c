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

/// Square root (`micromath` feature: micromath's approximation, else libm).
#[inline]
pub fn sqrt(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        micromath::F32Ext::sqrt(x)
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::sqrtf(x)
    }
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
