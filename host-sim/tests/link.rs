//! The setup the host sends a PIL drive: every shipped scenario's fits one frame, survives the
//! wire unchanged, and rebuilds on the far side into exactly the drives the host runs.

use host_sim::runner::Runner;
use host_sim::scenario::Scenario;
use servo_link::frame::{Decoder, Kind, MAX_FRAME, decode, encode};
use servo_link::message::Setup;

fn scenarios() -> Vec<(String, Scenario)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut v: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| (p.display().to_string(), Scenario::load(&p).unwrap()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    assert!(v.len() >= 9, "shipped scenarios: {}", v.len());
    v
}

#[test]
fn every_shipped_setup_crosses_the_link_intact_and_rebuilds_the_same_drives() {
    for (name, sc) in scenarios() {
        let runner = Runner::new(&sc).unwrap();
        let setup = runner.setup();
        let mut buf = [0u8; MAX_FRAME];
        let n = encode(Kind::Setup, setup, &mut buf).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        assert!(n <= MAX_FRAME, "{name}: {n} bytes");
        let mut d = Decoder::new();
        let mut got = None;
        for &b in &buf[..n] {
            if let Some((k, p)) = d.push(b) {
                assert_eq!(k, Kind::Setup);
                got = Some(decode::<Setup>(p).unwrap());
            }
        }
        let got = got.unwrap_or_else(|| panic!("{name}: no frame"));
        assert_eq!(&got, setup, "{name}");
        let cfg = got.servo_config().unwrap();
        for j in 0..2 {
            assert_eq!(&cfg.drives[j], runner.cascade_config(j), "{name} joint {j}");
        }
        println!("{name}: setup frame {n} bytes");
    }
}

#[test]
fn a_setup_the_drive_must_refuse_names_the_field() {
    let runner = Runner::new(&Scenario::default_scenario()).unwrap();
    let mut bad = *runner.setup();
    bad.tick_period = -50e-6;
    let e = bad
        .servo_config()
        .and_then(|c| firmware_core::servo::ArmServo::new(&c))
        .unwrap_err();
    assert_eq!((e.scope, e.field), ("drives", "tick_period"));
    let mut bad = *runner.setup();
    bad.pll_bandwidth = 1e9;
    let e = bad
        .servo_config()
        .and_then(|c| firmware_core::servo::ArmServo::new(&c))
        .unwrap_err();
    assert_eq!((e.scope, e.field), ("encoders", "bandwidth"));
}
