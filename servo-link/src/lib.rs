//! `servo-link`: the framed binary link between a host and a drive running firmware-core's
//! two-joint stack ([`firmware_core::servo`]), as used by processor-in-the-loop runs.
//!
//! * [`frame`]: byte framing with length, header CRC-8 and CRC-16, a streaming O(1) decoder;
//! * [`message`]: the setup (firmware-core's [`ArmDesign`](firmware_core::design::ArmDesign)),
//!   measurement and command messages (postcard). How a setup becomes the stack's configuration
//!   is firmware-core's ([`ArmDesign::config`](firmware_core::design::ArmDesign::config)).
//!
//! `#![no_std]`, no heap, no panics on any input.
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod frame;
pub mod message;
