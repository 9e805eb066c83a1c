//! Host criterion benches of the calls `tools/cycle-count` measures on the emulated Cortex-M4:
//! the same objects and inputs (`boards/hot-cases`, case 1 = sliding), for comparison.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use hot_cases::Bench;
use std::hint::black_box;

fn hot(c: &mut Criterion) {
    let mut b = Bench::new().expect("bench objects");
    let sliding = 1;
    c.bench_function(
        "cascade tick (mixed: 1 in 20 full, 1 in 4 with velocity loop)",
        |i| i.iter(|| b.cascade_tick(black_box(sliding))),
    );
    c.bench_function("cascade tick, all three loops (after a reset)", |i| {
        i.iter(|| {
            b.reset_axis();
            b.cascade_tick(black_box(sliding))
        })
    });
    c.bench_function("axis reset alone (subtract from the above)", |i| {
        i.iter(|| b.reset_axis())
    });
    c.bench_function("current loop step", |i| {
        i.iter(|| b.current_loop(black_box(sliding)))
    });
    c.bench_function("LuGre observer step", |i| {
        i.iter(|| b.lugre_observer(black_box(sliding)))
    });
    c.bench_function("computed torque step (f32)", |i| {
        i.iter(|| b.computed_torque(black_box(sliding)))
    });
    c.bench_function("fault monitor check", |i| {
        i.iter(|| b.fault_monitor(black_box(sliding)))
    });
    black_box(b.sink);
}

criterion_group!(benches, hot);
criterion_main!(benches);
