//! The simulated servo arm: two DC motors with gearboxes driving the two-link arm, LuGre joint
//! friction, optional cogging, winding temperature and hard stops, all in one ODE integrated by
//! RK4 with an integer number of equal substeps per control tick, chosen tick by tick.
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
//! **Substeps.** A tick of `h` takes `n` RK4 steps of `dt = h / n`:
//!
//! - at least `substeps` ([`ArmPlant::new`]);
//! - the bristle rule: the bristle equation is stiff (`a = sigma0 |w| / g(w)` reaches 3.5e4 /s
//!   at 1 rad/s with the `stiff` set), and RK4 is stable for `a dt < 2.78` and accurate well
//!   below it, so `n >= ceil(2 a h)` with `a` at the tick's start: `a dt <= 0.5`;
//! - with a tolerance ([`ArmPlant::with_tolerance`], the runner's `simulation.tolerance`),
//!   also by accuracy. A tick where a joint with friction or a stop may reverse (its speed `w`
//!   and `w + 2 h dw/dt` differ in sign, or one is 0: the kink of `|w|` in the LuGre rate and
//!   of the stop's damper) takes at least [`REVERSAL_SUBSTEPS`], and so does a tick where a
//!   joint is in, or within `2 h |w|` of, its hard stop (the stop's piecewise force). Then the
//!   tick is integrated and its error estimated; while the estimate exceeds the tolerance the
//!   tick is integrated again from its start with `n <- max(n + 1, ceil(1.2 n (e / tol)^(1/3)))`
//!   (at most [`MAX_SUBSTEPS`]).
//!
//! The estimate is embedded and costs no derivative evaluation: each RK4 step's result
//! `x1 = x0 + dt/6 (k1 + 2 k2 + 2 k3 + k4)` is compared with the third-order
//! `x0 + dt/6 (k1 + 2 k2 + 2 k3 + k5)`, `k5 = f(x1)` (the weights `(1/6, 1/3, 1/3, 0, 1/6)`
//! satisfy the four conditions of order 3), i.e. `x1 - x1* = dt/6 (k4 - k5)`, and `k5` is the
//! next step's `k1`. The tick's last `k5` is kept and is the next tick's `k1` (its `di/dt`
//! recomputed under the new voltage; discarded when the bridge changed the current, the base
//! trigonometry was recomputed or advanced beyond the two-term series, or the plant was
//! changed: the first stage is then exactly the one computed afresh), so a tick of `n`
//! substeps evaluates `4 n` derivatives as before. The error of a tick, in rad, is the sum over its steps of
//! `max(|dq|, h |dw|)`, its largest joint taken: `h dw` is the angle a speed error moves in one
//! tick, so errors in angle and speed add up alike over a run. The estimate is of the third-order
//! solution's error, above RK4's own. Every choice depends on the plant's state only (and the
//! voltages), so a run is reproducible bit for bit; without a tolerance (infinite) the count is
//! `max(substeps, ceil(2 a h))` as before adaptation, and the plant's results are those of
//! fixed-step RK4 at that count (with a hard stop, its steps split as below).
//!
//! **Hard stops.** The stop's force `k p + max(c w d, 0)` for penetration `p > 0` (0 off
//! contact) jumps at contact and bends where the damper engages; an RK4 step across either is
//! only first-order accurate. A step in which a stop's force changes piece is split there: the
//! crossing is bracketed by regula falsi on the step's fraction, the step goes to the bracket's
//! near end, across it in one short step, and on.
//!
//! Evaluation: each quantity is held for both joints in one SIMD pair (`wide::f64x2`), so the
//! two armatures and bristles are computed side by side. The arm's trigonometry is advanced
//! from the tick's base configuration by the addition formulas, not recomputed per stage.
//! The common plant (no roll-off, cogging, stop or thermal model) integrates each tick first
//! with a stage that holds no call or branch. If a joint met the Stribeck region on the way,
//! the tick is integrated again by the general stage, which gives the same result bit for
//! bit wherever the first applies. A tick is bound by the latency of its stages, each waiting
//! on the previous one's speeds.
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

pub use super::joint::{
    Cogging, CoggingHarmonic, Compliance, HardStop, JointPlant, MAX_HARMONICS, Thermal,
};

#[cfg(test)]
mod tests;

/// Number of state variables.
pub const N_STATE: usize = 10;

/// The default tolerance of the adaptive substeps (the scenario's `simulation.tolerance`), rad
/// per tick: every shipped scenario then stays within 1e-8 rad of a 16-substep plant.
pub const DEFAULT_TOLERANCE: f64 = 1e-14;

/// Least substeps of an adaptive tick in which a joint may reverse or meets its hard stop.
pub const REVERSAL_SUBSTEPS: u32 = 8;

/// Most substeps of a tick.
pub const MAX_SUBSTEPS: u32 = 10_000;

/// One tick integrated: the state at its end, the derivative there (under the tick's
/// voltages) and the substeps taken.
#[derive(Debug, Clone, Copy)]
struct Tick {
    x: State,
    k: State,
    n: u32,
}

/// Joint-side view of the plant state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// Angle, rad (the link's where the joint is compliant).
    pub q: f64,
    /// Speed, rad/s (the link's where the joint is compliant).
    pub w: f64,
    /// Motor-side angle, motor angle / N, rad (`q` on a rigid joint).
    pub qm: f64,
    /// Motor-side speed, rad/s (`w` on a rigid joint).
    pub wm: f64,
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
    /// Error tolerance of a tick, rad; infinite: substeps by count only.
    tolerance: f64,
    h: f64,
    last_substeps: u32,
    /// `dx/dt` at the current state under the last tick's voltages, when it may serve as the
    /// next tick's first stage.
    ahead: Option<State>,
    /// The last tick's armature inputs and bus voltage, as [`ArmPlant::step`] got them.
    last_input: ([Option<f64>; 2], f64),
    /// Least substeps a tick takes for the compliant joints' stability (1 without).
    compliance_floor: u32,
}

impl ArmPlant {
    /// Most regula-falsi steps locating where a stop's force changes piece.
    const SPLIT_ITERATIONS: u32 = 4;

    /// Most pieces a step with a hard stop is split into.
    const SPLIT_PIECES: u32 = 4;

    /// The plant for `arm` (without motors) and the two joints, at control tick `h` (s) with
    /// `substeps` RK4 steps per tick, more when the bristle rule `a dt <= 0.5` demands it
    /// (fixed-step RK4; [`ArmPlant::with_tolerance`] makes `substeps` the least count).
    pub fn new(
        arm: &Arm<f64>,
        joints: &[JointPlant; 2],
        h: f64,
        substeps: u32,
    ) -> Result<Self, String> {
        // a compliant joint's rotor is on the motor side of its spring, not in the link's D
        let reflected = joints.map(|j| match j.compliance {
            None => f64::from(j.motor.reflected_inertia()),
            Some(_) => 0.0,
        });
        let arm = arm
            .with_reflected_inertia(reflected)
            .map_err(|e| e.to_string())?;
        let j = joints.map(|p| JointModel::new(&p));
        let x = State {
            q: Pair::ZERO,
            w: Pair::ZERO,
            ql: Pair::ZERO,
            wl: Pair::ZERO,
            i: Pair::ZERO,
            z: Pair::ZERO,
            t: Pair::from(j.map(|j| j.thermal.map_or(25.0, |t| t.ambient))),
        };
        let compliance_floor = Self::compliance_floor(&arm, joints, h);
        Ok(Self {
            compliance_floor,
            arm,
            lanes: Lanes::new(joints, &j),
            joints: j,
            x,
            base: Base::of(Pair::ZERO),
            substeps: substeps.max(1),
            tolerance: f64::INFINITY,
            h,
            last_substeps: 0,
            ahead: None,
            last_input: ([None; 2], 0.0),
        })
    }

    /// The substeps that keep RK4 well inside its stability limit on the compliant joints:
    /// `n >= h (ω + 2 ζω) / 0.5` with `ω² = k (1/(N² Jm) + 1/J_link)` (SPEC section 8's
    /// resonance, `J_link` the link's smallest diagonal inertia `min D_jj`: the elbow's `p4`,
    /// the shoulder's `p1 - 2|p2|`, a lower bound) and `2 ζω = d (1/(N² Jm) + 1/J_link)`, so
    /// that `|λ| dt <= 0.5` (RK4 is stable to 2.8 on the imaginary axis).
    fn compliance_floor(arm: &Arm<f64>, joints: &[JointPlant; 2], h: f64) -> u32 {
        let p = arm.coefficients();
        let link = [p[0] - 2.0 * p[1].abs(), p[3]];
        let mut n = 1u32;
        for (k, jp) in joints.iter().enumerate() {
            if let Some(c) = jp.compliance {
                let inv = 1.0 / f64::from(jp.motor.reflected_inertia()) + 1.0 / link[k].max(1e-9);
                let rate = (c.stiffness * inv).sqrt() + c.damping * inv;
                n = n.max((2.0 * rate * h).ceil().min(f64::from(MAX_SUBSTEPS)) as u32);
            }
        }
        n
    }

    /// Set the link side of the compliant joints (rad, rad/s) after [`ArmPlant::set_state`]:
    /// a wound-up or moving spring; a rigid joint's entries are ignored.
    pub fn set_link_state(&mut self, ql: [f64; 2], wl: [f64; 2]) {
        self.x.ql = Pair::from(ql) * self.lanes.compliant;
        self.x.wl = Pair::from(wl) * self.lanes.compliant;
        self.base = Base::of(self.link(&self.x).0);
        self.ahead = None;
    }

    /// Joint `j`'s link angle, rad: what a link-side encoder reads (the joint angle of a rigid
    /// joint).
    pub fn link_angle(&self, j: Joint) -> f64 {
        self.joint(j).q
    }

    /// The plant choosing its substeps per tick by accuracy: at least `substeps`, more while a
    /// tick's error estimate exceeds `tolerance` (rad; see the module's doc). An infinite
    /// tolerance, and one that is not a positive number, turn this off.
    pub fn with_tolerance(mut self, tolerance: f64) -> Self {
        self.set_substeps(self.substeps, tolerance);
        self
    }

    /// Change the substep rule from the next tick on: at least `substeps`, and `tolerance`
    /// (rad) as in [`ArmPlant::with_tolerance`] (infinite: fixed count).
    pub fn set_substeps(&mut self, substeps: u32, tolerance: f64) {
        self.substeps = substeps.max(1);
        self.tolerance = if tolerance > 0.0 {
            tolerance
        } else {
            f64::INFINITY
        };
    }

    /// The tolerance of a tick's error estimate, rad (infinite without adaptation).
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// The armature inputs and bus voltage the last tick was given ([`ArmPlant::step`]'s
    /// arguments): what a replay needs.
    pub fn last_input(&self) -> ([Option<f64>; 2], f64) {
        self.last_input
    }

    /// Both joints' hard stops, if any.
    pub fn hard_stops(&self) -> [Option<HardStop>; 2] {
        self.joints.map(|j| j.stop)
    }

    /// Set joint angles and speeds (rad, rad/s); currents and bristles at zero.
    pub fn set_state(&mut self, q: [f64; 2], w: [f64; 2]) {
        self.x.q = Pair::from(q);
        self.x.w = Pair::from(w);
        // the springs start wound up by the gravity torque they hold, k (qm - ql) = g(ql)
        // (evaluated at qm: an error of order (g/k)^2 dg/dq / k, below 1e-8 rad)
        let g = self.arm.gravity(&vector(self.x.q));
        let g = Pair::from([g.x, g.y]);
        let k = self.lanes.stiffness + (Pair::ONE - self.lanes.compliant);
        self.x.ql = (self.x.q - g / k) * self.lanes.compliant;
        self.x.wl = self.x.w * self.lanes.compliant;
        self.x.i = Pair::ZERO;
        self.x.z = Pair::ZERO;
        self.base = Base::of(self.x.q);
        self.ahead = None;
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
        let (lq, lw) = self.link(x);
        [0, 1].map(|j| {
            let lane = |p: Pair| p.as_array()[j];
            JointState {
                q: lane(lq),
                w: lane(lw),
                qm: lane(x.q),
                wm: lane(x.w),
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
        self.ahead = None;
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
        let di = self.armature_rate(x, u, r);
        if !FAST && l.compliance {
            return self.compliant_derivative(x, tau, di, dtemp, b.zd, base);
        }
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
            ql: Pair::ZERO,
            wl: Pair::ZERO,
            i: di,
            z: b.zd,
            t: dtemp,
        }
    }

    /// The link side's angles and speeds: `ql, wl` on a compliant joint, `q, w` on a rigid one.
    #[inline(always)]
    fn link(&self, x: &State) -> (Pair, Pair) {
        let c = self.lanes.compliant;
        let r = Pair::ONE - c;
        (x.q * r + x.ql * c, x.w * r + x.wl * c)
    }

    /// `dx/dt` with compliant joints (SPEC section 8), given the motor side's net torque
    /// `tau` (motor torque less viscous, friction, cogging and stop torques), `di/dt`, `dT/dt`
    /// and `dz/dt`. With the spring torque `s = k (qm - ql) + d (wm - wl)` (0 on a rigid
    /// joint), a compliant joint's motor side is `N² Jm wm' = tau - s` and its link is driven
    /// by `s`; a rigid joint's `tau` drives the arm, whose `D` carries its rotor:
    ///
    /// ```text
    /// D(ql) ql'' + C(ql, wl) wl + g(ql) = [s or tau per joint]
    /// ```
    #[inline(never)]
    fn compliant_derivative(
        &self,
        x: &State,
        tau: Pair,
        di: Pair,
        dtemp: Pair,
        zd: Pair,
        base: &Base,
    ) -> State {
        let l = &self.lanes;
        let c = l.compliant;
        let (lq, lw) = self.link(x);
        let spring = l.stiffness * (x.q - x.ql) + l.damping * (x.w - x.wl);
        let link_tau = tau * (Pair::ONE - c) + spring;
        let qdd =
            dynamics::forward_dynamics_at(&self.arm, &base.at(lq), &vector(lw), &vector(link_tau));
        let qdd = Pair::from([qdd.x, qdd.y]);
        let motor = (tau - spring) * l.inv_rotor;
        State {
            q: x.w,
            w: motor * c + qdd * (Pair::ONE - c),
            ql: x.wl * c,
            wl: qdd * c,
            i: di,
            z: zd,
            t: dtemp,
        }
    }

    /// `di/dt = (u - R i - Ke N w) / L` at `x` with winding resistance `r`, A/s.
    #[inline(always)]
    fn armature_rate(&self, x: &State, u: Pair, r: Pair) -> Pair {
        let l = &self.lanes;
        (u - r * x.i - l.ke_n * x.w) * l.inv_l
    }

    /// One RK4 step of `dt` from `x`, where `dx/dt = k`, under `u`: the state at the end,
    /// `dx/dt` there (`k5`, the next step's `k1`) and the step's error estimate per joint,
    /// `max(|dq|, h |dw|)` with `(dq, dw) = dt/6 (k4 - k5)` (rad).
    #[inline(always)]
    fn rk4<const FAST: bool>(
        &self,
        x: &State,
        k: &State,
        u: Pair,
        base: &Base,
        dt: f64,
        seen: &mut Seen,
    ) -> (State, State, Pair) {
        let (half, sixth) = (0.5 * dt, dt / 6.0);
        // x + dt/6 (k1 + 2 k2 + 2 k3 + k4), summed left to right as written
        let mut sum = *k;
        let k2 = self.derivative::<FAST>(&x.axpy(half, k), u, base, seen);
        // 2 k as k + k: exact, like the multiplication, and on the adders
        sum = sum.plus(&k2.plus(&k2));
        let k3 = self.derivative::<FAST>(&x.axpy(half, &k2), u, base, seen);
        sum = sum.plus(&k3.plus(&k3));
        let k4 = self.derivative::<FAST>(&x.axpy(dt, &k3), u, base, seen);
        let x1 = x.axpy(sixth, &sum.plus(&k4));
        let k5 = self.derivative::<FAST>(&x1, u, base, seen);
        let h = Pair::splat(self.h);
        let mut e = (k4.q - k5.q).abs().max((k4.w - k5.w).abs() * h) * Pair::splat(sixth);
        if !FAST && self.lanes.compliance {
            let link = (k4.ql - k5.ql).abs().max((k4.wl - k5.wl).abs() * h);
            e = e.max(link * Pair::splat(sixth));
        }
        (x1, k5, e)
    }

    /// `n` RK4 steps of `dt` from `x`, where `dx/dt = k`, under `u`: the state at the end,
    /// `dx/dt` there, and the error estimate (rad): the sum of [`ArmPlant::rk4`]'s over the
    /// steps, its larger joint. With a hard stop, a step in which a stop's force changes piece
    /// is split there ([`ArmPlant::split_step`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn integrate<const FAST: bool>(
        &self,
        mut x: State,
        mut k: State,
        u: Pair,
        base: &Base,
        n: u32,
        dt: f64,
        seen: &mut Seen,
    ) -> (State, State, f64) {
        let mut error = Pair::ZERO;
        for _ in 0..n {
            let (x1, k1, e) = if !FAST && self.lanes.stop {
                self.split_step(&x, &k, u, base, dt, seen)
            } else {
                self.rk4::<FAST>(&x, &k, u, base, dt, seen)
            };
            (x, k) = (x1, k1);
            error += e;
        }
        let [e1, e2] = error.to_array();
        (x, k, e1.max(e2))
    }

    /// Where a hard stop's force changes piece between `a` and `b`: for each joint with a stop,
    /// the penetration `p = (q - q_stop) d` (contact for `p > 0`) and, in contact, the speed into
    /// the stop `w d` (the damper pushes for `w d > 0`). Returns the first such quantity that
    /// changes sign, as its values at `a` and `b`.
    fn stop_crossing(&self, a: &State, b: &State) -> Option<(usize, bool)> {
        let (qa, qb, wa, wb) = (
            a.q.to_array(),
            b.q.to_array(),
            a.w.to_array(),
            b.w.to_array(),
        );
        for (j, joint) in self.joints.iter().enumerate() {
            let Some(s) = joint.stop else { continue };
            let (pa, pb) = (
                (qa[j] - s.position) * s.direction,
                (qb[j] - s.position) * s.direction,
            );
            if (pa > 0.0) != (pb > 0.0) {
                return Some((j, true));
            }
            if pa > 0.0 && (wa[j] * s.direction > 0.0) != (wb[j] * s.direction > 0.0) {
                return Some((j, false));
            }
        }
        None
    }

    /// The quantity [`ArmPlant::stop_crossing`] found changing sign, at `x`: joint `j`'s
    /// penetration (`pen`) or speed into its stop.
    fn stop_side(&self, x: &State, (j, pen): (usize, bool)) -> f64 {
        let s = self.joints[j].stop.map_or(HardStop::NONE, |s| s);
        if pen {
            (x.q.to_array()[j] - s.position) * s.direction
        } else {
            x.w.to_array()[j] * s.direction
        }
    }

    /// One RK4 step of `dt` for a plant with hard stops, split where a stop's force changes
    /// piece (contact begins or ends, or the damper engages or lets go: the force or its slope
    /// jumps there, and a step across it is only first-order accurate). The crossing is
    /// bracketed by regula falsi (Illinois) on steps from `x` over a fraction of `dt`, at most
    /// [`ArmPlant::SPLIT_ITERATIONS`] times; the step then goes to the bracket's near end,
    /// across the bracket in one short step, and on from its far end, for at most
    /// [`ArmPlant::SPLIT_PIECES`] crossings a step. Returns what
    /// [`ArmPlant::rk4`] does, the pieces' error estimates summed.
    #[inline(never)]
    fn split_step(
        &self,
        x: &State,
        k: &State,
        u: Pair,
        base: &Base,
        dt: f64,
        seen: &mut Seen,
    ) -> (State, State, Pair) {
        let (mut x, mut k, mut left, mut error) = (*x, *k, dt, Pair::ZERO);
        for _ in 0..Self::SPLIT_PIECES {
            let (x1, k1, e) = self.rk4::<false>(&x, &k, u, base, left, seen);
            let Some(c) = self.stop_crossing(&x, &x1) else {
                return (x1, k1, error + e);
            };
            let g0 = self.stop_side(&x, c);
            let (mut lo, mut g_lo) = (0.0, g0);
            let (mut hi, mut g_hi) = (1.0, self.stop_side(&x1, c));
            let mut before = None;
            let mut side = 0;
            for _ in 0..Self::SPLIT_ITERATIONS {
                let f = lo + (hi - lo) * g_lo / (g_lo - g_hi);
                if !(f > lo && f < hi) {
                    break;
                }
                let step = self.rk4::<false>(&x, &k, u, base, f * left, seen);
                let g = self.stop_side(&step.0, c);
                if (g > 0.0) == (g0 > 0.0) {
                    (lo, g_lo, before) = (f, g, Some(step));
                    // Illinois: halve the end that stayed
                    if side == -1 {
                        g_hi *= 0.5;
                    }
                    side = -1;
                } else {
                    (hi, g_hi) = (f, g);
                    if side == 1 {
                        g_lo *= 0.5;
                    }
                    side = 1;
                }
            }
            // to the last point before the crossing, then over it in a step of the bracket's
            // width, then on
            let (xa, ka, ea) = before.unwrap_or((x, k, Pair::ZERO));
            let (xb, kb, eb) = self.rk4::<false>(&xa, &ka, u, base, (hi - lo) * left, seen);
            (x, k, error) = (xb, kb, error + ea + eb);
            if hi >= 1.0 {
                return (x, k, error);
            }
            left *= 1.0 - hi;
        }
        let (x1, k1, e) = self.rk4::<false>(&x, &k, u, base, left, seen);
        (x1, k1, error + e)
    }

    /// The least substeps the accuracy rule asks of a tick from `x` with `dx/dt = k`:
    /// [`REVERSAL_SUBSTEPS`] where a joint with friction or a hard stop may reverse (`w` and
    /// `w + 2 h dw/dt` differ in sign or one is 0) or is in, or within `2 h |w|` of, its stop.
    fn accuracy_floor(&self, x: &State, k: &State) -> u32 {
        let h2 = Pair::splat(2.0 * self.h);
        let ahead = x.w + k.w * h2;
        let mut kinked = !self.lanes.frictionless & 0b11;
        let mut near_stop = false;
        if self.lanes.stop {
            let (q, w) = (x.q.to_array(), x.w.to_array());
            for (j, joint) in self.joints.iter().enumerate() {
                if let Some(s) = joint.stop {
                    kinked |= 1 << j;
                    near_stop |=
                        (q[j] - s.position) * s.direction + 2.0 * self.h * w[j].abs() >= 0.0;
                }
            }
        }
        let reverses = (x.w * ahead).simd_le(Pair::ZERO).to_bitmask() & kinked != 0;
        if reverses || near_stop {
            REVERSAL_SUBSTEPS
        } else {
            1
        }
    }

    /// One tick from `x` under `u` at least `floor` substeps: with a tolerance, integrated
    /// again with more substeps while its error estimate exceeds it. `ahead` is `dx/dt` at `x`
    /// under the last tick's voltages (the module's doc), if still valid. The call-free stage
    /// stops at the first pass whose assumptions failed (`seen`).
    #[inline(always)]
    fn advance<const FAST: bool>(
        &self,
        x: State,
        u: Pair,
        floor: u32,
        ahead: Option<State>,
        seen: &mut Seen,
    ) -> Tick {
        let k1 = match ahead {
            Some(k) => {
                let r = if self.lanes.thermal {
                    self.thermal(&x).0
                } else {
                    self.lanes.r
                };
                State {
                    i: self.armature_rate(&x, u, r),
                    ..k
                }
            }
            None => self.derivative::<FAST>(&x, u, &self.base, seen),
        };
        let adaptive = self.tolerance.is_finite();
        let mut n = if adaptive {
            floor.max(self.accuracy_floor(&x, &k1))
        } else {
            floor
        };
        loop {
            let dt = self.h / f64::from(n);
            let (end, k, error) = self.integrate::<FAST>(x, k1, u, &self.base, n, dt, seen);
            let failed = FAST && !seen.held(self.lanes.frictionless);
            // a NaN estimate (a diverging run) is not refined: the runner stops it
            if error.is_nan() || error <= self.tolerance || n >= MAX_SUBSTEPS || failed {
                return Tick { x: end, k, n };
            }
            let grow = (error / self.tolerance).cbrt() * 1.2 * f64::from(n);
            n = (n + 1).max(grow.ceil().min(f64::from(MAX_SUBSTEPS)) as u32);
        }
    }

    /// Advance one control tick. `u[j]` is joint `j`'s armature voltage (V) held over the
    /// tick (a bridge switching or braking), or `None` for a bridge with every switch off: the
    /// body diodes of [`super::bridge`] then decide.
    ///
    /// The substeps are chosen as the module's doc says. A plant without roll-off, cogging,
    /// stop or thermal model integrates the tick with the call-free stage first and keeps the
    /// result if no stage met the Stribeck region or moved more than 1e-4 rad from the tick's
    /// base (the result is then the general stage's, bit for bit, substep count included);
    /// otherwise it integrates the tick again with the general stage.
    pub fn step(&mut self, u_in: [Option<f64>; 2], bus_voltage: f64) {
        self.last_input = (u_in, bus_voltage);
        let i0 = self.x.i.to_array();
        let (w0, ke_n) = (self.x.w.to_array(), self.lanes.ke_n.to_array());
        let e0 = [0, 1].map(|j| ke_n[j] * w0[j]);
        let u = Pair::from([0, 1].map(|j| armature_voltage(u_in[j], bus_voltage, i0[j], e0[j])));
        let [a1, a2] = self.bristle_rate(self.x.w).to_array();
        let a = a1.max(a2);
        // the last tick's end derivative is the one this tick's base gives, bit for bit, if
        // the base is advanced by the series (not recomputed, not by `advanced`)
        // the arm's trigonometry is the link's
        let link_q = self.link(&self.x).0;
        let near = (link_q - self.base.q)
            .abs()
            .simd_le(Pair::splat(Base::NEAR))
            .to_bitmask()
            == 0b11;
        self.base = self.base.moved_to(link_q);
        let ahead = self.ahead.take().filter(|_| near && !self.base.fresh());
        let floor = self
            .substeps
            .max(self.compliance_floor)
            .max((2.0 * a * self.h).ceil().min(1e4) as u32);
        // a joint already in the Stribeck region would send the call-free tick back: skip it
        let mut seen = Seen {
            near: stribeck_square(self.x.w, self.lanes.inv_vs),
            ..Seen::default()
        };
        let fast = if self.lanes.simple && seen.held(self.lanes.frictionless) {
            let t = self.advance::<true>(self.x, u, floor, ahead, &mut seen);
            seen.held(self.lanes.frictionless).then_some(t)
        } else {
            None
        };
        let t = fast.unwrap_or_else(|| self.advance::<false>(self.x, u, floor, ahead, &mut seen));
        self.last_substeps = t.n;
        self.x = t.x;
        self.x.z *= self.lanes.friction;
        let i = self.x.i.to_array();
        self.x.i = Pair::from([0, 1].map(|j| after_tick(u_in[j], bus_voltage, i0[j], e0[j], i[j])));
        // a frictionless joint's z enters no derivative; a current the bridge changed does
        self.ahead = (self.x.i.to_array() == i).then_some(t.k);
    }
}
