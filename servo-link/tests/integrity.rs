//! Link integrity (issue #15): a corrupted frame behind an intact header is not accepted (the
//! CRC-32C trailer: every error of up to 5 bits and every burst of up to 32 bits detected, about
//! 2^-32 of other patterns accepted), and one corruption of a stream of valid frames costs at
//! most the damaged frame (a refused frame's bytes are rescanned for the next `SYNC`).
//!
//! The corruption count runs 200 000 corrupted frames by default; for the 1e7:
//! `SERVO_LINK_CORRUPTIONS=10000000 cargo test --release -p servo-link --test integrity --
//! --nocapture`.

use std::collections::VecDeque;

use crc::{Algorithm, Crc};
use proptest::prelude::*;
use serde::Serialize;
use servo_link::frame::{Decoder, HEADER, Kind, MAX_FRAME, SYNC, Stats, TRAILER, decode, encode};
use servo_link::message::{CommandFrame, ControlFrame, MeasurementFrame};

/// SplitMix64: seeded, fast enough for 1e7 frames.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    /// Uniform in `[lo, hi)`.
    fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }

    fn byte(&mut self) -> u8 {
        self.next() as u8
    }
}

/// A measurement as the host sends it: encoder counters anywhere, currents within ±20 A, the
/// bus near 48 V.
fn measurement(rng: &mut Rng, seq: u32) -> MeasurementFrame {
    MeasurementFrame {
        seq,
        encoder: [rng.next() as u16, rng.next() as u16],
        current: [rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0)],
        bus_voltage: rng.uniform(44.0, 52.0),
        ..MeasurementFrame::default()
    }
}

/// A command as the drive answers: duties, modes and states in their ranges, angles, speeds,
/// friction, growing counters, now and then a fault or a refusal (fields added later default).
#[allow(clippy::needless_update)]
fn command(rng: &mut Rng, seq: u32) -> CommandFrame {
    let mut pair = |lo: f32, hi: f32| [rng.uniform(lo, hi), rng.uniform(lo, hi)];
    let duty = pair(-0.95, 0.95);
    let position = pair(-3.0, 3.0);
    let velocity = pair(-6.0, 6.0);
    let friction = pair(-0.5, 0.5);
    let rare = |rng: &mut Rng, code: u8| (rng.below(20) == 0).then_some(code);
    CommandFrame {
        seq,
        duty,
        mode: [rng.below(4) as u8, rng.below(4) as u8],
        bridge: [rng.below(3) as u8, rng.below(3) as u8],
        state: [rng.below(8) as u8, rng.below(8) as u8],
        refused: [rare(rng, 0), rare(rng, 7)],
        fault: [rare(rng, 11), rare(rng, 3)],
        position,
        velocity: velocity.map(Some),
        friction,
        link: Stats {
            frames: seq,
            skipped: rng.below(300) as u32,
            bad_header: rng.below(20) as u32,
            bad_crc: rng.below(20) as u32,
        },
        late: rng.below(5) as u32,
        malformed: rng.below(5) as u32,
        ..CommandFrame::default()
    }
}

fn control(seq: u32, control: Option<u8>) -> ControlFrame {
    ControlFrame { seq, control }
}

fn frame<T: Serialize>(kind: Kind, msg: &T) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    let n = encode(kind, msg, &mut buf).expect("fits its kind");
    buf[..n].to_vec()
}

/// A realistic measurement or command frame.
fn link_frame(rng: &mut Rng, seq: u32) -> Vec<u8> {
    if rng.below(2) == 0 {
        frame(Kind::Measurement, &measurement(rng, seq))
    } else {
        frame(Kind::Command, &command(rng, seq))
    }
}

/// A frame of any kind: a measurement, a command, a setup-sized frame of random bytes (sync
/// bytes among them), a stop or a control frame.
fn any_frame(rng: &mut Rng, seq: u32) -> Vec<u8> {
    match rng.below(5) {
        0 => frame(Kind::Measurement, &measurement(rng, seq)),
        1 => frame(Kind::Command, &command(rng, seq)),
        2 => {
            let bytes: Vec<u8> = (0..100 + rng.below(280)).map(|_| rng.byte()).collect();
            frame(Kind::Setup, &bytes.as_slice())
        }
        3 => frame(Kind::Stop, &()),
        _ => frame(Kind::Control, &control(seq, Some(rng.below(6) as u8))),
    }
}

/// The `(kind, payload)` a valid frame delivers.
fn key(frame: &[u8]) -> (u8, Vec<u8>) {
    (frame[1], frame[HEADER..frame.len() - TRAILER].to_vec())
}

/// Push `bytes`, taking every frame as soon as it is complete; then, if `idle`, flush.
fn feed(d: &mut Decoder, bytes: &[u8], idle: bool, out: &mut impl FnMut(Kind, &[u8])) {
    for &b in bytes {
        if let Some((k, p)) = d.push(b) {
            out(k, p);
            while let Some((k, p)) = d.poll() {
                out(k, p);
            }
        }
    }
    if idle {
        while let Some((k, p)) = d.flush() {
            out(k, p);
        }
    }
}

/// Every frame delivered from `bytes` with the line idle after them.
fn delivered(bytes: &[u8]) -> Vec<(u8, Vec<u8>)> {
    let mut d = Decoder::new();
    let mut got = Vec::new();
    feed(&mut d, bytes, true, &mut |k, p| {
        got.push((k as u8, p.to_vec()))
    });
    assert_eq!(d.buffered(), 0);
    got
}

// ---------------------------------------------------------------------------------------------
// The CRC's guarantees, from its syndromes

/// CRC-32C without its init and xorout: the linear part, `crc(m ⊕ e) = crc(m) ⊕ lin(e)` for
/// messages of equal length.
const CRC32C_LINEAR: Algorithm<u32> = Algorithm {
    width: 32,
    poly: 0x1edc_6f41,
    init: 0,
    refin: true,
    refout: true,
    xorout: 0,
    check: 0,
    residue: 0,
};
/// The IEEE 802.3 polynomial's linear part, for comparison.
const ISO_HDLC_LINEAR: Algorithm<u32> = Algorithm {
    poly: 0x04c1_1db7,
    ..CRC32C_LINEAR
};

/// What flipping each bit of a frame's covered bytes (`covered` of them) and of its trailer does
/// to the check: an error pattern goes undetected exactly when its bits' syndromes XOR to zero.
fn syndromes(alg: &'static Algorithm<u32>, covered: usize) -> Vec<u32> {
    let crc = Crc::<u32>::new(alg);
    let mut msg = vec![0u8; covered];
    let mut s = Vec::with_capacity(covered * 8 + 32);
    for i in 0..covered * 8 {
        msg[i / 8] = 1 << (i % 8);
        s.push(crc.checksum(&msg));
        msg[i / 8] = 0;
    }
    // the trailer is the CRC little-endian: byte t's bit q is the CRC's bit 8 t + q
    s.extend((0..32).map(|j| 1u32 << j));
    s
}

/// Open-addressing set of non-zero u32s (the syndromes are uniform enough to index directly).
struct Set {
    slots: Vec<u32>,
    shift: u32,
}

impl Set {
    fn new(keys: &[u32]) -> Self {
        let bits = (keys.len() * 2).next_power_of_two().trailing_zeros().max(4);
        let mut set = Self {
            slots: vec![0; 1 << bits],
            shift: 32 - bits,
        };
        for &k in keys {
            let mut i = set.slot(k);
            while set.slots[i] != 0 {
                i = (i + 1) & (set.slots.len() - 1);
            }
            set.slots[i] = k;
        }
        set
    }

    fn slot(&self, k: u32) -> usize {
        (k.wrapping_mul(0x9e37_79b1) >> self.shift) as usize
    }

    fn contains(&self, k: u32) -> bool {
        let mut i = self.slot(k);
        loop {
            match self.slots[i] {
                0 => return false,
                x if x == k => return true,
                _ => i = (i + 1) & (self.slots.len() - 1),
            }
        }
    }
}

/// The smallest weight of an undetected error pattern, if at most `max_weight` (≤ 5).
fn undetected_weight(s: &[u32], max_weight: usize) -> Option<usize> {
    if s.contains(&0) {
        return Some(1);
    }
    let mut sorted = s.to_vec();
    sorted.sort_unstable();
    if sorted.windows(2).any(|w| w[0] == w[1]) {
        return Some(2);
    }
    if max_weight < 3 {
        return None;
    }
    let mut pairs = Vec::with_capacity(s.len() * (s.len() - 1) / 2);
    for (i, &a) in s.iter().enumerate() {
        pairs.extend(s[i + 1..].iter().map(|&b| a ^ b));
    }
    // a ⊕ b = c for distinct a, b, c (c = a or b would need a zero syndrome)
    if pairs.iter().any(|p| sorted.binary_search(p).is_ok()) {
        return Some(3);
    }
    if max_weight < 4 {
        return None;
    }
    // two pairs with equal XOR share no bit (else two syndromes would be equal)
    pairs.sort_unstable();
    if pairs.windows(2).any(|w| w[0] == w[1]) {
        return Some(4);
    }
    if max_weight < 5 {
        return None;
    }
    let set = Set::new(&pairs);
    // a triple's XOR equal to a pair's: overlapping bits would mean a weight-3 pattern
    for i in 0..s.len() {
        for j in i + 1..s.len() {
            let ij = s[i] ^ s[j];
            if s[j + 1..].iter().any(|&c| set.contains(ij ^ c)) {
                return Some(5);
            }
        }
    }
    None
}

#[test]
fn the_crc_is_affine_so_detection_depends_on_the_error_pattern_alone() {
    let full = Crc::<u32>::new(&crc::CRC_32_ISCSI);
    let lin = Crc::<u32>::new(&CRC32C_LINEAR);
    let mut rng = Rng(5);
    for _ in 0..200 {
        let n = 1 + rng.below(388);
        let m: Vec<u8> = (0..n).map(|_| rng.byte()).collect();
        let e: Vec<u8> = (0..n).map(|_| rng.byte()).collect();
        let me: Vec<u8> = m.iter().zip(&e).map(|(a, b)| a ^ b).collect();
        assert_eq!(full.checksum(&me), full.checksum(&m) ^ lin.checksum(&e));
    }
}

/// Hamming distance 6 at the longest measurement and command frames (every error of up to 5
/// bits in the covered bytes and the trailer detected), where the IEEE polynomial has an
/// undetected 5-bit pattern at the command frame's length; at least 5 at the longest frame
/// (3104 covered bits; Koopman's tables give CRC-32C distance 6 up to 5243 bits, which this
/// test does not reach for cost).
#[test]
fn crc32c_detects_every_error_of_up_to_five_bits_in_link_frames() {
    for kind in [Kind::Measurement, Kind::Command] {
        let covered = HEADER - 1 + kind.max_len();
        let c = undetected_weight(&syndromes(&CRC32C_LINEAR, covered), 5);
        let iso = undetected_weight(&syndromes(&ISO_HDLC_LINEAR, covered), 5);
        println!(
            "{kind:?} ({} covered bits): smallest undetected weight <= 5: CRC-32C {c:?}, \
             CRC-32/ISO-HDLC {iso:?}",
            covered * 8
        );
        assert_eq!(c, None, "{kind:?}");
        if kind == Kind::Command {
            assert_eq!(iso, Some(5));
        }
    }
    let longest = MAX_FRAME - 1 - TRAILER;
    let c = undetected_weight(&syndromes(&CRC32C_LINEAR, longest), 4);
    println!("longest ({} covered bits): CRC-32C {c:?}", longest * 8);
    assert_eq!(c, None);
}

// ---------------------------------------------------------------------------------------------
// Corrupted payloads behind intact headers

const MODELS: [&str; 4] = [
    "one bit flipped",
    "2-8 bits flipped",
    "a byte burst",
    "payload and CRC replaced",
];

/// Corrupt `r` (a frame's payload and trailer) by `model`; always changes at least one bit.
fn corrupt(rng: &mut Rng, model: usize, r: &mut [u8]) {
    let bits = r.len() * 8;
    match model {
        0 => {
            let b = rng.below(bits);
            r[b / 8] ^= 1 << (b % 8);
        }
        1 => {
            let k = 2 + rng.below(7);
            let mut at = [usize::MAX; 8];
            for i in 0..k {
                let mut b = rng.below(bits);
                while at[..i].contains(&b) {
                    b = rng.below(bits);
                }
                at[i] = b;
                r[b / 8] ^= 1 << (b % 8);
            }
        }
        2 => {
            let len = 1 + rng.below(r.len());
            let from = rng.below(r.len() - len + 1);
            for (i, x) in r[from..from + len].iter_mut().enumerate() {
                // the burst's first byte always changes
                *x ^= if i == 0 {
                    1 + rng.below(255) as u8
                } else {
                    rng.byte()
                };
            }
        }
        _ => {
            let was = r.to_vec();
            while r == was.as_slice() {
                r.iter_mut().for_each(|x| *x = rng.byte());
            }
        }
    }
}

/// What the corruption run saw.
#[derive(Debug, Default)]
struct Tally {
    trials: [u64; 4],
    false_accepts: [u64; 4],
    /// Sentinel frames (the good frame after each corrupted one) never delivered.
    lost: u64,
    /// The same corruptions against the CRC-16 trailer this link had before (CRC-16/IBM-3740
    /// over the same bytes, the trailer's first two bytes as its CRC): corruptions that change
    /// that frame, and those it would have accepted. Shows that the run detects a 2^-16 check.
    crc16: [[u64; 2]; 4],
    /// Trials after which a sentinel was still waiting (a stray header in the refused bytes
    /// held it until later bytes completed that header's length).
    late: u64,
}

/// One corrupted frame, then a good one, repeated: the decoder must refuse every corrupted one
/// and deliver every good one, in order. The corrupted frames come from a pool of 4096 realistic
/// measurement and command frames (the CRC's verdict depends only on the error pattern, which
/// is fresh for every trial; the pool varies what the rescan walks over).
#[test]
fn corrupted_frames_behind_an_intact_header_are_never_accepted() {
    let n: u64 = std::env::var("SERVO_LINK_CORRUPTIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000);
    let mut rng = Rng(0x15_2026_0002);
    let pool: Vec<Vec<u8>> = (0..4096).map(|k| link_frame(&mut rng, k)).collect();
    let sentinels: Vec<Vec<u8>> = (0..64)
        .map(|k| link_frame(&mut rng, 1_000_000 + k))
        .collect();
    let keys: Vec<_> = sentinels.iter().map(|f| key(f)).collect();
    let mut d = Decoder::new();
    let mut t = Tally::default();
    let mut expect: VecDeque<usize> = VecDeque::new();
    let mut model = 0;
    let mut bad = Vec::with_capacity(MAX_FRAME);
    let check = |t: &mut Tally, expect: &mut VecDeque<usize>, model: usize, k: Kind, p: &[u8]| {
        let is = |s: &usize| keys[*s].0 == k as u8 && keys[*s].1 == p;
        match expect.iter().position(is) {
            Some(i) => {
                t.lost += i as u64;
                expect.drain(..=i);
            }
            None => t.false_accepts[model] += 1,
        }
    };
    let crc16 = Crc::<u16>::new(&crc::CRC_16_IBM_3740);
    let started = std::time::Instant::now();
    for trial in 0..n {
        model = (trial % 4) as usize;
        let orig = &pool[rng.below(pool.len())];
        bad.clear();
        bad.extend_from_slice(orig);
        corrupt(&mut rng, model, &mut bad[HEADER..]);
        assert_ne!(&bad, orig);
        t.trials[model] += 1;
        let end = bad.len() - TRAILER;
        if bad[..end + 2] != orig[..end + 2] {
            // the old frame's trailer: its CRC-16, with the corruption of these two bytes
            let e = u16::from_le_bytes([bad[end] ^ orig[end], bad[end + 1] ^ orig[end + 1]]);
            let sent = crc16.checksum(&orig[1..end]) ^ e;
            t.crc16[model][0] += 1;
            t.crc16[model][1] += u64::from(crc16.checksum(&bad[1..end]) == sent);
        }
        feed(&mut d, &bad, false, &mut |k, p| {
            check(&mut t, &mut expect, model, k, p)
        });
        let s = (trial % 64) as usize;
        expect.push_back(s);
        feed(&mut d, &sentinels[s], false, &mut |k, p| {
            check(&mut t, &mut expect, model, k, p)
        });
        if !expect.is_empty() {
            t.late += 1;
        }
    }
    feed(&mut d, &[], true, &mut |k, p| {
        check(&mut t, &mut expect, model, k, p)
    });
    t.lost += expect.len() as u64;
    let total: u64 = t.false_accepts.iter().sum();
    println!(
        "{n} corrupted frames (header intact) in {:.1} s: {total} accepted",
        started.elapsed().as_secs_f64()
    );
    for (m, name) in MODELS.iter().enumerate() {
        println!(
            "  {name:>24}: {} frames, {} accepted (the old CRC-16 trailer: {} of {})",
            t.trials[m], t.false_accepts[m], t.crc16[m][1], t.crc16[m][0]
        );
    }
    println!(
        "  good frames after them: {} lost, {} still held at the end of their trial (a stray \
         header in the refused bytes); decoder {:?}",
        t.lost,
        t.late,
        d.stats()
    );
    assert_eq!(total, 0, "false accepts: {:?}", t.false_accepts);
    assert_eq!(t.lost, 0);
    assert_eq!(u64::from(d.stats().frames), n);
    assert!(u64::from(d.stats().bad_crc) >= n);
}

// ---------------------------------------------------------------------------------------------
// One damaged frame in a stream

/// A stream of every kind, long and short, with sync bytes inside the setup's payload.
fn stream(rng: &mut Rng) -> Vec<Vec<u8>> {
    let setup: Vec<u8> = (0..300).map(|_| rng.byte()).collect();
    vec![
        frame(Kind::Measurement, &measurement(rng, 1)),
        frame(Kind::Command, &command(rng, 1)),
        frame(Kind::Setup, &setup.as_slice()),
        frame(Kind::Measurement, &measurement(rng, 2)),
        frame(Kind::Stop, &()),
        frame(Kind::Control, &control(3, Some(2))),
        frame(Kind::Measurement, &measurement(rng, 3)),
        frame(Kind::Command, &command(rng, 3)),
    ]
}

/// Whether `damaged` still holds `f` whole (a byte inserted before or after it, or a sync
/// inserted right after its sync).
fn intact(f: &[u8], damaged: &[u8]) -> bool {
    damaged.windows(f.len()).any(|w| w == f)
}

/// The stream with frame `i` replaced by `damaged`, and the frames that must arrive from it, in
/// order: every other frame, and frame `i` too if `damaged` still holds it whole.
fn damaged_stream(frames: &[Vec<u8>], i: usize, damaged: &[u8]) -> (Vec<u8>, Vec<(u8, Vec<u8>)>) {
    let mut bytes = Vec::new();
    for (j, f) in frames.iter().enumerate() {
        bytes.extend_from_slice(if j == i { damaged } else { f });
    }
    let kept = intact(&frames[i], damaged);
    let want = frames
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != i || kept)
        .map(|(_, f)| key(f))
        .collect();
    (bytes, want)
}

/// The stream with frame `i` replaced by `damaged`: every other frame must arrive, in order,
/// and nothing else; frame `i` too if `damaged` still holds it whole. Returns frames lost.
fn assert_only_the_damaged_frame_is_lost(
    frames: &[Vec<u8>],
    i: usize,
    damaged: &[u8],
    what: &str,
) -> usize {
    let (bytes, want) = damaged_stream(frames, i, damaged);
    assert_eq!(delivered(&bytes), want, "frame {i}: {what}");
    frames.len() - want.len()
}

/// A dropped byte, an inserted byte (several values, sync and kind codes among them), a
/// truncation and a flipped bit at every position of every frame of the stream: only that frame
/// is lost. (A byte inserted before the frame's sync, or a sync right after it, leaves the
/// frame whole: nothing is lost.)
#[test]
fn one_dropped_inserted_truncated_or_flipped_byte_costs_only_its_frame() {
    let mut rng = Rng(0x15_0002);
    let frames = stream(&mut rng);
    let mut values = vec![0x00, 0xff, SYNC, 1, 2, 3, 4, 5, 6];
    values.extend((0..3).map(|_| rng.byte()));
    // per damage: cases, cases that lost a frame
    let mut cases = [[0usize; 2]; 4];
    let count = |c: &mut [usize; 2], lost: usize| {
        assert!(lost <= 1);
        c[0] += 1;
        c[1] += lost;
    };
    for (i, f) in frames.iter().enumerate() {
        for p in 0..f.len() {
            let mut d = f.clone();
            d.remove(p);
            let lost =
                assert_only_the_damaged_frame_is_lost(&frames, i, &d, &format!("{p} dropped"));
            count(&mut cases[0], lost);
            for &v in &values {
                let mut d = f.clone();
                d.insert(p, v);
                let what = format!("{v:#x} inserted at {p}");
                let lost = assert_only_the_damaged_frame_is_lost(&frames, i, &d, &what);
                count(&mut cases[1], lost);
            }
            let what = format!("cut after {p} bytes");
            let lost = assert_only_the_damaged_frame_is_lost(&frames, i, &f[..p], &what);
            count(&mut cases[2], lost);
            for bit in 0..8 {
                let mut d = f.clone();
                d[p] ^= 1 << bit;
                let what = format!("bit {bit} of byte {p} flipped");
                let lost = assert_only_the_damaged_frame_is_lost(&frames, i, &d, &what);
                count(&mut cases[3], lost);
            }
        }
    }
    let bytes: usize = frames.iter().map(Vec::len).sum();
    println!(
        "stream of {} frames ({bytes} bytes), one damaged:",
        frames.len()
    );
    for (c, name) in cases
        .iter()
        .zip(["dropped byte", "inserted byte", "truncation", "bit flip"])
    {
        println!(
            "  {name:>13}: {} cases, {} lost the damaged frame, none lost another",
            c[0], c[1]
        );
    }
}

/// The second finding: a dropped byte used to lose the next frame too (its sync was
/// inside the refused body). Now the next frame arrives as soon as its last byte does, without
/// waiting for the line to go idle.
#[test]
fn after_a_dropped_byte_the_next_frame_arrives_with_its_last_byte() {
    let mut rng = Rng(9);
    let a = frame(Kind::Measurement, &measurement(&mut rng, 1));
    let b = frame(Kind::Measurement, &measurement(&mut rng, 2));
    for p in 0..a.len() {
        let mut bytes = a.clone();
        bytes.remove(p);
        bytes.extend(&b);
        let mut d = Decoder::new();
        let mut got = Vec::new();
        feed(&mut d, &bytes, false, &mut |k, p| {
            got.push((k as u8, p.to_vec()))
        });
        assert_eq!(got, vec![key(&b)], "byte {p} dropped");
    }
}

/// A truncated long frame followed by short ones: when the long one's length is complete and
/// it is refused, the rescan finds several whole frames; `push` returns the first and `poll` the
/// others at once.
#[test]
fn a_rescan_that_finds_several_frames_hands_them_all_out() {
    let mut rng = Rng(11);
    let setup: Vec<u8> = (0..300).map(|_| rng.byte()).collect();
    let long = frame(Kind::Setup, &setup.as_slice());
    let short: Vec<_> = (0..10)
        .map(|k| frame(Kind::Control, &control(k, None)))
        .collect();
    let mut bytes = long[..20].to_vec();
    for s in &short {
        bytes.extend(s);
    }
    // quiet line bytes until the truncated frame's length is complete
    bytes.resize(long.len(), 0);
    let tail = frame(Kind::Measurement, &measurement(&mut rng, 5));
    bytes.extend(&tail);
    let mut d = Decoder::new();
    let mut got = Vec::new();
    let mut per_push = Vec::new();
    for &b in &bytes {
        let mut n = 0;
        if let Some((k, p)) = d.push(b) {
            got.push((k as u8, p.to_vec()));
            n += 1;
            while let Some((k, p)) = d.poll() {
                got.push((k as u8, p.to_vec()));
                n += 1;
            }
        }
        per_push.push(n);
    }
    let mut want: Vec<_> = short.iter().map(|f| key(f)).collect();
    want.push(key(&tail));
    assert_eq!(got, want);
    assert_eq!(per_push[long.len() - 1], short.len());
    assert_eq!(d.stats().bad_crc, 1);
    assert_eq!(d.buffered(), 0);
}

#[test]
fn frame_sizes() {
    let m = MeasurementFrame {
        seq: 5_000,
        encoder: [12_345, 60_000],
        current: [1.5, -0.25],
        bus_voltage: 48.0,
        ..MeasurementFrame::default()
    };
    let c = command(&mut Rng(3), 5_000);
    for (name, f) in [
        ("measurement", frame(Kind::Measurement, &m)),
        ("command", frame(Kind::Command, &c)),
        ("control", frame(Kind::Control, &control(5_000, Some(3)))),
    ] {
        println!(
            "{name} frame: {} bytes ({} payload + {HEADER} header + {TRAILER} CRC-32C)",
            f.len(),
            f.len() - HEADER - TRAILER
        );
    }
    assert_eq!(MAX_FRAME, 521);
}

// ---------------------------------------------------------------------------------------------
// Properties

/// One damage to one frame of a random stream.
#[derive(Debug, Clone)]
enum Damage {
    Flip { bit: usize },
    Drop { at: usize },
    Insert { at: usize, byte: u8 },
    Cut { keep: usize },
    Burst { at: usize, xor: Vec<u8> },
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        any::<usize>().prop_map(|bit| Damage::Flip { bit }),
        any::<usize>().prop_map(|at| Damage::Drop { at }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Damage::Insert { at, byte }),
        any::<usize>().prop_map(|keep| Damage::Cut { keep }),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..40)
        )
            .prop_map(|(at, xor)| Damage::Burst { at, xor }),
    ]
}

/// Apply `d` to `f` (positions taken modulo the frame).
fn apply(f: &[u8], d: &Damage) -> Vec<u8> {
    let mut g = f.to_vec();
    match d {
        Damage::Flip { bit } => g[bit / 8 % f.len()] ^= 1 << (bit % 8),
        Damage::Drop { at } => {
            g.remove(at % f.len());
        }
        Damage::Insert { at, byte } => {
            g.insert(at % (f.len() + 1), *byte);
        }
        Damage::Cut { keep } => g.truncate(keep % f.len()),
        Damage::Burst { at, xor } => {
            let at = at % f.len();
            for (x, e) in g[at..].iter_mut().zip(xor) {
                *x ^= e;
            }
        }
    }
    g
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// After one corruption of a random stream of valid frames every frame but the damaged one
    /// arrives, in order, and nothing else.
    #[test]
    fn one_corruption_costs_at_most_its_frame(
        seed in any::<u64>(),
        count in 1usize..12,
        which in any::<usize>(),
        d in damage(),
    ) {
        let mut rng = Rng(seed);
        let frames: Vec<_> = (0..count).map(|k| any_frame(&mut rng, k as u32)).collect();
        let i = which % count;
        let damaged = apply(&frames[i], &d);
        let (bytes, want) = damaged_stream(&frames, i, &damaged);
        let got = delivered(&bytes);
        // a byte dropped from the end of frame i that equals the next frame's first byte
        // leaves the stream holding frame i whole, followed by the next frame without its
        // first byte: that frame is the one lost (still one frame for one corruption)
        let start: usize = frames[..i].iter().map(Vec::len).sum();
        let shifted = i + 1 < count && bytes[start..].starts_with(&frames[i]);
        let want_shifted: Vec<_> = frames
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i + 1)
            .map(|(_, f)| key(f))
            .collect();
        prop_assert!(
            got == want || (shifted && got == want_shifted),
            "got {:?}, want {:?}",
            got,
            want
        );
    }

    /// Any bytes (random, sync-heavy, whole, damaged and forged frames mixed), pushed with or
    /// without polling and with flushes anywhere, never panic; every byte is accounted for
    /// (`received = skipped + frames + bad_header + bad_crc + Σ (frame length − 1) +
    /// buffered`) and the buffer never holds a whole frame's worth.
    #[test]
    fn no_input_panics_and_every_byte_is_accounted_for(
        seed in any::<u64>(),
        pieces in proptest::collection::vec((0u8..6, any::<u16>()), 0..60),
    ) {
        let mut rng = Rng(seed);
        let mut bytes = Vec::new();
        let mut flush_at = Vec::new();
        for (k, (what, n)) in pieces.iter().enumerate() {
            let n = usize::from(*n);
            match what {
                0 => bytes.extend((0..n % 64).map(|_| rng.byte())),
                1 => bytes.extend((0..n % 16).map(|_| if rng.below(2) == 0 { SYNC } else { rng.byte() })),
                2 => bytes.extend(any_frame(&mut rng, k as u32)),
                3 => {
                    let f = any_frame(&mut rng, k as u32);
                    let d = match n % 5 {
                        0 => Damage::Flip { bit: rng.next() as usize },
                        1 => Damage::Drop { at: rng.next() as usize },
                        2 => Damage::Insert { at: rng.next() as usize, byte: rng.byte() },
                        3 => Damage::Cut { keep: rng.next() as usize },
                        _ => Damage::Burst { at: rng.next() as usize, xor: vec![rng.byte(); 9] },
                    };
                    bytes.extend(apply(&f, &d));
                }
                4 => {
                    // a forged header claiming the longest payload
                    let f = frame(Kind::Setup, &[0u8; 32]);
                    let len = (n % 385) as u16;
                    let [lo, hi] = len.to_le_bytes();
                    let crc8 = crc::Crc::<u8>::new(&crc::CRC_8_SMBUS).checksum(&[1, lo, hi]);
                    bytes.extend([SYNC, 1, lo, hi, crc8]);
                    bytes.extend(&f[..n % f.len()]);
                }
                _ => flush_at.push(bytes.len()),
            }
        }
        let mut d = Decoder::new();
        let mut consumed = 0u64;
        let mut frames = 0u32;
        let mut received = 0u64;
        let account = |d: &Decoder, received: u64, consumed: u64| {
            let s = d.stats();
            let resolved = u64::from(s.skipped)
                + u64::from(s.frames)
                + u64::from(s.bad_header)
                + u64::from(s.bad_crc)
                + consumed
                + d.buffered() as u64;
            (resolved == received && d.buffered() < MAX_FRAME, s)
        };
        let take = |k: Kind, p: &[u8], consumed: &mut u64, frames: &mut u32| -> Result<(), TestCaseError> {
            *consumed += (HEADER + p.len() + TRAILER - 1) as u64;
            *frames += 1;
            prop_assert!(p.len() <= k.max_len());
            let _ = decode::<MeasurementFrame>(p);
            let _ = decode::<CommandFrame>(p);
            Ok(())
        };
        for (at, &b) in bytes.iter().enumerate() {
            if flush_at.contains(&at) {
                while let Some((k, p)) = d.flush() {
                    take(k, p, &mut consumed, &mut frames)?;
                }
                prop_assert_eq!(d.buffered(), 0);
            }
            received += 1;
            if let Some((k, p)) = d.push(b) {
                take(k, p, &mut consumed, &mut frames)?;
                if rng.below(2) == 0 {
                    while let Some((k, p)) = d.poll() {
                        take(k, p, &mut consumed, &mut frames)?;
                    }
                }
            }
            let (ok, s) = account(&d, received, consumed);
            prop_assert!(ok, "after byte {}: {:?}, buffered {}", at, s, d.buffered());
        }
        while let Some((k, p)) = d.flush() {
            take(k, p, &mut consumed, &mut frames)?;
        }
        let (ok, s) = account(&d, received, consumed);
        prop_assert!(ok && d.buffered() == 0, "{:?}", s);
        prop_assert_eq!(s.frames, frames);
    }
}

/// The case the property test found: frame 0 loses the last byte of its CRC, and that byte is
/// the next frame's first; the stream then holds frame 0 whole, and frame 1 is the one lost.
#[test]
fn a_dropped_last_byte_equal_to_the_next_frames_first_costs_the_next_frame() {
    let (seed, count, which, at) = (
        15034508035186584319u64,
        2usize,
        6172857367396152854usize,
        4260683862274850969usize,
    );
    let mut rng = Rng(seed);
    let frames: Vec<_> = (0..count).map(|k| any_frame(&mut rng, k as u32)).collect();
    let i = which % count;
    let damaged = apply(&frames[i], &Damage::Drop { at });
    let (bytes, _) = damaged_stream(&frames, i, &damaged);
    assert_eq!(
        at % frames[i].len(),
        frames[i].len() - 1,
        "the CRC's last byte"
    );
    assert_eq!(frames[i][frames[i].len() - 1], frames[i + 1][0]);
    assert_eq!(delivered(&bytes), vec![key(&frames[0])]);
}
