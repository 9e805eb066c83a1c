//! Peak supervision residuals over scenarios: how close each monitor comes to its threshold
//! on clean runs (the false-trip margin) and when each fault is first seen.
//!
//! `cargo run --release -p host-sim --example residuals -- host-sim/scenarios/*.toml`

use firmware_core::drive_state::DriveState;
use firmware_core::joint::Joint;
use host_sim::runner::Runner;
use host_sim::scenario::Scenario;

fn main() -> Result<(), String> {
    for path in std::env::args().skip(1) {
        let sc = Scenario::load(std::path::Path::new(&path))?;
        let mut r = Runner::new(&sc)?;
        let total = r.total_ticks();
        let h = sc.simulation.tick;
        let mut peak = [[0.0f32; 3]; 2];
        let mut first = None;
        for k in 1..=total {
            r.step();
            let s = r.servo();
            let m = s.motion_residual();
            for j in Joint::ALL {
                let d = s.drive(j);
                let (a, c) = d.residuals();
                let p = &mut peak[j.index()];
                if d.fault().is_none() && s.state(j) == DriveState::OperationEnabled {
                    p[0] = p[0].max(a.unwrap_or(0.0).abs());
                    p[1] = p[1].max(c.unwrap_or(0.0).abs());
                    p[2] = p[2].max(m[j.index()].abs());
                }
                if first.is_none()
                    && let Some(f) = d.fault()
                {
                    first = Some((k as f64 * h, j, f));
                }
            }
        }
        println!("{path}: first fault {first:?}");
        for j in Joint::ALL {
            let p = peak[j.index()];
            println!(
                "  {j:?}: armature {:.3} V, current tracking {:.3} A, motion {:.2} N m",
                p[0], p[1], p[2]
            );
        }
    }
    Ok(())
}
