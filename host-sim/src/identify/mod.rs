//! Friction identification through the drive's own measurements (encoder angle, PLL speed, ADC
//! current) on the simulated plant, in two experiments on one joint while the other holds:
//!
//! 1. **Stribeck curve.** Velocity mode at log-spaced constant speeds, each run out and back.
//!    In steady motion the joint torque is friction plus gravity (`D qdd = 0`, and `C qd = 0`
//!    for the moving joint when the other stands still), so
//!    `F(±v) = N Kt i_meas - g_j(q_meas)` with the arm model's gravity; averaging the two
//!    directions, `F(v) = (F(+v) - F(-v)) / 2`, removes what is left of it. A Levenberg-Marquardt
//!    fit of `F = Fc + (Fs - Fc) exp(-(v/vs)^2) + sigma2 v` gives Fc, Fs, vs, sigma2.
//! 2. **Presliding** ([`presliding`]). Current mode, stepped lines of 1.5 encoder counts around
//!    the bristle resonance over a slow dither, on each joint in turn: a weighted linear fit of
//!    the frequency response gives sigma0 and sigma1 + sigma2, and the identification's own
//!    model of the runs (quantiser, bristle nonlinearity, loop noise) its bias, which is
//!    removed; the 1-sigma bounds from the Fisher information and the model's scatter.
//!
//! [`stribeck`] holds the first experiment and its fit.
//!
//! The runs that do not depend on one another go on a [`Pool`]: the Stribeck curve's speeds,
//! the two joints' presliding experiments (the pilot and the main run of each stay in turn),
//! and each correction iteration's model draws ([`presliding`]). Every run carries the
//! scenario's seed and the fits read the results in their order afterwards, so the identified
//! parameters do not depend on the number of threads, bit for bit.

use firmware_core::friction::Stribeck;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::joint::Joint;

pub mod presliding;
pub mod stribeck;

pub use presliding::{Bristle, ResponsePoint, Statics, bristles};

use crate::cli::Failure;
use crate::pool::{Pool, Speedup};
use crate::runner::{Excitation, Runner, TraceRow};

use crate::scenario::{LoopKind, Scenario};

/// One point of the measured Stribeck curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CurvePoint {
    /// Speed, rad/s (> 0).
    pub v: f64,
    /// Friction torque, N m.
    pub friction: f64,
}

/// Identification result.
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    /// The identified parameters.
    pub params: LugreParams,
    /// The measured curve.
    pub points: Vec<CurvePoint>,
    /// RMS residual of the Stribeck fit, N m.
    pub fit_rms: f64,
    /// The presliding response, sigma0 and the damping with their bounds.
    pub bristle: Bristle,
}

pub(crate) fn run(
    sc: &Scenario,
    joint: Joint,
    loop_kind: LoopKind,
    duration: f64,
    signal: Box<dyn Fn(f64) -> f64>,
) -> Result<(Vec<TraceRow>, Runner), Failure> {
    let mut sc = sc.clone();
    sc.simulation.duration = duration;
    sc.simulation.trace_decimation = 1;
    sc.faults.clear();
    let mut r = Runner::with_excitation(
        &sc,
        Excitation {
            joint,
            loop_kind,
            signal,
        },
    )?;
    let (rows, m) = r.run(|_| {});
    Failure::from_run(&m, "identification")?;
    Ok((rows, r))
}

/// Run both experiments on `joint` and fit, the independent runs on `pool`; the result and the
/// pool's [`Speedup`] over its maps (a timing, not part of the result, which is the same bit
/// for bit whatever the pool's size). `progress(k, n)` as experiment `k` of `n` starts (from
/// the pool's threads: the speeds start in their order on one thread, not on several).
pub fn identify(
    sc: &Scenario,
    joint: Joint,
    pool: &Pool,
    progress: impl Fn(usize, usize) + Sync,
) -> Result<(Identified, Speedup), Failure> {
    // 6e-4 .. 1 rad/s, dense through the Stribeck region: below ~6e-4 rad/s the friction's
    // negative slope makes the velocity loop hunt (measured: 5 % low at 4e-4, 13 % at 3e-4),
    // so those averages do not lie on the steady-state curve
    let speeds: Vec<f64> = (0..8)
        .map(|k| 6e-4 * 5f64.powf(k as f64 / 7.0))
        .chain((1..=6).map(|k| 3e-3 * 333f64.powf(k as f64 / 6.0)))
        .collect();
    let started = std::sync::atomic::AtomicUsize::new(0);
    let (points, mut speedup) = pool.map(&speeds, |_, &v| {
        let k = started.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        progress(k, speeds.len() + 1);
        stribeck::curve_point(sc, joint, v)
    });
    // the first failure in the speeds' order, as one after another would have stopped on
    let points = points.into_iter().collect::<Result<Vec<_>, _>>()?;
    let (p, fit_rms) = stribeck::fit(&points);
    progress(speeds.len(), speeds.len() + 1);
    // both joints' presliding runs (the fit needs the other joint's bristle for the coupling),
    // each scaled by this joint's Fs
    let statics = Statics {
        fc: p[0],
        fs: p[1],
        vs: p[2].exp(),
        sigma2: p[3],
    };
    let (both, s) = bristles(sc, [statics; 2], pool)?;
    speedup += s;
    let bristle = both[joint.index()].clone();
    let params = LugreParams {
        sigma0: bristle.sigma0 as f32,
        sigma1: (bristle.damping - p[3]).max(0.0) as f32,
        sigma2: p[3] as f32,
        curve: Stribeck {
            coulomb: p[0] as f32,
            stiction: p[1] as f32,
            stribeck_velocity: p[2].exp() as f32,
            alpha: 2.0,
        },
        damping_velocity: None,
    };
    params
        .validate()
        .map_err(|e| format!("identified parameters rejected: {e}"))?;
    Ok((
        Identified {
            params,
            points,
            fit_rms,
            bristle,
        },
        speedup,
    ))
}

/// The identified set as a scenario block (`[[friction.identified]]`, per joint).
pub fn toml_block(joint: Joint, p: &LugreParams) -> String {
    let entry = crate::scenario::IdentifiedFriction::from_params(joint, p);
    format!(
        "[[friction.identified]]\n{}",
        toml::to_string(&entry).unwrap_or_default()
    )
}
