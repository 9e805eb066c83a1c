//! The sweep file (`SWEEP.toml`): the base scenario, the variables and how each is chosen,
//! and the cases they make.
//!
//! ```toml
//! name = "tolerance"
//! seed = 7
//! samples = 1000                 # Monte Carlo draws (per grid point)
//! scenario = "../scenarios/x.toml" # the base, relative to this file; or an inline [base];
//!                                # the embedded default if neither
//! rank_by = "rms_task_error_mm"  # the metric the worst cases are ranked by
//! worst = 5                      # worst cases written out as scenario files
//!
//! [overrides]                    # set in the base for every case
//! sensors.adc_offset = 0.0
//!
//! [[variables]]                  # a grid: every value, crossed with the other grids
//! field = "friction.compensation"
//! values = ["static", "lugre"]
//!
//! [[variables]]                  # a distribution of the value itself
//! field = "plant.payload"
//! value = { uniform = [0.0, 2.0] }
//!
//! [[variables]]                  # a distribution of a factor on the base value
//! field = "motor.resistance[0]"
//! scale = { normal = { mean = 1.0, std = 0.05, low = 0.9, high = 1.1 } }
//! ```
//!
//! A grid variable takes `values` (as written) or `scales` (factors on the base value); a
//! random one `value` or `scale`, a [`Distribution`]. The cases are the grids' cross product
//! times `samples`; case `c` is sample `c mod samples` of grid point `c div samples` (the last
//! grid variable varying fastest). Case `c`'s random numbers come from ChaCha8 seeded with the
//! sweep's `seed` on stream `c`: the first draw is its scenario's `simulation.seed` (unless a
//! variable sets that field), then one draw per random variable in the file's order. So a case
//! is the same whatever runs it: `--jobs`, `--shard`, a merge.

use std::path::{Path, PathBuf};

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, LogNormal, Normal};
use serde::{Deserialize, Serialize};

use super::field::FieldPath;
use super::record::Metric;
use crate::scenario::Scenario;

/// Most cases a sweep may have.
pub const MAX_CASES: u64 = 1_000_000;
/// Draws a bounded distribution may take for one value before the sweep is refused.
pub const MAX_DRAWS: u32 = 10_000;

/// A sweep file as written.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// Name (the cases are named "<name> case <c>").
    #[serde(default = "default_name")]
    pub name: String,
    /// The seed of every case's random numbers.
    #[serde(default = "one")]
    pub seed: u64,
    /// Monte Carlo draws per grid point; 1 if there are no random variables.
    pub samples: Option<u64>,
    /// The ranking metric of the worst cases.
    #[serde(default)]
    pub rank_by: Metric,
    /// How many worst cases are written out.
    #[serde(default = "five")]
    pub worst: usize,
    /// The base scenario's file, relative to the sweep file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenario: Option<PathBuf>,
    /// Fields set in the base for every case (a partial scenario, merged key by key).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overrides: Option<toml::Table>,
    /// The variables.
    pub variables: Vec<Variable>,
    /// The base scenario inline (a whole scenario).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base: Option<toml::Table>,
}

fn default_name() -> String {
    "sweep".into()
}
const fn one() -> u64 {
    1
}
const fn five() -> usize {
    5
}

/// One variable: its field and how its value is chosen (exactly one of the four).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Variable {
    /// The scenario field ([`FieldPath`]).
    pub field: String,
    /// Further fields set with it: to the same value, or (`scales`, `scale`) by the same
    /// factor on each one's own base value (e.g. a motor's torque and back-EMF constants).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub also: Vec<String>,
    /// Grid: these values, as written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<toml::Value>>,
    /// Grid: these factors on the base value.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scales: Option<Vec<f64>>,
    /// Random: the value drawn from this distribution.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value: Option<Distribution>,
    /// Random: a factor on the base value drawn from this distribution.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<Distribution>,
}

/// A distribution; `low` and `high`, where given, bound it (values outside are drawn again).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Distribution {
    /// Uniform on `[low, high)`.
    Uniform([f64; 2]),
    /// Normal.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation, > 0.
        std: f64,
        /// Lower bound.
        low: Option<f64>,
        /// Upper bound.
        high: Option<f64>,
    },
    /// Log-normal: `ln x` normal with mean `ln median` and standard deviation `sigma`.
    LogNormal {
        /// Median, > 0.
        median: f64,
        /// Standard deviation of `ln x`, > 0.
        sigma: f64,
        /// Lower bound.
        low: Option<f64>,
        /// Upper bound.
        high: Option<f64>,
    },
}

impl Distribution {
    fn check(&self) -> Result<(), String> {
        let finite = |x: f64| x.is_finite();
        let (ok, what) = match *self {
            Self::Uniform([a, b]) => (finite(a) && finite(b) && a < b, "uniform needs low < high"),
            Self::Normal {
                mean,
                std,
                low,
                high,
            } => (
                finite(mean) && finite(std) && std > 0.0 && bounds_ok(low, high),
                "normal needs a finite mean, std > 0 and low < high",
            ),
            Self::LogNormal {
                median,
                sigma,
                low,
                high,
            } => (
                finite(median)
                    && median > 0.0
                    && finite(sigma)
                    && sigma > 0.0
                    && bounds_ok(low, high),
                "log-normal needs median > 0, sigma > 0 and low < high",
            ),
        };
        if ok { Ok(()) } else { Err(what.to_string()) }
    }

    /// One value drawn with `rng` (bounded ones drawn again until within the bounds).
    fn draw(&self, rng: &mut ChaCha8Rng) -> Result<f64, String> {
        let (dist, low, high): (&dyn Fn(&mut ChaCha8Rng) -> f64, _, _) = match *self {
            Self::Uniform([a, b]) => return Ok(rng.random_range(a..b)),
            Self::Normal {
                mean,
                std,
                low,
                high,
            } => {
                let n = Normal::new(mean, std).map_err(|e| e.to_string())?;
                (&move |r: &mut ChaCha8Rng| n.sample(r), low, high)
            }
            Self::LogNormal {
                median,
                sigma,
                low,
                high,
            } => {
                let n = LogNormal::new(median.ln(), sigma).map_err(|e| e.to_string())?;
                (&move |r: &mut ChaCha8Rng| n.sample(r), low, high)
            }
        };
        for _ in 0..MAX_DRAWS {
            let x = dist(rng);
            if low.is_none_or(|l| x >= l) && high.is_none_or(|h| x <= h) {
                return Ok(x);
            }
        }
        Err(format!(
            "{MAX_DRAWS} draws gave no value within [{}, {}]: the bounds hold almost none of the distribution",
            low.unwrap_or(f64::NEG_INFINITY),
            high.unwrap_or(f64::INFINITY)
        ))
    }
}

fn bounds_ok(low: Option<f64>, high: Option<f64>) -> bool {
    low.is_none_or(f64::is_finite)
        && high.is_none_or(f64::is_finite)
        && match (low, high) {
            (Some(l), Some(h)) => l < h,
            _ => true,
        }
}

/// How a variable's value is chosen, checked.
#[derive(Debug, Clone)]
enum Choice {
    Values(Vec<toml::Value>),
    Scales(Vec<f64>),
    Value(Distribution),
    Scale(Distribution),
}

/// What a case sets a variable's fields to.
enum Set {
    Value(toml::Value),
    Factor(f64),
}

/// A checked variable.
#[derive(Debug, Clone)]
struct Checked {
    path: FieldPath,
    also: Vec<FieldPath>,
    choice: Choice,
}

impl Checked {
    const fn grid_len(&self) -> Option<usize> {
        match &self.choice {
            Choice::Values(v) => Some(v.len()),
            Choice::Scales(v) => Some(v.len()),
            _ => None,
        }
    }
}

/// A sweep resolved and checked: the base scenario's TOML tree, the variables, the cases.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// As read, with the base made inline ([`Sweep::resolved_toml`]).
    file: SweepFile,
    base: toml::Value,
    variables: Vec<Checked>,
    /// Draws per grid point.
    samples: u64,
    /// Grid sizes, in the file's order of the grid variables.
    grid: Vec<u64>,
    cases: u64,
}

/// One case: its index, its scenario's seed, its variables' values (in the file's order) and
/// its scenario.
#[derive(Debug, Clone)]
pub struct Case {
    /// Index in the sweep.
    pub index: u64,
    /// Its scenario's `simulation.seed`.
    pub seed: u64,
    /// Each variable's value as set in the scenario.
    pub values: Vec<toml::Value>,
    /// The scenario.
    pub scenario: Scenario,
}

impl Sweep {
    /// Read and check a sweep file (the base scenario read relative to it).
    pub fn load(path: &Path) -> Result<Self, String> {
        let named = |e: String| format!("{}: {e}", path.display());
        let text = std::fs::read_to_string(path).map_err(|e| named(e.to_string()))?;
        let file: SweepFile = toml::from_str(&text).map_err(|e| named(e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::new(file, dir).map_err(named)
    }

    /// Check `file`, its base scenario read relative to `dir`.
    pub fn new(mut file: SweepFile, dir: &Path) -> Result<Self, String> {
        let mut base = match (&file.scenario, &file.base) {
            (Some(_), Some(_)) => {
                return Err("give the base as scenario or [base], not both".into());
            }
            (Some(p), None) => {
                let p = dir.join(p);
                let text = std::fs::read_to_string(&p)
                    .map_err(|e| format!("scenario = {}: {e}", p.display()))?;
                toml::from_str::<toml::Value>(&text)
                    .map_err(|e| format!("scenario = {}: {e}", p.display()))?
            }
            (None, Some(t)) => toml::Value::Table(t.clone()),
            (None, None) => toml::from_str(crate::scenario::DEFAULT_TOML)
                .map_err(|e| format!("the embedded default scenario: {e}"))?,
        };
        if let Some(o) = &file.overrides {
            merge(&mut base, o);
        }
        // the base as a scenario: checked, and written out whole
        let sc: Scenario = base
            .clone()
            .try_into()
            .map_err(|e| format!("the base scenario: {e}"))?;
        sc.validate()
            .map_err(|e| format!("the base scenario: {e}"))?;
        let mut base = toml::Value::try_from(&sc).map_err(|e| format!("the base scenario: {e}"))?;
        // the plant's factors written out, for a factor to act on
        if let (Some(t), Ok(plant)) = (base.as_table_mut(), toml::Value::try_from(sc.plant)) {
            t.entry("plant").or_insert(plant);
        }
        let variables = file
            .variables
            .iter()
            .enumerate()
            .map(|(i, v)| {
                check_variable(v, &base).map_err(|e| format!("variables[{i}] ({}): {e}", v.field))
            })
            .collect::<Result<Vec<_>, _>>()?;
        // every field set by one variable only: two would record values that never ran
        let paths: Vec<(usize, &FieldPath)> = variables
            .iter()
            .enumerate()
            .flat_map(|(i, v)| std::iter::once(&v.path).chain(&v.also).map(move |p| (i, p)))
            .collect();
        for (k, (i, p)) in paths.iter().enumerate() {
            if let Some((j, q)) = paths[k + 1..].iter().find(|(_, q)| p.overlaps(q)) {
                return Err(format!(
                    "variables[{j}] ({q}): sets what variables[{i}] ({p}) sets; give each field \
                     one variable"
                ));
            }
        }
        let random = variables.iter().any(|v| v.grid_len().is_none());
        let samples = match (file.samples, random) {
            (Some(0), _) => return Err("samples = 0: must be at least 1".into()),
            (Some(n), true) => n,
            (None, true) => return Err("samples: needed for the random variables".into()),
            (Some(n), false) if n != 1 => {
                return Err(format!(
                    "samples = {n}: no variable is random, so every sample would be the same case"
                ));
            }
            _ => 1,
        };
        let grid: Vec<u64> = variables
            .iter()
            .filter_map(Checked::grid_len)
            .map(|n| n as u64)
            .collect();
        let cases = grid
            .iter()
            .try_fold(samples, |acc, &n| acc.checked_mul(n))
            .filter(|&n| n <= MAX_CASES)
            .ok_or_else(|| {
                format!(
                    "samples = {samples} times the grids' sizes {grid:?}: more than {MAX_CASES} cases"
                )
            })?;
        file.scenario = None;
        file.overrides = None;
        file.base = base.as_table().cloned();
        Ok(Self {
            file,
            base,
            variables,
            samples,
            grid,
            cases,
        })
    }

    /// Cases in the sweep.
    pub const fn cases(&self) -> u64 {
        self.cases
    }

    /// Its name.
    pub fn name(&self) -> &str {
        &self.file.name
    }

    /// The ranking metric of the worst cases.
    pub const fn rank_by(&self) -> Metric {
        self.file.rank_by
    }

    /// How many worst cases are written out.
    pub const fn worst(&self) -> usize {
        self.file.worst
    }

    /// The variables' fields, in the file's order.
    pub fn fields(&self) -> Vec<String> {
        self.variables.iter().map(|v| v.path.to_string()).collect()
    }

    /// The sweep written whole: the base inline, so that the file runs as it is
    /// (`servo-sim sweep DIR/sweep.toml`) and merges can check that shards are of one sweep.
    pub fn resolved_toml(&self) -> Result<String, String> {
        toml::to_string(&self.file).map_err(|e| format!("the resolved sweep: {e}"))
    }

    /// Case `index` (below [`Sweep::cases`]), its scenario checked.
    pub fn case(&self, index: u64) -> Result<Case, String> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.file.seed);
        rng.set_stream(index);
        // a 53-bit seed: exact as a TOML integer and as a float
        let seed = rng.next_u64() >> 11;
        let mut doc = self.base.clone();
        let seed_path = FieldPath::parse("simulation.seed")?;
        seed_path.set(&mut doc, toml::Value::Integer(seed as i64))?;
        // the grid point, the last grid variable fastest
        let mut point = index / self.samples;
        let mut grid_index = vec![0usize; self.grid.len()];
        for (k, n) in self.grid.iter().enumerate().rev() {
            grid_index[k] = (point % n) as usize;
            point /= n;
        }
        let mut grid_k = 0;
        let mut values = Vec::with_capacity(self.variables.len());
        for v in &self.variables {
            // a value as written, or a factor on each field's own base value
            let set = match &v.choice {
                Choice::Values(list) => {
                    grid_k += 1;
                    Set::Value(list[grid_index[grid_k - 1]].clone())
                }
                Choice::Scales(list) => {
                    grid_k += 1;
                    Set::Factor(list[grid_index[grid_k - 1]])
                }
                Choice::Value(d) => {
                    let x = d.draw(&mut rng).map_err(|e| format!("{}: {e}", v.path))?;
                    Set::Value(typed(v.path.get(&self.base), x))
                }
                Choice::Scale(d) => {
                    Set::Factor(d.draw(&mut rng).map_err(|e| format!("{}: {e}", v.path))?)
                }
            };
            let mut first = None;
            for path in std::iter::once(&v.path).chain(&v.also) {
                let x = match &set {
                    Set::Value(x) => x.clone(),
                    Set::Factor(f) => {
                        let base = path.get(&self.base);
                        typed(base, number(base).map_err(|e| format!("{path}: {e}"))? * f)
                    }
                };
                path.set(&mut doc, x.clone())?;
                first.get_or_insert(x);
            }
            values.extend(first);
        }
        let at = |e: String| {
            let set: Vec<String> = self
                .variables
                .iter()
                .zip(&values)
                .map(|(v, x)| format!("{} = {x}", v.path))
                .collect();
            format!("case {index} ({}): {e}", set.join(", "))
        };
        let mut scenario: Scenario = doc
            .try_into()
            .map_err(|e: toml::de::Error| at(e.to_string()))?;
        scenario.name = format!("{} case {index}", self.file.name);
        scenario.validate().map_err(at)?;
        Ok(Case {
            index,
            seed: scenario.simulation.seed,
            values,
            scenario,
        })
    }
}

/// The number at a path, for a factor to act on.
fn number(v: Option<&toml::Value>) -> Result<f64, String> {
    match v {
        Some(toml::Value::Float(x)) => Ok(*x),
        Some(toml::Value::Integer(i)) => Ok(*i as f64),
        Some(other) => Err(format!(
            "the base value {other} is not a number for a factor to act on"
        )),
        None => Err("the base scenario has no value there for a factor to act on".into()),
    }
}

/// `x` as the base value's type: rounded for an integer field.
fn typed(base: Option<&toml::Value>, x: f64) -> toml::Value {
    match base {
        Some(toml::Value::Integer(_)) if x.is_finite() => toml::Value::Integer(x.round() as i64),
        _ => toml::Value::Float(x),
    }
}

fn check_variable(v: &Variable, base: &toml::Value) -> Result<Checked, String> {
    let path = FieldPath::parse(&v.field)?;
    let also = v
        .also
        .iter()
        .map(|f| FieldPath::parse(f))
        .collect::<Result<Vec<_>, _>>()?;
    let factor = v.scales.is_some() || v.scale.is_some();
    for p in std::iter::once(&path).chain(&also).filter(|_| factor) {
        number(p.get(base)).map_err(|e| format!("{p}: {e}"))?;
    }
    let choice = match (&v.values, &v.scales, v.value, v.scale) {
        (Some(list), None, None, None) if list.is_empty() => {
            return Err("values: an empty grid".into());
        }
        (Some(list), None, None, None) => Choice::Values(list.clone()),
        (None, Some(list), None, None) => {
            if list.is_empty() {
                return Err("scales: an empty grid".into());
            }
            if let Some(bad) = list.iter().find(|x| !x.is_finite()) {
                return Err(format!("scales: {bad} is not finite"));
            }
            Choice::Scales(list.clone())
        }
        (None, None, Some(d), None) => {
            d.check()?;
            Choice::Value(d)
        }
        (None, None, None, Some(d)) => {
            d.check()?;
            Choice::Scale(d)
        }
        _ => return Err("give exactly one of values, scales, value, scale".into()),
    };
    Ok(Checked { path, also, choice })
}

/// `over` merged into `doc` key by key (tables merged, anything else replaced).
fn merge(doc: &mut toml::Value, over: &toml::Table) {
    let toml::Value::Table(t) = doc else {
        *doc = toml::Value::Table(over.clone());
        return;
    };
    for (k, v) in over {
        match (t.get_mut(k), v) {
            (Some(existing @ toml::Value::Table(_)), toml::Value::Table(o)) => merge(existing, o),
            _ => {
                t.insert(k.clone(), v.clone());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> Result<Sweep, String> {
        let file: SweepFile = toml::from_str(text).map_err(|e| e.to_string())?;
        Sweep::new(file, Path::new("."))
    }

    /// Grids cross with the last one fastest, each point `samples` times.
    #[test]
    fn grid_points_are_crossed_last_fastest() {
        let s = sweep(
            r#"
            samples = 2
            [[variables]]
            field = "friction.compensation"
            values = ["none", "lugre"]
            [[variables]]
            field = "motor.resistance[1]"
            scales = [0.9, 1.0, 1.1]
            [[variables]]
            field = "plant.payload"
            value = { uniform = [0.0, 1.0] }
            "#,
        )
        .unwrap();
        assert_eq!(s.cases(), 12);
        let c = s.case(7).unwrap();
        // case 7: grid point 3 = (lugre, 0.9), its second sample
        assert_eq!(c.values[0].as_str(), Some("lugre"));
        assert!((c.values[1].as_float().unwrap() - 0.54).abs() < 1e-15);
        assert_eq!(c.scenario.motor.resistance.values(), [0.6, 0.6 * 0.9]);
        assert_eq!(c.scenario.name, "sweep case 7");
        // a case is a function of the seed and its index: the same built twice, another not
        let again = s.case(7).unwrap();
        assert_eq!((again.seed, &again.values), (c.seed, &c.values));
        let other = s.case(6).unwrap();
        assert!(other.seed != c.seed && other.values[2] != c.values[2]);
        assert!(c.seed < 1 << 53);
    }

    /// The shipped tolerance sweep: every case builds, and its draws have the moments and
    /// bounds the file asks for (1000 draws: a mean within 4 standard errors).
    #[test]
    fn the_tolerance_sweep_draws_what_it_says() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/tolerance.toml");
        let s = Sweep::load(&path).unwrap();
        assert_eq!(s.cases(), 1000);
        let fields = s.fields();
        let col = |name: &str| fields.iter().position(|f| f == name).unwrap();
        let cases: Vec<Case> = (0..1000).map(|c| s.case(c).unwrap()).collect();
        let of = |k: usize| -> Vec<f64> {
            cases
                .iter()
                .map(|c| c.values[k].as_float().unwrap())
                .collect()
        };
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let payload = of(col("control.payload"));
        // uniform [0, 2): mean 1, standard error 0.577 / sqrt(1000) = 0.018
        assert!(
            (mean(&payload) - 1.0).abs() < 4.0 * 0.0183,
            "{}",
            mean(&payload)
        );
        assert!(payload.iter().all(|&p| (0.0..2.0).contains(&p)));
        let r = of(col("motor.resistance[0]"));
        // normal 0.6 (1 +- 0.05) bounded at +-10 %: mean 0.6, all within the bounds
        assert!((mean(&r) - 0.6).abs() < 4.0 * 0.03 / 1000f64.sqrt());
        assert!(r.iter().all(|&x| (0.54..=0.66).contains(&x)));
        // Kt and Ke moved together: the plant's motor is physical
        for c in &cases {
            assert_eq!(
                c.scenario.motor.torque_constant,
                c.scenario.motor.back_emf_constant
            );
        }
        // the drive keeps the nominal motor
        let id = cases[17].scenario.motor.identified.shoulder.unwrap();
        assert_eq!((id.resistance, id.torque_constant), (0.6, 0.056));
        let noise = of(col("sensors.adc_noise"));
        let mut sorted = noise.clone();
        sorted.sort_by(f64::total_cmp);
        // log-normal about 0.02: the median within 5 %
        assert!((sorted[500] / 0.02 - 1.0).abs() < 0.05, "{}", sorted[500]);
        assert!(noise.iter().all(|&x| (0.005..=0.08).contains(&x)));
        let seeds: std::collections::BTreeSet<u64> = cases.iter().map(|c| c.seed).collect();
        assert_eq!(seeds.len(), 1000, "each case its own noise");
    }

    #[test]
    fn bad_sweeps_are_refused_naming_the_variable_or_the_case() {
        let refused = |text: &str, want: &str| {
            let e = match sweep(text) {
                Ok(s) => (0..s.cases())
                    .find_map(|c| s.case(c).err())
                    .unwrap_or_default(),
                Err(e) => e,
            };
            assert!(e.contains(want), "{text}\n{e}");
        };
        refused(
            "[[variables]]\nfield = \"motor.resistnce\"\nvalues = [0.5]",
            "unknown field `resistnce`",
        );
        refused(
            "[[variables]]\nfield = \"motor.resistance\"\nvalues = [0.5, -0.1]",
            "case 1 (motor.resistance = -0.1): motor.resistance",
        );
        refused(
            "[[variables]]\nfield = \"plant.payload\"\nvalue = { uniform = [1.0, 0.0] }",
            "variables[0] (plant.payload): uniform needs low < high",
        );
        refused(
            "[[variables]]\nfield = \"plant.payload\"\nvalue = { uniform = [0.0, 1.0] }",
            "samples: needed for the random variables",
        );
        refused(
            "samples = 3\n[[variables]]\nfield = \"friction.compensation\"\nscales = [0.5]",
            "is not a number for a factor to act on",
        );
        refused(
            "samples = 2\n[[variables]]\nfield = \"plant.payload\"\nvalue = { normal = { mean = 0.0, std = 1.0, low = 50.0, high = 51.0 } }",
            "the bounds hold almost none of the distribution",
        );
        refused(
            "[[variables]]\nfield = \"plant.payload\"\nvalues = [1.0]\nscales = [1.0]",
            "give exactly one of values, scales, value, scale",
        );
        refused(
            "[[variables]]\nfield = \"motor.resistance\"\nvalues = [0.5]\n\
             [[variables]]\nfield = \"motor.inductance\"\nalso = [\"motor.resistance[1]\"]\nvalues = [1e-3]",
            "variables[1] (motor.resistance[1]): sets what variables[0] (motor.resistance) sets",
        );
    }
}
