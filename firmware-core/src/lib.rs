//! `firmware-core`: the control library a servo-drive MCU links.
//!
//! `#![no_std]`, no heap, `f32`, and nothing that runs in a control tick can panic. Every
//! configuration is validated once at construction ([`ConfigError`] names the offending field);
//! the hot path then only updates state. Units are SI throughout (V, A, s, rad, rad/s, N m).
//!
//! | module | what it is |
//! |---|---|
//! | [`arm`] | two-link arm dynamics (paper or physical), kinematics, computed-torque control, generic f32/f64 |
//! | [`pid`] | discrete PID: ideal or parallel gains, filtered derivative on the measurement, anti-windup, setpoint weight, feedforward, bumpless preload |
//! | [`motor`] | DC motor and gearbox parameters and the conversions between torque, current and back-EMF |
//! | [`cascade`] | one joint's current / velocity / position cascade, multi-rate from one control tick |
//! | [`design`] | the drive description (per joint: motor, gearbox, limits, bandwidths, friction) and the one function from it to the stack's configuration |
//! | [`joint`] | the two joints by name, the index type of every per-joint API |
//! | [`estimate`] | wrap-safe encoder decoding and a tracking-PLL velocity estimator |
//! | [`fault`] | per-tick fault detection with a latched safe state |
//! | [`friction`] | Stribeck curve, static models, the LuGre model with a stable discrete update, its observer |
//! | [`trajectory`] | task-space circle, minimum-jerk and step references, O(1) at any time |
//! | [`servo`] | the two-joint stack: encoders, reference, arm feedforward or computed torque, both cascades, supervisor |
//! | [`telemetry`] | fixed-capacity single-producer single-consumer ring of per-tick snapshots |
//!
//! The `micromath` feature swaps libm for micromath's approximations; the `defmt` feature derives
//! `defmt::Format` on the public types; the `serde` feature derives `Serialize` and
//! `Deserialize` on the configuration types (no_std, no alloc; an [`arm::Arm`] is validated as it
//! is deserialised).
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(test)]
extern crate std;

pub mod arm;
pub mod cascade;
pub mod design;
pub mod error;
pub mod estimate;
pub mod fault;
pub mod friction;
pub mod joint;
pub mod math;
pub mod motor;
pub mod pid;
pub mod servo;
pub mod telemetry;
pub mod trajectory;

pub use design::{ArmDesign, DesignError, JointDesign};
pub use error::{ConfigError, ErrorKind};
pub use joint::Joint;
