//! The whole arm in closed loop (host-sim's runner: two firmware-core drives, the arm-level
//! computed torque, the RK4 plant with LuGre joint friction, sensors with noise).

use host_sim::report::write_trace;
use host_sim::runner::Runner;
use host_sim::scenario::{CompensationKind, FrictionSet, Scenario, Structure};

mod common;

use common::{run, scenario, scenarios_dir};

fn with(mut sc: Scenario, plant: FrictionSet, comp: CompensationKind) -> Scenario {
    sc.friction.model = Some(FrictionSet::Stiff);
    sc.friction.plant = plant;
    sc.friction.compensation = comp;
    sc
}

/// The default scenario (seed-1 circle, computed torque, stiff friction): the LuGre observer
/// with friction-level adaptation takes the task-space error from 0.382 mm RMS to 0.036 mm
/// (10.7x; the friction-free plant without compensation gives 0.050 mm), within the current
/// limit.
#[test]
fn lugre_compensation_cuts_the_task_error_on_the_default_scenario() {
    let sc = Scenario::default_scenario();
    assert_eq!(sc.control.structure, Structure::ComputedTorque);
    let (_, none) = run(&with(
        sc.clone(),
        FrictionSet::Stiff,
        CompensationKind::None,
    ));
    let (_, lugre) = run(&with(
        sc.clone(),
        FrictionSet::Stiff,
        CompensationKind::Lugre,
    ));
    // measured 0.382 / 0.0358 mm = 10.7x: a bound of 8x fails once the compensated error grows
    // by a third
    assert!(
        none.rms_task_error_mm > 8.0 * lugre.rms_task_error_mm,
        "none {} lugre {}",
        none.rms_task_error_mm,
        lugre.rms_task_error_mm
    );
    // absolute bounds 20 % above the measured 0.0358 mm RMS and 0.0861 mm peak (0.25 m circle)
    assert!(
        lugre.rms_task_error_mm < 0.043 && lugre.max_task_error_mm < 0.103,
        "{lugre:?}"
    );
    for m in [&none, &lugre] {
        assert!(m.faults.is_empty(), "{:?}", m.faults);
        assert!(
            m.peak_current_a
                .iter()
                .zip(sc.motor.current_limit.values())
                .all(|(&i, limit)| i < limit),
            "{:?}",
            m.peak_current_a
        );
    }
}

/// Compensation on a friction-free plant costs under 10 %:
///
/// * with the production cascade (model torque feedforward, LuGre in each velocity loop):
///   measured +3 %, the velocity integrators take up the torque the model assumes;
/// * with the default computed torque and the friction-level adaptation: measured -14 %
///   (0.043 mm against 0.050 mm; the level goes to 0 within the first second and the
///   adaptation then also trims other model error). Without the adaptation, the seed's eq. 11
///   has no integral action and the same mistake costs 6.8x (0.344 mm): kept as a
///   characterisation of why the default adapts.
#[test]
fn compensation_on_a_friction_free_plant() {
    let cascade = scenario("cascade.toml");
    let (_, free) = run(&with(
        cascade.clone(),
        FrictionSet::None,
        CompensationKind::None,
    ));
    let (_, comp) = run(&with(cascade, FrictionSet::None, CompensationKind::Lugre));
    assert!(
        comp.rms_task_error_mm <= 1.10 * free.rms_task_error_mm,
        "cascade: free {} comp {}",
        free.rms_task_error_mm,
        comp.rms_task_error_mm
    );
    let ct = Scenario::default_scenario();
    assert!(ct.friction.adaptation.is_some());
    let (_, free) = run(&with(ct.clone(), FrictionSet::None, CompensationKind::None));
    let (_, comp) = run(&with(
        ct.clone(),
        FrictionSet::None,
        CompensationKind::Lugre,
    ));
    assert!(
        comp.rms_task_error_mm <= 1.10 * free.rms_task_error_mm,
        "computed torque: free {} comp {}",
        free.rms_task_error_mm,
        comp.rms_task_error_mm
    );
    let mut seed = ct;
    seed.friction.adaptation = None;
    let (_, comp) = run(&with(seed, FrictionSet::None, CompensationKind::Lugre));
    let ratio = comp.rms_task_error_mm / free.rms_task_error_mm;
    assert!(
        ratio > 5.0 && ratio < 9.0,
        "computed torque without adaptation: free {} comp {}",
        free.rms_task_error_mm,
        comp.rms_task_error_mm
    );
}

/// The adapted friction level finds the plant: about 1 with the stiff friction the model
/// assumes (mean over the last 5 s within 0.9..1.1; measured 0.986 / 1.017), near 0 on a
/// friction-free plant (mean below 0.2; measured 0.143 / 0.024, joint 0 making brief
/// excursions to about 0.4 at its velocity reversals). That the level stays in [0, 2] is the
/// projection's doing, tested in firmware-core's friction tests.
#[test]
fn the_adapted_friction_level_follows_the_plant() {
    for (plant, lo, hi) in [
        (FrictionSet::Stiff, 0.9, 1.1),
        (FrictionSet::None, 0.0, 0.2),
    ] {
        let sc = with(Scenario::default_scenario(), plant, CompensationKind::Lugre);
        let mut r = Runner::new(&sc).unwrap();
        let n = r.total_ticks();
        let (mut sum, mut count) = ([0.0f64; 2], 0.0);
        for k in 1..=n {
            r.step();
            let level = r.servo().friction_level();
            if k > n / 2 && k % 20 == 0 {
                for j in 0..2 {
                    sum[j] += f64::from(level[j]);
                }
                count += 1.0;
            }
        }
        let mean = sum.map(|s| s / count);
        println!("{plant:?}: mean friction level over the last 5 s {mean:?}");
        assert!(
            mean.iter().all(|m| (lo..=hi).contains(m)),
            "{plant:?}: {mean:?}"
        );
    }
}

/// Joint step of 0.1 rad at 0.1 s through the cascades, position loop at 3 Hz (current-limited
/// at 20 A for the first few ms). The design is first order at ωp = 2π·3: no overshoot and 2 %
/// settling at ln 50 / ωp = 0.21 s (measured 0.21 and 0.24 s). Bounds: overshoot < 2 %,
/// settling < 0.3 s, final error < 1e-4 rad.
#[test]
fn step_scenario_meets_its_bounds() {
    let sc = scenario("step.toml");
    let (rows, m) = run(&sc);
    assert!(m.faults.is_empty(), "{:?}", m.faults);
    for j in 0..2 {
        let pts: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.q[j])).collect();
        let f = host_sim::metrics::step_figures(&pts, 0.1, 0.0, 0.1, 0.02);
        assert!(f.overshoot < 0.02, "joint {j}: {f:?}");
        assert!(f.settling_time < 0.3, "joint {j}: {f:?}");
        assert!((f.final_error * 0.1).abs() < 1e-4, "joint {j}: {f:?}");
    }
}

/// Each shipped fault scenario, in both structures: the fault is detected within its bound
/// (from the injection, or from the first contact for the stall), every axis starts its
/// reaction in the tick the fault is seen, and no joint moves faster than the circle itself
/// afterwards (it is held or braked, it does not fall). Bounds: about twice the measured
/// latencies of the README's table (encoder freeze 1.65 ms, stall 4.2 ms cascade and 5.2 ms
/// computed torque from contact, the rest in the tick of the injection), and 0.6 rad/s on the
/// speed (measured at most 0.41 rad/s, the circle's own speed at the fault; a joint falling
/// under the shoulder's gravity passes 2 rad/s within 0.1 s).
#[test]
fn injected_faults_are_detected_and_every_axis_reacts_at_once() {
    let h = 50e-6;
    let mut cases = Vec::new();
    for (file, fault, within) in [
        ("fault-encoder-freeze", "ArmatureResidual", 3.5e-3),
        ("fault-current-offset", "ArmatureResidual", h),
        ("fault-hard-stop", "MotionResidual", 11e-3),
        ("fault-undervoltage", "UnderVoltage", h),
        ("fault-bus-loss", "UnderVoltage", h),
    ] {
        cases.push((format!("{file}.toml"), fault, within));
        cases.push((format!("{file}-computed-torque.toml"), fault, within));
    }
    // the lost link: the trip comes with the first measurement after the silence
    for file in ["pil-link-loss.toml", "pil-link-loss-cascade.toml"] {
        cases.push((file.into(), "Watchdog", h));
    }
    for (file, fault, within) in cases {
        {
            let sc = scenario(&file);
            let at = sc.faults[0].at();
            let (_, m) = run(&sc);
            let first = m
                .faults
                .first()
                .unwrap_or_else(|| panic!("{file}: no fault"));
            assert_eq!(format!("{:?}", first.fault), fault, "{file}");
            let from = m.contact.unwrap_or(at);
            assert!(
                first.t >= from && first.t <= from + within + 1e-9,
                "{file}: latched at {} (from {from})",
                first.t
            );
            for j in 0..2 {
                assert_eq!(
                    m.reactions[j],
                    Some(first.t),
                    "{file}: joint {j} reacted late"
                );
                assert!(
                    m.peak_speed_after_fault[j] < 0.6,
                    "{file}: joint {j} reached {} rad/s",
                    m.peak_speed_after_fault[j]
                );
            }
        }
    }
}

/// The heaviest case: the arm held straight out (q = (pi/2, 0), gravity g1 + g2 = 80.65 N m on
/// the shoulder) when the bus drops to 20 V: both joints brake in the tick, and the shoulder
/// sinks no faster than the braking terminal speed at the full gravity torque,
/// `w = (g1 + g2) R / (N^2 Ke Kt) = 80.65 / 52.27 = 1.543 rad/s` (gravity only falls as it
/// swings down; measured 1.34 rad/s), within the 2 rad/s of the safe-drive issue; the current
/// stays below the 20 A chopping limit all run (14.4 A holds the full load). An arm that fell
/// freely, or a brake chopped too early, would pass 2 rad/s within 0.1 s.
#[test]
fn the_arm_held_horizontal_sinks_no_faster_than_the_braking_terminal_speed() {
    let motor = firmware_core::motor::MotorParams::SPEC_DEFAULT;
    let n = motor.gear_ratio;
    let damping = n * n * motor.back_emf_constant * motor.torque_constant / motor.resistance;
    let [g1, g2] = firmware_core::arm::Arm::<f64>::paper().gravity_coefficients();
    let terminal = (g1 + g2) / f64::from(damping);
    assert!((terminal - 1.543).abs() < 1e-3, "{terminal}");
    for file in [
        "fault-undervoltage-horizontal.toml",
        "fault-undervoltage-horizontal-computed-torque.toml",
    ] {
        let sc = scenario(file);
        let (_, m) = run(&sc);
        let first = m
            .faults
            .first()
            .unwrap_or_else(|| panic!("{file}: no fault"));
        assert_eq!(format!("{:?}", first.fault), "UnderVoltage", "{file}");
        assert_eq!(m.reactions, [Some(first.t); 2], "{file}");
        let w = m.peak_speed_after_fault[0];
        assert!(w <= terminal && w > 1.0, "{file}: shoulder {w} rad/s");
        assert!(
            m.peak_speed_after_fault[1] < 0.6,
            "{file}: elbow {:?}",
            m.peak_speed_after_fault
        );
        assert!(
            m.peak_current_a[0] < 20.0,
            "{file}: {:?} A",
            m.peak_current_a
        );
    }
}

/// The fault lifecycle end to end, host commands in the measurement frames as over PIL: the
/// bus drops to 20 V at 2 s (under-voltage, both axes brake), the fault reset at 2.5 s is
/// refused on both joints naming under-voltage (code 7), the bus returns at 3 s, the reset at
/// 3.2 s is accepted and both axes end switch on disabled, braking: no joint falls.
#[test]
fn a_fault_reset_is_refused_while_the_cause_holds_and_accepted_after() {
    let sc = scenario("fault-reset.toml");
    let (_, m) = run(&sc);
    assert_eq!(format!("{:?}", m.faults[0].fault), "UnderVoltage");
    assert_eq!(m.commands.len(), 2, "{:?}", m.commands);
    let uv = firmware_core::fault::Fault::UnderVoltage.code();
    assert_eq!(m.commands[0].refused, [Some(uv); 2]);
    assert_eq!(m.commands[1].refused, [None; 2]);
    assert!((m.commands[1].t - 3.2).abs() < 1e-9);
    assert_eq!(
        m.final_states,
        [Some(firmware_core::drive_state::DriveState::SwitchOnDisabled); 2]
    );
    for w in m.peak_speed_after_fault {
        assert!(w < 0.6, "{w} rad/s");
    }
}

#[test]
fn same_scenario_and_seed_give_a_byte_identical_trace() {
    let mut sc = Scenario::default_scenario();
    sc.simulation.duration = 2.0;
    let dir = std::env::temp_dir().join(format!("servo-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b, c) = (dir.join("a.csv"), dir.join("b.csv"), dir.join("c.csv"));
    write_trace(&a, &run(&sc).0).unwrap();
    write_trace(&b, &run(&sc).0).unwrap();
    sc.simulation.seed = 2;
    write_trace(&c, &run(&sc).0).unwrap();
    let (ta, tb, tc) = (
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        std::fs::read(&c).unwrap(),
    );
    assert!(ta.len() > 10_000);
    assert_eq!(ta, tb);
    assert_ne!(ta, tc, "another seed changes the sensor noise");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_shipped_scenario_loads_and_a_physical_arm_runs() {
    let dir = scenarios_dir();
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let sc = Scenario::load(&e.unwrap().path()).unwrap();
        Runner::new(&sc).unwrap();
        n += 1;
    }
    assert!(n >= 8);
    assert_eq!(
        Scenario::from_toml(host_sim::scenario::DEFAULT_TOML).unwrap(),
        Scenario::default_scenario()
    );
    // a rigid arm from masses and lengths (1 m links so the seed's circle fits)
    let text = host_sim::scenario::DEFAULT_TOML.replace(
        "model = \"paper\"",
        "model = \"physical\"\nmass = [8.0, 4.0]\nlength = [1.0, 1.0]\ncom = [0.5, 0.5]\ninertia = [0.67, 0.33]",
    );
    let mut sc = Scenario::from_toml(&text).unwrap();
    sc.simulation.duration = 2.0;
    let (_, m) = run(&sc);
    assert!(m.faults.is_empty() && m.rms_task_error_mm < 0.5, "{m:?}");
}

/// The default circle with an elbow of its own (gear 160, Kt = Ke = 0.031, Jm = 1.2e-5, 12 A):
/// both structures track as with two SPEC joints, and the elbow draws its torque through its
/// own N Kt = 4.96 N m/A instead of the shoulder's 5.6.
#[test]
fn a_different_elbow_motor_and_gear_tracks_the_default_circle() {
    let mixed_text = host_sim::scenario::DEFAULT_TOML
        .replace("gear_ratio = 100.0", "gear_ratio = [100.0, 160.0]")
        .replace(
            "torque_constant = 0.056",
            "torque_constant = [0.056, 0.031]",
        )
        .replace(
            "back_emf_constant = 0.056",
            "back_emf_constant = [0.056, 0.031]",
        )
        .replace(
            "rotor_inertia = 3.66e-5",
            "rotor_inertia = [3.66e-5, 1.2e-5]",
        )
        .replace("current_limit = 20.0", "current_limit = [20.0, 12.0]");
    for structure in ["computed-torque", "cascade"] {
        let load = |text: &str| {
            let text = text.replace(
                "structure = \"computed-torque\"",
                &format!("structure = \"{structure}\""),
            );
            let mut sc = Scenario::from_toml(&text).unwrap();
            sc.simulation.duration = 6.0;
            sc
        };
        let (_, spec) = run(&load(host_sim::scenario::DEFAULT_TOML));
        let (_, mixed) = run(&load(&mixed_text));
        assert!(mixed.faults.is_empty(), "{structure}: {:?}", mixed.faults);
        // each joint within its own current limit (the elbow's is 12 A)
        assert!(mixed.peak_current_a[1] < 12.0 && mixed.peak_current_a[0] < 20.0);
        // 10 s runs measured 0.0358 mm (computed torque) and 0.0101 mm (cascade) for both
        // elbows; a drive sending the elbow the shoulder's current per N m would leave 13 % of
        // its torque to the loops
        assert!(
            (mixed.rms_task_error_mm / spec.rms_task_error_mm - 1.0).abs() < 0.05,
            "{structure}: {} mm vs {} mm",
            mixed.rms_task_error_mm,
            spec.rms_task_error_mm
        );
        // same arm, nearly the same torque (the lighter elbow rotor: 0.307 against 0.366 kg m²
        // reflected), so the peak elbow current scales by 5.6 / 4.96 = 1.129 (10 s: 1.122)
        let ratio = mixed.peak_current_a[1] / spec.peak_current_a[1];
        assert!(
            (ratio / (5.6 / 4.96) - 1.0).abs() < 0.03,
            "{structure}: elbow current ratio {ratio}"
        );
    }
}
