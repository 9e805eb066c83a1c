//! `host-sim`: the host side of the servo project. It closes the loop between `firmware-core`
//! (running exactly as it would on the MCU, in `f32`) and simulated plants in `f64`.
//!
//! | module | what it is |
//! |---|---|
//! | [`cli`] | the `servo-sim` command line: one module per subcommand, callable in process |
//! | [`plant`] | simulated plants: the DC motor armature and rotor per joint |
//! | [`friction_lab`] | the classic LuGre experiments of the 1995 paper on a unit mass |
//! | [`frequency_response`] | a joint's velocity-loop frequency response from a chirp, through the drive |
//! | [`friction_params`] | named friction sets and TOML parameter files for the CLI |
//! | [`joint`] | one joint's closed loop: cascade, one-tick computation delay, sensors, plant |
//! | [`metrics`] | step-response figures (overshoot, rise, settling) |
//! | [`runner`] | the whole arm's closed loop: plant, sensors, firmware stack, one-tick delay |
//! | [`sweep`] | grid and Monte Carlo sweeps over scenario fields, sharded and merged |
//! | [`scenario`] | TOML scenarios, validated with the field and value named |
//! | [`pil`] | processor in the loop: the stack in QEMU over the emulated UART |
//! | [`pool`] | the worker pool for independent simulations (`--jobs`), with its speedup |
//! | [`report`] | run outputs: trace CSV, summary JSON, PNG plots |
//! | [`output`] | output committed as a whole, nothing partial left on failure or signal |
//! | [`interrupt`] | SIGINT, SIGTERM, SIGHUP: wind down, remove partial output, exit 128 + N |

pub mod anticogging;
pub mod cli;
pub mod frequency_response;
pub mod friction_lab;
pub mod friction_params;
pub mod identify;
pub mod interrupt;
pub mod joint;
pub mod metrics;
pub mod motion_profile;
pub mod motor_id;
pub mod output;
pub mod pil;
pub mod plant;
pub mod pool;
pub mod report;
pub mod runner;
pub mod scenario;
pub mod sensors;
pub mod sweep;
pub mod tuning;
