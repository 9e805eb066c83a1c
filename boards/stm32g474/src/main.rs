//! firmware-core's two-joint stack on a Nucleo-G474RE (Cortex-M4F, 170 MHz) driving two
//! brushed DC motors through H-bridges.
//!
//! * [`clock`]: 170 MHz from the HSI;
//! * [`bridge`]: TIM1 (axis 0) and TIM8 (axis 1), centre-aligned complementary PWM at 20 kHz
//!   with dead time; TIM1 triggers the ADC at the top of each period;
//! * [`adc`]: injected conversions of both currents and the bus voltage;
//! * [`encoder`]: TIM3 and TIM4 quadrature counters;
//! * the control tick runs in the ADC end-of-sequence interrupt, 20 kHz: the current loops
//!   every tick, velocity loops every 4th, position loops and the arm task every 20th
//!   ([`firmware_core::servo::ArmServo`], configured by [`config`]);
//! * each axis' bridge in the state its command says: switching, braking (both low sides on)
//!   or off (main-output enable cleared); a fault's reaction decides which (firmware-core's
//!   `fault::reaction`);
//! * defmt over RTT: a status line every 0.2 s with the interrupt's DWT cycle count;
//! * the panic handler turns both bridges off before it reports;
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
mod pins;

use core::cell::{Cell, RefCell};

use cortex_m::peripheral::DWT;
use cortex_m_rt::entry;
use critical_section::Mutex;
use defmt_rtt as _;
use firmware_core::servo::{ArmServo, ServoInputs};
use stm32g4::stm32g474::{self as pac, ADC1, TIM1, TIM3, TIM4, TIM8, interrupt};

/// Everything the control interrupt owns.
struct Drive {
    servo: ArmServo,
    tim1: TIM1,
    tim8: TIM8,
    tim3: TIM3,
    tim4: TIM4,
    adc: ADC1,
    /// Zero-current ADC counts per axis.
    offset: [f32; 2],
    /// Whether each bridge's outputs are on.
    on: [bool; 2],
}

/// What the main loop reports.
#[derive(Clone, Copy, Default, defmt::Format)]
struct Status {
    ticks: u32,
    position: [f32; 2],
    current: [f32; 2],
    duty: [f32; 2],
    bus_voltage: f32,
    fault: [Option<firmware_core::fault::Fault>; 2],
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
    clock::init(&dp.RCC, &dp.PWR, &dp.FLASH);
    dp.RCC.ahb2enr().modify(|_, w| {
        w.gpioaen()
            .set_bit()
            .gpioben()
            .set_bit()
            .gpiocen()
            .set_bit()
            .adc12en()
            .set_bit()
    });
    dp.RCC
        .apb2enr()
        .modify(|_, w| w.tim1en().set_bit().tim8en().set_bit());
    dp.RCC
        .apb1enr1()
        .modify(|_, w| w.tim3en().set_bit().tim4en().set_bit());
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();

    #[cfg(feature = "bench")]
    bench::run();
    #[cfg(not(feature = "bench"))]
    drive(dp)
}

/// Configure the drive and hand it to the control interrupt; report its status.
#[cfg(not(feature = "bench"))]
fn drive(dp: pac::Peripherals) -> ! {
    let servo = match config::design().servo() {
        Ok(s) => s,
        Err(e) => {
            defmt::error!(
                "configuration refused: {} {} {}.{=str} ({})",
                e.joint,
                e.part,
                e.error.scope,
                e.error.field,
                e.error.kind
            );
            halt("configuration refused")
        }
    };
    pins::init(&dp.GPIOA, &dp.GPIOB, &dp.GPIOC);
    bridge::init(&dp.TIM1, true);
    bridge::init(&dp.TIM8, false);
    encoder::init(&dp.TIM3);
    encoder::init(&dp.TIM4);
    adc::init(&dp.ADC1, &dp.ADC12_COMMON, cortex_m::asm::delay);
    // counting with the outputs off: the ADC is triggered, nothing switches
    bridge::start(&dp.TIM1);
    let offset = calibrate(&dp.ADC1);
    defmt::info!(
        "zero-current offsets {} counts; bus {} V",
        offset,
        bus_now(&dp.ADC1)
    );
    adc::listen(&dp.ADC1);
    critical_section::with(|cs| {
        DRIVE.borrow(cs).replace(Some(Drive {
            servo,
            tim1: dp.TIM1,
            tim8: dp.TIM8,
            tim3: dp.TIM3,
            tim4: dp.TIM4,
            adc: dp.ADC1,
            offset,
            on: [false; 2],
        }));
    });
    // SAFETY: the interrupt's data is in place; nothing else masks or unmasks it.
    unsafe { cortex_m::peripheral::NVIC::unmask(pac::Interrupt::ADC1_2) };
    let mut reported = 0;
    loop {
        cortex_m::asm::wfi();
        let s = critical_section::with(|cs| STATUS.borrow(cs).get());
        if s.ticks.wrapping_sub(reported) >= bridge::PWM_HZ / 5 {
            reported = s.ticks;
            defmt::info!("{}", s);
        }
    }
}

/// Mean zero-current counts of both current channels over 1024 conversions (bridges off).
fn calibrate(adc: &ADC1) -> [f32; 2] {
    let mut sum = [0u32; 2];
    let mut n = 0u32;
    while n < 1024 {
        if let Some([a, b, _]) = adc::take(adc) {
            sum[0] += u32::from(a);
            sum[1] += u32::from(b);
            n += 1;
        }
    }
    sum.map(|s| s as f32 / n as f32)
}

fn bus_now(adc: &ADC1) -> f32 {
    loop {
        if let Some([_, _, v]) = adc::take(adc) {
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
        let Some([i0, i1, v]) = adc::take(&d.adc) else {
            return;
        };
        let x = ServoInputs {
            encoder: [encoder::read(&d.tim3), encoder::read(&d.tim4)],
            current: [
                (f32::from(i0) - d.offset[0]) * adc::AMPS_PER_COUNT,
                (f32::from(i1) - d.offset[1]) * adc::AMPS_PER_COUNT,
            ],
            bus_voltage: f32::from(v) * adc::VOLTS_PER_COUNT,
        };
        let o = d.servo.tick(&x);
        let [c0, c1] = &o.commands;
        // the bridge state each axis commands: switching, braking or off
        d.on = [
            bridge::apply(&d.tim1, c0.bridge, c0.duty, d.on[0]),
            bridge::apply(&d.tim8, c1.bridge, c1.duty, d.on[1]),
        ];
        let status = STATUS.borrow(cs);
        let last = status.get();
        let cycles = DWT::cycle_count().wrapping_sub(start);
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
    });
}

/// Report and stop with the bridges off (they are off until the drive is running).
fn halt(why: &str) -> ! {
    defmt::error!("halted: {=str}", why);
    loop {
        cortex_m::asm::wfi();
    }
}

/// Turn both bridges off first (every switch open, the motors coast), then report.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    cortex_m::interrupt::disable();
    // SAFETY: nothing else runs any more (interrupts are off); only the two bridges' output
    // enables are written.
    let dp = unsafe { pac::Peripherals::steal() };
    bridge::enable(&dp.TIM1, false);
    bridge::enable(&dp.TIM8, false);
    defmt::error!("panic, bridges off: {}", defmt::Display2Format(info));
    loop {
        cortex_m::asm::wfi();
    }
}
