//! The drive's per-tick entries under adversarial samples, setpoints and commands.

use std::panic::{AssertUnwindSafe, catch_unwind};

use firmware_core::bridge::Bridge;
use firmware_core::cascade::{Cascade, CascadeConfig, Command, Measurement, Mode, Setpoint};
use firmware_core::design::ArmDesign;
use firmware_core::drive_state::Control;
use firmware_core::servo::{ServoInputs, Structure};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Outcome;
use crate::values::f32_near;

/// A command leaves its limits: the duty non-finite or beyond `±duty_max`, or non-zero while
/// the bridge is not switching.
fn command_fault(c: &Command, duty_max: f32) -> Option<String> {
    if !c.duty.is_finite() || c.duty.abs() > duty_max {
        return Some(format!("duty {} outside ±{duty_max}", c.duty));
    }
    if c.bridge != Bridge::Switching && c.duty != 0.0 {
        return Some(format!("duty {} with the bridge {:?}", c.duty, c.bridge));
    }
    None
}

/// `runs` stacks of `ticks` ticks each, alternating the structures: samples mostly plausible
/// (so that the drive enables and runs), often adversarial, with a random command now and then.
pub fn servo(seed: u64, runs: u64, ticks: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e57_0001);
    let mut violations = Vec::new();
    for run in 0..runs {
        let structure = if run % 2 == 0 {
            Structure::Cascade
        } else {
            Structure::ComputedTorque
        };
        let design = ArmDesign {
            structure,
            ..ArmDesign::spec_default()
        };
        let Ok(mut s) = design.servo_at(rng.random()) else {
            violations.push(format!("run {run}: the default design refused"));
            continue;
        };
        let duty_max = design.config().map_or(0.0, |c| c.drives[0].duty_max);
        // how adversarial this run is: the fraction of ticks with odd samples
        let odd = rng.random_range(0.0..0.2);
        let mut encoder = [rng.random::<u32>(); 2];
        for k in 0..ticks {
            for e in &mut encoder {
                *e = e.wrapping_add(rng.random_range(0..40)).wrapping_sub(20);
            }
            let x = if rng.random_bool(odd) {
                ServoInputs {
                    encoder: [rng.random(), rng.random()],
                    link_encoder: [0; 2],
                    current: [f32_near(&mut rng, 20.0), f32_near(&mut rng, 20.0)],
                    bus_voltage: f32_near(&mut rng, 48.0),
                }
            } else {
                ServoInputs {
                    encoder,
                    link_encoder: [0; 2],
                    current: [rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)],
                    bus_voltage: rng.random_range(44.0..52.0),
                }
            };
            let control = rng
                .random_bool(0.01)
                .then(|| Control::from_code(rng.random_range(0..9)));
            let r = catch_unwind(AssertUnwindSafe(|| {
                if let Some(Some(c)) = control {
                    let _ = s.control(c);
                }
                s.tick(&x)
            }));
            match r {
                Err(_) => violations.push(format!("run {run} tick {k}: panic on {x:?}")),
                Ok(o) => {
                    for (j, c) in o.commands.iter().enumerate() {
                        if let Some(v) = command_fault(c, duty_max) {
                            violations.push(format!("run {run} tick {k} joint {j}: {v} on {x:?}"));
                        }
                    }
                }
            }
            if violations.len() > 20 {
                break;
            }
        }
    }
    Outcome {
        inputs: runs * ticks,
        violations,
    }
}

/// `runs` cascades of `ticks` ticks each, every mode, adversarial measurements and setpoints.
pub fn cascade(seed: u64, runs: u64, ticks: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e57_0002);
    let cfg = CascadeConfig::spec_default();
    let mut violations = Vec::new();
    for run in 0..runs {
        let Ok(mut c) = Cascade::new(&cfg) else {
            violations.push("the SPEC cascade refused".into());
            break;
        };
        let odd = rng.random_range(0.0..0.2);
        let mut q = 0.0f32;
        for k in 0..ticks {
            if rng.random_bool(0.005)
                && let Some(m) = Mode::from_code(rng.random_range(0..5))
            {
                let _ = c.set_mode(m);
            }
            q += rng.random_range(-1e-3..1e-3);
            let adversarial = rng.random_bool(odd);
            let v = |rng: &mut ChaCha8Rng, s: f32, plain: f32| {
                if adversarial { f32_near(rng, s) } else { plain }
            };
            let m = Measurement {
                position: v(&mut rng, 10.0, q),
                velocity: if rng.random_bool(0.5) {
                    None
                } else {
                    Some(v(&mut rng, 5.0, 0.0))
                },
                current: v(&mut rng, 20.0, 0.5),
                bus_voltage: v(&mut rng, 48.0, 48.0),
            };
            let sp = Setpoint {
                position: v(&mut rng, 10.0, 0.1),
                velocity: v(&mut rng, 5.0, 0.0),
                torque: v(&mut rng, 50.0, 0.0),
                current: v(&mut rng, 20.0, 1.0),
                current_feedforward: 0.0,
            };
            match catch_unwind(AssertUnwindSafe(|| c.tick(&m, &sp))) {
                Err(_) => violations.push(format!("run {run} tick {k}: panic on {m:?} {sp:?}")),
                Ok(cmd) => {
                    if let Some(e) = command_fault(&cmd, cfg.duty_max) {
                        violations.push(format!("run {run} tick {k}: {e} on {m:?} {sp:?}"));
                    }
                }
            }
            if violations.len() > 20 {
                break;
            }
        }
    }
    Outcome {
        inputs: runs * ticks,
        violations,
    }
}
