//! What the closed-loop test files share (`mod common;` in each): the shipped scenarios and a
//! run of one. Every test file is its own crate and uses only part of this, hence the
//! `dead_code` allowance.

#![allow(dead_code)]

use std::path::PathBuf;

use host_sim::runner::{Metrics, Runner, TraceRow};
use host_sim::scenario::Scenario;

/// host-sim's shipped scenario directory.
pub fn scenarios_dir() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../host-sim/scenarios")
}

/// The shipped scenario `file` (e.g. `"compliant.toml"`), loaded and validated.
pub fn scenario(file: &str) -> Scenario {
    let path = scenarios_dir().join(file);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `sc` run to its end with the in-process stack, every recorded row kept.
pub fn run(sc: &Scenario) -> (Vec<TraceRow>, Metrics) {
    Runner::new(sc).unwrap().run(|_| {})
}
