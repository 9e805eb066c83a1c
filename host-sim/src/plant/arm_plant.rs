//! The simulated servo arm: two DC motors with gearboxes driving the two-link arm, LuGre joint
//! friction, optional cogging, winding temperature and hard stops, all in one ODE integrated by
//! fixed-step RK4 with an integer number of substeps per control tick.
//!
//! State per joint `j`: `q_j, w_j` (joint angle and speed), `i_j` (armature current), `z_j`
//! (bristle deflection), `T_j` (winding temperature). With armature voltages `u_j` held over
//! the tick:
//!
//! ```text
//! (D(q) + diag(N^2 Jm)) qdd + C(q, qd) qd + g(q) = tau_m - N^2 bm qd - F(z, qd) - N tau_cog - tau_stop
//! tau_m   = N Kt i
//! L di/dt = u - R(T) i - Ke N w,        R(T) = R0 (1 + alpha (T - T_amb))
//! dz/dt   = w - sigma0 |w| / g(w) z,    F = sigma0 z + sigma1(w) dz/dt + sigma2 w
//! C_th dT/dt = R(T) i^2 - (T - T_amb) / R_th
//! tau_cog = A sin(P theta_m + phase),   theta_m = N q       (motor shaft)
//! ```
//!
//! The bristle equation is stiff (`a = sigma0 |w| / g(w)` reaches 3.5e4 /s at 1 rad/s with the
//! `stiff` set): RK4 is stable for `a dt < 2.78` and accurate well below it, so each tick uses
//! `max(substeps, ceil(2 a_max h))` substeps, keeping `a dt <= 0.5` whatever the speed.

use firmware_core::arm::{Arm, Trig};
use firmware_core::friction::lugre::LugreParams;
use firmware_core::motor::MotorParams;
use nalgebra::Vector2;

/// Number of state variables.
pub const N_STATE: usize = 10;

/// Cogging torque on a motor shaft, `A sin(P theta_m + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Cogging {
    /// Amplitude A, N m (motor side).
    pub amplitude: f64,
    /// Cycles per motor revolution P.
    pub poles: f64,
    /// Phase, rad.
    #[serde(default)]
    pub phase: f64,
}

/// Winding thermal model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Thermal {
    /// Winding-to-ambient thermal resistance, K/W.
    pub resistance: f64,
    /// Winding heat capacity, J/K.
    pub capacitance: f64,
    /// Ambient temperature, °C.
    #[serde(default = "ambient")]
    pub ambient: f64,
    /// Temperature coefficient of the winding resistance, 1/K (copper: 0.00393).
    #[serde(default = "copper")]
    pub alpha: f64,
}

fn ambient() -> f64 {
    25.0
}
fn copper() -> f64 {
    0.00393
}

/// A hard stop at a joint: a stiff spring-damper beyond `position`, on the side of `direction`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct HardStop {
    /// Joint angle of the stop, rad.
    pub position: f64,
    /// +1: blocks motion above `position`; -1: below.
    pub direction: f64,
    /// Contact stiffness, N m/rad.
    #[serde(default = "stop_stiffness")]
    pub stiffness: f64,
    /// Contact damping, N m s/rad.
    #[serde(default = "stop_damping")]
    pub damping: f64,
}

fn stop_stiffness() -> f64 {
    1e5
}
fn stop_damping() -> f64 {
    1e3
}

/// Per-joint plant parameters besides the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointPlant {
    /// Motor and gearbox.
    pub motor: MotorParams,
    /// Joint friction (truth model), if any.
    pub friction: Option<LugreParams>,
    /// Cogging, if any.
    pub cogging: Option<Cogging>,
    /// Thermal model, if any (otherwise R stays at its nominal value).
    pub thermal: Option<Thermal>,
    /// Hard stop, if any.
    pub hard_stop: Option<HardStop>,
}

/// Continuous-time parameters of one joint, in f64.
#[derive(Debug, Clone, Copy)]
struct Joint {
    n: f64,
    kt: f64,
    ke: f64,
    r: f64,
    bm_joint: f64,
    friction: Option<[f64; 7]>, // sigma0, sigma1, sigma2, fc, fs, vs, alpha
    vd: Option<f64>,
    cogging: Option<Cogging>,
    thermal: Option<Thermal>,
    stop: Option<HardStop>,
    inv_l: f64,
    inv_vs: f64,
    s0_over_fc: f64,
}

impl Joint {
    fn new(p: &JointPlant) -> Self {
        let m = &p.motor;
        let n = f64::from(m.gear_ratio);
        Self {
            n,
            kt: f64::from(m.torque_constant),
            ke: f64::from(m.back_emf_constant),
            r: f64::from(m.resistance),
            bm_joint: n * n * f64::from(m.viscous_friction),
            friction: p.friction.map(|f| {
                let c = f.curve;
                [
                    f.sigma0,
                    f.sigma1,
                    f.sigma2,
                    c.coulomb,
                    c.stiction,
                    c.stribeck_velocity,
                    c.alpha,
                ]
                .map(f64::from)
            }),
            vd: p.friction.and_then(|f| f.damping_velocity).map(f64::from),
            cogging: p.cogging,
            thermal: p.thermal,
            stop: p.hard_stop,
            inv_l: 1.0 / f64::from(m.inductance),
            inv_vs: p
                .friction
                .map_or(0.0, |f| 1.0 / f64::from(f.curve.stribeck_velocity)),
            s0_over_fc: p
                .friction
                .map_or(0.0, |f| f64::from(f.sigma0) / f64::from(f.curve.coulomb)),
        }
    }

    /// `(dz/dt, F, a)` at `(z, w)`.
    #[inline]
    fn friction(&self, z: f64, w: f64) -> (f64, f64, f64) {
        match self.friction {
            None => (0.0, 0.0, 0.0),
            Some([s0, s1, s2, fc, fs, _, alpha]) => {
                let r = (w * self.inv_vs).abs();
                let e = if alpha == 2.0 { r * r } else { r.powf(alpha) };
                // exp(-40) is below f64 resolution relative to Fc: skip the exponential
                let a = if e > 40.0 {
                    self.s0_over_fc * w.abs()
                } else {
                    s0 * w.abs() / (fc + (fs - fc) * (-e).exp())
                };
                let zd = w - a * z;
                // the same for the damping roll-off: sigma1 e^-40 is ~1e-15 N m s/rad
                let s1 = self.vd.map_or(s1, |vd| {
                    let r2 = (w / vd) * (w / vd);
                    if r2 > 40.0 { 0.0 } else { s1 * (-r2).exp() }
                });
                (zd, s0 * z + s1 * zd + s2 * w, a)
            }
        }
    }

    fn resistance(&self, temperature: f64) -> f64 {
        self.thermal.map_or(self.r, |t| {
            self.r * (1.0 + t.alpha * (temperature - t.ambient))
        })
    }
}

/// Joint-side view of the plant state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Angle, rad.
    pub q: f64,
    /// Speed, rad/s.
    pub w: f64,
    /// Armature current, A.
    pub i: f64,
    /// Bristle deflection, rad.
    pub z: f64,
    /// Winding temperature, °C.
    pub temperature: f64,
    /// Friction torque at this state, N m.
    pub friction: f64,
    /// Motor torque `N Kt i`, N m.
    pub torque: f64,
}

/// The two-joint servo arm plant.
#[derive(Debug, Clone)]
pub struct ArmPlant {
    arm: Arm<f64>,
    joints: [Joint; 2],
    /// `[q1, q2, w1, w2, i1, i2, z1, z2, T1, T2]`
    x: [f64; N_STATE],
    substeps: u32,
    h: f64,
    last_substeps: u32,
}

type State = [f64; N_STATE];

#[inline]
fn axpy(x: &State, a: f64, k: &State) -> State {
    let mut y = *x;
    for (yi, ki) in y.iter_mut().zip(k) {
        *yi += a * ki;
    }
    y
}

impl ArmPlant {
    /// The plant for `arm` (without motors) and the two joints, at control tick `h` (s) with
    /// `substeps` RK4 steps per tick (at least).
    pub fn new(
        arm: &Arm<f64>,
        joints: &[JointPlant; 2],
        h: f64,
        substeps: u32,
    ) -> Result<Self, String> {
        let reflected = joints.map(|j| f64::from(j.motor.reflected_inertia()));
        let arm = arm
            .with_reflected_inertia(reflected)
            .map_err(|e| e.to_string())?;
        let j = [Joint::new(&joints[0]), Joint::new(&joints[1])];
        let mut x = [0.0; N_STATE];
        x[8] = j[0].thermal.map_or(25.0, |t| t.ambient);
        x[9] = j[1].thermal.map_or(25.0, |t| t.ambient);
        Ok(Self {
            arm,
            joints: j,
            x,
            substeps: substeps.max(1),
            h,
            last_substeps: 0,
        })
    }

    /// Set joint angles and speeds (rad, rad/s); currents and bristles at zero.
    pub fn set_state(&mut self, q: [f64; 2], w: [f64; 2]) {
        self.x[..4].copy_from_slice(&[q[0], q[1], w[0], w[1]]);
        self.x[4..8].fill(0.0);
    }

    /// The arm model including reflected rotor inertia.
    pub fn arm(&self) -> &Arm<f64> {
        &self.arm
    }

    /// Raw state `[q1, q2, w1, w2, i1, i2, z1, z2, T1, T2]`.
    pub fn state(&self) -> &[f64; N_STATE] {
        &self.x
    }

    /// Substeps used by the last tick.
    pub fn last_substeps(&self) -> u32 {
        self.last_substeps
    }

    /// Joint `j`'s state.
    pub fn joint(&self, j: usize) -> JointState {
        let x = &self.x;
        let jt = &self.joints[j];
        let (_, f, _) = jt.friction(x[6 + j], x[2 + j]);
        JointState {
            q: x[j],
            w: x[2 + j],
            i: x[4 + j],
            z: x[6 + j],
            temperature: x[8 + j],
            friction: f,
            torque: jt.n * jt.kt * x[4 + j],
        }
    }

    /// Put a hard stop at joint `j` (fault injection: a stall).
    pub fn set_hard_stop(&mut self, j: usize, stop: HardStop) {
        self.joints[j].stop = Some(stop);
    }

    /// Motor shaft angle of joint `j`, rad.
    pub fn motor_angle(&self, j: usize) -> f64 {
        self.joints[j].n * self.x[j]
    }

    /// `dx/dt` for armature voltages `u`, with the arm's trigonometry taken from `base` (the
    /// tick's starting configuration) by the addition formulas; also the largest bristle rate.
    fn derivative(
        &self,
        x: &State,
        u: &[f64; 2],
        base: &(Vector2<f64>, Trig<f64>),
    ) -> (State, f64) {
        let mut dx = [0.0; N_STATE];
        let mut tau = [0.0; 2];
        let mut a_max = 0.0f64;
        for j in 0..2 {
            let jt = &self.joints[j];
            let w = x[2 + j];
            let (zd, f, a) = jt.friction(x[6 + j], w);
            a_max = a_max.max(a);
            let mut t = jt.n * jt.kt * x[4 + j] - jt.bm_joint * w - f;
            if let Some(c) = jt.cogging {
                t -= jt.n * c.amplitude * (c.poles * jt.n * x[j] + c.phase).sin();
            }
            if let Some(s) = jt.stop {
                let pen = (x[j] - s.position) * s.direction;
                if pen > 0.0 {
                    t -= s.direction * (s.stiffness * pen + (s.damping * w * s.direction).max(0.0));
                }
            }
            tau[j] = t;
            let r = jt.resistance(x[8 + j]);
            dx[4 + j] = (u[j] - r * x[4 + j] - jt.ke * jt.n * w) * jt.inv_l;
            dx[6 + j] = zd;
            dx[8 + j] = jt.thermal.map_or(0.0, |th| {
                (r * x[4 + j] * x[4 + j] - (x[8 + j] - th.ambient) / th.resistance) / th.capacitance
            });
        }
        let q = Vector2::new(x[0], x[1]);
        let qd = Vector2::new(x[2], x[3]);
        let d = q - base.0;
        let trig = if d.amax() <= 1e-2 {
            base.1.advanced(&d)
        } else {
            Trig::of(&q)
        };
        let qdd = self
            .arm
            .forward_dynamics_at(&trig, &qd, &Vector2::new(tau[0], tau[1]));
        dx[0] = x[2];
        dx[1] = x[3];
        dx[2] = qdd.x;
        dx[3] = qdd.y;
        (dx, a_max)
    }

    /// Advance one control tick. `u[j]` is joint `j`'s armature voltage (V) held over the
    /// tick, or `None` for a bridge with every switch off: the current then freewheels through
    /// the diodes against the bus (`u = -sgn(i) V_bus`) until it reaches zero and stays there.
    pub fn step(&mut self, u: [Option<f64>; 2], bus_voltage: f64) {
        let i0 = [self.x[4], self.x[5]];
        let off = [u[0].is_none(), u[1].is_none()];
        let u = [0, 1].map(|j| match u[j] {
            Some(v) => v,
            // open circuit: hold i = 0 against the back-EMF (below the bus voltage)
            None if i0[j] == 0.0 => {
                let jt = &self.joints[j];
                jt.ke * jt.n * self.x[2 + j]
            }
            None => -i0[j].signum() * bus_voltage,
        });
        let a = (0..2)
            .map(|j| self.joints[j].friction(self.x[6 + j], self.x[2 + j]).2)
            .fold(0.0, f64::max);
        let q0 = Vector2::new(self.x[0], self.x[1]);
        let base = (q0, Trig::of(&q0));
        let n = self.substeps.max((2.0 * a * self.h).ceil().min(1e4) as u32);
        self.last_substeps = n;
        let dt = self.h / f64::from(n);
        for _ in 0..n {
            let x = self.x;
            let (k1, _) = self.derivative(&x, &u, &base);
            let (k2, _) = self.derivative(&axpy(&x, 0.5 * dt, &k1), &u, &base);
            let (k3, _) = self.derivative(&axpy(&x, 0.5 * dt, &k2), &u, &base);
            let (k4, _) = self.derivative(&axpy(&x, dt, &k3), &u, &base);
            for i in 0..N_STATE {
                self.x[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        for j in 0..2 {
            // a freewheeling current that reached or crossed zero stays there (the diodes block)
            if off[j] && (i0[j] == 0.0 || self.x[4 + j].signum() != i0[j].signum()) {
                self.x[4 + j] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant(friction: Option<LugreParams>, h: f64, substeps: u32) -> ArmPlant {
        let motor = MotorParams::SPEC_DEFAULT;
        let j = JointPlant {
            motor,
            friction,
            cogging: None,
            thermal: None,
            hard_stop: None,
        };
        let mut p = ArmPlant::new(&Arm::paper(), &[j, j], h, substeps).unwrap();
        p.set_state([0.5, 0.3], [0.4, -0.3]);
        p
    }

    fn run(p: &mut ArmPlant, ticks: usize) -> [f64; 6] {
        for _ in 0..ticks {
            p.step([Some(12.0), Some(-6.0)], 48.0);
        }
        let x = p.state();
        [x[0], x[1], x[2], x[3], x[4], x[5]]
    }

    fn err(a: &[f64; 6], b: &[f64; 6]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    /// Step halving against a 256-substep reference over 0.2 s of open-loop motion (12 V and
    /// -6 V on the armatures, paper friction): RK4's global error falls 16x per halving
    /// (accepted: 12..20). A 2 ms tick (h/τe = 0.86 at one substep) so that truncation, not
    /// rounding, dominates; at the real 50 µs tick the error is already ~1e-13.
    #[test]
    fn rk4_converges_at_fourth_order() {
        let (h, ticks) = (2e-3, 100);
        let reference = run(&mut plant(Some(LugreParams::PAPER_JOINT), h, 256), ticks);
        let e: Vec<f64> = [1, 2, 4, 8]
            .iter()
            .map(|&n| {
                err(
                    &run(&mut plant(Some(LugreParams::PAPER_JOINT), h, n), ticks),
                    &reference,
                )
            })
            .collect();
        for w in e.windows(2) {
            let ratio = w[0] / w[1];
            assert!((12.0..20.0).contains(&ratio), "errors {e:?}");
        }
    }

    /// The stiff set: the substep count rises with the bristle rate (a dt <= 0.5), and the
    /// default 4 substeps agree with a 64-substep reference to 1e-9.
    #[test]
    fn stiff_friction_is_stable_and_accurate() {
        let stiff = Some(LugreParams::stiff_joint(10.0));
        let (h, ticks) = (50e-6, 4000);
        let reference = run(&mut plant(stiff, h, 64), ticks);
        let mut p = plant(stiff, h, 4);
        let x = run(&mut p, ticks);
        assert!(err(&x, &reference) < 1e-9, "{:e}", err(&x, &reference));
        assert!(x.iter().all(|v| v.is_finite()));
        // at 0.4 rad/s: a = 1e4 · 0.4 / 0.285 = 1.4e4 /s, 2 a h = 1.4: 4 substeps suffice;
        // at 10 rad/s the plant takes ceil(2 a h) = 36
        let mut fast = plant(stiff, h, 4);
        fast.set_state([0.5, 0.3], [10.0, 0.0]);
        fast.step([Some(0.0), Some(0.0)], 48.0);
        assert_eq!(fast.last_substeps(), 36);
    }
}

#[cfg(test)]
mod thermal_and_cogging {
    use super::*;

    /// Joint 1 stalled against a hard stop at q = 0 with 6 V on its armature: the current
    /// settles to u / R(T) and the winding to the fixed point
    /// `T - T_a = R_th u^2 / (R0 (1 + alpha (T - T_a)))`, solved here by Newton's method.
    #[test]
    fn winding_heats_to_the_analytic_steady_state() {
        let motor = MotorParams::SPEC_DEFAULT;
        let th = Thermal {
            resistance: 2.0,
            capacitance: 0.5,
            ambient: 25.0,
            alpha: 0.00393,
        };
        let stop = HardStop {
            position: 0.0,
            direction: 1.0,
            stiffness: 1e5,
            damping: 1e3,
        };
        let j1 = JointPlant {
            motor,
            friction: None,
            cogging: None,
            thermal: Some(th),
            hard_stop: Some(stop),
        };
        let j2 = JointPlant {
            thermal: None,
            hard_stop: None,
            ..j1
        };
        let mut p = ArmPlant::new(&Arm::paper(), &[j1, j2], 1e-3, 4).unwrap();
        for _ in 0..8000 {
            p.step([Some(6.0), Some(0.0)], 48.0);
        }
        let (u, r0) = (6.0f64, f64::from(motor.resistance));
        let mut d = 0.0f64; // T - T_a
        for _ in 0..50 {
            let f = d - th.resistance * u * u / (r0 * (1.0 + th.alpha * d));
            let df = 1.0 + th.resistance * u * u * th.alpha / (r0 * (1.0 + th.alpha * d).powi(2));
            d -= f / df;
        }
        let s = p.joint(0);
        // 8 s = 8 thermal time constants: within e^-8 = 3e-4 of the steady state
        assert!(
            (s.temperature - 25.0 - d).abs() < 1e-3 * d,
            "T = {}, expected {}",
            s.temperature,
            25.0 + d
        );
        assert!(
            (s.i - u / (r0 * (1.0 + th.alpha * d))).abs() < 1e-3,
            "i = {}",
            s.i
        );
        assert!(s.q.abs() < 1e-2, "the stop holds: q = {}", s.q);
    }

    /// Cogging on the motor shaft, `A sin(P theta_m + phase)` with `theta_m = N q`, reaches the
    /// joint as `N A sin(...)`: the plant's acceleration differs from the cogging-free plant's by
    /// exactly `D^-1` of that torque on both joints.
    #[test]
    fn cogging_torque_appears_at_the_joint() {
        let motor = MotorParams::SPEC_DEFAULT;
        let cog = Cogging {
            amplitude: 0.01,
            poles: 6.0,
            phase: 0.3,
        };
        let j = JointPlant {
            motor,
            friction: None,
            cogging: Some(cog),
            thermal: None,
            hard_stop: None,
        };
        let p = ArmPlant::new(&Arm::paper(), &[j, j], 1e-3, 4).unwrap();
        let none = ArmPlant::new(
            &Arm::paper(),
            &[JointPlant { cogging: None, ..j }; 2],
            1e-3,
            4,
        )
        .unwrap();
        let x = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 25.0, 25.0];
        let q0 = Vector2::new(0.01, 0.0);
        let base = (q0, Trig::of(&q0));
        let (a, _) = p.derivative(&x, &[0.0, 0.0], &base);
        let (b, _) = none.derivative(&x, &[0.0, 0.0], &base);
        // the difference in joint acceleration is D^-1 [-N A sin(P N q), 0]
        let tau = Vector2::new(
            -100.0 * 0.01 * (6.0 * 100.0 * 0.01f64 + 0.3).sin(),
            -100.0 * 0.01 * 0.3f64.sin(),
        );
        let qdd = p.arm().forward_dynamics(&q0, &Vector2::zeros(), &tau)
            - p.arm()
                .forward_dynamics(&q0, &Vector2::zeros(), &Vector2::zeros());
        assert!((a[2] - b[2] - qdd.x).abs() < 1e-12 && (a[3] - b[3] - qdd.y).abs() < 1e-12);
    }
}
