//! Closed-loop cost: ns per 20 kHz control tick of the whole arm (two firmware drives, the
//! arm-level computed torque at 1 kHz, the RK4 plant with its substeps, sensors), and the wall
//! time of the default 10 s scenario. Also its parts alone, replaying a closed-loop second of the
//! default scenario: the plant tick (RK4 substeps) under the recorded armature voltages, the
//! two-axis firmware stack under the recorded sensor readings, and one cascade tick. Last, the
//! round trip between two cores, which bounds what running the plant and the firmware on
//! separate cores could gain.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
use firmware_core::joint::Joint;
use firmware_core::servo::ServoInputs;
use host_sim::runner::Runner;
use host_sim::scenario::Scenario;
use host_sim::sensors::Sensors;
use std::hint::black_box;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

fn closed_loop(c: &mut Criterion) {
    let sc = Scenario::default_scenario();
    let mut runner = Runner::new(&sc).unwrap();
    // warm up into the steady circle
    for _ in 0..40_000 {
        runner.step();
    }
    c.bench_function("closed-loop tick (default scenario)", |b| {
        b.iter(|| black_box(runner.step()));
    });
    parts(c, &sc, &mut runner);
    let mut g = c.benchmark_group("scenario");
    g.sample_size(10);
    g.bench_function("default 10 s scenario", |b| {
        b.iter(|| {
            let mut r = Runner::new(&sc).unwrap();
            black_box(r.run(|_| {}).1.rms_task_error_mm)
        });
    });
    g.finish();
    let mut axis = Cascade::new(&CascadeConfig::spec_default()).unwrap();
    axis.set_mode(Mode::Position).unwrap();
    let m = Measurement {
        position: 0.01,
        velocity: Some(0.1),
        current: 1.0,
        bus_voltage: 48.0,
    };
    let sp = Setpoint {
        position: 0.02,
        velocity: 0.1,
        torque: 1.0,
        current: 0.0,
        current_feedforward: 0.0,
    };
    c.bench_function("firmware cascade tick (host, f32)", |b| {
        b.iter(|| black_box(axis.tick(black_box(&m), black_box(&sp))));
    });
}

/// The plant and the firmware stack alone, each replaying 20 000 ticks (1 s) of the closed loop
/// cyclically: the plant from its state at the start of that second under the voltages the
/// drives applied, the stack under what the sensors read.
fn parts(c: &mut Criterion, sc: &Scenario, runner: &mut Runner) {
    const N: usize = 20_000;
    let bus = sc.motor.bus_voltage;
    let plant0 = runner.plant().clone();
    let servo0 = runner.servo().clone();
    let mut sensors = Sensors::new(&sc.sensors, 7).unwrap();
    let (mut volts, mut inputs) = (Vec::with_capacity(N), Vec::with_capacity(N));
    for _ in 0..N {
        // the duty of tick k - 1 is applied over tick k
        volts.push(runner.last_duty().map(|d| Some(f64::from(d) * bus)));
        runner.step();
        let p = runner.plant();
        inputs.push(ServoInputs {
            encoder: Joint::ALL.map(|j| sensors.encoder(j, p.motor_angle(j))),
            link_encoder: [0; 2],
            current: Joint::ALL.map(|j| sensors.current(j, p.joint(j).i)),
            bus_voltage: bus as f32,
        });
    }
    let (mut plant, mut k) = (plant0.clone(), 0);
    c.bench_function("plant tick (RK4, default scenario)", |b| {
        b.iter(|| {
            if k == N {
                (plant, k) = (plant0.clone(), 0);
            }
            plant.step(volts[k], bus);
            k += 1;
            black_box(plant.motor_angle(Joint::Shoulder))
        });
    });
    let (mut servo, mut k) = (servo0.clone(), 0);
    c.bench_function("firmware stack tick (two axes, host, f32)", |b| {
        b.iter(|| {
            if k == N {
                (servo, k) = (servo0.clone(), 0);
            }
            let out = servo.tick(black_box(&inputs[k]));
            k += 1;
            black_box(out)
        });
    });
}

/// A value handed to another thread and back, each side spinning on the other's cache line.
/// With the plant on one core and the firmware on another, each tick's cycle (the plant's
/// state to the firmware, its duty back to the plant for the tick after) crosses twice.
fn handoff(c: &mut Criterion) {
    if std::thread::available_parallelism().map_or(1, |n| n.get()) < 2 {
        return;
    }
    #[repr(align(128))]
    struct Line(AtomicU64);
    let lines = Arc::new((Line(AtomicU64::new(0)), Line(AtomicU64::new(0))));
    let stop = Arc::new(AtomicBool::new(false));
    let echo = {
        let (lines, stop) = (lines.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut seen = 0;
            while !stop.load(Ordering::Relaxed) {
                let v = lines.0.0.load(Ordering::Acquire);
                if v != seen {
                    seen = v;
                    lines.1.0.store(v, Ordering::Release);
                }
                std::hint::spin_loop();
            }
        })
    };
    let mut n = 0u64;
    c.bench_function("round trip between two cores (spinning threads)", |b| {
        b.iter(|| {
            n += 1;
            lines.0.0.store(n, Ordering::Release);
            while lines.1.0.load(Ordering::Acquire) != n {
                std::hint::spin_loop();
            }
        });
    });
    stop.store(true, Ordering::Relaxed);
    echo.join().ok();
}

criterion_group!(benches, closed_loop, handoff);
criterion_main!(benches);
