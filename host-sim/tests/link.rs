//! The design the host sends a PIL drive: every shipped scenario's crosses the link as a
//! segmented setup transfer (one chunk per frame) and survives the wire unchanged; a design the drive must refuse is refused naming its field, on both
//! sides of the wire.

use firmware_core::design::ArmDesign;
use firmware_core::design::{IdealGains, Loop, Part};
use firmware_core::error::ErrorKind;
use firmware_core::joint::Joint;
use host_sim::runner::Runner;
use host_sim::scenario::Scenario;
use servo_link::frame::{Decoder, Kind, MAX_FRAME, encode};
use servo_link::message::{Setup, SetupError};
use servo_link::segment::{SETUP_CHUNK, SetupAssembly, SetupChunks};

fn scenarios() -> Vec<(String, Scenario)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut v: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| (p.display().to_string(), Scenario::load(&p).unwrap()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    assert!(v.len() >= 9, "shipped scenarios: {}", v.len());
    v
}

/// The largest uptime a setup can carry (its varint is longest).
const UPTIME: u64 = u64::MAX;

/// `design` at [`UPTIME`] as a setup transfer through the chunk encoder, the frame encoder,
/// the streaming decoder and the drive's reassembler: the design received, and the encoded
/// setup's length.
fn cross(design: &ArmDesign) -> (ArmDesign, usize) {
    let setup = Setup {
        design: *design,
        uptime: UPTIME,
    };
    let chunks = SetupChunks::new(&setup).expect("within MAX_SETUP");
    assert_eq!(
        usize::from(chunks.count()),
        chunks.bytes().len().div_ceil(SETUP_CHUNK)
    );
    let mut d = Decoder::new();
    let mut drive = SetupAssembly::new();
    let mut got = None;
    for c in chunks.iter() {
        let mut buf = [0u8; MAX_FRAME];
        let n = encode(Kind::Setup, &c, &mut buf).expect("a chunk fits one frame");
        for &b in &buf[..n] {
            if let Some((k, p)) = d.push(b) {
                assert_eq!(k, Kind::Setup);
                assert!(got.is_none(), "one setup per transfer");
                got = drive.receive(p).unwrap();
            }
        }
    }
    let got = got.expect("the last chunk completes the setup");
    assert_eq!(got.uptime, UPTIME);
    (got.design, chunks.bytes().len())
}

#[test]
fn every_shipped_setup_crosses_the_link_intact() {
    for (name, sc) in scenarios() {
        let runner = Runner::new(&sc).unwrap();
        let (got, n) = cross(runner.design());
        assert_eq!(&got, runner.design(), "{name}");
        println!("{name}: setup {n} bytes");
    }
}

#[test]
fn per_joint_motors_and_absent_values_cross_the_link_as_they_are() {
    let mut d = *Runner::new(&Scenario::default_scenario()).unwrap().design();
    d.joints[1].motor.gear_ratio = 160.0;
    d.joints[1].motor.torque_constant = 0.031;
    d.joints[0].gains.velocity = Some(IdealGains {
        kp: 2.0,
        ti: None,
        td: 0.0,
        setpoint_weight: None,
    });
    let (got, _) = cross(&d);
    assert_eq!(got.joints[1].motor.gear_ratio, 160.0);
    assert_eq!(got.joints[0].motor.gear_ratio, 100.0);
    assert_eq!(got.joints[0].gains.velocity.unwrap().ti, None);
    assert_eq!(got.joints[1].gains.velocity, None);
    assert!(got.config().is_ok());
}

#[test]
fn a_setup_the_drive_must_refuse_names_the_field() {
    let runner = Runner::new(&Scenario::default_scenario()).unwrap();
    let mut bad = *runner.design();
    bad.tick_period = -50e-6;
    let e = SetupError::from(cross(&bad).0.config().unwrap_err());
    assert_eq!(
        (e.part, e.kind, e.field),
        (Part::TickPeriod, ErrorKind::NonPositive, "tick_period")
    );

    let mut bad = *runner.design();
    bad.pll_bandwidth = 1e9;
    let e = cross(&bad).0.config().unwrap_err();
    assert_eq!((e.part, e.error.field), (Part::PllBandwidth, "bandwidth"));

    // no sentinel: an integral time of NaN is refused, not read as "no integral action"
    let mut bad = *runner.design();
    bad.joints[1].gains.position = Some(IdealGains {
        kp: 20.0,
        ti: Some(f32::NAN),
        td: 0.0,
        setpoint_weight: None,
    });
    let e = cross(&bad).0.config().unwrap_err();
    assert_eq!(
        (e.joint, e.part, e.error.kind, e.error.field),
        (
            Some(Joint::Elbow),
            Part::Gains(Loop::Position),
            ErrorKind::NonFinite,
            "ti"
        )
    );
}
