//! `servo_sim._servo_sim`: host-sim's `run`, `compare`, `sweep` and `merge` for Python
//! (pyo3). Each simulation runs with the GIL released; a scenario host-sim refuses raises
//! `ScenarioError` (a `ValueError`) with host-sim's message, which names the field and value;
//! a run that diverged raises `DivergedError`.

use std::path::{Path, PathBuf};

use host_sim::cli::compare::cases as compare_cases;
use host_sim::cli::{comp_name, set_name};
use host_sim::output::Staging;
use host_sim::pool::Pool;
use host_sim::report::{self, TRACE_HEADER, trace_columns};
use host_sim::runner::{Runner, TraceRow};
use host_sim::scenario::{DEFAULT_TOML, Scenario};
use host_sim::sweep::{self as hsweep, CaseRecord, Metric, Shard, Sweep, record, spec::SweepFile};
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

pyo3::create_exception!(
    servo_sim,
    ScenarioError,
    PyValueError,
    "A scenario or sweep host-sim refuses; the message names the field and value."
);
pyo3::create_exception!(
    servo_sim,
    DivergedError,
    PyRuntimeError,
    "A simulation left its bounds (what, which joint, when)."
);

fn refused(e: String) -> PyErr {
    ScenarioError::new_err(e)
}

/// A Python value as a TOML value (None has no TOML form).
fn to_toml(v: &Bound<'_, PyAny>, at: &str) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(v.extract()?))
    } else if v.is_instance_of::<PyInt>() {
        Ok(toml::Value::Integer(v.extract()?))
    } else if v.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(v.extract()?))
    } else if v.is_instance_of::<PyString>() {
        Ok(toml::Value::String(v.extract()?))
    } else if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err(format!("{at}: keys must be str")))?;
            let here = if at.is_empty() {
                k.clone()
            } else {
                format!("{at}.{k}")
            };
            t.insert(k, to_toml(&x, &here)?);
        }
        Ok(toml::Value::Table(t))
    } else if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, x) in v.try_iter()?.enumerate() {
            a.push(to_toml(&x?, &format!("{at}[{i}]"))?);
        }
        Ok(toml::Value::Array(a))
    } else if let Ok(x) = v.extract::<f64>() {
        // numpy scalars and other numbers
        Ok(toml::Value::Float(x))
    } else {
        Err(PyTypeError::new_err(format!(
            "{at}: {} has no TOML form",
            v.get_type().name()?
        )))
    }
}

/// A TOML value as a Python object.
fn to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(x) => x.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any(),
        toml::Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// A JSON value as a Python object (through Python's json module, as summary.json reads).
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// What a `scenario` argument holds: a file, TOML text, or a parsed table.
enum Source {
    Path(PathBuf),
    Text(String),
}

/// Read a scenario- or sweep-like argument: `os.PathLike`, a `str` naming an existing file
/// (or ending in `.toml` on one line: a missing file is named as such), TOML text, or a dict.
fn source(arg: &Bound<'_, PyAny>) -> PyResult<Source> {
    if let Ok(s) = arg.cast::<PyString>() {
        let s: String = s.extract()?;
        let s = s.as_str();
        let one_line = !s.contains('\n') && !s.contains('=');
        if Path::new(s).is_file() || (one_line && s.trim_end().ends_with(".toml")) {
            return Ok(Source::Path(PathBuf::from(s)));
        }
        return Ok(Source::Text(s.to_string()));
    }
    if arg.is_instance_of::<PyDict>() {
        let t = to_toml(arg, "")?;
        let text = toml::to_string(&t).map_err(|e| refused(e.to_string()))?;
        return Ok(Source::Text(text));
    }
    if let Ok(p) = arg.extract::<PathBuf>() {
        return Ok(Source::Path(p));
    }
    Err(PyTypeError::new_err(format!(
        "expected a path, TOML text or a dict, got {}",
        arg.get_type().name()?
    )))
}

/// The scenario an argument names (None: the embedded default).
fn scenario(arg: Option<&Bound<'_, PyAny>>) -> PyResult<Scenario> {
    let Some(arg) = arg.filter(|a| !a.is_none()) else {
        return Ok(Scenario::default_scenario());
    };
    match source(arg)? {
        Source::Path(p) => Scenario::load(&p),
        Source::Text(t) => Scenario::from_toml(&t),
    }
    .map_err(refused)
}

/// One case simulated (GIL released): all its trace rows, its metrics and wall time.
fn simulate(
    py: Python<'_>,
    sc: &Scenario,
) -> PyResult<(Vec<TraceRow>, host_sim::runner::Metrics, f64)> {
    py.detach(|| -> Result<_, String> {
        let mut runner = Runner::new(sc)?;
        let t0 = std::time::Instant::now();
        let (rows, m) = runner.run(|_| {});
        Ok((rows, m, t0.elapsed().as_secs_f64()))
    })
    .map_err(refused)
}

/// The trace as trace.csv's columns, each a float64 array (NaN where a temperature has no
/// model).
fn trace<'py>(py: Python<'py>, rows: &[TraceRow]) -> PyResult<Bound<'py, PyDict>> {
    let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(rows.len()); TRACE_HEADER.len()];
    for r in rows {
        for (c, v) in cols.iter_mut().zip(trace_columns(r)) {
            c.push(v.unwrap_or(f64::NAN));
        }
    }
    let d = PyDict::new(py);
    for (name, c) in TRACE_HEADER.iter().zip(cols) {
        d.set_item(name, PyArray1::from_vec(py, c))?;
    }
    Ok(d)
}

/// One case's summary (host-sim's `report::case_json`, as summary.json has it).
fn case_summary(
    name: &str,
    sc: &Scenario,
    m: &host_sim::runner::Metrics,
    wall: f64,
) -> serde_json::Value {
    let mut case = report::case_json(
        name,
        comp_name(sc.friction.compensation),
        set_name(sc.friction.plant),
        m,
        wall,
    );
    if let Some(d) = &m.diverged {
        case["diverged"] = d.json();
    }
    case
}

/// run(scenario=None, compensation=None) -> {"summary": dict, "trace": {column: ndarray}}
#[pyfunction]
#[pyo3(signature = (scenario=None, compensation=None))]
fn run<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    compensation: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut sc = self::scenario(scenario)?;
    if let Some(c) = compensation {
        sc.friction.compensation = match c {
            "none" => host_sim::scenario::CompensationKind::None,
            "static" => host_sim::scenario::CompensationKind::Static,
            "lugre" => host_sim::scenario::CompensationKind::Lugre,
            _ => {
                return Err(refused(format!(
                    "compensation = {c:?}: must be none, static or lugre"
                )));
            }
        };
        sc.validate().map_err(refused)?;
    }
    let (rows, m, wall) = simulate(py, &sc)?;
    if let Some(d) = &m.diverged {
        return Err(DivergedError::new_err(format!("{}: {d}", sc.name)));
    }
    let out = PyDict::new(py);
    out.set_item(
        "summary",
        json_to_py(py, &case_summary(&sc.name, &sc, &m, wall))?,
    )?;
    out.set_item("trace", trace(py, &rows)?)?;
    Ok(out)
}

/// compare(scenario=None) -> {"summary": dict, "traces": {case: {column: ndarray}}}
#[pyfunction]
#[pyo3(signature = (scenario=None))]
fn compare<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let base = self::scenario(scenario)?;
    let cases = compare_cases(&base);
    for (_, sc) in &cases {
        sc.validate().map_err(refused)?;
    }
    let traces = PyDict::new(py);
    let mut json_cases = Vec::new();
    let mut diverged = Vec::new();
    for (name, sc) in &cases {
        let (rows, m, wall) = simulate(py, sc)?;
        if let Some(d) = &m.diverged {
            diverged.push(format!("case {name}: {d}"));
        }
        json_cases.push(case_summary(name, sc, &m, wall));
        traces.set_item(*name, trace(py, &rows)?)?;
    }
    if !diverged.is_empty() {
        return Err(DivergedError::new_err(diverged.join("; ")));
    }
    let out = PyDict::new(py);
    let summary = serde_json::json!({"scenario": base.name, "cases": json_cases});
    out.set_item("summary", json_to_py(py, &summary)?)?;
    out.set_item("traces", traces)?;
    Ok(out)
}

/// The sweep an argument names: a file (its base scenario read relative to it), TOML text or a
/// dict (a base scenario file relative to the working directory).
fn load_sweep(arg: &Bound<'_, PyAny>) -> PyResult<Sweep> {
    match source(arg)? {
        Source::Path(p) => Sweep::load(&p),
        Source::Text(t) => toml::from_str::<SweepFile>(&t)
            .map_err(|e| e.to_string())
            .and_then(|f| Sweep::new(f, Path::new("."))),
    }
    .map_err(refused)
}

/// The rows as columns: index, seed, each variable (float64 where every value is a number,
/// else a list of str), each metric, faults, first_fault, first_fault_s, diverged.
fn rows_py<'py>(
    py: Python<'py>,
    fields: &[String],
    rows: &[CaseRecord],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let f = |xs: Vec<f64>| PyArray1::from_vec(py, xs);
    d.set_item("index", f(rows.iter().map(|r| r.index as f64).collect()))?;
    d.set_item(
        "seed",
        PyArray1::from_vec(py, rows.iter().map(|r| r.seed).collect()),
    )?;
    for (k, name) in fields.iter().enumerate() {
        let texts: Vec<&str> = rows.iter().map(|r| r.values[k].as_str()).collect();
        let nums: Option<Vec<f64>> = texts.iter().map(|t| t.parse().ok()).collect();
        match nums {
            Some(xs) => d.set_item(name, f(xs))?,
            None => d.set_item(name, texts)?,
        }
    }
    for k in Metric::ALL {
        d.set_item(k.name(), f(rows.iter().map(|r| r.metric(k)).collect()))?;
    }
    d.set_item("faults", f(rows.iter().map(|r| r.faults as f64).collect()))?;
    d.set_item(
        "first_fault",
        rows.iter()
            .map(|r| r.first_fault.clone())
            .collect::<Vec<_>>(),
    )?;
    d.set_item(
        "first_fault_s",
        f(rows
            .iter()
            .map(|r| r.first_fault_s.unwrap_or(f64::NAN))
            .collect()),
    )?;
    d.set_item(
        "diverged",
        rows.iter().map(|r| r.diverged.clone()).collect::<Vec<_>>(),
    )?;
    Ok(d)
}

/// The summary, rows and (with `out`) the sweep directory written as `servo-sim sweep` does.
fn sweep_result<'py>(
    py: Python<'py>,
    sw: &Sweep,
    rows: &[CaseRecord],
    run: serde_json::Value,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let fields = sw.fields();
    let summary = match out {
        Some(dir) => py
            .detach(|| -> Result<_, String> {
                let mut staging = Staging::new(&dir)?;
                let s = hsweep::write(&mut staging, sw, rows, &run)?;
                staging.commit()?;
                Ok(s)
            })
            .map_err(PyRuntimeError::new_err)?,
        None => record::summary(
            sw.name(),
            sw.cases(),
            &fields,
            rows,
            sw.rank_by(),
            sw.worst(),
        ),
    };
    let d = PyDict::new(py);
    d.set_item("summary", json_to_py(py, &summary)?)?;
    d.set_item("run", json_to_py(py, &run)?)?;
    d.set_item("rows", rows_py(py, &fields, rows)?)?;
    Ok(d)
}

/// sweep(sweep, jobs=None, shard=None, out=None) -> {"summary", "run", "rows"}
#[pyfunction]
#[pyo3(signature = (sweep, jobs=None, shard=None, out=None))]
fn sweep<'py>(
    py: Python<'py>,
    sweep: &Bound<'py, PyAny>,
    jobs: Option<usize>,
    shard: Option<&Bound<'py, PyAny>>,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let shard = match shard.filter(|s| !s.is_none()) {
        None => Shard::ALL,
        Some(s) => match s.extract::<(u64, u64)>() {
            Ok((index, count)) => Shard::parse(&format!("{index}/{count}")),
            Err(_) => Shard::parse(&s.extract::<String>()?),
        }
        .map_err(refused)?,
    };
    let sw = load_sweep(sweep)?;
    let pool = Pool::new(jobs).map_err(refused)?;
    let outcome = py
        .detach(|| hsweep::run(&sw, shard, &pool, None, |_| {}))
        .map_err(refused)?;
    let n = outcome.rows.len() as u64;
    let s = &outcome.speedup;
    let run = serde_json::json!({
        "shard": { "index": shard.index, "count": shard.count },
        "cases": n,
        "parallel": s.json(),
        "cases_per_second": if s.wall_seconds > 0.0 { n as f64 / s.wall_seconds } else { 0.0 },
    });
    sweep_result(py, &sw, &outcome.rows, run, out)
}

/// merge(dirs, out=None) -> {"summary", "run", "rows"}: shard directories joined.
#[pyfunction]
#[pyo3(signature = (dirs, out=None))]
fn merge<'py>(
    py: Python<'py>,
    dirs: Vec<PathBuf>,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let (sw, rows) = py.detach(|| hsweep::merge(&dirs)).map_err(refused)?;
    let run = serde_json::json!({
        "merged_from": dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>(),
        "cases": rows.len(),
    });
    sweep_result(py, &sw, &rows, run, out)
}

/// default_scenario() -> dict: the embedded default scenario as a dict.
#[pyfunction]
fn default_scenario(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    let v: toml::Value = toml::from_str(DEFAULT_TOML).map_err(|e| refused(e.to_string()))?;
    to_py(py, &v)
}

/// The native module.
#[pymodule]
fn _servo_sim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add("DivergedError", m.py().get_type::<DivergedError>())?;
    m.add("TRACE_COLUMNS", TRACE_HEADER.to_vec())?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(default_scenario, m)?)?;
    Ok(())
}
