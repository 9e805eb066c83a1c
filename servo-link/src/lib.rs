#![doc = include_str!("../README.md")]
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod drive;
pub mod frame;
pub mod message;
pub mod segment;
pub mod watchdog;
