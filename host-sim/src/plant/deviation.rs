//! How the real arm departs from the arm the drive models: link masses off by a factor, a
//! payload the drive was not told of, friction levels off by a factor (the scenario's
//! `[plant]` section, [`Deviation`]). A tolerance study varies these while the drive keeps its
//! nominal design.
//!
//! **Link masses.** A link `s` times as heavy at the same geometry (centre of mass, radius of
//! gyration) has `s` times its mass and inertia. For an arm built from physical parameters
//! that is exact. The paper arm gives coefficients only, and they do not tell link 2's mass
//! from its centre of mass (`p2 = m2 a1 lc2`, `g2 = m2 lc2 g` fix `m2 lc2` only), so link 2 is
//! taken as uniform, `lc2 = a2 / 2`: `m2 = 2 g2 / (g a2)` = 1.26 kg ([`paper_link2_mass`]).
//! Link 2's share of the coefficients is then
//!
//! `p1: m2 a1^2 + p4`, `p2`, `p3`, `p4`, `g1: m2 a1 g`, `g2`
//!
//! and link 1's share is the rest of `p1` and `g1`; each share is scaled by its link's factor.
//!
//! **Payload.** A point mass `m` at the end of link 2 adds
//! `p1 += m (a1^2 + a2^2)`, `p2 += m a1 a2`, `p3 += m a2^2`, `p4 += m a2^2`,
//! `g1 += m a1 g`, `g2 += m a2 g`.
//!
//! **Friction level.** Every friction force of a joint's LuGre truth times `s`: σ0, σ1, σ2, Fc
//! and Fs scaled by `s` leave the bristle state `z` unchanged (`dz/dt = v - σ0 |v| z / g(v)`),
//! so `F = s (σ0 z + σ1 dz/dt + σ2 v)`.
//!
//! ```
//! use host_sim::plant::deviation::Deviation;
//! use host_sim::scenario::PerJoint;
//! use host_sim::scenario::ArmModel;
//! let dev = Deviation { payload: 2.0, ..Deviation::default() };
//! let arm = dev.arm(&ArmModel::Paper {}, 0.0).unwrap();
//! // 2 kg at the tip of the 1 m links: 2 * 9.8 * 2 N m more at the shoulder held out level
//! let g = arm.gravity_coefficients();
//! assert!((g[0] - (74.48 + 19.6)).abs() < 1e-12 && (g[1] - (6.174 + 19.6)).abs() < 1e-12);
//! // the shoulder link 20 % heavier: its share of g1, 74.48 - 1.26 * 9.8 = 62.13 N m, up by a fifth
//! let heavy = Deviation { link_mass_scale: PerJoint::Each([1.2, 1.0]), ..Deviation::default() };
//! let g1 = heavy.arm(&ArmModel::Paper {}, 0.0).unwrap().gravity_coefficients()[0];
//! assert!((g1 - (74.48 + 0.2 * (74.48 - 1.26 * 9.8))).abs() < 1e-9);
//! ```

use firmware_core::arm::Arm;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::joint::Joint;
use serde::{Deserialize, Serialize};

use crate::scenario::{ArmModel, PerJoint};
use firmware_core::arm::PhysicalParams;

/// The paper arm's gravity, m/s^2 (SPEC section 2).
pub const PAPER_GRAVITY: f64 = 9.8;

/// The scenario's arm in f64 (links only): the paper's, or built from its physical parameters.
pub fn model_arm(m: &ArmModel) -> Result<Arm<f64>, String> {
    match *m {
        ArmModel::Paper {} => Ok(Arm::<f64>::paper()),
        ArmModel::Physical {
            mass,
            length,
            com,
            inertia,
            gravity,
        } => Arm::from_physical(&PhysicalParams {
            mass,
            length,
            com,
            inertia,
            gravity,
        })
        .map_err(|e| format!("arm.{}: {e}", e.field)),
    }
}

/// The gravity of the scenario's arm, m/s^2.
pub const fn gravity(model: &ArmModel) -> f64 {
    match *model {
        ArmModel::Paper {} => PAPER_GRAVITY,
        ArmModel::Physical { gravity, .. } => gravity,
    }
}

/// The paper arm's link 2 as a uniform link: its mass `m2 = 2 g2 / (g a2)` = 1.26 kg (from
/// `g2 = m2 lc2 g` with `lc2 = a2 / 2`), kg.
pub fn paper_link2_mass() -> f64 {
    let paper = Arm::<f64>::paper();
    2.0 * paper.gravity_coefficients()[1] / (PAPER_GRAVITY * paper.lengths()[1])
}

/// The paper arm with link 1's share scaled by `s1` and link 2's by `s2` (module docs).
fn paper_scaled(s1: f64, s2: f64) -> Result<Arm<f64>, String> {
    let paper = Arm::<f64>::paper();
    let [p1, p2, p3, p4] = paper.coefficients();
    let [g1, g2] = paper.gravity_coefficients();
    let [a1, _] = paper.lengths();
    let m2 = paper_link2_mass();
    let link2_p1 = m2 * a1 * a1 + p4;
    let link2_g1 = m2 * a1 * PAPER_GRAVITY;
    let p = [
        s1 * (p1 - link2_p1) + s2 * link2_p1,
        s2 * p2,
        s2 * p3,
        s2 * p4,
    ];
    let g = [s1 * (g1 - link2_g1) + s2 * link2_g1, s2 * g2];
    Arm::from_coefficients(p, g, paper.lengths()).map_err(|e| {
        format!(
            "plant.link_mass_scale = [{s1}, {s2}]: the arm's {}: {e}",
            e.field
        )
    })
}

/// `arm` with a point mass `m` kg at the end of link 2, gravity `g` m/s^2 (module docs).
pub fn with_payload(arm: &Arm<f64>, m: f64, g: f64) -> Result<Arm<f64>, String> {
    let [p1, p2, p3, p4] = arm.coefficients();
    let [g1, g2] = arm.gravity_coefficients();
    let [a1, a2] = arm.lengths();
    Arm::from_coefficients(
        [
            p1 + m * (a1 * a1 + a2 * a2),
            p2 + m * a1 * a2,
            p3 + m * a2 * a2,
            p4 + m * a2 * a2,
        ],
        [g1 + m * a1 * g, g2 + m * a2 * g],
        arm.lengths(),
    )
    .map_err(|e| format!("plant.payload = {m}: the arm's {}: {e}", e.field))
}

/// The scenario's `[plant]` section: the plant's departures from the drive's model.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Deviation {
    /// A point mass at the end of link 2 that the drive does not model, kg (0 to
    /// [`MAX_PAYLOAD`]).
    pub payload: f64,
    /// Each link's true mass over its modelled one (one factor or `[shoulder, elbow]`, in
    /// (0, [`MAX_SCALE`]]).
    pub link_mass_scale: PerJoint,
    /// Each joint's true friction forces over its LuGre set's (in (0, [`MAX_SCALE`]], and not
    /// below what f32 holds: a zero bristle stiffness and Stribeck force make the bristle
    /// equation 0/0; a friction-free joint is `friction.plant = "none"`).
    pub friction_scale: PerJoint,
}

/// Largest payload, kg.
pub const MAX_PAYLOAD: f64 = 100.0;
/// Largest mass or friction factor.
pub const MAX_SCALE: f64 = 10.0;

impl Default for Deviation {
    /// The plant as modelled: no payload, every factor 1.
    fn default() -> Self {
        Self {
            payload: 0.0,
            link_mass_scale: PerJoint::Both(1.0),
            friction_scale: PerJoint::Both(1.0),
        }
    }
}

impl Deviation {
    /// Whether the plant is the modelled one.
    pub fn is_none(&self) -> bool {
        *self == Self::default()
    }

    /// Check the values: the field and value named.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.payload.is_finite() && (0.0..=MAX_PAYLOAD).contains(&self.payload)) {
            return Err(format!(
                "plant.payload = {}: must be in [0, {MAX_PAYLOAD}] kg",
                self.payload
            ));
        }
        for j in Joint::ALL {
            let s = self.link_mass_scale.get(j);
            if !(s.is_finite() && s > 0.0 && s <= MAX_SCALE) {
                return Err(format!(
                    "plant.link_mass_scale ({j}) = {s}: must be in (0, {MAX_SCALE}]"
                ));
            }
            let s = self.friction_scale.get(j);
            if !(s.is_finite() && s <= MAX_SCALE && s as f32 >= f32::MIN_POSITIVE) {
                return Err(format!(
                    "plant.friction_scale ({j}) = {s}: must be in (0, {MAX_SCALE}] (for no \
                     friction, friction.plant = \"none\")"
                ));
            }
        }
        Ok(())
    }

    /// The true arm (links only): the scenario's `model` with each link's mass scaled and the
    /// payloads added, `known` (kg, the one the drive is told of) and this one (module docs).
    pub fn arm(&self, model: &ArmModel, known: f64) -> Result<Arm<f64>, String> {
        let [s1, s2] = Joint::ALL.map(|j| self.link_mass_scale.get(j));
        let scaled = match *model {
            ArmModel::Physical {
                mass,
                length,
                com,
                inertia,
                gravity,
            } => model_arm(&ArmModel::Physical {
                mass: [mass[0] * s1, mass[1] * s2],
                length,
                com,
                inertia: [inertia[0] * s1, inertia[1] * s2],
                gravity,
            })?,
            ArmModel::Paper {} => paper_scaled(s1, s2)?,
        };
        with_payload(&scaled, known + self.payload, gravity(model))
    }

    /// Joint `j`'s true friction: `nominal` with every force scaled (module docs).
    pub fn friction(&self, j: Joint, nominal: Option<LugreParams>) -> Option<LugreParams> {
        let s = self.friction_scale.get(j) as f32;
        nominal.map(|p| LugreParams {
            sigma0: p.sigma0 * s,
            sigma1: p.sigma1 * s,
            sigma2: p.sigma2 * s,
            curve: firmware_core::friction::Stribeck {
                coulomb: p.curve.coulomb * s,
                stiction: p.curve.stiction * s,
                ..p.curve
            },
            ..p
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(mass: [f64; 2], inertia: [f64; 2]) -> ArmModel {
        ArmModel::Physical {
            mass,
            length: [0.8, 0.6],
            com: [0.35, 0.25],
            inertia,
            gravity: 9.81,
        }
    }

    /// Every coefficient of `got` within 1e-12 of `want`'s.
    fn assert_same(got: &Arm<f64>, want: &Arm<f64>) {
        let all = |a: &Arm<f64>| {
            let (p, g) = (a.coefficients(), a.gravity_coefficients());
            [p[0], p[1], p[2], p[3], g[0], g[1]]
        };
        for (a, b) in all(got).iter().zip(all(want)) {
            assert!((a - b).abs() < 1e-12, "{:?} {:?}", all(got), all(want));
        }
    }

    fn physical(mass: [f64; 2], inertia: [f64; 2]) -> Arm<f64> {
        Deviation::default()
            .arm(&model(mass, inertia), 0.0)
            .unwrap()
    }

    /// The paper arm's link split is that of a physical arm whose link 2 is uniform: a
    /// physical arm with the paper's link 2 (m2 = 1.26 kg, lc2 = 0.5 m, I2 = p4 - m2 lc2^2)
    /// scaled by its masses gives the same change of p1, p4, g1 and g2, independently of the
    /// first link. The paper's p2 and p3 (0.51, 0.76) are not this rigid link's (0.63, 0.62):
    /// they scale by the factor.
    #[test]
    fn the_paper_split_is_a_uniform_link_2() {
        let m2 = paper_link2_mass();
        assert!((m2 - 1.26).abs() < 1e-12);
        let i2 = 0.62 - m2 * 0.25;
        let phys = |s: f64| {
            Arm::from_physical(&PhysicalParams {
                mass: [5.0, m2 * s],
                length: [1.0, 1.0],
                com: [0.5, 0.5],
                inertia: [0.3, i2 * s],
                gravity: PAPER_GRAVITY,
            })
            .unwrap()
        };
        let paper = |s: f64| {
            Deviation {
                link_mass_scale: PerJoint::Each([1.0, s]),
                ..Deviation::default()
            }
            .arm(&ArmModel::Paper {}, 0.0)
            .unwrap()
        };
        let d = |a: Arm<f64>, b: Arm<f64>| {
            let (pa, pb) = (a.coefficients(), b.coefficients());
            let (ga, gb) = (a.gravity_coefficients(), b.gravity_coefficients());
            [pa[0] - pb[0], pa[3] - pb[3], ga[0] - gb[0], ga[1] - gb[1]]
        };
        let (dp, dq) = (d(paper(1.2), paper(1.0)), d(phys(1.2), phys(1.0)));
        for (a, b) in dp.iter().zip(dq) {
            assert!((a - b).abs() < 1e-12, "{dp:?} {dq:?}");
        }
        // link 2's share of g1: 1.26 kg at a1 = 1 m, 20 % of 12.348 N m
        assert!((dp[2] - 0.2 * 1.26 * 9.8).abs() < 1e-12);
        let (c12, c10) = (paper(1.2).coefficients(), paper(1.0).coefficients());
        assert!((c12[1] - 1.2 * 0.51).abs() < 1e-12 && (c12[2] - 1.2 * 0.76).abs() < 1e-12);
        assert_eq!(c10, Arm::<f64>::paper().coefficients());
    }

    /// A physical arm scaled is the arm of the scaled masses and inertias.
    #[test]
    fn scaled_links_of_a_physical_arm_are_the_arm_of_the_scaled_masses() {
        let dev = Deviation {
            link_mass_scale: PerJoint::Each([0.8, 1.2]),
            ..Deviation::default()
        };
        let got = dev.arm(&model([4.0, 2.5], [0.2, 0.08]), 0.0).unwrap();
        let want = physical([3.2, 3.0], [0.16, 0.096]);
        assert_same(&got, &want);
    }

    /// A payload is a point mass at the tip: the arm of a link 2 whose mass, centre of mass and
    /// inertia include it (parallel-axis theorem), built through `from_physical`.
    #[test]
    fn a_payload_is_a_point_mass_at_the_tip() {
        let (m2, lc2, i2, l2, mp) = (2.5, 0.25, 0.08, 0.6, 1.5);
        let nominal = physical([4.0, m2], [0.2, i2]);
        let got = with_payload(&nominal, mp, 9.81).unwrap();
        let m = m2 + mp;
        let lc = (m2 * lc2 + mp * l2) / m;
        let i = i2 + m2 * (lc2 - lc).powi(2) + mp * (l2 - lc).powi(2);
        let want = Arm::from_physical(&PhysicalParams {
            mass: [4.0, m],
            length: [0.8, l2],
            com: [0.35, lc],
            inertia: [0.2, i],
            gravity: 9.81,
        })
        .unwrap();
        assert_same(&got, &want);
    }

    #[test]
    fn friction_forces_scale_and_the_presliding_does_not() {
        let p = LugreParams::PAPER_JOINT;
        let dev = Deviation {
            friction_scale: PerJoint::Each([1.0, 1.3]),
            ..Deviation::default()
        };
        let s = dev.friction(Joint::Elbow, Some(p)).unwrap();
        assert_eq!(s.curve.coulomb, p.curve.coulomb * 1.3);
        assert_eq!(s.sigma2, p.sigma2 * 1.3);
        // steady bristle deflection Fc / σ0 unchanged
        let z = |q: LugreParams| q.curve.coulomb / q.sigma0;
        assert!((z(s) / z(p) - 1.0).abs() < 1e-6);
        assert_eq!(dev.friction(Joint::Shoulder, Some(p)), Some(p));
    }

    #[test]
    fn values_out_of_range_are_named() {
        let bad = |d: Deviation| d.validate().unwrap_err();
        let d = Deviation::default();
        assert_eq!(
            bad(Deviation { payload: -1.0, ..d }),
            "plant.payload = -1: must be in [0, 100] kg"
        );
        assert_eq!(
            bad(Deviation {
                link_mass_scale: PerJoint::Each([1.0, 0.0]),
                ..d
            }),
            "plant.link_mass_scale (elbow) = 0: must be in (0, 10]"
        );
        assert_eq!(
            bad(Deviation {
                friction_scale: PerJoint::Both(f64::NAN),
                ..d
            }),
            "plant.friction_scale (shoulder) = NaN: must be in (0, 10] (for no friction, \
             friction.plant = \"none\")"
        );
        for tiny in [0.0, 1e-50] {
            let e = bad(Deviation {
                friction_scale: PerJoint::Each([1.0, tiny]),
                ..d
            });
            assert!(
                e.starts_with(&format!(
                    "plant.friction_scale (elbow) = {tiny}: must be in (0, 10]"
                )),
                "{e}"
            );
        }
    }
}
