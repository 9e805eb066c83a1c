//! The arm's forward dynamics as the plant integrates it, in f64: `D⁻¹` apart from the torque,
//! `qdd = D⁻¹ (tau - C(q, qd) qd - g(q))`, and the configuration's trigonometry advanced by a
//! small move. firmware-core's [`Arm`] gives D, C qd and g (the controller runs the inverse
//! dynamics only); what only a simulator needs lives here.

use firmware_core::arm::{Arm, Trig};
use nalgebra::{Matrix2, Vector2};

/// `D⁻¹` at a configuration given by its [`Trig`], kg⁻¹ m⁻²: `[d22 -d12; -d21 d11] / det D`.
/// D is positive definite by construction, so this is defined for every finite configuration;
/// a non-finite one gives `None`. It depends on the configuration only, which lets a stage form
/// it off the critical path (the torque depends on the speeds the previous stage made).
///
/// ```
/// use firmware_core::arm::{Arm, Trig};
/// use host_sim::plant::dynamics::inertia_inverse_at;
/// use nalgebra::{Matrix2, Vector2};
/// let arm = Arm::<f64>::paper();
/// let t = Trig::of(&Vector2::new(0.3, 1.1));
/// let i = inertia_inverse_at(&arm, &t).unwrap() * arm.inertia_at(&t);
/// assert!((i - Matrix2::identity()).amax() < 1e-12);
/// assert!(inertia_inverse_at(&arm, &Trig::of(&Vector2::new(0.3, f64::NAN))).is_none());
/// ```
#[inline]
pub fn inertia_inverse_at(arm: &Arm<f64>, t: &Trig<f64>) -> Option<Matrix2<f64>> {
    let d = arm.inertia_at(t);
    let det = d.m11 * d.m22 - d.m12 * d.m21;
    if det <= 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    Some(Matrix2::new(
        d.m22 * inv,
        -d.m12 * inv,
        -d.m21 * inv,
        d.m11 * inv,
    ))
}

/// Forward dynamics at a configuration given by its [`Trig`]:
/// `qdd = D⁻¹ (tau - C qd - g)` with [`inertia_inverse_at`]. D depends on `q2` only: a
/// non-finite `q2` gives zero (no inverse); a non-finite `q1` reaches g and gives NaN.
#[inline]
pub fn forward_dynamics_at(
    arm: &Arm<f64>,
    t: &Trig<f64>,
    qd: &Vector2<f64>,
    tau: &Vector2<f64>,
) -> Vector2<f64> {
    inertia_inverse_at(arm, t).map_or(Vector2::zeros(), |inv| {
        inv * (tau - (arm.coriolis_torque_at(t, qd) + arm.gravity_at(t)))
    })
}

/// [`forward_dynamics_at`] at `q` (rad).
#[inline]
pub fn forward_dynamics(
    arm: &Arm<f64>,
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
    tau: &Vector2<f64>,
) -> Vector2<f64> {
    forward_dynamics_at(arm, &Trig::of(q), qd, tau)
}

/// The configuration `t` moved by `d` (rad), by the addition formulas with `sin d` and `cos d`
/// from their Taylor series to degree 5 and 6: the truncation is below `|d|^7 / 5040`, under
/// 2e-18 for `|d| <= 1e-2`, which is the range callers must keep to (else use [`Trig::of`]).
///
/// ```
/// use firmware_core::arm::Trig;
/// use host_sim::plant::dynamics::advanced;
/// use nalgebra::Vector2;
/// let q = Vector2::new(0.7f64, -1.9);
/// let d = Vector2::new(3e-3, -8e-3);
/// let a = advanced(&Trig::of(&q), &d);
/// let b = Trig::of(&(q + d));
/// assert!((a.s12 - b.s12).abs() < 1e-15 && (a.c2 - b.c2).abs() < 1e-15);
/// ```
#[inline]
pub fn advanced(t: &Trig<f64>, d: &Vector2<f64>) -> Trig<f64> {
    // multiplications by reciprocal constants, as the series is written
    let (k6, k20, k12, k30) = (1.0 / 6.0, 1.0 / 20.0, 1.0 / 12.0, 1.0 / 30.0);
    let sc = |x: f64| {
        let x2 = x * x;
        let s = x * (1.0 - x2 * k6 * (1.0 - x2 * k20));
        let c = 1.0 - x2 * 0.5 * (1.0 - x2 * k12 * (1.0 - x2 * k30));
        (s, c)
    };
    let (sd1, cd1) = sc(d.x);
    let (sd2, cd2) = sc(d.y);
    let s1 = t.s1 * cd1 + t.c1 * sd1;
    let c1 = t.c1 * cd1 - t.s1 * sd1;
    let s2 = t.s2 * cd2 + t.c2 * sd2;
    let c2 = t.c2 * cd2 - t.s2 * sd2;
    Trig::from_joints(s1, c1, s2, c2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware_core::arm::PhysicalParams;

    fn physical() -> Arm<f64> {
        Arm::from_physical(&PhysicalParams {
            mass: [8.0, 4.0],
            length: [1.0, 1.0],
            com: [0.5, 0.5],
            inertia: [0.67, 0.33],
            gravity: 9.8,
        })
        .unwrap()
    }

    /// `D qdd + C qd + g = tau` for the acceleration it returns (an independent check: the
    /// inverse dynamics multiplies where this divides).
    #[test]
    fn forward_dynamics_inverts_the_equations_of_motion() {
        let arm = physical();
        for (q, qd) in [
            (Vector2::new(0.3, 1.1), Vector2::new(0.4, -0.2)),
            (Vector2::new(-2.0, -0.1), Vector2::new(-3.0, 5.0)),
        ] {
            let tau = Vector2::new(3.0, -1.0);
            let qdd = forward_dynamics(&arm, &q, &qd, &tau);
            let back = arm.inertia(&q) * qdd + arm.coriolis(&q, &qd) * qd + arm.gravity(&q);
            assert!((back - tau).norm() < 1e-12, "{back:?}");
        }
    }

    /// D depends on q2 only: a non-finite q2 leaves no inverse and gives zero acceleration, not
    /// NaN, whatever the torque; a non-finite q1 reaches the gravity term and gives NaN.
    #[test]
    fn forward_dynamics_of_a_non_finite_configuration() {
        let arm = physical();
        let (qd, tau) = (Vector2::new(0.4, -0.2), Vector2::new(3.0, -1.0));
        for q2 in [f64::NAN, f64::INFINITY] {
            let qdd = forward_dynamics(&arm, &Vector2::new(0.2, q2), &qd, &tau);
            assert_eq!(qdd, Vector2::zeros(), "q2 = {q2}");
        }
        let qdd = forward_dynamics(&arm, &Vector2::new(f64::NAN, 0.5), &qd, &tau);
        assert!(qdd.x.is_nan() && qdd.y.is_nan());
    }
}
