//! The plant's SIMD lanes: each quantity held for both joints in one `wide::f64x2` ([`Pair`],
//! `[joint 1, joint 2]`), so that the two joints' armature, bristle and winding equations are
//! evaluated side by side. [`Lanes`] holds both joints' constants and says which out-of-line
//! paths a stage needs, [`State`] is the integrated state, and [`Seen`] records what the
//! call-free stages of a tick met.

use wide::f64x2;

use super::base::Base;
use super::friction::{LugreModel, NEGLIGIBLE_EXPONENT};
use super::joint::{JointModel, JointPlant};

/// One quantity for both joints, `[joint 1, joint 2]`, in one SIMD register: the two joints'
/// armature, bristle and winding equations are evaluated side by side.
pub(super) type Pair = f64x2;

/// Both joints' constants as [`Pair`]s, and which out-of-line paths a stage needs.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lanes {
    /// `N Kt`, N m/A at the joint.
    pub(super) kt_n: Pair,
    /// `Ke N`, V s/rad at the joint.
    pub(super) ke_n: Pair,
    /// `N^2 bm`, N m s/rad at the joint.
    pub(super) bm: Pair,
    /// `1/L`, 1/H.
    pub(super) inv_l: Pair,
    /// Nominal winding resistance, ohm.
    pub(super) r: Pair,
    /// sigma0, N m/rad (0 without friction, like the next four).
    pub(super) s0: Pair,
    /// sigma1 without roll-off, N m s/rad.
    pub(super) s1: Pair,
    /// sigma2, N m s/rad.
    pub(super) s2: Pair,
    /// `1/vs`, s/rad.
    pub(super) inv_vs: Pair,
    /// `sigma0 / Fc`, 1/rad: the bristle rate per unit speed outside the Stribeck region.
    pub(super) s0_over_fc: Pair,
    /// 1 for a joint with friction, 0 without (its bristle is reset to 0 after each tick).
    pub(super) friction: Pair,
    /// `to_bitmask` bits of the joints without friction: they never need the Stribeck path.
    pub(super) frictionless: u32,
    /// The common plant: `alpha = 2`, no roll-off, cogging, stop or thermal model. Its ticks
    /// try the call-free stage first (see [`super::ArmPlant::step`]).
    pub(super) simple: bool,
    /// Every joint with friction has `alpha = 2`.
    pub(super) alpha2: bool,
    /// Some joint's damping rolls off with speed.
    pub(super) roll_off: bool,
    /// Some joint has cogging.
    pub(super) cogging: bool,
    /// Some joint has a hard stop.
    pub(super) stop: bool,
    /// Some joint has a thermal model.
    pub(super) thermal: bool,
    /// Compliance stiffness `k` per joint, N m/rad (0 for a rigid joint).
    pub(super) stiffness: Pair,
    /// Compliance damping `d` per joint, N m s/rad (0 for a rigid joint).
    pub(super) damping: Pair,
    /// 1 for a compliant joint, 0 for a rigid one.
    pub(super) compliant: Pair,
    /// `1 / (N^2 Jm)`, 1/(kg m^2): the motor side's inertia at the joint, inverted.
    pub(super) inv_rotor: Pair,
    /// Some joint is compliant: the link side has its own state ([`State::ql`], [`State::wl`]).
    pub(super) compliance: bool,
}

impl Lanes {
    /// The lanes of the joints `p`, whose scalar parameters are `j`.
    pub(super) fn new(p: &[JointPlant; 2], j: &[JointModel; 2]) -> Self {
        // per joint k: a motor constant, or a bristle constant (0 without friction)
        let pair = |f: &dyn Fn(usize) -> f64| Pair::from([f(0), f(1)]);
        let m = |k: usize| &p[k].motor;
        let n = |k: usize| f64::from(m(k).gear_ratio);
        let b = |k: usize, f: &dyn Fn(&LugreModel) -> f64| j[k].bristle.as_ref().map_or(0.0, f);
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
            stiffness: pair(&|k| p[k].compliance.map_or(0.0, |c| c.stiffness)),
            damping: pair(&|k| p[k].compliance.map_or(0.0, |c| c.damping)),
            compliant: pair(&|k| if p[k].compliance.is_some() { 1.0 } else { 0.0 }),
            inv_rotor: pair(&|k| 1.0 / f64::from(m(k).reflected_inertia())),
            compliance: p.iter().any(|p| p.compliance.is_some()),
            simple: false,
        }
        .classified()
    }

    /// With [`Lanes::simple`] set from the other flags.
    pub(super) fn classified(mut self) -> Self {
        self.simple = self.alpha2
            && !(self.roll_off || self.cogging || self.stop || self.thermal || self.compliance);
        self
    }
}

/// The plant state, both joints side by side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct State {
    /// Joint angles, rad: the motor side's (motor angle / N) where a joint is compliant.
    pub(super) q: Pair,
    /// Joint speeds, rad/s (the motor side's where compliant).
    pub(super) w: Pair,
    /// Link angles of the compliant joints, rad (0 and unused for a rigid joint).
    pub(super) ql: Pair,
    /// Link speeds of the compliant joints, rad/s (0 and unused for a rigid joint).
    pub(super) wl: Pair,
    /// Armature currents, A.
    pub(super) i: Pair,
    /// Bristle deflections, rad.
    pub(super) z: Pair,
    /// Winding temperatures, °C.
    pub(super) t: Pair,
}

impl State {
    /// `f(self, k)` quantity by quantity.
    #[inline(always)]
    pub(super) fn zip(&self, k: &State, f: impl Fn(Pair, Pair) -> Pair) -> State {
        State {
            q: f(self.q, k.q),
            w: f(self.w, k.w),
            ql: f(self.ql, k.ql),
            wl: f(self.wl, k.wl),
            i: f(self.i, k.i),
            z: f(self.z, k.z),
            t: f(self.t, k.t),
        }
    }

    /// `self + k`.
    #[inline(always)]
    pub(super) fn plus(&self, k: &State) -> State {
        self.zip(k, |x, k| x + k)
    }

    /// `self + a k`.
    #[inline(always)]
    pub(super) fn axpy(&self, a: f64, k: &State) -> State {
        self.zip(k, |x, k| x + k * a)
    }
}

/// What the call-free stages of a tick met.
#[derive(Debug, Clone, Copy)]
pub(super) struct Seen {
    /// Smallest `|w/vs|^2` per joint.
    pub(super) near: Pair,
    /// Largest `|q - q_base|` per joint, rad.
    pub(super) moved: Pair,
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
    pub(super) fn held(&self, frictionless: u32) -> bool {
        let far = self
            .near
            .simd_gt(Pair::splat(NEGLIGIBLE_EXPONENT))
            .to_bitmask()
            | frictionless;
        let close = self.moved.simd_le(Pair::splat(Base::NEAR)).to_bitmask();
        far == 0b11 && close == 0b11
    }
}
