//! `servo-fuzz`: adversarial inputs in bulk, each with its invariant asserted.
//!
//! | target | inputs | invariant |
//! |---|---|---|
//! | `servo` | `ArmServo` ticks (both structures) with adversarial samples and random CiA 402 commands | no panic; every duty finite and within `±duty_max`, 0 unless switching; every code valid |
//! | `cascade` | `Cascade` ticks in every mode with adversarial measurements and setpoints | the same |
//! | `decoder` | servo-link byte streams: valid frames corrupted (bit flips, bursts, drops, insertions) and random bytes | no panic; a delivered frame has a kind, a length within the kind's limit, and re-encodes to the bytes received |
//! | `scenario` | the shipped scenarios with one field set to an adversarial value, a key dropped or an unknown key added | no panic; a refused file's message names the field changed; an accepted one runs 100 ticks with finite plant and drive outputs, or reports its divergence |
//! | `sweep` | the shipped sweep files with one value set to an adversarial one (a variable's field to a real, misspelt or malformed path), a key dropped or an unknown key added | no panic; a refused file's message names the key changed or the case refused; an accepted one's first, middle and last cases run 100 ticks with finite duties |
//! | `params` | friction parameter files with adversarial values | no panic; refused naming the field, or accepted with finite values |
//! | `cli` | `servo-sim` command lines from the real vocabulary with adversarial values | no panic in parsing |
//!
//! Seeded (`--seed`, default 1) and deterministic; `--scale S` multiplies every count (1 gives
//! about 1.2 million inputs); `--only a,b` runs those targets. Prints the inputs per target;
//! exits 1 with the first violations.
//!
//! `cargo run --release -p servo-fuzz -- [--seed N] [--scale S] [--only servo,cascade,...]`

mod drive;
mod inputs;
mod link;
mod values;

use std::process::ExitCode;

/// A target: its name and how to run it.
type Target = (&'static str, Box<dyn Fn() -> Outcome>);

/// What one target did.
pub struct Outcome {
    /// Inputs tried.
    pub inputs: u64,
    /// Invariant violations, each with its reproducer.
    pub violations: Vec<String>,
}

fn main() -> ExitCode {
    let mut seed = 1u64;
    let mut scale = 1.0f64;
    let mut only: Option<Vec<String>> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let v = args.next();
        let parsed = match (a.as_str(), &v) {
            ("--seed", Some(v)) => v.parse().map(|s| seed = s).is_ok(),
            ("--scale", Some(v)) => v.parse().map(|s| scale = s).is_ok_and(|_| scale > 0.0),
            ("--only", Some(v)) => {
                only = Some(v.split(',').map(str::to_string).collect());
                true
            }
            _ => false,
        };
        if !parsed {
            eprintln!(
                "servo-fuzz: usage: servo-fuzz [--seed N] [--scale S] [--only a,b] (got {a} {v:?})"
            );
            return ExitCode::from(2);
        }
    }
    let n = move |base: u64| ((base as f64 * scale).ceil() as u64).max(1);
    let t0 = std::time::Instant::now();
    let targets: [Target; 7] = [
        ("servo", Box::new(move || drive::servo(seed, n(600), 1000))),
        (
            "cascade",
            Box::new(move || drive::cascade(seed, n(200), 1000)),
        ),
        ("decoder", Box::new(move || link::decoder(seed, n(300_000)))),
        (
            "scenario",
            Box::new(move || inputs::scenarios(seed, n(4_000))),
        ),
        ("sweep", Box::new(move || inputs::sweeps(seed, n(2_000)))),
        ("params", Box::new(move || inputs::params(seed, n(20_000)))),
        ("cli", Box::new(move || inputs::cli(seed, n(100_000)))),
    ];
    let mut total = 0;
    let mut failed = false;
    if let Some(o) = &only
        && let Some(bad) = o.iter().find(|n| !targets.iter().any(|(t, _)| t == n))
    {
        eprintln!("servo-fuzz: --only {bad}: no such target");
        return ExitCode::from(2);
    }
    for (name, run) in &targets {
        if only.as_ref().is_some_and(|o| !o.iter().any(|n| n == name)) {
            continue;
        }
        let t = std::time::Instant::now();
        let o = run();
        total += o.inputs;
        println!(
            "{name:>9}: {:>9} inputs, {} violations, {:.1} s",
            o.inputs,
            o.violations.len(),
            t.elapsed().as_secs_f64()
        );
        let shown = if std::env::var_os("SERVO_FUZZ_ALL").is_some() {
            usize::MAX
        } else {
            5
        };
        for v in o.violations.iter().take(shown) {
            println!("           {v}");
        }
        failed |= !o.violations.is_empty();
    }
    println!(
        "servo-fuzz: {total} inputs in {:.1} s, seed {seed}: {}",
        t0.elapsed().as_secs_f64(),
        if failed { "VIOLATIONS" } else { "no violation" }
    );
    if failed {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}
