//! Sweeps: one scenario run many times with fields varied over a grid or drawn from
//! distributions (Monte Carlo), the cases on every core, the outcome summed up.
//!
//! | module | what it is |
//! |---|---|
//! | [`spec`] | the sweep file, the cases it makes, each case's seed |
//! | [`field`] | a scenario field by its path, `motor.resistance[0]` |
//! | [`record`] | a case's row of `cases.csv`, and `summary.json` of a set of rows |
//!
//! [`run`] runs a shard's cases on a [`Pool`] (no trace kept: a case's memory is that of its
//! simulation) and [`write`] writes what a sweep directory holds: `cases.csv`,
//! `summary.json`, `sweep.toml` (the sweep, base inline), `run.json` (the shard, threads and
//! timing: the only file that differs between runs), `rms_histogram.png`,
//! `rms_vs_variables.png`, the worst clean cases as scenario files `worst-K-case-N.toml`
//! and the earliest to fault or diverge as `fault-K-case-N.toml`.
//! Shards' directories merged ([`merge`]) write the same files one unsharded run would,
//! byte for byte but `run.json`.

pub mod field;
pub mod record;
pub mod spec;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use plotters::prelude::*;

use crate::output::Staging;
use crate::pool::{Pool, Speedup};
use crate::runner::Runner;
pub use record::{CaseRecord, Metric};
pub use spec::{Case, Sweep};

/// Which of the cases one process runs: every `count`-th from `index` (`--shard I/N`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// I, from 0.
    pub index: u64,
    /// N, at least 1.
    pub count: u64,
}

impl Shard {
    /// All the cases.
    pub const ALL: Self = Self { index: 0, count: 1 };

    /// Parse `I/N` (`0 <= I < N`).
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("--shard {text}: expected I/N with 0 <= I < N, e.g. 0/4");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) = (i.parse().map_err(|_| bad())?, n.parse().map_err(|_| bad())?);
        if index < count {
            Ok(Self { index, count })
        } else {
            Err(bad())
        }
    }

    /// The shard's case indices among `cases`.
    pub fn indices(&self, cases: u64) -> Vec<u64> {
        (self.index..cases).step_by(self.count as usize).collect()
    }
}

/// A shard's run: its rows in case order and the pool's speedup.
pub struct Outcome {
    /// One row per case, in case order.
    pub rows: Vec<CaseRecord>,
    /// The cases' pool.
    pub speedup: Speedup,
}

/// Check every case of the sweep (on the pool; each built and dropped, so that a bad case in
/// another shard is found before this one runs), then run the cases of `shard`, each built
/// again in its worker (a case's memory is that of its simulation, whatever the count); `done`
/// is called with the number of cases finished after each. Traces are written as
/// `trace-case-N.csv` into `traces` if given. A case that fails to build is refused (naming it
/// and its values) before any case runs.
pub fn run(
    sweep: &Sweep,
    shard: Shard,
    pool: &Pool,
    traces: Option<&mut Staging>,
    done: impl Fn(u64) + Sync,
) -> Result<Outcome, String> {
    let all: Vec<u64> = (0..sweep.cases()).collect();
    let (checked, _) = pool.map(&all, |_, &c| sweep.case(c).map(drop));
    checked.into_iter().collect::<Result<Vec<()>, String>>()?;
    let indices = shard.indices(sweep.cases());
    let trace_paths: Option<Vec<PathBuf>> = traces.map(|st| {
        indices
            .iter()
            .map(|c| st.path(&format!("trace-case-{c}.csv")))
            .collect()
    });
    let finished = AtomicU64::new(0);
    let (rows, speedup) = pool.map(&indices, |k, &c| -> Result<CaseRecord, String> {
        let case = sweep.case(c)?;
        let mut runner = Runner::new(&case.scenario)?;
        let m = match &trace_paths {
            Some(paths) => {
                let mut w = crate::report::TraceWriter::create(&paths[k])?;
                let m = runner.run_streaming(|_| {}, |r| w.row(r))?;
                w.finish()?;
                m
            }
            None => runner
                .run_streaming(|_| {}, |_| Ok::<_, std::convert::Infallible>(()))
                .unwrap_or_else(|never| match never {}),
        };
        crate::interrupt::check().map_err(|i| i.to_string())?;
        done(finished.fetch_add(1, Ordering::Relaxed) + 1);
        Ok(CaseRecord::new(case.index, case.seed, &case.values, &m))
    });
    Ok(Outcome {
        rows: rows.into_iter().collect::<Result<_, _>>()?,
        speedup,
    })
}

/// Write a sweep directory's files for `rows` (in case order) into `staging`: the summary,
/// the rows, the resolved sweep, the plots and the worst cases; `run` is `run.json`.
pub fn write(
    staging: &mut Staging,
    sweep: &Sweep,
    rows: &[CaseRecord],
    run: &serde_json::Value,
) -> Result<serde_json::Value, String> {
    let fields = sweep.fields();
    let summary = record::summary(
        sweep.name(),
        sweep.cases(),
        &fields,
        rows,
        sweep.rank_by(),
        sweep.worst(),
    );
    let json = |v: &serde_json::Value| {
        serde_json::to_string_pretty(v)
            .map(|s| s + "\n")
            .map_err(|e| e.to_string())
    };
    let file = |st: &mut Staging, name: &str, text: String| {
        std::fs::write(st.path(name), text).map_err(|e| format!("{name}: {e}"))
    };
    file(staging, "summary.json", json(&summary)?)?;
    file(staging, "run.json", json(run)?)?;
    file(staging, "sweep.toml", sweep.resolved_toml()?)?;
    record::write_csv(&staging.path("cases.csv"), &fields, rows)?;
    plots(staging, sweep, rows)?;
    let k = sweep.rank_by().name();
    let clean = record::ranked_clean(rows, sweep.rank_by());
    let faulted = record::ranked_faulted(rows);
    let files = clean
        .iter()
        .take(sweep.worst())
        .enumerate()
        .map(|(n, r)| ("worst", n, r, format!("worst clean case {} by {k}", n + 1)))
        .chain(
            faulted
                .iter()
                .take(sweep.worst())
                .enumerate()
                .map(|(n, r)| {
                    (
                        "fault",
                        n,
                        r,
                        format!("case {} to fault or diverge", ordinal(n + 1)),
                    )
                }),
        );
    for (prefix, n, r, what) in files {
        let case = sweep.case(r.index)?;
        let outcome = if r.is_diverged() {
            format!("diverged: {}", r.diverged)
        } else if let Some(t) = r.first_fault_s {
            let plural = if r.faults == 1 { "" } else { "s" };
            format!(
                "{} fault{plural}, the first {} at {t} s",
                r.faults, r.first_fault
            )
        } else {
            format!("{k} = {}", r.metric(sweep.rank_by()))
        };
        // values as TOML writes them: quoted strings, so that none breaks the comment
        let values: Vec<String> = fields
            .iter()
            .zip(&r.values)
            .map(|(f, v)| match v.parse::<f64>() {
                Ok(_) => format!("{f} = {v}"),
                Err(_) => format!("{f} = {}", toml::Value::String(v.clone())),
            })
            .collect();
        let header = format!(
            "# {}: the {what} of {} ({outcome}); rerun with `servo-sim run FILE`\n# {}\n",
            sweep.name(),
            rows.len(),
            values.join(", "),
        );
        let body = toml::to_string(&case.scenario).map_err(|e| format!("case {}: {e}", r.index))?;
        file(
            staging,
            &format!("{prefix}-{}-case-{}.toml", n + 1, r.index),
            header + &body,
        )?;
    }
    Ok(summary)
}

/// "1st", "2nd", "3rd", "4th", ...
fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (1, 11) | (2, 12) | (3, 13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

/// `rms_histogram.png` (the ranking metric's histogram over the clean cases: no fault, no
/// divergence) and `rms_vs_variables.png` (the metric of the clean cases against each numeric
/// variable, blue; the faulted cases' values as red crosses along the top edge).
fn plots(staging: &mut Staging, sweep: &Sweep, rows: &[CaseRecord]) -> Result<(), String> {
    let k = sweep.rank_by();
    let clean = |r: &&CaseRecord| !r.is_diverged() && r.faults == 0;
    let ys: Vec<f64> = rows
        .iter()
        .filter(clean)
        .map(|r| r.metric(k))
        .filter(|y| y.is_finite())
        .collect();
    let left_out = rows.iter().filter(|r| !clean(r)).count();
    histogram(&staging.path("rms_histogram.png"), k.name(), &ys, left_out)?;
    let fields = sweep.fields();
    let numeric: Vec<(usize, &String)> = fields
        .iter()
        .enumerate()
        .filter(|(i, _)| rows.iter().all(|r| r.values[*i].parse::<f64>().is_ok()))
        .collect();
    if numeric.is_empty() {
        return Ok(());
    }
    let path = staging.path("rms_vs_variables.png");
    crate::report::font();
    let cols = numeric.len().min(3);
    let lines = numeric.len().div_ceil(cols);
    let root =
        BitMapBackend::new(&path, (420 * cols as u32, 320 * lines as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let value =
        |r: &CaseRecord, i: usize| r.values[i].parse::<f64>().ok().filter(|x| x.is_finite());
    for (area, (i, f)) in root.split_evenly((lines, cols)).iter().zip(&numeric) {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(clean)
            .filter_map(|r| Some((value(r, *i)?, r.metric(k))))
            .filter(|(_, y)| y.is_finite())
            .collect();
        let faulted: Vec<f64> = rows
            .iter()
            .filter(|r| !clean(r))
            .filter_map(|r| value(r, *i))
            .collect();
        let (x0, x1) = span(pts.iter().map(|p| p.0).chain(faulted.iter().copied()));
        let (y0, y1) = span(pts.iter().map(|p| p.1));
        let mut chart = ChartBuilder::on(area)
            .caption(f.as_str(), ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .y_desc(k.name())
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 2, BLUE.filled())))
            .map_err(|e| e.to_string())?;
        let top = y1 - 0.02 * (y1 - y0);
        chart
            .draw_series(faulted.iter().map(|&x| Cross::new((x, top), 3, RED)))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// The range of `v` padded 5 %; `(0, 1)` for none, a span about a single value.
fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if lo > hi {
        (0.0, 1.0)
    } else if lo == hi {
        let d = 0.5 * lo.abs().max(1e-9);
        (lo - d, hi + d)
    } else {
        (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    }
}

/// A histogram of `ys` in 30 bins; `left_out` cases (faulted, diverged) named in the title.
fn histogram(path: &Path, name: &str, ys: &[f64], left_out: usize) -> Result<(), String> {
    crate::report::font();
    let root = BitMapBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (lo, hi) = span(ys.iter().copied());
    const BINS: usize = 30;
    let width = (hi - lo) / BINS as f64;
    let mut counts = [0u32; BINS];
    for &y in ys {
        let b = (((y - lo) / width) as usize).min(BINS - 1);
        counts[b] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(0).max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{name} over {} clean cases ({left_out} faulted or diverged left out)",
                ys.len()
            ),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(50)
        .build_cartesian_2d(lo..hi, 0u32..top + top / 10 + 1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(name)
        .y_desc("cases")
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(counts.iter().enumerate().map(|(b, &c)| {
            let x0 = lo + b as f64 * width;
            Rectangle::new([(x0, 0), (x0 + width, c)], BLUE.mix(0.6).filled())
        }))
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Shards' directories joined: their sweeps must be one (`sweep.toml` byte for byte) and
/// their cases together every case once. Returns the sweep and the rows in case order.
pub fn merge(dirs: &[PathBuf]) -> Result<(Sweep, Vec<CaseRecord>), String> {
    let first = dirs.first().ok_or("merge: no directories given")?;
    let text_of = |d: &Path| {
        std::fs::read_to_string(d.join("sweep.toml"))
            .map_err(|e| format!("{}: {e}", d.join("sweep.toml").display()))
    };
    let text = text_of(first)?;
    for d in &dirs[1..] {
        if text_of(d)? != text {
            return Err(format!(
                "{}: not the sweep of {} (their sweep.toml files differ)",
                d.display(),
                first.display()
            ));
        }
    }
    let sweep = Sweep::load(&first.join("sweep.toml"))?;
    let fields = sweep.fields();
    let mut rows = Vec::new();
    for d in dirs {
        rows.extend(record::read_csv(&d.join("cases.csv"), &fields)?);
    }
    rows.sort_by_key(|r| r.index);
    for w in rows.windows(2) {
        if w[0].index == w[1].index {
            return Err(format!(
                "merge: case {} is in two of the directories",
                w[0].index
            ));
        }
    }
    if let Some(r) = rows.iter().find(|r| r.index >= sweep.cases()) {
        return Err(format!(
            "merge: case {} is past the sweep's {} cases",
            r.index,
            sweep.cases()
        ));
    }
    // each row's seed is this build's for its case: a shard of another version, whose cases
    // are drawn differently, is not merged
    for r in &rows {
        let seed = sweep.case(r.index)?.seed;
        if seed != r.seed {
            return Err(format!(
                "merge: case {} has seed {} in its cases.csv, but this servo-sim draws seed \
                 {seed} for it: the shard was run by another version",
                r.index, r.seed
            ));
        }
    }
    if rows.len() as u64 != sweep.cases() {
        let missing = (0..sweep.cases())
            .find(|c| rows.binary_search_by_key(c, |r| r.index).is_err())
            .unwrap_or(0);
        return Err(format!(
            "merge: {} of the sweep's {} cases are missing (the first: case {missing}): a shard is not given",
            sweep.cases() - rows.len() as u64,
            sweep.cases()
        ));
    }
    Ok((sweep, rows))
}
