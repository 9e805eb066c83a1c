//! The simulator's inputs: scenario files, friction parameter files and command lines.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use clap::CommandFactory;
use host_sim::cli::Cli;
use host_sim::runner::Runner;
use host_sim::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Outcome;
use crate::values::toml_value;

/// The shipped scenarios' texts.
fn shipped() -> Vec<(String, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../host-sim/scenarios");
    let mut out: Vec<_> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| {
            let name = p.file_name()?.to_string_lossy().into_owned();
            Some((name, std::fs::read_to_string(&p).ok()?))
        })
        .collect();
    out.sort();
    out
}

/// One `key = value` line of a TOML text: its index, section and key.
fn assignments(text: &str) -> Vec<(usize, String, String)> {
    let mut section = String::new();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with('[') {
            section = l.trim_matches(|c| c == '[' || c == ']').to_string();
        } else if let Some((k, _)) = l.split_once('=')
            && !l.starts_with('#')
        {
            out.push((i, section.clone(), k.trim().to_string()));
        }
    }
    out
}

/// `n` scenarios, each a shipped one with one change: a value replaced by an adversarial one,
/// a key dropped, or an unknown key added. A refused one must name the key it changed (or its
/// table, for a missing or unknown key); an accepted one must build and run 100 ticks with every
/// duty finite and within ±1.
pub fn scenarios(seed: u64, n: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e57_0004);
    let files = shipped();
    let mut violations = Vec::new();
    if files.is_empty() {
        violations.push("no shipped scenario found".into());
        return Outcome {
            inputs: 0,
            violations,
        };
    }
    for k in 0..n {
        let (name, text) = &files[rng.random_range(0..files.len())];
        let lines: Vec<&str> = text.lines().collect();
        let keys = assignments(text);
        let Some((at, section, key)) = keys.get(rng.random_range(0..keys.len().max(1))).cloned()
        else {
            continue;
        };
        let (change, names) = match rng.random_range(0..10) {
            0 => (None, vec![key.clone(), section.clone()]),
            1 => (
                Some(format!("{}\nfuzz_unknown_key = 1.0", lines[at])),
                vec!["fuzz_unknown_key".into()],
            ),
            _ => (
                Some(format!("{key} = {}", toml_value(&mut rng))),
                vec![key.clone()],
            ),
        };
        let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        match &change {
            Some(c) => edited[at] = c.clone(),
            None => {
                edited.remove(at);
            }
        }
        let edited = edited.join("\n");
        let what = format!(
            "{name}: [{section}] {}",
            change.as_deref().unwrap_or(&format!("{key} removed"))
        );
        let r = catch_unwind(AssertUnwindSafe(|| -> Result<Option<String>, String> {
            let sc = Scenario::from_toml(&edited)?;
            sc.validate()?;
            let mut runner = Runner::new(&sc)?;
            for _ in 0..100u32.min(sc.ticks() as u32) {
                runner.step();
                let d = runner.last_duty();
                if d.iter().any(|d| !d.is_finite() || d.abs() > 1.0) {
                    return Ok(Some(format!("duty {d:?}")));
                }
            }
            Ok(None)
        }));
        match r {
            Err(_) => violations.push(format!("input {k}: panic: {what}")),
            Ok(Ok(Some(v))) => violations.push(format!("input {k}: {v}: {what}")),
            Ok(Ok(None)) => {}
            Ok(Err(msg)) => {
                if !names
                    .iter()
                    .any(|n| !n.is_empty() && msg.contains(n.as_str()))
                {
                    violations.push(format!(
                        "input {k}: refused without naming {names:?}: {what}: {msg}"
                    ));
                }
            }
        }
    }
    Outcome {
        inputs: n,
        violations,
    }
}

/// `n` friction parameter files with one adversarial value each: refused naming the field, or
/// accepted with finite parameters.
pub fn params(seed: u64, n: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e57_0005);
    const KEYS: [&str; 9] = [
        "sigma0",
        "sigma1",
        "sigma2",
        "coulomb",
        "stiction",
        "stribeck_velocity",
        "alpha",
        "damping_velocity",
        "mass",
    ];
    const GOOD: [&str; 9] = [
        "1e5", "316.23", "0.4", "1.0", "1.5", "1e-3", "2.0", "0.01", "1.0",
    ];
    let dir = std::env::temp_dir().join(format!("servo-fuzz-{}", std::process::id()));
    let mut violations = Vec::new();
    if std::fs::create_dir_all(&dir).is_err() {
        violations.push(format!("cannot create {}", dir.display()));
        return Outcome {
            inputs: 0,
            violations,
        };
    }
    let path = dir.join("params.toml");
    for k in 0..n {
        let bad = rng.random_range(0..KEYS.len());
        let value = toml_value(&mut rng);
        let text: String = KEYS
            .iter()
            .zip(GOOD)
            .enumerate()
            .map(|(i, (key, good))| {
                format!("{key} = {}\n", if i == bad { value.as_str() } else { good })
            })
            .collect();
        if std::fs::write(&path, &text).is_err() {
            violations.push("cannot write the parameter file".into());
            break;
        }
        match catch_unwind(|| host_sim::friction_params::load(&path)) {
            Err(_) => violations.push(format!("input {k}: panic: {} = {value}", KEYS[bad])),
            Ok(Ok((p, mass))) => {
                let finite = [
                    p.sigma0,
                    p.sigma1,
                    p.sigma2,
                    p.curve.coulomb,
                    p.curve.stiction,
                ]
                .iter()
                .all(|x| x.is_finite())
                    && mass.is_finite();
                if !finite {
                    violations.push(format!(
                        "input {k}: accepted non-finite: {} = {value}",
                        KEYS[bad]
                    ));
                }
            }
            Ok(Err(msg)) => {
                if !msg.contains(KEYS[bad]) {
                    violations.push(format!(
                        "input {k}: refused without naming {}: {value}: {msg}",
                        KEYS[bad]
                    ));
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Outcome {
        inputs: n,
        violations,
    }
}

/// `n` command lines built from the real subcommands and flags (clap's own description) with
/// adversarial values: parsing never panics.
pub fn cli(seed: u64, n: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e57_0006);
    let root = Cli::command();
    let mut vocab: Vec<(Vec<String>, Vec<String>)> = Vec::new();
    fn walk(c: &clap::Command, path: Vec<String>, out: &mut Vec<(Vec<String>, Vec<String>)>) {
        let flags = c
            .get_arguments()
            .filter_map(|a| a.get_long().map(|l| format!("--{l}")))
            .collect();
        out.push((path.clone(), flags));
        for s in c.get_subcommands() {
            let mut p = path.clone();
            p.push(s.get_name().to_string());
            walk(s, p, out);
        }
    }
    walk(&root, Vec::new(), &mut vocab);
    let mut violations = Vec::new();
    for k in 0..n {
        let (path, flags) = &vocab[rng.random_range(0..vocab.len())];
        let mut argv = vec!["servo-sim".to_string()];
        argv.extend(path.iter().cloned());
        for _ in 0..rng.random_range(0..5) {
            if !flags.is_empty() {
                argv.push(flags[rng.random_range(0..flags.len())].clone());
            }
            argv.push(match rng.random_range(0..3) {
                0 => toml_value(&mut rng),
                1 => "scenarios/default.toml".into(),
                _ => String::from_utf8_lossy(&[rng.random_range(32..127u8); 3]).into_owned(),
            });
        }
        if catch_unwind(|| {
            use clap::Parser;
            let _ = Cli::try_parse_from(&argv);
        })
        .is_err()
        {
            violations.push(format!("input {k}: panic parsing {argv:?}"));
        }
    }
    Outcome {
        inputs: n,
        violations,
    }
}

/// The shipped sweeps' texts.
fn shipped_sweeps() -> Vec<(String, String)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../host-sim/sweeps");
    let mut out: Vec<_> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter_map(|p| {
            let name = p.file_name()?.to_string_lossy().into_owned();
            Some((name, std::fs::read_to_string(&p).ok()?))
        })
        .collect();
    out.sort();
    out
}

/// Field paths a sweep variable may name: real ones, indexed past their ends, misspelt, and
/// malformed.
const FIELDS: [&str; 12] = [
    "plant.payload",
    "plant.link_mass_scale[0]",
    "motor.resistance[1]",
    "motor.resistance[7]",
    "motor.bus_voltage",
    "sensors.adc_noise",
    "control.payload",
    "friction.compensation",
    "simulation.seed",
    "simulation.duration",
    "motor.resistnce",
    "a..b[",
];

/// `n` sweep files, each a shipped one with one change: a value replaced by an adversarial
/// one (a variable's field by a path from [`FIELDS`] in a third of them), a key dropped, or an
/// unknown key added. A refused one must name the key it changed, its table or the case it
/// refused; an accepted one's first, middle and last cases must build and run 100 ticks with
/// every duty finite and within ±1.
pub fn sweeps(seed: u64, n: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e57_0007);
    let files = shipped_sweeps();
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../host-sim/sweeps");
    let mut violations = Vec::new();
    if files.is_empty() {
        violations.push("no shipped sweep found".into());
        return Outcome {
            inputs: 0,
            violations,
        };
    }
    for k in 0..n {
        let (name, text) = &files[rng.random_range(0..files.len())];
        let lines: Vec<&str> = text.lines().collect();
        let keys = assignments(text);
        let Some((at, section, key)) = keys.get(rng.random_range(0..keys.len().max(1))).cloned()
        else {
            continue;
        };
        let value = if key == "field" && rng.random_range(0..3) == 0 {
            format!("\"{}\"", FIELDS[rng.random_range(0..FIELDS.len())])
        } else {
            toml_value(&mut rng)
        };
        let (change, names) = match rng.random_range(0..10) {
            0 => (None, vec![key.clone(), section.clone()]),
            1 => (
                Some(format!("{}\nfuzz_unknown_key = 1.0", lines[at])),
                vec!["fuzz_unknown_key".into()],
            ),
            _ => (
                Some(format!("{key} = {value}")),
                vec![key.clone(), value.trim_matches('"').to_string()],
            ),
        };
        let mut edited: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        match &change {
            Some(c) => edited[at] = c.clone(),
            None => {
                edited.remove(at);
            }
        }
        let edited = edited.join("\n");
        let what = format!(
            "{name}: [{section}] {}",
            change.as_deref().unwrap_or(&format!("{key} removed"))
        );
        let r = catch_unwind(AssertUnwindSafe(|| -> Result<Option<String>, String> {
            let file: host_sim::sweep::spec::SweepFile =
                toml::from_str(&edited).map_err(|e| e.to_string())?;
            let sweep = host_sim::sweep::Sweep::new(file, &dir)?;
            let last = sweep.cases() - 1;
            for c in [0, last / 2, last] {
                let case = sweep.case(c)?;
                let mut runner = Runner::new(&case.scenario)?;
                for _ in 0..100u32.min(case.scenario.ticks() as u32) {
                    runner.step();
                    let d = runner.last_duty();
                    if d.iter().any(|d| !d.is_finite() || d.abs() > 1.0) {
                        return Ok(Some(format!("case {c}: duty {d:?}")));
                    }
                }
            }
            Ok(None)
        }));
        match r {
            Err(_) => violations.push(format!("input {k}: panic: {what}")),
            Ok(Ok(Some(v))) => violations.push(format!("input {k}: {v}: {what}")),
            Ok(Ok(None)) => {}
            Ok(Err(msg)) => {
                let named = names
                    .iter()
                    .any(|n| !n.is_empty() && msg.contains(n.as_str()))
                    || msg.contains("case ");
                if !named {
                    violations.push(format!(
                        "input {k}: refused without naming {names:?}: {what}: {msg}"
                    ));
                }
            }
        }
    }
    Outcome {
        inputs: n,
        violations,
    }
}
