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

use firmware_core::arm::{Arm, Trig};
use firmware_core::friction::lugre::LugreParams;
use firmware_core::motor::MotorParams;
use nalgebra::Vector2;
use wide::f64x2;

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

/// One quantity for both joints, `[joint 1, joint 2]`, in one SIMD register: the two joints'
/// armature, bristle and winding equations are evaluated side by side.
type Pair = f64x2;

/// Scalar LuGre constants of one joint, for the out-of-line paths (Stribeck region, damping
/// roll-off, `alpha != 2`); the usual path evaluates both joints at once from [`Lanes`].
#[derive(Debug, Clone, Copy)]
struct Bristle {
    s0: f64,
    s1: f64,
    s2: f64,
    fc: f64,
    fs: f64,
    alpha: f64,
    vd: Option<f64>,
    inv_vs: f64,
    s0_over_fc: f64,
}

impl Bristle {
    fn new(f: &LugreParams) -> Self {
        let c = f.curve;
        Self {
            s0: f64::from(f.sigma0),
            s1: f64::from(f.sigma1),
            s2: f64::from(f.sigma2),
            fc: f64::from(c.coulomb),
            fs: f64::from(c.stiction),
            alpha: f64::from(c.alpha),
            vd: f.damping_velocity.map(f64::from),
            inv_vs: 1.0 / f64::from(c.stribeck_velocity),
            s0_over_fc: f64::from(f.sigma0) / f64::from(c.coulomb),
        }
    }

    /// Bristle rate `a = sigma0 |w| / g(w)`, 1/s, with `g(w) = Fc + (Fs - Fc) e^-|w/vs|^alpha`.
    /// `e^-40` is below f64 resolution relative to Fc, so beyond `|w/vs|^alpha = 40` the
    /// exponential is skipped: `a = sigma0 |w| / Fc`.
    fn rate(&self, w: f64) -> f64 {
        let r = (w * self.inv_vs).abs();
        let e = if self.alpha == 2.0 {
            r * r
        } else {
            r.powf(self.alpha)
        };
        if e > 40.0 {
            self.s0_over_fc * w.abs()
        } else {
            self.s0 * w.abs() / (self.fc + (self.fs - self.fc) * (-e).exp())
        }
    }

    /// Damping `sigma1(w) = sigma1 e^-(w/vd)^2`, or the constant `sigma1` without a roll-off;
    /// `sigma1 e^-40` is ~1e-15 N m s/rad, so beyond that it is 0.
    fn damping(&self, w: f64) -> f64 {
        self.vd.map_or(self.s1, |vd| {
            let r2 = (w / vd) * (w / vd);
            if r2 > 40.0 {
                0.0
            } else {
                self.s1 * (-r2).exp()
            }
        })
    }
}

/// Scalar parameters of one joint, in f64.
#[derive(Debug, Clone, Copy)]
struct Joint {
    n: f64,
    r: f64,
    bristle: Option<Bristle>,
    cogging: Option<Cogging>,
    thermal: Option<Thermal>,
    stop: Option<HardStop>,
}

impl Joint {
    /// Cogging at the joint, `N A sin(P N q + phase)`, N m.
    fn cogging_torque(&self, q: f64) -> f64 {
        self.cogging.map_or(0.0, |c| {
            self.n * c.amplitude * (c.poles * self.n * q + c.phase).sin()
        })
    }

    /// Hard-stop reaction at angle `q` and speed `w`, N m (0 off contact).
    fn stop_torque(&self, q: f64, w: f64) -> f64 {
        self.stop.map_or(0.0, |s| {
            let pen = (q - s.position) * s.direction;
            if pen > 0.0 {
                s.direction * (s.stiffness * pen + (s.damping * w * s.direction).max(0.0))
            } else {
                0.0
            }
        })
    }

    /// `(R(T), dT/dt)` at winding temperature `temp` and current `i`:
    /// `R = R0 (1 + alpha (T - T_amb))`, `C_th dT/dt = R i^2 - (T - T_amb) / R_th`.
    fn thermal(&self, temp: f64, i: f64) -> (f64, f64) {
        self.thermal.map_or((self.r, 0.0), |t| {
            let r = self.r * (1.0 + t.alpha * (temp - t.ambient));
            (
                r,
                (r * i * i - (temp - t.ambient) / t.resistance) / t.capacitance,
            )
        })
    }
}

/// Both joints' constants as [`Pair`]s, and which out-of-line paths a stage needs.
#[derive(Debug, Clone, Copy)]
struct Lanes {
    /// `N Kt`, N m/A at the joint.
    kt_n: Pair,
    /// `Ke N`, V s/rad at the joint.
    ke_n: Pair,
    /// `N^2 bm`, N m s/rad at the joint.
    bm: Pair,
    /// `1/L`, 1/H.
    inv_l: Pair,
    /// Nominal winding resistance, ohm.
    r: Pair,
    /// sigma0, N m/rad (0 without friction, like the next four).
    s0: Pair,
    /// sigma1 without roll-off, N m s/rad.
    s1: Pair,
    /// sigma2, N m s/rad.
    s2: Pair,
    /// `1/vs`, s/rad.
    inv_vs: Pair,
    /// `sigma0 / Fc`, 1/rad: the bristle rate per unit speed outside the Stribeck region.
    s0_over_fc: Pair,
    /// 1 for a joint with friction, 0 without (its bristle is reset to 0 after each tick).
    friction: Pair,
    /// `to_bitmask` bits of the joints without friction: they never need the Stribeck path.
    frictionless: u32,
    /// The common plant: `alpha = 2`, no roll-off, cogging, stop or thermal model. Its ticks
    /// try the call-free stage first (see [`ArmPlant::step`]).
    simple: bool,
    /// Every joint with friction has `alpha = 2`.
    alpha2: bool,
    roll_off: bool,
    cogging: bool,
    stop: bool,
    thermal: bool,
}

impl Lanes {
    fn new(p: &[JointPlant; 2], j: &[Joint; 2]) -> Self {
        // per joint k: a motor constant, or a bristle constant (0 without friction)
        let pair = |f: &dyn Fn(usize) -> f64| Pair::from([f(0), f(1)]);
        let m = |k: usize| &p[k].motor;
        let n = |k: usize| f64::from(m(k).gear_ratio);
        let b = |k: usize, f: &dyn Fn(&Bristle) -> f64| j[k].bristle.as_ref().map_or(0.0, f);
        Self {
            kt_n: pair(&|k| n(k) * f64::from(m(k).torque_constant)),
            ke_n: pair(&|k| f64::from(m(k).back_emf_constant) * n(k)),
            bm: pair(&|k| n(k) * n(k) * f64::from(m(k).viscous_friction)),
            inv_l: pair(&|k| 1.0 / f64::from(m(k).inductance)),
            r: pair(&|k| j[k].r),
            s0: pair(&|k| b(k, &|b| b.s0)),
            s1: pair(&|k| b(k, &|b| b.s1)),
            s2: pair(&|k| b(k, &|b| b.s2)),
            inv_vs: pair(&|k| b(k, &|b| b.inv_vs)),
            s0_over_fc: pair(&|k| b(k, &|b| b.s0_over_fc)),
            friction: pair(&|k| if j[k].bristle.is_some() { 1.0 } else { 0.0 }),
            frictionless: (0..2)
                .filter(|&k| j[k].bristle.is_none())
                .map(|k| 1 << k)
                .sum(),
            alpha2: j.iter().flat_map(|j| j.bristle).all(|b| b.alpha == 2.0),
            roll_off: j.iter().flat_map(|j| j.bristle).any(|b| b.vd.is_some()),
            cogging: j.iter().any(|j| j.cogging.is_some()),
            stop: j.iter().any(|j| j.stop.is_some()),
            thermal: j.iter().any(|j| j.thermal.is_some()),
            simple: false,
        }
        .classified()
    }

    fn classified(mut self) -> Self {
        self.simple = self.alpha2 && !(self.roll_off || self.cogging || self.stop || self.thermal);
        self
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

/// The plant state, both joints side by side.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    /// Joint angles, rad.
    q: Pair,
    /// Joint speeds, rad/s.
    w: Pair,
    /// Armature currents, A.
    i: Pair,
    /// Bristle deflections, rad.
    z: Pair,
    /// Winding temperatures, °C.
    t: Pair,
}

impl State {
    /// `f(self, k)` quantity by quantity.
    #[inline(always)]
    fn zip(&self, k: &State, f: impl Fn(Pair, Pair) -> Pair) -> State {
        State {
            q: f(self.q, k.q),
            w: f(self.w, k.w),
            i: f(self.i, k.i),
            z: f(self.z, k.z),
            t: f(self.t, k.t),
        }
    }

    /// `self + k`.
    #[inline(always)]
    fn plus(&self, k: &State) -> State {
        self.zip(k, |x, k| x + k)
    }

    /// `self + a k`.
    #[inline(always)]
    fn axpy(&self, a: f64, k: &State) -> State {
        self.zip(k, |x, k| x + k * a)
    }
}

/// The arm's configuration at the start of a tick, which the stages advance.
#[derive(Debug, Clone, Copy)]
struct Base {
    q: Pair,
    trig: Trig<f64>,
    /// `[sin q1, sin q2]` and `[cos q1, cos q2]`, from `trig`.
    sin: Pair,
    cos: Pair,
    /// Ticks since `trig` was computed by `sin_cos` rather than advanced.
    age: u32,
}

impl Base {
    /// Ticks a base is advanced before it is computed afresh: each advance adds at most a few
    /// ulp, so 64 keep the trigonometry within ~1e-14.
    const MAX_AGE: u32 = 64;

    /// Moves up to this (rad) take the two-term series of [`Base::near`].
    const NEAR: f64 = 1e-4;

    /// Moves up to this (rad) are within [`Trig::advanced`]'s range; beyond, `sin_cos`.
    const ADVANCED: f64 = 1e-2;

    fn of(q: Pair) -> Self {
        Self::with(q, Trig::of(&vector(q)), 0)
    }

    fn with(q: Pair, trig: Trig<f64>, age: u32) -> Self {
        Self {
            q,
            trig,
            sin: Pair::from([trig.s1, trig.s2]),
            cos: Pair::from([trig.c1, trig.c2]),
            age,
        }
    }

    /// The trigonometry at `base + d` for `|d| <= NEAR` (both joints in one vector):
    /// `sin d = d (1 - d^2/6)`, `cos d = 1 - d^2/2`, whose truncation (`|d|^5/120`, `d^4/24`)
    /// is below 5e-18, then the addition formulas.
    #[inline(always)]
    fn near(&self, d: Pair) -> Trig<f64> {
        let d2 = d * d;
        let sd = d * (Pair::ONE - d2 * Pair::splat(1.0 / 6.0));
        let cd = Pair::ONE - d2 * Pair::HALF;
        let [s1, s2] = (self.sin * cd + self.cos * sd).to_array();
        let [c1, c2] = (self.cos * cd - self.sin * sd).to_array();
        Trig::from_joints(s1, c1, s2, c2)
    }

    /// The move from the base to `q` and its larger component, rad.
    #[inline(always)]
    fn move_to(&self, q: Pair) -> (Pair, f64) {
        let d = q - self.q;
        let [d1, d2] = d.abs().to_array();
        (d, d1.max(d2))
    }

    /// The trigonometry at `q`: [`Base::near`], [`Trig::advanced`] (within
    /// [`Base::ADVANCED`]) or afresh.
    #[inline(always)]
    fn at(&self, q: Pair) -> Trig<f64> {
        let (d, far) = self.move_to(q);
        if far <= Self::NEAR {
            self.near(d)
        } else if far <= Self::ADVANCED {
            self.trig.advanced(&vector(d))
        } else {
            trig_of(&vector(q))
        }
    }

    /// The base for the next tick at `q`: this one advanced when it is near and young enough,
    /// else computed afresh.
    fn moved_to(&self, q: Pair) -> Self {
        if self.age < Self::MAX_AGE && self.move_to(q).1 <= Self::ADVANCED {
            Self::with(q, self.at(q), self.age + 1)
        } else {
            Self::of(q)
        }
    }
}

/// The two-joint servo arm plant.
#[derive(Debug, Clone)]
pub struct ArmPlant {
    arm: Arm<f64>,
    joints: [Joint; 2],
    lanes: Lanes,
    x: State,
    base: Base,
    substeps: u32,
    h: f64,
    last_substeps: u32,
}

fn vector(p: Pair) -> Vector2<f64> {
    let [a, b] = p.to_array();
    Vector2::new(a, b)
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
        let j = joints.map(|p| Joint {
            n: f64::from(p.motor.gear_ratio),
            r: f64::from(p.motor.resistance),
            bristle: p.friction.as_ref().map(Bristle::new),
            cogging: p.cogging,
            thermal: p.thermal,
            stop: p.hard_stop,
        });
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
    pub fn joint(&self, j: usize) -> JointState {
        self.joints()[j.min(1)]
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
    pub fn current(&self, j: usize) -> f64 {
        self.x.i.as_array()[j.min(1)]
    }

    /// Put a hard stop at joint `j` (fault injection: a stall).
    pub fn set_hard_stop(&mut self, j: usize, stop: HardStop) {
        self.joints[j].stop = Some(stop);
        self.lanes.stop = true;
        self.lanes = self.lanes.classified();
    }

    /// Motor shaft angle of joint `j`, rad.
    pub fn motor_angle(&self, j: usize) -> f64 {
        self.joints[j].n * self.x.q.as_array()[j]
    }

    /// Bristle rates `a = sigma0 |w| / g(w)` (1/s) of both joints; 0 without friction. Outside
    /// the Stribeck region (`|w/vs|^2 > 40`) with `alpha = 2` this is `sigma0 |w| / Fc` in
    /// three vector operations; elsewhere [`Bristle::rate`] per joint, out of line.
    #[inline(always)]
    fn bristle_rate(&self, w: Pair) -> Pair {
        let l = &self.lanes;
        if l.alpha2 {
            let r = (w * l.inv_vs).abs();
            let far = (r * r).simd_gt(Pair::splat(40.0)).to_bitmask() | l.frictionless;
            if far == 0b11 {
                return self.far_rate(w);
            }
        }
        self.bristle_rates(w)
    }

    /// `a` outside the Stribeck region, `sigma0 |w| / Fc`.
    #[inline(always)]
    fn far_rate(&self, w: Pair) -> Pair {
        self.lanes.s0_over_fc * w.abs()
    }

    #[inline(never)]
    fn bristle_rates(&self, w: Pair) -> Pair {
        self.per_bristle(w, Bristle::rate)
    }

    #[inline(never)]
    fn dampings(&self, w: Pair) -> Pair {
        self.per_bristle(w, Bristle::damping)
    }

    /// `f(bristle, w_j)` per joint, 0 for a joint without friction.
    fn per_bristle(&self, w: Pair, f: fn(&Bristle, f64) -> f64) -> Pair {
        let w = w.to_array();
        Pair::from([0, 1].map(|j| self.joints[j].bristle.map_or(0.0, |b| f(&b, w[j]))))
    }

    /// The bristle equations of both joints at `(z, w)`: `dz/dt = w - a z`,
    /// `F = sigma0 z + sigma1(w) dz/dt + sigma2 w`. A joint without friction has `a = 0` and
    /// every sigma 0: F = 0, and its `z` (which then follows `q`) is reset after each tick.
    #[inline(always)]
    fn friction(&self, z: Pair, w: Pair) -> Bristles {
        let l = &self.lanes;
        let damping = if l.roll_off { self.dampings(w) } else { l.s1 };
        self.bristles(z, w, self.bristle_rate(w), damping)
    }

    /// The call-free form of [`ArmPlant::friction`] for a [`Lanes::simple`] plant, taking
    /// every joint to be outside the Stribeck region; `near` keeps the smallest `|w/vs|^2`
    /// seen, so that the caller can tell whether that held (it must exceed 40).
    #[inline(always)]
    fn friction_far(&self, z: Pair, w: Pair, near: &mut Pair) -> Bristles {
        let r = (w * self.lanes.inv_vs).abs();
        *near = near.min(r * r);
        self.bristles(z, w, self.far_rate(w), self.lanes.s1)
    }

    /// [`Bristles`] at `(z, w)` with bristle rate `a` and damping `sigma1`.
    #[inline(always)]
    fn bristles(&self, z: Pair, w: Pair, a: Pair, damping: Pair) -> Bristles {
        let l = &self.lanes;
        Bristles {
            zd: w - a * z,
            elastic: l.s0 * z + l.s2 * w,
            damping,
        }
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
        let qdd = self
            .arm
            .forward_dynamics_at(&trig, &vector(x.w), &vector(tau));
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
    /// tick, or `None` for a bridge with every switch off: the current then freewheels through
    /// the diodes against the bus (`u = -sgn(i) V_bus`) until it reaches zero and stays there.
    ///
    /// A plant without roll-off, cogging, stop or thermal model integrates the tick with the
    /// call-free stage first and keeps the result if no stage met the Stribeck region or moved
    /// more than 1e-4 rad from the tick's base (the result is then the general stage's, bit for
    /// bit); otherwise it integrates the tick again with the general stage.
    pub fn step(&mut self, u: [Option<f64>; 2], bus_voltage: f64) {
        let i0 = self.x.i.to_array();
        let (w0, ke_n) = (self.x.w.to_array(), self.lanes.ke_n.to_array());
        let off = [u[0].is_none(), u[1].is_none()];
        let u = Pair::from([0, 1].map(|j| match u[j] {
            Some(v) => v,
            // open circuit: hold i = 0 against the back-EMF (below the bus voltage)
            None if i0[j] == 0.0 => ke_n[j] * w0[j],
            None => -i0[j].signum() * bus_voltage,
        }));
        let [a1, a2] = self.bristle_rate(self.x.w).to_array();
        let a = a1.max(a2);
        self.base = self.base.moved_to(self.x.q);
        let n = self.substeps.max((2.0 * a * self.h).ceil().min(1e4) as u32);
        self.last_substeps = n;
        let dt = self.h / f64::from(n);
        // a joint already in the Stribeck region would send the call-free tick back: skip it
        let mut seen = Seen {
            near: (self.x.w * self.lanes.inv_vs) * (self.x.w * self.lanes.inv_vs),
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
        let mut i = self.x.i.to_array();
        for j in 0..2 {
            // a freewheeling current that reached or crossed zero stays there (the diodes block)
            if off[j] && (i0[j] == 0.0 || i[j].signum() != i0[j].signum()) {
                i[j] = 0.0;
            }
        }
        self.x.i = Pair::from(i);
    }
}

/// Both joints' bristle rates and the parts of their friction force: `F = elastic + damping
/// dz/dt`, with `elastic = sigma0 z + sigma2 w` free of the bristle rate, so that a stage's
/// torque waits for `dz/dt` through one multiply-subtract only.
#[derive(Debug, Clone, Copy)]
struct Bristles {
    /// `dz/dt`, rad/s.
    zd: Pair,
    /// `sigma0 z + sigma2 w`, N m.
    elastic: Pair,
    /// `sigma1(w)`, N m s/rad.
    damping: Pair,
}

impl Bristles {
    /// `F`, N m.
    fn force(&self) -> Pair {
        self.elastic + self.damping * self.zd
    }
}

/// What the call-free stages of a tick met.
#[derive(Debug, Clone, Copy)]
struct Seen {
    /// Smallest `|w/vs|^2` per joint.
    near: Pair,
    /// Largest `|q - q_base|` per joint, rad.
    moved: Pair,
}

impl Default for Seen {
    fn default() -> Self {
        Self {
            near: Pair::splat(f64::INFINITY),
            moved: Pair::ZERO,
        }
    }
}

impl Seen {
    /// Every joint with friction stayed outside the Stribeck region (`|w/vs|^2 > 40`) and
    /// within [`Base::NEAR`] of the base. `frictionless` are the lanes to ignore for the first.
    fn held(&self, frictionless: u32) -> bool {
        let far = self.near.simd_gt(Pair::splat(40.0)).to_bitmask() | frictionless;
        let close = self.moved.simd_le(Pair::splat(Base::NEAR)).to_bitmask();
        far == 0b11 && close == 0b11
    }
}

/// [`Trig::of`] out of line: a stage that moved more than [`Base::ADVANCED`] from the tick's start (only
/// at extreme speeds) pays for two `sin_cos` calls; the usual stage advances the base instead.
#[inline(never)]
fn trig_of(q: &Vector2<f64>) -> Trig<f64> {
    Trig::of(q)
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

    /// The call-free stage computes exactly what the general stage does when its assumptions
    /// hold (bit for bit, at 0.4 rad/s), reports when they do not (at 2 mrad/s a joint is in
    /// the Stribeck region), and the tick then falls back to the general stage: the plant's
    /// tick equals the general integration in both cases.
    #[test]
    fn call_free_stage_is_the_general_stage() {
        for (w, held) in [([0.4, -0.3], true), ([0.002, -0.3], false)] {
            let mut p = plant(Some(LugreParams::stiff_joint(10.0)), 50e-6, 4);
            p.set_state([0.5, 0.3], w);
            let u = Pair::from([12.0, -6.0]);
            let base = Base::of(p.x.q);
            let (mut fast, mut general) = (Seen::default(), Seen::default());
            let a = p.integrate::<true>(p.x, u, &base, 4, 12.5e-6, &mut fast);
            let b = p.integrate::<false>(p.x, u, &base, 4, 12.5e-6, &mut general);
            assert_eq!(fast.held(p.lanes.frictionless), held);
            if held {
                assert_eq!(a, b);
            }
            p.step([Some(12.0), Some(-6.0)], 48.0);
            let mut z = b;
            z.z *= p.lanes.friction;
            assert_eq!(p.x, z, "w = {w:?}");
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
        let x = State {
            q: Pair::from([0.01, 0.0]),
            w: Pair::ZERO,
            i: Pair::ZERO,
            z: Pair::ZERO,
            t: Pair::splat(25.0),
        };
        let q0 = Vector2::new(0.01, 0.0);
        let base = Base::of(x.q);
        let seen = &mut Seen::default();
        let a = p
            .derivative::<false>(&x, Pair::ZERO, &base, seen)
            .w
            .to_array();
        let b = none
            .derivative::<false>(&x, Pair::ZERO, &base, seen)
            .w
            .to_array();
        // the difference in joint acceleration is D^-1 [-N A sin(P N q), 0]
        let tau = Vector2::new(
            -100.0 * 0.01 * (6.0 * 100.0 * 0.01f64 + 0.3).sin(),
            -100.0 * 0.01 * 0.3f64.sin(),
        );
        let qdd = p.arm().forward_dynamics(&q0, &Vector2::zeros(), &tau)
            - p.arm()
                .forward_dynamics(&q0, &Vector2::zeros(), &Vector2::zeros());
        assert!((a[0] - b[0] - qdd.x).abs() < 1e-12 && (a[1] - b[1] - qdd.y).abs() < 1e-12);
    }
}
