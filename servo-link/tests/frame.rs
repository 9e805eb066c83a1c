//! The framing: what goes in comes out, corruption is detected, noise never panics the decoder
//! or makes it deliver a frame nobody sent.

use proptest::prelude::*;
use servo_link::frame::{Decoder, Kind, MAX_FRAME, SYNC, decode, encode};
use servo_link::message::{CommandFrame, MeasurementFrame};

fn measurement(seq: u32) -> MeasurementFrame {
    MeasurementFrame {
        seq,
        encoder: [seq as u16, (seq as u16).wrapping_mul(7)],
        link_encoder: [0; 2],
        current: [seq as f32 * 0.25, -1.5],
        bus_voltage: 48.0,
        control: None,
    }
}

fn frame_bytes(m: &MeasurementFrame) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = encode(Kind::Measurement, m, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn take(out: &mut Vec<MeasurementFrame>, frame: Option<(Kind, &[u8])>) -> bool {
    let Some((kind, payload)) = frame else {
        return false;
    };
    assert_eq!(kind, Kind::Measurement);
    out.push(decode::<MeasurementFrame>(payload).expect("a delivered frame decodes"));
    true
}

/// Every measurement the decoder delivers from `bytes`, then with the line idle.
fn delivered(d: &mut Decoder, bytes: &[u8]) -> Vec<MeasurementFrame> {
    let mut out = Vec::new();
    for &b in bytes {
        if take(&mut out, d.push(b)) {
            while take(&mut out, d.poll()) {}
        }
    }
    while take(&mut out, d.flush()) {}
    assert_eq!(d.buffered(), 0);
    out
}

#[test]
fn frames_back_to_back_and_between_sync_free_noise_all_arrive() {
    let mut bytes = Vec::new();
    let sent: Vec<_> = (1..=200).map(measurement).collect();
    for (k, m) in sent.iter().enumerate() {
        // noise without the sync byte in front of every other frame
        if k % 2 == 0 {
            bytes.extend(
                (0..k % 13)
                    .map(|i| (i as u8).wrapping_mul(31) | 1)
                    .filter(|&b| b != SYNC),
            );
        }
        bytes.extend(frame_bytes(m));
    }
    let mut d = Decoder::new();
    assert_eq!(delivered(&mut d, &bytes), sent);
    let st = d.stats();
    assert_eq!(st.frames, 200);
    assert_eq!((st.bad_header, st.bad_crc), (0, 0));
}

#[test]
fn every_single_bit_error_is_detected_and_the_next_frame_still_arrives() {
    let good = frame_bytes(&measurement(41));
    let next = frame_bytes(&measurement(42));
    for bit in 0..good.len() * 8 {
        let mut bad = good.clone();
        bad[bit / 8] ^= 1 << (bit % 8);
        let mut d = Decoder::new();
        let mut bytes = bad.clone();
        bytes.extend(&next);
        let got = delivered(&mut d, &bytes);
        assert_eq!(got, vec![measurement(42)], "bit {bit}");
        let st = d.stats();
        assert!(
            st.bad_header + st.bad_crc + st.skipped > 0,
            "bit {bit}: the corrupted frame was not counted"
        );
    }
}

#[test]
fn a_length_over_the_kind_limit_is_refused_at_the_header() {
    // a command-sized payload in a measurement frame
    let mut buf = [0u8; MAX_FRAME];
    assert!(encode(Kind::Measurement, &[u32::MAX; 12], &mut buf).is_err());
    let n = encode(Kind::Command, &CommandFrame::default(), &mut buf).unwrap();
    assert!(n <= MAX_FRAME);
    let mut d = Decoder::new();
    // forge a measurement header claiming 200 bytes
    let len = 200u16.to_le_bytes();
    let hcrc =
        crc::Crc::<u8>::new(&crc::CRC_8_SMBUS).checksum(&[Kind::Measurement as u8, len[0], len[1]]);
    for b in [SYNC, Kind::Measurement as u8, len[0], len[1], hcrc] {
        assert!(d.push(b).is_none());
    }
    assert_eq!(d.stats().bad_header, 1);
    // and the decoder is hunting again: a good frame right after arrives
    assert_eq!(
        delivered(&mut d, &frame_bytes(&measurement(3))),
        vec![measurement(3)]
    );
}

#[test]
fn a_payload_with_bytes_left_over_is_malformed() {
    let mut buf = [0u8; MAX_FRAME];
    let n = encode(Kind::Measurement, &(measurement(5), 7u8), &mut buf).unwrap();
    let mut d = Decoder::new();
    let mut payload = None;
    for &b in &buf[..n] {
        if let Some((_, p)) = d.push(b) {
            payload = Some(p.to_vec());
        }
    }
    assert!(decode::<MeasurementFrame>(&payload.unwrap()).is_err());
}

/// Random noise (sync bytes included) between frames: 1000 frames, fixed seed. A stray sync
/// whose five header bytes pass the CRC-8, kind and length checks (rare: 1/256 for the CRC,
/// 6/256 for the kind, and a length within the kind's limit) swallows what follows until its
/// CRC-32 refuses it; the rescan then finds the frames inside. None may be invented and all
/// must arrive.
#[test]
fn random_noise_loses_no_frame_and_invents_none() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut bytes = Vec::new();
    let sent: Vec<_> = (1..=1000).map(measurement).collect();
    for m in &sent {
        let noise = rnd() % 24;
        bytes.extend((0..noise).map(|_| rnd() as u8));
        bytes.extend(frame_bytes(m));
    }
    let mut d = Decoder::new();
    let got = delivered(&mut d, &bytes);
    assert!(got.iter().all(|m| sent.contains(m)));
    println!(
        "{} of 1000 frames arrived through random noise; {:?}",
        got.len(),
        d.stats()
    );
    assert_eq!(got, sent);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]
    #[test]
    fn no_input_panics_the_decoder(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let mut d = Decoder::new();
        let mut frames = 0u32;
        for &b in &bytes {
            if let Some((_, p)) = d.push(b) {
                frames += 1;
                // decoding arbitrary payloads must not panic either
                let _ = decode::<MeasurementFrame>(p);
                let _ = decode::<CommandFrame>(p);
            }
        }
        prop_assert_eq!(d.stats().frames, frames);
    }
}
