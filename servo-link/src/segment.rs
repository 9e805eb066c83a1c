//! Segmented setup transfer: a [`Setup`] longer than one frame's payload crosses the link as
//! [`SetupChunk`]s, like a CANopen SDO segmented download.
//!
//! The host postcard-encodes the [`Setup`] (at most [`MAX_SETUP`] bytes), takes the CRC-32C of
//! the whole encoding as its `digest`, and cuts it into `count` chunks of [`SETUP_CHUNK`] bytes
//! (the last one shorter; a setup of at most [`SETUP_CHUNK`] bytes is one chunk, `count = 1`).
//! Chunk `index` (0 to `count − 1`) goes in one [`Kind::Setup`](crate::frame::Kind::Setup)
//! frame, in order: every chunk frame, with its `index`, `count` and `digest` and up to
//! [`SETUP_CHUNK`] bytes, stays within [`MAX_PAYLOAD`] ([`CHUNK_OVERHEAD`] bytes of header), so
//! the frame length and with it the CRC-32C's Hamming distance of the frame module are
//! unchanged. [`SetupChunks`] is the host's encoder (fixed buffer, no heap).
//!
//! The drive reassembles with [`SetupAssembly`] in one fixed [`MAX_SETUP`]-byte buffer:
//!
//! * chunk 0 opens a new assembly (dropping one still open: a host starting over);
//! * each further chunk must be the next index, with the `count` and `digest` of chunk 0;
//! * the last chunk closes it: the bytes must have the `digest`, then they are decoded as a
//!   [`Setup`] ([`decode`]).
//!
//! Anything else refuses the assembly with a [`TransferError`] (counted,
//! [`SetupAssembly::refused`]) and closes it: a chunk out of order (missing, duplicated,
//! reordered), a count or digest other than chunk 0's, a count of 0 or over [`MAX_CHUNKS`],
//! more than [`MAX_SETUP`] bytes, a digest that fails at the end, a payload that is not a chunk,
//! or complete bytes that are not a setup. The drive answers one
//! [`SetupReply`](crate::message::SetupReply) per transfer: after the last chunk (the stack built
//! or the design's refused field), or at the chunk that refused it
//! ([`SetupRefused::Transfer`](crate::message::SetupRefused::Transfer)); the refused transfer's
//! later chunks find no assembly open ([`TransferError::NotOpen`], counted, not answered), so
//! a reply never answers a later transfer. A transfer whose chunk 0 is lost gets no answer
//! at all: the host sends it again after a timeout. A refused transfer leaves the drive's
//! current stack as it was.
//!
//! ```
//! use firmware_core::design::ArmDesign;
//! use servo_link::message::Setup;
//! use servo_link::segment::{SetupAssembly, SetupChunks};
//! let setup = Setup { design: ArmDesign::spec_default(), uptime: 7 };
//! let chunks = SetupChunks::new(&setup).unwrap();
//! let mut drive = SetupAssembly::new();
//! let mut got = None;
//! for c in chunks.iter() {
//!     got = drive.push(&c).unwrap().map(|b| servo_link::frame::decode::<Setup>(b).unwrap());
//! }
//! assert_eq!(got, Some(setup));
//! ```

use serde::{Deserialize, Serialize};

use crate::frame::{LinkError, MAX_PAYLOAD, decode, digest};
use crate::message::Setup;

/// Largest encoded [`Setup`] a transfer carries, bytes.
pub const MAX_SETUP: usize = 2048;
/// Bytes of the encoded setup per chunk (every chunk but the last carries exactly this many).
pub const SETUP_CHUNK: usize = 500;
/// Largest encoded [`SetupChunk`] beyond its bytes: `index` and `count` (1 byte each), the
/// `digest` (a postcard varint, up to 5 bytes) and the bytes' length (a varint, 2 bytes up to
/// 16383).
pub const CHUNK_OVERHEAD: usize = 1 + 1 + 5 + 2;
/// Most chunks of one transfer: [`MAX_SETUP`] in [`SETUP_CHUNK`]-byte chunks.
pub const MAX_CHUNKS: usize = MAX_SETUP.div_ceil(SETUP_CHUNK);

const _: () = assert!(SETUP_CHUNK + CHUNK_OVERHEAD <= MAX_PAYLOAD);
const _: () = assert!(MAX_CHUNKS <= u8::MAX as usize);

/// One segment of an encoded [`Setup`], the payload of a
/// [`Kind::Setup`](crate::frame::Kind::Setup) frame (its bytes borrowed from the frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SetupChunk<'a> {
    /// Position of this chunk, 0 to `count − 1`.
    pub index: u8,
    /// Chunks in the transfer, 1 to [`MAX_CHUNKS`].
    pub count: u8,
    /// CRC-32C of the whole encoded setup (the frame module's CRC).
    pub digest: u32,
    /// This chunk's bytes of the encoded setup, at most [`SETUP_CHUNK`].
    #[serde(borrow)]
    pub bytes: &'a [u8],
}

/// Why a transfer was refused. On the wire by its discriminant (pinned by the `codes` test);
/// new variants go at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u8)]
pub enum TransferError {
    /// A chunk other than chunk 0 with no assembly open: the rest of a refused transfer, or a
    /// transfer whose chunk 0 was lost. Counted, not answered.
    NotOpen = 0,
    /// A chunk other than the next one (missing, duplicated or reordered).
    OutOfOrder = 1,
    /// A chunk whose `count` or `digest` is not that of the assembly's chunk 0.
    Mismatch = 2,
    /// A count of 0, or an index not below the count.
    BadCount = 3,
    /// Over [`MAX_SETUP`] bytes, or over [`MAX_CHUNKS`] chunks announced.
    TooLong = 4,
    /// The complete bytes do not have the transfer's digest.
    Digest = 5,
    /// The frame is not a [`SetupChunk`], or the complete bytes are not a [`Setup`].
    Malformed = 6,
}

impl TransferError {
    /// Whether the drive answers this refusal with a
    /// [`SetupReply`](crate::message::SetupReply): every refusal but
    /// [`TransferError::NotOpen`] (one answer per transfer).
    pub const fn is_answered(self) -> bool {
        !matches!(self, Self::NotOpen)
    }

    /// What went wrong, for a report.
    pub const fn describe(self) -> &'static str {
        match self {
            Self::NotOpen => "a chunk with no transfer open",
            Self::OutOfOrder => "a chunk out of order",
            Self::Mismatch => "a chunk's count or digest differs from chunk 0's",
            Self::BadCount => "a chunk count of 0 or an index past the count",
            Self::TooLong => "the setup is longer than MAX_SETUP",
            Self::Digest => "the reassembled setup fails its digest",
            Self::Malformed => "not a setup chunk, or not a setup",
        }
    }
}

/// The host's side: a [`Setup`] encoded once into a fixed [`MAX_SETUP`]-byte buffer, handed
/// out as its chunks.
#[derive(Debug, Clone)]
pub struct SetupChunks {
    buf: [u8; MAX_SETUP],
    len: usize,
    digest: u32,
}

impl SetupChunks {
    /// Encode `setup`; [`LinkError::TooLong`] over [`MAX_SETUP`] bytes.
    pub fn new(setup: &Setup) -> Result<Self, LinkError> {
        let mut buf = [0u8; MAX_SETUP];
        let len = postcard::to_slice(setup, &mut buf)
            .map_err(|_| LinkError::TooLong)?
            .len();
        Ok(Self {
            digest: digest(buf.get(..len).unwrap_or(&[])),
            buf,
            len,
        })
    }

    /// Chunks of arbitrary bytes (e.g. for tests of the reassembler); [`LinkError::TooLong`]
    /// over [`MAX_SETUP`] bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, LinkError> {
        let mut buf = [0u8; MAX_SETUP];
        copy(buf.get_mut(..bytes.len()).ok_or(LinkError::TooLong)?, bytes);
        Ok(Self {
            buf,
            len: bytes.len(),
            digest: digest(bytes),
        })
    }

    /// The encoded setup.
    pub fn bytes(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or(&[])
    }

    /// Its CRC-32C.
    pub const fn digest(&self) -> u32 {
        self.digest
    }

    /// Chunks in the transfer (at least 1, at most [`MAX_CHUNKS`]).
    pub const fn count(&self) -> u8 {
        let n = self.len.div_ceil(SETUP_CHUNK);
        if n == 0 { 1 } else { n as u8 }
    }

    /// Chunk `index`, `None` past the last.
    pub fn chunk(&self, index: u8) -> Option<SetupChunk<'_>> {
        if index >= self.count() {
            return None;
        }
        let start = usize::from(index) * SETUP_CHUNK;
        let end = (start + SETUP_CHUNK).min(self.len);
        Some(SetupChunk {
            index,
            count: self.count(),
            digest: self.digest,
            bytes: self.buf.get(start..end)?,
        })
    }

    /// The chunks in order.
    pub fn iter(&self) -> impl Iterator<Item = SetupChunk<'_>> + '_ {
        (0..self.count()).filter_map(|i| self.chunk(i))
    }
}

/// `src` into `dst`, as far as both go (equal lengths at every call; unlike
/// `copy_from_slice`, no length check that could panic).
fn copy(dst: &mut [u8], src: &[u8]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}

/// The open assembly's chunk-0 terms and progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Open {
    next: u8,
    count: u8,
    digest: u32,
}

/// The drive's side: one transfer reassembled in a fixed [`MAX_SETUP`]-byte buffer.
#[derive(Debug, Clone)]
pub struct SetupAssembly {
    buf: [u8; MAX_SETUP],
    len: usize,
    open: Option<Open>,
    refused: u32,
    completed: u32,
}

impl Default for SetupAssembly {
    fn default() -> Self {
        Self::new()
    }
}

impl SetupAssembly {
    /// No assembly open, no counts.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_SETUP],
            len: 0,
            open: None,
            refused: 0,
            completed: 0,
        }
    }

    /// Transfers (or stray chunks) refused since power-up.
    pub const fn refused(&self) -> u32 {
        self.refused
    }

    /// Transfers completed with a good digest since power-up (a [`SetupAssembly::receive`]
    /// whose bytes are then no setup is counted here and in [`SetupAssembly::refused`]).
    pub const fn completed(&self) -> u32 {
        self.completed
    }

    /// Whether a transfer is open (chunk 0 received, the last not yet).
    pub const fn is_open(&self) -> bool {
        self.open.is_some()
    }

    /// Bytes received of the open transfer.
    pub const fn received(&self) -> usize {
        self.len
    }

    fn refuse<T>(&mut self, e: TransferError) -> Result<T, TransferError> {
        self.open = None;
        self.len = 0;
        self.refused = self.refused.wrapping_add(1);
        Err(e)
    }

    /// Take one chunk: `Ok(None)` while the transfer is open, `Ok(Some(bytes))` at its last
    /// chunk (the complete encoded setup, its digest checked), `Err` when refused (the
    /// assembly is closed).
    pub fn push(&mut self, chunk: &SetupChunk<'_>) -> Result<Option<&[u8]>, TransferError> {
        if chunk.index == 0 {
            if chunk.count == 0 {
                return self.refuse(TransferError::BadCount);
            }
            if usize::from(chunk.count) > MAX_CHUNKS {
                return self.refuse(TransferError::TooLong);
            }
            self.open = Some(Open {
                next: 0,
                count: chunk.count,
                digest: chunk.digest,
            });
            self.len = 0;
        }
        let Some(open) = self.open else {
            return self.refuse(TransferError::NotOpen);
        };
        if chunk.count != open.count || chunk.digest != open.digest {
            return self.refuse(TransferError::Mismatch);
        }
        if chunk.index >= open.count {
            return self.refuse(TransferError::BadCount);
        }
        if chunk.index != open.next {
            return self.refuse(TransferError::OutOfOrder);
        }
        let end = self.len.saturating_add(chunk.bytes.len());
        let Some(dst) = self.buf.get_mut(self.len..end) else {
            return self.refuse(TransferError::TooLong);
        };
        copy(dst, chunk.bytes);
        self.len = end;
        let next = open.next.wrapping_add(1);
        if next < open.count {
            self.open = Some(Open { next, ..open });
            return Ok(None);
        }
        self.open = None;
        let len = core::mem::take(&mut self.len);
        let bytes = self.buf.get(..len).unwrap_or(&[]);
        if digest(bytes) != open.digest {
            return self.refuse(TransferError::Digest);
        }
        self.completed = self.completed.wrapping_add(1);
        Ok(self.buf.get(..len))
    }

    /// Take a [`Kind::Setup`](crate::frame::Kind::Setup) frame's payload: [`SetupAssembly::push`]
    /// of the chunk it carries, the complete bytes decoded as a [`Setup`]. A payload that is not
    /// a chunk, or complete bytes that are not a setup, is [`TransferError::Malformed`] (counted,
    /// the assembly closed).
    pub fn receive(&mut self, payload: &[u8]) -> Result<Option<Setup>, TransferError> {
        let Ok(chunk) = decode::<SetupChunk>(payload) else {
            return self.refuse(TransferError::Malformed);
        };
        match self.push(&chunk)? {
            None => Ok(None),
            Some(bytes) => match decode::<Setup>(bytes) {
                Ok(setup) => Ok(Some(setup)),
                Err(_) => self.refuse(TransferError::Malformed),
            },
        }
    }
}
