//! Host criterion benches of the functions `tools/cycle-count` measures on the emulated
//! Cortex-M4 (same inputs as the `sliding` case), for comparison.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use firmware_core::arm::Arm;
use firmware_core::arm::computed_torque::{ComputedTorque, JointReference};
use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
use firmware_core::fault::{FaultInputs, FaultMonitor};
use firmware_core::friction::compensation::CompensationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
use nalgebra::Vector2;
use std::hint::black_box;

fn hot(c: &mut Criterion) {
    let mut cfg = CascadeConfig::spec_default();
    let params = LugreParams::stiff_joint(cfg.motor.reflected_inertia());
    cfg.friction = CompensationConfig::lugre(params, 10.0);
    let mut axis = Cascade::new(&cfg).unwrap();
    axis.set_mode(Mode::Position).unwrap();
    let m = Measurement {
        position: 0.1,
        velocity: Some(0.5),
        current: 4.0,
        bus_voltage: 48.0,
    };
    let sp = Setpoint {
        position: 0.12,
        velocity: 0.5,
        torque: 10.0,
        current: 0.0,
    };
    c.bench_function(
        "cascade tick (mixed: 1 in 20 full, 1 in 4 with velocity loop)",
        |b| b.iter(|| black_box(axis.tick(black_box(&m), black_box(&sp)))),
    );
    c.bench_function("current loop step", |b| {
        b.iter(|| black_box(axis.current_loop(black_box(&m), 0.5)))
    });
    let obs = LugreObserver::new(
        &ObserverConfig {
            params,
            gain: 10.0,
            scheme: Default::default(),
        },
        2e-4,
    )
    .unwrap();
    let mut st = ObserverState::default();
    c.bench_function("LuGre observer step", |b| {
        b.iter(|| black_box(obs.update(&mut st, black_box(0.5), black_box(-1e-4))))
    });
    let ct = ComputedTorque::new(Arm::<f32>::paper(), [987.0; 2], [62.8; 2]).unwrap();
    let r = JointReference {
        q: Vector2::new(-0.4, 1.1),
        qd: Vector2::new(0.2, -0.3),
        qdd: Vector2::new(0.5, 0.1),
    };
    c.bench_function("computed torque step (f32)", |b| {
        b.iter(|| {
            black_box(ct.torque(
                black_box(&Vector2::new(-0.39, 1.1)),
                &Vector2::new(0.21, -0.3),
                &r,
                &Vector2::new(0.3, 0.3),
            ))
        })
    });
    let mut mon = FaultMonitor::new(&cfg.faults).unwrap();
    let x = FaultInputs {
        measurement_finite: true,
        setpoint_finite: true,
        current: 4.0,
        velocity: 0.5,
        position: 0.1,
        bus_voltage: 48.0,
        following_error: Some(0.01),
    };
    c.bench_function("fault monitor check", |b| {
        b.iter(|| black_box(mon.check(black_box(&x))))
    });
}

criterion_group!(benches, hot);
criterion_main!(benches);
