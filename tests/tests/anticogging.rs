//! Anticogging through the drive (README "Bring-up: anticogging"), on both joints of the
//! cogging scenario (two harmonics, peak 0.112 N m at the motor: 1.92 A of current):
//!
//! * the calibrated table against the plant's true cogging (`τ_cog / Kt` at the bin centres):
//!   its peak residual within 2 % of the cogging's peak. The calibration measures 0.8 %; a
//!   calibration that left gravity in (0.9 A across a revolution at the shoulder) or took one
//!   direction only (the velocity loop's lag, about 4 % at 1.9 Hz against 50 Hz) fails it;
//! * the velocity ripple at 0.05 rad/s at least 20x lower with the table (measured 48x and
//!   52x; the issue asks 5x);
//! * the position-hold error: already at the encoder's resolution without the table (the
//!   velocity loop's integrator cancels the cogging at rest), and no worse with it.

use firmware_core::joint::Joint;
use host_sim::anticogging::{
    calibrate, hold_error, residual, true_table, velocity_ripple, with_table,
};
use host_sim::scenario::Scenario;

fn scenario() -> Scenario {
    Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../host-sim/scenarios/anticogging.toml"),
    )
    .unwrap()
}

#[test]
fn the_table_cancels_the_cogging_on_both_joints() {
    let sc = scenario();
    // one encoder count at the joint: 2 pi / (16384 * 100)
    let count = std::f64::consts::TAU / (16384.0 * 100.0);
    for j in Joint::ALL {
        let c = calibrate(&sc, j, 0.5).unwrap();
        let truth = true_table(&sc, j).unwrap();
        let (rms, peak, size) = residual(&c.table, &truth);
        assert!(
            (size - 0.112 / 0.056).abs() < 0.1,
            "{j}: cogging peak {size}"
        );
        assert!(peak < 0.02 * size, "{j}: residual peak {peak} of {size} A");
        assert!(rms < 0.005 * size, "{j}: residual RMS {rms} of {size} A");
        let on = with_table(&sc, j, Some(&c.table));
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
        let hold = [hold_error(&sc, j).unwrap(), hold_error(&on, j).unwrap()];
        assert!(hold[0] < 3.0 * count, "{j}: hold {hold:?} rad");
        assert!(hold[1] < 1.1 * hold[0], "{j}: hold {hold:?} rad");
        println!(
            "{j}: residual RMS {rms:.2e} A, peak {peak:.2e} of {size:.3} A; ripple {:.3e} -> \
             {:.3e} rad/s ({:.1}x); hold {:.2e} -> {:.2e} rad",
            ripple[0],
            ripple[1],
            ripple[0] / ripple[1],
            hold[0],
            hold[1]
        );
    }
}
