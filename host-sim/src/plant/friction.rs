//! Joint friction as the plant's truth model: the continuous LuGre ODE in `f64`, integrated by
//! the plant's own RK4, independent of firmware-core's discrete update.
//!
//! ```text
//! dz/dt = v - sigma0 |v| / g(v) z,   F = sigma0 z + sigma1(v) dz/dt + sigma2 v
//! ```
//!
//! [`LugreOde::advance`] integrates `z` over an interval with `v` held (the plant samples the
//! velocity once per control tick) in enough RK4 substeps that `a dt <= 0.5` (RK4's stability
//! limit on the real axis is 2.78), and returns the mean force over the interval.

use firmware_core::friction::lugre::LugreParams;

/// Continuous LuGre friction state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LugreOde {
    sigma0: f64,
    sigma1: f64,
    sigma2: f64,
    fc: f64,
    fs: f64,
    vs: f64,
    alpha: f64,
    vd: Option<f64>,
    /// Bristle deflection.
    pub z: f64,
}

impl LugreOde {
    /// At rest with `z = 0`.
    pub fn new(p: &LugreParams) -> Self {
        let c = &p.curve;
        Self {
            sigma0: f64::from(p.sigma0),
            sigma1: f64::from(p.sigma1),
            sigma2: f64::from(p.sigma2),
            fc: f64::from(c.coulomb),
            fs: f64::from(c.stiction),
            vs: f64::from(c.stribeck_velocity),
            alpha: f64::from(c.alpha),
            vd: p.damping_velocity.map(f64::from),
            z: 0.0,
        }
    }

    fn g(&self, v: f64) -> f64 {
        self.fc + (self.fs - self.fc) * (-(v / self.vs).abs().powf(self.alpha)).exp()
    }

    /// `dz/dt` at `(z, v)`.
    pub fn zdot(&self, z: f64, v: f64) -> f64 {
        v - self.sigma0 * v.abs() / self.g(v) * z
    }

    /// Friction force at `(z, v)`.
    pub fn force(&self, z: f64, v: f64) -> f64 {
        let s1 = self
            .vd
            .map_or(self.sigma1, |vd| self.sigma1 * (-(v / vd).powi(2)).exp());
        self.sigma0 * z + s1 * self.zdot(z, v) + self.sigma2 * v
    }

    /// Integrate over `h` with velocity `v`; returns the force averaged over the substeps.
    pub fn advance(&mut self, v: f64, h: f64) -> f64 {
        let a = self.sigma0 * v.abs() / self.g(v);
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
