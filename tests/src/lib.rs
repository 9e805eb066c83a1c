//! Shared helpers for the closed-loop tests.

pub use host_sim::metrics::{StepFigures, step_figures};

/// The workspace README's Rust examples, compiled and run as doctests.
#[doc = include_str!("../../README.md")]
pub mod readme {}
