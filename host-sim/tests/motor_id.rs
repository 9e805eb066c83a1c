//! Motor identification (`servo-sim identify --motor`) against the plant's truth, closed loop
//! through the drive's measurements (decoded encoder, PLL speed, ADC current with the default
//! scenario's 0.02 A noise and 9.8 mA steps, the applied duty times the measured bus).

use firmware_core::joint::Joint;
use firmware_core::motor::MotorParams;
use host_sim::motor_id::{self, MotorIdentified};
use host_sim::runner::Runner;
use host_sim::scenario::Scenario;

fn rel(a: f32, b: f64) -> f64 {
    f64::from(a) / b - 1.0
}

fn check(r: &MotorIdentified, sc: &Scenario) {
    let (e, t) = (&r.estimate, &r.truth);
    let j = r.joint;
    // the Resistance state's excursion: the steps' swing `a t_s²/4` (`a = N Kt ΔI / J`) plus
    // what the hold trim leaves of a hold-current error as large as the Coulomb level,
    // `Fc / (J ω_h²)`, ω_h = 10 rad/s (firmware_core::motor_id); 20 % on top. Before the
    // half first step, Settle's measured current and the trim: +35 mrad on the elbow.
    //
    // Measured (seeds 1 to 8): 0.076-0.100 mrad on the shoulder (bound 0.46), 0.654-0.658 mrad
    // on the elbow (bound 4.32), 1.01 mrad on the elbow with a 0.2 A ADC offset. The bound is
    // not tightened to what a doubling would break: its second term is a worst case of an
    // unknown, the friction Settle's hold left in the hold current (anywhere in ±Fc at rest,
    // here it happens to be small), and it is that term, not the swing `a t_s²/4` (0.71 mrad
    // on the elbow, 0.076 on the shoulder, which the measurements are), that dominates the
    // bound. A bound on the swing alone would be broken by a legitimate friction state; the
    // failures this catches are the creep of a full first step or a missing trim (tens of
    // mrad).
    let cfg = motor_id::config(sc, j, sc.motor.params(j)).unwrap();
    let n = f64::from(cfg.nominal.gear_ratio);
    let a = n * t.torque_constant * f64::from(cfg.step_current) / t.joint_inertia;
    let ts = f64::from(cfg.step_time);
    let bound = 1.2 * (a * ts * ts / 4.0 + t.coulomb.max(0.285) / (t.joint_inertia * 100.0));
    println!(
        "{j}: excursion in the Resistance state {:.3} mrad (bound {:.3} mrad)",
        1e3 * r.resistance_excursion,
        1e3 * bound
    );
    assert!(
        r.resistance_excursion < bound,
        "{j}: excursion {} rad, bound {bound}",
        r.resistance_excursion
    );
    // the figures: R, L, Kt within 2 %, J within 5 % (measured: at most 0.21 % for
    // R, L, Kt and 0.64 % for J over seeds 1 to 8; a fit that lost the ADC offset or the
    // back-EMF term in the steps misses R by several %)
    //
    // Ke (the issue sets no figure): within 0.05 %. Over seeds 1 to 8 both joints' Ke are
    // within 0.0054 % (shoulder -0.0047 %, elbow -0.0054 % at worst), +0.002 % on the warm
    // winding, -0.002 % with the ADC offset, +0.001 % with the nominal motor 20 % off: the
    // runs' 0.3 and 0.8 rad/s put 1.7 and 4.5 V of back-EMF against 0.02 A of ADC noise. The
    // bound is 10x that spread and 1/24 of what the warm winding's resistance rise did to Ke
    // when the back-EMF fit held the steps' R (+1.212 %), so a bias of that kind breaks it.
    //
    // damping and Coulomb level against the plant's LuGre (sigma2 0.3 N m s/rad, Fc 0.285 N m,
    // the motor's own viscous friction 0) within 5 %: over seeds 1 to 8 both joints within
    // 1.63 % (b on the shoulder; 1.2 % before the steps swung about zero), with the nominal
    // motor 20 % off (elbow) b -0.90 %, Fc +0.40 %, J -0.35 %. The former single fit with the
    // acceleration through the speed loop's transients gave -44 % / +44 % on b and -26 % /
    // -113 % on Fc; pairing the runs with only 20 ms off their ends (the speed still
    // settling) +8 % on the shoulder's Fc.
    let cases = [
        ("R", rel(e.electrical.resistance, t.resistance), 0.02),
        ("L", rel(e.electrical.inductance, t.inductance), 0.02),
        ("Ke", rel(e.back_emf_constant, t.back_emf_constant), 5e-4),
        ("Kt", rel(e.torque_constant, t.torque_constant), 0.02),
        ("J", rel(e.joint_inertia, t.joint_inertia), 0.05),
        ("b", rel(e.damping, t.damping), 0.05),
        ("Fc", rel(e.coulomb, t.coulomb), 0.05),
    ];
    for (name, err, _) in cases {
        print!("{j} {name} {:+.3} %  ", 100.0 * err);
    }
    println!();
    for (name, err, tol) in cases {
        assert!(err.abs() < tol, "{j} {name}: {:+.4} %", 100.0 * err);
    }
    // (no check of the gains here: kp = L ωc and Ti = L/R are the identified R and L through
    // CascadeConfig::current_loop_design, so their errors are L's and L/R's, asserted above;
    // that the written block is exactly that design is `the_gains_block_is_the_reported_loop`)
}

#[test]
fn both_joints_within_the_figures_and_the_default_scenario_keeps_its_error() {
    let sc = Scenario::default_scenario();
    let mut text = include_str!("../scenarios/default.toml").to_string();
    for j in Joint::ALL {
        let r = motor_id::identify(&sc, j, None, sc.control.current_bandwidth_hz, |_| {}).unwrap();
        check(&r, &sc);
        text.push('\n');
        text.push_str(&motor_id::toml_block(&r, &sc));
    }
    // the blocks taken as is
    let identified = Scenario::from_toml(&text).unwrap();
    assert!(
        identified.motor.identified.shoulder.is_some()
            && identified.motor.identified.elbow.is_some()
    );
    let rms = |s: &Scenario| {
        let (_, m) = Runner::new(s).unwrap().run(|_| {});
        assert!(m.faults.is_empty() && m.diverged.is_none());
        m.rms_task_error_mm
    };
    let (truth, ident) = (rms(&sc), rms(&identified));
    println!("default scenario: {truth:.4} mm with the true motors, {ident:.4} mm identified");
    assert!((ident / truth - 1.0).abs() < 0.10, "{ident} vs {truth} mm");
}

/// The drive's nominal motor 20 % off (R, L, Kt, Ke, Jm): the sequence scales its regressors
/// and its hold current from it, but the fit does not lean on it.
#[test]
fn a_wrong_nominal_motor_does_not_bias_the_fit() {
    let sc = Scenario::default_scenario();
    let m = sc.motor.params(Joint::Elbow);
    let nominal = MotorParams {
        resistance: 1.2 * m.resistance,
        inductance: 0.8 * m.inductance,
        torque_constant: 1.2 * m.torque_constant,
        back_emf_constant: 0.8 * m.back_emf_constant,
        rotor_inertia: 1.2 * m.rotor_inertia,
        ..m
    };
    let r = motor_id::identify(&sc, Joint::Elbow, Some(nominal), 1000.0, |_| {}).unwrap();
    check(&r, &sc);
}

/// A warm winding: the plant's thermal model on with a small heat capacity (0.3 J/K behind
/// 20 K/W: τ 6 s, some 90 K/s at the steps' 17 W), the drive's estimate of it in the inputs,
/// so that the winding is 20 K and more above the 25 °C the plant's R0 is given at over the
/// steps (measured: 54.58 °C, the drive's estimate 50.60 °C). The referral `1 + α ΔT̂` is then
/// 10 %, far beyond the bounds: the fitted R is the winding's R during the steps (0.017 %),
/// `R / R_ref = 1 + α (T̂ - 25)`, and `R_ref` is R0 carried through that referral within 0.1 %
/// (with 0.83 K of heating the referral was 0.33 % against a 1 % bound). The winding heats on
/// in the speed runs: with the steps' R held there, `ū - R ī` carried `ΔR ī` and Ke came out
/// +1.212 %; with each window's R from the drive's estimate, +0.002 %.
#[test]
fn resistance_with_the_winding_temperature() {
    let mut text = include_str!("../scenarios/default.toml").replace(
        "current_limit = 20.0\n",
        "current_limit = 20.0\nthermal = { resistance = 20.0, capacitance = 0.3, ambient = 25.0 }\n",
    );
    text = text.replace(
        "pll_bandwidth = 1000.0\n",
        "pll_bandwidth = 1000.0\nthermal = { warning = 140.0, maximum = 150.0, derated_fraction = 0.3 }\n",
    );
    let sc = Scenario::from_toml(&text).unwrap();
    let r = motor_id::identify(&sc, Joint::Shoulder, None, 1000.0, |_| {}).unwrap();
    check(&r, &sc);
    let e = r.estimate.electrical;
    let tw = e.temperature.unwrap();
    let r_ref = e.reference_resistance.unwrap();
    let t_plant = r.truth.temperature.unwrap();
    println!(
        "winding {t_plant:.2} °C (estimate {tw:.2}), R {} (true {}), at 25 °C {r_ref} (R0 0.6)",
        e.resistance, r.truth.resistance
    );
    assert!(t_plant - 25.0 >= 20.0, "only {t_plant} °C");
    assert!((tw - 25.0) >= 20.0, "estimate {tw} °C");
    let alpha = 0.00393;
    let k = f64::from(e.resistance) / f64::from(r_ref);
    assert!(
        (k / (1.0 + alpha * f64::from(tw - 25.0)) - 1.0).abs() < 1e-5,
        "{k}"
    );
    // R_ref against the plant's R0 carried through the same referral: `R0 (1 + α (T - 25)) /
    // (1 + α (T̂ - 25))` (the plant's mean winding temperature T over the steps, the drive's
    // estimate T̂) within 0.1 %; R_ref against R0 itself is off by the estimate's error, the
    // drive's model 4 K below the plant's winding here (+1.4 % on R_ref: measured 0.60863)
    let want = 0.6 * (1.0 + alpha * (t_plant - 25.0)) / (1.0 + alpha * f64::from(tw - 25.0));
    assert!(
        (f64::from(r_ref) / want - 1.0).abs() < 1e-3,
        "{r_ref} vs {want}"
    );
    assert!((f64::from(r_ref) / 0.6 - 1.0).abs() < 0.02, "{r_ref}");
}

/// The current sensor reads 0.2 A high (`sensors.adc_offset`): the fit's constant takes it
/// out (`i_off = -c/R`), and R, L, Kt, J, b and Fc keep their figures.
#[test]
fn an_adc_offset_is_taken_out() {
    let text = include_str!("../scenarios/default.toml")
        .replace("adc_offset = 0.0\n", "adc_offset = 0.2\n");
    let sc = Scenario::from_toml(&text).unwrap();
    for j in Joint::ALL {
        let r = motor_id::identify(&sc, j, None, 1000.0, |_| {}).unwrap();
        let e = &r.estimate;
        println!(
            "{j}: offset {:.5} A, R {:+.3} %, L {:+.3} %, Kt {:+.3} %, J {:+.3} %, b {:+.3} %, Fc {:+.3} %",
            e.electrical.current_offset,
            100.0 * rel(e.electrical.resistance, r.truth.resistance),
            100.0 * rel(e.electrical.inductance, r.truth.inductance),
            100.0 * rel(e.torque_constant, r.truth.torque_constant),
            100.0 * rel(e.joint_inertia, r.truth.joint_inertia),
            100.0 * rel(e.damping, r.truth.damping),
            100.0 * rel(e.coulomb, r.truth.coulomb),
        );
        assert!(
            (e.electrical.current_offset - 0.2).abs() < 0.01,
            "{j}: offset {}",
            e.electrical.current_offset
        );
        check(&r, &sc);
    }
}

/// `--current-bandwidth-hz` other than the scenario's: the `[[gains]]` block it writes makes
/// the next run's current loop exactly `CascadeConfig::current_loop_design` of the identified
/// R and L at that bandwidth, setpoint weight `1 - R/(L ωc)` included (the override used to
/// force weight 1).
#[test]
fn the_gains_block_is_the_reported_loop() {
    let sc = Scenario::default_scenario();
    let hz = 600.0;
    let r = motor_id::identify(&sc, Joint::Elbow, None, hz, |_| {}).unwrap();
    let mut text = include_str!("../scenarios/default.toml").to_string();
    text.push('\n');
    let block = motor_id::toml_block(&r, &sc);
    assert!(
        block.contains("[[gains]]") && block.contains("setpoint_weight"),
        "{block}"
    );
    text.push_str(&block);
    let loaded = Scenario::from_toml(&text).unwrap();
    let runner = Runner::new(&loaded).unwrap();
    let cfg = runner.design().config().unwrap();
    let e = r.estimate.electrical;
    let vmax = runner.design().joints[1].bus_voltage;
    let want = firmware_core::cascade::CascadeConfig::current_loop_design(
        e.resistance,
        e.inductance,
        (std::f64::consts::TAU * hz) as f32,
        vmax,
    );
    assert_eq!(cfg.drives[1].current_loop, want);
    assert!(want.setpoint_weight < 1.0);
}

/// The rotor inertia `(J - D_jj)/N²` carries J's error `J / (N² Jm)`-fold, 25-fold on the
/// shoulder: `J - D_jj` reaches zero at a J low by `N² Jm / J` (3.95 % there, computed here
/// from the plant: 0.366 of 9.27 kg m²), within the 5 % J bound; the block the next run would
/// refuse is refused here, naming the value; where `J - D_jj` is not clearly positive the
/// nominal rotor is kept.
#[test]
fn a_block_the_next_run_refuses_is_not_written() {
    let sc = Scenario::default_scenario();
    let mut r = motor_id::identify(&sc, Joint::Shoulder, None, 1000.0, |_| {}).unwrap();
    assert!(r.rotor_inertia_identified);
    motor_id::checked_block(&r, &sc).unwrap();
    let m = sc.motor.params(Joint::Shoulder);
    let n = f64::from(m.gear_ratio);
    let links = f64::from(r.estimate.joint_inertia) - n * n * r.rotor_inertia;
    // the J at which J - D_jj is zero, against the plant's J: the reflected rotor's share
    let threshold = 1.0 - links / r.truth.joint_inertia;
    let share = f64::from(m.reflected_inertia()) / r.truth.joint_inertia;
    println!(
        "shoulder: J - D_jj is zero at a J {:.2} % low (N² Jm / J = {:.2} %)",
        100.0 * threshold,
        100.0 * share
    );
    assert!((threshold - share).abs() < 1e-3, "{threshold} vs {share}");
    assert!(threshold > 0.038 && threshold < 0.041, "{threshold}");
    // a J half a percent past it
    let j = (1.0 - threshold - 0.005) * r.truth.joint_inertia;
    let nominal = f64::from(m.rotor_inertia);
    assert_eq!(
        motor_id::rotor_inertia(j, links, n, nominal),
        (nominal, false)
    );
    // the raw value, were it written
    r.rotor_inertia = (j - links) / (n * n);
    assert!(r.rotor_inertia <= 0.0, "{}", r.rotor_inertia);
    let e = motor_id::checked_block(&r, &sc).unwrap_err();
    println!("{e}");
    assert!(e.contains("rotor_inertia"), "{e}");
}
