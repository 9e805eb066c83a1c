//! `--features bench`: the hot functions timed with the DWT cycle counter, the same calls and
//! input cases as the emulated count (`hot-cases`, `tools/cycle-count`), plus one tick of the
//! whole two-joint stack in its worst case (the arm-task tick), the full tick with two filters
//! and the disturbance observer, the trajectory generator's plans and samples, and the motor
//! identification's ticks. Each figure is the minimum and
//! maximum over 256 runs, less the cost of an empty call.

use core::sync::atomic::{Ordering, compiler_fence};

use cortex_m::peripheral::DWT;
use firmware_core::servo::{ArmServo, ServoInputs};
use hot_cases::{Bench, CASES};

type Call = fn(&mut Bench, u32);

const FUNCTIONS: [(&str, Call); 8] = [
    ("current_loop_step", |b, c| b.current_loop(c)),
    ("cascade_tick_current_only", |b, c| b.cascade_tick(c)),
    ("lugre_observer_step", |b, c| b.lugre_observer(c)),
    ("computed_torque_step", |b, c| b.computed_torque(c)),
    ("fault_monitor_check", |b, c| b.fault_monitor(c)),
    ("winding_temperature", |b, c| b.winding_temperature(c)),
    ("cogging_lookup", |b, c| b.cogging_lookup(c)),
    ("cogging_record", |b, c| b.cogging_record(c)),
];

/// The names of [`Bench::motor_id_step`]'s cases, in order.
const MOTOR_ID_CASES: [&str; 4] = ["settle", "step", "window row", "end of Resistance"];

/// The names of [`Bench::trajectory`]'s cases, in order.
const TRAJECTORY_CASES: [&str; 6] = [
    "plan with a cruise",
    "plan from a braking start",
    "synchronised re-target",
    "points sample",
    "plan with the peak's bisection",
    "synchronised re-target from a braking start",
];

#[inline(never)]
fn timed(f: impl FnOnce()) -> u32 {
    compiler_fence(Ordering::SeqCst);
    let t0 = DWT::cycle_count();
    f();
    let t1 = DWT::cycle_count();
    compiler_fence(Ordering::SeqCst);
    t1.wrapping_sub(t0)
}

fn min_max(mut f: impl FnMut() -> u32) -> (u32, u32) {
    (0..256).fold((u32::MAX, 0), |(lo, hi), _| {
        let c = f();
        (lo.min(c), hi.max(c))
    })
}

/// Time everything, print the table, stop.
pub fn run() -> ! {
    let Ok(mut b) = Bench::new() else {
        crate::halt("bench objects refused")
    };
    let (overhead, _) = min_max(|| timed(|| b.empty(0)));
    defmt::info!(
        "DWT bench at {} Hz; empty call {} cycles (subtracted)",
        crate::clock::SYSCLK_HZ,
        overhead
    );
    for (case, name) in CASES.iter().enumerate() {
        let case = case as u32;
        let (lo, hi) = min_max(|| {
            b.reset_axis();
            timed(|| b.cascade_tick(case))
        });
        defmt::info!(
            "cascade_tick_full {=str}: {}..{} cycles",
            name,
            lo.saturating_sub(overhead),
            hi.saturating_sub(overhead)
        );
        // the full tick with two filters and the disturbance observer, from its constructed
        // state (the reset is outside the timed call)
        let (lo, hi) = min_max(|| {
            b.reset_filtered();
            timed(|| b.filtered_tick(case))
        });
        defmt::info!(
            "cascade_tick_filtered {=str}: {}..{} cycles",
            name,
            lo.saturating_sub(overhead),
            hi.saturating_sub(overhead)
        );
        let (lo, hi) = min_max(|| {
            b.reset_filtered();
            timed(|| b.filtered_current_tick(case))
        });
        defmt::info!(
            "cascade_tick_filtered_current_mode {=str}: {}..{} cycles",
            name,
            lo.saturating_sub(overhead),
            hi.saturating_sub(overhead)
        );

        for (f_name, f) in FUNCTIONS {
            let (lo, hi) = min_max(|| timed(|| f(&mut b, case)));
            defmt::info!(
                "{=str} {=str}: {}..{} cycles",
                f_name,
                name,
                lo.saturating_sub(overhead),
                hi.saturating_sub(overhead)
            );
        }
    }
    // the motor identification's ticks (hot_cases::Bench::motor_id_step's four cases) and the
    // last tick of its Motion state, the costliest
    for (case, name) in MOTOR_ID_CASES.iter().enumerate() {
        let (lo, hi) = min_max(|| timed(|| b.motor_id_step(case as u32)));
        defmt::info!(
            "motor_id_step {=str}: {}..{} cycles",
            name,
            lo.saturating_sub(overhead),
            hi.saturating_sub(overhead)
        );
    }
    let (lo, hi) = min_max(|| timed(|| b.motor_id_end(0)));
    defmt::info!(
        "motor_id_end: {}..{} cycles",
        lo.saturating_sub(overhead),
        hi.saturating_sub(overhead)
    );
    // the trajectory generator (hot_cases::Bench::trajectory's four cases)
    for (case, name) in TRAJECTORY_CASES.iter().enumerate() {
        let (lo, hi) = min_max(|| timed(|| b.trajectory(case as u32)));
        defmt::info!(
            "trajectory {=str}: {}..{} cycles",
            name,
            lo.saturating_sub(overhead),
            hi.saturating_sub(overhead)
        );
    }
    // the whole stack, as the control interrupt runs it, on the board's configuration
    if let Ok(mut servo) = crate::config::design().servo() {
        let x = ServoInputs {
            encoder: [12, 65530],
            link_encoder: [0; 2],
            current: [1.0, -0.5],
            bus_voltage: 48.0,
        };
        // the first tick of every 20 runs the arm task (the position loops have ticks of their
        // own, firmware_core::schedule): the worst case. Held inputs, not the emulated count's
        // moving plant (boards/hot-cases/src/stack.rs)
        let (mut lo, mut hi) = (u32::MAX, 0);
        let (mut plo, mut phi) = (u32::MAX, 0);
        for k in 0..20 * 64 {
            let c = timed(|| {
                let _ = servo.tick(&x);
            })
            .saturating_sub(overhead);
            if k % 20 == 0 {
                (plo, phi) = (plo.min(c), phi.max(c));
            } else {
                (lo, hi) = (lo.min(c), hi.max(c));
            }
        }
        defmt::info!(
            "arm_servo_tick arm-task tick: {}..{} cycles; other ticks {}..{}",
            plo,
            phi,
            lo,
            hi
        );
    }
    crate::halt("bench done")
}
