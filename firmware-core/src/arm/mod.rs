//! The planar two-link arm: dynamics, kinematics and computed-torque control (SPEC section 2,
//! first seed eqs. 2-5, 10-11).
//!
//! Generic over the scalar (`f32` on the MCU, `f64` for the host plant) through nalgebra's
//! [`RealField`]; fixed-size [`Matrix2`] / [`Vector2`] only, no allocation. Convention: DH with
//! `x0` along gravity, so `q = 0` hangs straight down; angles in rad, torques in N m.
//!
//! Both arms share one structure,
//!
//! ```text
//! D(q) = [[p1 + 2 p2 cos q2,  p3 + p2 cos q2],
//!         [p3 + p2 cos q2,    p4           ]]
//! C(q, qd) = [[h qd2,  h (qd1 + qd2)],      h = -p2 sin q2
//!             [-h qd1, 0            ]]
//! g(q) = [g1 sin q1 + g2 sin(q1 + q2),  g2 sin(q1 + q2)]
//! ```
//!
//! where C is built from the Christoffel symbols of D, so `Ddot - 2C` is skew-symmetric for
//! any coefficients. The paper arm has `p = (8.77, 0.51, 0.76, 0.62)`, `g1 = 74.48`,
//! `g2 = 6.174`; a rigid arm from [`PhysicalParams`] has `p3 = p4` (which the paper's numbers do
//! not satisfy). A gearbox adds the reflected rotor inertia `N^2 Jm` to `p1` and `p4`.

pub mod computed_torque;
pub mod kinematics;

use nalgebra::{Matrix2, RealField, Vector2};

/// The arm's scalar: nalgebra's [`RealField`] plus the transcendental functions the arm code
/// uses, routed so that `f32` gives the same bits on every target: [`crate::math`] (pure f32
/// sine/cosine, libm square root and arctangent) rather than nalgebra's, which call the host's
/// C library when nalgebra's `std` feature is on. `f64` uses nalgebra's.
pub trait ArmScalar: RealField + Copy {
    /// `(sin x, cos x)`.
    fn sin_cos_fast(self) -> (Self, Self);
    /// `sqrt x`.
    fn sqrt_portable(self) -> Self;
    /// `atan2(self, x)`, four-quadrant.
    fn atan2_portable(self, x: Self) -> Self;
}

impl ArmScalar for f32 {
    #[inline]
    fn sin_cos_fast(self) -> (f32, f32) {
        crate::math::sin_cos(self)
    }
    #[inline]
    fn sqrt_portable(self) -> f32 {
        crate::math::sqrt(self)
    }
    #[inline]
    fn atan2_portable(self, x: f32) -> f32 {
        crate::math::atan2(self, x)
    }
}

/// The host's scalar: simulators and planners evaluate the same arm in f64 (the firmware never
/// instantiates it, so it costs the MCU nothing). Here, not in a host crate, because only the
/// trait's crate may implement it for `f64`.
impl ArmScalar for f64 {
    #[inline]
    fn sin_cos_fast(self) -> (f64, f64) {
        nalgebra::ComplexField::sin_cos(self)
    }
    #[inline]
    fn sqrt_portable(self) -> f64 {
        nalgebra::ComplexField::sqrt(self)
    }
    #[inline]
    fn atan2_portable(self, x: f64) -> f64 {
        nalgebra::RealField::atan2(self, x)
    }
}

use crate::error::{ConfigError, ErrorKind};

/// `x` as the scalar type.
#[inline]
pub(crate) fn lit<T: ArmScalar>(x: f64) -> T {
    nalgebra::convert(x)
}

/// `x` is finite and `> 0`.
pub(crate) fn positive<T: ArmScalar>(x: T, name: &'static str) -> Result<T, ConfigError> {
    if !x.is_finite() {
        Err(ConfigError::new(ErrorKind::NonFinite, name))
    } else if x > T::zero() {
        Ok(x)
    } else {
        Err(ConfigError::new(ErrorKind::NonPositive, name))
    }
}

/// `x` is finite and `>= 0`.
pub(crate) fn non_negative<T: ArmScalar>(x: T, name: &'static str) -> Result<T, ConfigError> {
    if !x.is_finite() {
        Err(ConfigError::new(ErrorKind::NonFinite, name))
    } else if x >= T::zero() {
        Ok(x)
    } else {
        Err(ConfigError::new(ErrorKind::Negative, name))
    }
}

/// Physical parameters of a rigid planar two-link arm (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PhysicalParams<T> {
    /// Link masses m1, m2, kg.
    pub mass: [T; 2],
    /// Link lengths l1, l2 (joint to joint), m.
    pub length: [T; 2],
    /// Distance from each joint to its link's centre of mass, lc1, lc2, m.
    pub com: [T; 2],
    /// Inertia of each link about its centre of mass (axis normal to the plane), I1, I2, kg m^2.
    pub inertia: [T; 2],
    /// Gravitational acceleration, m/s^2.
    pub gravity: T,
}

/// A validated two-link arm: dynamics coefficients and link lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Arm<T> {
    p: [T; 4],
    g: [T; 2],
    a: [T; 2],
}

/// The serialised form of an [`Arm`]: its coefficients, validated on the way in.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
struct ArmCoefficients<T> {
    p: [T; 4],
    g: [T; 2],
    a: [T; 2],
}

#[cfg(feature = "serde")]
impl<T: ArmScalar + serde::Serialize> serde::Serialize for Arm<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        ArmCoefficients {
            p: self.p,
            g: self.g,
            a: self.a,
        }
        .serialize(s)
    }
}

/// Deserialising validates as [`Arm::from_coefficients`] does.
#[cfg(feature = "serde")]
impl<'de, T: ArmScalar + serde::Deserialize<'de>> serde::Deserialize<'de> for Arm<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let c = ArmCoefficients::<T>::deserialize(d)?;
        Arm::from_coefficients(c.p, c.g, c.a).map_err(serde::de::Error::custom)
    }
}

impl<T: ArmScalar> Arm<T> {
    /// The first seed's arm: the coefficients of SPEC section 2, a1 = a2 = 1 m, g = 9.8 m/s^2.
    ///
    /// ```
    /// use firmware_core::arm::Arm;
    /// use nalgebra::Vector2;
    /// let arm = Arm::<f64>::paper();
    /// let d = arm.inertia(&Vector2::new(0.3, 0.0));
    /// assert!((d[(0, 0)] - 9.79).abs() < 1e-12 && (d[(0, 1)] - 1.27).abs() < 1e-12);
    /// ```
    pub fn paper() -> Self {
        Self {
            p: [lit(8.77), lit(0.51), lit(0.76), lit(0.62)],
            g: [lit(74.48), lit(6.174)],
            a: [T::one(), T::one()],
        }
    }

    /// An arm from its dynamics coefficients `p = (p1, p2, p3, p4)`, gravity terms `(g1, g2)` and
    /// link lengths `(a1, a2)` (see the module docs). Rejects non-finite values, non-positive
    /// lengths, and coefficients whose D is not positive definite at every `q2`.
    pub fn from_coefficients(p: [T; 4], g: [T; 2], a: [T; 2]) -> Result<Self, ConfigError> {
        for (x, name) in p.iter().zip(["p1", "p2", "p3", "p4"]) {
            if !x.is_finite() {
                return Err(ConfigError::new(ErrorKind::NonFinite, name));
            }
        }
        for (x, name) in g.iter().zip(["g1", "g2"]) {
            if !x.is_finite() {
                return Err(ConfigError::new(ErrorKind::NonFinite, name));
            }
        }
        positive(a[0], "a1")?;
        positive(a[1], "a2")?;
        let arm = Self { p, g, a };
        // det D(c) = (p1 + 2 p2 c) p4 - (p3 + p2 c)^2 is concave in c = cos q2: positive on
        // [-1, 1] iff positive at both ends; with D22 = p4 > 0 that makes D positive definite.
        let definite = |c: T| {
            let d11 = p[0] + lit::<T>(2.0) * p[1] * c;
            let d12 = p[2] + p[1] * c;
            d11 > T::zero() && d11 * p[3] - d12 * d12 > T::zero()
        };
        if !(p[3] > T::zero() && definite(T::one()) && definite(-T::one())) {
            return Err(ConfigError::new(ErrorKind::OutOfRange, "p"));
        }
        Ok(arm)
    }

    /// A rigid arm from physical parameters:
    /// `p1 = m1 lc1^2 + I1 + m2 (l1^2 + lc2^2) + I2`, `p2 = m2 l1 lc2`, `p3 = p4 = m2 lc2^2 + I2`,
    /// `g1 = (m1 lc1 + m2 l1) g`, `g2 = m2 lc2 g`; link lengths `a = l`.
    pub fn from_physical(pp: &PhysicalParams<T>) -> Result<Self, ConfigError> {
        let m1 = positive(pp.mass[0], "mass")?;
        let m2 = positive(pp.mass[1], "mass")?;
        let l1 = positive(pp.length[0], "length")?;
        let l2 = positive(pp.length[1], "length")?;
        let lc1 = non_negative(pp.com[0], "com")?;
        let lc2 = non_negative(pp.com[1], "com")?;
        let i1 = non_negative(pp.inertia[0], "inertia")?;
        let i2 = non_negative(pp.inertia[1], "inertia")?;
        let g = non_negative(pp.gravity, "gravity")?;
        if lc1 > l1 || lc2 > l2 {
            return Err(ConfigError::new(ErrorKind::OutOfRange, "com"));
        }
        let p4 = m2 * lc2 * lc2 + i2;
        let p1 = m1 * lc1 * lc1 + i1 + m2 * (l1 * l1 + lc2 * lc2) + i2;
        Self::from_coefficients(
            [p1, m2 * l1 * lc2, p4, p4],
            [(m1 * lc1 + m2 * l1) * g, m2 * lc2 * g],
            [l1, l2],
        )
        .map_err(|e| {
            if e.field == "p" {
                ConfigError {
                    field: "inertia",
                    ..e
                }
            } else {
                e
            }
        })
    }

    /// The same arm driven through gearboxes: adds the reflected rotor inertia `N_i^2 Jm_i`
    /// (kg m^2, joint side) to each diagonal entry of D.
    pub fn with_reflected_inertia(self, reflected: [T; 2]) -> Result<Self, ConfigError> {
        non_negative(reflected[0], "reflected_inertia")?;
        non_negative(reflected[1], "reflected_inertia")?;
        let mut p = self.p;
        p[0] += reflected[0];
        p[3] += reflected[1];
        Self::from_coefficients(p, self.g, self.a)
    }

    /// Dynamics coefficients `(p1, p2, p3, p4)`.
    pub const fn coefficients(&self) -> [T; 4] {
        self.p
    }

    /// Gravity coefficients `(g1, g2)`, N m.
    pub const fn gravity_coefficients(&self) -> [T; 2] {
        self.g
    }

    /// Link lengths `(a1, a2)`, m.
    pub const fn lengths(&self) -> [T; 2] {
        self.a
    }

    /// Inertia matrix D(q), kg m^2.
    #[inline]
    pub fn inertia(&self, q: &Vector2<T>) -> Matrix2<T> {
        self.inertia_at(&Trig::of(q))
    }

    /// D at a configuration given by its [`Trig`].
    #[inline]
    pub fn inertia_at(&self, t: &Trig<T>) -> Matrix2<T> {
        let [p1, p2, p3, p4] = self.p;
        let d12 = p3 + p2 * t.c2;
        Matrix2::new(p1 + lit::<T>(2.0) * p2 * t.c2, d12, d12, p4)
    }

    /// Time derivative of D along the motion, `dD/dq2 · qd2`.
    #[inline]
    pub fn inertia_rate(&self, q: &Vector2<T>, qd: &Vector2<T>) -> Matrix2<T> {
        let r = -self.p[1] * q.y.sin_cos_fast().0 * qd.y;
        Matrix2::new(lit::<T>(2.0) * r, r, r, T::zero())
    }

    /// Coriolis and centrifugal matrix C(q, qd) (Christoffel form), N m s.
    #[inline]
    pub fn coriolis(&self, q: &Vector2<T>, qd: &Vector2<T>) -> Matrix2<T> {
        self.coriolis_at(&Trig::of(q), qd)
    }

    /// C at a configuration given by its [`Trig`].
    #[inline]
    pub fn coriolis_at(&self, t: &Trig<T>, qd: &Vector2<T>) -> Matrix2<T> {
        let h = -self.p[1] * t.s2;
        Matrix2::new(h * qd.y, h * (qd.x + qd.y), -h * qd.x, T::zero())
    }

    /// Coriolis and centrifugal torque `C(q, qd) qd` at a configuration given by its [`Trig`],
    /// N m: with `h = -p2 sin q2`, `[h qd2 (2 qd1 + qd2), -h qd1^2]` (four multiplications
    /// instead of the matrix product's eight).
    ///
    /// ```
    /// use firmware_core::arm::{Arm, Trig};
    /// use nalgebra::Vector2;
    /// let arm = Arm::<f64>::paper();
    /// let (t, qd) = (Trig::of(&Vector2::new(0.3, 1.1)), Vector2::new(0.7, -1.9));
    /// let d = arm.coriolis_torque_at(&t, &qd) - arm.coriolis_at(&t, &qd) * qd;
    /// assert!(d.amax() < 1e-14);
    /// ```
    #[inline]
    pub fn coriolis_torque_at(&self, t: &Trig<T>, qd: &Vector2<T>) -> Vector2<T> {
        let h = -self.p[1] * t.s2;
        Vector2::new(h * qd.y * (qd.x + qd.x + qd.y), -h * qd.x * qd.x)
    }

    /// Gravity torque g(q), N m.
    #[inline]
    pub fn gravity(&self, q: &Vector2<T>) -> Vector2<T> {
        self.gravity_at(&Trig::of(q))
    }

    /// g at a configuration given by its [`Trig`].
    #[inline]
    pub fn gravity_at(&self, t: &Trig<T>) -> Vector2<T> {
        Vector2::new(self.g[0] * t.s1 + self.g[1] * t.s12, self.g[1] * t.s12)
    }

    /// Potential energy with zero at the hanging rest position, J:
    /// `g1 (1 - cos q1) + g2 (1 - cos(q1 + q2))`.
    pub fn potential_energy(&self, q: &Vector2<T>) -> T {
        let one = T::one();
        self.g[0] * (one - q.x.sin_cos_fast().1) + self.g[1] * (one - (q.x + q.y).sin_cos_fast().1)
    }

    /// Kinetic energy `qd' D qd / 2`, J.
    pub fn kinetic_energy(&self, q: &Vector2<T>, qd: &Vector2<T>) -> T {
        qd.dot(&(self.inertia(q) * qd)) * lit::<T>(0.5)
    }

    /// Inverse dynamics: `tau = D(q) qdd + C(q, qd) qd + g(q)`, N m.
    #[inline]
    pub fn inverse_dynamics(
        &self,
        q: &Vector2<T>,
        qd: &Vector2<T>,
        qdd: &Vector2<T>,
    ) -> Vector2<T> {
        self.inverse_dynamics_at(&Trig::of(q), qd, qdd)
    }

    /// Inverse dynamics at a configuration given by its [`Trig`].
    #[inline]
    pub fn inverse_dynamics_at(
        &self,
        t: &Trig<T>,
        qd: &Vector2<T>,
        qdd: &Vector2<T>,
    ) -> Vector2<T> {
        self.inertia_at(t) * qdd + self.coriolis_torque_at(t, qd) + self.gravity_at(t)
    }
}

/// Sines and cosines of a configuration: `sin`/`cos` of `q1`, `q2` and `q1 + q2`, computed once
/// and shared by D, C and g (the `*_at` methods), which then need no transcendental function.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Trig<T> {
    /// sin q1.
    pub s1: T,
    /// cos q1.
    pub c1: T,
    /// sin q2.
    pub s2: T,
    /// cos q2.
    pub c2: T,
    /// sin(q1 + q2).
    pub s12: T,
    /// cos(q1 + q2).
    pub c12: T,
}

impl<T: ArmScalar> Trig<T> {
    /// Two `sin_cos` evaluations; `q1 + q2` by the addition formulas.
    #[inline]
    pub fn of(q: &Vector2<T>) -> Self {
        let (s1, c1) = q.x.sin_cos_fast();
        let (s2, c2) = q.y.sin_cos_fast();
        Self::from_joints(s1, c1, s2, c2)
    }

    /// From the sines and cosines of `q1` and `q2`; `q1 + q2` by the addition formulas:
    /// `sin(q1 + q2) = s1 c2 + c1 s2`, `cos(q1 + q2) = c1 c2 - s1 s2`.
    #[inline]
    pub fn from_joints(s1: T, c1: T, s2: T, c2: T) -> Self {
        Self {
            s1,
            c1,
            s2,
            c2,
            s12: s1 * c2 + c1 * s2,
            c12: c1 * c2 - s1 * s2,
        }
    }
}
