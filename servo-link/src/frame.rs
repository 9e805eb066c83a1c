//! Byte framing: `[SYNC][kind][len lo][len hi][hcrc] payload [crc b0][crc b1][crc b2][crc b3]`.
//!
//! * `SYNC = 0xA5` starts a frame; `kind` is a [`Kind`]; `len` the payload length (LE, at most
//!   the kind's [`Kind::max_len`]);
//! * `hcrc` = CRC-8/SMBUS of `kind, len lo, len hi`: a stray `SYNC` in noise is refused after
//!   five bytes instead of swallowing up to a whole frame's length of what follows;
//! * `crc` = CRC-32C (CRC-32/ISCSI, Castagnoli's polynomial `0x1EDC6F41`, reflected, init and
//!   xorout `0xFFFF_FFFF`), little-endian, over everything after `SYNC` up to the payload's end:
//!   `kind, len lo, len hi, hcrc, payload`.
//!
//! **Why CRC-32C.** With the header intact, a corrupted payload or trailer is accepted only if
//! the error pattern is a multiple of the generator polynomial: every burst of up to 32 bits is
//! detected by any 32-bit CRC, and for patterns beyond its guaranteed Hamming distance a CRC-32
//! accepts a fraction of about 2^-32 ≈ 2.3e-10 (the CRC-16 it replaced accepted about 2^-16:
//! 149 of 9 million corrupted frames were measured). Among the standard 32-bit polynomials,
//! Castagnoli's keeps Hamming distance 6 (every error of up to 5 bits detected) for codewords up
//! to 5243 data bits (Koopman, "32-Bit Cyclic Redundancy Codes for Internet Applications",
//! DSN 2002), which covers the longest frame here (`4 + 512` bytes = 4128 bits); the IEEE 802.3
//! polynomial (CRC-32/ISO-HDLC) drops to distance 5 above 268 data bits, i.e. already for the
//! longest measurement frame. The `integrity` test checks this from the CRCs' syndromes:
//! distance 6 at the longest measurement and command frames (where ISO-HDLC has undetected
//! 5-bit errors) and at least 5 at the longest frame.
//!
//! [`Decoder`] takes bytes one at a time with a fixed buffer and no heap. After any refusal it
//! rescans what it held from the byte after the refused frame's `SYNC`, so a frame that starts
//! inside a refused header or body (after a dropped byte, an inserted byte or a truncation) is
//! still found: a single corruption in a stream of valid frames costs at most the damaged frame
//! (given that later bytes arrive, or [`Decoder::flush`] is called when the line goes idle).
//! [`Stats`] counts what it refused. Payloads are postcard-encoded messages
//! ([`crate::message`]).
//!
//! **Longer than a frame.** A [`crate::message::Setup`] with every option set encodes to more
//! than [`MAX_PAYLOAD`] bytes; rather than longer frames (which would give up distance 6 past
//! 5243 data bits), it crosses as a segmented transfer of [`Kind::Setup`] frames, each
//! carrying one [`crate::segment::SetupChunk`] within [`MAX_PAYLOAD`], the whole checked by
//! its own CRC-32C digest ([`crate::segment`]).

use crc::{CRC_8_SMBUS, CRC_32_ISCSI, Crc};
use serde::{Deserialize, Serialize};

mod decoder;

pub use decoder::{Decoder, Stats};

/// First byte of every frame.
pub const SYNC: u8 = 0xA5;
/// Bytes before the payload.
pub const HEADER: usize = 5;
/// Bytes after the payload: the CRC-32C.
pub const TRAILER: usize = 4;
/// Largest payload of any kind, bytes.
pub const MAX_PAYLOAD: usize = 512;
/// Largest frame, bytes.
pub const MAX_FRAME: usize = HEADER + MAX_PAYLOAD + TRAILER;

const CRC8: Crc<u8> = Crc::<u8>::new(&CRC_8_SMBUS);
const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);

/// The header CRC: CRC-8/SMBUS of `kind, len lo, len hi`.
fn header_crc(kind: u8, lo: u8, hi: u8) -> u8 {
    CRC8.checksum(&[kind, lo, hi])
}

/// The frame CRC: CRC-32C of `covered` (everything after `SYNC` up to the payload's end).
fn frame_crc(covered: &[u8]) -> u32 {
    CRC32.checksum(covered)
}

/// CRC-32C of `bytes` (the frame CRC's algorithm): the digest of a segmented setup
/// ([`crate::segment::SetupChunk::digest`]).
///
/// ```
/// assert_eq!(servo_link::frame::digest(b"123456789"), 0xE306_9283); // CRC-32C's check value
/// ```
pub fn digest(bytes: &[u8]) -> u32 {
    CRC32.checksum(bytes)
}

/// What a frame carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Host → drive: one [`crate::segment::SetupChunk`] of a postcard-encoded
    /// [`crate::message::Setup`] (a segmented transfer, [`crate::segment`]).
    Setup = 1,
    /// Drive → host: [`crate::message::SetupReply`].
    SetupReply = 2,
    /// Host → drive: [`crate::message::MeasurementFrame`], one per tick.
    Measurement = 3,
    /// Drive → host: [`crate::message::CommandFrame`], the answer to each measurement.
    Command = 4,
    /// Host → drive: end of session (empty payload); the drive reports and stops.
    Stop = 5,
    /// Host → drive: [`crate::message::ControlFrame`], a command to a drive that measures for
    /// itself (the STM32 board).
    Control = 6,
    /// Host → drive: [`crate::message::MotorIdRequest`], start a motor identification or ask
    /// how it stands.
    MotorId = 7,
    /// Drive → host: [`crate::message::MotorIdReply`], the answer to each
    /// [`Kind::MotorId`].
    MotorIdReply = 8,
}

impl Kind {
    /// The kind with code `b`.
    pub const fn from_u8(b: u8) -> Option<Self> {
        match b {
            1 => Some(Self::Setup),
            2 => Some(Self::SetupReply),
            3 => Some(Self::Measurement),
            4 => Some(Self::Command),
            5 => Some(Self::Stop),
            6 => Some(Self::Control),
            7 => Some(Self::MotorId),
            8 => Some(Self::MotorIdReply),
            _ => None,
        }
    }

    /// Largest payload this kind may carry, bytes.
    pub const fn max_len(self) -> usize {
        match self {
            Self::Setup => MAX_PAYLOAD,
            Self::SetupReply => 64,
            Self::Measurement => 40,
            Self::Command => 96,
            Self::Stop => 0,
            Self::Control => 16,
            Self::MotorId => 48,
            Self::MotorIdReply => 128,
        }
    }
}

/// Why a frame or message was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkError {
    /// The message does not fit its kind's payload limit.
    TooLong,
    /// The payload is not a valid message of the expected type (or has bytes left over).
    Malformed,
}

/// Encode `msg` as a frame of `kind` into `buf`; returns the frame's length,
/// `HEADER + payload + TRAILER` bytes.
///
/// ```
/// use servo_link::frame::{encode, Decoder, Kind, MAX_FRAME};
/// let mut buf = [0u8; MAX_FRAME];
/// let n = encode(Kind::Measurement, &(7u32, 1.5f32), &mut buf).unwrap();
/// assert_eq!(n, 5 + 5 + 4); // header, payload (varint 7 + f32), CRC-32C
/// let mut d = Decoder::new();
/// let mut got = None;
/// for &b in &buf[..n] {
///     if let Some((kind, payload)) = d.push(b) {
///         got = Some((kind, servo_link::frame::decode::<(u32, f32)>(payload).unwrap()));
///     }
/// }
/// assert_eq!(got, Some((Kind::Measurement, (7, 1.5))));
/// ```
pub fn encode<T: Serialize>(
    kind: Kind,
    msg: &T,
    buf: &mut [u8; MAX_FRAME],
) -> Result<usize, LinkError> {
    let (head, rest) = buf.split_at_mut(HEADER);
    let limit = kind.max_len();
    let body = rest.get_mut(..limit).ok_or(LinkError::TooLong)?;
    let len = postcard::to_slice(msg, body)
        .map_err(|_| LinkError::TooLong)?
        .len();
    let [lo, hi] = (len as u16).to_le_bytes();
    head.copy_from_slice(&[SYNC, kind as u8, lo, hi, header_crc(kind as u8, lo, hi)]);
    let end = HEADER + len;
    let crc = frame_crc(buf.get(1..end).ok_or(LinkError::TooLong)?);
    let tail = buf.get_mut(end..end + TRAILER).ok_or(LinkError::TooLong)?;
    tail.copy_from_slice(&crc.to_le_bytes());
    Ok(end + TRAILER)
}

/// Decode a payload as `T`; every byte must be used.
pub fn decode<'de, T: Deserialize<'de>>(payload: &'de [u8]) -> Result<T, LinkError> {
    match postcard::take_from_bytes(payload) {
        Ok((msg, [])) => Ok(msg),
        _ => Err(LinkError::Malformed),
    }
}
