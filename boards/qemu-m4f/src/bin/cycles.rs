//! Cycle-budget harness: the hot functions of firmware-core (`hot-cases`) behind C-ABI entry
//! points, for the host's instruction counter (`tools/cycle-count`), which loads this ELF into
//! an emulated Cortex-M4F and calls them one at a time. `bench_setup` builds the objects in
//! static memory; each `bench_*` entry runs one call of one function for a numbered input case:
//!
//! | case | inputs |
//! |---|---|
//! | 0 | at rest: zero speed, zero error |
//! | 1 | sliding: 0.5 rad/s with a tracking error |
//! | 2 | saturated: a far setpoint, loops at their limits |
//! | 3 | faulted: 100 A measured (the fault path) |
//!
//! Run on QEMU (`cargo run --release --bin cycles`) it calls every entry once, runs both stacks
//! two schedule periods, and exits 0 if none faulted.
#![no_std]
#![no_main]

#[path = "../panic_never.rs"]
mod panic_never;

use core::mem::MaybeUninit;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug::{self, EXIT_FAILURE, EXIT_SUCCESS};
use firmware_core::joint::Joint;
use firmware_core::servo::Structure;
use hot_cases::Bench;
use hot_cases::stack::{MotorIdStackBench, StackBench};

static mut BENCH: MaybeUninit<Bench> = MaybeUninit::uninit();
static mut READY: bool = false;

fn bench() -> Option<&'static mut Bench> {
    // SAFETY: single-threaded harness; the emulator calls one entry at a time, and READY is set
    // only after BENCH is written.
    unsafe {
        if READY {
            Some((*core::ptr::addr_of_mut!(BENCH)).assume_init_mut())
        } else {
            None
        }
    }
}

/// Build every object. Returns 0 on success.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_setup() -> u32 {
    match Bench::new() {
        Ok(b) => {
            // SAFETY: see `bench`.
            unsafe {
                (*core::ptr::addr_of_mut!(BENCH)).write(b);
                READY = true;
            }
            0
        }
        Err(n) => n,
    }
}

/// Restore the axis to its constructed state (measured separately, to subtract).
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_reset_axis() {
    if let Some(b) = bench() {
        b.reset_axis();
    }
}

/// Restore the filtered axis to its constructed state.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_reset_filtered() {
    if let Some(b) = bench() {
        b.reset_filtered();
    }
}

macro_rules! entries {
    ($($(#[$doc:meta])* $name:ident => $method:ident;)*) => {
        $(
            $(#[$doc])*
            #[unsafe(no_mangle)]
            #[inline(never)]
            pub extern "C" fn $name(case: u32) {
                if let Some(b) = bench() {
                    b.$method(case);
                }
            }
        )*
        /// Keeps every entry point (and its symbol) in the linked image.
        #[used]
        static ENTRIES: [extern "C" fn(u32); [$(stringify!($name)),*].len()] = [$($name),*];
    };
}

entries! {
    /// One `Cascade::tick` (after a reset: all three loops, the worst case).
    bench_cascade_tick => cascade_tick;
    /// The current loop alone.
    bench_current_loop => current_loop;
    /// One tick of the axis with velocity-output and current-reference filters and a
    /// disturbance observer.
    bench_filtered_tick => filtered_tick;
    /// The same axis in current mode (a computed-torque drive).
    bench_filtered_current_tick => filtered_current_tick;
    /// One LuGre observer update.
    bench_lugre_observer => lugre_observer;
    /// One computed-torque evaluation.
    bench_computed_torque => computed_torque;
    /// One fault-monitor check.
    bench_fault_monitor => fault_monitor;
    /// The arm task's reference (its own cases: `hot_cases::REFERENCE_TICKS`).
    bench_arm_reference => arm_reference;
    /// The winding-temperature estimator's tick.
    bench_winding_temperature => winding_temperature;
    /// The anticogging table's lookup.
    bench_cogging_lookup => cogging_lookup;
    /// One sample of the anticogging calibration.
    bench_cogging_record => cogging_record;
    /// One motor-identification tick.
    bench_motor_id_step => motor_id_step;
    /// The motor identification's last Motion tick (its fits).
    bench_motor_id_end => motor_id_end;
    /// The trajectory generator's plans and a points list's reference.
    bench_trajectory => trajectory;
    /// The call overhead.
    bench_empty => empty;
}

/// The two-axis stacks (cascade, computed torque), apart from `BENCH` so that its layout, and
/// the other entries' code, does not depend on them.
static mut STACKS: MaybeUninit<[StackBench; 2]> = MaybeUninit::uninit();
static mut STACKS_READY: bool = false;

fn stack(case: u32) -> Option<&'static mut StackBench> {
    // SAFETY: as `bench`: one entry at a time, STACKS_READY set only after STACKS is written.
    unsafe {
        if STACKS_READY {
            Some(&mut (*core::ptr::addr_of_mut!(STACKS)).assume_init_mut()[(case & 1) as usize])
        } else {
            None
        }
    }
}

/// The cascade stack with a motor identification running on it (the shoulder's), apart from
/// `STACKS` so that their entries' code does not depend on it.
static mut MOTOR_ID_STACK: MaybeUninit<MotorIdStackBench> = MaybeUninit::uninit();
static mut MOTOR_ID_STACK_READY: bool = false;

fn motor_id_stack() -> Option<&'static mut MotorIdStackBench> {
    // SAFETY: as `stack`.
    unsafe {
        if MOTOR_ID_STACK_READY {
            Some((*core::ptr::addr_of_mut!(MOTOR_ID_STACK)).assume_init_mut())
        } else {
            None
        }
    }
}

/// Build both stacks and the identification's and run their warm-up. Returns 0 on success,
/// else the failed step.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_stack_setup() -> u32 {
    let build = || {
        Ok::<_, u32>([
            StackBench::new(Structure::Cascade)?,
            StackBench::new(Structure::ComputedTorque)?,
        ])
    };
    match (build(), MotorIdStackBench::new(Joint::Shoulder)) {
        (Ok(s), Ok(m)) => {
            // SAFETY: see `stack`.
            unsafe {
                (*core::ptr::addr_of_mut!(STACKS)).write(s);
                STACKS_READY = true;
                (*core::ptr::addr_of_mut!(MOTOR_ID_STACK)).write(m);
                MOTOR_ID_STACK_READY = true;
            }
            0
        }
        (Err(n), _) | (_, Err(n)) => n,
    }
}

/// The identification stack's next inputs (its plant advanced one tick). Not counted.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_motor_id_stack_prepare(_case: u32) {
    if let Some(s) = motor_id_stack() {
        s.prepare();
    }
}

/// One tick of the stack with the motor identification on it
/// ([`firmware_core::motor_id::commissioning::Commissioning::tick`]).
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_motor_id_stack_tick(_case: u32) {
    if let Some(s) = motor_id_stack() {
        s.tick();
    }
}

/// Ticks of the identification stack in which an axis was not operating.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_motor_id_stack_not_operating(_case: u32) -> u32 {
    motor_id_stack().map_or(u32::MAX, |s| s.not_operating())
}

/// The inputs of stack `case`'s next tick (0 cascade, 1 computed torque): its plant advanced
/// one tick. Not counted.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_stack_prepare(case: u32) {
    if let Some(s) = stack(case) {
        s.prepare();
    }
}

/// One tick of the two-axis stack `case` (0 cascade, 1 computed torque).
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_stack_tick(case: u32) {
    if let Some(s) = stack(case) {
        s.tick();
    }
}

/// Ticks of stack `case` since its warm-up in which an axis was not operating (0: every
/// counted tick ran normally).
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_stack_not_operating(case: u32) -> u32 {
    stack(case).map_or(u32::MAX, |s| s.not_operating)
}

/// The loop schedule's period, ticks (the stack benches' position divider).
#[used]
#[unsafe(no_mangle)]
static BENCH_SCHEDULE_PERIOD: u32 = hot_cases::stack::SCHEDULE_PERIOD;

/// RAM of one axis' state (the `Cascade`: validated coefficients and loop states), bytes.
#[used]
#[unsafe(no_mangle)]
static BENCH_AXIS_BYTES: u32 = hot_cases::AXIS_BYTES as u32;

#[entry]
fn main() -> ! {
    let ok = bench_setup() == 0;
    let mut ok = ok && bench_stack_setup() == 0;
    for s in 0..2 {
        for _ in 0..40 {
            bench_stack_prepare(s);
            bench_stack_tick(s);
        }
        ok &= bench_stack_not_operating(s) == 0;
    }
    for _ in 0..40 {
        bench_motor_id_stack_prepare(0);
        bench_motor_id_stack_tick(0);
    }
    ok &= bench_motor_id_stack_not_operating(0) == 0;
    for case in 0..4 {
        bench_reset_axis();
        bench_cascade_tick(case);
        bench_cascade_tick(case);
        bench_current_loop(case);
        bench_reset_filtered();
        bench_filtered_tick(case);
        bench_filtered_current_tick(case);
        bench_lugre_observer(case);
        bench_computed_torque(case);
        bench_fault_monitor(case);
        bench_arm_reference(case);
        bench_winding_temperature(case);
        bench_cogging_lookup(case);
        bench_cogging_record(case);
        bench_motor_id_step(case);
        bench_motor_id_end(case);
        bench_trajectory(case);
        bench_empty(case);
    }
    for case in 4..6 {
        bench_trajectory(case);
    }
    debug::exit(if ok { EXIT_SUCCESS } else { EXIT_FAILURE });
    #[allow(clippy::empty_loop)]
    loop {}
}
