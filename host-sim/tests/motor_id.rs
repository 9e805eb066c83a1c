//! Motor identification (`servo-sim identify --motor`) against the plant's truth.

use firmware_core::joint::Joint;
use host_sim::motor_id;
use host_sim::scenario::Scenario;

#[test]
fn print_figures() {
    let sc = Scenario::default_scenario();
    for j in Joint::ALL {
        let r = motor_id::identify(&sc, j, None, 1000.0, |_| {}).unwrap();
        let e = r.estimate;
        let t = r.truth;
        let pct = |a: f32, b: f64| (f64::from(a) / b - 1.0) * 100.0;
        println!("{j}: R {} vs {} ({:+.3} %)", e.electrical.resistance, t.resistance, pct(e.electrical.resistance, t.resistance));
        println!("{j}: L {} vs {} ({:+.3} %)", e.electrical.inductance, t.inductance, pct(e.electrical.inductance, t.inductance));
        println!("{j}: Ke {} vs {} ({:+.3} %)", e.back_emf_constant, t.back_emf_constant, pct(e.back_emf_constant, t.back_emf_constant));
        println!("{j}: Kt {} vs {} ({:+.3} %)", e.torque_constant, t.torque_constant, pct(e.torque_constant, t.torque_constant));
        println!("{j}: J {} vs {} ({:+.3} %)", e.joint_inertia, t.joint_inertia, pct(e.joint_inertia, t.joint_inertia));
        println!("{j}: b {} vs {} ; Fc {} vs {} ; offset {}", e.damping, t.damping, e.coulomb, t.coulomb, e.electrical.current_offset);
        println!("{j}: Jm {} ; bm {} ; gains {:?} true {:?}", r.rotor_inertia, r.viscous_friction, r.gains, r.true_gains);
    }
}
