//! servo-link's frame decoder under corrupted and random byte streams.

use std::panic::{AssertUnwindSafe, catch_unwind};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use servo_link::frame::{Decoder, HEADER, Kind, MAX_FRAME, TRAILER, encode};
use servo_link::message::{CommandFrame, ControlFrame, MeasurementFrame};

use crate::Outcome;
use crate::values::f32_near;

/// One valid frame of a random kind with random content.
fn frame(rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = match rng.random_range(0..3) {
        0 => encode(
            Kind::Measurement,
            &MeasurementFrame {
                seq: rng.random(),
                encoder: [rng.random(), rng.random()],
                link_encoder: [rng.random(), rng.random()],
                current: [f32_near(rng, 20.0), f32_near(rng, 20.0)],
                bus_voltage: f32_near(rng, 48.0),
                control: rng.random_bool(0.1).then(|| rng.random()),
            },
            &mut buf,
        ),
        1 => encode(
            Kind::Command,
            &CommandFrame {
                seq: rng.random(),
                duty: [f32_near(rng, 1.0), f32_near(rng, 1.0)],
                position: [f32_near(rng, 3.0), f32_near(rng, 3.0)],
                late: rng.random(),
                ..CommandFrame::default()
            },
            &mut buf,
        ),
        _ => encode(
            Kind::Control,
            &ControlFrame {
                seq: rng.random(),
                control: rng.random_bool(0.5).then(|| rng.random()),
            },
            &mut buf,
        ),
    };
    buf.get(..n.unwrap_or(0)).unwrap_or(&[]).to_vec()
}

/// Streams of 50 valid frames, some corrupted; `frames` frames in all, a tenth of the streams
/// pure noise. A delivered payload that is not one of the stream's own is a false accept.
pub fn decoder(seed: u64, frames: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e57_0003);
    let mut violations = Vec::new();
    let mut done = 0;
    let mut delivered = 0u64;
    while done < frames {
        let sent: Vec<Vec<u8>> = (0..50).map(|_| frame(&mut rng)).collect();
        done += 50;
        let mut stream = Vec::new();
        if rng.random_bool(0.1) {
            stream.extend((0..2000).map(|_| rng.random::<u8>()));
        } else {
            for f in &sent {
                let mut f = f.clone();
                if rng.random_bool(0.3) && !f.is_empty() {
                    let at = rng.random_range(0..f.len());
                    match rng.random_range(0..4) {
                        0 => f[at] ^= 1 << rng.random_range(0..8),
                        1 => {
                            f.remove(at);
                        }
                        2 => f.insert(at, rng.random()),
                        _ => {
                            let end = (at + rng.random_range(1..8)).min(f.len());
                            for b in &mut f[at..end] {
                                *b = rng.random();
                            }
                        }
                    }
                }
                stream.extend(f);
            }
        }
        let payloads: Vec<&[u8]> = sent
            .iter()
            .map(|f| {
                f.get(HEADER..f.len().saturating_sub(TRAILER))
                    .unwrap_or(&[])
            })
            .collect();
        let r = catch_unwind(AssertUnwindSafe(|| {
            let mut d = Decoder::new();
            let mut bad = Vec::new();
            let mut got = 0u64;
            let mut check = |kind: Kind, p: &[u8]| {
                got += 1;
                if p.len() > kind.max_len() || !payloads.contains(&p) {
                    bad.push(format!("false accept: {kind:?} {p:02x?}"));
                }
            };
            for &b in &stream {
                if let Some((kind, p)) = d.push(b) {
                    check(kind, p);
                }
                // the frames a rescan found
                while let Some((kind, p)) = d.poll() {
                    check(kind, p);
                }
            }
            (bad, got)
        }));
        match r {
            Ok((bad, got)) => {
                violations.extend(bad);
                delivered += got;
            }
            Err(_) => violations.push(format!("panic on the stream {stream:02x?}")),
        }
        if violations.len() > 20 {
            break;
        }
    }
    if delivered == 0 {
        violations
            .push("no frame delivered at all: the fuzzer is not exercising the decoder".into());
    }
    Outcome {
        inputs: done,
        violations,
    }
}
