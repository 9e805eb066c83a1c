//! Simulated plants (std, `f64`).

pub mod motor;
pub use motor::LinearMotor;
