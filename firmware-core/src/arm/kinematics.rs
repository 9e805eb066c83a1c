//! Forward and inverse kinematics and the Jacobian of the planar two-link arm.
//!
//! ```text
//! x = a1 cos q1 + a2 cos(q1 + q2),   y = a1 sin q1 + a2 sin(q1 + q2)
//! cos q2 = (x^2 + y^2 - a1^2 - a2^2) / (2 a1 a2),  sin q2 = ±sqrt(1 - cos^2 q2)
//! q1 = atan2(y, x) - atan2(a2 sin q2, a1 + a2 cos q2)
//! ```
//!
//! `det J = a1 a2 sin q2`: the arm is singular stretched out or folded (`q2 = 0, π`). Velocity
//! maps near a singularity switch to damped least squares, stay finite, and say so.

use nalgebra::{Matrix2, Vector2};

use super::{Arm, ArmScalar, lit};

/// Which of the two inverse-kinematics solutions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Elbow {
    /// `sin q2 >= 0`.
    #[default]
    Positive,
    /// `sin q2 <= 0`.
    Negative,
}

/// Why inverse kinematics has no solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum KinematicsError {
    /// The point lies outside the annulus `|a1 - a2| <= r <= a1 + a2`.
    Unreachable,
    /// A coordinate was NaN or infinite.
    NonFinite,
}

impl core::fmt::Display for KinematicsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::Unreachable => "point outside the arm's workspace",
            Self::NonFinite => "non-finite coordinate",
        })
    }
}

impl core::error::Error for KinematicsError {}

/// Conditioning of a velocity map.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Conditioning {
    /// `|sin q2| >= SINGULAR_SIN`: the exact inverse was used.
    Regular,
    /// Near a singularity: damped least squares was used instead of the inverse.
    NearSingular,
}

impl<T: ArmScalar> Arm<T> {
    /// End-effector position, m.
    ///
    /// ```
    /// use firmware_core::arm::Arm;
    /// use nalgebra::Vector2;
    /// let p = Arm::<f64>::paper().forward_kinematics(&Vector2::new(0.0, core::f64::consts::FRAC_PI_2));
    /// assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 1.0).abs() < 1e-12);
    /// ```
    pub fn forward_kinematics(&self, q: &Vector2<T>) -> Vector2<T> {
        let [a1, a2] = self.a;
        let (s1, c1) = q.x.sin_cos_fast();
        let (s12, c12) = (q.x + q.y).sin_cos_fast();
        Vector2::new(a1 * c1 + a2 * c12, a1 * s1 + a2 * s12)
    }

    /// Jacobian `dp/dq`.
    pub fn jacobian(&self, q: &Vector2<T>) -> Matrix2<T> {
        let [a1, a2] = self.a;
        let (s1, c1) = q.x.sin_cos_fast();
        let (s12, c12) = (q.x + q.y).sin_cos_fast();
        Matrix2::new(-a1 * s1 - a2 * s12, -a2 * s12, a1 * c1 + a2 * c12, a2 * c12)
    }

    /// Time derivative of the Jacobian, `dJ/dt` along `qd`.
    pub fn jacobian_rate(&self, q: &Vector2<T>, qd: &Vector2<T>) -> Matrix2<T> {
        let [a1, a2] = self.a;
        let (s1, c1) = q.x.sin_cos_fast();
        let (s12, c12) = (q.x + q.y).sin_cos_fast();
        let w12 = qd.x + qd.y;
        Matrix2::new(
            -a1 * c1 * qd.x - a2 * c12 * w12,
            -a2 * c12 * w12,
            -a1 * s1 * qd.x - a2 * s12 * w12,
            -a2 * s12 * w12,
        )
    }

    /// Inverse kinematics on the chosen elbow branch; an unreachable point is an error. Points
    /// on the boundary (within rounding) give the stretched or folded configuration.
    ///
    /// ```
    /// use firmware_core::arm::{Arm, kinematics::{Elbow, KinematicsError}};
    /// use nalgebra::Vector2;
    /// let arm = Arm::<f64>::paper();
    /// let q = arm.inverse_kinematics(&Vector2::new(1.2, 0.4), Elbow::Positive).unwrap();
    /// assert!((arm.forward_kinematics(&q) - Vector2::new(1.2, 0.4)).norm() < 1e-12);
    /// assert_eq!(arm.inverse_kinematics(&Vector2::new(2.5, 0.0), Elbow::Positive), Err(KinematicsError::Unreachable));
    /// ```
    pub fn inverse_kinematics(
        &self,
        p: &Vector2<T>,
        elbow: Elbow,
    ) -> Result<Vector2<T>, KinematicsError> {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(KinematicsError::NonFinite);
        }
        let [a1, a2] = self.a;
        let r2 = p.x * p.x + p.y * p.y;
        let den = lit::<T>(2.0) * a1 * a2;
        // 1 + cos q2 and 1 - cos q2 from their own differences: no cancellation near the
        // folded and stretched configurations, where sin q2 would otherwise lose its digits
        let plus = (r2 - (a1 - a2) * (a1 - a2)) / den;
        let minus = ((a1 + a2) * (a1 + a2) - r2) / den;
        let tol = lit::<T>(64.0) * T::default_epsilon();
        if plus < -tol || minus < -tol {
            return Err(KinematicsError::Unreachable);
        }
        let c2 = ((r2 - a1 * a1 - a2 * a2) / den)
            .max(-T::one())
            .min(T::one());
        let s2 = (plus.max(T::zero()) * minus.max(T::zero())).sqrt_portable();
        let s2 = match elbow {
            Elbow::Positive => s2,
            Elbow::Negative => -s2,
        };
        let q1 = p.y.atan2_portable(p.x) - (a2 * s2).atan2_portable(a1 + a2 * c2);
        Ok(Vector2::new(q1, s2.atan2_portable(c2)))
    }

    /// `|sin q2|` below which velocity maps use damped least squares: `1e-3`.
    pub fn singular_sin() -> T {
        lit(1e-3)
    }

    /// Joint velocity for a task velocity, `qd = J^-1 xdot`; near a singularity
    /// (`|sin q2| < 1e-3`) the damped least-squares `J' (J J' + λ^2 I)^-1 xdot` with
    /// `λ = 1e-3 (a1 + a2)` instead. Always finite for finite inputs.
    pub fn joint_velocity(&self, q: &Vector2<T>, xdot: &Vector2<T>) -> (Vector2<T>, Conditioning) {
        let j = self.jacobian(q);
        if q.y.sin_cos_fast().0.abs() >= Self::singular_sin() {
            let det = j.m11 * j.m22 - j.m12 * j.m21;
            let v = Vector2::new(
                j.m22 * xdot.x - j.m12 * xdot.y,
                j.m11 * xdot.y - j.m21 * xdot.x,
            );
            (v / det, Conditioning::Regular)
        } else {
            let lambda = lit::<T>(1e-3) * (self.a[0] + self.a[1]);
            let a = j * j.transpose() + Matrix2::identity() * (lambda * lambda);
            let det = a.m11 * a.m22 - a.m12 * a.m21;
            let y = Vector2::new(
                a.m22 * xdot.x - a.m12 * xdot.y,
                a.m11 * xdot.y - a.m21 * xdot.x,
            ) / det;
            (j.transpose() * y, Conditioning::NearSingular)
        }
    }
}
