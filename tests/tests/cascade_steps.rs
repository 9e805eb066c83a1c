//! The SPEC-default cascade against the exactly discretised SPEC motor (host-sim's
//! `LinearMotor`), with the one-tick computation delay of a real drive.
//!
//! Design values (see `CascadeConfig::tuned`): ωc = 2π·1 kHz, ωv = 2π·100 Hz, ωp = 2π·10 Hz,
//! tick h = 50 µs, velocity loop every 4 ticks, position loop every 20. The current and velocity
//! steps stay inside the linear range (no limit reached), so their bounds follow from the design;
//! the position step saturates the current for its first few ms (the P loop asks 3.1 rad/s at
//! once, 128 A through the velocity PI) and still has to meet the first-order bounds:
//!
//! * current: closed loop `ωc/(s + ωc)` delayed by the computation delay; 90 % rise at
//!   `ln 10 / ωc = 0.366 ms`, 2 % settling at `ln 50 / ωc = 0.623 ms`, no overshoot;
//! * velocity: `(2a s + a^2)/(s + a)^2` with `a = ωv/2`: 13.5 % overshoot at `t = 2/a`, 2 % settling
//!   at `5.7/a = 18.1 ms`; the current-loop lag, the velocity sample-and-hold and the
//!   computation delay (≈ 0.3 ms, 11° at ωv) add a few points of overshoot;
//! * position: the inner loops are 10x faster, so `ωp/(s + ωp)`: no overshoot, 2 % settling at
//!   `ln 50 / ωp = 62 ms`.

use firmware_core::cascade::{CascadeConfig, Mode, Setpoint};
use host_sim::joint::{Feedback, JointLoop, Sample};
use servo_tests::{StepFigures, step_figures};
use std::f64::consts::TAU;

const WC: f64 = TAU * 1000.0;
const WV: f64 = TAU * 100.0;
const WP: f64 = TAU * 10.0;
const H: f64 = 50e-6;

fn run(mode: Mode, sp: Setpoint, ticks: usize, feedback: Feedback) -> Vec<Sample> {
    let mut j = JointLoop::new(&CascadeConfig::spec_default(), 0.0, 48.0, feedback).unwrap();
    j.cascade.set_mode(mode).unwrap();
    let s = j.run(ticks, &sp, 0.0);
    assert!(
        s.iter().all(|s| s.command.fault.is_none()),
        "unexpected fault"
    );
    s
}

fn figures(s: &[Sample], y: impl Fn(&Sample) -> f64, target: f64) -> StepFigures {
    let pts: Vec<_> = s.iter().map(|s| (s.t, y(s))).collect();
    step_figures(&pts, 0.0, 0.0, target, 0.02)
}

#[test]
fn current_step_is_first_order_at_the_design_bandwidth() {
    let i_ref = 5.0;
    let s = run(
        Mode::Current,
        Setpoint {
            current: 5.0,
            ..Setpoint::default()
        },
        400,
        Feedback::Exact,
    );
    let f = figures(&s, |s| s.i, i_ref);
    assert!(f.overshoot < 0.01, "{f:?}");
    // 0.366 ms analytic, + up to 1.5 ticks of delay (computation + sample)
    assert!(
        f.rise_time_90 > 0.366e-3 && f.rise_time_90 < 0.366e-3 + 1.5 * H,
        "{f:?}"
    );
    assert!(f.settling_time < 0.623e-3 + 1.5 * H, "{f:?}");
    assert!(f.final_error.abs() < 1e-4, "{f:?}");
    // the whole trajectory against 1 - exp(-ωc (t - h)): the loop is the continuous design
    // delayed by one tick, up to O(ωc h) = 0.3 rad of extra phase
    let worst = s
        .iter()
        .map(|s| (s.i / i_ref - (1.0 - (-(WC * (s.t - H)).max(0.0)).exp())).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.08, "worst deviation {worst}");
}

#[test]
fn velocity_step_meets_the_pi_design() {
    let s = run(
        Mode::Velocity,
        Setpoint {
            velocity: 0.2,
            ..Setpoint::default()
        },
        2000,
        Feedback::Exact,
    );
    let f = figures(&s, |s| s.w, 0.2);
    let a = WV / 2.0;
    let t_peak = 2.0 / a;
    assert!(
        f.overshoot > 0.10 && f.overshoot < 0.20,
        "{f:?} (design 0.135)"
    );
    assert!(
        f.settling_time < 1.2 * 5.7 / a,
        "{f:?} (design {} s)",
        5.7 / a
    );
    assert!(f.final_error.abs() < 1e-4, "{f:?}");
    // the peak lands near the design's t = 2/a
    let peak = s.iter().max_by(|x, y| x.w.total_cmp(&y.w)).unwrap();
    assert!(
        (peak.t - t_peak).abs() < 0.25 * t_peak,
        "peak at {} s, design {t_peak}",
        peak.t
    );
    // inside the linear range: the current limit was never reached
    assert!(s.iter().all(|s| s.command.current_ref.abs() < 19.0));
}

#[test]
fn position_step_is_first_order_at_the_position_bandwidth() {
    for feedback in [
        Feedback::Exact,
        Feedback::Encoder {
            counts_per_rev: 16384,
            bandwidth: 2000.0,
        },
    ] {
        let s = run(
            Mode::Position,
            Setpoint {
                position: 0.05,
                ..Setpoint::default()
            },
            4000,
            feedback,
        );
        let f = figures(&s, |s| s.q, 0.05);
        let design = 50f64.ln() / WP;
        assert!(f.overshoot < 0.01, "{feedback:?} {f:?}");
        assert!(
            f.settling_time > 0.8 * design && f.settling_time < 1.2 * design,
            "{feedback:?} {f:?} design {design}"
        );
        // final error: within 2 encoder counts at the joint (2π/16384/100 = 3.8 µrad each)
        assert!((f.final_error * 0.05).abs() < 7.7e-6, "{feedback:?} {f:?}");
    }
}

#[test]
fn position_hold_rejects_a_load_torque() {
    // 50 N m on the joint (9 A): the velocity PI's integrator takes it up with no steady error
    let mut j = JointLoop::new(&CascadeConfig::spec_default(), 0.0, 48.0, Feedback::Exact).unwrap();
    j.cascade.set_mode(Mode::Position).unwrap();
    let s = j.run(8000, &Setpoint::default(), 50.0);
    let last = s.last().unwrap();
    assert!(last.command.fault.is_none());
    assert!(last.q.abs() < 1e-5, "q = {}", last.q);
    assert!((last.i - 50.0 / 5.6).abs() < 0.01, "i = {}", last.i);
    // peak deflection: the load is a torque step into the velocity loop; bounded by
    // the loop stiffness; measured 0.89 mrad, bound 2 mrad
    let peak = s.iter().map(|s| s.q.abs()).fold(0.0, f64::max);
    assert!(peak < 2e-3, "peak {peak}");
}

#[test]
fn velocity_from_the_position_pll_tracks_the_reference() {
    let s = run(
        Mode::Velocity,
        Setpoint {
            velocity: 1.0,
            ..Setpoint::default()
        },
        4000,
        Feedback::PositionOnly,
    );
    let tail = &s[3000..];
    let mean = tail.iter().map(|s| s.w).sum::<f64>() / tail.len() as f64;
    assert!((mean - 1.0).abs() < 1e-3, "mean {mean}");
}

#[test]
fn mode_switches_are_bumpless() {
    // current -> velocity -> position while moving: the current reference must not jump at a
    // switch by more than the normal tick-to-tick change of a smooth response
    let mut j = JointLoop::new(&CascadeConfig::spec_default(), 0.0, 48.0, Feedback::Exact).unwrap();
    j.cascade.set_mode(Mode::Current).unwrap();
    j.run(
        400,
        &Setpoint {
            current: 3.0,
            ..Setpoint::default()
        },
        0.0,
    );
    let before = j.step(
        &Setpoint {
            current: 3.0,
            ..Setpoint::default()
        },
        0.0,
    );
    j.cascade.set_mode(Mode::Velocity).unwrap();
    let sp_v = Setpoint {
        velocity: before.w as f32,
        ..Setpoint::default()
    };
    let after = j.step(&sp_v, 0.0);
    assert!(
        (after.command.current_ref - before.command.current_ref).abs() < 1e-3,
        "{before:?} -> {after:?}"
    );
    assert!((after.command.duty - before.command.duty).abs() < 0.01);
    let s = j.run(400, &sp_v, 0.0);
    let before = *s.last().unwrap();
    j.cascade.set_mode(Mode::Position).unwrap();
    let sp_p = Setpoint {
        position: before.q as f32,
        velocity: before.w as f32,
        ..Setpoint::default()
    };
    let after = j.step(&sp_p, 0.0);
    assert!((after.command.velocity_ref - before.command.velocity_ref).abs() < 1e-3);
    assert!((after.command.current_ref - before.command.current_ref).abs() < 0.05);
    assert!((after.command.duty - before.command.duty).abs() < 0.01);
}
