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
use firmware_core::pid::{AntiWindup, Gains, PidConfig};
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
    // the loop stiffness; measured 0.890 mrad, bound 1.07 mrad (+20 %)
    let peak = s.iter().map(|s| s.q.abs()).fold(0.0, f64::max);
    assert!(peak < 1.07e-3, "peak {peak}");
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

/// The cascade up to velocity mode, moving: 400 ticks of 3 A in current mode (the joint
/// reaches about 0.9 rad/s), a switch to velocity mode at the speed reached, then `velocity_ticks`
/// in velocity mode. Returns the loop and the last sample.
fn moving_in_velocity_mode(cfg: &CascadeConfig, velocity_ticks: usize) -> (JointLoop, Sample) {
    let mut j = JointLoop::new(cfg, 0.0, 48.0, Feedback::Exact).unwrap();
    j.cascade.set_mode(Mode::Current).unwrap();
    let sp_i = Setpoint {
        current: 3.0,
        ..Setpoint::default()
    };
    j.run(400, &sp_i, 0.0);
    let before = j.step(&sp_i, 0.0);
    // current -> velocity: the velocity PI is preloaded with the 3 A being held; without the
    // preload its first output would be kp (w_ref - w) + 0 ≈ 0 A, a 3 A bump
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
    let s = j.run(velocity_ticks, &sp_v, 0.0);
    (j, *s.last().unwrap())
}

/// The switch into position mode happens with a position error of 0.05 rad and no velocity
/// feedforward while the joint turns at about 0.9 rad/s, the speed the velocity mode holds.
/// The tick counts put the switch on a tick where both outer loops run (the loops run on ticks
/// 1, 21, 41, ... and 1, 5, 9, ... counted from the start of current mode; the switch is tick
/// 801).
const SWITCH_ERROR: f32 = 0.05;

fn position_switch(cfg: &CascadeConfig) -> (Sample, Vec<Sample>) {
    let (mut j, before) = moving_in_velocity_mode(cfg, 398);
    assert!(
        (before.t / H - 800.0).abs() < 1e-3,
        "switch tick {}",
        before.t / H
    );
    assert!(before.w > 0.5, "speed at the switch {}", before.w);
    j.cascade.set_mode(Mode::Position).unwrap();
    let sp_p = Setpoint {
        position: before.q as f32 + SWITCH_ERROR,
        ..Setpoint::default()
    };
    (before, j.run(21, &sp_p, 0.0))
}

#[test]
fn mode_switches_are_bumpless() {
    // A position loop with integral action (Ti = 10/ωp), which a preload can set: its first
    // output must be the velocity reference being held, w_v ≈ 0.9 rad/s. A switch without the
    // preload (integrator at 0) outputs kp e + w_ff = ωp · 0.05 = 3.14 rad/s: a velocity-reference
    // jump of about 2.2 rad/s, and through the velocity PI (kp_v = J ωv / (N Kt) = 41 A per
    // rad/s) a current-reference jump to the 20 A limit.
    let mut cfg = CascadeConfig::spec_default();
    let kp = WP as f32;
    cfg.position_loop = PidConfig {
        anti_windup: AntiWindup::BackCalculation {
            tracking_time: 10.0 / kp,
        },
        ..PidConfig::new(
            Gains::Ideal {
                kp,
                ti: Some(10.0 / kp),
                td: 0.0,
            },
            (-6.0, 6.0),
        )
    };
    let (before, after) = position_switch(&cfg);
    let held = before.command.velocity_ref;
    let first = after[0];
    // the switch tick: the position loop ran and gave exactly the held reference (f32
    // rounding of terms of a few rad/s: 1e-5), so the velocity PI saw no change and the current
    // reference moved only by its own tick-to-tick change (measured 0.0013 A; bound 0.05 A
    // against the 20 A jump)
    assert!(
        (first.command.velocity_ref - held).abs() < 1e-5,
        "{before:?} -> {first:?}"
    );
    assert!((first.command.current_ref - before.command.current_ref).abs() < 0.05);
    assert!((first.command.duty - before.command.duty).abs() < 0.01);
    // the next position update, 20 ticks (1 ms) on: the reference moves by what the loop
    // itself does, -kp w Np h + ki Np h e = -62.8 · 0.91 · 1e-3 + 395 · 1e-3 · 0.05 = -0.038
    // rad/s (measured 0.0377), 0.077 at most whatever the signs; bound 0.1 (a non-preloaded
    // switch: 2.2 rad/s)
    let worst = after
        .iter()
        .map(|s| (s.command.velocity_ref - held).abs())
        .fold(0.0f32, f32::max);
    println!(
        "held {held} rad/s, current reference {} -> {} A, velocity reference moved by up to {worst}",
        before.command.current_ref, first.command.current_ref
    );
    assert!(worst < 0.1, "velocity reference moved by {worst} rad/s");
    assert!(after.iter().all(|s| s.command.fault.is_none()));

    // The default position loop is a P (ki = 0): there is no state to preload, so the same
    // switch does give the non-preloaded output kp e = ωp (0.05 - w h) = 3.139 rad/s, measured
    // against the held speed. Kept as a check that the switch above is the one that would show
    // a bump (and as a record of the limitation of a P position loop).
    let (before, after) = position_switch(&CascadeConfig::spec_default());
    let bump = after[0].command.velocity_ref;
    // e at the switch tick: the joint has moved on by w h = 4.6e-5 rad since `before`
    let e = (before.q as f32 + SWITCH_ERROR) - after[0].q as f32;
    let expected = WP as f32 * e;
    assert!(
        (bump - expected).abs() < 1e-4 * expected,
        "{bump} vs kp e = {expected} (held {})",
        before.command.velocity_ref
    );
    assert!((bump - before.command.velocity_ref).abs() > 2.0);
}
