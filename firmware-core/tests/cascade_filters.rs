//! The filters on the velocity loop's output, in the cascade: where they act, that their
//! configuration is validated in scope, and that a mode switch through them is bumpless.

use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
use firmware_core::filter::FilterConfig;
use std::f32::consts::TAU;

/// The velocity loop's sample time in the SPEC cascade (4 ticks of 50 µs), s.
const HV: f32 = 200e-6;

/// Velocity mode at `w_ref = 0` with a measured speed `a sin(2π f t)`: the AC amplitude of the
/// current reference over the last 0.2 s of 1 s.
fn current_ref_amplitude(cfg: &CascadeConfig, f: f32, a: f32) -> f32 {
    let mut c = Cascade::new(cfg).unwrap();
    c.set_mode(Mode::Velocity).unwrap();
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    let ticks = 20_000;
    for k in 0..ticks {
        let t = k as f32 * cfg.tick_period;
        let m = Measurement {
            position: 0.0,
            velocity: Some(a * (TAU * f * t).sin()),
            current: 0.0,
            bus_voltage: 48.0,
        };
        let cmd = c.tick(&m, &Setpoint::default());
        assert_eq!(cmd.fault, None);
        if k >= ticks - 4000 {
            lo = lo.min(cmd.current_ref);
            hi = hi.max(cmd.current_ref);
        }
    }
    0.5 * (hi - lo)
}

/// A 20 dB notch at 250 Hz on the velocity loop's output: the current reference's response to
/// a speed error at 250 Hz drops to 0.1 of the unfiltered one (the loop is linear there, the
/// filter is in series), one at 20 Hz is passed within 1 %.
#[test]
fn a_notch_on_the_velocity_output_attenuates_its_frequency_only() {
    let plain = CascadeConfig::spec_default();
    let notched = CascadeConfig {
        filters: [
            Some(FilterConfig::Notch {
                frequency: 250.0,
                width: 100.0,
                depth: 20.0,
            }),
            None,
        ],
        ..plain
    };
    // 0.05 rad/s at 250 Hz: kp 0.05 = 0.33 A in the unfiltered reference, far below the limit
    let a0 = current_ref_amplitude(&plain, 250.0, 0.05);
    let a1 = current_ref_amplitude(&notched, 250.0, 0.05);
    assert!(a0 > 0.1, "unfiltered amplitude {a0} A");
    assert!(
        (a1 / a0 - 0.1).abs() < 0.005,
        "250 Hz: {a1} A against {a0} A, ratio {}",
        a1 / a0
    );
    // a 20 Hz error: the notch's |H(20 Hz)| = 0.9989 (its design), the PI's integral large
    let b0 = current_ref_amplitude(&plain, 20.0, 0.05);
    let b1 = current_ref_amplitude(&notched, 20.0, 0.05);
    let expected = firmware_core::filter::Biquad::new(&notched.filters[0].unwrap(), HV)
        .unwrap()
        .magnitude(20.0, HV);
    assert!(
        (b1 / b0 - expected).abs() < 0.01,
        "20 Hz: ratio {} against |H| = {expected}",
        b1 / b0
    );
}

#[test]
fn filters_are_validated_in_their_scope_at_the_velocity_loop_rate() {
    // 2 kHz is below the tick's 10 kHz Nyquist but above the velocity loop's 2.5 kHz
    let cfg = CascadeConfig {
        filters: [
            None,
            Some(FilterConfig::LowPass {
                frequency: 2600.0,
                q: 0.7,
            }),
        ],
        ..CascadeConfig::spec_default()
    };
    let e = Cascade::new(&cfg).unwrap_err();
    assert_eq!((e.scope, e.field), (Some("filters[1]"), "frequency"));
    assert_eq!(e.to_string(), "filters[1].frequency is out of range");
}

/// From current mode at 3 A into velocity mode: the loop is preloaded on 3 A and the filter
/// settled on it, so the first current references stay at 3 A (no notch transient).
#[test]
fn a_mode_switch_through_the_filters_is_bumpless() {
    let cfg = CascadeConfig {
        filters: [
            Some(FilterConfig::Notch {
                frequency: 150.0,
                width: 80.0,
                depth: 30.0,
            }),
            Some(FilterConfig::LowPass {
                frequency: 800.0,
                q: 0.707,
            }),
        ],
        ..CascadeConfig::spec_default()
    };
    let mut c = Cascade::new(&cfg).unwrap();
    c.set_mode(Mode::Current).unwrap();
    let m = Measurement {
        position: 0.0,
        velocity: Some(1.0),
        current: 3.0,
        bus_voltage: 48.0,
    };
    for _ in 0..40 {
        c.tick(
            &m,
            &Setpoint {
                current: 3.0,
                ..Setpoint::default()
            },
        );
    }
    c.set_mode(Mode::Velocity).unwrap();
    let sp = Setpoint {
        velocity: 1.0,
        ..Setpoint::default()
    };
    for k in 0..40 {
        let cmd = c.tick(&m, &sp);
        assert!(
            (cmd.current_ref - 3.0).abs() < 1e-4,
            "tick {k}: {} A",
            cmd.current_ref
        );
    }
}

/// The disturbance observer in the cascade, velocity mode on the SPEC joint's inertia
/// (`N² Jm`, the loop's design inertia) driven through an ideal current loop (the reference
/// applied as torque `N Kt i_ref`), a 3 N m load stepping on at 0.1 s: the PI alone lets the
/// speed dip by `dw`; with a 200 Hz observer (the loop crosses at 100 Hz) the dip is less than half of it and the
/// estimate settles on the load within 1 %.
#[test]
fn the_disturbance_observer_takes_a_load_step_out_of_the_velocity_loop() {
    use firmware_core::dob::DobConfig;
    let base = CascadeConfig::spec_default();
    let j = base.motor.reflected_inertia();
    let kt = base.motor.joint_torque_constant();
    let dip = |dob: Option<DobConfig>| {
        let mut cfg = base;
        cfg.disturbance_observer = dob;
        let mut c = Cascade::new(&cfg).unwrap();
        c.set_mode(Mode::Velocity).unwrap();
        let (mut w, mut worst) = (1.0f32, 0.0f32);
        let mut last = firmware_core::cascade::Command::default();
        let sp = Setpoint {
            velocity: 1.0,
            ..Setpoint::default()
        };
        for k in 0..8000 {
            let t = k as f32 * cfg.tick_period;
            let m = Measurement {
                position: 0.0,
                velocity: Some(w),
                current: 0.0,
                bus_voltage: 48.0,
            };
            let cmd = c.tick(&m, &sp);
            assert_eq!(cmd.fault, None);
            let load = if t >= 0.1 { 3.0 } else { 0.0 };
            w += cfg.tick_period * (kt * cmd.current_ref - load) / j;
            worst = worst.max(1.0 - w);
            last = cmd;
        }
        (worst, last)
    };
    let (plain, _) = dip(None);
    let (observed, cmd) = dip(Some(DobConfig {
        inertia: j,
        bandwidth: TAU * 200.0,
        limit: 100.0,
    }));
    println!("speed dip {plain:.5} rad/s without, {observed:.5} with the observer");
    assert!(
        plain > 0.0 && observed < 0.5 * plain,
        "{plain} -> {observed}"
    );
    // at the end the load is carried by the feedforward: i_ref N Kt = 3 N m
    assert!(
        (cmd.current_ref * kt - 3.0).abs() < 0.03,
        "{} N m",
        cmd.current_ref * kt
    );
}

/// The amplitude of `x` at `f` Hz (samples every `h` s, an integer number of periods), by
/// projection on `sin` and `cos`.
fn amplitude_at(x: &[f32], f: f32, h: f32) -> f32 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for (k, v) in x.iter().enumerate() {
        let ph = f64::from(TAU * f) * k as f64 * f64::from(h);
        s += f64::from(*v) * ph.sin();
        c += f64::from(*v) * ph.cos();
    }
    (2.0 * (s * s + c * c).sqrt() / x.len() as f64) as f32
}

/// A 20 dB notch at 500 Hz, 100 Hz wide, on the current reference (designed at the 20 kHz
/// tick): in current mode, a 4 A command at 500 Hz on 2 A of DC reaches the current loop at
/// 0.1 of its amplitude (the design's depth; 1 % tolerance: the f32 response at the centre is
/// within 1e-4 of it, the projection over 50 periods after 0.5 s exact to far less) and the DC
/// passes; a 100 Hz command passes within 1 % of the design's |H(100 Hz)|. The same notch
/// at the velocity-loop rate would sit elsewhere (500 Hz there is 0.1 of its Nyquist, not 0.05):
/// the depth measured is the tick-rate design's.
#[test]
fn a_current_reference_notch_attenuates_its_centre_by_its_depth_in_current_mode() {
    let notch = FilterConfig::Notch {
        frequency: 500.0,
        width: 100.0,
        depth: 20.0,
    };
    let cfg = CascadeConfig {
        current_filters: [None, Some(notch)],
        ..CascadeConfig::spec_default()
    };
    let h = cfg.tick_period;
    let run = |f: f32| {
        let mut c = Cascade::new(&cfg).unwrap();
        c.set_mode(Mode::Current).unwrap();
        let mut out = Vec::new();
        let ticks = 12_000; // 0.6 s
        for k in 0..ticks {
            let t = k as f32 * h;
            let m = Measurement {
                position: 0.0,
                velocity: Some(0.0),
                current: 0.0,
                bus_voltage: 48.0,
            };
            let sp = Setpoint {
                current: 2.0 + 4.0 * (TAU * f * t).sin(),
                ..Setpoint::default()
            };
            let cmd = c.tick(&m, &sp);
            assert_eq!(cmd.fault, None);
            if k >= ticks - 2000 {
                out.push(cmd.current_ref);
            }
        }
        out
    };
    let at_centre = run(500.0);
    let a = amplitude_at(&at_centre, 500.0, h);
    let dc = at_centre.iter().sum::<f32>() / at_centre.len() as f32;
    println!("500 Hz: amplitude {a:.5} A of 4 A, DC {dc:.5} A");
    assert!((a / 4.0 - 0.1).abs() < 0.001, "{a} A");
    assert!((dc - 2.0).abs() < 1e-3, "{dc} A");
    let expected = firmware_core::filter::Biquad::new(&notch, h)
        .unwrap()
        .magnitude(100.0, h);
    let b = amplitude_at(&run(100.0), 100.0, h);
    assert!(
        (b / 4.0 - expected).abs() < 0.01,
        "100 Hz: {b} A, |H| {expected}"
    );
}

#[test]
fn current_reference_filters_are_validated_at_the_tick_rate_in_their_scope() {
    // 4 kHz: above the velocity loop's 2.5 kHz Nyquist, below the tick's 10 kHz
    let lp = |frequency| Some(FilterConfig::LowPass { frequency, q: 0.7 });
    let ok = CascadeConfig {
        current_filters: [lp(4000.0), None],
        ..CascadeConfig::spec_default()
    };
    assert!(Cascade::new(&ok).is_ok());
    let bad = CascadeConfig {
        current_filters: [None, lp(10_500.0)],
        ..CascadeConfig::spec_default()
    };
    let e = Cascade::new(&bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        "current_filters[1].frequency is out of range"
    );
}

/// A pure inertia `J = N² Jm` in current mode with a command of 0 and a 3 N m load from
/// 0.05 s: the classic observer `τ̂ = Q(N Kt i_ref - J s ω)` (model torque and speed 0) at
/// `g = 2π 20 Hz` carries the load (i_ref N Kt = 3 N m within 1 % at 0.5 s) and the speed
/// settles `d / (J g)` below where it was, the continuous `Q`'s figure (within 5 %: the
/// observer acts a velocity period late, `g Δ = 0.025`); without it the speed falls on.
#[test]
fn the_observer_carries_a_load_in_current_mode() {
    use firmware_core::dob::DobConfig;
    let base = CascadeConfig::spec_default();
    let j = base.motor.reflected_inertia();
    let kt = base.motor.joint_torque_constant();
    let g = TAU * 20.0;
    let d = 3.0f32;
    let cfg = CascadeConfig {
        disturbance_observer: Some(DobConfig {
            inertia: j,
            bandwidth: g,
            limit: 50.0,
        }),
        ..base
    };
    let mut c = Cascade::new(&cfg).unwrap();
    c.set_mode(Mode::Current).unwrap();
    let mut w = 0.0f32;
    let mut cmd = firmware_core::cascade::Command::default();
    for k in 0..10_000 {
        let t = k as f32 * cfg.tick_period;
        let m = Measurement {
            position: 0.0,
            velocity: Some(w),
            current: 0.0,
            bus_voltage: 48.0,
        };
        cmd = c.tick(&m, &Setpoint::default());
        assert_eq!(cmd.fault, None);
        let load = if t >= 0.05 { d } else { 0.0 };
        w += cfg.tick_period * (kt * cmd.current_ref - load) / j;
    }
    let analytic = d / (j * g);
    println!(
        "current mode: i_ref N Kt {:.4} N m, estimate {:.4} N m, speed {w:.5} rad/s (d/(J g) = {analytic:.5})",
        cmd.current_ref * kt,
        c.disturbance()
    );
    assert!((cmd.current_ref * kt - d).abs() < 0.01 * d);
    assert!(
        (-w / analytic - 1.0).abs() < 0.05,
        "{w} against -{analytic}"
    );
}

/// A current command beyond the limit on a free inertia: the current loop receives the
/// limit, and the observer, fed what it received, sees no disturbance (fed the command it
/// would read the 5 A the limit took off as one). Likewise in velocity mode with the PI at
/// its limit and a current feedforward of 3 A on a load of 3 A (an exact anticogging table):
/// the limit takes the feedforward off, the plant accelerates on 17 A, and the observer,
/// fed the 20 A received less the 3 A feedforward, reads 0 (fed the PI's 20 A alone, the
/// review's finding, it read 3 A N Kt = 16.8 N m).
#[test]
fn the_observer_is_fed_the_current_the_loop_receives() {
    use firmware_core::dob::DobConfig;
    let base = CascadeConfig::spec_default();
    let j = base.motor.reflected_inertia();
    let kt = base.motor.joint_torque_constant();
    let cfg = CascadeConfig {
        disturbance_observer: Some(DobConfig {
            inertia: j,
            bandwidth: TAU * 50.0,
            limit: 100.0,
        }),
        ..base
    };
    let run = |mode: Mode, sp: Setpoint, load: f32| {
        let mut c = Cascade::new(&cfg).unwrap();
        c.set_mode(mode).unwrap();
        let mut w = 0.0f32;
        let mut worst = 0.0f32;
        for _ in 0..200 {
            // 10 ms
            let m = Measurement {
                position: 0.0,
                velocity: Some(w),
                current: 0.0,
                bus_voltage: 48.0,
            };
            let cmd = c.tick(&m, &sp);
            assert_eq!(cmd.fault, None);
            assert!(cmd.current_ref <= 20.0);
            w += cfg.tick_period * (kt * cmd.current_ref - load) / j;
            worst = worst.max(c.disturbance().abs());
        }
        (worst, w)
    };
    let (over, w) = run(
        Mode::Current,
        Setpoint {
            current: 25.0,
            ..Setpoint::default()
        },
        0.0,
    );
    println!("current mode at the limit: |τ̂| <= {over:.2e} N m, speed {w:.3} rad/s");
    assert!(over < 0.01, "{over} N m");
    assert!((w - 0.01 * 20.0 * kt / j).abs() < 0.01);
    let (saturated, w) = run(
        Mode::Velocity,
        Setpoint {
            velocity: 6.0,
            current_feedforward: 3.0,
            ..Setpoint::default()
        },
        3.0 * kt,
    );
    println!("velocity mode at the limit: |τ̂| <= {saturated:.2e} N m, speed {w:.3} rad/s");
    assert!(saturated < 0.05, "{saturated} N m");
}
