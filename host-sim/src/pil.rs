//! Processor in the loop: the firmware's two-joint stack runs inside QEMU (`boards/qemu-m4f`,
//! binary `pil`, an emulated Cortex-M4F) and exchanges one frame pair per control tick with the
//! simulator over the emulated UART0, which QEMU connects to a Unix socket this side listens
//! on. Protocol: [`servo_link`].
//!
//! [`QemuDrive`] is the host end: it starts QEMU, sends the setup, and implements
//! [`Drive`] (measurement out, command back, with a per-try timeout and
//! retransmission). [`compare`] runs a scenario twice in lockstep, once with the stack built in
//! this process and once in QEMU, and reports the largest differences.

use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use servo_link::frame::{Decoder, Kind, MAX_FRAME, decode, encode};
use servo_link::message::{
    CommandFrame, MeasurementFrame, MotorIdReply, MotorIdRequest, MotorIdStatus, Setup,
    SetupRefused, SetupReply,
};
use servo_link::segment::{SetupChunk, SetupChunks, TransferError};

use firmware_core::joint::Joint;

use crate::runner::{Drive, Metrics, Runner, TraceRow};
use crate::scenario::Scenario;

/// How long one try waits for the drive's answer before sending the measurement again.
pub const RETRY_AFTER: Duration = Duration::from_millis(250);
/// Tries per tick before the link is declared broken (well past the firmware's 0.5 s watchdog).
pub const TRIES: u32 = 8;
/// Setup transfers sent before the setup is declared refused (a transfer the drive refused, or
/// one it did not answer within [`SETUP_TIMEOUT`], is sent again from its first chunk).
pub const SETUP_TRIES: u32 = 3;
/// How long the host waits for the drive's answer to one setup transfer.
pub const SETUP_TIMEOUT: Duration = Duration::from_secs(5);

/// The drive's answer to one setup transfer ([`QemuDrive::transfer`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SetupAnswer {
    /// The stack was built.
    Built,
    /// The setup arrived whole and its design was refused: the field, as a message.
    Design(String),
    /// The transfer was refused before the setup was complete.
    Transfer(TransferError),
    /// No answer within [`SETUP_TIMEOUT`] (e.g. its first chunk was lost).
    Silent,
}

/// The PIL firmware as `cargo build --release` leaves it in the board crate.
pub fn default_firmware() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../boards/qemu-m4f/target/thumbv7em-none-eabihf/release/pil")
}

/// Host-side counters of a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HostLinkStats {
    /// Measurements sent again after a timeout.
    pub retransmissions: u32,
    /// Command frames received with a sequence number other than the one awaited.
    pub stale_replies: u32,
}

/// The firmware running in QEMU, reached over its UART.
pub struct QemuDrive {
    child: Child,
    stream: UnixStream,
    decoder: Decoder,
    out: Box<[u8; MAX_FRAME]>,
    dir: PathBuf,
    /// Host-side counters.
    pub stats: HostLinkStats,
    /// The last command frame received (the drive's counters are in it).
    pub last: Option<CommandFrame>,
}

impl QemuDrive {
    /// Start `qemu` (e.g. `qemu-system-arm`) on `firmware` and send it `setup` (a runner's
    /// [`Runner::link_setup`]; [`QemuDrive::setup`]); fails with the
    /// drive's message if it refuses the setup (naming the field), or if QEMU does not connect
    /// within 10 s.
    pub fn start(qemu: &str, firmware: &Path, setup: &Setup) -> Result<Self, String> {
        if !firmware.is_file() {
            return Err(format!(
                "PIL firmware {} not found: build it with `cargo build --release --bin pil` in \
                 boards/qemu-m4f (scripts/pil-run does)",
                firmware.display()
            ));
        }
        // one directory per drive: the process id and a random suffix (several drives per process
        // in the tests)
        let dir = std::env::temp_dir().join(format!(
            "servo-pil-{}-{:016x}",
            std::process::id(),
            rand_suffix()
        ));
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let sock = dir.join("uart0.sock");
        let listener = UnixListener::bind(&sock).map_err(|e| format!("{}: {e}", sock.display()))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| format!("socket: {e}"))?;
        let log = std::fs::File::create(dir.join("qemu.log")).map_err(|e| format!("log: {e}"))?;
        let log2 = log.try_clone().map_err(|e| format!("log: {e}"))?;
        let child = Command::new(qemu)
            .args([
                "-cpu",
                "cortex-m4",
                "-machine",
                "mps2-an386",
                "-display",
                "none",
                "-monitor",
                "none",
                "-semihosting-config",
                "enable=on,target=native",
                "-chardev",
            ])
            .arg(format!("socket,id=uart0,path={}", sock.display()))
            .args(["-serial", "chardev:uart0", "-kernel"])
            .arg(firmware)
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(log2)
            .spawn()
            .map_err(|e| format!("cannot start {qemu}: {e}"))?;
        // a signal that cannot wait for this to be dropped still ends QEMU and its directory
        crate::interrupt::register_child(child.id());
        crate::output::register_scratch(&dir);
        let mut me = Self {
            child,
            // replaced below once QEMU connects
            stream: UnixStream::pair().map_err(|e| format!("socket: {e}"))?.0,
            decoder: Decoder::new(),
            out: Box::new([0; MAX_FRAME]),
            dir,
            stats: HostLinkStats::default(),
            last: None,
        };
        let deadline = Instant::now() + Duration::from_secs(10);
        me.stream = loop {
            match listener.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    if let Ok(Some(status)) = me.child.try_wait() {
                        return Err(format!("QEMU exited ({status}): {}", me.log()));
                    }
                    if Instant::now() > deadline {
                        return Err(format!("QEMU did not connect in 10 s: {}", me.log()));
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(format!("socket: {e}")),
            }
        };
        me.stream
            .set_nonblocking(false)
            .map_err(|e| format!("socket: {e}"))?;
        me.setup(setup)?;
        Ok(me)
    }

    /// Send `setup` as a segmented transfer ([`servo_link::segment`]) until the drive builds
    /// it: a refused or unanswered transfer is sent again, up to [`SETUP_TRIES`] times; fails
    /// with the drive's message if it refuses the design (naming the field), or with the last
    /// transfer's refusal.
    pub fn setup(&mut self, setup: &Setup) -> Result<(), String> {
        let chunks = SetupChunks::new(setup).map_err(|e| format!("setup: {e:?}"))?;
        let chunks: Vec<SetupChunk> = chunks.iter().collect();
        let mut last = SetupAnswer::Silent;
        for _ in 0..SETUP_TRIES {
            last = self.transfer(&chunks)?;
            match &last {
                SetupAnswer::Built => return Ok(()),
                SetupAnswer::Design(e) => return Err(format!("the drive refused the setup: {e}")),
                SetupAnswer::Transfer(_) | SetupAnswer::Silent => {}
            }
        }
        Err(match last {
            SetupAnswer::Transfer(e) => format!(
                "the drive refused the setup transfer {SETUP_TRIES} times ({}: {e:?}): {}",
                e.describe(),
                self.log()
            ),
            _ => format!("no answer to the setup: {}", self.log()),
        })
    }

    /// Send `chunks` (one setup transfer, or any chunks for tests of the drive's reassembly),
    /// each as a [`Kind::Setup`] frame, and wait up to [`SETUP_TIMEOUT`] for the drive's one
    /// answer.
    pub fn transfer(&mut self, chunks: &[SetupChunk<'_>]) -> Result<SetupAnswer, String> {
        for c in chunks {
            self.send(Kind::Setup, c)?;
        }
        let Some(payload) = self.receive(Kind::SetupReply, SETUP_TIMEOUT)? else {
            return Ok(SetupAnswer::Silent);
        };
        let reply: SetupReply = decode(&payload).map_err(|e| format!("setup reply: {e:?}"))?;
        Ok(match reply.result {
            Ok(()) => SetupAnswer::Built,
            Err(SetupRefused::Transfer(e)) => SetupAnswer::Transfer(e),
            Err(SetupRefused::Design(e)) => SetupAnswer::Design(format!(
                "{}{:?}: {}{}{} {}",
                e.joint.map_or(String::new(), |j| format!("{j} ")),
                e.part,
                e.scope.unwrap_or(""),
                if e.scope.is_none() { "" } else { "." },
                e.field,
                e.kind.requirement()
            )),
        })
    }

    /// Send a motor-identification request and wait up to 5 s for the answer: the drive's
    /// status, or `Err` with the field it refused ([`crate::motor_id::Commissioned`]).
    pub fn motor_id(&mut self, r: &MotorIdRequest) -> Result<Option<MotorIdStatus>, String> {
        self.send(Kind::MotorId, r)?;
        let payload = self
            .receive(Kind::MotorIdReply, Duration::from_secs(5))?
            .ok_or_else(|| format!("no answer to the motor identification: {}", self.log()))?;
        let reply: MotorIdReply =
            decode(&payload).map_err(|e| format!("motor identification reply: {e:?}"))?;
        reply.result.map_err(|e| crate::motor_id::refused(&e))
    }

    /// What QEMU printed (the firmware's semihosting lines).
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("qemu.log")).unwrap_or_default()
    }

    /// Send `msg` as a frame of `kind`.
    pub fn send<T: serde::Serialize>(&mut self, kind: Kind, msg: &T) -> Result<(), String> {
        let n = encode(kind, msg, &mut self.out).map_err(|e| format!("encode: {e:?}"))?;
        let bytes = self.out.get(..n).ok_or("encode")?.to_vec();
        self.send_raw(&bytes)
    }

    /// Send bytes as they are (for tests of the drive's framing).
    pub fn send_raw(&mut self, bytes: &[u8]) -> Result<(), String> {
        self.stream
            .write_all(bytes)
            .map_err(|e| format!("link write: {e}"))
    }

    /// The next frame of `kind` within `timeout` (other kinds are dropped); `None` on timeout.
    fn receive(&mut self, kind: Kind, timeout: Duration) -> Result<Option<Vec<u8>>, String> {
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 256];
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.stream
                .set_read_timeout(Some(left))
                .map_err(|e| format!("socket: {e}"))?;
            let n = match self.stream.read(&mut buf) {
                Ok(0) => return Err(format!("QEMU closed the link: {}", self.log())),
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) => return Err(format!("link read: {e}")),
            };
            for &b in buf.iter().take(n) {
                if let Some((k, payload)) = self.decoder.push(b)
                    && k == kind
                {
                    // a reply arrives only after a request, so at most one frame is in flight
                    return Ok(Some(payload.to_vec()));
                }
            }
            // frames the decoder's rescan of a refused frame found after the last delivered
            while let Some((k, payload)) = self.decoder.poll() {
                if k == kind {
                    return Ok(Some(payload.to_vec()));
                }
            }
        }
    }

    /// End the session: the firmware prints its counters and QEMU exits; returns its output.
    pub fn stop(mut self) -> Result<String, String> {
        self.send(Kind::Stop, &())?;
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return Ok(self.log());
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Err(format!("QEMU did not exit after Stop: {}", self.log()))
    }
}

/// A random 64-bit value from the standard library's per-process hash keys.
fn rand_suffix() -> u64 {
    use std::hash::{BuildHasher, RandomState};
    RandomState::new().hash_one(0u8)
}

impl Drive for QemuDrive {
    fn tick(&mut self, m: &MeasurementFrame) -> Result<CommandFrame, String> {
        for _ in 0..TRIES {
            self.send(Kind::Measurement, m)?;
            let deadline = Instant::now() + RETRY_AFTER;
            loop {
                let left = deadline.saturating_duration_since(Instant::now());
                let Some(payload) = self.receive(Kind::Command, left)? else {
                    break;
                };
                match decode::<CommandFrame>(&payload) {
                    Ok(c) if c.seq == m.seq => {
                        self.last = Some(c);
                        return Ok(c);
                    }
                    _ => self.stats.stale_replies += 1,
                }
            }
            self.stats.retransmissions += 1;
        }
        Err(format!(
            "no answer from the drive to tick {} after {TRIES} tries: {}",
            m.seq,
            self.log()
        ))
    }

    /// Real silence: no frame for `seconds` (the firmware's timer watchdog decides).
    fn silence(&mut self, seconds: f64) -> Result<(), String> {
        std::thread::sleep(std::time::Duration::from_secs_f64(seconds));
        Ok(())
    }
}

impl Drop for QemuDrive {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        crate::interrupt::forget_child(self.child.id());
        crate::output::release_scratch(&self.dir);
    }
}

/// What a PIL comparison found.
#[derive(Debug, Clone, PartialEq)]
pub struct PilReport {
    /// Ticks compared.
    pub ticks: u64,
    /// Per joint, largest |q_pil − q_host| of the plant's true joint angle over every tick, rad.
    pub max_joint_difference_rad: [f64; 2],
    /// Per joint, largest |duty_pil − duty_host| over every tick.
    pub max_duty_difference: [f64; 2],
    /// Ticks whose duties were not bit-identical.
    pub differing_ticks: u64,
    /// The drive's counters at the end.
    pub drive: CommandFrame,
    /// Host-side counters.
    pub host: HostLinkStats,
    /// Wall time of the PIL run, s.
    pub wall_seconds: f64,
    /// What the firmware printed.
    pub firmware_log: String,
}

/// Run `scenario` with the stack in QEMU and, in lockstep, in this process; returns the PIL
/// run's trace and metrics with the comparison. `progress` gets the fraction done. The rows
/// are collected in memory; long runs stream them ([`compare_streaming`]).
pub fn compare(
    scenario: &Scenario,
    qemu: &str,
    firmware: &Path,
    progress: impl FnMut(f64),
) -> Result<(Vec<TraceRow>, Metrics, PilReport), String> {
    let mut rows = Vec::new();
    let (m, r) = compare_streaming(scenario, qemu, firmware, progress, |row| {
        rows.push(*row);
        Ok(())
    })?;
    Ok((rows, m, r))
}

/// [`compare`], handing the PIL run's rows to `sink` as they are produced (memory does not grow
/// with the run's length). It stops in the tick both runs diverged ([`Metrics::diverged`],
/// that tick's row not handed on); one diverging alone is a mismatch, an error. It stops too
/// when a signal asked servo-sim to stop.
pub fn compare_streaming(
    scenario: &Scenario,
    qemu: &str,
    firmware: &Path,
    mut progress: impl FnMut(f64),
    mut sink: impl FnMut(&TraceRow) -> Result<(), String>,
) -> Result<(Metrics, PilReport), String> {
    if !scenario.anticogging.is_empty() {
        return Err(
            "anticogging: the PIL link does not carry anticogging tables; run the \
                    scenario without PIL or remove its [anticogging] section"
                .into(),
        );
    }
    let mut host = Runner::new(scenario)?;
    let mut drive = QemuDrive::start(qemu, firmware, &host.link_setup())?;
    let mut pil = Runner::new(scenario)?;
    let total = host.total_ticks();
    let chunk = (total / 100).max(1);
    let mut ticks = 0;
    let mut dq = [0.0f64; 2];
    let mut dd = [0.0f64; 2];
    let mut differing = 0;
    let start = Instant::now();
    for k in 1..=total {
        crate::interrupt::check().map_err(|i| format!("PIL: {i}"))?;
        let expected = host.step();
        let row = pil.step_with(&mut drive)?;
        ticks = k;
        match (&pil.metrics().diverged, &host.metrics().diverged) {
            (Some(_), Some(_)) => break,
            (None, Some(d)) => {
                return Err(format!(
                    "PIL: the in-process run diverged ({d}) and the PIL run did not"
                ));
            }
            (Some(d), None) => {
                return Err(format!(
                    "PIL: the PIL run diverged ({d}) and the in-process run did not"
                ));
            }
            (None, None) => {}
        }
        let (a, b) = (host.plant(), pil.plant());
        let (ha, pa) = (host.last_duty(), pil.last_duty());
        if ha != pa {
            differing += 1;
        }
        for j in Joint::ALL {
            let q = j.of_mut(&mut dq);
            *q = q.max((a.joint(j).q - b.joint(j).q).abs());
            let d = j.of_mut(&mut dd);
            *d = d.max(f64::from((j.of(&ha) - j.of(&pa)).abs()));
        }
        debug_assert_eq!(expected.is_some(), row.is_some());
        if let Some(r) = row {
            sink(&r)?;
        }
        if k % chunk == 0 {
            progress(k as f64 / total as f64);
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let metrics = pil.metrics().clone();
    let drive_stats = drive.last.unwrap_or_default();
    let host_stats = drive.stats;
    let log = drive.stop()?;
    Ok((
        metrics,
        PilReport {
            ticks,
            max_joint_difference_rad: dq,
            max_duty_difference: dd,
            differing_ticks: differing,
            drive: drive_stats,
            host: host_stats,
            wall_seconds: wall,
            firmware_log: log,
        },
    ))
}
