//! Friction identification through the drive (velocity-mode Stribeck sweep, stepped
//! presliding lines), with the default scenario's sensor noise (12-bit ADC, 0.02 A rms) on the `stiff`
//! set, and compensation with the identified parameters.

use firmware_core::friction::lugre::LugreParams;
use host_sim::identify::identify;
use host_sim::pool::Pool;
use host_sim::runner::Runner;
use host_sim::scenario::{IdentifiedFriction, Scenario};

fn rel(a: f32, b: f32) -> f64 {
    (f64::from(a) / f64::from(b) - 1.0).abs()
}

/// Measured (both joints): Fc +0.02 / +0.05 %, Fs -1.3 / -1.1 %, sigma2 +0.04 / -0.55 %,
/// vs +3.9 / +3.2 %; from the stepped presliding lines with the model's bias correction
/// (`identify::presliding`) sigma0 +0.36 / +0.03 % (1-sigma 1.9 / 1.0 %) and sigma1 +0.93 /
/// -0.25 % (1-sigma 1.4 / 1.0 %), where the linear fit alone reads sigma0 -13 % (the previous
/// sub-count lines read -16 / -5.2 %, sigma1 +0.4 / -4.9 %). With the identified sets the
/// LuGre compensation of the default scenario keeps the task error within 5 % of the true
/// sets' (measured 0.0357 against 0.0357 mm with the default friction-level adaptation).
#[test]
fn identification_recovers_the_stiff_set_and_compensates_as_well() {
    let sc = Scenario::default_scenario();
    let runner = Runner::new(&sc).unwrap();
    let mut with = sc.clone();
    let pool = Pool::new(None).unwrap();
    for joint in firmware_core::joint::Joint::ALL {
        let j = joint.index();
        let truth: LugreParams = runner.true_friction(joint).unwrap();
        let (full, _) = identify(&sc, joint, &pool, |_, _| {}).unwrap();
        let (id, b) = (full.params, full.bristle);
        let (c, t) = (id.curve, truth.curve);
        println!(
            "joint {j}: Fc {:+.4} Fs {:+.4} sigma2 {:+.4} vs {:+.4} sigma0 {:+.4} sigma1 {:+.4}",
            c.coulomb / t.coulomb - 1.0,
            c.stiction / t.stiction - 1.0,
            id.sigma2 / truth.sigma2 - 1.0,
            c.stribeck_velocity / t.stribeck_velocity - 1.0,
            id.sigma0 / truth.sigma0 - 1.0,
            id.sigma1 / truth.sigma1 - 1.0
        );
        // the derived 1-sigma bounds, relative
        let (sd0, sd1) = (
            b.sigma0_sd / f64::from(id.sigma0),
            b.damping_sd / f64::from(id.sigma1),
        );
        println!(
            "joint {j}: 1-sigma sigma0 {sd0:.4} sigma1 {sd1:.4}, chi2/dof {:.2} (linear {:.2})",
            b.chi2_dof, b.linear_chi2_dof
        );
        // bounds: Fc 0.2 %, Fs 2 %, sigma2 1 %, vs 5 %: 1.2x to 2.5x the larger of the two
        // joints' measured errors (doc comment), so that a 3x regression fails
        assert!(
            rel(c.coulomb, t.coulomb) < 0.002,
            "joint {j} Fc {} vs {}",
            c.coulomb,
            t.coulomb
        );
        assert!(
            rel(c.stiction, t.stiction) < 0.02,
            "joint {j} Fs {} vs {}",
            c.stiction,
            t.stiction
        );
        assert!(
            rel(id.sigma2, truth.sigma2) < 0.01,
            "joint {j} sigma2 {} vs {}",
            id.sigma2,
            truth.sigma2
        );
        assert!(
            rel(c.stribeck_velocity, t.stribeck_velocity) < 0.05,
            "joint {j} vs {} vs {}",
            c.stribeck_velocity,
            t.stribeck_velocity
        );
        // the figures: sigma0 within 5 %, sigma1 within 25 % and within the derived
        // bound, taken as two of its 1-sigma (95 %); the bounds themselves below 3 % (measured
        // 1.0 to 1.9 %), so that the bound cannot pass a regression by growing
        assert!(
            rel(id.sigma0, truth.sigma0) < 0.05,
            "joint {j} sigma0 {} vs {}",
            id.sigma0,
            truth.sigma0
        );
        assert!(
            rel(id.sigma1, truth.sigma1) < 0.25 && rel(id.sigma1, truth.sigma1) < 2.0 * sd1,
            "joint {j} sigma1 {} vs {} (1-sigma {sd1:.4})",
            id.sigma1,
            truth.sigma1
        );
        assert!(
            rel(id.sigma0, truth.sigma0) < 2.0 * sd0,
            "joint {j} sigma0 {} vs {} (1-sigma {sd0:.4})",
            id.sigma0,
            truth.sigma0
        );
        assert!(
            sd0 < 0.03 && sd1 < 0.03,
            "joint {j} bounds {sd0:.4} {sd1:.4}"
        );
        with.friction
            .identified
            .push(IdentifiedFriction::from_params(joint, &id));
    }
    let (_, true_model) = Runner::new(&sc).unwrap().run(|_| {});
    let (_, identified) = Runner::new(&with).unwrap().run(|_| {});
    println!(
        "task error: identified sets {:.4} mm, true sets {:.4} mm",
        identified.rms_task_error_mm, true_model.rms_task_error_mm
    );
    assert!(
        identified.rms_task_error_mm <= 1.05 * true_model.rms_task_error_mm,
        "identified {} vs true {}",
        identified.rms_task_error_mm,
        true_model.rms_task_error_mm
    );
}
