//! The identification's own model of the presliding runs and the bias correction it gives
//! the linear fit (indirect inference): the same run simulated with candidate bristles, driven
//! by the torques the drive measured, read through the encoder's quantiser and demodulated
//! and fitted exactly as the measurement is. The bristle's nonlinearity under the dither, its
//! creep and the quantiser are then in the model, not a bias.
//!
//! **Model** (deviations `x` from the hold angle, both joints):
//! `D x'' = (T_meas - g(q0)) + n - F(x', z) - K_g x`, with
//! `dz/dt = v - sigma0 |v| z / g(v)`, `F = sigma0 z + sigma1 dz/dt + sigma2 v` and
//! `g(v) = Fc + (Fs - Fc) exp(-(v/vs)^2)` from the Stribeck fit (N m, rad, s); `D`, `K_g` from
//! the arm model at the hold; RK4 over each tick with the torque held at the mean of the tick's
//! two samples. `n` is the current loop's noise torque, which the winding feels and the
//! measurement does not show (the loop cancels the ADC noise in the measured current below its
//! crossover and puts it into the winding): `N Kt` times white noise of the ADC's sigma
//! (measured from the current's tick-to-tick differences), first-order low-passed at the
//! loop's crossover. The excited joint's angle is read as `q_c floor(u + x / q_c)` (`q_c` one
//! count, rad), `u` the sub-count start, unknown: the draws take `u = (k + 1/2) / DRAWS`, each
//! with its own noise seed.
//!
//! **Correction.** With `E[theta_hat](theta)` the linear fit's mean over the draws of the model
//! with parameters `theta`, `theta <- theta_meas - (E[theta_hat](theta) - theta)`, twice (the
//! bias varies slowly with theta). The draws' spread is the linear estimate's scatter under
//! the model (the unknown sub-count start and the process noise through the quantiser), the
//! part of the measurement's uncertainty the window scatter does not see.
//!
//! An iteration's draws are independent of one another (each its own start and seed) and run
//! side by side on the [`Pool`]; their estimates are averaged in the draws' order afterwards,
//! so the correction is the same bit for bit whatever the number of threads.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::{C, Record, demodulate, mean_of};
use crate::pool::{Pool, Speedup};

/// A joint's static friction from the Stribeck fit (N m, N m, rad/s, N m s/rad).
#[derive(Debug, Clone, Copy)]
pub struct Statics {
    /// Coulomb level Fc, N m.
    pub fc: f64,
    /// Break-away level Fs, N m.
    pub fs: f64,
    /// Stribeck speed vs, rad/s.
    pub vs: f64,
    /// Viscous coefficient sigma2, N m s/rad.
    pub sigma2: f64,
}

/// The excited joint's demodulated angle lines (per window, per line, rad) of the model of
/// `rec` with `theta = [sigma0_0, sigma1_0, sigma0_1, sigma1_1]` (N m/rad, N m s/rad), start
/// offset `u` (counts), noise draw `seed` (None: no process noise).
pub(super) fn simulate(
    rec: &Record,
    statics: &[Statics; 2],
    theta: &[f64; 4],
    u: f64,
    seed: Option<u64>,
) -> Vec<Vec<C>> {
    let j = rec.joint.index();
    let h = rec.tick;
    let dinv = rec.mech.d.try_inverse().unwrap_or_default();
    let kg = rec.mech.kg;
    let s0 = [theta[0], theta[2]];
    let s1 = [theta[1], theta[3]];
    let deriv = |s: &[f64; 6], tau: &[f64; 2]| -> [f64; 6] {
        // s = [x0, x1, v0, v1, z0, z1]
        let mut f = [0.0; 2];
        let mut zd = [0.0; 2];
        for i in 0..2 {
            let (v, z, st) = (s[2 + i], s[4 + i], &statics[i]);
            let g = st.fc + (st.fs - st.fc) * (-(v / st.vs) * (v / st.vs)).exp();
            zd[i] = v - s0[i] * v.abs() * z / g;
            f[i] = s0[i] * z + s1[i] * zd[i] + st.sigma2 * v;
        }
        let r0 = tau[0] - f[0] - kg[(0, 0)] * s[0] - kg[(0, 1)] * s[1];
        let r1 = tau[1] - f[1] - kg[(1, 0)] * s[0] - kg[(1, 1)] * s[1];
        [
            s[2],
            s[3],
            dinv[(0, 0)] * r0 + dinv[(0, 1)] * r1,
            dinv[(1, 0)] * r0 + dinv[(1, 1)] * r1,
            zd[0],
            zd[1],
        ]
    };
    let n = rec.t.len();
    let mut x = vec![0.0; n];
    let mut s = [0.0f64; 6];
    // process noise: white per tick, first-order low-pass at the current loop's crossover
    let mut rng = seed.map(ChaCha8Rng::seed_from_u64);
    let normal = Normal::new(0.0, 1.0).unwrap_or_else(|_| unreachable!());
    let alpha = -(-rec.current_bandwidth * h).exp_m1();
    let sigma = [0, 1].map(|i| rec.kt[i] * rec.adc_noise);
    let mut lp = [0.0f64; 2];
    for (k, xk) in x.iter_mut().enumerate() {
        *xk = s[j];
        if k + 1 == n {
            break;
        }
        let mut tau = [0, 1].map(|i| 0.5 * (rec.tau[i][k] + rec.tau[i][k + 1]) - rec.hold[i]);
        if let Some(r) = rng.as_mut() {
            for i in 0..2 {
                lp[i] += alpha * (sigma[i] * normal.sample(r) - lp[i]);
                tau[i] += lp[i];
            }
        }
        let k1 = deriv(&s, &tau);
        let s2: [f64; 6] = std::array::from_fn(|i| s[i] + 0.5 * h * k1[i]);
        let k2 = deriv(&s2, &tau);
        let s3: [f64; 6] = std::array::from_fn(|i| s[i] + 0.5 * h * k2[i]);
        let k3 = deriv(&s3, &tau);
        let s4: [f64; 6] = std::array::from_fn(|i| s[i] + h * k3[i]);
        let k4 = deriv(&s4, &tau);
        for i in 0..6 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    let q = rec.count[j];
    demodulate(&rec.plan, &rec.t, |k| [q * (u + x[k] / q).floor()])
        .into_iter()
        .map(|w| w.into_iter().map(|[c]| c).collect())
        .collect()
}

/// The linear fit's bias under the model, removed: `theta` (as the linear fit's,
/// `[sigma0_0, d_0, sigma0_1, d_1]`, `d = sigma1 + sigma2`), with the estimator's scatter.
pub(super) struct Corrected {
    /// The corrected parameters, N m/rad and N m s/rad.
    pub(super) theta: [f64; 4],
    /// The linear fit's bias at `theta` (the model's mean estimate less its parameters).
    pub(super) bias: [f64; 4],
    /// The linear estimate's 1-sigma scatter over the model's draws (sub-count start, noise).
    pub(super) spread: [f64; 4],
    /// `chi^2 / dof` of the measured angle lines against the model's at `theta`.
    pub(super) chi2_dof: f64,
}

/// Draws of the model per iteration: sub-count starts `(k + 1/2) / DRAWS` and noise seeds.
pub(super) const DRAWS: usize = 6;
/// Iterations of the correction (the bias is evaluated at the corrected parameters).
const ITERATIONS: usize = 2;

/// The bias correction (indirect inference): the model of both runs with the parameters
/// `theta`, driven by the measured torques, read through the encoder and fitted by the same
/// linear fit, gives the estimator's mean `E[theta_hat](theta)` over the unknown sub-count
/// start and the process noise; `theta <- theta_meas - (E[theta_hat](theta) - theta)`. The
/// draws on `pool`, with its [`Speedup`] over the iterations' maps.
pub(super) fn correct(
    recs: &[Record; 2],
    statics: &[Statics; 2],
    measured: &[f64; 4],
    pool: &Pool,
) -> Result<(Corrected, Speedup), crate::cli::Failure> {
    let mut speedup = Speedup::none(pool.jobs());
    let mut theta = *measured;
    let mut bias = [0.0; 4];
    let mut spread = [0.0; 4];
    // the last iteration's model lines: per draw, per record, per line (window mean), rad
    let mut xs: Vec<Vec<Vec<C>>> = Vec::new();
    for _ in 0..ITERATIONS {
        let model = [
            theta[0],
            (theta[1] - statics[0].sigma2).max(0.0),
            theta[2],
            (theta[3] - statics[1].sigma2).max(0.0),
        ];
        // per draw: the linear fit's estimate and the model's lines (per record, per line)
        let draws: Vec<usize> = (0..DRAWS).collect();
        let (out, s) = pool.map(&draws, |_, &k| {
            let u = (k as f64 + 0.5) / DRAWS as f64;
            let lines: Vec<Vec<Vec<[C; 3]>>> = recs
                .iter()
                .map(|rec| {
                    let x = simulate(rec, statics, &model, u, Some(k as u64 + 1));
                    rec.lines
                        .iter()
                        .zip(x)
                        .map(|(w, xw)| w.iter().zip(xw).map(|(l, x)| [x, l[1], l[2]]).collect())
                        .collect()
                })
                .collect();
            let fit = super::linear::fit(recs, [&lines[0], &lines[1]])?;
            let x: Vec<Vec<C>> = recs
                .iter()
                .zip(&lines)
                .map(|(rec, l)| (0..rec.f.len()).map(|k| mean_of(l, k)[0]).collect())
                .collect();
            Ok::<_, crate::cli::Failure>((fit.theta, x))
        });
        speedup += s;
        let mut est = Vec::new();
        xs.clear();
        for draw in out {
            let (theta_hat, x) = draw?;
            est.push(theta_hat);
            xs.push(x);
        }
        let n = est.len() as f64;
        for i in 0..4 {
            let m = est.iter().map(|e| e[i]).sum::<f64>() / n;
            spread[i] = (est.iter().map(|e| (e[i] - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            bias[i] = m - theta[i];
        }
        theta = std::array::from_fn(|i| measured[i] - bias[i]);
    }
    // the measured lines against the model's: each line's variance is the model's over the
    // draws (the unknown sub-count start and the process noise), its mean's added
    let kk = xs.len() as f64;
    let (mut chi2, mut lines) = (0.0f64, 0.0f64);
    for (r, rec) in recs.iter().enumerate() {
        for k in 0..rec.f.len() {
            let m = xs.iter().map(|d| d[r][k]).sum::<C>() / kk;
            let v = xs.iter().map(|d| (d[r][k] - m).norm_sqr()).sum::<f64>() / (kk - 1.0);
            chi2 += 2.0 * (rec.mean(k)[0] - m).norm_sqr() / (v * (1.0 + 1.0 / kk));
            lines += 1.0;
        }
    }
    Ok((
        Corrected {
            theta,
            bias,
            spread,
            chi2_dof: chi2 / (2.0 * lines - 4.0).max(1.0),
        },
        speedup,
    ))
}
