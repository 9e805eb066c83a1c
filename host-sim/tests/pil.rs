//! Processor in the loop against the real firmware in QEMU. These need `qemu-system-arm` and
//! the board's release build (`scripts/pil-run` provides both and runs them), so they are
//! `#[ignore]`d in a plain `cargo test`; CI runs them with `-- --ignored`. The firmware is
//! taken from `$SERVO_PIL_FIRMWARE` or the board crate's release directory.

use std::path::PathBuf;

use firmware_core::fault::Fault;
use firmware_core::joint::Joint;
use host_sim::motor_id;
use host_sim::pil::{self, QemuDrive, SetupAnswer};
use host_sim::runner::Runner;
use host_sim::scenario::Scenario;
use servo_link::drive::DriveEnd;
use servo_link::frame::{Decoder, Kind, MAX_FRAME, SYNC, encode};
use servo_link::message::{MeasurementFrame, Setup};
use servo_link::segment::{SETUP_CHUNK, SetupChunk, SetupChunks, TransferError};

fn firmware() -> PathBuf {
    std::env::var_os("SERVO_PIL_FIRMWARE").map_or_else(pil::default_firmware, PathBuf::from)
}

fn short() -> Scenario {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/pil-short.toml");
    Scenario::load(&p).unwrap()
}

/// The short scenario in QEMU and in this process, tick by tick: the firmware computes the
/// same f32 bits on the Cortex-M4F as on the host, so the trajectories agree exactly (the
/// issue's aim is 1e-5 rad).
#[test]
#[ignore = "needs QEMU and the PIL firmware: scripts/pil-run"]
fn pil_run_matches_the_host_build() {
    let (rows, m, r) = pil::compare(&short(), "qemu-system-arm", &firmware(), |_| {}).unwrap();
    println!(
        "PIL: {} ticks, max dq {:?} rad, max dduty {:?}, {} differing ticks, {:.0} us/tick",
        r.ticks,
        r.max_joint_difference_rad,
        r.max_duty_difference,
        r.differing_ticks,
        r.wall_seconds * 1e6 / r.ticks as f64
    );
    assert_eq!(r.ticks, 10_000);
    assert!(r.max_joint_difference_rad.iter().all(|&d| d <= 1e-5));
    assert_eq!(r.max_joint_difference_rad, [0.0, 0.0]);
    assert_eq!(r.differing_ticks, 0);
    assert_eq!(rows.len(), 500);
    assert!(m.faults.is_empty());
    assert!(m.rms_task_error_mm < 0.1, "{}", m.rms_task_error_mm);
    assert_eq!(r.drive.link.frames, 10_001); // the setup and one measurement per tick
    assert_eq!(
        (r.drive.link.bad_crc, r.drive.late, r.drive.malformed),
        (0, 0, 0)
    );
    assert!(
        r.firmware_log.contains("PIL stop: ticks 10000"),
        "{}",
        r.firmware_log
    );
}

/// Noise, a corrupted frame, a forged header, a malformed payload, a frame from the future and
/// a retransmission, all between ticks: each is counted and refused, and the run goes on
/// exactly as the host build's.
#[test]
#[ignore = "needs QEMU and the PIL firmware: scripts/pil-run"]
fn bad_frames_are_counted_and_refused_without_disturbing_the_run() {
    let sc = short();
    let mut host = Runner::new(&sc).unwrap();
    let mut drive = QemuDrive::start("qemu-system-arm", &firmware(), &host.link_setup()).unwrap();
    let mut pil = Runner::new(&sc).unwrap();
    let mut frame = [0u8; MAX_FRAME];
    // what is sent between ticks 500 and 501, to count as the drive's decoder must
    let mut injected = Vec::new();
    let mut send = |drive: &mut QemuDrive, bytes: &[u8]| {
        injected.extend_from_slice(bytes);
        drive.send_raw(bytes).unwrap();
    };
    for k in 1..=2000u32 {
        host.step();
        pil.step_with(&mut drive).unwrap();
        if k == 500 {
            // noise with sync bytes in it
            send(&mut drive, &[0x00, SYNC, 0x13, SYNC, 0xff, 0x42, 0x99]);
            // a good frame with one payload bit flipped: CRC error
            let n = encode(
                Kind::Measurement,
                &MeasurementFrame {
                    seq: k + 1,
                    ..Default::default()
                },
                &mut frame,
            )
            .unwrap();
            let mut bad = frame[..n].to_vec();
            bad[7] ^= 0x10;
            send(&mut drive, &bad);
            // a valid frame whose payload is not a measurement: malformed
            let n = encode(Kind::Measurement, &[1u8, 2, 3], &mut frame).unwrap();
            send(&mut drive, &frame[..n]);
            // a measurement from the future: late
            let n = encode(
                Kind::Measurement,
                &MeasurementFrame {
                    seq: k + 50,
                    ..Default::default()
                },
                &mut frame,
            )
            .unwrap();
            send(&mut drive, &frame[..n]);
        }
        if k == 1000 {
            // tick 1000 again: the drive re-sends its stored answer, which the host, waiting
            // for 1001, drops as stale
            let n = encode(
                Kind::Measurement,
                &MeasurementFrame {
                    seq: k,
                    ..Default::default()
                },
                &mut frame,
            )
            .unwrap();
            drive.send_raw(&frame[..n]).unwrap();
        }
        for j in firmware_core::joint::Joint::ALL {
            assert_eq!(host.plant().joint(j).q, pil.plant().joint(j).q, "tick {k}");
        }
    }
    let c = drive.last.unwrap();
    println!(
        "drive counters {:?}, late {}, malformed {}; host {:?}",
        c.link, c.late, c.malformed, drive.stats
    );
    assert_eq!(c.link.bad_crc, 1);
    // 00 skipped; A5 13 A5 ff 42 refused (kind 0x13), rescanned from 13: 13 skipped, A5 ff 42 99
    // and the next frame's A5 refused (kind 0xff), rescanned: ff 42 99 skipped, and that A5
    // starts the corrupted frame, refused by its CRC and rescanned (its bytes skipped, a sync
    // among them refused at its header): the host's decoder over the same bytes counts the same
    let mut expect = Decoder::new();
    for &b in &injected {
        let _ = expect.push(b);
    }
    let e = expect.stats();
    assert_eq!(
        (c.link.skipped, c.link.bad_header, c.link.bad_crc),
        (e.skipped, e.bad_header, e.bad_crc),
        "{:?}",
        c.link
    );
    assert!(
        c.link.skipped >= 5 && c.link.bad_header >= 2,
        "{:?}",
        c.link
    );
    assert_eq!((c.late, c.malformed), (1, 1));
    assert_eq!(drive.stats.stale_replies, 1);
    assert!(host.metrics().faults.is_empty() && pil.metrics().faults.is_empty());
    drive.stop().unwrap();
}

/// The lost link in both structures: the host runs the arm with the firmware in QEMU, goes
/// silent for 0.6 s at 0.25 s (past the firmware's 0.5 s timer watchdog), then sends again:
/// both axes report the watchdog in the first answer after the silence, both left operation
/// enabled in that tick (quick stop on their own feedback, then hold), and no joint moves
/// faster than the circle did (0.6 rad/s; a falling shoulder passes 2 rad/s within 0.1 s).
#[test]
#[ignore = "needs QEMU and the PIL firmware: scripts/pil-run"]
fn silence_trips_the_watchdog_and_the_arm_is_held() {
    for file in ["pil-link-loss.toml", "pil-link-loss-cascade.toml"] {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(file);
        let sc = Scenario::load(&p).unwrap();
        let mut host = Runner::new(&sc).unwrap();
        let mut drive =
            QemuDrive::start("qemu-system-arm", &firmware(), &host.link_setup()).unwrap();
        let (_, m) = host.run_with(&mut drive, |_| {}).unwrap();
        let at = sc.faults[0].at();
        assert_eq!(m.faults.len(), 2, "{file}: {:?}", m.faults);
        for f in &m.faults {
            assert_eq!(f.fault, Fault::Watchdog, "{file}");
            // the silence comes before tick 5000's measurement, which the trip answers
            assert!((f.t - at).abs() < 1e-9, "{file}: {}", f.t);
        }
        assert_eq!(m.reactions, [Some(m.faults[0].t); 2], "{file}");
        for w in m.peak_speed_after_fault {
            assert!(w < 0.6, "{file}: {w} rad/s");
        }
        let log = drive.stop().unwrap();
        assert!(
            log.contains("PIL watchdog: silent after tick 4999"),
            "{log}"
        );
        assert!(log.contains("faults watchdog,watchdog"), "{log}");
    }
}

/// A setup the firmware must refuse comes back naming the field.
#[test]
#[ignore = "needs QEMU and the PIL firmware: scripts/pil-run"]
fn the_drive_refuses_a_bad_setup_naming_the_field() {
    let host = Runner::new(&short()).unwrap();
    let mut bad = host.link_setup();
    bad.design.velocity_divider = 0;
    let e = QemuDrive::start("qemu-system-arm", &firmware(), &bad)
        .err()
        .unwrap();
    assert!(e.contains("VelocityDivider: velocity_divider"), "{e}");
}

/// A drive 2.5 days up: the sequence number (its tick since power-up, mod 2^32) wraps from
/// 2^32 - 1 to 0 half-way through a 1000-tick run. Nothing is refused as late, the firmware
/// counts its 1000 ticks, and the run is bit-identical to the host build's and to a run
/// started at power-up.
#[test]
#[ignore = "needs QEMU and the PIL firmware: scripts/pil-run"]
fn the_sequence_number_wraps_without_a_fault() {
    let mut sc = short();
    sc.simulation.duration = 0.05;
    let fresh = Runner::new(&sc).unwrap().run(|_| {});
    let start_tick = (1u64 << 32) - 500;
    sc.simulation.start_time = start_tick as f64 * sc.simulation.tick;
    assert_eq!(sc.start_tick(), start_tick);
    let (rows, m, r) = pil::compare(&sc, "qemu-system-arm", &firmware(), |_| {}).unwrap();
    assert_eq!(r.ticks, 1000);
    assert_eq!(r.max_joint_difference_rad, [0.0, 0.0]);
    assert_eq!(r.differing_ticks, 0);
    assert_eq!((r.drive.late, r.drive.malformed), (0, 0));
    // the last answer is tick 2^32 + 500 since power-up
    assert_eq!(r.drive.seq, 500);
    assert!(m.faults.is_empty(), "{:?}", m.faults);
    assert_eq!(rows, fresh.0);
    assert!(
        r.firmware_log.contains("PIL stop: ticks 1000 "),
        "{}",
        r.firmware_log
    );
}

/// A plant that diverges (a motor viscous friction of 100 N m s/rad, far stiffer than the
/// plant's explicit substep, with the adaptive substeps off: tolerance 1e300 rad; at the
/// default tolerance the plant refines the stiff ticks instead) stops the PIL run in the tick
/// it diverged, as the in-process run does: the same divergence, no row of that tick.
#[test]
#[ignore = "needs QEMU and the PIL firmware: scripts/pil-run"]
fn a_diverging_run_stops_in_the_tick_it_diverged() {
    let mut sc = short();
    sc.motor.viscous_friction = host_sim::scenario::PerJoint::Both(100.0);
    sc.simulation.tolerance = 1e300;
    sc.simulation.substeps = 1;
    let (host_rows, host) = Runner::new(&sc).unwrap().run(|_| {});
    let d = host.diverged.expect("the in-process run diverges");
    let (rows, m, r) = pil::compare(&sc, "qemu-system-arm", &firmware(), |_| {}).unwrap();
    let p = m.diverged.expect("the PIL run diverges");
    // the value may be NaN, which is not equal to itself: compared by its bits
    let key =
        |d: &host_sim::runner::Divergence| (d.t, d.tick, d.joint, d.quantity, d.value.to_bits());
    assert_eq!(key(&p), key(&d), "{p:?} against {d:?}");
    assert_eq!(r.ticks, d.tick);
    assert_eq!(rows, host_rows);
}

/// The motor identification run by the firmware: the host starts it over the link, the
/// drive's end in QEMU (`servo_link::drive::DriveEnd`) runs firmware-core's state machine one
/// tick per measurement, and the estimate comes back in its reply. On the default scenario's
/// elbow (ADC noise on) it meets the figures against the plant's truth (R, L, Kt within
/// 2 %, J within 5 %) and equals the in-process run's exactly, every sample of the run and every
/// estimate: both sides run the same code (`DriveEnd`) on the same measurements in IEEE f32
/// with libm's functions (no FMA contraction in Rust), as `pil_run_matches_the_host_build`
/// finds for the stack; a difference would be a platform dependence to find, not noise.
#[test]
#[ignore = "needs QEMU and the PIL firmware: scripts/pil-run"]
fn motor_identification_runs_on_the_firmware() {
    let sc = Scenario::default_scenario();
    let (j, hz) = (Joint::Elbow, sc.control.current_bandwidth_hz);
    let host = motor_id::identify(&sc, j, None, hz, |_| {}).unwrap();
    let started = std::time::Instant::now();
    let (pil, log) =
        motor_id::identify_pil(&sc, j, None, hz, "qemu-system-arm", &firmware(), |_| {}).unwrap();
    let wall = started.elapsed().as_secs_f64();
    let ticks = (host.duration / sc.simulation.tick).round();
    let (e, t) = (&pil.estimate, &pil.truth);
    let rel = |a: f32, b: f64| f64::from(a) / b - 1.0;
    let cases = [
        ("R", rel(e.electrical.resistance, t.resistance), 0.02),
        ("L", rel(e.electrical.inductance, t.inductance), 0.02),
        ("Kt", rel(e.torque_constant, t.torque_constant), 0.02),
        ("J", rel(e.joint_inertia, t.joint_inertia), 0.05),
    ];
    println!(
        "PIL motor identification ({j}): {ticks} ticks in {wall:.1} s ({:.0} us/tick)",
        1e6 * wall / ticks
    );
    println!(
        "  R {} ohm, L {} H, Ke {} V s/rad, Kt {} N m/A, J {} kg m^2, b {} N m s/rad, Fc {} N m, \
         ADC offset {} A",
        e.electrical.resistance,
        e.electrical.inductance,
        e.back_emf_constant,
        e.torque_constant,
        e.joint_inertia,
        e.damping,
        e.coulomb,
        e.electrical.current_offset
    );
    for (name, err, tol) in cases {
        println!("  {name} {:+.3} %", 100.0 * err);
        assert!(err.abs() < tol, "{name}: {:+.3} %", 100.0 * err);
    }
    assert_eq!(pil.estimate, host.estimate);
    assert_eq!(pil.samples, host.samples);
    assert_eq!(pil.truth, host.truth);
    assert!(log.contains("PIL stop: ticks"), "{log}");
    assert!(log.contains("late 0 malformed 0"), "{log}");
}

/// The short scenario's setup widened past one frame's payload: both filter chains of both
/// joints full of notches, a disturbance observer, a thermal model and loop-gain overrides on
/// every loop. The drive builds it.
fn wide_setup() -> Setup {
    let host = Runner::new(&short()).unwrap();
    let mut setup = host.link_setup();
    let notch = Some(firmware_core::filter::FilterConfig::Notch {
        frequency: 300.0,
        width: 100.0,
        depth: 20.0,
    });
    let gains = |kp: f32| {
        Some(firmware_core::design::IdealGains {
            kp,
            ti: Some(0.01),
            td: 0.0,
            setpoint_weight: Some(1.0),
        })
    };
    for j in &mut setup.design.joints {
        j.filters = [notch; 2];
        j.current_filters = [notch; 2];
        j.disturbance_observer = Some(200.0);
        j.thermal = Some(firmware_core::thermal::ThermalConfig {
            thermal_resistance: 1.5,
            heat_capacity: 400.0,
            ambient: 25.0,
            reference_temperature: 25.0,
            alpha: 0.00393,
            warning: 110.0,
            maximum: 130.0,
            derated_fraction: 0.5,
        });
        j.gains.current = gains(5.0);
        j.gains.velocity = gains(1.0);
        j.gains.position = gains(20.0);
    }
    setup
}

/// The wide setup is valid and takes two chunks (so the PIL test below sends a real
/// two-frame transfer).
#[test]
fn the_wide_setup_is_valid_and_takes_two_chunks() {
    let setup = wide_setup();
    if let Err(e) = DriveEnd::new(&setup) {
        panic!("{e:?}");
    }
    let chunks = SetupChunks::new(&setup).unwrap();
    println!("wide setup: {} bytes", chunks.bytes().len());
    assert_eq!(chunks.bytes().len(), 606);
    assert!(chunks.bytes().len() > SETUP_CHUNK);
    assert_eq!(chunks.count(), 2);
}

/// A setup longer than a frame's payload crosses as a two-chunk transfer and is built; a
/// transfer with a mismatched digest, a corrupted chunk, a chunk out of order or bytes that
/// are no setup is refused naming why (the stack built before is kept and serves ticks), one
/// whose first chunk is lost is not answered, and a clean transfer after each is built.
#[test]
#[ignore = "needs QEMU and the PIL firmware: scripts/pil-run"]
fn the_drive_reassembles_a_segmented_setup_and_refuses_a_broken_one() {
    let wide = wide_setup();
    let chunks = SetupChunks::new(&wide).unwrap();
    let all: Vec<SetupChunk> = chunks.iter().collect();
    let (c0, c1) = (all[0], all[1]);
    let mut drive = QemuDrive::start("qemu-system-arm", &firmware(), &wide).unwrap();
    let mut flipped = c1.bytes.to_vec();
    flipped[3] ^= 0x10;
    let corrupted = SetupChunk {
        bytes: &flipped,
        ..c1
    };
    let mismatched = SetupChunk {
        digest: c1.digest ^ 1,
        ..c1
    };
    // three chunks of bytes that are no setup
    let junk = SetupChunks::from_bytes(&[0xFF; 2 * SETUP_CHUNK + 10]).unwrap();
    let j: Vec<SetupChunk> = junk.iter().collect();
    let cases: Vec<(&str, Vec<SetupChunk>, SetupAnswer)> = vec![
        (
            "mismatched digest",
            vec![c0, mismatched],
            SetupAnswer::Transfer(TransferError::Mismatch),
        ),
        (
            "corrupted chunk",
            vec![c0, corrupted],
            SetupAnswer::Transfer(TransferError::Digest),
        ),
        (
            "out of order",
            vec![j[0], j[2], j[1]],
            SetupAnswer::Transfer(TransferError::OutOfOrder),
        ),
        (
            "no setup",
            j.clone(),
            SetupAnswer::Transfer(TransferError::Malformed),
        ),
        ("first chunk lost", vec![c1], SetupAnswer::Silent),
    ];
    let first = (wide.uptime as u32).wrapping_add(1);
    for (k, (name, sent, want)) in cases.into_iter().enumerate() {
        assert_eq!(drive.transfer(&sent).unwrap(), want, "{name}");
        // the stack built before still serves its next tick
        let m = MeasurementFrame {
            seq: first.wrapping_add(k as u32),
            bus_voltage: 48.0,
            ..MeasurementFrame::default()
        };
        let c = host_sim::runner::Drive::tick(&mut drive, &m).unwrap();
        assert_eq!(c.seq, m.seq, "{name}");
    }
    // a clean transfer after them is built (and restarts the sequence)
    assert_eq!(drive.transfer(&all).unwrap(), SetupAnswer::Built);
    let m = MeasurementFrame {
        seq: first,
        bus_voltage: 48.0,
        ..MeasurementFrame::default()
    };
    assert_eq!(
        host_sim::runner::Drive::tick(&mut drive, &m).unwrap().seq,
        first
    );
    let log = drive.stop().unwrap();
    // transfers complete with their digest: the start, the no-setup bytes, the clean one;
    // chunks refused: the four answered, the out-of-order transfer's last, the lost first's
    assert!(
        log.contains("PIL stop: setup_transfers 3 setup_refused 6"),
        "{log}"
    );
}
