//! Cycle-budget harness: the hot functions of firmware-core behind C-ABI entry points, for the
//! host's instruction counter (`tools/cycle-count`), which loads this ELF into an emulated
//! Cortex-M4F and calls them one at a time. `bench_setup` builds the objects in static memory;
//! each `bench_*` entry runs one call of one function for a numbered input case:
//!
//! | case | inputs |
//! |---|---|
//! | 0 | at rest: zero speed, zero error |
//! | 1 | sliding: 0.5 rad/s with a tracking error |
//! | 2 | saturated: a far setpoint, loops at their limits |
//! | 3 | faulted: 100 A measured (the fault path) |
//!
//! Run on QEMU (`cargo run --release --bin cycles`) it calls every entry once and exits 0.
#![no_std]
#![no_main]

#[path = "../panic_never.rs"]
mod panic_never;

use core::mem::MaybeUninit;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug::{self, EXIT_FAILURE, EXIT_SUCCESS};
use firmware_core::arm::Arm;
use firmware_core::arm::computed_torque::{ComputedTorque, JointReference};
use firmware_core::cascade::{Cascade, CascadeConfig, Command, Measurement, Mode, Setpoint};
use firmware_core::fault::{FaultInputs, FaultMonitor};
use firmware_core::friction::compensation::CompensationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::friction::observer::{LugreObserver, ObserverConfig, ObserverState};
use nalgebra::Vector2;

struct Bench {
    /// The axis as constructed (each cascade call starts from a copy of it).
    template: Cascade,
    axis: Cascade,
    observer: LugreObserver,
    observer_state: ObserverState,
    ct: ComputedTorque<f32>,
    monitor: FaultMonitor,
    sink: f32,
}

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

fn measurement(case: u32) -> (Measurement, Setpoint) {
    let m = |w: f32, i: f32| Measurement {
        position: 0.1,
        velocity: Some(w),
        current: i,
        bus_voltage: 48.0,
    };
    match case {
        0 => (
            m(0.0, 0.0),
            Setpoint {
                position: 0.1,
                ..Setpoint::default()
            },
        ),
        1 => (
            m(0.5, 4.0),
            Setpoint {
                position: 0.12,
                velocity: 0.5,
                torque: 10.0,
                current: 0.0,
            },
        ),
        2 => (
            m(0.0, 0.0),
            Setpoint {
                position: 0.5,
                velocity: 5.0,
                torque: 100.0,
                current: 0.0,
            },
        ),
        _ => (
            m(0.0, 100.0),
            Setpoint {
                position: 0.1,
                ..Setpoint::default()
            },
        ),
    }
}

/// Build every object. Returns 0 on success.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_setup() -> u32 {
    let mut cfg = CascadeConfig::spec_default();
    let params = LugreParams::stiff_joint(cfg.motor.reflected_inertia());
    cfg.friction = CompensationConfig::lugre(params, 10.0);
    let Ok(mut axis) = Cascade::new(&cfg) else {
        return 1;
    };
    if axis.set_mode(Mode::Position).is_err() {
        return 2;
    }
    let Ok(observer) = LugreObserver::new(
        &ObserverConfig {
            params,
            gain: 10.0,
            scheme: Default::default(),
        },
        2e-4,
    ) else {
        return 3;
    };
    let Ok(ct) = ComputedTorque::new(Arm::<f32>::paper(), [987.0; 2], [62.8; 2]) else {
        return 4;
    };
    let Ok(monitor) = FaultMonitor::new(&cfg.faults) else {
        return 5;
    };
    let b = Bench {
        template: axis,
        axis,
        observer,
        observer_state: ObserverState::default(),
        ct,
        monitor,
        sink: 0.0,
    };
    // SAFETY: see `bench`.
    unsafe {
        (*core::ptr::addr_of_mut!(BENCH)).write(b);
        READY = true;
    }
    0
}

/// Restore the axis to its constructed state (measured separately, to subtract).
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_reset_axis() {
    if let Some(b) = bench() {
        b.axis = b.template;
    }
}

/// One `Cascade::tick`: the first tick after a reset runs all three loops (the worst case), the
/// next ones the current loop only.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_cascade_tick(case: u32) {
    if let Some(b) = bench() {
        let (m, sp) = measurement(case);
        let c: Command = b.axis.tick(&m, &sp);
        b.sink += c.duty;
    }
}

/// The current loop alone (PI, feedforward, bus limit, duty), as an ADC interrupt would run it.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_current_loop(case: u32) {
    if let Some(b) = bench() {
        let (m, _) = measurement(case);
        b.sink += b.axis.current_loop(&m, m.velocity.unwrap_or(0.0));
    }
}

/// One LuGre observer update (the compensation's step).
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_lugre_observer(case: u32) {
    if let Some(b) = bench() {
        let (v, e) = match case {
            0 => (0.0, 0.0),
            1 => (0.5, -1e-4),
            2 => (5.0, -0.1),
            _ => (1e-4, 1e-5),
        };
        b.sink += b.observer.update(&mut b.observer_state, v, e).force;
    }
}

/// One computed-torque evaluation (eq. 11) on the paper arm.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_computed_torque(case: u32) {
    if let Some(b) = bench() {
        let k = case as f32;
        let r = JointReference {
            q: Vector2::new(-0.4, 1.1),
            qd: Vector2::new(0.2, -0.3),
            qdd: Vector2::new(0.5, 0.1),
        };
        let q = Vector2::new(-0.4 + 0.01 * k, 1.1);
        let tau =
            b.ct.torque(&q, &Vector2::new(0.21, -0.3), &r, &Vector2::new(0.3, 0.3));
        b.sink += tau.x + tau.y;
    }
}

/// One fault-monitor check.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_fault_monitor(case: u32) {
    if let Some(b) = bench() {
        let (m, _) = measurement(case);
        let x = FaultInputs {
            measurement_finite: true,
            setpoint_finite: true,
            current: m.current,
            velocity: m.velocity.unwrap_or(0.0),
            position: m.position,
            bus_voltage: m.bus_voltage,
            following_error: Some(0.01),
        };
        b.sink += if b.monitor.check(&x).is_some() {
            1.0
        } else {
            0.0
        };
    }
}

/// Does nothing: the call overhead the counter subtracts.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn bench_empty(case: u32) {
    if let Some(b) = bench() {
        b.sink += case as f32;
    }
}

/// RAM of one axis' state (the `Cascade`: validated coefficients and loop states), bytes.
#[used]
#[unsafe(no_mangle)]
static BENCH_AXIS_BYTES: u32 = core::mem::size_of::<Cascade>() as u32;

/// Keeps every entry point (and its symbol) in the linked image.
#[used]
static ENTRIES: [extern "C" fn(u32); 6] = [
    bench_current_loop,
    bench_cascade_tick,
    bench_lugre_observer,
    bench_computed_torque,
    bench_fault_monitor,
    bench_empty,
];

#[entry]
fn main() -> ! {
    let ok = bench_setup() == 0;
    for case in 0..4 {
        bench_reset_axis();
        bench_cascade_tick(case);
        bench_cascade_tick(case);
        bench_current_loop(case);
        bench_lugre_observer(case);
        bench_computed_torque(case);
        bench_fault_monitor(case);
        bench_empty(case);
    }
    debug::exit(if ok { EXIT_SUCCESS } else { EXIT_FAILURE });
    #[allow(clippy::empty_loop)]
    loop {}
}
