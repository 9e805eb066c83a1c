//! Step-response figures of merit: overshoot, rise and settling time.

/// Figures of a step response from `y0` towards `target`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFigures {
    /// Peak overshoot past the target, as a fraction of the step size.
    pub overshoot: f64,
    /// Time after which the response stays within `band` (fraction of the step) of the target, s.
    pub settling_time: f64,
    /// Time to first reach 90 % of the step, s (`f64::INFINITY` if never).
    pub rise_time_90: f64,
    /// Final value error, as a fraction of the step.
    pub final_error: f64,
}

/// Figures of the response `(t, y)` to a step from `y0` to `target` applied at `t0`.
pub fn step_figures(
    samples: &[(f64, f64)],
    t0: f64,
    y0: f64,
    target: f64,
    band: f64,
) -> StepFigures {
    let size = target - y0;
    let norm = |y: f64| (y - y0) / size;
    let mut overshoot = 0.0f64;
    let mut settling_time = t0;
    let mut rise_time_90 = f64::INFINITY;
    for &(t, y) in samples.iter().filter(|(t, _)| *t >= t0) {
        let x = norm(y);
        overshoot = overshoot.max(x - 1.0);
        if (x - 1.0).abs() > band {
            settling_time = t - t0;
        }
        if x >= 0.9 && rise_time_90.is_infinite() {
            rise_time_90 = t - t0;
        }
    }
    let last = samples.last().map_or(y0, |s| s.1);
    StepFigures {
        overshoot,
        settling_time,
        rise_time_90,
        final_error: norm(last) - 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// First-order lag 1 - exp(-t/τ): no overshoot, 2 % settling at τ ln 50, 90 % at τ ln 10.
    #[test]
    fn figures_of_a_first_order_lag() {
        let tau = 0.01;
        let s: Vec<_> = (0..=10_000)
            .map(|k| {
                let t = k as f64 * 1e-5;
                (t, 1.0 - (-t / tau).exp())
            })
            .collect();
        let f = step_figures(&s, 0.0, 0.0, 1.0, 0.02);
        assert!(f.overshoot.abs() < 1e-12);
        assert!((f.settling_time - tau * 50f64.ln()).abs() < 2e-5);
        assert!((f.rise_time_90 - tau * 10f64.ln()).abs() < 2e-5);
    }
}
