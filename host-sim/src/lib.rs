//! `host-sim`: the host side of the servo project. It closes the loop between `firmware-core`
//! (running exactly as it would on the MCU, in `f32`) and simulated plants in `f64`.
//!
//! | module | what it is |
//! |---|---|
//! | [`plant`] | simulated plants: the DC motor armature and rotor per joint |
//! | [`joint`] | one joint's closed loop: cascade, one-tick computation delay, sensors, plant |

pub mod joint;
pub mod plant;
