//! Anticogging through the drive (README "Bring-up: anticogging"), on both joints of the
//! cogging scenario (two harmonics, peak 0.112 N m at the motor: 2.0 A of current):
//!
//! * the calibrated table against the plant's true cogging (`τ_cog / Kt` at the bin centres):
//!   its peak residual within 2 % of the cogging's peak. The calibration measures 0.77 % and 0.74 %; a
//!   calibration that left gravity in (0.9 A across a revolution at the shoulder) or took one
//!   direction only (the velocity loop's lag, about 4 % at 1.9 Hz against 50 Hz) fails it;
//! * the velocity ripple at 0.05 rad/s at least 20x lower with the table (measured 48.6x and
//!   51.2x; the issue asks 5x);
//! * the position-hold error of 16 poses over a motor revolution, in the scenario's computed
//!   torque (a PD: the cogging pushes the arm off until `D Kp e` balances it), at least 5x
//!   lower with the table (measured 209x and 545x, both tables loaded); in the cascade structure the velocity
//!   loop's integrator holds within one encoder count with or without it.

use firmware_core::joint::Joint;
use host_sim::anticogging::{
    calibrate, hold_error, residual, true_table, velocity_ripple, with_table,
};
use host_sim::scenario::{Scenario, Structure};

mod common;

fn scenario() -> Scenario {
    common::scenario("anticogging.toml")
}

#[test]
fn the_table_cancels_the_cogging_on_both_joints() {
    let sc = scenario();
    // one encoder count at the joint: 2 pi / (16384 * 100)
    let count = std::f64::consts::TAU / (16384.0 * 100.0);
    let tables = Joint::ALL.map(|j| calibrate(&sc, j, 0.5).unwrap().table);
    // both joints' tables loaded, as a calibrated arm runs
    let on = Joint::ALL
        .into_iter()
        .fold(sc.clone(), |s, j| with_table(&s, j, Some(j.of(&tables))));
    for j in Joint::ALL {
        let table = j.of(&tables);
        let truth = true_table(&sc, j).unwrap();
        let (rms, peak, size) = residual(table, &truth);
        assert!(
            (size - 0.112 / 0.056).abs() < 0.01,
            "{j}: cogging peak {size}"
        );
        assert!(peak < 0.02 * size, "{j}: residual peak {peak} of {size} A");
        assert!(rms < 0.005 * size, "{j}: residual RMS {rms} of {size} A");
        let ripple = [
            velocity_ripple(&sc, j).unwrap(),
            velocity_ripple(&on, j).unwrap(),
        ];
        assert!(
            ripple[0] > 20.0 * ripple[1],
            "{j}: ripple {ripple:?} rad/s without and with the table"
        );
        // without the table the cogging is what ripples: far above the table's residue
        assert!(ripple[0] > 1e-3, "{j}: ripple {ripple:?}");
        // computed torque (the scenario's structure): a PD, the cogging pushes the arm off
        let hold = [hold_error(&sc, j).unwrap(), hold_error(&on, j).unwrap()];
        assert!(hold[0] > 5.0 * hold[1], "{j}: hold {hold:?} rad");
        assert!(hold[0] > 25.0 * count, "{j}: hold {hold:?} rad");
        // the cascade's velocity integrator holds to within a count either way
        let cascade = |s: &Scenario| {
            let mut s = s.clone();
            s.control.structure = Structure::Cascade;
            s
        };
        let held = [cascade(&sc), cascade(&on)].map(|s| hold_error(&s, j).unwrap());
        assert!(
            held[0] < count && held[1] < count,
            "{j}: cascade hold {held:?} rad"
        );
        println!(
            "{j}: residual RMS {rms:.2e} A, peak {peak:.2e} of {size:.3} A; ripple {:.3e} -> \
             {:.3e} rad/s ({:.1}x); hold {:.2e} -> {:.2e} rad ({:.1}x), cascade {:.2e} -> \
             {:.2e} rad",
            ripple[0],
            ripple[1],
            ripple[0] / ripple[1],
            hold[0],
            hold[1],
            hold[0] / hold[1],
            held[0],
            held[1]
        );
    }
}
