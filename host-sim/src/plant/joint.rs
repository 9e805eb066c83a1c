//! One joint of the arm plant besides the arm itself: its parameters ([`JointPlant`]: motor,
//! friction and the optional effects) and the per-joint effects in `f64` — cogging on the
//! motor shaft, the winding's thermal model and a hard stop — which the plant evaluates out of
//! line, joint by joint, when a scenario has them.

use firmware_core::friction::lugre::LugreParams;
use firmware_core::motor::MotorParams;

use super::friction::LugreModel;

/// One harmonic of a motor's cogging torque, `A sin(P theta_m + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct CoggingHarmonic {
    /// Amplitude A, N m (motor side).
    pub amplitude: f64,
    /// Cycles per motor revolution P.
    pub poles: f64,
    /// Phase, rad.
    #[serde(default)]
    pub phase: f64,
}

/// Most harmonics a [`Cogging`] holds.
pub const MAX_HARMONICS: usize = 8;

/// Cogging torque on a motor shaft, a sum of harmonics `Σ_k A_k sin(P_k theta_m + phase_k)`. In
/// a scenario one harmonic's table (`{ amplitude, poles, phase }`) or
/// `{ harmonics = [{ ... }, ...] }` with 1 to [`MAX_HARMONICS`] of them.
///
/// ```
/// use host_sim::plant::arm_plant::Cogging;
/// #[derive(serde::Deserialize)]
/// struct T { c: Cogging }
/// let one: T = toml::from_str("c = { amplitude = 0.01, poles = 6 }").unwrap();
/// let two: T = toml::from_str(
///     "c = { harmonics = [{ amplitude = 0.01, poles = 6 }, { amplitude = 0.004, poles = 12, phase = 0.5 }] }",
/// )
/// .unwrap();
/// assert_eq!(one.c.harmonics().len(), 1);
/// // at theta_m = 0: 0.004 sin(0.5)
/// assert!((two.c.torque(0.0) - 0.004 * 0.5f64.sin()).abs() < 1e-15);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(try_from = "CoggingText", into = "CoggingText")]
pub struct Cogging {
    terms: [CoggingHarmonic; MAX_HARMONICS],
    len: usize,
}

/// [`Cogging`] as a scenario writes it.
#[derive(serde::Deserialize, serde::Serialize)]
#[serde(
    untagged,
    expecting = "one harmonic { amplitude, poles, phase } or { harmonics = [{ amplitude, poles, phase }, ...] }"
)]
enum CoggingText {
    Sum { harmonics: Vec<CoggingHarmonic> },
    One(CoggingHarmonic),
}

impl TryFrom<CoggingText> for Cogging {
    type Error = String;
    fn try_from(t: CoggingText) -> Result<Self, String> {
        match t {
            CoggingText::One(h) => Ok(Self::new(&[h]).unwrap_or_else(|| unreachable!())),
            CoggingText::Sum { harmonics } => Self::new(&harmonics)
                .ok_or_else(|| format!("{} harmonics: give 1 to {MAX_HARMONICS}", harmonics.len())),
        }
    }
}

impl From<Cogging> for CoggingText {
    fn from(c: Cogging) -> Self {
        CoggingText::Sum {
            harmonics: c.harmonics().to_vec(),
        }
    }
}

impl Cogging {
    /// The sum of `harmonics` (1 to [`MAX_HARMONICS`], else `None`).
    pub fn new(harmonics: &[CoggingHarmonic]) -> Option<Self> {
        if harmonics.is_empty() || harmonics.len() > MAX_HARMONICS {
            return None;
        }
        let mut terms = [CoggingHarmonic::default(); MAX_HARMONICS];
        terms[..harmonics.len()].copy_from_slice(harmonics);
        Some(Self {
            terms,
            len: harmonics.len(),
        })
    }

    /// The harmonics.
    pub fn harmonics(&self) -> &[CoggingHarmonic] {
        &self.terms[..self.len]
    }

    /// The cogging torque at motor angle `theta_m` (rad), N m (motor side).
    pub fn torque(&self, theta_m: f64) -> f64 {
        self.harmonics()
            .iter()
            .map(|h| h.amplitude * (h.poles * theta_m + h.phase).sin())
            .sum()
    }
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
/// (The scenario's `[[faults]]` entry, `scenario::HardStop`, is what a file gives: the runner places
/// it ahead of the joint in its direction of motion.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HardStop {
    /// Joint angle of the stop, rad.
    pub position: f64,
    /// +1: blocks motion above `position`; -1: below.
    pub direction: f64,
    /// Contact stiffness, N m/rad.
    pub stiffness: f64,
    /// Contact damping, N m s/rad.
    pub damping: f64,
}

impl HardStop {
    /// A placeholder stop (never met: at infinity).
    pub(super) const NONE: Self = Self {
        position: f64::INFINITY,
        direction: 1.0,
        stiffness: 0.0,
        damping: 0.0,
    };
}

/// Gearbox compliance at a joint (SPEC section 8, the two-mass model): a spring and damper
/// between the motor side (rotor and gearbox input, angle `qm` = motor angle / N) and the
/// link, at the joint: `tau_spring = k (qm - q) + d (qm' - q')`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Compliance {
    /// Torsional stiffness `k` at the joint, N m/rad (harmonic drives: 1e4 to 1e5).
    pub stiffness: f64,
    /// Damping `d` at the joint, N m s/rad.
    #[serde(default)]
    pub damping: f64,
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
    /// Hard stop, if any (on the motor side where the joint is compliant).
    pub hard_stop: Option<HardStop>,
    /// Gearbox compliance, if any; `None`: rigid.
    pub compliance: Option<Compliance>,
}

/// Scalar parameters of one joint, in f64.
#[derive(Debug, Clone, Copy)]
pub(super) struct JointModel {
    /// Gear ratio N.
    pub(super) n: f64,
    /// Nominal winding resistance, ohm.
    pub(super) r: f64,
    /// Friction (truth model), if any.
    pub(super) bristle: Option<LugreModel>,
    /// Cogging, if any.
    pub(super) cogging: Option<Cogging>,
    /// Thermal model, if any.
    pub(super) thermal: Option<Thermal>,
    /// Hard stop, if any.
    pub(super) stop: Option<HardStop>,
}

impl JointModel {
    /// The scalar parameters of `p`.
    pub(super) fn new(p: &JointPlant) -> Self {
        Self {
            n: f64::from(p.motor.gear_ratio),
            r: f64::from(p.motor.resistance),
            bristle: p.friction.as_ref().map(LugreModel::new),
            cogging: p.cogging,
            thermal: p.thermal,
            stop: p.hard_stop,
        }
    }

    /// Cogging at the joint, `N Σ A_k sin(P_k N q + phase_k)`, N m.
    pub(super) fn cogging_torque(&self, q: f64) -> f64 {
        self.cogging.map_or(0.0, |c| self.n * c.torque(self.n * q))
    }

    /// Hard-stop reaction at angle `q` and speed `w`, N m (0 off contact).
    pub(super) fn stop_torque(&self, q: f64, w: f64) -> f64 {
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
    pub(super) fn thermal(&self, temp: f64, i: f64) -> (f64, f64) {
        self.thermal.map_or((self.r, 0.0), |t| {
            let r = self.r * (1.0 + t.alpha * (temp - t.ambient));
            (
                r,
                (r * i * i - (temp - t.ambient) / t.resistance) / t.capacitance,
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, Debug)]
    #[allow(dead_code)]
    struct T {
        c: Cogging,
    }

    /// More than eight harmonics, none, or a misspelt key are refused with what is wrong.
    #[test]
    fn bad_cogging_tables_are_refused() {
        let h = "{ amplitude = 0.01, poles = 6 }";
        let nine = format!("c = {{ harmonics = [{}] }}", [h; 9].join(", "));
        let e = toml::from_str::<T>(&nine).unwrap_err().to_string();
        assert!(e.contains("9 harmonics: give 1 to 8"), "{e}");
        let e = toml::from_str::<T>("c = { harmonics = [] }")
            .unwrap_err()
            .to_string();
        assert!(e.contains("0 harmonics"), "{e}");
        let e = toml::from_str::<T>("c = { amplitude = 0.01, pole = 6 }")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("one harmonic { amplitude, poles, phase }"),
            "{e}"
        );
        let eight = format!("c = {{ harmonics = [{}] }}", [h; 8].join(", "));
        let c = toml::from_str::<T>(&eight).unwrap().c;
        // eight equal harmonics at theta_m = pi/12: 8 · 0.01 sin(pi/2)
        assert!((c.torque(std::f64::consts::PI / 12.0) - 0.08).abs() < 1e-15);
    }
}
