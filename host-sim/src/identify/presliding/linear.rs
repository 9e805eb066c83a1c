//! The linear fit of the presliding lines: the arm linearised about the hold,
//! `T = (K_g - w^2 D + diag(sigma0_i + j w d_i)) X` (`d = sigma1 + sigma2`), both joints' runs
//! together, four parameters by Gauss-Newton on the residuals `(T - T_model) / X`, each line
//! weighted by its window-to-window variance. It is the output-error fit's start and the
//! frame its response points are shown in.
//!
//! The other joint's angle is below a count and not used; its row gives it,
//! `X_o = (T_o - Z_oj X) / Z_oo`, so the excited joint's torque is `T = Z_jj X + Z_jo X_o`.

use nalgebra::{DMatrix, DVector};

use super::{C, Record, ResponsePoint, mean_of};
use crate::cli::Failure;

/// The linear fit: `theta = [sigma0_0, d_0, sigma0_1, d_1]` (N m/rad, N m s/rad).
pub(super) struct LinearFit {
    pub(super) theta: [f64; 4],
    /// Per record, per line: the variance of the complex mean's residual, (N m/rad)^2.
    pub(super) var: Vec<Vec<f64>>,
    /// The Cramér-Rao 1-sigma of `theta` from the lines' window scatter: the roots of the
    /// inverse Fisher information's diagonal.
    pub(super) fisher_sd: [f64; 4],
    /// The fit's `chi^2 / dof`.
    pub(super) chi2_dof: f64,
}

/// Residual `(T - T_model) / X` of `rec`'s line `k` (values `v = [X, T, T_o]`), N m/rad.
pub(super) fn residual(rec: &Record, k: usize, v: [C; 3], theta: &[f64; 4]) -> C {
    let (j, o) = (rec.joint.index(), 1 - rec.joint.index());
    let z = rec.mech.impedance(std::f64::consts::TAU * rec.f[k], theta);
    let [x, t, t_o] = v;
    let x_o = (t_o - z[o][j] * x) / z[o][o];
    (t - z[j][j] * x - z[j][o] * x_o) / x
}

/// Fit both joints' bristles to both records' `lines` (per record, per window, per line:
/// `[X, T, T_o]`; the records' own or a model's).
pub(super) fn fit(recs: &[Record; 2], lines: [&[Vec<[C; 3]>]; 2]) -> Result<LinearFit, Failure> {
    use std::f64::consts::TAU;
    // start: each joint alone (no coupling), a linear fit per joint
    let mut theta = [0.0; 4];
    for (rec, l) in recs.iter().zip(lines) {
        let j = rec.joint.index();
        let (mut s, mut ws, mut d, mut wd) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..rec.f.len() {
            let w = TAU * rec.f[k];
            let [x, t, _] = mean_of(l, k);
            let y = t / x - (rec.mech.kg[(j, j)] - w * w * rec.mech.d[(j, j)]);
            s += y.re;
            ws += 1.0;
            d += y.im * w;
            wd += w * w;
        }
        theta[2 * j] = s / ws;
        theta[2 * j + 1] = d / wd;
    }
    // each line's variance (of the complex mean): its angle's relative noise is about the same
    // on every line (the quantiser and the process noise scale with the line), so the
    // residual's is `|T/X|^2` times the relative window scatter of `T_m - y X_m`, pooled over
    // the record's lines (`2 (M - 1)` real degrees of freedom a line, not two)
    let var: Vec<Vec<f64>> = recs
        .iter()
        .zip(lines)
        .map(|(rec, l)| {
            let m = l.len() as f64;
            let n = rec.f.len();
            let rel: f64 = (0..n)
                .map(|k| {
                    let mean = mean_of(l, k);
                    let r0 = residual(rec, k, mean, &theta);
                    let y = mean[1] / mean[0];
                    l.iter()
                        .map(|p| {
                            ((residual(rec, k, p[k], &theta) - r0) * p[k][0] / mean[0] / y)
                                .norm_sqr()
                        })
                        .sum::<f64>()
                        / (m * (m - 1.0))
                })
                .sum::<f64>()
                / n as f64;
            (0..n)
                .map(|k| {
                    let mean = mean_of(l, k);
                    rel * (mean[1] / mean[0]).norm_sqr()
                })
                .collect()
        })
        .collect();
    let resid = |theta: &[f64; 4]| -> DVector<f64> {
        let mut r = Vec::new();
        for ((rec, var), l) in recs.iter().zip(&var).zip(lines) {
            for (k, v) in var.iter().enumerate() {
                let e = residual(rec, k, mean_of(l, k), theta) / (0.5 * v).sqrt();
                r.push(e.re);
                r.push(e.im);
            }
        }
        DVector::from_vec(r)
    };
    let jac = |theta: &[f64; 4]| -> DMatrix<f64> {
        let r0 = resid(theta);
        let mut jm = DMatrix::zeros(r0.len(), 4);
        for i in 0..4 {
            let h = 1e-6 * theta[i].abs().max(1.0);
            let mut tp = *theta;
            tp[i] += h;
            jm.set_column(i, &((resid(&tp) - &r0) / h));
        }
        jm
    };
    for _ in 0..20 {
        let r = resid(&theta);
        let jm = jac(&theta);
        let Some(step) = (jm.transpose() * &jm).lu().solve(&(-(jm.transpose() * r))) else {
            break;
        };
        for (t, s) in theta.iter_mut().zip(step.iter()) {
            *t += s;
        }
        if step
            .iter()
            .zip(theta)
            .all(|(s, t)| s.abs() <= 1e-10 * t.abs())
        {
            break;
        }
    }
    if !theta.iter().all(|t| t.is_finite() && *t > 0.0) {
        return Err(Failure::Refused(format!(
            "presliding fit: {theta:?} (the lines do not determine the bristles)"
        )));
    }
    let r = resid(&theta);
    let jm = jac(&theta);
    let chi2_dof = r.norm_squared() / (r.len() as f64 - 4.0).max(1.0);
    let Some(cov) = (jm.transpose() * &jm).try_inverse() else {
        return Err(Failure::Refused(
            "presliding fit: the lines do not determine sigma0 and sigma1 (singular information)"
                .into(),
        ));
    };
    let fisher_sd = std::array::from_fn(|i| cov[(i, i)].sqrt());
    Ok(LinearFit {
        theta,
        var,
        fisher_sd,
        chi2_dof,
    })
}

/// `rec`'s lines as the friction's impedance `F / X` with `theta`'s model of the rest (inertia,
/// gravity, the other joint), and `sd` each line's 1-sigma in N m/rad.
pub(super) fn points(rec: &Record, theta: &[f64; 4], sd: &[f64]) -> Vec<ResponsePoint> {
    let j = rec.joint.index();
    (0..rec.f.len())
        .map(|k| {
            let mean = rec.mean(k);
            let y = residual(rec, k, mean, theta)
                + C::new(
                    theta[2 * j],
                    std::f64::consts::TAU * rec.f[k] * theta[2 * j + 1],
                );
            ResponsePoint {
                f: rec.f[k],
                torque: mean[1].norm(),
                angle: mean[0].norm(),
                re: y.re,
                im: y.im,
                sd: sd[k],
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::Matrix2;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    use super::super::{Mechanics, Plan, Record};
    use super::*;
    use firmware_core::joint::Joint;

    /// Both joints' true bristles, `[sigma0_0, d_0, sigma0_1, d_1]` (N m/rad, N m s/rad; `d`
    /// = sigma1 + sigma2), and the linearised arm about a hold (a paper-arm-like inertia and
    /// gravity stiffness, coupled).
    const THETA: [f64; 4] = [400.0, 4.0, 150.0, 1.2];

    fn mechanics() -> Mechanics {
        Mechanics {
            d: Matrix2::new(9.3, 0.45, 0.45, 0.62),
            kg: Matrix2::new(40.0, 6.0, 6.0, 6.0),
        }
    }

    /// The record of `joint` excited at `f` (Hz): only what the fit reads is filled in.
    fn record(joint: Joint, f: Vec<f64>) -> Record {
        Record {
            joint,
            mech: mechanics(),
            f,
            lines: Vec::new(),
            peak: 0.0,
            rms: 0.0,
            count: [3.8e-4; 2],
            duration: 0.0,
            plan: Plan {
                segments: Vec::new(),
                dither: Vec::new(),
                window: 4.0,
                windows: 0,
                settle: (0.0, 0.0),
            },
            hold: nalgebra::Vector2::zeros(),
            t: Vec::new(),
            tau: [Vec::new(), Vec::new()],
            tick: 50e-6,
            kt: [5.6; 2],
            current_bandwidth: 6283.0,
            adc_noise: 0.02,
        }
    }

    /// `windows` windows of `rec`'s lines from the exact linear model at `THETA`: the excited
    /// joint's angle `X` (1.5 counts), the other joint's a small fraction of it (held), both
    /// torques `T = Z X`, and on the excited joint's torque a complex Gaussian error of `rel`
    /// times its magnitude per window (the fit's noise model: the same relative scatter on
    /// every line).
    fn lines(rec: &Record, windows: usize, rel: f64, rng: &mut ChaCha8Rng) -> Vec<Vec<[C; 3]>> {
        let (j, o) = (rec.joint.index(), 1 - rec.joint.index());
        let n = Normal::new(0.0, rel / std::f64::consts::SQRT_2).unwrap();
        (0..windows)
            .map(|_| {
                rec.f
                    .iter()
                    .map(|&f| {
                        let z = rec.mech.impedance(std::f64::consts::TAU * f, &THETA);
                        let x = C::new(5.7e-4, 0.0);
                        let x_o = C::new(-0.02, 0.01) * x;
                        let t = z[j][j] * x + z[j][o] * x_o;
                        let t_o = z[o][j] * x + z[o][o] * x_o;
                        let e = C::new(n.sample(rng), n.sample(rng)) * t.norm();
                        [x, t + e, t_o]
                    })
                    .collect()
            })
            .collect()
    }

    /// The lines at 0.6 to 2.4 of each joint's bristle resonance `sqrt((sigma0 + k_g)/D)`.
    fn records() -> [Record; 2] {
        Joint::ALL.map(|joint| {
            let j = joint.index();
            let m = mechanics();
            let wn = ((THETA[2 * j] + m.kg[(j, j)]) / m.d[(j, j)]).sqrt();
            let f = [0.6, 0.85, 1.2, 1.7, 2.4]
                .iter()
                .map(|r| r * wn / std::f64::consts::TAU)
                .collect();
            record(joint, f)
        })
    }

    /// Noise-free lines give the bristles back exactly (to the Gauss-Newton's tolerance); with
    /// 1 % relative noise, over 200 noise draws, the fitted parameters scatter about the truth
    /// as the fit's stated Cramér-Rao 1-sigma says: the mean within 3 standard errors of the
    /// truth, the scatter of `(theta - truth) / sd` within 0.8 to 1.25 (its own sampling error
    /// over 200 draws is 5 %, and the stated sd carries the pooled variance estimate's, 70
    /// degrees of freedom a record: 8.5 %), and the fit's `chi^2 / dof` about 1.
    #[test]
    fn the_linear_fit_recovers_the_bristles_with_its_stated_sigma() {
        let recs = records();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // a noise of 1e-12 keeps the weights finite
        let exact = [
            lines(&recs[0], 8, 1e-12, &mut rng),
            lines(&recs[1], 8, 1e-12, &mut rng),
        ];
        let fit0 = fit(&recs, [&exact[0], &exact[1]]).unwrap();
        for (got, want) in fit0.theta.iter().zip(THETA) {
            assert!((got / want - 1.0).abs() < 1e-6, "{:?}", fit0.theta);
        }

        let trials = 200;
        let mut z = vec![[0.0f64; 4]; trials];
        let mut err = vec![[0.0f64; 4]; trials];
        let mut sd = [0.0f64; 4];
        let mut chi2 = 0.0;
        for k in 0..trials {
            let l = [
                lines(&recs[0], 8, 0.01, &mut rng),
                lines(&recs[1], 8, 0.01, &mut rng),
            ];
            let fit = fit(&recs, [&l[0], &l[1]]).unwrap();
            for i in 0..4 {
                err[k][i] = fit.theta[i] - THETA[i];
                z[k][i] = err[k][i] / fit.fisher_sd[i];
                sd[i] += fit.fisher_sd[i] / trials as f64;
            }
            chi2 += fit.chi2_dof / trials as f64;
        }
        for i in 0..4 {
            let mean = err.iter().map(|e| e[i]).sum::<f64>() / trials as f64;
            let spread = (err.iter().map(|e| (e[i] - mean).powi(2)).sum::<f64>()
                / (trials as f64 - 1.0))
                .sqrt();
            let zs = (z.iter().map(|z| z[i] * z[i]).sum::<f64>() / trials as f64).sqrt();
            println!(
                "theta[{i}] = {}: mean error {:+.3e} ({:+.3} %), scatter {:.3e}, stated 1-sigma \
                 {:.3e} ({:.3} %), RMS of error / sigma {zs:.3}",
                THETA[i],
                mean,
                100.0 * mean / THETA[i],
                spread,
                sd[i],
                100.0 * sd[i] / THETA[i]
            );
            assert!(
                mean.abs() < 3.0 * spread / (trials as f64).sqrt(),
                "theta[{i}]: biased by {mean}"
            );
            assert!(zs > 0.8 && zs < 1.25, "theta[{i}]: error / sigma RMS {zs}");
        }
        println!("chi^2 / dof {chi2:.3}");
        assert!(chi2 > 0.8 && chi2 < 1.2, "{chi2}");
    }
}
