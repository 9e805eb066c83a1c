//! Thermal protection in closed loop (`thermal-overload.toml`): the drive estimates its
//! winding temperature from the current it measures, derates its current limit, and keeps the
//! plant's winding below the maximum where the same hold without derating overheats it.

use firmware_core::joint::Joint;
use host_sim::runner::{Metrics, Runner, TraceRow};
use host_sim::scenario::Scenario;

mod common;

fn scenario() -> Scenario {
    common::scenario("thermal-overload.toml")
}

fn run(sc: &Scenario) -> Metrics {
    common::run(sc).1
}

fn run_traced(sc: &Scenario) -> (Vec<TraceRow>, Metrics) {
    Runner::new(sc).unwrap().run(|_| {})
}

const MAXIMUM: f64 = 90.0;

/// Prints one row of the README's table.
fn row(what: &str, m: &Metrics) {
    println!(
        "{what}: winding peak {:.2} °C, estimate's largest error {:.3} K, shoulder RMS error \
         {:.2e} rad, task error max {:.2} mm, faults {}",
        m.peak_winding_temperature[0].unwrap(),
        m.max_temperature_error[0].unwrap(),
        m.rms_joint_error_rad[0],
        m.max_task_error_mm,
        m.faults.len()
    );
}

/// With derating: no fault, the winding's true peak below the 90 °C maximum (measured 86.5 °C;
/// asserted within 85-88 °C, about 2.5 % of the 61.5 K rise), the estimate within the issue's
/// 5 K of the truth although the drive's model is off by -3 % in R_th and +5 % in C_th
/// (measured 2.66 K, asserted within 10 %), and the cost: the shoulder sags until gravity asks
/// no more than the derated limit gives (measured 0.060 rad RMS, asserted within 10 %; 192 mm
/// at the tip at worst).
///
/// Without derating (the same drive, `derated_fraction = 1` and the trip moved to 250 °C) the
/// hold settles above the maximum (measured 93.7 °C) and tracks to 0.05 mm. Its hold current
/// is the gravity torque at the held pose over `N Kt` (computed here from the plant's arm), and
/// the winding's peak is the first-order model's steady state at that current,
/// `ΔT = R_th i² R0 / (1 - α R_th i² R0)` (the run's 57 s of hold are 7 of the heating's time
/// constants `R_th C_th / (1 - α R_th i² R0)`: the rest of the transient is below 0.01 K), the
/// estimate's error there the drive's R_th 3 % low (measured 2.89 K, asserted within 10 %).
/// Then the row with the drive's model exact.
#[test]
fn derating_keeps_the_winding_below_its_maximum_while_the_arm_holds() {
    let sc = scenario();
    let m = run(&sc);
    row("with derating", &m);
    assert!(m.faults.is_empty(), "{:?}", m.faults);
    let peak = m.peak_winding_temperature[0].unwrap();
    assert!(peak < 88.0 && peak > 85.0, "peak {peak} °C");
    let err = m.max_temperature_error[0].unwrap();
    assert!(err < 2.95 && err > 2.4, "estimate off by {err} K");
    let sag = m.rms_joint_error_rad[0];
    assert!(sag > 0.054 && sag < 0.066, "shoulder rms error {sag} rad");
    // the elbow holds little: it stays cool and its estimate close
    assert!(m.peak_winding_temperature[1].unwrap() < 30.0);

    let mut free = sc.clone();
    let p = free.control.thermal.as_mut().unwrap();
    let mut t = p.get(Joint::Shoulder);
    t.derated_fraction = 1.0;
    t.maximum = 250.0;
    *p = t.into();
    let (rows, m) = run_traced(&free);
    row("without derating", &m);
    assert!(m.faults.is_empty(), "{:?}", m.faults);
    let hot = m.peak_winding_temperature[0].unwrap();
    assert!(hot > MAXIMUM + 2.0, "without derating: {hot} °C");
    assert!(m.max_task_error_mm < 0.2, "{}", m.max_task_error_mm);
    // the hold within three encoder counts (3.8e-6 rad each at the joint; measured 3.6e-6 RMS)
    let held = m.rms_joint_error_rad[0];
    assert!(held < 1e-5, "{held} rad");

    // the hold: gravity at the trajectory's end pose through the motor
    let runner = Runner::new(&free).unwrap();
    let q = [1.0, 0.3];
    let g = runner.plant().arm().gravity(&q.into())[0];
    let motor = free.motor.params(Joint::Shoulder);
    let i_hold = g / f64::from(motor.gear_ratio * motor.torque_constant);
    let hold: Vec<f64> = rows.iter().filter(|r| r.t > 5.0).map(|r| r.i[0]).collect();
    let i_mean = hold.iter().sum::<f64>() / hold.len() as f64;
    let th = free.motor.thermal.unwrap().get(Joint::Shoulder);
    let p0 = i_hold * i_hold * free.motor.resistance.get(Joint::Shoulder);
    let rise = th.resistance * p0 / (1.0 - th.alpha * th.resistance * p0);
    let steady = th.ambient + rise;
    let est_err = m.max_temperature_error[0].unwrap();
    println!(
        "hold at {q:?}: gravity {g:.2} N m, {i_hold:.3} A (measured mean {i_mean:.3} A), \
         steady state {steady:.2} °C (peak {hot:.2} °C)"
    );
    // the measured current is the gravity's (the ADC noise averages out over 55 s; the
    // friction at rest is within its Coulomb level, 0.285 N m = 0.05 A)
    assert!((i_mean - i_hold).abs() < 0.06, "{i_mean} vs {i_hold} A");
    // the peak is the analytic steady state within 0.5 % of the rise (0.35 K)
    assert!((hot - steady).abs() < 0.005 * rise, "{hot} vs {steady} °C");
    assert!(
        est_err > 2.6 && est_err < 3.2,
        "estimate off by {est_err} K"
    );

    // the drive's model exact (its R_th and C_th the plant's): the estimate is the winding to
    // what the estimator's once-a-millisecond exact step and the ADC's noise leave (measured
    // 0.008 K; a 1 % error in R_th alone is 0.6 K at this rise), and as the derating follows
    // the estimate, the winding now peaks lower than with the model erring cold by about that
    // model's error (measured 84.07 °C against 86.50 °C, 2.43 K lower for an error of 2.66 K),
    // so the shoulder sags further (measured 0.0731 rad RMS, 262 mm at the tip; within 10 %)
    let mut exact = sc.clone();
    let p = exact.control.thermal.as_mut().unwrap();
    let mut t = p.get(Joint::Shoulder);
    t.thermal_resistance = None;
    t.heat_capacity = None;
    *p = t.into();
    let m = run(&exact);
    row("with derating, the drive's model exact", &m);
    assert!(m.faults.is_empty(), "{:?}", m.faults);
    let exact_peak = m.peak_winding_temperature[0].unwrap();
    let exact_err = m.max_temperature_error[0].unwrap();
    assert!(exact_err < 0.05, "estimate off by {exact_err} K");
    assert!(
        ((peak - exact_peak) - err).abs() < 0.5,
        "peaks {peak} and {exact_peak} °C, the cold model's error {err} K"
    );
    let sag = m.rms_joint_error_rad[0];
    assert!(sag > 0.066 && sag < 0.080, "shoulder rms error {sag} rad");
    let tip = m.max_task_error_mm;
    assert!(tip > 235.0 && tip < 288.0, "task error {tip} mm");
}

/// The drive's R(T̂) in its armature residual: the same heating with the residual monitor's
/// nominal R reads 12.25 A times the 0.16 ohm rise as a fault; with the thermal model the
/// monitor stays quiet through the whole run (checked above: no fault), and without the
/// drive's thermal model it trips.
#[test]
fn the_armature_residual_needs_the_estimated_resistance_on_a_heating_winding() {
    let mut sc = scenario();
    sc.control.thermal = None;
    let m = run(&sc);
    assert!(
        m.faults
            .iter()
            .any(|f| f.fault == firmware_core::fault::Fault::ArmatureResidual),
        "{:?}",
        m.faults
    );
}

/// A refused protection names its scenario field and value; a drive model with nothing to take
/// its parameters from names what is missing.
#[test]
fn a_bad_thermal_table_names_its_field() {
    let mut sc = scenario();
    let p = sc.control.thermal.as_mut().unwrap();
    let mut t = p.get(Joint::Shoulder);
    t.warning = 20.0;
    *p = t.into();
    let e = Runner::new(&sc).err().unwrap();
    assert!(e.contains("control.thermal.warning = 20"), "{e}");
    let mut sc = scenario();
    sc.motor.thermal = None;
    let p = sc.control.thermal.as_mut().unwrap();
    let mut t = p.get(Joint::Shoulder);
    t.ambient = None;
    *p = t.into();
    let e = Runner::new(&sc).err().unwrap();
    assert!(e.contains("control.thermal.ambient"), "{e}");
}
