//! The codes the wire carries for firmware-core's enums, pinned: postcard encodes an enum by
//! its variant's position, so a variant inserted or moved would silently renumber what an
//! older peer reads. Each must equal the explicit discriminant (or, for `Part`, the position
//! written down here); new variants go at the end.

use firmware_core::cascade::Mode;
use firmware_core::design::{Loop, Part};
use firmware_core::error::ErrorKind;
use firmware_core::joint::Joint;
use firmware_core::servo::Structure;
use serde::Serialize;

fn bytes<T: Serialize>(x: &T) -> Vec<u8> {
    let mut buf = [0u8; 16];
    postcard::to_slice(x, &mut buf).unwrap().to_vec()
}

#[test]
fn fieldless_enums_go_on_the_wire_as_their_discriminants() {
    for k in [
        ErrorKind::NonFinite,
        ErrorKind::NonPositive,
        ErrorKind::Negative,
        ErrorKind::OutOfRange,
        ErrorKind::InvertedRange,
    ] {
        assert_eq!(bytes(&k), [k as u8], "{k:?}");
    }
    for j in Joint::ALL {
        assert_eq!(bytes(&j), [j as u8], "{j:?}");
    }
    for l in [Loop::Current, Loop::Velocity, Loop::Position] {
        assert_eq!(bytes(&l), [l as u8], "{l:?}");
    }
    assert_eq!(bytes(&Structure::Cascade), [0]);
    assert_eq!(bytes(&Structure::ComputedTorque), [1]);
    // the command frame sends modes by Mode::code, which is the discriminant
    assert_eq!(Mode::Position.code(), 3);
}

#[test]
fn design_parts_keep_their_positions() {
    let parts = [
        (Part::TickPeriod, vec![0]),
        (Part::VelocityDivider, vec![1]),
        (Part::PositionDivider, vec![2]),
        (Part::Motor, vec![3]),
        (Part::BusVoltage, vec![4]),
        (Part::CurrentLimit, vec![5]),
        (Part::Bandwidth(Loop::Velocity), vec![6, 1]),
        (Part::Gains(Loop::Position), vec![7, 2]),
        (Part::FollowingError, vec![8]),
        (Part::PositionLimits, vec![9]),
        (Part::EncoderCounts, vec![10]),
        (Part::Friction, vec![11]),
        (Part::Drive, vec![12]),
        (Part::Arm, vec![13]),
        (Part::ComputedTorqueBandwidth, vec![14]),
        (Part::ObserverGain, vec![15]),
        (Part::Adaptation, vec![16]),
        (Part::PllBandwidth, vec![17]),
        (Part::Origin, vec![18]),
        (Part::Reference, vec![19]),
        (Part::Stack, vec![20]),
        (Part::CurrentSenseRange, vec![21]),
        (Part::Thermal, vec![22]),
        (Part::LinkEncoder, vec![23]),
    ];
    for (p, b) in parts {
        assert_eq!(bytes(&p), b, "{p:?}");
    }
}

/// The largest measurement a host can send fits its kind's payload limit: the sequence number
/// and the link encoders' words at their widest varints (a negative link count is a u32 at or
/// above 2^28), a command.
#[test]
fn the_widest_measurement_frame_fits_its_payload_limit() {
    use servo_link::frame::{Kind, MAX_FRAME, encode};
    use servo_link::message::MeasurementFrame;
    let m = MeasurementFrame {
        seq: u32::MAX,
        encoder: [u16::MAX; 2],
        link_encoder: [u32::MAX; 2],
        current: [f32::MAX; 2],
        bus_voltage: f32::MAX,
        control: Some(255),
    };
    let mut buf = [0u8; 64];
    let payload = postcard::to_slice(&m, &mut buf).unwrap().len();
    // 5 + 6 + 10 + 8 + 4 + 2
    assert_eq!(payload, 35);
    assert!(payload <= Kind::Measurement.max_len());
    let mut frame = [0u8; MAX_FRAME];
    assert!(encode(Kind::Measurement, &m, &mut frame).is_ok());
}

/// The largest command a drive can send fits its kind's payload limit: every option `Some`,
/// every counter and the sequence number at their widest varints (postcard: 5 bytes for a
/// u32 at or above 2^28).
#[test]
fn the_widest_command_frame_fits_its_payload_limit() {
    use servo_link::frame::{Kind, MAX_FRAME, Stats, encode};
    use servo_link::message::CommandFrame;
    let c = CommandFrame {
        seq: u32::MAX,
        duty: [-1.0; 2],
        mode: [255; 2],
        bridge: [255; 2],
        state: [255; 2],
        refused: [Some(255); 2],
        fault: [Some(255); 2],
        position: [f32::MAX; 2],
        velocity: [Some(f32::MAX); 2],
        friction: [f32::MAX; 2],
        winding_temperature: [Some(f32::MAX); 2],
        link: Stats {
            frames: u32::MAX,
            skipped: u32::MAX,
            bad_header: u32::MAX,
            bad_crc: u32::MAX,
        },
        late: u32::MAX,
        malformed: u32::MAX,
        motor_id: Some(255),
    };
    let mut buf = [0u8; 256];
    let payload = postcard::to_slice(&c, &mut buf).unwrap().len();
    // 5 + 8 + 2 + 2 + 2 + 4 + 4 + 8 + 10 + 8 + 10 + 20 + 5 + 5 + 2
    assert_eq!(payload, 95);
    assert!(payload <= Kind::Command.max_len());
    let mut frame = [0u8; MAX_FRAME];
    assert!(encode(Kind::Command, &c, &mut frame).is_ok());
}

/// The motor identification's wire codes: the phases by [`Phase::code`] (explicit), the
/// request's variants by position, and the widest request and reply within their kinds'
/// limits.
#[test]
fn motor_id_codes_and_sizes() {
    use firmware_core::motor::MotorParams;
    use firmware_core::motor_id::{ElectricalEstimate, MotorEstimate, MotorIdFault, Phase};
    use servo_link::frame::{Kind, MAX_FRAME, encode};
    use servo_link::message::{FieldRefused, MotorIdReply, MotorIdRequest, MotorIdStatus};
    let phases = [
        (Phase::Settle, 1),
        (Phase::Resistance, 2),
        (Phase::Motion, 3),
        (Phase::Done, 4),
        (Phase::Failed(MotorIdFault::NonFiniteInput), 16),
        (Phase::Failed(MotorIdFault::Electrical), 17),
        (Phase::Failed(MotorIdFault::BackEmf), 18),
        (Phase::Failed(MotorIdFault::Mechanical), 19),
        (Phase::Failed(MotorIdFault::Excursion), 20),
    ];
    for (p, c) in phases {
        assert_eq!((p.code(), Phase::from_code(c)), (c, Some(p)), "{p:?}");
    }
    assert_eq!(bytes(&MotorIdRequest::Report), [1]);
    assert_eq!(
        bytes(&MotorIdRequest::Start {
            joint: 1,
            nominal: None
        }),
        [0, 1, 0]
    );
    let mut buf = [0u8; MAX_FRAME];
    let start = MotorIdRequest::Start {
        joint: 255,
        nominal: Some(MotorParams::SPEC_DEFAULT),
    };
    let n = postcard::to_slice(&start, &mut buf).unwrap().len();
    assert_eq!(n, 3 + 28);
    assert!(n <= Kind::MotorId.max_len());
    let e = ElectricalEstimate {
        resistance: 1.0,
        inductance: 1.0,
        current_offset: 1.0,
        temperature: Some(1.0),
        reference_resistance: Some(1.0),
    };
    let status = MotorIdStatus {
        joint: 255,
        phase: 255,
        ticks: u32::MAX,
        estimate: Some(MotorEstimate {
            electrical: e,
            back_emf_constant: 1.0,
            torque_constant: 1.0,
            joint_inertia: 1.0,
            damping: 1.0,
            coulomb: 1.0,
        }),
    };
    let ok = MotorIdReply {
        result: Ok(Some(status)),
    };
    let n = postcard::to_slice(&ok, &mut buf).unwrap().len();
    // result, option, joint, phase, ticks 5, option, electrical 22, five f32
    assert_eq!(n, 1 + 1 + 1 + 1 + 5 + 1 + 22 + 20);
    let field = "a_field_name_of_forty_characters_at_most";
    let refused = MotorIdReply {
        result: Err(FieldRefused {
            kind: firmware_core::error::ErrorKind::OutOfRange,
            scope: Some("nominal"),
            field,
        }),
    };
    let m = postcard::to_slice(&refused, &mut buf).unwrap().len();
    assert_eq!(m, 1 + 1 + 1 + 1 + 7 + 1 + 40);
    for r in [ok, refused] {
        assert!(encode(Kind::MotorIdReply, &r, &mut buf).is_ok());
    }
}

/// A setup transfer's refusals and the setup reply's variants keep their codes.
#[test]
fn setup_transfer_codes_are_pinned() {
    use servo_link::message::{SetupError, SetupRefused};
    use servo_link::segment::TransferError;
    let all = [
        TransferError::NotOpen,
        TransferError::OutOfOrder,
        TransferError::Mismatch,
        TransferError::BadCount,
        TransferError::TooLong,
        TransferError::Digest,
        TransferError::Malformed,
    ];
    for (i, e) in all.into_iter().enumerate() {
        assert_eq!(bytes(&e), vec![i as u8], "{e:?}");
        assert_eq!(e as u8, i as u8, "{e:?}");
    }
    assert_eq!(
        bytes(&SetupRefused::Transfer(TransferError::Digest)),
        vec![1, 5]
    );
    let design = SetupRefused::Design(SetupError {
        joint: None,
        part: Part::Motor,
        kind: ErrorKind::NonFinite,
        scope: None,
        field: "",
    });
    assert_eq!(
        bytes(&design),
        vec![0, 0, 3, ErrorKind::NonFinite as u8, 0, 0]
    );
}
