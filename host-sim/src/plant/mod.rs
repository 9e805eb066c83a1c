//! Simulated plants (std, `f64`).

pub mod arm_plant;
pub mod friction;
pub mod motor;
pub use arm_plant::{ArmPlant, JointPlant};
pub use friction::LugreOde;
pub use motor::LinearMotor;
