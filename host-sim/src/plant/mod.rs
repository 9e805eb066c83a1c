//! Simulated plants (std, `f64`).

pub mod friction;
pub mod motor;
pub use friction::LugreOde;
pub use motor::LinearMotor;
