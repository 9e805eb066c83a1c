//! The DC motor armature and rotor of SPEC section 1, discretised exactly.
//!
//! State `x = [θ_m, w_m, i]` (motor side), inputs `[u, T_load]` (armature voltage V, load torque
//! at the joint N m):
//!
//! ```text
//!        | 0     1           0    |       | 0      0          |
//! dx/dt =| 0   -bm/J       Kt/J   | x  +  | 0   -1/(N J)      | [u; T_load]
//!        | 0   -Ke/L       -R/L   |       | 1/L    0          |
//! ```
//!
//! with `J = Jm + J_load / N^2`. Held inputs over a sample `h` (zero-order hold) give
//! `x_{k+1} = Ad x_k + Bd [u; T]`, `[Ad Bd; 0 I] = exp([A B; 0 0] h)`: exact for this linear
//! plant at any step size, which makes it the reference the loops are tested against.

use firmware_core::motor::MotorParams;
use nalgebra::{Matrix3, Matrix3x2, SMatrix, Vector2, Vector3};

/// An exactly discretised DC motor + rigid load behind an ideal gearbox.
#[derive(Debug, Clone)]
pub struct LinearMotor {
    ad: Matrix3<f64>,
    bd: Matrix3x2<f64>,
    x: Vector3<f64>,
    gear_ratio: f64,
    /// Ke, V s/rad (motor side).
    ke: f64,
    h: f64,
}

impl LinearMotor {
    /// Discretise `motor` with an extra joint-side inertia `load_inertia` (kg m^2) for step `h` (s).
    pub fn new(motor: &MotorParams, load_inertia: f64, h: f64) -> Self {
        let r = f64::from(motor.resistance);
        let l = f64::from(motor.inductance);
        let kt = f64::from(motor.torque_constant);
        let ke = f64::from(motor.back_emf_constant);
        let n = f64::from(motor.gear_ratio);
        let bm = f64::from(motor.viscous_friction);
        let j = f64::from(motor.rotor_inertia) + load_inertia / (n * n);
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        m[(0, 1)] = 1.0;
        m[(1, 1)] = -bm / j;
        m[(1, 2)] = kt / j;
        m[(2, 1)] = -ke / l;
        m[(2, 2)] = -r / l;
        m[(2, 3)] = 1.0 / l;
        m[(1, 4)] = -1.0 / (n * j);
        let e = (m * h).exp();
        Self {
            ad: e.fixed_view::<3, 3>(0, 0).into_owned(),
            bd: e.fixed_view::<3, 2>(0, 3).into_owned(),
            x: Vector3::zeros(),
            gear_ratio: n,
            ke,
            h,
        }
    }

    /// Advance one sample with armature voltage `u` (V) and joint load torque `load` (N m).
    pub fn step(&mut self, u: f64, load: f64) {
        self.x = self.ad * self.x + self.bd * Vector2::new(u, load);
    }

    /// Sample time, s.
    pub fn sample_time(&self) -> f64 {
        self.h
    }

    /// Armature current, A.
    pub fn current(&self) -> f64 {
        self.x[2]
    }

    /// Motor shaft angle, rad.
    pub fn motor_angle(&self) -> f64 {
        self.x[0]
    }

    /// Joint angle, rad.
    pub fn joint_angle(&self) -> f64 {
        self.x[0] / self.gear_ratio
    }

    /// Joint speed, rad/s.
    pub fn joint_speed(&self) -> f64 {
        self.x[1] / self.gear_ratio
    }

    /// Back-EMF `Ke w_m`, V.
    pub fn back_emf(&self) -> f64 {
        self.ke * self.x[1]
    }

    /// Set the armature current (A), the rest of the state kept.
    pub fn set_current(&mut self, i: f64) {
        self.x[2] = i;
    }

    /// Set the state: joint angle (rad), joint speed (rad/s), current (A).
    pub fn set_state(&mut self, joint_angle: f64, joint_speed: f64, current: f64) {
        self.x = Vector3::new(
            joint_angle * self.gear_ratio,
            joint_speed * self.gear_ratio,
            current,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Locked-free rotor, constant voltage: the speed settles at `u Kt / (R bm + Kt Ke)` and the
    /// current at `u bm / (R bm + Kt Ke)`; with bm = 0, at the no-load speed `u / Ke` and 0 A.
    /// The exact discretisation must agree with that at any step, including one far larger
    /// than the time constants.
    #[test]
    fn steady_state_matches_analytic() {
        let mut p = MotorParams::SPEC_DEFAULT;
        p.viscous_friction = 1e-4;
        for h in [50e-6, 1e-3, 0.05] {
            let mut m = LinearMotor::new(&p, 0.0, h);
            for _ in 0..(2.0 / h) as usize {
                m.step(24.0, 0.0);
            }
            let (r, kt) = (f64::from(p.resistance), f64::from(p.torque_constant));
            let (ke, bm) = (
                f64::from(p.back_emf_constant),
                f64::from(p.viscous_friction),
            );
            let den = r * bm + kt * ke;
            let w_m = m.joint_speed() * 100.0;
            assert!((w_m - 24.0 * kt / den).abs() < 1e-6 * w_m, "h={h}: {w_m}");
            assert!(
                (m.current() - 24.0 * bm / den).abs() < 1e-9,
                "h={h}: {}",
                m.current()
            );
        }
    }

    /// One 1 ms step of 12 V from rest against 10 000 RK4 substeps of the same ODE (RK4 error
    /// ~ (dt/τ)^4 ≈ 1e-14 here): the matrix exponential must agree to 1e-9.
    #[test]
    fn transient_matches_fine_rk4() {
        let p = MotorParams::SPEC_DEFAULT;
        let h = 1e-3;
        let mut m = LinearMotor::new(&p, 0.0, h);
        m.step(12.0, 0.0);
        // RK4 with 10_000 substeps of the same ODE
        let (r, l) = (f64::from(p.resistance), f64::from(p.inductance));
        let (kt, ke) = (f64::from(p.torque_constant), f64::from(p.back_emf_constant));
        let jm = f64::from(p.rotor_inertia);
        let f = |x: [f64; 3]| [x[1], kt * x[2] / jm, (12.0 - r * x[2] - ke * x[1]) / l];
        let mut x = [0.0f64; 3];
        let n = 10_000;
        let dt = h / n as f64;
        for _ in 0..n {
            let k1 = f(x);
            let k2 = f([0, 1, 2].map(|i| x[i] + 0.5 * dt * k1[i]));
            let k3 = f([0, 1, 2].map(|i| x[i] + 0.5 * dt * k2[i]));
            let k4 = f([0, 1, 2].map(|i| x[i] + dt * k3[i]));
            x = [0, 1, 2].map(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        }
        assert!(
            (m.current() - x[2]).abs() < 1e-9 * x[2].abs().max(1.0),
            "{} {}",
            m.current(),
            x[2]
        );
        assert!((m.motor_angle() - x[0]).abs() < 1e-9);
    }
}
