//! firmware-core's two-joint stack on a Nucleo-G474RE (Cortex-M4F, 170 MHz) driving two
//! brushed DC motors through H-bridges.
//!
//! * [`clock`]: 170 MHz from the HSI;
//! * [`pins`]: the gate pins driven low before anything else;
//! * [`bridge`]: TIM1 (axis 0) and TIM8 (axis 1), centre-aligned complementary PWM at 20 kHz
//!   with dead time; TIM1 triggers the ADCs just after the top of each period; a break input
//!   per timer;
//! * [`adc`]: ADC1 and ADC2 sample both currents at the same instant, then the bus voltage;
//! * [`encoder`]: TIM3 and TIM4 quadrature counters;
//! * [`protect`]: the comparator over-current trip into the break inputs, the independent
//!   watchdog, the reset cause;
//! * [`link`]: the host's commands over LPUART1 (servo-link frames), the link watchdog;
//! * the control tick runs in the ADC end-of-sequence interrupt, 20 kHz: the current loops
//!   every tick, velocity loops every 4th, position loops and the arm task every 20th
//!   ([`firmware_core::servo::ArmServo`], configured by [`config`]); its timing is checked
//!   every tick ([`firmware_core::fault::TickTiming`]: a late start or a tick over budget
//!   trips `TickOverrun`, both axes brake);
//! * each axis' bridge in the state its command says: switching, braking (both low sides on)
//!   or off (main-output enable cleared); a fault's reaction decides which (firmware-core's
//!   `fault::reaction`);
//! * start-up: gates low, configuration checked ([`config::check`]), zero-current offsets,
//!   comparators armed, bootstrap pre-charge, watchdog, then the control interrupt; after a
//!   watchdog reset the axes start braking with `TickOverrun` latched until the host resets it;
//! * defmt over RTT: a status line every 0.2 s with the interrupt's DWT cycle count;
//! * the panic, HardFault and default handlers clear both main-output enables first;
//! * `--features bench`: no motor control; the hot functions are timed with DWT CYCCNT.
//!
//! `cargo run --release` flashes and runs it through the board's ST-LINK (probe-rs).
#![no_std]
#![no_main]
// the bench build compiles the drive code but only runs the bench
#![cfg_attr(feature = "bench", allow(dead_code, unused_imports))]

mod adc;
#[cfg(feature = "bench")]
mod bench;
mod bridge;
mod clock;
mod config;
mod encoder;
mod link;
mod pins;
mod protect;

use core::cell::{Cell, RefCell};

use cortex_m::peripheral::DWT;
use cortex_m_rt::{ExceptionFrame, entry, exception};
use critical_section::Mutex;
use defmt_rtt as _;
use firmware_core::bridge::Bridge;
use firmware_core::drive_state::Control;
use firmware_core::fault::{Fault, TickTiming};
use firmware_core::joint::Joint;
use firmware_core::servo::{ArmServo, ServoInputs};
use servo_link::frame::{Kind, MAX_FRAME, encode};
use servo_link::message::{CommandFrame, apply_control};
use servo_link::watchdog::LinkWatchdog;
use stm32g4::stm32g474::{self as pac, ADC1, ADC2, COMP, IWDG, TIM1, TIM3, TIM4, TIM8, interrupt};

/// Core cycles per control tick (170 MHz / 20 kHz).
const TICK_CYCLES: u32 = clock::SYSCLK_HZ / bridge::PWM_HZ;
/// The tick must have written its outputs within this many cycles of its start (80 % of the
/// period: the rest is the link's and the status report's).
const TICK_BUDGET: u32 = TICK_CYCLES / 5 * 4;
/// Link silence after which both axes trip `Watchdog`, ticks.
const LINK_SILENCE_TICKS: u32 =
    (firmware_core::design::LINK_WATCHDOG_TIME * bridge::PWM_HZ as f32) as u32;

/// Everything the control interrupt owns.
struct Drive {
    servo: ArmServo,
    tim1: TIM1,
    tim8: TIM8,
    tim3: TIM3,
    tim4: TIM4,
    adc1: ADC1,
    adc2: ADC2,
    iwdg: IWDG,
    comp: COMP,
    /// Whether each bridge's break input has opened it since the last accepted fault reset:
    /// that bridge stays off whatever the command says.
    broken: [bool; 2],
    /// Zero-current ADC counts per axis.
    offset: [f32; 2],
    /// Whether each bridge's outputs are on.
    on: [bool; 2],
    /// The tick's own timing.
    timing: TickTiming,
    /// Silence of the host link, ticks.
    watchdog: LinkWatchdog,
}

/// What the main loop reports.
#[derive(Clone, Copy, Default, defmt::Format)]
struct Status {
    ticks: u32,
    position: [f32; 2],
    current: [f32; 2],
    duty: [f32; 2],
    bus_voltage: f32,
    fault: [Option<Fault>; 2],
    /// Control interrupt, core cycles: the last and the largest.
    cycles: u32,
    cycles_max: u32,
}

static DRIVE: Mutex<RefCell<Option<Drive>>> = Mutex::new(RefCell::new(None));
static STATUS: Mutex<Cell<Status>> = Mutex::new(Cell::new(Status {
    ticks: 0,
    position: [0.0; 2],
    current: [0.0; 2],
    duty: [0.0; 2],
    bus_voltage: 0.0,
    fault: [None; 2],
    cycles: 0,
    cycles_max: 0,
}));

#[entry]
fn main() -> ! {
    let (Some(mut cp), Some(dp)) = (cortex_m::Peripherals::take(), pac::Peripherals::take()) else {
        halt("peripherals taken twice")
    };
    // every switch off before anything else (the clock tree comes after): from reset the
    // gate pins are in analog mode, driven by nothing
    dp.RCC.ahb2enr().modify(|_, w| {
        w.gpioaen()
            .set_bit()
            .gpioben()
            .set_bit()
            .gpiocen()
            .set_bit()
            .adc12en()
            .set_bit()
            .dac3en()
            .set_bit()
            .dac4en()
            .set_bit()
    });
    pins::hold_gates_low(&dp.GPIOA, &dp.GPIOB, &dp.GPIOC);
    clock::init(&dp.RCC, &dp.PWR, &dp.FLASH);
    // a debugger halt stops both bridge timers with their outputs disabled, instead of
    // switching at the last duty until the watchdog resets
    dp.DBGMCU
        .apb2_fz()
        .modify(|_, w| w.dbg_tim1_stop().set_bit().dbg_tim8_stop().set_bit());
    dp.RCC
        .apb2enr()
        .modify(|_, w| w.tim1en().set_bit().tim8en().set_bit().syscfgen().set_bit());
    dp.RCC
        .apb1enr1()
        .modify(|_, w| w.tim3en().set_bit().tim4en().set_bit());
    dp.RCC.apb1enr2().modify(|_, w| w.lpuart1en().set_bit());
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();

    #[cfg(feature = "bench")]
    bench::run();
    #[cfg(not(feature = "bench"))]
    drive(dp)
}

/// Check the configuration, bring the hardware up with every switch off, and hand the drive to
/// the control interrupt; answer the host and report the status.
#[cfg(not(feature = "bench"))]
fn drive(dp: pac::Peripherals) -> ! {
    let watchdog_reset = protect::reset_by_watchdog(&dp.RCC);
    let design = config::design();
    let servo = match config::check(&design)
        .and_then(|_| design.servo().map_err(config::Refusal::Design))
    {
        Ok(s) => s,
        Err(e) => {
            defmt::error!("configuration refused: {}", e);
            halt("configuration refused")
        }
    };
    // the timers drive their idle levels (all off, MOE = 0) before they own the pins
    bridge::init(&dp.TIM1, true);
    bridge::init(&dp.TIM8, false);
    pins::init(&dp.GPIOA, &dp.GPIOB, &dp.GPIOC);
    encoder::init(&dp.TIM3);
    encoder::init(&dp.TIM4);
    adc::init(&dp.ADC1, &dp.ADC2, &dp.ADC12_COMMON, cortex_m::asm::delay);
    link::init(&dp.LPUART1);
    // counting with the outputs off: the ADCs are triggered, nothing switches
    bridge::start(&dp.TIM1);
    // after a watchdog reset the arm may be moving: brake at once on the amplifiers' nominal
    // mid-rail offsets instead of coasting through a calibration (12.8 ms)
    let offset = if watchdog_reset {
        [adc::FULL_SCALE / 2.0; 2]
    } else {
        calibrate(&dp.ADC1, &dp.ADC2)
    };
    defmt::info!(
        "zero-current offsets {} counts; bus {} V; hardware trip {} A (break filter {} ns); watchdog {} ms",
        offset,
        bus_now(&dp.ADC1, &dp.ADC2),
        config::JOINT.hardware_trip(),
        bridge::BREAK_FILTER_TIME * 1e9,
        protect::WATCHDOG_TIME * 1e3
    );
    // the hardware trip around the measured zero-current level (both axes' mean: the two
    // upper levels share a DAC channel, as do the two lower)
    protect::over_current(
        &dp.COMP,
        &dp.DAC3,
        &dp.DAC4,
        [&dp.TIM1, &dp.TIM8],
        (offset[0] + offset[1]) * 0.5,
        config::JOINT.hardware_trip(),
        cortex_m::asm::delay,
    );
    let mut servo = servo;
    if watchdog_reset {
        // the control tick stopped long enough for a reset: brake until the host resets
        defmt::error!(
            "reset by the watchdog: both axes brake, tick-overrun latched; nominal current offsets until the next power-up"
        );
        servo.trip(Fault::TickOverrun);
    } else {
        bridge::precharge([&dp.TIM1, &dp.TIM8], || {
            while adc::take(&dp.ADC1, &dp.ADC2).is_none() {}
        });
    }
    protect::watchdog(&dp.IWDG);
    adc::listen(&dp.ADC1);
    critical_section::with(|cs| {
        DRIVE.borrow(cs).replace(Some(Drive {
            servo,
            tim1: dp.TIM1,
            tim8: dp.TIM8,
            tim3: dp.TIM3,
            tim4: dp.TIM4,
            adc1: dp.ADC1,
            adc2: dp.ADC2,
            iwdg: dp.IWDG,
            comp: dp.COMP,
            broken: [false; 2],
            offset,
            on: [false; 2],
            // 2 <= TICK_BUDGET < TICK_CYCLES by construction
            timing: match TickTiming::new(TICK_CYCLES, TICK_BUDGET) {
                Ok(t) => t,
                Err(_) => halt("tick timing"),
            },
            watchdog: LinkWatchdog::new(LINK_SILENCE_TICKS),
        }));
    });
    // SAFETY: the interrupts' data is in place; the control tick preempts the link.
    unsafe {
        let mut nvic = cortex_m::Peripherals::steal().NVIC;
        nvic.set_priority(pac::Interrupt::ADC1_2, 0x00);
        nvic.set_priority(pac::Interrupt::LPUART, 0x40);
        cortex_m::peripheral::NVIC::unmask(pac::Interrupt::ADC1_2);
        cortex_m::peripheral::NVIC::unmask(pac::Interrupt::LPUART);
    }
    let uart = dp.LPUART1;
    let mut out = [0u8; MAX_FRAME];
    let mut reported = 0;
    loop {
        cortex_m::asm::wfi();
        if let Some(c) = critical_section::with(link::answered) {
            if let Ok(n) = encode(Kind::Command, &c, &mut out) {
                link::write(&uart, out.get(..n).unwrap_or(&[]));
            }
        }
        let s = critical_section::with(|cs| STATUS.borrow(cs).get());
        if s.ticks.wrapping_sub(reported) >= bridge::PWM_HZ / 5 {
            reported = s.ticks;
            defmt::info!("{}", s);
        }
    }
}

/// Mean zero-current counts of both current channels over 256 sequences (12.8 ms, bridges
/// off).
fn calibrate(adc1: &ADC1, adc2: &ADC2) -> [f32; 2] {
    let mut sum = [0u32; 2];
    let mut n = 0u32;
    while n < 256 {
        if let Some([a, b, _]) = adc::take(adc1, adc2) {
            sum[0] += u32::from(a);
            sum[1] += u32::from(b);
            n += 1;
        }
    }
    sum.map(|s| s as f32 / n as f32)
}

fn bus_now(adc1: &ADC1, adc2: &ADC2) -> f32 {
    loop {
        if let Some([_, _, v]) = adc::take(adc1, adc2) {
            return f32::from(v) * adc::VOLTS_PER_COUNT;
        }
    }
}

/// The control tick: at the end of each injected sequence, 20 kHz.
#[interrupt]
fn ADC1_2() {
    let start = DWT::cycle_count();
    critical_section::with(|cs| {
        let Ok(mut slot) = DRIVE.borrow(cs).try_borrow_mut() else {
            return;
        };
        let Some(d) = slot.as_mut() else { return };
        let Some([i0, i1, v]) = adc::take(&d.adc1, &d.adc2) else {
            return;
        };
        protect::feed(&d.iwdg);
        if let Err(f) = d.timing.start(start) {
            d.servo.trip(f);
        }
        // a comparator opened a bridge in hardware: that bridge stays off, the fault latches
        // on that axis (the other reacts), also when the axis had a fault already
        for (j, hit) in [
            (Joint::Shoulder, bridge::take_break(&d.tim1)),
            (Joint::Elbow, bridge::take_break(&d.tim8)),
        ] {
            if hit {
                *j.of_mut(&mut d.on) = false;
                *j.of_mut(&mut d.broken) = true;
                d.servo.trip_axis(j, Fault::OverCurrent);
            }
        }
        // the host's command, if one arrived, before this tick (as in process and in PIL); a
        // fault reset is refused while a comparator that opened a bridge still trips
        let pending = link::take(cs);
        let refused = match pending {
            Some(p) => {
                d.watchdog.heard();
                let tripping =
                    Joint::ALL.map(|j| *j.of(&d.broken) && protect::tripping(&d.comp, j));
                let reset = Some(Control::FaultReset.code());
                if p.frame.control == reset && tripping.contains(&true) {
                    tripping.map(|t| t.then_some(Fault::OverCurrent.code()))
                } else {
                    let refused = apply_control(&mut d.servo, p.frame.control);
                    if p.frame.control == reset {
                        // the comparators are quiet: the bridges may switch again
                        d.broken = [false; 2];
                    }
                    refused
                }
            }
            None => [None; 2],
        };
        if d.watchdog.elapse(1) {
            d.servo.trip(Fault::Watchdog);
        }
        let x = ServoInputs {
            encoder: [encoder::read(&d.tim3), encoder::read(&d.tim4)],
            link_encoder: [0; 2],
            current: [
                (f32::from(i0) - d.offset[0]) * adc::AMPS_PER_COUNT,
                (f32::from(i1) - d.offset[1]) * adc::AMPS_PER_COUNT,
            ],
            bus_voltage: f32::from(v) * adc::VOLTS_PER_COUNT,
        };
        let o = d.servo.tick(&x);
        let [c0, c1] = &o.commands;
        // the bridge state each axis commands: switching, braking or off
        let state = |broken: bool, b| if broken { Bridge::Off } else { b };
        d.on = [
            bridge::apply(&d.tim1, state(d.broken[0], c0.bridge), c0.duty, d.on[0]),
            bridge::apply(&d.tim8, state(d.broken[1], c1.bridge), c1.duty, d.on[1]),
        ];
        if let Some(p) = pending {
            link::answer(
                cs,
                CommandFrame {
                    refused,
                    ..CommandFrame::from_outputs(p.frame.seq, &o, p.link, p.late, p.malformed)
                },
            );
        }
        let status = STATUS.borrow(cs);
        let last = status.get();
        let end = DWT::cycle_count();
        let cycles = end.wrapping_sub(start);
        status.set(Status {
            ticks: last.ticks.wrapping_add(1),
            position: [o.measurements[0].position, o.measurements[1].position],
            current: x.current,
            duty: [c0.duty, c1.duty],
            bus_voltage: x.bus_voltage,
            fault: [c0.fault, c1.fault],
            cycles,
            cycles_max: last.cycles_max.max(cycles),
        });
        // over budget: both axes brake from the next tick (this one's outputs are written)
        if let Err(f) = d.timing.end(end) {
            d.servo.trip(f);
        }
    });
}

/// The host link's receive interrupt (below the control tick's priority, which preempts it:
/// the decoder is this handler's own, no critical section around it).
#[interrupt]
fn LPUART() {
    static mut RX: link::Receiver = link::Receiver::new();
    // SAFETY: this handler only reads the receive registers and clears flags; the main loop
    // only writes the transmit register (distinct registers of the same peripheral).
    let uart = unsafe { pac::LPUART1::steal() };
    RX.receive(&uart);
}

/// Report and stop with the bridges off (they are off until the drive is running).
fn halt(why: &str) -> ! {
    defmt::error!("halted: {=str}", why);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Clear both timers' main-output enables: every switch open, whatever the code was doing.
fn bridges_off() {
    // SAFETY: called with nothing else running (a panic or fault handler, interrupts off);
    // only the two bridges' output enables are written.
    let dp = unsafe { pac::Peripherals::steal() };
    bridge::enable(&dp.TIM1, false);
    bridge::enable(&dp.TIM8, false);
}

/// Turn both bridges off first (every switch open, the motors coast), then report.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    cortex_m::interrupt::disable();
    bridges_off();
    defmt::error!("panic, bridges off: {}", defmt::Display2Format(info));
    loop {
        cortex_m::asm::wfi();
    }
}

/// A HardFault (a bus fault, an undefined instruction, a fault escalated from a handler):
/// bridges off before anything else; the watchdog then resets the processor (no tick feeds it).
#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    cortex_m::interrupt::disable();
    bridges_off();
    defmt::error!("HardFault at {=u32:#x}, bridges off", frame.pc());
    loop {
        cortex_m::asm::wfi();
    }
}

/// Any interrupt without a handler: bridges off, then wait for the watchdog's reset.
#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    cortex_m::interrupt::disable();
    bridges_off();
    defmt::error!("unexpected interrupt {}, bridges off", irqn);
    loop {
        cortex_m::asm::wfi();
    }
}
