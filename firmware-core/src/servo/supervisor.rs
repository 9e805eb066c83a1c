//! Arm-level supervision: what the stack checks at the arm task's rate in every structure, on
//! top of each axis' own monitors (SPEC section 9).
//!
//! * **Tracking**: `|q_j - q_d,j| <= e_j + |q̈_d,j| / Kp_j` per joint (`e_j` the joint's
//!   following-error limit, `Kp_j` its computed-torque gain: a computed-torque loop with a
//!   relative model error `ε` lags by about `ε q̈_d / Kp`, so the bound grows with the
//!   commanded acceleration). In the computed-torque structure the drives run in current mode
//!   and their own position checks never fire; this covers it.
//! * **Generalised momentum** (De Luca and Mattone, ICRA 2003): with `p = D(q) q̇` and
//!   `ṗ = τ + C(q, q̇)ᵀ q̇ - g(q) - F`, the residual
//!
//!   ```text
//!   r_k = K (p_k - p̂_k),    p̂_{k+1} = p̂_k + hp (τ_k + C_kᵀ q̇_k - g_k - F̂_k + r_k)
//!   ```
//!
//!   follows the torque the model does not explain, `τ_ext`, as `K/(s + K)`. It needs no
//!   acceleration. A stall against a stop, a collision or a lost load moves it by the
//!   torque involved; a frozen encoder by the whole applied torque. `τ = N Kt i` from the
//!   measured currents, `F̂` a static friction model at the measured speed.

use nalgebra::{Matrix2, Vector2};

use crate::arm::Arm;
use crate::arm::computed_torque::JointReference;
use crate::error::{ConfigError, check};
use crate::fault::Fault;
use crate::friction::StaticFriction;
use crate::math::abs;

/// The momentum observer's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MomentumConfig {
    /// Observer gain K (its bandwidth), 1/s, `> 0` and `K hp <= 1`.
    pub gain: f32,
    /// Trip level on `|r_j|` per joint, N m, `> 0`.
    pub threshold: [f32; 2],
    /// The friction `F̂` per joint, evaluated at the measured speed (`None`: 0). A static
    /// model, not the compensation's observer: an observer's force carries its error terms,
    /// which are not a torque on the joint.
    pub friction: [Option<StaticFriction>; 2],
}

/// Arm-level supervision settings.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SupervisionConfig {
    /// Tracking monitor: the base bound `e_j` per joint, rad (`> 0`); `None` to leave it out.
    pub tracking: Option<[f32; 2]>,
    /// The momentum observer; `None` to leave it out.
    pub momentum: Option<MomentumConfig>,
}

/// The arm-level monitors' state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Supervisor {
    tracking: Option<[f32; 2]>,
    /// `1 / Kp_j`, s^2.
    inv_kp: [f32; 2],
    momentum: Option<MomentumConfig>,
    hp: f32,
    /// `p̂`, N m s; `None` until the first update (or after a pause).
    p_hat: Option<Vector2<f32>>,
    residual: Vector2<f32>,
}

impl Supervisor {
    /// Validate `cfg` for an arm task of period `hp` (s) with computed-torque gains `kp`.
    pub(super) fn new(cfg: &SupervisionConfig, kp: [f32; 2], hp: f32) -> Result<Self, ConfigError> {
        if let Some(e) = cfg.tracking {
            check::positive(e[0], "tracking")?;
            check::positive(e[1], "tracking")?;
        }
        if let Some(m) = &cfg.momentum {
            let k = check::positive(m.gain, "gain").map_err(|e| e.within("momentum"))?;
            check::require(k * hp <= 1.0, "gain").map_err(|e| e.within("momentum"))?;
            check::positive(m.threshold[0], "threshold").map_err(|e| e.within("momentum"))?;
            check::positive(m.threshold[1], "threshold").map_err(|e| e.within("momentum"))?;
            for f in m.friction.iter().flatten() {
                f.validate().map_err(|e| e.within("momentum"))?;
            }
        }
        Ok(Self {
            tracking: cfg.tracking,
            inv_kp: kp.map(|k| if k > 0.0 { 1.0 / k } else { 0.0 }),
            momentum: cfg.momentum,
            hp,
            p_hat: None,
            residual: Vector2::zeros(),
        })
    }

    /// Forget the observer's history (the arm was not driven, or a reaction ran).
    pub(super) fn pause(&mut self) {
        self.p_hat = None;
        self.residual = Vector2::zeros();
    }

    /// The momentum residual `r`, N m.
    pub(super) fn residual(&self) -> [f32; 2] {
        [self.residual.x, self.residual.y]
    }

    /// One arm task: `q`, `qd` measured (rad, rad/s), `tau` applied (N m), `r` the reference.
    /// Returns the first joint to fail, with its fault. Non-finite inputs are left to the
    /// axes' own checks (the observer pauses).
    pub(super) fn update(
        &mut self,
        arm: &Arm<f32>,
        q: &Vector2<f32>,
        qd: &Vector2<f32>,
        tau: &Vector2<f32>,
        r: &JointReference<f32>,
    ) -> Option<(usize, Fault)> {
        let finite = |v: &Vector2<f32>| v.x.is_finite() && v.y.is_finite();
        if !(finite(q) && finite(qd) && finite(tau)) {
            self.pause();
            return None;
        }
        if let Some(e) = self.tracking {
            for j in 0..2 {
                let bound = e[j] + abs(r.qdd[j]) * self.inv_kp[j];
                if abs(q[j] - r.q[j]) > bound {
                    return Some((j, Fault::FollowingError));
                }
            }
        }
        let m = self.momentum?;
        let [f0, f1] = m.friction;
        let friction = Vector2::new(
            f0.map_or(0.0, |f| f.force(qd.x)),
            f1.map_or(0.0, |f| f.force(qd.y)),
        );
        let p = arm.inertia(q) * qd;
        let c: Matrix2<f32> = arm.coriolis(q, qd);
        let beta = arm.gravity(q) - c.transpose() * qd;
        let p_hat = match self.p_hat {
            Some(p_hat) => p_hat,
            None => p,
        };
        self.residual = (p - p_hat) * m.gain;
        let next = p_hat + (tau - beta - friction + self.residual) * self.hp;
        self.p_hat = finite(&next).then_some(next);
        (0..2)
            .find(|&j| abs(self.residual[j]) > m.threshold[j])
            .map(|j| (j, Fault::MotionResidual))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper arm at rest at q = (0.5, 0.3) rad, holding gravity exactly: the residual
    /// stays 0. Then a constant external torque of 30 N m on joint 0 (the drive pushes 30 N m
    /// less than gravity needs while a stop holds the arm): the residual follows
    /// `30 (1 - (1 - K hp)^k)` — here with K = 50 /s at 1 kHz, 21.6 N m after 25 ms (analytic
    /// 30 (1 - 0.95^25) = 21.53 N m, the discrete form of `1 - exp(-K t)`).
    #[test]
    fn residual_follows_an_external_torque_at_the_observer_bandwidth() {
        let arm = Arm::<f32>::paper();
        let cfg = SupervisionConfig {
            tracking: None,
            momentum: Some(MomentumConfig {
                gain: 50.0,
                threshold: [1e3, 1e3],
                friction: [None; 2],
            }),
        };
        let mut s = Supervisor::new(&cfg, [1.0, 1.0], 1e-3).unwrap();
        let q = Vector2::new(0.5, 0.3);
        let qd = Vector2::zeros();
        let g = arm.gravity(&q);
        let r = JointReference {
            q,
            qd,
            qdd: Vector2::zeros(),
        };
        for _ in 0..10 {
            assert_eq!(s.update(&arm, &q, &qd, &g, &r), None);
            assert!(s.residual()[0].abs() < 1e-4);
        }
        let tau = g - Vector2::new(30.0, 0.0);
        for _ in 0..25 {
            s.update(&arm, &q, &qd, &tau, &r);
        }
        // the residual lags the update by one step: 24 steps of the recursion
        let expected = 30.0 * (1.0 - (0..24).fold(1.0f32, |a, _| a * 0.95));
        assert!(
            (s.residual()[0] - expected).abs() < 0.05,
            "{:?}",
            s.residual()
        );
        assert!(s.residual()[1].abs() < 1e-3);
    }

    /// The tracking bound grows with the commanded acceleration: 0.2 rad + 10 rad/s^2 / 100.
    #[test]
    fn tracking_bound_grows_with_the_commanded_acceleration() {
        let arm = Arm::<f32>::paper();
        let cfg = SupervisionConfig {
            tracking: Some([0.2, 0.2]),
            momentum: None,
        };
        let mut s = Supervisor::new(&cfg, [100.0, 100.0], 1e-3).unwrap();
        let z = Vector2::zeros();
        let mut r = JointReference {
            q: Vector2::new(0.0, 0.0),
            qd: z,
            qdd: Vector2::new(10.0, 0.0),
        };
        assert_eq!(s.update(&arm, &Vector2::new(0.29, 0.0), &z, &z, &r), None);
        assert_eq!(
            s.update(&arm, &Vector2::new(0.31, 0.0), &z, &z, &r),
            Some((0, Fault::FollowingError))
        );
        r.qdd = z;
        assert_eq!(
            s.update(&arm, &Vector2::new(0.0, -0.21), &z, &z, &r),
            Some((1, Fault::FollowingError))
        );
    }
}
