//! Long-run numerics in closed loop: the default scenario (seed-1 circle, computed torque,
//! stiff LuGre friction, 10 s) run with the drive already up for a day and for 10^6 s
//! (`simulation.start_time`) tracks exactly as well as from power-up.

use host_sim::runner::Runner;
use host_sim::scenario::Scenario;

/// RMS task-space error (mm) at `start_time` = 0, 86 400 s and 10^6 s: the criterion is
/// agreement within 1 %. Measured: 0.035692 mm at all three, bit for bit: the stack samples its
/// reference at the ticks since the motion started (a circle's phase as a 64-bit fixed-point
/// turn), and its uptime never enters the f32 arithmetic, so the traces are identical too
/// (asserted: any dependence on the uptime, however small, shows there first). With the former
/// time base (`t = tick as f32 * h` since power-up) the reference alone is 3.4 mm off the circle
/// a day in and 44 mm at 10^6 s (firmware-core's `tests/long_run.rs`), 100x and 1200x this
/// error.
#[test]
fn the_default_scenario_tracks_the_same_a_day_and_a_million_seconds_after_power_up() {
    let mut runs = Vec::new();
    for start_time in [0.0, 86_400.0, 1e6] {
        let mut sc = Scenario::default_scenario();
        sc.simulation.start_time = start_time;
        assert_eq!(
            sc.start_tick(),
            (start_time / sc.simulation.tick).round() as u64
        );
        let (rows, m) = Runner::new(&sc).unwrap().run(|_| {});
        println!(
            "start_time {start_time} s: RMS {:.6} mm, max {:.6} mm",
            m.rms_task_error_mm, m.max_task_error_mm
        );
        assert!(m.faults.is_empty(), "{start_time} s: {:?}", m.faults);
        runs.push((start_time, rows, m));
    }
    let (_, rows0, m0) = &runs[0];
    // still the default scenario's steady circling (0.0357 mm RMS, README)
    assert!(
        (0.030..0.043).contains(&m0.rms_task_error_mm),
        "{}",
        m0.rms_task_error_mm
    );
    for (start_time, rows, m) in &runs[1..] {
        let ratio = m.rms_task_error_mm / m0.rms_task_error_mm;
        assert!((ratio - 1.0).abs() < 0.01, "{start_time} s: ratio {ratio}");
        assert_eq!(rows, rows0, "{start_time} s: the trace differs");
    }
}

/// `simulation.start_time` is checked with the other scenario fields: the file, the field and
/// the value in the message.
#[test]
fn a_bad_start_time_is_refused_naming_the_field_and_value() {
    let text = host_sim::scenario::DEFAULT_TOML;
    assert!(text.contains("start_time = 0.0"));
    for (value, message) in [
        (
            "-1.0",
            "simulation.start_time = -1: must be finite and >= 0",
        ),
        (
            "nan",
            "simulation.start_time = NaN: must be finite and >= 0",
        ),
        (
            "1e15",
            "simulation.start_time = 1000000000000000: must be at most 2^53 ticks \
             (4.503599627370496e11 s)",
        ),
    ] {
        let dir =
            std::env::temp_dir().join(format!("servo-long-run-{}-{}", std::process::id(), value));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.toml");
        std::fs::write(
            &path,
            text.replace("start_time = 0.0", &format!("start_time = {value}")),
        )
        .unwrap();
        let e = Scenario::load(&path).unwrap_err();
        assert_eq!(e, format!("{}: {message}", path.display()));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
