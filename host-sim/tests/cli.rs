//! The servo-sim command line: outputs, and bad input rejected with a named field, exit code 2
//! and no output files.

use std::process::Command;

fn servo_sim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_servo-sim"))
        .args(args)
        .output()
        .unwrap()
}

fn tmpdir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("servo-sim-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn friction_json_and_csv() {
    let d = tmpdir("json");
    let csv = d.join("trace.csv");
    let out = servo_sim(&[
        "friction",
        "breakaway",
        "--rate",
        "5",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["experiment"], "breakaway");
    let f = v["breakaway_force"].as_f64().unwrap();
    assert!(f > 1.0 && f < 1.5);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,x,v,F,z,u"));
    assert!(lines.count() > 100);
}

#[test]
fn bad_params_file_names_the_field_and_writes_nothing() {
    let d = tmpdir("bad");
    let file = d.join("bad.toml");
    std::fs::write(&file, "sigma0 = -5.0\nsigma1 = 1.0\nsigma2 = 0.4\ncoulomb = 1.0\nstiction = 1.5\nstribeck_velocity = 0.001\n").unwrap();
    let csv = d.join("trace.csv");
    let out = servo_sim(&[
        "friction",
        "stick-slip",
        "--params",
        file.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sigma0") && err.contains("-5"), "{err}");
    assert!(!csv.exists() && std::fs::read_dir(&d).unwrap().count() == 1);
    // unknown key
    std::fs::write(&file, "sigma0 = 5.0\nsigma1 = 1.0\nsigma2 = 0.4\ncoulomb = 1.0\nstiction = 1.5\nstribeck_velocity = 0.001\nsigma3 = 1\n").unwrap();
    let out = servo_sim(&["friction", "stick-slip", "--params", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("sigma3"));
    // representable in the TOML's f64 but not in the firmware's f32: refused as written
    for (line, needle) in [
        (
            "sigma0 = 1e300",
            "sigma0 = 1e300: outside the firmware's f32",
        ),
        (
            "stribeck_velocity = 1e-50",
            "stribeck_velocity = 1e-50: outside the firmware's f32",
        ),
    ] {
        let key = line.split(' ').next().unwrap();
        let base = "sigma0 = 5.0\nsigma1 = 1.0\nsigma2 = 0.4\ncoulomb = 1.0\nstiction = 1.5\nstribeck_velocity = 0.001\n";
        let text: String = base
            .lines()
            .filter(|l| !l.starts_with(key))
            .map(|l| format!("{l}\n"))
            .collect();
        std::fs::write(&file, text + line + "\n").unwrap();
        let out = servo_sim(&["friction", "stick-slip", "--params", file.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("bad.toml: ") && err.contains(needle), "{err}");
    }
    // bad step
    let out = servo_sim(&["friction", "lag", "--dt", "-1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--dt -1"));
}

fn servo_sim_in(dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_servo-sim"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn is_png(path: &std::path::Path) -> bool {
    std::fs::read(path).is_ok_and(|b| b.len() > 1000 && b.starts_with(b"\x89PNG\r\n\x1a\n"))
}

/// No arguments: `compare` on the embedded default into ./out.
#[test]
fn default_run_is_compare_into_out() {
    let d = tmpdir("default");
    let out = servo_sim_in(&d, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("lugre") && s.contains("friction-free reference"),
        "{s}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out/summary.json")).unwrap())
            .unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 4);
    for key in [
        "name",
        "compensation",
        "plant_friction",
        "rms_task_error_mm",
        "max_task_error_mm",
        "rms_joint_error_rad",
        "peak_current_a",
        "faults",
        "sim_seconds",
        "wall_seconds",
        "ns_per_tick",
    ] {
        assert!(cases[0].get(key).is_some(), "missing {key}");
    }
    assert!(is_png(&d.join("out/compare.png")));
    // no staging directory left behind
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
}

#[test]
fn run_writes_trace_summary_and_plots() {
    let d = tmpdir("run");
    let scen = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/step.toml");
    let out = servo_sim_in(
        &d,
        &[
            "run",
            scen,
            "--out",
            "res",
            "--compensation",
            "static",
            "--quiet",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trace = std::fs::read_to_string(d.join("res/trace.csv")).unwrap();
    assert!(trace.starts_with("t,q_d1,q1,qd1,i1,duty1,tau1,friction1,friction_est1,q_d2,"));
    assert_eq!(trace.lines().count(), 1 + 1000, "1 s at 1 kHz");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("res/summary.json")).unwrap())
            .unwrap();
    assert_eq!(v["compensation"], "static");
    for f in ["path.png", "errors.png", "currents.png"] {
        assert!(is_png(&d.join("res").join(f)), "{f}");
    }
}

#[test]
fn bad_scenario_names_field_and_value_exits_2_and_writes_nothing() {
    let d = tmpdir("badscen");
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/default.toml"
    ))
    .unwrap();
    for (bad, needle) in [
        (
            good.replace("radius = 0.25", "radius = -0.25"),
            "trajectory.radius = -0.25",
        ),
        (
            good.replace("duration = 10.0", "duration = 0.0"),
            "simulation.duration = 0",
        ),
        (
            good.replace("radius = 0.25", "radius = 0.9"),
            "trajectory.radius",
        ),
        (good.replace("seed = 1", "seed = 1\nspeed = 3"), "speed"),
        (
            good.replace("plant = \"stiff\"", "plant = \"sticky\""),
            "sticky",
        ),
        (
            good.replace("lambda = 30.0", "lambda = -30.0"),
            "friction.adaptation.lambda = -30",
        ),
        // a wrong type inside the tagged [trajectory] table is named by its key
        (
            good.replace("radius = 0.25", "radius = [0.25]"),
            "radius = [0.25]",
        ),
        (
            good.replace("radius = 0.25", "radius = 0.25\nat = 1.0"),
            "trajectory.at: not a field of type = \"circle\"",
        ),
        // a current reading that saturates below the 30 A instant trip would hide it
        (
            good.replace("current_range = 40.0", "current_range = 25.0"),
            "sensors.current_range = 25: must exceed the instant over-current trip",
        ),
        // the default structure is computed torque: no velocity loop for a velocity-output
        // filter to sit on (a current-reference one is accepted)
        (
            format!(
                "{good}\n[[filters]]\njoint = 1\nkind = \"notch\"\nfrequency = 60.0\n\
                 width = 30.0\ndepth = 20.0\n"
            ),
            "filters[0].placement = \"velocity-output\": only with structure = \"cascade\"",
        ),
        // the observer's limit is firmware-core's, named as the scenario's field
        (
            good.replace(
                "pll_bandwidth = 1000.0",
                "pll_bandwidth = 1000.0\ndisturbance_observer_hz = 500.0",
            ),
            "control.disturbance_observer_hz = 500: must be in (0, 397.9] Hz",
        ),
    ] {
        let f = d.join("bad.toml");
        std::fs::write(&f, bad).unwrap();
        for cmd in ["run", "compare"] {
            let out = servo_sim_in(&d, &[cmd, f.to_str().unwrap(), "--out", "o", "--quiet"]);
            assert_eq!(out.status.code(), Some(2), "{cmd}");
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains(needle), "{cmd}: expected {needle:?} in {err}");
            // only the scenario file: no output directory, no staging directory
            assert_eq!(
                std::fs::read_dir(&d).unwrap().count(),
                1,
                "{cmd} left files"
            );
        }
    }
}

#[test]
fn tune_writes_a_gain_block_a_scenario_accepts() {
    let d = tmpdir("tune");
    let scen = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/step.toml");
    let out = servo_sim_in(
        &d,
        &[
            "tune", scen, "--loop", "current", "--joint", "1", "--out", "t",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("initial") && s.contains("tuned") && s.contains("% lower"),
        "{s}"
    );
    let block = std::fs::read_to_string(d.join("t/tuned.toml")).unwrap();
    let text = std::fs::read_to_string(scen).unwrap() + "\n" + &block;
    host_sim::scenario::Scenario::from_toml(&text).unwrap();
    assert!(is_png(&d.join("t/tune.png")));
    let out = servo_sim_in(
        &d,
        &[
            "tune", scen, "--loop", "current", "--joint", "2", "--out", "u",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(!d.join("u").exists());
}

/// The shipped scenario `name` with each `(from, to)` replaced (each `from` must occur).
fn edited(name: &str, edits: &[(&str, &str)]) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    let mut text = std::fs::read_to_string(path).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{name}: no {from:?}");
        text = text.replace(from, to);
    }
    text
}

/// The names in `dir`, sorted.
fn listing(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// A motor-side viscous friction of 100 N m s/rad against the rotor's 3.66e-5 kg m^2 is a
/// time constant of 0.37 µs, far below the plant's 6.25 µs RK4 substep in a tick that starts at
/// rest (8 substeps, the floor where a joint may reverse, and no more with the tolerance at
/// 1e300 rad; at the default tolerance the plant would refine the ticks instead): the
/// integration explodes in the first tick, beyond the bound or to NaN. This used to hang at 100 % CPU in the plot's axis range; now the
/// run stops in that tick with exit 3, says what, where and when, and writes the summary marked
/// `diverged` and no plots.
#[test]
fn diverging_run_stops_with_exit_3_a_marked_summary_and_no_plots() {
    let d = tmpdir("diverge");
    let f = d.join("visc.toml");
    let text = edited(
        "cascade.toml",
        &[
            ("viscous_friction = 0.0", "viscous_friction = 100.0"),
            ("duration = 10.0", "duration = 0.05"),
            ("substeps = 1\n", "substeps = 1\ntolerance = 1e300\n"),
        ],
    );
    std::fs::write(&f, text).unwrap();
    let out = servo_sim_in(&d, &["run", "visc.toml", "--out", "o", "--quiet"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("diverged: the shoulder joint angle")
            && err.contains("at t = 0.00005 s (tick 1)")
            && (err.contains("beyond the bound ±1e4 rad") || err.contains("= NaN rad")),
        "{err}"
    );
    assert_eq!(listing(&d.join("o")), ["summary.json", "trace.csv"]);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("o/summary.json")).unwrap()).unwrap();
    assert_eq!(v["diverged"]["joint"], 0);
    assert_eq!(v["diverged"]["quantity"], "joint angle");
    assert_eq!(v["diverged"]["tick"], 1);
    // only the header: the diverging tick's row is not written
    let trace = std::fs::read_to_string(d.join("o/trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 1);
    // compare: every case diverges, the summary marks them, no plots
    let out = servo_sim_in(&d, &["compare", "visc.toml", "--out", "c", "--quiet"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("case none: the shoulder joint angle"), "{err}");
    assert_eq!(listing(&d.join("c")), ["summary.json"]);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("c/summary.json")).unwrap()).unwrap();
    assert_eq!(v["cases"][0]["diverged"]["tick"], 1);
}

/// A NaN plant (a winding whose resistance grows 1000-fold per kelvin with a 1 nJ/K heat
/// capacity): caught as not finite, exit 3.
#[test]
fn non_finite_plant_is_reported_as_not_finite() {
    let d = tmpdir("nan");
    let f = d.join("thermal.toml");
    let text = edited(
        "cascade.toml",
        &[
            ("duration = 10.0", "duration = 0.05"),
            (
                "[sensors]",
                "[motor.thermal]\nresistance = 1e-9\ncapacitance = 1e-9\nambient = 25.0\nalpha = 1e3\n\n[sensors]",
            ),
        ],
    );
    std::fs::write(&f, text).unwrap();
    let out = servo_sim_in(&d, &["run", "thermal.toml", "--out", "o", "--quiet"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("= NaN") && err.contains("not finite"), "{err}");
    assert!(!d.join("o/path.png").exists());
}

/// `trace_decimation` beyond the run's 20 000 ticks (step.toml, 1 s at 50 µs): an empty trace
/// and empty plots, exit 0 (it used to panic in the plot, exit 101).
#[test]
fn trace_decimation_beyond_the_tick_count_gives_an_empty_trace() {
    let d = tmpdir("dec");
    let f = d.join("dec.toml");
    let text = edited(
        "step.toml",
        &[("trace_decimation = 20", "trace_decimation = 100000")],
    );
    std::fs::write(&f, text).unwrap();
    let out = servo_sim_in(&d, &["run", "dec.toml", "--out", "o", "--quiet"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trace = std::fs::read_to_string(d.join("o/trace.csv")).unwrap();
    assert_eq!(trace.lines().count(), 1);
    assert!(is_png(&d.join("o/path.png")));
}

/// Each edit of a shipped scenario is refused before the run: exit 2, the file's path, the
/// field and its value in the message, nothing written (no output, no staging, no parent).
#[test]
fn hostile_scenario_values_are_refused_by_field_with_the_file_named() {
    let d = tmpdir("hostile");
    let stop = "stop = { position = 0.02 }";
    let cases: &[(&str, &str, &str, &str)] = &[
        // hard-stop contact: finite, stiffness in (0, 1e8], damping in [0, 1e4]
        (
            "fault-hard-stop.toml",
            stop,
            "stop = { position = 0.02, stiffness = nan }",
            "faults[0].stop.stiffness = NaN: must be in (0, 1e8] N m/rad",
        ),
        (
            "fault-hard-stop.toml",
            stop,
            "stop = { position = 0.02, stiffness = -1e5 }",
            "faults[0].stop.stiffness = -100000: must be in",
        ),
        (
            "fault-hard-stop.toml",
            stop,
            "stop = { position = 0.02, stiffness = 1e300 }",
            "faults[0].stop.stiffness = 1e300: must be in",
        ),
        (
            "fault-hard-stop.toml",
            stop,
            "stop = { position = 0.02, damping = -1e6 }",
            "faults[0].stop.damping = -1000000: must be in [0, 1e4] N m s/rad",
        ),
        (
            "fault-hard-stop.toml",
            stop,
            "stop = { position = nan }",
            "faults[0].stop.position = NaN: must be finite",
        ),
        // the field that was required and ignored is gone
        (
            "fault-hard-stop.toml",
            stop,
            "stop = { position = 0.02, direction = 1.0 }",
            "unknown field `direction`",
        ),
        // an injected bus at most 2 x the nominal 48 V
        (
            "fault-undervoltage.toml",
            "voltage = 20.0",
            "voltage = 1e300",
            "faults[0].voltage = 1e300: must be in [0, 96] V",
        ),
        // beyond f32: named as the scenario's field, not the drive's internal one
        (
            "default.toml",
            "bus_voltage = 48.0",
            "bus_voltage = 1e300",
            "motor.bus_voltage = 1e300: must be representable in the drive's f32",
        ),
        // L/R = 1.4e-3 / 0.6 = 2.333 ms is the current PI's integral time: a 10 ms tick is longer
        (
            "default.toml",
            "tick = 50e-6",
            "tick = 0.01",
            "simulation.tick = 0.01: must not exceed the motor's electrical time constant L/R = 2.3333e-3 s",
        ),
        // R/L = 0.6 / 1e-7 = 6e6 rad/s against 2 pi 1000 Hz = 6283 rad/s
        (
            "default.toml",
            "inductance = 1.4e-3",
            "inductance = 1e-7",
            "motor.inductance = 1e-7: with motor.resistance = 0.6 gives an electrical pole R/L = 6.0000e6 rad/s",
        ),
        // 1 % of the 40 A range: 0.4 A
        (
            "default.toml",
            "adc_resolution = 0.009765625",
            "adc_resolution = 1e300",
            "sensors.adc_resolution = 1e300: must be at most 1 % of sensors.current_range = 40 A",
        ),
        // 16384 counts: 0.95 x 48 V / 0.056 = 814 rad/s at the motor moves 106 counts a tick;
        // 2^32 - 1 counts move 4294967295 x 814.3 x 50e-6 / 2 pi = 2.7831e7
        (
            "default.toml",
            "encoder_counts = 16384",
            "encoder_counts = 4294967295",
            "sensors.encoder_counts = 4294967295: moves the 16-bit counter 2.7831e7 counts in one tick",
        ),
        (
            "default.toml",
            "model = \"paper\"",
            "model = \"paper\"\nmass = [1.0, 1.0]",
            "unknown field `mass`",
        ),
        // 10 s at 1 ns: 1e10 ticks
        (
            "default.toml",
            "tick = 50e-6",
            "tick = 1e-9",
            "simulation.tick = 1e-9: simulation.duration = 10 s at this tick is 1.000e10 ticks, more than the limit of 1e9",
        ),
        // 3600 s at 20 kHz, every tick: 7.2e7 rows of 310 bytes
        (
            "default.toml",
            "trace_decimation = 20",
            "trace_decimation = 1",
            "simulation.trace_decimation = 1: the trace would be 22.3 GB (72000000 rows",
        ),
    ];
    for (name, from, to, needle) in cases {
        let mut text = edited(name, &[(from, to)]);
        if needle.contains("trace_decimation") {
            text = text.replace("duration = 10.0", "duration = 3600.0");
        }
        let f = d.join("bad.toml");
        std::fs::write(&f, text).unwrap();
        let out = servo_sim_in(&d, &["run", "bad.toml", "--out", "new/o", "--quiet"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{to}: {err}");
        assert!(
            err.contains("bad.toml: ") && err.contains(needle),
            "expected {needle:?} in {err}"
        );
        assert_eq!(listing(&d), ["bad.toml"], "{to} left files");
    }
}

/// The friction lab bounds its work (5e6 steps) and refuses non-finite results: exit 2 naming
/// the flag, or 3 for no finite result, within seconds and writing no CSV.
#[test]
fn friction_lab_bounds_its_work_and_refuses_non_finite_results() {
    let d = tmpdir("lab");
    let csv = d.join("t.csv");
    let csv = csv.to_str().unwrap();
    for (args, code, needle) in [
        // 5 periods of 2 pi / 1e-6 s at 1 ms: 3.1e10 steps
        (
            &["lag", "--omega", "1e-6"][..],
            2,
            "--omega 1e-6 (5 periods) at --dt 0.001: 3.1416e7 s of experiment is 3.142e10 steps, more than the limit of 5e6",
        ),
        (
            &["lag", "--omega", "1e-300"][..],
            2,
            "--omega 1e-300 (5 periods)",
        ),
        // a period of 20 steps of 1 ms at most: omega <= 314 rad/s
        (
            &["lag", "--omega", "1e300"][..],
            2,
            "--omega 1e300: must be at most 314.1592653589793 rad/s",
        ),
        // 30 s at 1 ns
        (
            &["stick-slip", "--dt", "1e-9"][..],
            2,
            "--dt 1e-9: 3.0000e1 s of experiment is 3.000e10 steps",
        ),
        // 2 Fs = 3 N at 1e-6 N/s: 3e6 s
        (
            &["breakaway", "--rate", "1e-6"][..],
            2,
            "--rate 1e-6 (a ramp to 2 Fs over 3e6 s)",
        ),
    ] {
        let out = servo_sim(&[&["friction"], args, &["--csv", csv]].concat());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(needle), "expected {needle:?} in {err}");
        assert!(!std::path::Path::new(csv).exists());
    }
    // the Stribeck sweep at 1 us: 30 bristle time constants g(v) / (sigma0 |v|) are 4.49 s at
    // 1e-4 m/s and 2.22 s at 2e-4 (the classic parameters), over the 2e6 steps a speed gets;
    // those four speeds are reported unsettled and left out of the error figure
    let out = servo_sim(&["friction", "stribeck", "--dt", "1e-6", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["unsettled_speeds"],
        serde_json::json!([-1e-4, 1e-4, -2e-4, 2e-4])
    );
    let table = v["table"].as_array().unwrap();
    assert_eq!(table.iter().filter(|r| r["settled"] == false).count(), 4);
    assert!(v["max_relative_error"].as_f64().unwrap() < 1e-3);
    // a 1e300 kg mass is refused by its field; a 1e6 kg one (the largest accepted) never
    // slips: no period, exit 3, no CSV
    let p = d.join("heavy.toml");
    let base = "sigma0 = 1e5\nsigma1 = 316.0\nsigma2 = 0.4\ncoulomb = 1.0\nstiction = 1.5\nstribeck_velocity = 0.001\n";
    for (mass, code, needle) in [
        (
            "1e300",
            2,
            "heavy.toml: mass = 1e300: must be in [1e-6, 1e6]",
        ),
        ("1e6", 3, "period is not a finite number"),
    ] {
        std::fs::write(&p, format!("{base}mass = {mass}\n")).unwrap();
        let out = servo_sim(&[
            "friction",
            "stick-slip",
            "--params",
            p.to_str().unwrap(),
            "--csv",
            csv,
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{err}");
        assert!(err.contains(needle) && err.contains("heavy.toml"), "{err}");
        assert!(!std::path::Path::new(csv).exists());
    }
}

/// The output directory is replaced as a whole: `compare` then `run` into one directory leaves
/// no stale compare.png; staging left by a dead process (pid 4294967, above Linux's largest
/// pid_max 4194304, so never running) is removed; a directory holding a file servo-sim does not
/// write is not replaced (exit 2, untouched); a run that fails after staging leaves no parent
/// directory it created.
#[test]
fn output_directory_is_replaced_as_a_whole() {
    let d = tmpdir("commit");
    let f = d.join("short.toml");
    std::fs::write(
        &f,
        edited("default.toml", &[("duration = 10.0", "duration = 0.2")]),
    )
    .unwrap();
    let ok = |args: &[&str]| {
        let out = servo_sim_in(&d, args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    ok(&["compare", "short.toml", "--out", "o", "--quiet"]);
    assert!(d.join("o/compare.png").exists());
    std::fs::create_dir_all(d.join(".o.partial-4294967")).unwrap();
    std::fs::write(d.join(".o.partial-4294967/trace.csv"), "t\n").unwrap();
    ok(&["run", "short.toml", "--out", "o", "--quiet"]);
    assert_eq!(
        listing(&d.join("o")),
        [
            "currents.png",
            "errors.png",
            "path.png",
            "summary.json",
            "trace.csv"
        ]
    );
    assert_eq!(listing(&d), ["o", "short.toml"]);
    std::fs::write(d.join("o/notes.txt"), "mine").unwrap();
    let out = servo_sim_in(&d, &["run", "short.toml", "--out", "o", "--quiet"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--out o: holds notes.txt"));
    assert_eq!(
        std::fs::read_to_string(d.join("o/notes.txt")).unwrap(),
        "mine"
    );
    // fails after the staging directory is made: QEMU cannot be started
    let out = servo_sim_in(
        &d,
        &[
            "run",
            "short.toml",
            "--out",
            "new/deep/o",
            "--quiet",
            "--pil",
            "--qemu",
            "/nonexistent/qemu",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(listing(&d), ["o", "short.toml"]);
}

/// `servo-sim identify --motor` as a command on the embedded default scenario (the elbow: its
/// sequence is 2.75 s): exit 0, motor.toml, motor.json and motor.png written, the block parsed
/// back into the scenario it is for validates and carries the JSON's values, the figures within
/// the bounds. Refused, each with exit 2, the flag or field and its value on stderr, no
/// header on stdout (validated before anything is printed) and nothing written: a NaN
/// bandwidth, a bandwidth without `--motor`, joint 2, a missing scenario file, and a bandwidth
/// below the motor's R/L (0.6 ohm / 1.4 mH = 428.6 rad/s; 50 Hz is 314.2 rad/s), refused up
/// front against the nominal motor, not after the run.
#[test]
fn identify_motor_writes_a_block_the_scenario_takes_and_refuses_bad_flags() {
    let d = tmpdir("identify-motor");
    let out_dir = d.join("out");
    let out_s = out_dir.to_str().unwrap();
    let o = servo_sim(&["identify", "--motor", "--joint", "1", "--out", out_s]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.starts_with("servo-sim identify --motor: "),
        "{stdout}"
    );
    assert_eq!(listing(&out_dir), ["motor.json", "motor.png", "motor.toml"]);
    assert!(is_png(&out_dir.join("motor.png")));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("motor.json")).unwrap())
            .unwrap();
    assert_eq!(v["joint"], 1);
    // the elbow's sequence, 0.2 + 0.4 + 1.042 + 1.113 s, and 0.1 s of hold
    let duration = v["duration"].as_f64().unwrap();
    assert!((duration - 2.8548).abs() < 1e-3, "{duration}");
    for (name, tol) in [("R [ohm]", 0.02), ("L [H]", 0.02), ("Kt [N m/A]", 0.02)] {
        let e = v["relative_error"][name].as_f64().unwrap();
        assert!(e.abs() < tol, "{name}: {e}");
    }
    let block = std::fs::read_to_string(out_dir.join("motor.toml")).unwrap();
    assert!(block.contains("[motor.identified.elbow]"), "{block}");
    let text = edited("default.toml", &[]) + "\n" + &block;
    let sc = host_sim::scenario::Scenario::from_toml(&text).unwrap();
    let m = sc.motor.identified.elbow.unwrap();
    assert!(sc.motor.identified.shoulder.is_none());
    let r = v["identified"]["resistance"].as_f64().unwrap();
    assert!(
        (m.resistance / r - 1.0).abs() < 1e-6,
        "{} vs {r}",
        m.resistance
    );
    let l = v["identified"]["inductance"].as_f64().unwrap();
    assert!(
        (m.inductance / l - 1.0).abs() < 1e-6,
        "{} vs {l}",
        m.inductance
    );

    let missing = d.join("no-such.toml");
    let cases: [(Vec<&str>, &str); 5] = [
        (
            vec![
                "identify",
                "--motor",
                "--joint",
                "1",
                "--current-bandwidth-hz",
                "NaN",
            ],
            "--current-bandwidth-hz NaN",
        ),
        (
            vec!["identify", "--joint", "1", "--current-bandwidth-hz", "500"],
            "--current-bandwidth-hz 500: only with --motor",
        ),
        (vec!["identify", "--motor", "--joint", "2"], "--joint 2"),
        (
            vec![
                "identify",
                missing.to_str().unwrap(),
                "--motor",
                "--joint",
                "0",
            ],
            "no-such.toml",
        ),
        (
            vec![
                "identify",
                "--motor",
                "--joint",
                "0",
                "--current-bandwidth-hz",
                "50",
            ],
            "--current-bandwidth-hz 50: 2π f = 314.2 rad/s must be at least the nominal motor's R/L = 428.6 rad/s",
        ),
    ];
    for (k, (args, needle)) in cases.into_iter().enumerate() {
        let out = d.join(format!("refused-{k}"));
        let args = [&args[..], &["--out", out.to_str().unwrap()]].concat();
        let o = servo_sim(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(
            o.stdout.is_empty(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stdout)
        );
        assert!(!out.exists(), "{args:?}: {:?}", listing(&out));
    }
}

/// `calibrate-cogging --motor-speed 0` is refused before its header is printed: exit 2, the
/// flag and value on stderr, nothing on stdout, nothing written.
#[test]
fn calibrate_cogging_refuses_a_zero_speed_before_printing() {
    let d = tmpdir("cogging-speed");
    let out = d.join("out");
    let o = servo_sim(&[
        "calibrate-cogging",
        "--joint",
        "0",
        "--motor-speed",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--motor-speed 0: must be finite and > 0"),
        "{err}"
    );
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(!out.exists());
}

/// A bad `points` list is refused naming the point, its field and value, with exit 2 and
/// nothing written: a target out of the workspace (found by the drive's planner: the list's
/// first prefix it refuses), a line through the base's hole, times out of order or not
/// finite, a per-joint limit in task space, a list too long, a joint-rate limit not > 0 or in
/// joint space.
#[test]
fn bad_points_lists_name_the_point_exit_2_and_write_nothing() {
    let d = tmpdir("badpoints");
    let many = (0..9)
        .map(|k| format!("{{ time = {k}.5, target = [1.2, 0.4] }}"))
        .collect::<Vec<_>>()
        .join(", ");
    let line = "points = [{ time = 0.2, target = [1.0, 0.9] }, { time = 1.5, target = [1.5, 0.2] }, { time = 2.0, target = [0.6, 0.5] }, { time = 4.0, target = [1.2, 0.4] }]";
    let cases = [
        (
            edited(
                "points-line.toml",
                &[("target = [1.5, 0.2]", "target = [2.5, 0.2]")],
            ),
            "trajectory.points[1].target = [2.5, 0.2]: is out of range (each point, and the line to it, must stay 2 cm inside the workspace)",
        ),
        (
            edited(
                "points-line.toml",
                &[("from = [1.2, 0.4]", "from = [2.2, 0.4]")],
            ),
            "trajectory.from = [2.2, 0.4]: is out of range",
        ),
        (
            edited(
                "points-line.toml",
                &[("target = [0.6, 0.5]", "target = [-0.75, -0.1]")],
            ),
            "trajectory.points[2].target = [-0.75, -0.1]: is out of range",
        ),
        (
            edited("points-line.toml", &[("time = 1.5", "time = 0.1")]),
            "trajectory.points[1].time = 0.1: must be after the point before (0.2)",
        ),
        (
            edited(
                "points-line.toml",
                &[("velocity = 0.8", "velocity = [0.8, 1.0]")],
            ),
            "trajectory.velocity = [0.8, 1.0]: one value along the path in task space",
        ),
        (
            edited("points-line.toml", &[(line, &format!("points = [{many}]"))]),
            "trajectory.points: 9 points; a list holds 1 to 8",
        ),
        (
            edited(
                "points.toml",
                &[("jerk = [40.0, 100.0]", "jerk = [40.0, 0.0]")],
            ),
            "trajectory.jerk = 0: must be finite and > 0",
        ),
        (
            edited(
                "points-line.toml",
                &[("jerk = 30.0", "jerk = 30.0\njoint_velocity = [6.0, -1.0]")],
            ),
            "trajectory.joint_velocity = [6.0, -1.0]: must be finite and > 0",
        ),
        (
            edited(
                "points.toml",
                &[(
                    "synchronised = true",
                    "synchronised = true\njoint_velocity = [6.0, 6.0]",
                )],
            ),
            "trajectory.joint_velocity: only for space = \"task\"",
        ),
        (
            edited("points-line.toml", &[("time = 1.5", "time = nan")]),
            "trajectory.points[1].time = NaN: must be finite",
        ),
    ];
    for (text, needle) in cases {
        std::fs::write(d.join("bad.toml"), text).unwrap();
        let out = servo_sim_in(&d, &["run", "bad.toml", "--out", "o", "--quiet"]);
        assert_eq!(out.status.code(), Some(2), "{needle}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "expected {needle:?} in {err}");
        assert_eq!(listing(&d), ["bad.toml"], "{needle}: left files");
    }
}

/// `frequency-response` on compliant.toml's elbow: the CSV (frequency, magnitude and phase
/// of the open loop and the plant) parses, its |G| peak is the resonance the JSON reports, and
/// that is the two-mass model's frequency (58.88 Hz at the circle's start) within half the
/// analysis grid's step (the peak is read off the grid: 2.1 % for 120 points over 6-833 Hz)
/// plus 0.5 % for the model's idealisation (measured 58.68 Hz, -0.36 %). Bad flags exit 2
/// naming the value and write nothing.
#[test]
fn frequency_response_writes_the_compliant_elbows_resonance_and_refuses_bad_flags() {
    use host_sim::frequency_response::{Chirp, two_mass_frequency};
    let d = tmpdir("frf");
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/compliant.toml");
    let out = servo_sim_in(
        &d,
        &["frequency-response", file, "--joint", "1", "--out", "o"],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{stdout}");
    let o = d.join("o");
    assert_eq!(
        listing(&o),
        [
            "frequency_response.csv",
            "frequency_response.json",
            "frequency_response.png"
        ]
    );
    assert!(is_png(&o.join("frequency_response.png")));
    let mut csv = csv::Reader::from_path(o.join("frequency_response.csv")).unwrap();
    assert_eq!(
        csv.headers().unwrap(),
        vec![
            "frequency_hz",
            "open_loop_db",
            "open_loop_phase_deg",
            "plant_db",
            "plant_phase_deg"
        ]
    );
    let rows: Vec<[f64; 5]> = csv
        .records()
        .map(|r| {
            let r = r.unwrap();
            std::array::from_fn(|k| r[k].parse::<f64>().unwrap())
        })
        .collect();
    let chirp = Chirp::elbow();
    assert_eq!(rows.len(), chirp.points);
    assert!(rows.iter().flatten().all(|x| x.is_finite()));
    assert!(
        rows.iter()
            .all(|r| r[2].abs() <= 180.0 && r[4].abs() <= 180.0)
    );
    // the plant's peak above the antiresonance, from the CSV
    let peak = rows
        .iter()
        .filter(|r| r[0] > 45.0)
        .max_by(|a, b| a[3].total_cmp(&b[3]))
        .unwrap()[0];
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("frequency_response.json")).unwrap())
            .unwrap();
    let reported = json["resonance_hz"].as_f64().unwrap();
    assert!((reported / peak - 1.0).abs() < 1e-5, "{reported} vs {peak}");
    let sc = host_sim::scenario::Scenario::load(std::path::Path::new(file)).unwrap();
    let analytic = two_mass_frequency(&sc, firmware_core::joint::Joint::Elbow)
        .unwrap()
        .unwrap();
    assert_eq!(json["two_mass_hz"].as_f64(), Some(analytic));
    let tolerance = chirp.grid_step().sqrt() - 1.0 + 0.005;
    assert!(
        (peak / analytic - 1.0).abs() < tolerance,
        "resonance {peak} Hz, two-mass {analytic} Hz"
    );
    assert!(stdout.contains("two-mass model"), "{stdout}");

    for (args, needle) in [
        (vec![file, "--joint", "2"], "--joint 2: must be 0 or 1"),
        (vec![file, "--to", "20000"], "--to 20000: must exceed"),
        (
            vec![file, "--from", "-5"],
            "--from -5: must be finite and > 0 Hz",
        ),
        (
            vec![file, "--amplitude", "0"],
            "--amplitude 0: must be in (0, 20] A",
        ),
        (
            vec![file, "--duration", "nan"],
            "--duration NaN: must be in (0, 60] s",
        ),
        (
            vec![file, "--points", "1"],
            "--points 1: must be in [2, 2000]",
        ),
    ] {
        let e = tmpdir("frf-bad");
        let out = servo_sim_in(
            &e,
            &[&["frequency-response"], &args[..], &["--out", "o"]].concat(),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: expected {needle:?} in {err}"
        );
        assert!(listing(&e).is_empty(), "{args:?} wrote {:?}", listing(&e));
        assert!(out.stdout.is_empty(), "{args:?} printed");
    }
}
