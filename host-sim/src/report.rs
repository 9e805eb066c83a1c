//! Run outputs: the trace as CSV, the summary as JSON, and PNG plots (plotters, with an
//! embedded DejaVu font so that a machine without fonts can draw them).
//!
//! Everything is written into a staging directory first and moved into place only when all
//! files are complete, so a failed run leaves no partial output.

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde_json::{Value, json};

use crate::runner::{Metrics, TraceRow};

/// The trace's header.
pub const TRACE_HEADER: [&str; 21] = [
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
];

/// A staging directory whose files move into `out` on [`Staging::commit`].
pub struct Staging {
    dir: PathBuf,
    out: PathBuf,
    files: Vec<String>,
}

impl Staging {
    /// Create the staging directory next to `out`.
    pub fn new(out: &Path) -> Result<Self, String> {
        let parent = out
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
        let name = out
            .file_name()
            .map_or("out".into(), |n| n.to_string_lossy().into_owned());
        let dir = parent.join(format!(".{name}.partial-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        Ok(Self {
            dir,
            out: out.to_path_buf(),
            files: Vec::new(),
        })
    }

    /// Path of a staged file.
    pub fn path(&mut self, name: &str) -> PathBuf {
        self.files.push(name.to_string());
        self.dir.join(name)
    }

    /// Move every staged file into the output directory.
    pub fn commit(self) -> Result<Vec<PathBuf>, String> {
        std::fs::create_dir_all(&self.out).map_err(|e| format!("{}: {e}", self.out.display()))?;
        let mut moved = Vec::new();
        for f in &self.files {
            let to = self.out.join(f);
            std::fs::rename(self.dir.join(f), &to).map_err(|e| format!("{}: {e}", to.display()))?;
            moved.push(to);
        }
        let _ = std::fs::remove_dir_all(&self.dir);
        Ok(moved)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Write the trace.
pub fn write_trace(path: &Path, rows: &[TraceRow]) -> Result<(), String> {
    let mut w = csv::Writer::from_path(path).map_err(|e| e.to_string())?;
    w.write_record(TRACE_HEADER).map_err(|e| e.to_string())?;
    for r in rows {
        let mut rec = vec![format!("{:.5}", r.t)];
        for j in 0..2 {
            for v in [
                r.q_d[j],
                r.q[j],
                r.qd[j],
                r.i[j],
                r.duty[j],
                r.tau[j],
                r.friction[j],
                r.friction_estimate[j],
            ] {
                rec.push(format!("{v:.9e}"));
            }
        }
        for v in [r.p_d[0], r.p_d[1], r.p[0], r.p[1]] {
            rec.push(format!("{v:.9e}"));
        }
        w.write_record(&rec).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())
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
        "faults": m.faults.iter().map(|f| json!({"joint": f.joint.index(), "fault": format!("{:?}", f.fault), "t": f.t, "duty": f.duty})).collect::<Vec<_>>(),
        "sim_seconds": m.sim_seconds,
        "wall_seconds": wall_seconds,
        "ns_per_tick": if m.ticks > 0 { wall_seconds * 1e9 / m.ticks as f64 } else { 0.0 },
    })
}

fn font() {
    // registering twice is harmless; the first call wins
    let _ =
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
}

type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

fn bounds(series: &[Series]) -> ((f64, f64), (f64, f64)) {
    let mut x = (f64::MAX, f64::MIN);
    let mut y = (f64::MAX, f64::MIN);
    for (_, _, pts) in series {
        for &(a, b) in pts {
            x = (x.0.min(a), x.1.max(a));
            y = (y.0.min(b), y.1.max(b));
        }
    }
    let pad = |(lo, hi): (f64, f64)| {
        let d = (hi - lo).abs().max(1e-12) * 0.05;
        (lo - d, hi + d)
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
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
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

/// The three plots of a run: end-effector path (seed-1 Fig. 4), joint errors and drive torques
/// (seed-1 Fig. 5), currents.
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
    )
}
