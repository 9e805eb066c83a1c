//! `servo-sim sweep`: a scenario run over a grid or Monte Carlo draws of its fields
//! ([`crate::sweep`]), the cases on a thread pool, optionally one shard of them; and
//! `servo-sim merge`: shards' directories joined into what one run would have written.

use std::path::PathBuf;

use super::Failure;
use super::common::{print_written, progress_cases};
use crate::output::Staging;
use crate::pool::Pool;
use crate::sweep::{self, Shard, Sweep};

/// Arguments of `servo-sim sweep`.
#[derive(clap::Args, Clone)]
pub struct SweepArgs {
    /// The sweep file (TOML: base scenario, variables; see `host-sim/sweeps/`).
    sweep: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Worker threads [default: one per core].
    #[arg(long)]
    jobs: Option<usize>,
    /// Run every N-th case from I only (`I/N`, 0 <= I < N); `servo-sim merge` joins the shards.
    #[arg(long)]
    shard: Option<String>,
    /// Write each case's trace, DIR/trace-case-N.csv (none by default: a case keeps no rows).
    #[arg(long)]
    traces: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Arguments of `servo-sim merge`.
#[derive(clap::Args, Clone)]
pub struct MergeArgs {
    /// The shards' output directories.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

/// Run `servo-sim sweep`: every case checked, then run on the pool; the sweep directory
/// written ([`sweep::write`]) and the figures printed. A sweep with diverged cases is written
/// whole and then [`Failure::Diverged`].
pub fn sweep(a: &SweepArgs) -> Result<(), Failure> {
    let shard = a.shard.as_deref().map_or(Ok(Shard::ALL), Shard::parse)?;
    let sw = Sweep::load(&a.sweep)?;
    let pool = Pool::new(a.jobs)?;
    let mut staging = Staging::new(&a.out)?;
    let n = shard.indices(sw.cases()).len() as u64;
    let pb = progress_cases(n, a.quiet);
    let outcome = sweep::run(
        &sw,
        shard,
        &pool,
        a.traces.then_some(&mut staging),
        |done| pb.set_position(done),
    )?;
    pb.finish_and_clear();
    let s = &outcome.speedup;
    let run = serde_json::json!({
        "shard": { "index": shard.index, "count": shard.count },
        "cases": n,
        "parallel": s.json(),
        "cases_per_second": if s.wall_seconds > 0.0 { n as f64 / s.wall_seconds } else { 0.0 },
    });
    let summary = sweep::write(&mut staging, &sw, &outcome.rows, &run)?;
    let files = staging.commit()?;
    report("sweep", &sw, &summary);
    println!("  {}", s.describe("cases"));
    print_written(&files);
    diverged(&summary)
}

/// Run `servo-sim merge`: the shards checked and joined, the sweep directory written as one
/// run would have.
pub fn merge(a: &MergeArgs) -> Result<(), Failure> {
    let (sw, rows) = sweep::merge(&a.dirs)?;
    let mut staging = Staging::new(&a.out)?;
    let run = serde_json::json!({
        "merged_from": a.dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
        "cases": rows.len(),
    });
    let summary = sweep::write(&mut staging, &sw, &rows, &run)?;
    let files = staging.commit()?;
    report("merge", &sw, &summary);
    print_written(&files);
    diverged(&summary)
}

/// The summary's headline: the ranking metric's percentiles and the worst cases.
fn report(command: &str, sw: &Sweep, s: &serde_json::Value) {
    let k = sw.rank_by().name();
    let m = &s["metrics"][k];
    println!(
        "servo-sim {command}: {}: {} of {} cases, {} faulted, {} diverged",
        sw.name(),
        s["cases_run"],
        s["cases"],
        s["faulted_cases"],
        s["diverged_cases"]
    );
    let f = |v: &serde_json::Value| v.as_f64().map_or("-".to_string(), |x| format!("{x:.4}"));
    println!(
        "  {k} over the {} clean cases: mean {} std {} p5 {} p50 {} p95 {} max {} (case {})",
        s["clean_cases"],
        f(&m["mean"]),
        f(&m["std"]),
        f(&m["p5"]),
        f(&m["p50"]),
        f(&m["p95"]),
        f(&m["max"]),
        m["worst_case"]
    );
    if let Some(f) = s["first_faults"].as_object().filter(|f| !f.is_empty()) {
        let kinds: Vec<String> = f.iter().map(|(k, n)| format!("{k}: {n}")).collect();
        println!("  first faults: {}", kinds.join(", "));
    }
    if let Some(vars) = s["variables"].as_array() {
        println!(
            "  rank correlations of each variable: with {k} (clean cases), with faulting, and of \
             its distance from its median with faulting:"
        );
        for v in vars
            .iter()
            .filter(|v| v.get("fault_rank_correlation").is_some())
        {
            let c = |key: &str| {
                v[key]
                    .as_f64()
                    .map_or("-".to_string(), |x| format!("{x:+.3}"))
            };
            println!(
                "    {:<28} {:>7} {:>7} {:>7}",
                v["field"].as_str().unwrap_or(""),
                c("rank_correlation"),
                c("fault_rank_correlation"),
                c("fault_deviation_rank_correlation")
            );
        }
    }
}

fn diverged(s: &serde_json::Value) -> Result<(), Failure> {
    match s["diverged_cases"].as_u64() {
        Some(0) | None => Ok(()),
        Some(n) => Err(Failure::Diverged(format!(
            "{n} cases diverged (their rows say where; the output is written)"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::super::Command;
    use super::super::common::testing::{is_png, parse, read_json, tmpdir};
    use super::*;

    /// 12 cases of 0.05 s of the default: a grid of two compensations by 6 draws of a payload
    /// and of the current-sense noise.
    const SWEEP: &str = r#"
name = "unit"
seed = 11
samples = 6
worst = 3
[overrides.simulation]
duration = 0.05
[[variables]]
field = "friction.compensation"
values = ["static", "lugre"]
[[variables]]
field = "plant.payload"
value = { uniform = [0.0, 2.0] }
[[variables]]
field = "sensors.adc_noise"
value = { log-normal = { median = 0.02, sigma = 0.5 } }
"#;

    fn run_sweep(dir: &std::path::Path, out: &str, extra: &[&str]) -> std::path::PathBuf {
        let file = dir.join("unit.toml");
        std::fs::write(&file, SWEEP).unwrap();
        let out = dir.join(out);
        let args = [
            &[
                "sweep",
                file.to_str().unwrap(),
                "--quiet",
                "--out",
                out.to_str().unwrap(),
            ],
            extra,
        ]
        .concat();
        let Command::Sweep(a) = parse(&args) else {
            panic!("not sweep");
        };
        sweep(&a).unwrap();
        out
    }

    fn read(p: &std::path::Path) -> String {
        std::fs::read_to_string(p).unwrap()
    }

    /// One thread or two, or three shards merged: the same cases.csv and summary.json byte
    /// for byte, and the same worst-case files.
    #[test]
    fn threads_and_shards_do_not_change_a_byte() {
        let d = tmpdir("sweep");
        let one = run_sweep(&d, "one", &["--jobs", "1"]);
        let two = run_sweep(&d, "two", &["--jobs", "2"]);
        let shards: Vec<_> = (0..3)
            .map(|i| {
                run_sweep(
                    &d,
                    &format!("s{i}"),
                    &["--jobs", "2", "--shard", &format!("{i}/3")],
                )
            })
            .collect();
        let merged = d.join("merged");
        let mut args = vec!["merge".to_string()];
        args.extend(shards.iter().map(|s| s.display().to_string()));
        args.extend(["--out".to_string(), merged.display().to_string()]);
        let Command::Merge(m) = parse(&args.iter().map(String::as_str).collect::<Vec<_>>()) else {
            panic!("not merge");
        };
        merge(&m).unwrap();
        let csv = read(&one.join("cases.csv"));
        assert_eq!(csv.lines().count(), 1 + 12);
        for f in ["cases.csv", "summary.json", "sweep.toml"] {
            assert_eq!(read(&one.join(f)), read(&two.join(f)), "{f}: jobs 1 and 2");
            assert_eq!(
                read(&one.join(f)),
                read(&merged.join(f)),
                "{f}: merged shards"
            );
        }
        // a shard holds its cases only: 0, 3, 6, 9
        let shard0: Vec<String> = read(&shards[0].join("cases.csv"))
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap().to_string())
            .collect();
        assert_eq!(shard0, ["0", "3", "6", "9"]);
        let s = read_json(&one.join("summary.json"));
        assert_eq!(
            (s["cases"].as_u64(), s["cases_run"].as_u64()),
            (Some(12), Some(12))
        );
        let worst = s["worst_cases"][0]["case"].as_u64().unwrap();
        let file = one.join(format!("worst-1-case-{worst}.toml"));
        assert_eq!(
            read(&file),
            read(&merged.join(format!("worst-1-case-{worst}.toml")))
        );
        // the worst case's file runs as it is, to the metric its row gives
        let sc = crate::scenario::Scenario::load(&file).unwrap();
        let (_, m) = crate::runner::Runner::new(&sc).unwrap().run(|_| {});
        let rms = s["worst_cases"][0]["rms_task_error_mm"].as_f64().unwrap();
        assert_eq!(m.rms_task_error_mm, rms);
        assert!(
            is_png(&one.join("rms_histogram.png")) && is_png(&one.join("rms_vs_variables.png"))
        );
        // two shards of three do not make the sweep
        let e = crate::sweep::merge(&shards[..2]).err().unwrap();
        assert!(
            e.contains("4 of the sweep's 12 cases are missing (the first: case 2)"),
            "{e}"
        );
        let e = crate::sweep::merge(&[shards[0].clone(), shards[0].clone()])
            .err()
            .unwrap();
        assert!(e.contains("case 0 is in two of the directories"), "{e}");
    }

    /// A case the scenario refuses stops the sweep before anything runs or is written.
    #[test]
    fn a_bad_case_writes_nothing() {
        let d = tmpdir("sweep-bad");
        let file = d.join("bad.toml");
        std::fs::write(
            &file,
            "[[variables]]\nfield = \"motor.inductance[1]\"\nvalues = [1e-3, 0.0]\n",
        )
        .unwrap();
        let out = d.join("out");
        let Command::Sweep(a) = parse(&[
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]) else {
            panic!("not sweep");
        };
        let e = sweep(&a).unwrap_err();
        assert_eq!(e.exit_code(), crate::cli::EXIT_REFUSED);
        assert!(
            e.to_string().contains(
                "case 1 (motor.inductance[1] = 0.0): motor.inductance = [0.0014, 0.0] (elbow)"
            ),
            "{e}"
        );
        assert!(!out.exists());
        let Command::Sweep(a) = parse(&["sweep", file.to_str().unwrap(), "--shard", "3/3"]) else {
            panic!("not sweep");
        };
        assert_eq!(
            sweep(&a).unwrap_err().to_string(),
            "--shard 3/3: expected I/N with 0 <= I < N, e.g. 0/4"
        );
    }
}
