//! Simulated plants (std, `f64`).
//!
//! | module | what it is |
//! |---|---|
//! | [`arm_plant`] | the two-joint servo arm: motors, gearboxes, arm dynamics, RK4 |
//! | [`deviation`] | the plant's departures from the drive's model: payload, link masses, friction levels |
//! | [`dynamics`] | the arm's forward dynamics (`D⁻¹`, `qdd`) and the trigonometry advance, f64 |
//! | `base` | the arm's trigonometry advanced from a tick's base configuration |
//! | `lanes` | both joints' quantities side by side in `f64x2` |
//! | `joint` | one joint's parameters and effects: cogging, thermal model, hard stop |
//! | [`friction`] | the continuous LuGre model, shared by the arm plant and [`LugreOde`] |
//! | [`motor`] | one joint's DC motor armature and rotor, discretised exactly |

pub mod arm_plant;
mod base;
pub mod bridge;
pub mod deviation;
pub mod dynamics;
pub mod friction;
mod joint;
mod lanes;
pub mod motor;
pub use arm_plant::{ArmPlant, JointPlant};
pub use friction::LugreOde;
pub use motor::LinearMotor;
