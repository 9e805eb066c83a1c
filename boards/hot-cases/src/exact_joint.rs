//! An exact joint to run a motor identification against: the armature stepped by its
//! zero-order-hold solution, a rigid joint with gravity, Coulomb and viscous friction, and the
//! loops that follow the identification's commands, noise-free. The counted end-of-Motion case
//! ([`Bench`](crate::Bench)) and firmware-core's own identification tests run on it.
//!
//! ```text
//! armature (w held over the tick):  L di/dt = u - R i - Ke N w
//!     i1 = i∞ + (i - i∞) a,  ī = i∞ + (i - i∞) (1 - a) L / (R h),  a = e^(-h R / L)
//! joint:   J dw = (N Kt ī - τ_g(q) - Fc sgn w - b w) h,  q += (w + dw / 2) h
//!          τ_g(q) = g0 + g1 sin(φ + q)
//! loops:   i_ref = the command's current, or 20 (w* - w), or 200 (q* - q) - 20 w,
//!          each with the command's torque over N Kt0;
//!          u = 5 (e + ∫ e dt / (L/R) / 2) + R i_ref + Ke N w,  e = i_ref - i
//! ```

use firmware_core::cascade::Mode;
use firmware_core::motor_id::{MotorIdCommand, MotorIdInputs};
use nalgebra::ComplexField;

/// The motor, gearbox and joint (SI: Ω, H, V s/rad, N m/A, kg m², N m s/rad, N m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactJoint {
    /// Winding resistance R.
    pub resistance: f32,
    /// Winding inductance L.
    pub inductance: f32,
    /// Back-EMF constant Ke (motor side).
    pub back_emf_constant: f32,
    /// Torque constant Kt (motor side).
    pub torque_constant: f32,
    /// Gear ratio N.
    pub gear_ratio: f32,
    /// Joint inertia J (link side, rotor included).
    pub inertia: f32,
    /// Viscous friction b (link side).
    pub viscous: f32,
    /// Coulomb friction Fc (link side).
    pub coulomb: f32,
    /// Gravity `(g0, g1, φ)`: `τ_g(q) = g0 + g1 sin(φ + q)`.
    pub gravity: (f32, f32, f32),
}

/// The joint's state and its loops'.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExactJointState {
    /// Winding current, A.
    pub current: f32,
    /// Joint speed, rad/s.
    pub velocity: f32,
    /// Joint angle, rad.
    pub position: f32,
    /// The voltage held over the next tick, V.
    pub voltage: f32,
    /// The current loop's integral.
    integral: f32,
}

impl ExactJoint {
    /// Gravity at `q`, N m.
    pub fn gravity_at(&self, q: f32) -> f32 {
        let (g0, g1, phase) = self.gravity;
        g0 + g1 * ComplexField::sin(phase + q)
    }

    /// One tick of `h` s under the held voltage (module docs); the measurements after it.
    pub fn step(&self, s: &mut ExactJointState, h: f32) -> MotorIdInputs {
        let (r, l) = (self.resistance, self.inductance);
        let (ke, n) = (self.back_emf_constant, self.gear_ratio);
        let a = ComplexField::exp(-h * r / l);
        let i_inf = (s.voltage - ke * n * s.velocity) / r;
        let i_mean = i_inf + (s.current - i_inf) * (1.0 - a) * l / (r * h);
        let w = s.velocity;
        let sgn = if w > 0.0 {
            1.0
        } else if w < 0.0 {
            -1.0
        } else {
            0.0
        };
        let torque = n * self.torque_constant * i_mean
            - self.gravity_at(s.position)
            - self.coulomb * sgn
            - self.viscous * w;
        let dw = torque / self.inertia * h;
        s.position += (w + 0.5 * dw) * h;
        s.velocity += dw;
        s.current = i_inf + (s.current - i_inf) * a;
        MotorIdInputs {
            position: s.position,
            velocity: s.velocity,
            current: s.current,
            voltage: s.voltage,
            gravity: self.gravity_at(s.position),
            temperature: None,
        }
    }

    /// The loops under the identification's command `c` (module docs), `nkt0` the nominal
    /// `N Kt0` (N m/A): sets the voltage for the next tick.
    pub fn control(&self, s: &mut ExactJointState, c: &MotorIdCommand, nkt0: f32, h: f32) {
        let (w, q) = (s.velocity, s.position);
        let ff = c.setpoint.torque / nkt0;
        let i_ref = match c.mode {
            Mode::Current => c.setpoint.current,
            Mode::Velocity => 20.0 * (c.setpoint.velocity - w) + ff,
            Mode::Position => 200.0 * (c.setpoint.position - q) - 20.0 * w + ff,
            _ => 0.0,
        };
        let (r, l) = (self.resistance, self.inductance);
        let e = i_ref - s.current;
        s.integral += 0.5 * e * h / (l / r);
        s.voltage =
            5.0 * (e + s.integral) + r * i_ref + self.back_emf_constant * self.gear_ratio * w;
    }
}
