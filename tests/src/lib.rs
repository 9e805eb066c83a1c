//! Shared helpers for the closed-loop tests.

pub use host_sim::metrics::{StepFigures, step_figures};
