#![doc = include_str!("../README.md")]
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(test)]
extern crate std;

pub mod arm;
pub mod bridge;
pub mod cascade;
pub mod cogging;
pub mod design;
pub mod dob;
pub mod drive_state;
pub mod error;
pub mod estimate;
pub mod fault;
pub mod filter;
pub mod friction;
pub mod joint;
pub mod math;
pub mod motor;
pub mod motor_id;
pub mod pid;
pub mod pwm;
pub mod schedule;
pub mod servo;
pub mod telemetry;
pub mod thermal;
pub mod trajectory;

pub use design::{ArmDesign, DesignError, JointDesign};
pub use error::{ConfigError, ErrorKind};
pub use joint::Joint;
