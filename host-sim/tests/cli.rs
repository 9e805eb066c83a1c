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
    // bad step
    let out = servo_sim(&["friction", "lag", "--dt", "-1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--dt -1"));
}

#[test]
fn default_run_is_the_joint_step() {
    let out = servo_sim(&[]);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("Position loop") && s.contains("fault            None"),
        "{s}"
    );
}
