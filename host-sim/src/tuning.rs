//! PID tuning by gradient descent on a step-response cost (second seed), through the drive's
//! own measurements (encoder angle, PLL speed, ADC current) on the simulated plant.
//!
//! Cost of gains θ = (kp, Ti, Td), from the measured response y to a step of size r at t0 over a
//! window T:
//!
//! ```text
//! J = ITAE / (r T^2 / 2) + 2 overshoot + t_settle(2 %) / T + 10 |e_ss| / r + 5 saturation
//!     + 100 if the drive faulted
//! ```
//!
//! and J = 1e3 when the response is not finite or its run diverged ([`Indicators::diverged`]).
//!
//! (ITAE = ∫ (t - t0) |r - y| dt, normalised so that an error that never decays scores 1;
//! saturation = fraction of ticks at the duty or current limit.) The search runs in
//! `log θ` (gains stay positive, steps are relative), with gradients by central differences
//! (6 simulations, δ = 0.05), steepest descent with an Armijo backtracking line search (initial
//! step 0.5 in log units, halved up to 8 times) and, because settling time makes the cost only
//! piecewise smooth, a compass search along the coordinates (steps 0.25, 0.125, 0.0625) when the
//! line search fails. It stops after 20 iterations, when neither finds a lower cost, or when the
//! cost improves by less than 0.1 % twice in a row. Every simulation
//! uses the scenario's seed, so the whole search is deterministic.
//!
//! The simulations that do not depend on one another run on a [`Pool`]: the 6 of each
//! gradient, and the final evaluations of the start and of the result. The line search and the
//! compass search stay sequential (each trial is run only if the one before failed), and the
//! gradient is formed from the costs in their order afterwards, so the search, its gains,
//! costs and simulation count do not depend on the number of threads.

use firmware_core::joint::Joint;

use crate::metrics::step_figures;
use crate::pool::{Pool, Speedup};
use crate::runner::{Divergence, Runner, StepExperiment};
use crate::scenario::{GainOverride, LoopKind, Scenario};

/// Step-response quality indicators.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Indicators {
    /// Overshoot, % of the step.
    pub overshoot_pct: f64,
    /// Time to 90 % of the step, s.
    pub rise_time: f64,
    /// 2 % settling time, s.
    pub settling_time: f64,
    /// Steady-state error (mean over the last 10 % of the window), fraction of the step.
    pub steady_state_error: f64,
    /// ∫ (t - t0) |e| dt, unit-step normalised (s^2).
    pub itae: f64,
    /// Fraction of ticks at the duty or current limit.
    pub saturation: f64,
    /// The drive latched a fault.
    pub faulted: bool,
    /// Peak |current| of the stepped joint, A.
    pub peak_current: f64,
    /// The cost J.
    pub cost: f64,
    /// The step's run diverged ([`Divergence`]; it stopped there and the cost is the
    /// non-finite response's 1e3).
    #[serde(serialize_with = "divergence_json")]
    pub diverged: Option<Divergence>,
}

fn divergence_json<S: serde::Serializer>(d: &Option<Divergence>, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&d.map(|d| d.json()), s)
}

/// A loop's gains as designed or overridden, ideal form.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DesignedGains {
    /// kp.
    pub kp: f64,
    /// Ti, s; `None` without integral action.
    pub ti: Option<f64>,
    /// Td, s.
    pub td: f64,
}

/// Ideal-form gains of one loop as the search moves them (always with an integral time: the
/// search runs in `log Ti`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LoopGains {
    /// kp.
    pub kp: f64,
    /// Ti, s.
    pub ti: f64,
    /// Td, s.
    pub td: f64,
}

/// The experiment for a loop: step size, step time and window.
pub fn experiment(joint: Joint, loop_kind: LoopKind) -> (StepExperiment, f64) {
    let (size, at, window) = match loop_kind {
        LoopKind::Current => (5.0, 1e-3, 10e-3),
        LoopKind::Velocity => (0.2, 10e-3, 0.15),
        LoopKind::Position => (0.02, 50e-3, 1.0),
    };
    (
        StepExperiment {
            joint,
            loop_kind,
            size,
            at,
        },
        window,
    )
}

/// Simulate the step with `gains` on the experiment's loop; indicators and the measured
/// response `(t, y)`.
pub fn evaluate(
    sc: &Scenario,
    e: &StepExperiment,
    window: f64,
    g: &LoopGains,
) -> Result<(Indicators, Vec<(f64, f64)>), String> {
    let mut sc = sc.clone();
    sc.simulation.duration = e.at + window;
    sc.simulation.trace_decimation = 1;
    sc.faults.clear();
    sc.gains
        .retain(|o| !(o.joint == e.joint && o.loop_kind == e.loop_kind));
    sc.gains.push(GainOverride {
        joint: e.joint,
        loop_kind: e.loop_kind,
        kp: g.kp,
        ti: Some(g.ti),
        td: g.td,
        setpoint_weight: None,
    });
    let mut runner = Runner::with_step(&sc, *e)?;
    let (rows, m) = runner.run(|_| {});
    // a run a signal stopped scores nothing: the search ends here
    crate::interrupt::check().map_err(|i| i.to_string())?;
    let k = match e.loop_kind {
        LoopKind::Position => 0,
        LoopKind::Velocity => 1,
        LoopKind::Current => 2,
    };
    let resp: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.t, r.measured[e.joint.index()][k]))
        .collect();
    let f = step_figures(&resp, e.at, 0.0, e.size, 0.02);
    let after: Vec<&(f64, f64)> = resp.iter().filter(|p| p.0 >= e.at).collect();
    let dt = sc.simulation.tick;
    let itae = after
        .iter()
        .map(|(t, y)| (t - e.at) * ((e.size - y) / e.size).abs() * dt)
        .sum::<f64>();
    let tail = &after[after.len() - after.len() / 10..];
    let ss =
        (tail.iter().map(|(_, y)| e.size - y).sum::<f64>() / tail.len().max(1) as f64 / e.size)
            .abs();
    let j = e.joint.index();
    let limit = sc.motor.current_limit.get(e.joint);
    let sat = rows
        .iter()
        .filter(|r| r.t >= e.at)
        .filter(|r| r.duty[j].abs() >= 0.949 || r.i[j].abs() >= 0.98 * limit)
        .count() as f64
        / after.len().max(1) as f64;
    let finite = m.diverged.is_none() && resp.iter().all(|p| p.1.is_finite());
    let faulted = !m.faults.is_empty();
    let mut ind = Indicators {
        overshoot_pct: 100.0 * f.overshoot,
        rise_time: f.rise_time_90,
        settling_time: f.settling_time,
        steady_state_error: ss,
        itae,
        saturation: sat,
        faulted,
        peak_current: m.peak_current_a[j],
        cost: 0.0,
        diverged: m.diverged,
    };
    ind.cost = if finite {
        itae / (window * window / 2.0)
            + 2.0 * f.overshoot
            + f.settling_time / window
            + 10.0 * ss
            + 5.0 * sat
            + if faulted { 100.0 } else { 0.0 }
    } else {
        1e3
    };
    Ok((ind, resp))
}

/// One iteration of the search.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Iteration {
    /// Iteration number (0: the start).
    pub k: usize,
    /// Gains.
    pub gains: LoopGains,
    /// Cost.
    pub cost: f64,
    /// Accepted step length in log units (0 at the start).
    pub step: f64,
}

/// The outcome of a search.
#[derive(Debug, Clone)]
pub struct Tuned {
    /// Iterations, the start first.
    pub iterations: Vec<Iteration>,
    /// Start: gains, indicators, response.
    pub initial: (LoopGains, Indicators, Vec<(f64, f64)>),
    /// Result: gains, indicators, response.
    pub tuned: (LoopGains, Indicators, Vec<(f64, f64)>),
    /// Simulations run.
    pub simulations: usize,
}

fn gains_of(theta: [f64; 3]) -> LoopGains {
    LoopGains {
        kp: theta[0].exp(),
        ti: theta[1].exp(),
        td: theta[2].exp(),
    }
}

/// Gradient descent from `start` on the experiment of `loop_kind` at `joint`, the independent
/// simulations on `pool`; the result and the pool's [`Speedup`] over its maps (a timing, not
/// part of the result: the result is the same bit for bit whatever the pool's size).
pub fn tune(
    sc: &Scenario,
    joint: Joint,
    loop_kind: LoopKind,
    start: LoopGains,
    pool: &Pool,
    mut log: impl FnMut(&Iteration),
) -> Result<(Tuned, Speedup), String> {
    let (e, window) = experiment(joint, loop_kind);
    let cost = |theta: [f64; 3]| -> Result<f64, String> {
        Ok(evaluate(sc, &e, window, &gains_of(theta))?.0.cost)
    };
    let mut sims = 0usize;
    let mut speedup = Speedup::none(pool.jobs());
    let mut theta = [start.kp.ln(), start.ti.ln(), start.td.max(1e-9).ln()];
    sims += 1;
    let mut j = cost(theta)?;
    let mut iterations = vec![Iteration {
        k: 0,
        gains: gains_of(theta),
        cost: j,
        step: 0.0,
    }];
    log(&iterations[0]);
    let (delta, mut small) = (0.05, 0);
    for k in 1..=20 {
        // the central differences: theta + delta e_i and theta - delta e_i for each i, in
        // that order, side by side; the first failure in that order is the search's
        let probes: Vec<[f64; 3]> = (0..6)
            .map(|p| {
                let mut t = theta;
                t[p / 2] += if p % 2 == 0 { delta } else { -delta };
                t
            })
            .collect();
        let (costs, s) = pool.map(&probes, |_, t| cost(*t));
        speedup += s;
        sims += probes.len();
        let costs = costs.into_iter().collect::<Result<Vec<f64>, String>>()?;
        let g: [f64; 3] =
            std::array::from_fn(|i| (costs[2 * i] - costs[2 * i + 1]) / (2.0 * delta));
        let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 1e-12) {
            break;
        }
        let d = g.map(|x| -x / norm);
        let mut alpha = 0.5;
        let mut accepted = None;
        for _ in 0..8 {
            let trial = [0, 1, 2].map(|i| theta[i] + alpha * d[i]);
            sims += 1;
            let jt = cost(trial)?;
            if jt <= j - 1e-4 * alpha * norm {
                accepted = Some((trial, jt));
                break;
            }
            alpha *= 0.5;
        }
        // the cost is only piecewise smooth (settling time jumps as the response crosses the
        // band), so a finite-difference gradient can point nowhere useful: fall back to a
        // compass search along each coordinate before giving up
        if accepted.is_none() {
            'compass: for step in [0.25, 0.125, 0.0625] {
                for i in 0..3 {
                    for sign in [1.0, -1.0] {
                        let mut trial = theta;
                        trial[i] += sign * step;
                        sims += 1;
                        let jt = cost(trial)?;
                        if jt < j * (1.0 - 1e-4) {
                            accepted = Some((trial, jt));
                            alpha = step;
                            break 'compass;
                        }
                    }
                }
            }
        }
        let Some((trial, jt)) = accepted else { break };
        let improvement = (j - jt) / j.abs().max(1e-12);
        theta = trial;
        j = jt;
        let it = Iteration {
            k,
            gains: gains_of(theta),
            cost: j,
            step: alpha,
        };
        log(&it);
        iterations.push(it);
        small = if improvement < 1e-3 { small + 1 } else { 0 };
        if small >= 2 {
            break;
        }
    }
    let best = gains_of(theta);
    let (ends, s) = pool.map(&[start, best], |_, g| evaluate(sc, &e, window, g));
    speedup += s;
    let mut ends = ends.into_iter();
    let (Some(initial), Some(tuned)) = (ends.next(), ends.next()) else {
        unreachable!("two evaluations, two results")
    };
    let ((ind0, r0), (ind1, r1)) = (initial?, tuned?);
    Ok((
        Tuned {
            iterations,
            initial: (start, ind0, r0),
            tuned: (best, ind1, r1),
            simulations: sims + 2,
        },
        speedup,
    ))
}

/// The gains joint `joint`'s `loop_kind` loop has in `sc` (bandwidth design or override), in
/// ideal form (`Ti = kp/ki`, `None` without integral action; `Td = kd/kp`).
pub fn scenario_gains(
    sc: &Scenario,
    joint: Joint,
    loop_kind: LoopKind,
) -> Result<DesignedGains, String> {
    let r = Runner::new(sc)?;
    let c = r.cascade_config(joint);
    let pid = match loop_kind {
        LoopKind::Current => &c.current_loop,
        LoopKind::Velocity => &c.velocity_loop,
        LoopKind::Position => &c.position_loop,
    };
    let (kp, ki, kd) = pid.gains.parallel();
    let (kp, ki, kd) = (f64::from(kp), f64::from(ki), f64::from(kd));
    Ok(DesignedGains {
        kp,
        ti: (ki > 0.0).then(|| kp / ki),
        td: if kp > 0.0 { kd / kp } else { 0.0 },
    })
}

/// The TOML block a scenario accepts as is (append it to the scenario file).
pub fn toml_block(joint: Joint, loop_kind: LoopKind, g: &LoopGains) -> String {
    let entry = GainOverride {
        joint,
        loop_kind,
        kp: g.kp,
        ti: Some(g.ti),
        td: g.td,
        setpoint_weight: None,
    };
    format!("[[gains]]\n{}", toml::to_string(&entry).unwrap_or_default())
}
