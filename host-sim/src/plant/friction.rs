//! Joint friction as the plant's truth model: the continuous LuGre ODE in `f64`, independent
//! of firmware-core's discrete update. This is the one home of its equations, which both the
//! arm plant ([`super::ArmPlant`], both joints at once) and the single-joint [`LugreOde`] use.
//!
//! ```text
//! dz/dt = v - a(v) z,            a(v) = sigma0 |v| / g(v),   g(v) = Fc + (Fs - Fc) e^-|v/vs|^alpha
//! F     = sigma0 z + sigma1(v) dz/dt + sigma2 v,             sigma1(v) = sigma1 e^-(v/vd)^2
//! ```
//!
//! `LugreModel` holds one joint's constants and evaluates `a(v)` and `sigma1(v)` in `f64`.
//! The rest is plain arithmetic, written once over `Lane` (`LugreTerms`, `far_rate`,
//! `stribeck_square`): the plant evaluates it for both joints in one `wide::f64x2` with the
//! very operations the scalar model performs, so the two agree bit for bit.
//!
//! [`LugreOde::advance`] integrates `z` over an interval with `v` held (the single-joint loop
//! samples the velocity once per control tick) in enough RK4 substeps that `a dt <= 0.5`
//! (RK4's stability limit on the real axis is 2.78), and returns the mean force over the
//! interval.

use std::ops::{Add, Mul, Sub};

use firmware_core::friction::lugre::LugreParams;
use wide::f64x2;

/// `e^-x` for `x` beyond this is neglected: `e^-40 = 4e-18` is below f64 resolution relative
/// to Fc (in `g(v)`) and makes `sigma1(v)` ~1e-15 N m s/rad.
pub(crate) const NEGLIGIBLE_EXPONENT: f64 = 40.0;

/// A number the LuGre arithmetic runs on: `f64` for one joint, `f64x2` for both joints side
/// by side.
pub(crate) trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self>
{
    /// `|x|`, lane by lane.
    fn abs(self) -> Self;
}

impl Lane for f64 {
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
}

impl Lane for f64x2 {
    #[inline(always)]
    fn abs(self) -> Self {
        f64x2::abs(self)
    }
}

/// `|v/vs|^2` from `1/vs`: the Stribeck exponent `|v/vs|^alpha` for `alpha = 2`.
#[inline(always)]
pub(crate) fn stribeck_square<T: Lane>(v: T, inv_vs: T) -> T {
    let r = (v * inv_vs).abs();
    r * r
}

/// The bristle rate outside the Stribeck region, `a = sigma0 |v| / Fc`, from `sigma0 / Fc`.
#[inline(always)]
pub(crate) fn far_rate<T: Lane>(v: T, s0_over_fc: T) -> T {
    s0_over_fc * v.abs()
}

/// The LuGre equations at one `(z, v)`, split so that `F = elastic + damping dz/dt` with
/// `elastic = sigma0 z + sigma2 v` free of the bristle rate: a caller's torque can then wait
/// for `dz/dt` through one multiply-subtract only.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LugreTerms<T> {
    /// `dz/dt`, rad/s (m/s).
    pub(crate) zd: T,
    /// `sigma0 z + sigma2 v`, N m (N).
    pub(crate) elastic: T,
    /// `sigma1(v)`, N m s/rad (N s/m).
    pub(crate) damping: T,
}

impl<T: Lane> LugreTerms<T> {
    /// The terms at `(z, v)` with bristle rate `a = a(v)`, `sigma0`, `sigma2` and damping
    /// `sigma1(v)`: `dz/dt = v - a z`.
    #[inline(always)]
    pub(crate) fn at(z: T, v: T, a: T, s0: T, s2: T, damping: T) -> Self {
        Self {
            zd: v - a * z,
            elastic: s0 * z + s2 * v,
            damping,
        }
    }

    /// `F = sigma0 z + sigma1(v) dz/dt + sigma2 v`.
    #[inline(always)]
    pub(crate) fn force(&self) -> T {
        self.elastic + self.damping * self.zd
    }
}

/// The continuous LuGre model of one joint: its constants in `f64`, and the velocity-dependent
/// parts `a(v)` and `sigma1(v)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LugreModel {
    /// sigma0, N m/rad.
    pub(crate) s0: f64,
    /// sigma1 (without roll-off), N m s/rad.
    pub(crate) s1: f64,
    /// sigma2, N m s/rad.
    pub(crate) s2: f64,
    /// Coulomb level Fc, N m.
    pub(crate) fc: f64,
    /// Stiction level Fs, N m.
    pub(crate) fs: f64,
    /// Stribeck exponent.
    pub(crate) alpha: f64,
    /// Damping roll-off velocity vd, rad/s, if any.
    pub(crate) vd: Option<f64>,
    /// `1/vs`, s/rad.
    pub(crate) inv_vs: f64,
    /// `sigma0 / Fc`, 1/rad: the bristle rate per unit speed outside the Stribeck region.
    pub(crate) s0_over_fc: f64,
}

impl LugreModel {
    /// The model for `p`.
    pub(crate) fn new(p: &LugreParams) -> Self {
        let c = p.curve;
        Self {
            s0: f64::from(p.sigma0),
            s1: f64::from(p.sigma1),
            s2: f64::from(p.sigma2),
            fc: f64::from(c.coulomb),
            fs: f64::from(c.stiction),
            alpha: f64::from(c.alpha),
            vd: p.damping_velocity.map(f64::from),
            inv_vs: 1.0 / f64::from(c.stribeck_velocity),
            s0_over_fc: f64::from(p.sigma0) / f64::from(c.coulomb),
        }
    }

    /// Bristle rate `a = sigma0 |v| / g(v)`, 1/s, with `g(v) = Fc + (Fs - Fc) e^-|v/vs|^alpha`.
    /// Beyond `|v/vs|^alpha = 40` the exponential is skipped: `a = sigma0 |v| / Fc`
    /// ([`NEGLIGIBLE_EXPONENT`]).
    pub(crate) fn rate(&self, v: f64) -> f64 {
        let e = if self.alpha == 2.0 {
            stribeck_square(v, self.inv_vs)
        } else {
            (v * self.inv_vs).abs().powf(self.alpha)
        };
        if e > NEGLIGIBLE_EXPONENT {
            far_rate(v, self.s0_over_fc)
        } else {
            self.s0 * v.abs() / (self.fc + (self.fs - self.fc) * (-e).exp())
        }
    }

    /// Damping `sigma1(v) = sigma1 e^-(v/vd)^2`, or the constant `sigma1` without a roll-off;
    /// beyond `(v/vd)^2 = 40` it is 0 ([`NEGLIGIBLE_EXPONENT`]).
    pub(crate) fn damping(&self, v: f64) -> f64 {
        self.vd.map_or(self.s1, |vd| {
            let r2 = (v / vd) * (v / vd);
            if r2 > NEGLIGIBLE_EXPONENT {
                0.0
            } else {
                self.s1 * (-r2).exp()
            }
        })
    }

    /// The terms of the equations at `(z, v)`.
    pub(crate) fn terms(&self, z: f64, v: f64) -> LugreTerms<f64> {
        LugreTerms::at(z, v, self.rate(v), self.s0, self.s2, self.damping(v))
    }
}

/// Continuous LuGre friction state of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LugreOde {
    model: LugreModel,
    /// Bristle deflection.
    pub z: f64,
}

impl LugreOde {
    /// At rest with `z = 0`.
    pub fn new(p: &LugreParams) -> Self {
        Self {
            model: LugreModel::new(p),
            z: 0.0,
        }
    }

    /// `dz/dt` at `(z, v)`.
    pub fn zdot(&self, z: f64, v: f64) -> f64 {
        self.model.terms(z, v).zd
    }

    /// Friction force at `(z, v)`.
    pub fn force(&self, z: f64, v: f64) -> f64 {
        self.model.terms(z, v).force()
    }

    /// Integrate over `h` with velocity `v`; returns the force averaged over the substeps.
    pub fn advance(&mut self, v: f64, h: f64) -> f64 {
        let a = self.model.rate(v);
        let n = ((a * h / 0.5).ceil() as usize).clamp(1, 10_000);
        let dt = h / n as f64;
        let mut mean = 0.0;
        for _ in 0..n {
            let z = self.z;
            let k1 = self.zdot(z, v);
            let k2 = self.zdot(z + 0.5 * dt * k1, v);
            let k3 = self.zdot(z + 0.5 * dt * k2, v);
            let k4 = self.zdot(z + dt * k3, v);
            self.z = z + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            mean += self.force(self.z, v);
        }
        mean / n as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The model against the textbook form of the equations, `g(v)` computed with `powf` and a
    /// division by `vs`, across the Stribeck region and beyond it, with and without roll-off.
    #[test]
    fn model_is_the_textbook_lugre() {
        let mut p = LugreParams::PAPER_JOINT;
        for vd in [None, Some(0.05)] {
            p.damping_velocity = vd;
            let m = LugreModel::new(&p);
            let c = p.curve;
            let (fc, fs, vs) = (
                f64::from(c.coulomb),
                f64::from(c.stiction),
                f64::from(c.stribeck_velocity),
            );
            let (s0, s1, s2) = (
                f64::from(p.sigma0),
                f64::from(p.sigma1),
                f64::from(p.sigma2),
            );
            for v in [-3.0, -0.2, -1e-3, 0.0, 2e-4, 0.01, 0.5, 4.0] {
                for z in [-1e-4, 0.0, 3e-5] {
                    let g = fc + (fs - fc) * (-(v / vs).abs().powf(f64::from(c.alpha))).exp();
                    let zd = v - s0 * v.abs() / g * z;
                    let s1v = vd.map_or(s1, |vd| s1 * (-(v / f64::from(vd)).powi(2)).exp());
                    let f = s0 * z + s1v * zd + s2 * v;
                    let t = m.terms(z, v);
                    assert!((t.zd - zd).abs() <= 1e-12 * (1.0 + zd.abs()), "v {v} z {z}");
                    assert!(
                        (t.force() - f).abs() <= 1e-12 * (1.0 + f.abs()),
                        "v {v} z {z}"
                    );
                }
            }
        }
    }
}
