//! Processor-in-the-loop firmware: firmware-core's two-joint stack ([`ArmServo`]) on the
//! emulated Cortex-M4F, fed by the host simulator over UART0 one frame per control tick
//! (`servo-sim run --pil`).
//!
//! Protocol ([`servo_link`]): the host sends a `Setup` as a segmented transfer of `Setup`
//! frames (`servo_link::segment`: one `SetupChunk` per frame, reassembled in a fixed
//! `MAX_SETUP`-byte buffer and checked by its CRC-32C digest), the drive builds its stack at the
//! uptime it names and answers a `SetupReply` after the last chunk (or one naming the transfer's
//! refusal at the chunk that refused it: out of order, mismatched, too long, bad digest; the
//! transfer's later chunks are counted, not answered; a refused transfer keeps the stack); then
//! for each tick `k` (the stack's tick since power-up, mod 2^32: from `uptime + 1`, wrapping
//! from 2^32 − 1 to 0) the host sends
//! `MeasurementFrame { seq: k }` and the drive runs one tick and answers
//! `CommandFrame { seq: k }`. A retransmitted `k − 1` gets the
//! stored answer again; any other sequence is counted late and refused; frames with bad
//! framing, CRC or payload are counted and dropped (the decoder resynchronises). If no valid
//! measurement arrives for [`WATCHDOG_S`] once ticks have started, both axes trip
//! [`Fault::Watchdog`]: duty 0 from then on, and every later answer carries the fault. A
//! `MotorId` request starts a motor identification on one joint (or asks for its status) and
//! is answered with a `MotorIdReply`; while it runs, each measurement advances it by one tick
//! ([`DriveEnd`], the same code the host runs in process). `Stop` ends the session: the
//! counters go out over semihosting and QEMU exits 0.
//!
//! Time comes from SysTick on the core clock (25 MHz on mps2-an386), polled: no interrupts.
#![no_std]
#![no_main]

#[path = "../panic_never.rs"]
mod panic_never;
#[path = "../report.rs"]
mod report;
#[path = "../uart.rs"]
mod uart;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug::{self, EXIT_SUCCESS};
use firmware_core::fault::Fault;
use firmware_core::joint::Joint;
use report::{fault_name, line};
use servo_link::drive::DriveEnd;
use servo_link::frame::{Decoder, Kind, MAX_FRAME, decode, encode};
use servo_link::message::{
    CommandFrame, MeasurementFrame, MotorIdRequest, SetupRefused, SetupReply,
};
use servo_link::segment::SetupAssembly;
use servo_link::watchdog::LinkWatchdog;

/// Core clock of the MPS2 AN386, Hz.
const CORE_HZ: u32 = 25_000_000;
/// Silence after which the axes trip, s.
pub const WATCHDOG_S: f32 = firmware_core::design::LINK_WATCHDOG_TIME;
const WATCHDOG_COUNTS: u32 = (WATCHDOG_S * CORE_HZ as f32) as u32;
const SYST_MASK: u32 = 0x00ff_ffff;

/// Elapsed core-clock counts from the free-running 24-bit SysTick, polled more often than its
/// 0.67 s wrap.
struct Clock {
    last: u32,
}

impl Clock {
    fn start(syst: &mut SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(SYST_MASK);
        syst.clear_current();
        syst.enable_counter();
        Self {
            last: SYST::get_current(),
        }
    }

    /// Counts since the previous call (SysTick counts down).
    fn lap(&mut self) -> u32 {
        let now = SYST::get_current();
        let d = self.last.wrapping_sub(now) & SYST_MASK;
        self.last = now;
        d
    }
}

struct Session {
    servo: Option<DriveEnd>,
    /// The stack's uptime at the setup, ticks.
    uptime: u64,
    /// Sequence number the next tick must carry (mod 2^32).
    expected: u32,
    last: Option<CommandFrame>,
    late: u32,
    malformed: u32,
    /// Silence since the last valid measurement, core-clock counts; armed by the first tick.
    watchdog: LinkWatchdog,
}

/// Ticks the stack ran since the setup.
fn ticks_done(s: &Session) -> i64 {
    s.servo
        .as_ref()
        .map_or(0, |v| v.servo().ticks().wrapping_sub(s.uptime) as i64)
}

#[entry]
fn main() -> ! {
    let uart = uart::Uart::uart0(16);
    let mut clock = cortex_m::Peripherals::take().map(|mut p| Clock::start(&mut p.SYST));
    let mut decoder = Decoder::new();
    // whether the last call delivered a frame (only then can the decoder hold another)
    let mut held = false;
    let mut out = [0u8; MAX_FRAME];
    // the setup transfer being reassembled
    let mut assembly = SetupAssembly::new();
    let mut s = Session {
        servo: None,
        uptime: 0,
        expected: 1,
        last: None,
        late: 0,
        malformed: 0,
        watchdog: LinkWatchdog::new(WATCHDOG_COUNTS),
    };
    line()
        .text("PIL ready: UART0, watchdog ms=")
        .int((WATCHDOG_S * 1e3) as i64)
        .emit();
    loop {
        let lap = clock.as_mut().map_or(0, Clock::lap);
        if s.watchdog.elapse(lap) {
            if let Some(servo) = &mut s.servo {
                servo.servo_mut().trip(Fault::Watchdog);
            }
            line()
                .text("PIL watchdog: silent after tick ")
                .int(ticks_done(&s))
                .emit();
        }
        // a byte; with none waiting, after a delivered frame, a further frame the decoder
        // already holds (its rescan of a refused frame can find more than one)
        let frame = match uart.try_read() {
            Some(b) => decoder.push(b),
            None if held => decoder.poll(),
            None => None,
        };
        held = frame.is_some();
        let Some((kind, payload)) = frame else {
            continue;
        };
        let reply = match kind {
            Kind::Setup => match assembly.receive(payload) {
                Ok(None) => None,
                Ok(Some(setup)) => {
                    let built = DriveEnd::new(&setup).map_err(SetupRefused::from);
                    let result = built.as_ref().map(|_| ()).map_err(|e| *e);
                    s.servo = built.ok();
                    s.uptime = setup.uptime;
                    // the sequence is the tick since power-up, mod 2^32
                    s.expected = (setup.uptime as u32).wrapping_add(1);
                    s.last = None;
                    s.watchdog.disarm();
                    encode(Kind::SetupReply, &SetupReply { result }, &mut out).ok()
                }
                // a refused transfer leaves the stack as it was; answered once
                Err(e) if e.is_answered() => {
                    let result = Err(SetupRefused::Transfer(e));
                    encode(Kind::SetupReply, &SetupReply { result }, &mut out).ok()
                }
                Err(_) => None,
            },
            Kind::Measurement => match (decode::<MeasurementFrame>(payload), &mut s.servo) {
                (Ok(m), Some(servo)) if m.seq == s.expected => {
                    // the host's command (if any), then the tick: as in process
                    let c: CommandFrame = servo.answer(&m, decoder.stats(), s.late, s.malformed);
                    s.last = Some(c);
                    s.expected = s.expected.wrapping_add(1);
                    s.watchdog.heard();
                    encode(Kind::Command, &c, &mut out).ok()
                }
                (Ok(m), Some(_)) if m.seq.wrapping_add(1) == s.expected && s.last.is_some() => {
                    s.watchdog.heard();
                    s.last
                        .and_then(|c| encode(Kind::Command, &c, &mut out).ok())
                }
                (Ok(_), Some(_)) => {
                    s.late = s.late.wrapping_add(1);
                    None
                }
                _ => {
                    s.malformed = s.malformed.wrapping_add(1);
                    None
                }
            },
            Kind::MotorId => match (decode::<MotorIdRequest>(payload), &mut s.servo) {
                (Ok(r), Some(servo)) => {
                    encode(Kind::MotorIdReply, &servo.motor_id(&r), &mut out).ok()
                }
                _ => {
                    s.malformed = s.malformed.wrapping_add(1);
                    None
                }
            },
            Kind::Stop => {
                let st = decoder.stats();
                line()
                    .text("PIL stop: ticks ")
                    .int(ticks_done(&s))
                    .text(" frames ")
                    .int(st.frames.into())
                    .text(" skipped ")
                    .int(st.skipped.into())
                    .text(" bad_header ")
                    .int(st.bad_header.into())
                    .text(" bad_crc ")
                    .int(st.bad_crc.into())
                    .emit();
                line()
                    .text("PIL stop: late ")
                    .int(s.late.into())
                    .text(" malformed ")
                    .int(s.malformed.into())
                    .text(" watchdog ")
                    .text(if s.watchdog.trips() > 0 {
                        "tripped"
                    } else {
                        "quiet"
                    })
                    .text(" faults ")
                    .text(fault_name(
                        s.servo
                            .as_ref()
                            .and_then(|v| v.servo().drive(Joint::Shoulder).fault()),
                    ))
                    .text(",")
                    .text(fault_name(
                        s.servo
                            .as_ref()
                            .and_then(|v| v.servo().drive(Joint::Elbow).fault()),
                    ))
                    .emit();
                line()
                    .text("PIL stop: setup_transfers ")
                    .int(assembly.completed().into())
                    .text(" setup_refused ")
                    .int(assembly.refused().into())
                    .emit();
                debug::exit(EXIT_SUCCESS);
                None
            }
            Kind::SetupReply | Kind::Command | Kind::Control | Kind::MotorIdReply => {
                s.malformed = s.malformed.wrapping_add(1);
                None
            }
        };
        if let Some(n) = reply {
            uart.write_all(out.get(..n).unwrap_or(&[]));
        }
    }
}
