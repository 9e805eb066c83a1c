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
//!
//! Evaluation: each quantity is held for both joints in one SIMD pair (`wide::f64x2`), so the
//! two armatures and bristles are computed side by side. The arm's trigonometry is advanced
//! from the tick's base configuration by the addition formulas, not recomputed per stage.
//! The common plant (no roll-off, cogging, stop or thermal model) integrates each tick first
//! with a stage that holds no call or branch. If a joint met the Stribeck region on the way,
//! the tick is integrated again by the general stage, which gives the same result bit for
//! bit wherever the first applies. A tick is bound by the latency of its stages, each waiting
//! on the previous one's speeds (criterion: about 275 ns for 16 stages on the machine of the
//! README).
//!
//! This module holds [`ArmPlant`] and its stages; the pair lanes, the trigonometry advance,
//! the per-joint effects and the LuGre equations live in the sibling modules `lanes`, `base`,
//! `joint` and [`super::friction`].

use super::bridge::{after_tick, armature_voltage};
use super::dynamics;
use firmware_core::arm::Arm;
use firmware_core::joint::Joint;

use super::base::{Base, vector};
use super::friction::{LugreModel, LugreTerms, NEGLIGIBLE_EXPONENT, far_rate, stribeck_square};
use super::joint::JointModel;
use super::lanes::{Lanes, Pair, Seen, State};

pub use super::joint::{Cogging, HardStop, JointPlant, Thermal};

#[cfg(test)]
mod tests;

/// Number of state variables.
pub const N_STATE: usize = 10;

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
    joints: [JointModel; 2],
    lanes: Lanes,
    x: State,
    base: Base,
    substeps: u32,
    h: f64,
    last_substeps: u32,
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
        let j = joints.map(|p| JointModel::new(&p));
        let x = State {
            q: Pair::ZERO,
            w: Pair::ZERO,
            i: Pair::ZERO,
            z: Pair::ZERO,
            t: Pair::from(j.map(|j| j.thermal.map_or(25.0, |t| t.ambient))),
        };
        Ok(Self {
            arm,
            lanes: Lanes::new(joints, &j),
            joints: j,
            x,
            base: Base::of(Pair::ZERO),
            substeps: substeps.max(1),
            h,
            last_substeps: 0,
        })
    }

    /// Set joint angles and speeds (rad, rad/s); currents and bristles at zero.
    pub fn set_state(&mut self, q: [f64; 2], w: [f64; 2]) {
        self.x.q = Pair::from(q);
        self.x.w = Pair::from(w);
        self.x.i = Pair::ZERO;
        self.x.z = Pair::ZERO;
        self.base = Base::of(self.x.q);
    }

    /// The arm model including reflected rotor inertia.
    pub fn arm(&self) -> &Arm<f64> {
        &self.arm
    }

    /// Raw state `[q1, q2, w1, w2, i1, i2, z1, z2, T1, T2]`.
    pub fn state(&self) -> [f64; N_STATE] {
        let x = &self.x;
        let mut s = [0.0; N_STATE];
        for (k, p) in [x.q, x.w, x.i, x.z, x.t].iter().enumerate() {
            s[2 * k..2 * k + 2].copy_from_slice(p.as_array());
        }
        s
    }

    /// Substeps used by the last tick.
    pub fn last_substeps(&self) -> u32 {
        self.last_substeps
    }

    /// Joint `j`'s state.
    pub fn joint(&self, j: Joint) -> JointState {
        *j.of(&self.joints())
    }

    /// Both joints' states (one friction evaluation for the two).
    pub fn joints(&self) -> [JointState; 2] {
        let x = &self.x;
        let f = self.friction(x.z, x.w).force();
        let torque = self.lanes.kt_n * x.i;
        [0, 1].map(|j| {
            let lane = |p: Pair| p.as_array()[j];
            JointState {
                q: lane(x.q),
                w: lane(x.w),
                i: lane(x.i),
                z: lane(x.z),
                temperature: lane(x.t),
                friction: lane(f),
                torque: lane(torque),
            }
        })
    }

    /// Joint `j`'s armature current, A.
    pub fn current(&self, j: Joint) -> f64 {
        *j.of(self.x.i.as_array())
    }

    /// Put a hard stop at joint `j` (fault injection: a stall).
    pub fn set_hard_stop(&mut self, j: Joint, stop: HardStop) {
        j.of_mut(&mut self.joints).stop = Some(stop);
        self.lanes.stop = true;
        self.lanes = self.lanes.classified();
    }

    /// Whether joint `j` presses into its hard stop.
    pub fn in_contact(&self, j: Joint) -> bool {
        let js = j.of(&self.joints);
        let q = *j.of(self.x.q.as_array());
        js.stop
            .is_some_and(|s| (q - s.position) * s.direction > 0.0)
    }

    /// Motor shaft angle of joint `j`, rad.
    pub fn motor_angle(&self, j: Joint) -> f64 {
        j.of(&self.joints).n * j.of(self.x.q.as_array())
    }

    /// Bristle rates `a = sigma0 |w| / g(w)` (1/s) of both joints; 0 without friction. Outside
    /// the Stribeck region (`|w/vs|^2 > 40`) with `alpha = 2` this is `sigma0 |w| / Fc` in
    /// three vector operations; elsewhere [`LugreModel::rate`] per joint, out of line.
    #[inline(always)]
    fn bristle_rate(&self, w: Pair) -> Pair {
        let l = &self.lanes;
        if l.alpha2 {
            let far = stribeck_square(w, l.inv_vs)
                .simd_gt(Pair::splat(NEGLIGIBLE_EXPONENT))
                .to_bitmask()
                | l.frictionless;
            if far == 0b11 {
                return self.far_rate(w);
            }
        }
        self.bristle_rates(w)
    }

    /// `a` outside the Stribeck region, `sigma0 |w| / Fc`.
    #[inline(always)]
    fn far_rate(&self, w: Pair) -> Pair {
        far_rate(w, self.lanes.s0_over_fc)
    }

    #[inline(never)]
    fn bristle_rates(&self, w: Pair) -> Pair {
        self.per_bristle(w, LugreModel::rate)
    }

    #[inline(never)]
    fn dampings(&self, w: Pair) -> Pair {
        self.per_bristle(w, LugreModel::damping)
    }

    /// `f(bristle, w_j)` per joint, 0 for a joint without friction.
    fn per_bristle(&self, w: Pair, f: fn(&LugreModel, f64) -> f64) -> Pair {
        let w = w.to_array();
        Pair::from([0, 1].map(|j| self.joints[j].bristle.map_or(0.0, |b| f(&b, w[j]))))
    }

    /// The bristle equations of both joints at `(z, w)`: `dz/dt = w - a z`,
    /// `F = sigma0 z + sigma1(w) dz/dt + sigma2 w`. A joint without friction has `a = 0` and
    /// every sigma 0: F = 0, and its `z` (which then follows `q`) is reset after each tick.
    #[inline(always)]
    fn friction(&self, z: Pair, w: Pair) -> LugreTerms<Pair> {
        let l = &self.lanes;
        let damping = if l.roll_off { self.dampings(w) } else { l.s1 };
        LugreTerms::at(z, w, self.bristle_rate(w), l.s0, l.s2, damping)
    }

    /// The call-free form of [`ArmPlant::friction`] for a [`Lanes::simple`] plant, taking
    /// every joint to be outside the Stribeck region; `near` keeps the smallest `|w/vs|^2`
    /// seen, so that the caller can tell whether that held (it must exceed 40).
    #[inline(always)]
    fn friction_far(&self, z: Pair, w: Pair, near: &mut Pair) -> LugreTerms<Pair> {
        let l = &self.lanes;
        *near = near.min(stribeck_square(w, l.inv_vs));
        LugreTerms::at(z, w, self.far_rate(w), l.s0, l.s2, l.s1)
    }

    /// Cogging and hard-stop torques of both joints, N m (out of line: most plants have
    /// neither).
    #[inline(never)]
    fn disturbances(&self, q: Pair, w: Pair) -> Pair {
        let (q, w) = (q.to_array(), w.to_array());
        Pair::from([0, 1].map(|j| {
            let jt = &self.joints[j];
            jt.cogging_torque(q[j]) + jt.stop_torque(q[j], w[j])
        }))
    }

    /// Winding resistances and temperature rates of both joints.
    #[inline(never)]
    fn thermal(&self, x: &State) -> (Pair, Pair) {
        let (t, i) = (x.t.to_array(), x.i.to_array());
        let [a, b] = [0, 1].map(|j| self.joints[j].thermal(t[j], i[j]));
        (Pair::from([a.0, b.0]), Pair::from([a.1, b.1]))
    }

    /// `dx/dt` for armature voltages `u`, with the arm's trigonometry taken from `base` (the
    /// tick's starting configuration) by the addition formulas. Inlined into the RK4 loop.
    ///
    /// `FAST` is the call-free stage of a [`Lanes::simple`] plant: no branch, so a stage keeps
    /// its values in registers. It assumes every joint outside the Stribeck region and the
    /// configuration within [`Base::NEAR`] of the base, and records in `seen` what it met (the
    /// smallest `|w/vs|^2` and the largest move from the base) for the caller to check; where
    /// both assumptions hold it computes exactly what the general stage does.
    #[inline(always)]
    fn derivative<const FAST: bool>(
        &self,
        x: &State,
        u: Pair,
        base: &Base,
        seen: &mut Seen,
    ) -> State {
        let l = &self.lanes;
        let b = if FAST {
            self.friction_far(x.z, x.w, &mut seen.near)
        } else {
            self.friction(x.z, x.w)
        };
        let mut tau = (l.kt_n * x.i - l.bm * x.w - b.elastic) - b.damping * b.zd;
        if !FAST && (l.cogging || l.stop) {
            tau -= self.disturbances(x.q, x.w);
        }
        let (r, dtemp) = if !FAST && l.thermal {
            self.thermal(x)
        } else {
            (l.r, Pair::ZERO)
        };
        let di = (u - r * x.i - l.ke_n * x.w) * l.inv_l;
        let trig = if FAST {
            let d = x.q - base.q;
            seen.moved = seen.moved.max(d.abs());
            base.near(d)
        } else {
            base.at(x.q)
        };
        let qdd = dynamics::forward_dynamics_at(&self.arm, &trig, &vector(x.w), &vector(tau));
        State {
            q: x.w,
            w: Pair::from([qdd.x, qdd.y]),
            i: di,
            z: b.zd,
            t: dtemp,
        }
    }

    /// `n` RK4 steps of `dt` from `x` under `u`.
    #[inline(always)]
    fn integrate<const FAST: bool>(
        &self,
        mut x: State,
        u: Pair,
        base: &Base,
        n: u32,
        dt: f64,
        seen: &mut Seen,
    ) -> State {
        let (half, sixth) = (0.5 * dt, dt / 6.0);
        for _ in 0..n {
            // x + dt/6 (k1 + 2 k2 + 2 k3 + k4), summed left to right as written
            let k = self.derivative::<FAST>(&x, u, base, seen);
            let mut sum = k;
            let k = self.derivative::<FAST>(&x.axpy(half, &k), u, base, seen);
            // 2 k as k + k: exact, like the multiplication, and on the adders
            sum = sum.plus(&k.plus(&k));
            let k = self.derivative::<FAST>(&x.axpy(half, &k), u, base, seen);
            sum = sum.plus(&k.plus(&k));
            let k = self.derivative::<FAST>(&x.axpy(dt, &k), u, base, seen);
            x = x.axpy(sixth, &sum.plus(&k));
        }
        x
    }

    /// Advance one control tick. `u[j]` is joint `j`'s armature voltage (V) held over the
    /// tick (a bridge switching or braking), or `None` for a bridge with every switch off: the
    /// body diodes of [`super::bridge`] then decide.
    ///
    /// A plant without roll-off, cogging, stop or thermal model integrates the tick with the
    /// call-free stage first and keeps the result if no stage met the Stribeck region or moved
    /// more than 1e-4 rad from the tick's base (the result is then the general stage's, bit for
    /// bit); otherwise it integrates the tick again with the general stage.
    pub fn step(&mut self, u_in: [Option<f64>; 2], bus_voltage: f64) {
        let i0 = self.x.i.to_array();
        let (w0, ke_n) = (self.x.w.to_array(), self.lanes.ke_n.to_array());
        let e0 = [0, 1].map(|j| ke_n[j] * w0[j]);
        let u = Pair::from([0, 1].map(|j| armature_voltage(u_in[j], bus_voltage, i0[j], e0[j])));
        let [a1, a2] = self.bristle_rate(self.x.w).to_array();
        let a = a1.max(a2);
        self.base = self.base.moved_to(self.x.q);
        let n = self.substeps.max((2.0 * a * self.h).ceil().min(1e4) as u32);
        self.last_substeps = n;
        let dt = self.h / f64::from(n);
        // a joint already in the Stribeck region would send the call-free tick back: skip it
        let mut seen = Seen {
            near: stribeck_square(self.x.w, self.lanes.inv_vs),
            ..Seen::default()
        };
        let fast = if self.lanes.simple && seen.held(self.lanes.frictionless) {
            let x = self.integrate::<true>(self.x, u, &self.base, n, dt, &mut seen);
            seen.held(self.lanes.frictionless).then_some(x)
        } else {
            None
        };
        self.x = fast
            .unwrap_or_else(|| self.integrate::<false>(self.x, u, &self.base, n, dt, &mut seen));
        self.x.z *= self.lanes.friction;
        let i = self.x.i.to_array();
        self.x.i = Pair::from([0, 1].map(|j| after_tick(u_in[j], bus_voltage, i0[j], e0[j], i[j])));
    }
}
