//! Closed-loop cost: ns per 20 kHz control tick of the whole arm (two firmware drives, the
//! arm-level computed torque at 1 kHz, the RK4 plant with its substeps, sensors), and the wall
//! time of the default 10 s scenario. Also the firmware's part alone: one cascade tick.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
use host_sim::runner::Runner;
use host_sim::scenario::Scenario;
use std::hint::black_box;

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
    };
    c.bench_function("firmware cascade tick (host, f32)", |b| {
        b.iter(|| black_box(axis.tick(black_box(&m), black_box(&sp))));
    });
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
