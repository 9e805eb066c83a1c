//! The `points` references in closed loop through the drive (computed torque, stiff LuGre
//! friction, ADC noise): the joint targets re-planned mid-motion (`points.toml`) and the
//! task-space straight lines (`points-line.toml`).

use host_sim::runner::{Metrics, Runner, TraceRow};
use host_sim::scenario::{Scenario, Trajectory};

mod common;

use common::scenario;

fn run(sc: &Scenario) -> (Vec<TraceRow>, Metrics) {
    let (rows, m) = Runner::new(sc).unwrap().run(|_| {});
    assert!(
        m.faults.is_empty() && m.diverged.is_none(),
        "{:?}",
        m.faults
    );
    (rows, m)
}

/// Joint targets, two of them arriving mid-motion: the arm ends at the last target, its true
/// joint speeds stay within the limits the reference keeps (plus what the tracking adds) and
/// the task error is that of a well-tuned computed torque (measured 0.536 mm RMS).
#[test]
fn joint_targets_are_followed_through_re_targets() {
    let sc = scenario("points.toml");
    let Trajectory::Points {
        velocity, points, ..
    } = &sc.trajectory
    else {
        panic!("points.toml is a points list");
    };
    let (rows, m) = run(&sc);
    let v = velocity.values();
    let mut fastest = [0.0f64; 2];
    for r in &rows {
        for j in 0..2 {
            fastest[j] = fastest[j].max(r.qd[j].abs() / v[j]);
        }
    }
    let last = rows.last().unwrap();
    let target = points.last().unwrap().target;
    let end = [last.q[0] - target[0], last.q[1] - target[1]];
    println!(
        "RMS task error {:.4} mm (max {:.4}); peak |qd| / V {:.4}, {:.4}; end {:.2e}, {:.2e} rad",
        m.rms_task_error_mm, m.max_task_error_mm, fastest[0], fastest[1], end[0], end[1]
    );
    // the reference reaches V exactly on both joints' cruises; the tracking error's speed is
    // some 1e-3 of it (measured ratios 1.0002 and 1.0007)
    assert!(
        fastest.iter().all(|&f| f > 0.999 && f < 1.01),
        "{fastest:?}"
    );
    // at rest at the target within a few encoder counts (2π / 16384 / 100 = 3.8e-6 rad;
    // measured 2.4e-6 and 2.7e-8 rad)
    assert!(end.iter().all(|e| e.abs() < 2e-5), "{end:?}");
    assert!(m.rms_task_error_mm < 0.65, "{}", m.rms_task_error_mm);
}

/// Task-space lines: the reference on the straight segments (measured 4e-16 m off them), the
/// end effector within 0.104 mm of them (its RMS task error, mostly along the path, 0.149 mm),
/// the path speed at its limit and not above.
#[test]
fn task_lines_are_straight() {
    let sc = scenario("points-line.toml");
    let Trajectory::Points {
        from,
        points,
        velocity,
        ..
    } = &sc.trajectory
    else {
        panic!("points-line.toml is a points list");
    };
    let (rows, m) = run(&sc);
    let mut corners = vec![*from];
    corners.extend(points.iter().map(|p| p.target));
    // the distance from the polyline
    let off = |p: [f64; 2]| {
        corners
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                let d = [b[0] - a[0], b[1] - a[1]];
                let t = (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1])
                    / (d[0] * d[0] + d[1] * d[1]))
                    .clamp(0.0, 1.0);
                (p[0] - a[0] - t * d[0]).hypot(p[1] - a[1] - t * d[1])
            })
            .fold(f64::INFINITY, f64::min)
    };
    let ref_off = rows.iter().map(|r| off(r.p_d)).fold(0.0, f64::max);
    let real_off = rows.iter().map(|r| off(r.p)).fold(0.0, f64::max);
    let speed = rows
        .windows(2)
        .map(|w| (w[1].p_d[0] - w[0].p_d[0]).hypot(w[1].p_d[1] - w[0].p_d[1]) / (w[1].t - w[0].t))
        .fold(0.0, f64::max);
    println!(
        "reference off the lines {ref_off:.2e} m, end effector {:.4} mm; path speed {speed:.4} m/s \
         (limit {}); RMS task error {:.4} mm",
        real_off * 1e3,
        velocity.values()[0],
        m.rms_task_error_mm
    );
    assert!(ref_off < 1e-9, "{ref_off}");
    assert!(real_off < 0.2e-3, "{real_off}");
    assert!(speed <= velocity.values()[0] * (1.0 + 1e-6), "{speed}");
    assert!(m.rms_task_error_mm < 0.2, "{}", m.rms_task_error_mm);
}
