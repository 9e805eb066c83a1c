//! The segmented setup transfer: the widest setup a host can send (longer than a frame's
//! payload) crosses the link in chunks intact; a reordered, missing, duplicated, mismatched or
//! corrupted chunk refuses the transfer and a clean transfer after it succeeds; arbitrary chunk
//! sequences never panic the reassembler nor make it deliver bytes without their digest.

use firmware_core::design::{ArmDesign, Compensation, IdealGains, LinkEncoderDesign, LoopGains};
use firmware_core::filter::FilterConfig;
use firmware_core::friction::adaptation::LevelAdaptationConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::thermal::ThermalConfig;
use firmware_core::trajectory::ReferenceConfig;
use firmware_core::trajectory::points::{MAX_POINTS, PointSpace, PointsConfig, Waypoint};
use firmware_core::trajectory::scurve::Limits;
use proptest::prelude::*;
use servo_link::frame::{Decoder, Kind, MAX_FRAME, MAX_PAYLOAD, decode, digest, encode};
use servo_link::message::Setup;
use servo_link::segment::{
    CHUNK_OVERHEAD, MAX_CHUNKS, MAX_SETUP, SETUP_CHUNK, SetupAssembly, SetupChunk, SetupChunks,
    TransferError,
};

/// The widest setup: a points list of [`MAX_POINTS`] targets, every joint option `Some`
/// (gains, friction model, thermal model, both filter chains full of notches, the disturbance
/// observer, a link encoder), LuGre compensation with adaptation, every varint at its longest.
fn widest() -> Setup {
    let mut design = ArmDesign::spec_default();
    let gains = Some(IdealGains {
        kp: f32::MAX,
        ti: Some(f32::MAX),
        td: f32::MAX,
        setpoint_weight: Some(f32::MAX),
    });
    let notch = Some(FilterConfig::Notch {
        frequency: 100.0,
        width: 50.0,
        depth: 20.0,
    });
    for j in &mut design.joints {
        j.gains = LoopGains {
            current: gains,
            velocity: gains,
            position: gains,
        };
        j.friction = Some(LugreParams::PAPER_JOINT);
        j.thermal = Some(ThermalConfig {
            thermal_resistance: 1.0,
            heat_capacity: 1.0,
            ambient: 1.0,
            reference_temperature: 1.0,
            alpha: 1.0,
            warning: 1.0,
            maximum: 1.0,
            derated_fraction: 1.0,
        });
        j.filters = [notch; 2];
        j.current_filters = [notch; 2];
        j.disturbance_observer = Some(1.0);
        j.encoder_counts = u32::MAX;
        j.link_encoder = Some(LinkEncoderDesign {
            counts_per_rev: u32::MAX,
            closes_position_loop: true,
        });
    }
    design.compensation = Compensation::Lugre {
        observer_gain: 1.0,
        adaptation: Some(LevelAdaptationConfig {
            gain: 1.0,
            lambda: 1.0,
            max: 1.0,
            initial: 1.0,
        }),
    };
    let limits = Limits {
        velocity: 1.0,
        acceleration: 1.0,
        jerk: 1.0,
    };
    design.reference = ReferenceConfig::Points(PointsConfig {
        start: [0.0; 2],
        space: PointSpace::Joint {
            limits: [limits; 2],
            synchronised: true,
        },
        points: [Waypoint {
            time: 0.0,
            target: [0.0; 2],
        }; MAX_POINTS],
        count: usize::MAX,
    });
    Setup {
        design,
        uptime: u64::MAX,
    }
}

/// Each chunk as a [`Kind::Setup`] frame, through the streaming decoder into the reassembler:
/// what the drive received (`None` while open).
fn over_the_wire(
    chunks: &[SetupChunk<'_>],
    drive: &mut SetupAssembly,
) -> Vec<Result<Option<Setup>, TransferError>> {
    let mut d = Decoder::new();
    let mut got = Vec::new();
    for c in chunks {
        let mut buf = [0u8; MAX_FRAME];
        let n = encode(Kind::Setup, c, &mut buf).expect("a chunk fits one frame");
        assert!(n <= MAX_FRAME);
        for &b in &buf[..n] {
            if let Some((k, p)) = d.push(b) {
                assert_eq!(k, Kind::Setup);
                got.push(drive.receive(p));
            }
        }
    }
    got
}

#[test]
fn the_widest_setup_crosses_the_link_in_two_chunks() {
    let setup = widest();
    let chunks = SetupChunks::new(&setup).unwrap();
    let len = chunks.bytes().len();
    println!("widest setup: {len} bytes, {} chunks", chunks.count());
    // more than one frame's payload (the reason for the transfer), well inside MAX_SETUP
    assert_eq!(len, 742);
    assert!(len > MAX_PAYLOAD && len <= MAX_SETUP);
    assert_eq!(chunks.count(), 2);
    assert_eq!(chunks.digest(), digest(chunks.bytes()));
    let all: Vec<_> = chunks.iter().collect();
    assert_eq!(all.len(), 2);
    assert_eq!(all[0].bytes.len(), SETUP_CHUNK);
    assert_eq!(all[1].bytes.len(), len - SETUP_CHUNK);
    // the whole setup does not go in one frame
    let mut buf = [0u8; MAX_FRAME];
    assert!(encode(Kind::Setup, &setup, &mut buf).is_err());
    let mut drive = SetupAssembly::new();
    let got = over_the_wire(&all, &mut drive);
    assert_eq!(got, vec![Ok(None), Ok(Some(setup))]);
    assert_eq!((drive.completed(), drive.refused()), (1, 0));
}

#[test]
fn a_full_chunk_stays_within_the_payload_limit() {
    let bytes = [0xFFu8; SETUP_CHUNK];
    let c = SetupChunk {
        index: u8::MAX,
        count: u8::MAX,
        digest: u32::MAX,
        bytes: &bytes,
    };
    let mut buf = [0u8; MAX_PAYLOAD];
    let n = postcard::to_slice(&c, &mut buf).unwrap().len();
    assert_eq!(n, SETUP_CHUNK + CHUNK_OVERHEAD);
    assert_eq!(n, 509);
    assert!(n <= MAX_PAYLOAD);
    assert_eq!(MAX_CHUNKS, 5);
}

#[test]
fn the_default_setup_is_one_chunk() {
    let setup = Setup {
        design: ArmDesign::spec_default(),
        uptime: 0,
    };
    let chunks = SetupChunks::new(&setup).unwrap();
    assert_eq!(chunks.count(), 1);
    assert!(chunks.bytes().len() < SETUP_CHUNK);
    let all: Vec<_> = chunks.iter().collect();
    let mut drive = SetupAssembly::new();
    assert_eq!(over_the_wire(&all, &mut drive), vec![Ok(Some(setup))]);
}

/// 1800 bytes: four chunks (500, 500, 500, 300).
fn long_bytes() -> SetupChunks {
    let bytes: Vec<u8> = (0..1800u32).map(|i| (i * 31 % 251) as u8).collect();
    SetupChunks::from_bytes(&bytes).unwrap()
}

/// What the reassembler answered to each chunk, its complete bytes owned.
type Answers = Vec<Result<Option<Vec<u8>>, TransferError>>;

fn push_all(drive: &mut SetupAssembly, chunks: &[SetupChunk<'_>]) -> Answers {
    chunks
        .iter()
        .map(|c| drive.push(c).map(|b| b.map(<[u8]>::to_vec)))
        .collect()
}

#[test]
fn a_bad_chunk_refuses_the_transfer_and_a_clean_one_after_it_succeeds() {
    let chunks = long_bytes();
    assert_eq!(chunks.count(), 4);
    let all: Vec<_> = chunks.iter().collect();
    let whole = chunks.bytes().to_vec();
    let [c0, c1, c2, c3] = [all[0], all[1], all[2], all[3]];
    let mut corrupted = c2;
    let mut flipped = c2.bytes.to_vec();
    flipped[17] ^= 0x04;
    corrupted.bytes = &flipped;
    let other_digest = SetupChunk {
        digest: c1.digest ^ 1,
        ..c1
    };
    let other_count = SetupChunk { count: 5, ..c1 };
    let past_count = SetupChunk {
        index: 4,
        count: 4,
        ..c3
    };
    use TransferError::*;
    let cases: Vec<(&str, Vec<SetupChunk>, Answers)> = vec![
        // the rest of a refused transfer finds nothing open
        (
            "reordered",
            vec![c0, c2, c1, c3],
            vec![Ok(None), Err(OutOfOrder), Err(NotOpen), Err(NotOpen)],
        ),
        (
            "missing",
            vec![c0, c1, c3],
            vec![Ok(None), Ok(None), Err(OutOfOrder)],
        ),
        (
            "duplicated",
            vec![c0, c1, c1, c2, c3],
            vec![
                Ok(None),
                Ok(None),
                Err(OutOfOrder),
                Err(NotOpen),
                Err(NotOpen),
            ],
        ),
        (
            "corrupted bytes",
            vec![c0, c1, corrupted, c3],
            vec![Ok(None), Ok(None), Ok(None), Err(Digest)],
        ),
        ("first lost", vec![c1, c2], vec![Err(NotOpen), Err(NotOpen)]),
        (
            "digest mismatch",
            vec![c0, other_digest],
            vec![Ok(None), Err(Mismatch)],
        ),
        (
            "count mismatch",
            vec![c0, other_count],
            vec![Ok(None), Err(Mismatch)],
        ),
        (
            "index past the count",
            vec![c0, past_count],
            vec![Ok(None), Err(BadCount)],
        ),
        (
            "no chunks",
            vec![SetupChunk { count: 0, ..c0 }],
            vec![Err(BadCount)],
        ),
        (
            "too many chunks",
            vec![SetupChunk { count: 6, ..c0 }],
            vec![Err(TooLong)],
        ),
    ];
    let mut drive = SetupAssembly::new();
    let mut refused = 0;
    let mut completed = 0;
    for (name, seq, want) in cases {
        let got = push_all(&mut drive, &seq);
        assert_eq!(got, want, "{name}");
        refused += want.iter().filter(|r| r.is_err()).count() as u32;
        assert_eq!(drive.refused(), refused, "{name}");
        assert!(!drive.is_open(), "{name}");
        // a clean transfer after it
        let got = push_all(&mut drive, &all);
        assert_eq!(
            got,
            vec![Ok(None), Ok(None), Ok(None), Ok(Some(whole.clone()))],
            "{name}: clean transfer after"
        );
        completed += 1;
        assert_eq!(drive.completed(), completed);
    }
    // chunk 0 again restarts: the transfer sent from the start over an open one succeeds
    let got = push_all(&mut drive, &[c0, c1, c0, c1, c2, c3]);
    assert_eq!(got.last(), Some(&Ok(Some(whole.clone()))));
    assert_eq!(drive.refused(), refused);
}

#[test]
fn more_than_max_setup_bytes_are_refused_on_both_sides() {
    assert!(SetupChunks::from_bytes(&[0u8; MAX_SETUP + 1]).is_err());
    let full = SetupChunks::from_bytes(&[7u8; MAX_SETUP]).unwrap();
    assert_eq!(full.count() as usize, MAX_CHUNKS);
    let all: Vec<_> = full.iter().collect();
    let mut drive = SetupAssembly::new();
    assert_eq!(
        push_all(&mut drive, &all).last(),
        Some(&Ok(Some(vec![7u8; MAX_SETUP])))
    );
    // a sender that packs more bytes into its chunks than MAX_SETUP holds
    let big = [1u8; 600];
    let over: Vec<_> = (0..4)
        .map(|index| SetupChunk {
            index,
            count: 4,
            digest: 0,
            bytes: &big,
        })
        .collect();
    assert_eq!(
        push_all(&mut drive, &over),
        vec![Ok(None), Ok(None), Ok(None), Err(TransferError::TooLong)]
    );
    assert_eq!(drive.refused(), 1);
}

#[test]
fn a_frame_that_is_no_chunk_or_bytes_that_are_no_setup_are_malformed() {
    let mut drive = SetupAssembly::new();
    assert_eq!(drive.receive(&[0xFF; 3]), Err(TransferError::Malformed));
    let junk = SetupChunks::from_bytes(&[0xFF; 40]).unwrap();
    let mut buf = [0u8; MAX_PAYLOAD];
    let p = postcard::to_slice(&junk.chunk(0).unwrap(), &mut buf).unwrap();
    assert_eq!(drive.receive(p), Err(TransferError::Malformed));
    assert_eq!((drive.refused(), drive.completed()), (2, 1));
    // a setup sent whole (the old single-frame form) is not a chunk
    let setup = Setup {
        design: ArmDesign::spec_default(),
        uptime: 3,
    };
    let p = postcard::to_slice(&setup, &mut buf).unwrap();
    assert!(decode::<SetupChunk>(p).is_err());
    assert_eq!(drive.receive(p), Err(TransferError::Malformed));
}

/// One step of an arbitrary chunk sequence.
#[derive(Debug, Clone)]
enum Op {
    /// An arbitrary chunk: indices and counts around the valid range (or any), the real
    /// transfer's digest or an arbitrary one, up to 600 bytes.
    Any(u8, u8, Option<u32>, Vec<u8>),
    /// Chunk `i` of the real four-chunk transfer.
    Clean(u8),
    /// The whole real transfer, in order.
    Whole,
}

fn any_op() -> impl Strategy<Value = Op> {
    prop_oneof![
        3 => (
            0u8..8,
            prop_oneof![0u8..8, any::<u8>()],
            proptest::option::of(any::<u32>()),
            proptest::collection::vec(any::<u8>(), 0..600),
        )
            .prop_map(|(i, c, d, b)| Op::Any(i, c, d, b)),
        2 => (0u8..4).prop_map(Op::Clean),
        1 => Just(Op::Whole),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    #[test]
    fn arbitrary_chunks_never_panic_nor_yield_bytes_without_their_digest(
        ops in proptest::collection::vec(any_op(), 0..40),
    ) {
        let real = long_bytes();
        let mut drive = SetupAssembly::new();
        // the digest the open transfer's chunk 0 announced
        let mut announced = None;
        for op in ops {
            let owned;
            let chunk = match op {
                Op::Whole => {
                    let mut last = Ok(None);
                    for c in real.iter() {
                        last = drive.push(&c).map(|b| b.map(<[u8]>::to_vec));
                    }
                    prop_assert_eq!(last, Ok(Some(real.bytes().to_vec())));
                    announced = None;
                    continue;
                }
                Op::Clean(i) => real.chunk(i).unwrap(),
                Op::Any(index, count, d, bytes) => {
                    owned = bytes;
                    SetupChunk { index, count, digest: d.unwrap_or(real.digest()), bytes: &owned }
                }
            };
            if chunk.index == 0 {
                announced = Some(chunk.digest);
            }
            match drive.push(&chunk) {
                Ok(Some(bytes)) => {
                    prop_assert!(bytes.len() <= MAX_SETUP);
                    prop_assert_eq!(Some(digest(bytes)), announced);
                    prop_assert_eq!(digest(bytes), chunk.digest);
                    prop_assert!(!drive.is_open());
                }
                Ok(None) => prop_assert!(drive.is_open()),
                Err(_) => prop_assert!(!drive.is_open()),
            }
            prop_assert!(drive.received() <= MAX_SETUP);
        }
    }

    #[test]
    fn arbitrary_payloads_never_panic_the_receiver(
        payloads in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..MAX_PAYLOAD), 0..12),
    ) {
        let mut drive = SetupAssembly::new();
        for p in payloads {
            let r = drive.receive(&p);
            prop_assert!(r.is_ok() || !drive.is_open());
        }
    }
}
