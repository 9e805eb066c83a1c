//! Computed-torque control of the two-link arm (first seed, eq. 11).
//!
//! ```text
//! e = q - q_d,  edot = qd - qd_d
//! tau = D(q) (qdd_d - Kv edot - Kp e) + C(q, qd) qd + g(q) + F̂
//! ```
//!
//! On the exact model this makes every joint's error obey `ë + Kv ė + Kp e = 0`. The
//! feedforward form `tau_ff = D(q_d) qdd_d + C(q_d, qd_d) qd_d + g(q_d)` is what per-joint
//! cascades receive through their torque-feedforward input.

use nalgebra::Vector2;

use super::{Arm, ArmScalar, Trig, positive};
use crate::error::ConfigError;

/// A joint-space reference: position, velocity and acceleration (rad, rad/s, rad/s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct JointReference<T: nalgebra::Scalar> {
    /// q_d.
    pub q: Vector2<T>,
    /// qd_d.
    pub qd: Vector2<T>,
    /// qdd_d.
    pub qdd: Vector2<T>,
}

/// Validated computed-torque controller.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ComputedTorque<T> {
    arm: Arm<T>,
    kp: [T; 2],
    kv: [T; 2],
}

impl<T: ArmScalar> ComputedTorque<T> {
    /// Gains per joint: `kp` (1/s^2) and `kv` (1/s), all `> 0`. `kp = ω^2, kv = 2ω` gives each
    /// joint a critically damped error with bandwidth ω.
    pub fn new(arm: Arm<T>, kp: [T; 2], kv: [T; 2]) -> Result<Self, ConfigError> {
        for x in kp {
            positive(x, "kp")?;
        }
        for x in kv {
            positive(x, "kv")?;
        }
        Ok(Self { arm, kp, kv })
    }

    /// The arm model.
    pub const fn arm(&self) -> &Arm<T> {
        &self.arm
    }

    /// `tau = D(q)(qdd_d - Kv edot - Kp e) + C(q, qd) qd + g(q) + F̂`, N m.
    ///
    /// ```
    /// use firmware_core::arm::{Arm, computed_torque::{ComputedTorque, JointReference}};
    /// use nalgebra::Vector2;
    /// let ct = ComputedTorque::new(Arm::<f64>::paper(), [100.0; 2], [20.0; 2]).unwrap();
    /// let r = JointReference { q: Vector2::zeros(), qd: Vector2::zeros(), qdd: Vector2::zeros() };
    /// // at rest on the reference, hanging down: no torque
    /// let tau = ct.torque(&Vector2::zeros(), &Vector2::zeros(), &r, &Vector2::zeros());
    /// assert!(tau.norm() < 1e-12);
    /// ```
    #[inline]
    pub fn torque(
        &self,
        q: &Vector2<T>,
        qd: &Vector2<T>,
        r: &JointReference<T>,
        friction: &Vector2<T>,
    ) -> Vector2<T> {
        let (v, _) = self.accelerations(q, qd, r);
        self.arm.inverse_dynamics(q, qd, &v) + friction
    }

    /// The control law's accelerations, rad/s² per joint, `e = q - q_d`: the commanded
    /// `qdd_d - Kv edot - Kp e` and its PD part `-Kv edot - Kp e` (the commanded one
    /// evaluated as written, left to right, so that the torque's rounding is the same
    /// whichever method computes it).
    #[inline]
    fn accelerations(
        &self,
        q: &Vector2<T>,
        qd: &Vector2<T>,
        r: &JointReference<T>,
    ) -> (Vector2<T>, Vector2<T>) {
        let e = q - r.q;
        let ed = qd - r.qd;
        let (kv, kp) = (self.kv, self.kp);
        (
            Vector2::new(
                r.qdd.x - kv[0] * ed.x - kp[0] * e.x,
                r.qdd.y - kv[1] * ed.y - kp[1] * e.y,
            ),
            Vector2::new(-kv[0] * ed.x - kp[0] * e.x, -kv[1] * ed.y - kp[1] * e.y),
        )
    }

    /// [`ComputedTorque::torque`] and its PD part [`ComputedTorque::feedback`] together, N m,
    /// from one evaluation of the configuration's sines and cosines:
    /// `pd = D(q)(-Kv edot - Kp e)`, `tau` as [`ComputedTorque::torque`] (bit for bit).
    ///
    /// ```
    /// use firmware_core::arm::{Arm, computed_torque::{ComputedTorque, JointReference}};
    /// use nalgebra::Vector2;
    /// let ct = ComputedTorque::new(Arm::<f64>::paper(), [100.0; 2], [20.0; 2]).unwrap();
    /// let r = JointReference {
    ///     q: Vector2::new(0.3, 1.1),
    ///     qd: Vector2::new(0.5, -0.2),
    ///     qdd: Vector2::new(1.0, 2.0),
    /// };
    /// let (q, qd, f) = (Vector2::new(0.31, 1.08), Vector2::new(0.45, -0.1), Vector2::new(0.3, -0.2));
    /// let (tau, pd) = ct.torque_and_feedback(&q, &qd, &r, &f);
    /// assert_eq!(tau, ct.torque(&q, &qd, &r, &f));
    /// assert!((pd - ct.feedback(&q, &qd, &r)).norm() < 1e-12);
    /// ```
    #[inline]
    pub fn torque_and_feedback(
        &self,
        q: &Vector2<T>,
        qd: &Vector2<T>,
        r: &JointReference<T>,
        friction: &Vector2<T>,
    ) -> (Vector2<T>, Vector2<T>) {
        let (v, v_pd) = self.accelerations(q, qd, r);
        let t = Trig::of(q);
        let tau = self.arm.inverse_dynamics_at(&t, qd, &v) + friction;
        (tau, self.arm.inertia_at(&t) * v_pd)
    }

    /// The PD part of [`ComputedTorque::torque`], `D(q)(-Kv edot - Kp e)`, N m: the torque
    /// less it is what the model accounts for, `D(q) qdd_d + C(q, qd) qd + g(q) + F̂`.
    ///
    /// ```
    /// use firmware_core::arm::{Arm, computed_torque::{ComputedTorque, JointReference}};
    /// use nalgebra::Vector2;
    /// let ct = ComputedTorque::new(Arm::<f64>::paper(), [100.0; 2], [20.0; 2]).unwrap();
    /// let r = JointReference { q: Vector2::zeros(), qd: Vector2::zeros(), qdd: Vector2::zeros() };
    /// let (q, qd) = (Vector2::new(0.01, -0.02), Vector2::new(0.1, 0.0));
    /// let f = Vector2::new(0.3, -0.2);
    /// let model = ct.torque(&q, &qd, &r, &f) - ct.feedback(&q, &qd, &r);
    /// let expected = ct.arm().inverse_dynamics(&q, &qd, &Vector2::zeros()) + f;
    /// assert!((model - expected).norm() < 1e-12);
    /// ```
    #[inline]
    pub fn feedback(&self, q: &Vector2<T>, qd: &Vector2<T>, r: &JointReference<T>) -> Vector2<T> {
        self.arm.inertia(q) * self.accelerations(q, qd, r).1
    }

    /// Model feedforward on the reference, `D(q_d) qdd_d + C(q_d, qd_d) qd_d + g(q_d)`, N m.
    #[inline]
    pub fn feedforward(&self, r: &JointReference<T>) -> Vector2<T> {
        self.arm.inverse_dynamics(&r.q, &r.qd, &r.qdd)
    }
}
