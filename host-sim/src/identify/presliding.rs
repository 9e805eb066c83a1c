//! The bristle parameters sigma0 and sigma1 from the joints' frequency response in presliding,
//! through the drive's measurements (encoder angle, ADC current), with the 1-sigma bounds the
//! measured noise and the encoder put on them. The linear fit is in [`linear`], the model of
//! the runs that removes its bias in [`model`].
//!
//! **Why small.** In presliding the bristle deflection is the joint's displacement, `z = x`, and
//! `dz/dt = v (1 - sigma0 |v| z / (g(v) v))`. At a deflection `a = sigma0 |z| / Fs` of the
//! break-away one (`z / z_ss`) the response's fundamental is off by the hysteresis: the Fs/2
//! sinusoid this replaces read sigma0 -18 % and sigma1 +76 %. A multisine is worse than single
//! lines (its intermodulation lands on the low lines in phase), so the lines are stepped, one
//! at a time.
//!
//! **The encoder.** The whole presliding range `Fs / sigma0` is 3.4e-5 rad on the stiff set,
//! 8.7 counts of the joint's 3.8e-6 rad (16384 counts a motor turn, N = 100): the linear regime
//! is below one count, and no line that an encoder reads without a bias is linear. So the lines
//! are not made linear: they are 1.5 counts, over a slow triangle dither (0.25 Hz, one count
//! either way, on the window's grid), and the linear fit's bias (-13 % on sigma0, +2 % on the
//! damping) is computed by the identification's own model of the run, quantiser and bristle
//! nonlinearity included, and removed ([`model`]).
//!
//! **Experiment.** Per joint, current mode on that joint (the other holding its position): a
//! pilot (1, 2, 3 Hz, 0.1 Fs each, 2 s) gives a rough `sigma0` and the resonance
//! `w_n = sqrt((sigma0 + k_g) / J)`; then lines at 0.6 to 2.4 `w_n` in turn on the 0.25 Hz grid
//! (amplitudes from a critically damped guess of the response), 0.5 s of settling and two 4 s
//! windows demodulated (angle X, this joint's torque `T = N Kt i_adc`, the other joint's `T_o`):
//! 46 s a joint with the pilot.
//!
//! **Bound.** The linear fit's Cramér-Rao 1-sigma (the inverse Fisher information of the
//! window-scattered lines, [`linear`]) and the linear estimate's scatter under the model (over
//! its draws of the unknown sub-count start and of the current loop's noise) in quadrature,
//! times `sqrt(1 + 1/DRAWS)` for the bias's own error, times `sqrt(chi^2/dof)` of the measured
//! angle lines against the model's where that exceeds one.
//!
//! **Measured, default scenario (stiff set, ADC noise on, `identify`'s Stribeck fit).** Shoulder
//! sigma0 +0.36 % (1-sigma 1.9 %), sigma1 +0.93 % (1.4 %); elbow sigma0 +0.03 % (1.0 %), sigma1
//! -0.25 % (1.0 %); the model's chi^2/dof 3.8 / 3.5. The linear fit alone read sigma0 -13 %,
//! sigma1 +2.6 / +1.8 %.

use firmware_core::joint::Joint;
use nalgebra::{Complex, Matrix2, Vector2};

mod linear;
mod model;

pub use model::Statics;

use super::run;
use crate::cli::Failure;
use crate::pool::{Pool, Speedup};
use crate::runner::Runner;
use crate::scenario::{LoopKind, Scenario};

type C = Complex<f64>;

/// The demodulation window, s: the dither's period; the lines lie on its grid.
const WINDOW: f64 = 4.0;
/// Windows per line.
const WINDOWS: usize = 2;
/// Settling after a line starts, s.
const SEGMENT_SETTLE: f64 = 0.5;
/// The lines, as multiples of the pilot's resonance.
const RATIOS: [f64; 5] = [0.6, 0.85, 1.2, 1.7, 2.4];
/// A line's angle amplitude, encoder counts.
const LINE_COUNTS: f64 = 1.5;
/// The dither's lines, Hz.
const DITHER: [f64; 1] = [0.25];
/// Each dither line's angle amplitude, encoder counts.
const DITHER_COUNTS: f64 = 1.0;

/// One line of a joint's measured presliding response.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ResponsePoint {
    /// Frequency, Hz.
    pub f: f64,
    /// Torque amplitude measured (N Kt i_adc), N m.
    pub torque: f64,
    /// Angle amplitude measured (encoder), rad.
    pub angle: f64,
    /// The friction's impedance `F / X` at `f` (the inertia, gravity and the other joint's
    /// coupling removed with the fitted model), real part, N m/rad: `sigma0`, as measured (the
    /// linear fit's bias, which the identified parameters have removed, still in it).
    pub re: f64,
    /// Its imaginary part, N m/rad: `(sigma1 + sigma2) w`.
    pub im: f64,
    /// 1-sigma of `re` and of `im` each (the period-to-period scatter), N m/rad.
    pub sd: f64,
}

/// A joint's bristle parameters from the presliding response.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Bristle {
    /// Bristle stiffness sigma0, N m/rad.
    pub sigma0: f64,
    /// Presliding damping `sigma1 + sigma2`, N m s/rad.
    pub damping: f64,
    /// 1-sigma of sigma0, N m/rad: the linear fit's Cramér-Rao bound and the estimator's scatter
    /// under the model (sub-count start, loop noise) in quadrature (module doc, **Bound**).
    pub sigma0_sd: f64,
    /// 1-sigma of the damping (so of sigma1), N m s/rad, as `sigma0_sd`.
    pub damping_sd: f64,
    /// `chi^2 / dof` of the measured angle lines (both joints') against the model's at the
    /// identified parameters: near 1 when the model explains them to within their scatter.
    pub chi2_dof: f64,
    /// `chi^2 / dof` of the linear fit (the window scatter as the noise): far above 1, the
    /// linear model's error the correction removes.
    pub linear_chi2_dof: f64,
    /// The linear fit's bias under the model that was removed, `[sigma0, damping]`, N m/rad and
    /// N m s/rad.
    pub bias: [f64; 2],
    /// The largest bristle deflection, `sigma0 max|x - mean x| / Fs` (`z / z_ss` at the
    /// break-away level), from the encoder, the joint's creep over the run included.
    pub peak_ratio: f64,
    /// The angle's RMS over the demodulated periods, encoder counts.
    pub angle_rms_counts: f64,
    /// One encoder count at the joint, rad.
    pub count: f64,
    /// Simulated time of this joint's runs (pilot and main), s.
    pub duration: f64,
    /// The measured lines.
    pub points: Vec<ResponsePoint>,
}

/// The arm linearised about the hold: inertia `D` (kg m^2) and gravity Jacobian `K_g = dg/dq`
/// (N m/rad).
#[derive(Clone, Copy)]
pub(super) struct Mechanics {
    pub(super) d: Matrix2<f64>,
    pub(super) kg: Matrix2<f64>,
}

impl Mechanics {
    fn at(sc: &Scenario, q: &Vector2<f64>) -> Result<Self, Failure> {
        let probe = Runner::new(sc)?;
        let arm = *probe.plant().arm();
        let h = 1e-6;
        let mut kg = Matrix2::zeros();
        for c in 0..2 {
            let (mut qp, mut qm) = (*q, *q);
            qp[c] += h;
            qm[c] -= h;
            kg.set_column(c, &((arm.gravity(&qp) - arm.gravity(&qm)) / (2.0 * h)));
        }
        Ok(Self {
            d: arm.inertia(q),
            kg,
        })
    }

    /// `K_g - w^2 D + diag(sigma0_i + j w d_i)`, N m/rad; `theta = [sigma0_0, d_0, sigma0_1, d_1]`.
    pub(super) fn impedance(&self, w: f64, theta: &[f64; 4]) -> [[C; 2]; 2] {
        let mut z = [[C::new(0.0, 0.0); 2]; 2];
        for (r, row) in z.iter_mut().enumerate() {
            for (c, e) in row.iter_mut().enumerate() {
                *e = C::new(self.kg[(r, c)] - w * w * self.d[(r, c)], 0.0);
            }
            row[r] += C::new(theta[2 * r], w * theta[2 * r + 1]);
        }
        z
    }
}

/// One run's demodulated lines and the measurements they came from.
pub(super) struct Record {
    pub(super) joint: Joint,
    pub(super) mech: Mechanics,
    /// Line frequencies, Hz.
    pub(super) f: Vec<f64>,
    /// Per window, per line: the excited joint's angle X (rad), its torque T, the other's T_o
    /// (N m).
    pub(super) lines: Vec<Vec<[C; 3]>>,
    /// Largest `|x - mean x|` and RMS of the excited joint's angle, rad.
    peak: f64,
    rms: f64,
    /// One encoder count of each joint, rad.
    pub(super) count: [f64; 2],
    /// Simulated time, s.
    duration: f64,
    /// The excitation, for demodulating a model's response the same way.
    pub(super) plan: Plan,
    /// The model's gravity at `q0`, N m (the hold the torques are measured against).
    pub(super) hold: Vector2<f64>,
    /// Every tick: time (s), both joints' measured torques `N Kt i_adc` (N m).
    pub(super) t: Vec<f64>,
    pub(super) tau: [Vec<f64>; 2],
    /// The drive's tick, s.
    pub(super) tick: f64,
    /// Each joint's `N Kt`, N m/A.
    pub(super) kt: [f64; 2],
    /// The current loop's crossover, rad/s.
    pub(super) current_bandwidth: f64,
    /// The ADC noise, 1-sigma, A, from the measured currents' tick-to-tick differences.
    pub(super) adc_noise: f64,
}

impl Record {
    /// Line `k` averaged over the windows.
    pub(super) fn mean(&self, k: usize) -> [C; 3] {
        mean_of(&self.lines, k)
    }
}

/// Line `k` of `lines` (per window, per line) averaged over the windows.
pub(super) fn mean_of<const N: usize>(lines: &[Vec<[C; N]>], k: usize) -> [C; N] {
    let n = lines.len() as f64;
    let mut m = [C::new(0.0, 0.0); N];
    for p in lines {
        for (a, b) in m.iter_mut().zip(p[k]) {
            *a += b / n;
        }
    }
    m
}

/// An excitation: segments in turn, each a sum of lines (Hz, N m, rad), over a slow dither
/// (lines Hz, N m, on all the time); each segment settles, then `windows` windows of `window`
/// s are demodulated at its lines.
#[derive(Clone)]
pub(super) struct Plan {
    segments: Vec<Vec<(f64, f64, f64)>>,
    dither: Vec<(f64, f64)>,
    window: f64,
    windows: usize,
    /// Settling at the start of the run and at each segment's, s.
    settle: (f64, f64),
}

impl Plan {
    fn segment_length(&self) -> f64 {
        self.settle.1 + self.window * self.windows as f64
    }

    fn duration(&self) -> f64 {
        self.settle.0 + self.segment_length() * self.segments.len() as f64
    }

    /// The lines' frequencies in order, Hz.
    fn frequencies(&self) -> Vec<f64> {
        self.segments.iter().flatten().map(|l| l.0).collect()
    }
}

/// Current mode on `joint` holding it against the model's gravity at the start angle, plus
/// the plan's signal (`sum a sin(2 pi f (t - t_seg) + phi)` of the segment's lines and the
/// dither's `sum a sin(2 pi f t)`); each window demodulated at its segment's lines.
fn excite(sc: &Scenario, joint: Joint, plan: &Plan) -> Result<Record, Failure> {
    use std::f64::consts::TAU;
    let (j, o) = (joint.index(), 1 - joint.index());
    let kt = Joint::ALL.map(|jj| sc.motor.joint_torque_constant(jj));
    // the hold current: the model's gravity at the scenario's start angle (the reference's
    // start, where the drive holds)
    let probe = Runner::new(sc)?;
    let plant = probe.plant();
    let q0 = Vector2::new(plant.joint(Joint::Shoulder).q, plant.joint(Joint::Elbow).q);
    let i_hold = plant.arm().gravity(&q0)[j] / kt[j];
    let (t0, seg) = (plan.settle.0, plan.segment_length());
    let segments: Vec<Vec<(f64, f64, f64)>> = plan
        .segments
        .iter()
        .map(|l| l.iter().map(|&(f, a, p)| (TAU * f, a / kt[j], p)).collect())
        .collect();
    let dither: Vec<(f64, f64)> = plan
        .dither
        .iter()
        .map(|&(f, a)| (TAU * f, a / kt[j]))
        .collect();
    let duration = plan.duration();
    let (rows, _) = run(
        sc,
        joint,
        LoopKind::Current,
        duration,
        Box::new(move |t| {
            let k = ((t - t0) / seg).floor();
            let lines = if k >= 0.0 {
                segments.get(k as usize)
            } else {
                None
            };
            let ts = t - t0 - k * seg;
            i_hold
                + dither
                    .iter()
                    .map(|&(w, a)| a * triangle(w * t))
                    .sum::<f64>()
                + lines.map_or(0.0, |l| {
                    l.iter().map(|&(w, a, p)| a * (w * ts + p).sin()).sum()
                })
        }),
    )?;
    // the drive's measurements only: encoder angle and ADC currents
    let angle = |r: &crate::runner::TraceRow, i: usize| r.measured[i][0];
    let used: Vec<_> = rows.iter().filter(|r| r.t >= t0).collect();
    let x_ref = used.first().map_or(0.0, |r| angle(r, j));
    let n_used = used.len().max(1) as f64;
    let q = Vector2::new(
        used.iter().map(|r| angle(r, 0)).sum::<f64>() / n_used,
        used.iter().map(|r| angle(r, 1)).sum::<f64>() / n_used,
    );
    let x_mean = q[j] - x_ref;
    let (mut peak, mut sq) = (0.0f64, 0.0);
    for r in &used {
        let x = angle(r, j) - x_ref;
        peak = peak.max((x - x_mean).abs());
        sq += (x - x_mean) * (x - x_mean);
    }
    let t: Vec<f64> = rows.iter().map(|r| r.t).collect();
    let lines = demodulate(plan, &t, |k| {
        let r = &rows[k];
        [
            angle(r, j) - x_ref,
            kt[j] * r.measured[j][2],
            kt[o] * r.measured[o][2],
        ]
    });
    let tau = [0, 1].map(|i| rows.iter().map(|r| kt[i] * r.measured[i][2]).collect());
    // tick-to-tick differences of the excited joint's ADC current: 2 sigma^2 of its white
    // noise (the loop leaves the noise above its crossover in the measurement)
    let di: Vec<f64> = rows
        .windows(2)
        .map(|w| w[1].measured[j][2] - w[0].measured[j][2])
        .collect();
    let adc_noise = (di.iter().map(|d| d * d).sum::<f64>() / (2.0 * di.len().max(1) as f64)).sqrt();
    let tick = sc.simulation.tick;
    Ok(Record {
        joint,
        mech: Mechanics::at(sc, &q)?,
        f: plan.frequencies(),
        lines,
        peak,
        rms: (sq / n_used).sqrt(),
        count: [count(sc, Joint::Shoulder), count(sc, Joint::Elbow)],
        duration,
        plan: plan.clone(),
        hold: plant.arm().gravity(&q0),
        t,
        tau,
        tick,
        kt,
        current_bandwidth: TAU * sc.control.current_bandwidth_hz,
        adc_noise,
    })
}

/// The plan's windows demodulated at their segment's lines: per window, per line, the complex
/// amplitude `2/n sum v_k exp(-j 2 pi f t_k)` of each channel of `v(k)` (sample `k` at `t[k]`).
pub(super) fn demodulate<const N: usize>(
    plan: &Plan,
    t: &[f64],
    v: impl Fn(usize) -> [f64; N],
) -> Vec<Vec<[C; N]>> {
    use std::f64::consts::TAU;
    let (t0, seg) = (plan.settle.0, plan.segment_length());
    let mut first = Vec::new();
    let mut n = 0;
    for l in &plan.segments {
        first.push(n);
        n += l.len();
    }
    let mut out = vec![vec![[C::new(0.0, 0.0); N]; n]; plan.windows];
    let mut samples = vec![vec![0usize; n]; plan.windows];
    for (k, &tk) in t.iter().enumerate() {
        if tk < t0 {
            continue;
        }
        let s = ((tk - t0) / seg).floor() as usize;
        let ts = tk - t0 - s as f64 * seg - plan.settle.1;
        if s >= plan.segments.len() || ts < 0.0 {
            continue;
        }
        let m = ((ts / plan.window) as usize).min(plan.windows - 1);
        let vk = v(k);
        for (i, &(fl, _, _)) in plan.segments[s].iter().enumerate() {
            let e = C::from_polar(1.0, -TAU * fl * tk);
            for (a, b) in out[m][first[s] + i].iter_mut().zip(vk) {
                *a += e * b;
            }
            samples[m][first[s] + i] += 1;
        }
    }
    for (p, c) in out.iter_mut().zip(&samples) {
        for (line, &c) in p.iter_mut().zip(c) {
            for a in line.iter_mut() {
                *a *= 2.0 / c.max(1) as f64;
            }
        }
    }
    out
}

/// The unit triangle wave of phase `p` (rad): 0 at 0, 1 at pi/2, -1 at 3 pi/2, period 2 pi.
fn triangle(p: f64) -> f64 {
    let x = (p / std::f64::consts::TAU + 0.25).rem_euclid(1.0);
    4.0 * (x - 0.5).abs() - 1.0
}

/// One encoder count at `joint`, rad.
fn count(sc: &Scenario, joint: Joint) -> f64 {
    std::f64::consts::TAU
        / (f64::from(sc.sensors.encoder_counts.get(joint)) * sc.motor.gear_ratio.get(joint))
}

/// The pilot and the main run on `joint` (`fs`: the break-away torque, N m, the pilot's scale).
fn experiment(sc: &Scenario, joint: Joint, fs: f64) -> Result<Record, Failure> {
    use std::f64::consts::TAU;
    let j = joint.index();
    let pilot = excite(
        sc,
        joint,
        &Plan {
            segments: vec![(1..=3).map(|k| (f64::from(k), 0.1 * fs, 0.0)).collect()],
            dither: Vec::new(),
            window: 1.0,
            windows: 2,
            settle: (0.5, 0.0),
        },
    )?;
    let jj = pilot.mech.d[(j, j)];
    // sigma0 + k_g = Re(T / X) + J w^2, averaged over the pilot's lines
    let stiffness = (0..pilot.f.len())
        .map(|k| {
            let [x, t, _] = pilot.mean(k);
            let w = TAU * pilot.f[k];
            (t / x).re + jj * w * w
        })
        .sum::<f64>()
        / pilot.f.len() as f64;
    if !(stiffness.is_finite() && stiffness > 0.0) {
        return Err(Failure::Refused(format!(
            "presliding pilot on joint {j}: stiffness {stiffness:.3e} N m/rad (the joint did not \
             stay in presliding, or the encoder did not move)"
        )));
    }
    let wn = (stiffness / jj).sqrt();
    let mut fl: Vec<f64> = RATIOS
        .iter()
        .map(|r| ((r * wn / TAU * WINDOW).round() / WINDOW).max(1.0))
        .collect();
    fl.dedup();
    let q = count(sc, joint);
    let (x_line, x_dither) = (LINE_COUNTS * q, DITHER_COUNTS * q);
    // a critically damped guess of |1/H|, only for the amplitudes
    let damping = 2.0 * (stiffness * jj).sqrt();
    let segments = fl
        .iter()
        .map(|&f| {
            let w = TAU * f;
            vec![(
                f,
                x_line * C::new(stiffness - jj * w * w, damping * w).norm(),
                0.0,
            )]
        })
        .collect();
    let dither = DITHER
        .iter()
        .map(|&f| {
            let w = TAU * f;
            (
                f,
                x_dither * C::new(stiffness - jj * w * w, damping * w).norm(),
            )
        })
        .collect();
    let mut main = excite(
        sc,
        joint,
        &Plan {
            segments,
            dither,
            window: WINDOW,
            windows: WINDOWS,
            settle: (1.0, SEGMENT_SETTLE),
        },
    )?;
    main.duration += pilot.duration;
    Ok(main)
}

/// Both joints' bristles (each joint's experiment independent of the other's, side by side on
/// `pool`; fitted together: the coupling through the arm's inertia brings in the other
/// joint's); `statics`: each joint's static friction from the Stribeck fit (Fs is the pilot's
/// scale and the deflection ratio's reference). With the pool's [`Speedup`] over its maps
/// (the experiments', the model draws').
pub fn bristles(
    sc: &Scenario,
    statics: [Statics; 2],
    pool: &Pool,
) -> Result<([Bristle; 2], Speedup), Failure> {
    let (recs, mut speedup) = pool.map(&Joint::ALL, |_, &joint| {
        experiment(sc, joint, statics[joint.index()].fs)
    });
    let mut recs = recs.into_iter();
    let (Some(shoulder), Some(elbow)) = (recs.next(), recs.next()) else {
        unreachable!("two joints, two records")
    };
    // the shoulder's failure first, as in turn
    let recs = [shoulder?, elbow?];
    let lin = linear::fit(&recs, [&recs[0].lines, &recs[1].lines])?;
    let (cor, s) = model::correct(&recs, &statics, &lin.theta, pool)?;
    speedup += s;
    // the Cramér-Rao 1-sigma from the lines' window scatter and the estimator's scatter under
    // the model in quadrature, the bias's own (its mean over DRAWS) added, scaled by the model's
    // chi^2 where the model does not explain the measured lines
    let scale = ((1.0 + 1.0 / model::DRAWS as f64) * cor.chi2_dof.max(1.0)).sqrt();
    let bound = |i: usize| scale * lin.fisher_sd[i].hypot(cor.spread[i]);
    let out: Vec<Bristle> = recs
        .iter()
        .zip(&lin.var)
        .map(|(rec, var)| {
            let j = rec.joint.index();
            let sd: Vec<f64> = var.iter().map(|v| (0.5 * v).sqrt()).collect();
            let q = rec.count[j];
            let (a, b) = (2 * j, 2 * j + 1);
            Bristle {
                sigma0: cor.theta[a],
                damping: cor.theta[b],
                sigma0_sd: bound(a),
                damping_sd: bound(b),
                chi2_dof: cor.chi2_dof,
                linear_chi2_dof: lin.chi2_dof,
                bias: [cor.bias[a], cor.bias[b]],
                peak_ratio: cor.theta[a] * rec.peak / statics[j].fs,
                angle_rms_counts: rec.rms / q,
                count: q,
                duration: rec.duration,
                points: linear::points(rec, &cor.theta, &sd),
            }
        })
        .collect();
    let [a, b]: [Bristle; 2] = out
        .try_into()
        .map_err(|_| Failure::Refused("presliding fit: two joints expected".into()))?;
    Ok(([a, b], speedup))
}
