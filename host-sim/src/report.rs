//! Run outputs: the trace as CSV, the summary as JSON, and PNG plots (plotters, with an
//! embedded DejaVu font so that a machine without fonts can draw them).
//!
//! Everything is written into a [`Staging`] directory first and moved into place only when all
//! files are complete, so a failed run leaves no partial output.

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde_json::{Value, json};

pub use crate::output::Staging;
use crate::runner::{Metrics, TraceRow};

/// The trace's header.
pub const TRACE_HEADER: [&str; 25] = [
    "t",
    "q_d1",
    "q1",
    "qd1",
    "i1",
    "duty1",
    "tau1",
    "friction1",
    "friction_est1",
    "q_d2",
    "q2",
    "qd2",
    "i2",
    "duty2",
    "tau2",
    "friction2",
    "friction_est2",
    "x_d",
    "y_d",
    "x",
    "y",
    "temp1",
    "temp_est1",
    "temp2",
    "temp_est2",
];

/// The first of the temperature columns of [`TRACE_HEADER`].
const TEMPERATURE_COLUMNS: usize = 21;

/// One row's values in [`TRACE_HEADER`]'s order: `None` for a temperature without a model.
pub fn trace_columns(r: &TraceRow) -> [Option<f64>; 25] {
    let [a, b] = [0, 1].map(|j| {
        [
            r.q_d[j],
            r.q[j],
            r.qd[j],
            r.i[j],
            r.duty[j],
            r.tau[j],
            r.friction[j],
            r.friction_estimate[j],
        ]
    });
    let mut out = [None; 25];
    let values = std::iter::once(r.t)
        .chain(a)
        .chain(b)
        .chain([r.p_d[0], r.p_d[1], r.p[0], r.p[1]])
        .map(Some)
        .chain([
            r.temperature[0],
            r.temperature_estimate[0],
            r.temperature[1],
            r.temperature_estimate[1],
        ]);
    for (o, v) in out.iter_mut().zip(values) {
        *o = v;
    }
    out
}

/// The trace's rows written to a CSV file as they are produced.
pub struct TraceWriter {
    w: csv::Writer<std::io::BufWriter<std::fs::File>>,
    path: PathBuf,
    rec: Vec<String>,
}

impl TraceWriter {
    /// Create `path` and write the header.
    pub fn create(path: &Path) -> Result<Self, String> {
        let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut w = csv::Writer::from_writer(std::io::BufWriter::with_capacity(1 << 16, file));
        w.write_record(TRACE_HEADER)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Self {
            w,
            path: path.to_path_buf(),
            rec: Vec::with_capacity(TRACE_HEADER.len()),
        })
    }

    /// Append one row.
    pub fn row(&mut self, r: &TraceRow) -> Result<(), String> {
        let rec = &mut self.rec;
        rec.clear();
        for (k, v) in trace_columns(r).into_iter().enumerate() {
            rec.push(match (k, v) {
                (0, Some(t)) => format!("{t:.5}"),
                // the winding temperatures, °C: empty where the plant or the drive has no
                // thermal model
                (TEMPERATURE_COLUMNS.., Some(v)) => format!("{v:.6e}"),
                (_, Some(v)) => format!("{v:.9e}"),
                (_, None) => String::new(),
            });
        }
        self.w
            .write_record(&*rec)
            .map_err(|e| format!("{}: {e}", self.path.display()))
    }

    /// Flush and close the file.
    pub fn finish(mut self) -> Result<(), String> {
        self.w
            .flush()
            .map_err(|e| format!("{}: {e}", self.path.display()))
    }
}

/// Write the trace.
pub fn write_trace(path: &Path, rows: &[TraceRow]) -> Result<(), String> {
    let mut w = TraceWriter::create(path)?;
    for r in rows {
        w.row(r)?;
    }
    w.finish()
}

/// Rows kept for the plots: at most [`PLOT_POINTS`] + 1 of a run, whatever its length.
///
/// Uniform decimation: of the `expected` rows of a run every `ceil(expected / PLOT_POINTS)`-th
/// is kept (all of them up to `PLOT_POINTS`, so a 10 s run at 1 kHz is plotted in full), and
/// the last row is always kept. A spike shorter than the stride can fall between kept rows;
/// the trace file has every row.
#[derive(Debug, Clone)]
pub struct PlotRows {
    stride: u64,
    seen: u64,
    rows: Vec<TraceRow>,
    last: Option<TraceRow>,
}

/// The most rows [`PlotRows`] keeps at its stride (one more: the last row).
pub const PLOT_POINTS: u64 = 20_000;

impl PlotRows {
    /// For a run of `expected` rows.
    pub fn new(expected: u64) -> Self {
        let stride = expected.div_ceil(PLOT_POINTS).max(1);
        Self {
            stride,
            seen: 0,
            rows: Vec::with_capacity(expected.min(PLOT_POINTS + 1) as usize),
            last: None,
        }
    }

    /// Offer a row.
    pub fn push(&mut self, r: &TraceRow) {
        if self.seen.is_multiple_of(self.stride) && self.rows.len() < PLOT_POINTS as usize {
            self.rows.push(*r);
            self.last = None;
        } else {
            self.last = Some(*r);
        }
        self.seen += 1;
    }

    /// The rows kept, in time order.
    pub fn finish(mut self) -> Vec<TraceRow> {
        self.rows.extend(self.last);
        self.rows
    }
}

/// One case's summary object.
pub fn case_json(
    name: &str,
    compensation: &str,
    plant_friction: &str,
    m: &Metrics,
    wall_seconds: f64,
) -> Value {
    json!({
        "name": name,
        "compensation": compensation,
        "plant_friction": plant_friction,
        "rms_task_error_mm": m.rms_task_error_mm,
        "max_task_error_mm": m.max_task_error_mm,
        "rms_joint_error_rad": m.rms_joint_error_rad,
        "peak_current_a": m.peak_current_a,
        "peak_winding_temperature_c": m.peak_winding_temperature,
        "max_temperature_estimate_error_k": m.max_temperature_error,
        "faults": m.faults.iter().map(|f| json!({"joint": f.joint.index(), "fault": format!("{:?}", f.fault), "t": f.t, "duty": f.duty})).collect::<Vec<_>>(),
        "sim_seconds": m.sim_seconds,
        "wall_seconds": wall_seconds,
        "ns_per_tick": if m.ticks > 0 { wall_seconds * 1e9 / m.ticks as f64 } else { 0.0 },
    })
}

pub(crate) fn font() {
    // registering twice is harmless; the first call wins
    let _ =
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
}

/// One line of a panel: its name, colour and points.
pub type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

/// The largest magnitude a plotted value is drawn at: beyond it a point is drawn at this value
/// (plotters maps a value's offset from the axis start into the image in f64 and i32).
const PLOT_LIMIT: f64 = 1e150;

/// The points of `pts` that are drawn: the finite ones, clamped to `±PLOT_LIMIT`.
fn drawable(pts: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> + '_ {
    let clamp = |v: f64| v.clamp(-PLOT_LIMIT, PLOT_LIMIT);
    pts.iter()
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(move |&(a, b)| (clamp(a), clamp(b)))
}

/// The axis ranges of `series`, padded 5 %: drawn points only ([`drawable`]: a non-finite one
/// is left out of the range and of the drawing), `(-1, 1)` on an axis without any, and a span
/// of at least `1e-9 max(1, |value|)` on one that is flat.
fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, _, pts) in series {
        for (a, b) in drawable(pts) {
            x = (x.0.min(a), x.1.max(a));
            y = (y.0.min(b), y.1.max(b));
        }
    }
    let pad = |(lo, hi): (f64, f64)| {
        if lo > hi {
            return (-1.0, 1.0);
        }
        // a span plotters can divide into ticks: not zero
        let min_span = 1e-9 * lo.abs().max(hi.abs()).max(1.0);
        let extra = (min_span - (hi - lo)).max(0.0) / 2.0;
        let d = (hi - lo + 2.0 * extra) * 0.05;
        (lo - extra - d, hi + extra + d)
    };
    (pad(x), pad(y))
}

/// Draw line series into one panel of `area`.
fn panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    title: &str,
    xl: &str,
    yl: &str,
    series: &[Series],
    equal: bool,
) -> Result<(), String> {
    let ((x0, x1), (y0, y1)) = bounds(series);
    let (x0, x1, y0, y1) = if equal {
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let r = (x1 - x0).max(y1 - y0) / 2.0;
        (cx - r, cx + r, cy - r, cy + r)
    } else {
        (x0, x1, y0, y1)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(xl)
        .y_desc(yl)
        .draw()
        .map_err(|e| e.to_string())?;
    for (name, color, pts) in series {
        let c = *color;
        let drawn = chart
            .draw_series(LineSeries::new(drawable(pts), c.stroke_width(1)))
            .map_err(|e| e.to_string())?;
        // an unnamed series (the second of a pair of limit lines) has no legend entry
        if !name.is_empty() {
            drawn.label(*name).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
            });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())
}

/// A figure with `panels` stacked vertically.
pub fn figure(
    path: &Path,
    size: (u32, u32),
    panels: &[(&str, &str, &str, Vec<Series>, bool)],
) -> Result<(), String> {
    font();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, (title, xl, yl, series, equal)) in areas.iter().zip(panels) {
        panel(area, title, xl, yl, series, *equal)?;
    }
    root.present().map_err(|e| e.to_string())
}

/// The plots of a run: end-effector path (seed-1 Fig. 4), joint errors and drive torques
/// (seed-1 Fig. 5), currents, and where the plant models the winding temperature,
/// `temperatures.png` (the plant's and the drive's estimate per joint).
pub fn run_plots(staging: &mut Staging, rows: &[TraceRow]) -> Result<(), String> {
    let path = |f: &dyn Fn(&TraceRow) -> (f64, f64)| rows.iter().map(f).collect::<Vec<_>>();
    figure(
        &staging.path("path.png"),
        (800, 800),
        &[(
            "End-effector path",
            "x [m]",
            "y [m]",
            vec![
                ("ideal", BLUE, path(&|r| (r.p_d[0], r.p_d[1]))),
                ("actual", RED, path(&|r| (r.p[0], r.p[1]))),
            ],
            true,
        )],
    )?;
    figure(
        &staging.path("errors.png"),
        (1000, 800),
        &[
            (
                "Joint position errors",
                "t [s]",
                "q - q_d [rad]",
                vec![
                    ("joint 1", BLUE, path(&|r| (r.t, r.q[0] - r.q_d[0]))),
                    ("joint 2", RED, path(&|r| (r.t, r.q[1] - r.q_d[1]))),
                ],
                false,
            ),
            (
                "Drive torques",
                "t [s]",
                "N Kt i [N m]",
                vec![
                    ("joint 1", BLUE, path(&|r| (r.t, r.tau[0]))),
                    ("joint 2", RED, path(&|r| (r.t, r.tau[1]))),
                ],
                false,
            ),
        ],
    )?;
    figure(
        &staging.path("currents.png"),
        (1000, 500),
        &[(
            "Armature currents",
            "t [s]",
            "i [A]",
            vec![
                ("joint 1", BLUE, path(&|r| (r.t, r.i[0]))),
                ("joint 2", RED, path(&|r| (r.t, r.i[1]))),
            ],
            false,
        )],
    )?;
    if rows
        .iter()
        .any(|r| r.temperature.iter().any(Option::is_some))
    {
        let temp = |f: &dyn Fn(&TraceRow) -> Option<f64>| {
            rows.iter()
                .filter_map(|r| f(r).map(|v| (r.t, v)))
                .collect::<Vec<_>>()
        };
        figure(
            &staging.path("temperatures.png"),
            (1000, 500),
            &[(
                "Winding temperatures",
                "t [s]",
                "T [°C]",
                vec![
                    ("joint 1", BLUE, temp(&|r| r.temperature[0])),
                    (
                        "joint 1, drive's estimate",
                        CYAN,
                        temp(&|r| r.temperature_estimate[0]),
                    ),
                    ("joint 2", RED, temp(&|r| r.temperature[1])),
                    (
                        "joint 2, drive's estimate",
                        MAGENTA,
                        temp(&|r| r.temperature_estimate[1]),
                    ),
                ],
                false,
            )],
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind of series a diverging or empty run can give draws a figure: all NaN, with
    /// infinities, empty, one point, flat, and spanning the whole f64 range.
    #[test]
    fn figures_of_non_finite_empty_and_flat_series_are_drawn() {
        let dir = std::env::temp_dir().join(format!("host-sim-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases: [Vec<(f64, f64)>; 6] = [
            vec![(f64::NAN, f64::NAN); 10],
            vec![(0.0, f64::INFINITY), (1.0, f64::NEG_INFINITY), (2.0, 1.0)],
            vec![],
            vec![(1.0, 2.0)],
            vec![(0.0, 1.2), (1.0, 1.2)],
            vec![(-f64::MAX, -f64::MAX), (f64::MAX, f64::MAX)],
        ];
        for (k, pts) in cases.into_iter().enumerate() {
            for equal in [false, true] {
                let path = dir.join(format!("{k}-{equal}.png"));
                let series = vec![("s", BLUE, pts.clone())];
                figure(&path, (300, 200), &[("t", "x", "y", series, equal)])
                    .unwrap_or_else(|e| panic!("case {k}: {e}"));
                assert!(std::fs::metadata(&path).unwrap().len() > 100);
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The plot copy of a run: every row up to PLOT_POINTS, a uniform stride past that, the
    /// last row always, never more than PLOT_POINTS + 1.
    #[test]
    fn plot_rows_are_bounded_and_keep_the_last_row() {
        for (expected, kept) in [
            (0, 0),
            (5, 5),
            (20_000, 20_000),
            (20_001, 10_001),
            (1_000_000, 20_001),
        ] {
            let mut p = PlotRows::new(expected);
            for k in 0..expected {
                p.push(&TraceRow {
                    t: k as f64,
                    ..TraceRow::default()
                });
            }
            let rows = p.finish();
            assert_eq!(rows.len() as u64, kept, "{expected}");
            if expected > 0 {
                assert_eq!(rows.last().unwrap().t, (expected - 1) as f64);
            }
        }
    }
}
