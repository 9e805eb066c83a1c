//! `servo-sim`: run firmware-core's joint cascade against the simulated SPEC motor.
//!
//! With no arguments it runs `servo-sim compare` on the embedded default scenario (the first
//! seed's circle) into `./out`. The subcommands live in [`host_sim::cli`].

use std::process::ExitCode;

fn main() -> ExitCode {
    host_sim::cli::main_with(std::env::args_os())
}
