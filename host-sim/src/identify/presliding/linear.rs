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
