//! The Stribeck curve from steady motion in velocity mode: out at +v and back at -v, gravity
//! removed with the arm model, the directions averaged, and a Levenberg-Marquardt fit of
//! `F = Fc + (Fs - Fc) exp(-(v/vs)^2) + sigma2 v`.

use firmware_core::joint::Joint;
use nalgebra::{Matrix4, Vector2, Vector4};

use super::{CurvePoint, run};
use crate::cli::Failure;
use crate::scenario::{LoopKind, Scenario};

/// Measured friction at speed `v` (> 0): out at +v, back at -v, each for `t_run`.
pub(super) fn curve_point(sc: &Scenario, joint: Joint, v: f64) -> Result<CurvePoint, Failure> {
    // at least 40 bristle time constants g/(sigma0 v) at the slowest speeds, at most 0.2 rad out
    let t_run = (0.2 / v).clamp(0.6, 6.0);
    let (rows, runner) = run(
        sc,
        joint,
        LoopKind::Velocity,
        2.0 * t_run,
        Box::new(move |t| if t < t_run { v } else { -v }),
    )?;
    let arm = runner.plant().arm();
    let kt = sc.motor.joint_torque_constant(joint);
    let j = joint.index();
    let mean = |lo: f64, hi: f64| {
        let sel: Vec<f64> = rows
            .iter()
            .filter(|r| r.t >= lo && r.t < hi)
            .map(|r| {
                let q = Vector2::new(r.measured[0][0], r.measured[1][0]);
                kt * r.measured[j][2] - arm.gravity(&q)[j]
            })
            .collect();
        sel.iter().sum::<f64>() / sel.len().max(1) as f64
    };
    // the second half of each leg: past the acceleration and the bristle transient
    let up = mean(0.5 * t_run, t_run);
    let down = mean(1.5 * t_run, 2.0 * t_run);
    let f = 0.5 * (up - down);
    Ok(CurvePoint { v, friction: f })
}

fn stribeck_model(p: &Vector4<f64>, v: f64) -> f64 {
    let vs = p[2].exp();
    p[0] + (p[1] - p[0]) * (-(v / vs) * (v / vs)).exp() + p[3] * v
}

/// Levenberg-Marquardt on `(Fc, Fs, ln vs, sigma2)`.
pub(super) fn fit(points: &[CurvePoint]) -> (Vector4<f64>, f64) {
    let lo = points.first().map_or(0.0, |p| p.friction);
    let hi = points.last().map_or((1.0, 0.0), |p| (p.v, p.friction));
    let mid = points.get(points.len() / 2).map_or(lo, |p| p.friction);
    let mut p = Vector4::new(
        mid,
        lo,
        (points.first().map_or(1e-3, |p| p.v) * 10.0).ln(),
        ((hi.1 - mid) / hi.0).max(0.0),
    );
    let resid = |p: &Vector4<f64>| -> Vec<f64> {
        points
            .iter()
            .map(|c| stribeck_model(p, c.v) - c.friction)
            .collect()
    };
    let cost = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>();
    let mut lambda = 1e-3;
    let mut r = resid(&p);
    for _ in 0..200 {
        let mut jtj = Matrix4::zeros();
        let mut jtr = Vector4::zeros();
        for (k, c) in points.iter().enumerate() {
            let mut row = Vector4::zeros();
            for i in 0..4 {
                let h = 1e-6 * p[i].abs().max(1e-3);
                let mut pp = p;
                pp[i] += h;
                row[i] = (stribeck_model(&pp, c.v) - stribeck_model(&p, c.v)) / h;
            }
            jtj += row * row.transpose();
            jtr += row * r[k];
        }
        let mut improved = false;
        for _ in 0..20 {
            let a = jtj + Matrix4::from_diagonal(&jtj.diagonal()) * lambda;
            let Some(step) = a.lu().solve(&(-jtr)) else {
                break;
            };
            let trial = p + step;
            let rt = resid(&trial);
            if cost(&rt) < cost(&r) {
                p = trial;
                r = rt;
                lambda = (lambda * 0.3).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let rms = (cost(&r) / points.len().max(1) as f64).sqrt();
    (p, rms)
}
