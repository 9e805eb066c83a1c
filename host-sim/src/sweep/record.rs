//! One case's outcome as a row of `cases.csv` ([`CaseRecord`]), and what a set of rows sums
//! up to: `summary.json` ([`summary`]).
//!
//! Every number is written in its shortest form that reads back as the same `f64`, and the
//! summary is computed from the rows in case order, so a summary of rows read back from
//! shards' `cases.csv` files is byte for byte that of the run that wrote them in one go.

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::runner::Metrics;

/// A metric of a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// RMS end-effector error, mm.
    #[default]
    RmsTaskErrorMm,
    /// Largest end-effector error, mm.
    MaxTaskErrorMm,
    /// RMS shoulder angle error, rad.
    RmsJointErrorShoulderRad,
    /// RMS elbow angle error, rad.
    RmsJointErrorElbowRad,
    /// Peak shoulder current, A.
    PeakCurrentShoulderA,
    /// Peak elbow current, A.
    PeakCurrentElbowA,
}

impl Metric {
    /// Every metric, in the order of the columns.
    pub const ALL: [Self; 6] = [
        Self::RmsTaskErrorMm,
        Self::MaxTaskErrorMm,
        Self::RmsJointErrorShoulderRad,
        Self::RmsJointErrorElbowRad,
        Self::PeakCurrentShoulderA,
        Self::PeakCurrentElbowA,
    ];

    /// The column name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::RmsTaskErrorMm => "rms_task_error_mm",
            Self::MaxTaskErrorMm => "max_task_error_mm",
            Self::RmsJointErrorShoulderRad => "rms_joint_error_shoulder_rad",
            Self::RmsJointErrorElbowRad => "rms_joint_error_elbow_rad",
            Self::PeakCurrentShoulderA => "peak_current_shoulder_a",
            Self::PeakCurrentElbowA => "peak_current_elbow_a",
        }
    }

    /// Its value in a run's metrics.
    pub const fn of(self, m: &Metrics) -> f64 {
        match self {
            Self::RmsTaskErrorMm => m.rms_task_error_mm,
            Self::MaxTaskErrorMm => m.max_task_error_mm,
            Self::RmsJointErrorShoulderRad => m.rms_joint_error_rad[0],
            Self::RmsJointErrorElbowRad => m.rms_joint_error_rad[1],
            Self::PeakCurrentShoulderA => m.peak_current_a[0],
            Self::PeakCurrentElbowA => m.peak_current_a[1],
        }
    }

    const fn column(self) -> usize {
        self as usize
    }
}

/// One case's row.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseRecord {
    /// Case index.
    pub index: u64,
    /// Its scenario's seed.
    pub seed: u64,
    /// Each variable's value as text (a number in its shortest exact form, a string bare).
    pub values: Vec<String>,
    /// The metrics, in [`Metric::ALL`]'s order.
    pub metrics: [f64; 6],
    /// Faults the drives latched.
    pub faults: usize,
    /// The first: `"<joint> <fault>"`, empty if none.
    pub first_fault: String,
    /// When it latched, s from the start (to the microsecond).
    pub first_fault_s: Option<f64>,
    /// What diverged, empty if the run did not.
    pub diverged: String,
}

/// A variable's value as `cases.csv` holds it.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => format!("{x}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::String(s) => s.clone(),
        toml::Value::Boolean(b) => b.to_string(),
        other => other.to_string(),
    }
}

impl CaseRecord {
    /// The row of case `index` (seed `seed`, values `values`) that ran to `m`.
    pub fn new(index: u64, seed: u64, values: &[toml::Value], m: &Metrics) -> Self {
        Self {
            index,
            seed,
            values: values.iter().map(value_text).collect(),
            metrics: Metric::ALL.map(|k| k.of(m)),
            faults: m.faults.len(),
            first_fault: m
                .faults
                .first()
                .map(|f| format!("{} {:?}", f.joint, f.fault))
                .unwrap_or_default(),
            first_fault_s: m.faults.first().map(|f| (f.t * 1e6).round() / 1e6),
            diverged: m
                .diverged
                .as_ref()
                .map(|d| d.to_string())
                .unwrap_or_default(),
        }
    }

    /// Whether the run diverged.
    pub fn is_diverged(&self) -> bool {
        !self.diverged.is_empty()
    }

    /// Metric `k`.
    pub const fn metric(&self, k: Metric) -> f64 {
        self.metrics[k.column()]
    }
}

/// The header of `cases.csv` for these variable fields.
pub fn header(fields: &[String]) -> Vec<String> {
    let mut h = vec!["case".to_string(), "seed".to_string()];
    h.extend(fields.iter().cloned());
    h.extend(Metric::ALL.iter().map(|m| m.name().to_string()));
    h.extend(["faults", "first_fault", "first_fault_s", "diverged"].map(String::from));
    h
}

/// Write `rows` as `cases.csv`.
pub fn write_csv(
    path: &std::path::Path,
    fields: &[String],
    rows: &[CaseRecord],
) -> Result<(), String> {
    let shown = |e: csv::Error| format!("{}: {e}", path.display());
    let mut w = csv::Writer::from_path(path).map_err(shown)?;
    w.write_record(header(fields)).map_err(shown)?;
    for r in rows {
        let mut rec = vec![r.index.to_string(), r.seed.to_string()];
        rec.extend(r.values.iter().cloned());
        rec.extend(r.metrics.iter().map(|x| format!("{x}")));
        rec.extend([
            r.faults.to_string(),
            r.first_fault.clone(),
            r.first_fault_s.map(|t| format!("{t}")).unwrap_or_default(),
            r.diverged.clone(),
        ]);
        w.write_record(rec).map_err(shown)?;
    }
    w.flush().map_err(|e| format!("{}: {e}", path.display()))
}

/// Read a `cases.csv` written for these fields (its header checked).
pub fn read_csv(path: &std::path::Path, fields: &[String]) -> Result<Vec<CaseRecord>, String> {
    let shown = |e: String| format!("{}: {e}", path.display());
    let mut r = csv::Reader::from_path(path).map_err(|e| shown(e.to_string()))?;
    let want = header(fields);
    let got: Vec<String> = r
        .headers()
        .map_err(|e| shown(e.to_string()))?
        .iter()
        .map(String::from)
        .collect();
    if got != want {
        return Err(shown(format!(
            "its columns are not this sweep's: {} (expected {})",
            got.join(","),
            want.join(",")
        )));
    }
    let n = fields.len();
    let mut rows = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| shown(e.to_string()))?;
        let at = |col: usize, what: &str| {
            shown(format!("row {}: {} is not {what}", line + 1, want[col]))
        };
        let int = |col: usize| {
            rec[col]
                .parse::<u64>()
                .map_err(|_| at(col, "a whole number"))
        };
        let mut metrics = [0.0; 6];
        for (k, m) in metrics.iter_mut().enumerate() {
            *m = rec[2 + n + k]
                .parse()
                .map_err(|_| at(2 + n + k, "a number"))?;
        }
        rows.push(CaseRecord {
            index: int(0)?,
            seed: int(1)?,
            values: (0..n).map(|i| rec[2 + i].to_string()).collect(),
            metrics,
            faults: int(8 + n)? as usize,
            first_fault: rec[9 + n].to_string(),
            first_fault_s: match &rec[10 + n] {
                "" => None,
                t => Some(t.parse().map_err(|_| at(10 + n, "a time"))?),
            },
            diverged: rec[11 + n].to_string(),
        });
    }
    Ok(rows)
}

/// The `p`-quantile of sorted `xs` by linear interpolation between order statistics
/// (`h = (n - 1) p`, NumPy's default); NaN for none.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let (lo, frac) = (h.floor() as usize, h - h.floor());
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + frac * (sorted[hi] - sorted[lo])
}

/// Mean and sample standard deviation (`n - 1`; NaN for one value), summed in order.
fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, if xs.len() > 1 { var.sqrt() } else { f64::NAN })
}

/// Pearson correlation of two equal-length series; NaN if either is constant.
fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let (mx, _) = mean_std(x);
    let (my, _) = mean_std(y);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    let syy: f64 = y.iter().map(|b| (b - my) * (b - my)).sum();
    sxy / (sxx * syy).sqrt()
}

/// Ranks 1..n, ties given their mean rank.
fn ranks(x: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && x[order[j + 1]] == x[order[i]] {
            j += 1;
        }
        let mean_rank = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = mean_rank;
        }
        i = j + 1;
    }
    r
}

/// `|x - median(x)|`: a value's distance from the middle, for effects that go both ways.
fn deviation(x: &[f64]) -> Vec<f64> {
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    let m = quantile(&sorted, 0.5);
    x.iter().map(|v| (v - m).abs()).collect()
}

/// A number for JSON: null if not finite.
fn num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// The clean cases (no fault, no divergence) ranked worst first by `rank_by` (largest first),
/// ties by index.
pub fn ranked_clean(rows: &[CaseRecord], rank_by: Metric) -> Vec<&CaseRecord> {
    let mut r: Vec<&CaseRecord> = rows
        .iter()
        .filter(|r| r.faults == 0 && !r.is_diverged())
        .collect();
    r.sort_by(|a, b| {
        b.metric(rank_by)
            .total_cmp(&a.metric(rank_by))
            .then(a.index.cmp(&b.index))
    });
    r
}

/// The other cases: the diverged ones, then the faulted ones by the time of their first
/// fault (earliest first), ties by index.
pub fn ranked_faulted(rows: &[CaseRecord]) -> Vec<&CaseRecord> {
    let mut r: Vec<&CaseRecord> = rows
        .iter()
        .filter(|r| r.faults > 0 || r.is_diverged())
        .collect();
    r.sort_by(|a, b| {
        b.is_diverged()
            .cmp(&a.is_diverged())
            .then(
                a.first_fault_s
                    .unwrap_or(f64::INFINITY)
                    .total_cmp(&b.first_fault_s.unwrap_or(f64::INFINITY)),
            )
            .then(a.index.cmp(&b.index))
    });
    r
}

/// `summary.json` of `rows` (in case order): per metric over the clean cases (no fault, no
/// divergence: a faulted arm stops, and its tracking error is not the tuning's) the mean,
/// standard deviation, percentiles 5/50/95, extremes and the worst case; per numeric variable
/// its range, its correlation (Pearson, and Spearman's on ranks) with `rank_by` over the clean
/// cases, and the rank correlations with faulting (1 for a faulted case, 0 else) over those
/// that did not diverge of its value and of its distance from its median (an effect that goes
/// both ways, a resistance off either way); the faulted and diverged counts and the first
/// faults by kind; the worst `worst` clean cases and the `worst` earliest to fault or diverge.
pub fn summary(
    name: &str,
    cases: u64,
    fields: &[String],
    rows: &[CaseRecord],
    rank_by: Metric,
    worst: usize,
) -> Value {
    let ok: Vec<&CaseRecord> = rows.iter().filter(|r| !r.is_diverged()).collect();
    let clean: Vec<&CaseRecord> = ok.iter().copied().filter(|r| r.faults == 0).collect();
    let mut metrics = serde_json::Map::new();
    for k in Metric::ALL {
        let xs: Vec<f64> = clean.iter().map(|r| r.metric(k)).collect();
        let mut sorted = xs.clone();
        sorted.sort_by(f64::total_cmp);
        let (mean, std) = if xs.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            mean_std(&xs)
        };
        let worst_case = clean.iter().max_by(|a, b| {
            a.metric(k)
                .total_cmp(&b.metric(k))
                .then(b.index.cmp(&a.index))
        });
        metrics.insert(
            k.name().to_string(),
            json!({
                "mean": num(mean),
                "std": num(std),
                "p5": num(quantile(&sorted, 0.05)),
                "p50": num(quantile(&sorted, 0.5)),
                "p95": num(quantile(&sorted, 0.95)),
                "min": num(sorted.first().copied().unwrap_or(f64::NAN)),
                "max": num(sorted.last().copied().unwrap_or(f64::NAN)),
                "worst_case": worst_case.map(|r| r.index),
            }),
        );
    }
    let y: Vec<f64> = clean.iter().map(|r| r.metric(rank_by)).collect();
    let faulted: Vec<f64> = ok
        .iter()
        .map(|r| f64::from(u8::from(r.faults > 0)))
        .collect();
    let numbers = |set: &[&CaseRecord], i: usize| -> Option<Vec<f64>> {
        set.iter()
            .map(|r| r.values[i].parse::<f64>().ok())
            .collect()
    };
    let mut variables = Vec::new();
    for (i, f) in fields.iter().enumerate() {
        let entry = match (numbers(&clean, i), numbers(&ok, i)) {
            (Some(x), Some(all)) if !all.is_empty() => {
                let lo = all.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                json!({
                    "field": f,
                    "min": num(lo),
                    "max": num(hi),
                    "correlation": num(pearson(&x, &y)),
                    "rank_correlation": num(pearson(&ranks(&x), &ranks(&y))),
                    "fault_rank_correlation": num(pearson(&ranks(&all), &ranks(&faulted))),
                    "fault_deviation_rank_correlation": num(pearson(&ranks(&deviation(&all)), &ranks(&faulted))),
                })
            }
            _ => json!({ "field": f }),
        };
        variables.push(entry);
    }
    let case_json = |r: &CaseRecord| {
        let values: serde_json::Map<String, Value> = fields
            .iter()
            .zip(&r.values)
            .map(|(f, v)| (f.clone(), json!(v)))
            .collect();
        json!({
            "case": r.index,
            "values": values,
            rank_by.name(): num(r.metric(rank_by)),
            "faults": r.faults,
            "first_fault": r.first_fault,
            "first_fault_s": r.first_fault_s,
            "diverged": r.diverged,
        })
    };
    let worst_cases: Vec<Value> = ranked_clean(rows, rank_by)
        .into_iter()
        .take(worst)
        .map(case_json)
        .collect();
    let earliest_faults: Vec<Value> = ranked_faulted(rows)
        .into_iter()
        .take(worst)
        .map(case_json)
        .collect();
    // the cases' first faults by joint and kind
    let mut first_faults = std::collections::BTreeMap::<String, usize>::new();
    for r in rows.iter().filter(|r| r.faults > 0) {
        *first_faults.entry(r.first_fault.clone()).or_default() += 1;
    }
    json!({
        "sweep": name,
        "cases": cases,
        "cases_run": rows.len(),
        "clean_cases": clean.len(),
        "faulted_cases": rows.iter().filter(|r| r.faults > 0).count(),
        "diverged_cases": rows.len() - ok.len(),
        "first_faults": first_faults,
        "rank_by": rank_by.name(),
        "metrics": metrics,
        "variables": variables,
        "worst_cases": worst_cases,
        "earliest_faults": earliest_faults,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_as_numpy_does() {
        let xs: Vec<f64> = (1..=10).map(f64::from).collect();
        // numpy.percentile(range(1, 11), [5, 50, 95]) = 1.45, 5.5, 9.55
        assert!((quantile(&xs, 0.05) - 1.45).abs() < 1e-12);
        assert!((quantile(&xs, 0.5) - 5.5).abs() < 1e-12);
        assert!((quantile(&xs, 0.95) - 9.55).abs() < 1e-12);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn correlations_of_known_series() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [1.0, 4.0, 9.0, 16.0, 25.0];
        // monotone: Spearman 1; Pearson of x and x^2 on 1..5: 60 / sqrt(10 * 374)
        assert!((pearson(&ranks(&x), &ranks(&y)) - 1.0).abs() < 1e-12);
        assert!((pearson(&x, &y) - 60.0 / 3740f64.sqrt()).abs() < 1e-12);
        assert_eq!(ranks(&[3.0, 1.0, 3.0, 2.0]), [3.5, 1.0, 3.5, 2.0]);
        let (m, s) = mean_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(m, 5.0);
        assert!((s - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
    }

    fn row(index: u64, rms: f64, faults: usize, diverged: &str) -> CaseRecord {
        CaseRecord {
            index,
            seed: index * 7,
            values: vec![format!("{}", 0.1 * index as f64)],
            metrics: [rms, 2.0 * rms, f64::NAN, f64::INFINITY, 1.0, 1.0],
            faults,
            first_fault: if faults > 0 {
                "elbow MotionResidual".into()
            } else {
                String::new()
            },
            first_fault_s: (faults > 0).then_some(0.3 - 0.1 * index as f64),
            diverged: diverged.to_string(),
        }
    }

    /// Written and read back, the rows are the same bit for bit, and so is their summary.
    #[test]
    fn rows_round_trip_through_csv_exactly() {
        let dir = std::env::temp_dir().join(format!("sweep-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cases.csv");
        let fields = vec!["plant.payload".to_string()];
        let rows: Vec<CaseRecord> = (0..50)
            .map(|i| {
                row(
                    i,
                    0.035 + 1e-3 * (i as f64).sin() / 3.0,
                    usize::from(i == 9),
                    "",
                )
            })
            .collect();
        write_csv(&path, &fields, &rows).unwrap();
        let back = read_csv(&path, &fields).unwrap();
        // NaN is not equal to itself: compare the bits
        let bits = |r: &[CaseRecord]| -> Vec<(Vec<String>, Vec<u64>, Option<u64>)> {
            r.iter()
                .map(|r| {
                    (
                        r.values.clone(),
                        r.metrics.map(f64::to_bits).to_vec(),
                        r.first_fault_s.map(f64::to_bits),
                    )
                })
                .collect()
        };
        assert_eq!(bits(&back), bits(&rows));
        assert_eq!(back[9].first_fault, "elbow MotionResidual");
        let s =
            |r: &[CaseRecord]| summary("t", 50, &fields, r, Metric::RmsTaskErrorMm, 3).to_string();
        assert_eq!(s(&back), s(&rows));
        let e = read_csv(&path, &["motor.inductance".to_string()]).unwrap_err();
        assert!(e.contains("its columns are not this sweep's"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_worst_clean_by_metric_the_faulted_by_time() {
        let rows = [
            row(0, 0.5, 0, ""),
            row(1, 0.1, 1, ""),
            row(2, 0.2, 0, "q1 at 1 s"),
            row(3, 0.9, 0, ""),
            row(4, 0.3, 2, ""),
        ];
        let idx = |r: Vec<&CaseRecord>| r.iter().map(|r| r.index).collect::<Vec<_>>();
        assert_eq!(idx(ranked_clean(&rows, Metric::RmsTaskErrorMm)), [3, 0]);
        // diverged first, then by fault time: case 4 at -0.1 s before case 1 at 0.2 s
        assert_eq!(idx(ranked_faulted(&rows)), [2, 4, 1]);
        let s = summary("t", 5, &["x".into()], &rows, Metric::RmsTaskErrorMm, 2);
        assert_eq!(s["diverged_cases"], 1);
        assert_eq!(s["faulted_cases"], 2);
        // statistics over the two clean ones
        let m = &s["metrics"]["rms_task_error_mm"];
        assert_eq!(m["max"], 0.9);
        assert_eq!(m["worst_case"], 3);
        assert!((m["mean"].as_f64().unwrap() - 0.7).abs() < 1e-12);
        assert_eq!(s["clean_cases"], 2);
        assert_eq!(
            s["first_faults"],
            serde_json::json!({"elbow MotionResidual": 2})
        );
        assert_eq!(s["earliest_faults"][0]["case"], 2);
        // one value: no standard deviation
        let one = summary("t", 1, &["x".into()], &rows[..1], Metric::RmsTaskErrorMm, 1);
        assert!(one["metrics"]["rms_task_error_mm"]["std"].is_null());
        assert_eq!(s["worst_cases"].as_array().unwrap().len(), 2);
    }
}
