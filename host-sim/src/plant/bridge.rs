//! The armature voltage each bridge state applies (SPEC section 6), for the plants.
//!
//! A plant's input per joint is `Some(u)` for a bridge that sets the armature voltage
//! (switching: `u = d V_bus`; braking with both low sides on: `u = 0`) or `None` for a bridge
//! with every switch off, where the body diodes decide:
//!
//! * a current `i != 0` freewheels into the bus through two diodes,
//!   `u = -sgn(i) (V_bus + 2 V_d)`, until it reaches zero, where the diodes block;
//! * from zero a current starts only when the back-EMF exceeds what the diodes block,
//!   `|e| > V_bus + 2 V_d` (`e = Ke N w`): the motor then regenerates into the bus, braking.
//!   Below that it coasts.
//!
//! The voltage is held over a tick from its start (the current's sign and the back-EMF there);
//! [`after_tick`] applies the diodes' blocking to the current the tick ends with.

use firmware_core::bridge::Bridge;

/// Forward drop of one body diode, V.
pub const DIODE_DROP: f64 = 0.7;

/// The plant input for `bridge` at `duty` on a bus of `bus` V: `Some(u)` switching or braking,
/// `None` off.
pub fn input(bridge: Bridge, duty: f64, bus: f64) -> Option<f64> {
    match bridge {
        Bridge::Switching => Some(duty * bus),
        Bridge::Brake => Some(0.0),
        Bridge::Off => None,
    }
}

/// The armature voltage (V) over a tick that starts with current `i0` (A) and back-EMF `e0`
/// (V) for plant input `u` on a bus of `bus` V.
///
/// ```
/// use host_sim::plant::bridge::armature_voltage;
/// assert_eq!(armature_voltage(Some(24.0), 48.0, 3.0, 10.0), 24.0);
/// // off, current flowing: into the bus through two diodes
/// assert_eq!(armature_voltage(None, 48.0, 3.0, 10.0), -49.4);
/// // off at zero current below the bus: the terminals follow the back-EMF, nothing flows
/// assert_eq!(armature_voltage(None, 48.0, 0.0, 10.0), 10.0);
/// // off at zero current above the bus: the diodes clamp the terminals, current starts
/// assert_eq!(armature_voltage(None, 48.0, 0.0, 60.0), 49.4);
/// ```
pub fn armature_voltage(u: Option<f64>, bus: f64, i0: f64, e0: f64) -> f64 {
    let clamp = bus.abs() + 2.0 * DIODE_DROP;
    match u {
        Some(u) => u,
        None if i0 == 0.0 => e0.clamp(-clamp, clamp),
        None => -i0.signum() * clamp,
    }
}

/// The current (A) after a tick with plant input `u` that went from `i0` to `i1` with back-EMF
/// `e0` (V) at its start: with the bridge off, a current that reached or crossed zero stays at
/// zero (the diodes block), and none flows from zero unless the back-EMF exceeded the clamp.
pub fn after_tick(u: Option<f64>, bus: f64, i0: f64, e0: f64, i1: f64) -> f64 {
    if u.is_some() {
        return i1;
    }
    let clamp = bus.abs() + 2.0 * DIODE_DROP;
    let blocked = if i0 == 0.0 {
        // from zero, only the regenerating direction (opposing e) conducts
        e0.abs() <= clamp || i1.signum() == e0.signum()
    } else {
        i1.signum() != i0.signum()
    };
    if blocked { 0.0 } else { i1 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::LinearMotor;
    use firmware_core::motor::MotorParams;

    /// A SPEC motor spun to 12 rad/s at the joint (back-EMF 67.2 V) with every switch off on a
    /// 48 V bus: the diodes conduct, the current opposes the motion and regenerates into the
    /// bus, and the speed falls to where the back-EMF equals the clamp, `(48 + 1.4) / 5.6 =
    /// 8.821 rad/s`, where the current stops. From 8 rad/s (44.8 V) nothing flows at all.
    #[test]
    fn the_diodes_brake_only_above_the_bus() {
        let p = MotorParams::SPEC_DEFAULT;
        let h = 50e-6;
        let mut m = LinearMotor::new(&p, 2.0, h);
        m.set_state(0.0, 12.0, 0.0);
        let mut peak = 0.0f64;
        for _ in 0..40_000 {
            let (i0, e0) = (m.current(), m.back_emf());
            let u = armature_voltage(None, 48.0, i0, e0);
            m.step(u, 0.0);
            let i1 = after_tick(None, 48.0, i0, e0, m.current());
            m.set_current(i1);
            assert!(
                i1 * m.joint_speed() <= 0.0,
                "the current opposes the motion"
            );
            peak = peak.max(i1.abs());
        }
        let clamp_speed = (48.0 + 2.0 * DIODE_DROP) / 5.6;
        let w = m.joint_speed();
        assert!((w - clamp_speed).abs() < 0.005 * clamp_speed, "{w}");
        assert!(m.current().abs() < 0.2, "{}", m.current());
        // (67.2 - 49.4) V / 0.6 ohm = 29.7 A at most, less the inductive rise
        assert!(peak > 20.0 && peak < 29.7, "{peak}");

        let mut m = LinearMotor::new(&p, 2.0, h);
        m.set_state(0.0, 8.0, 0.0);
        for _ in 0..1000 {
            let (i0, e0) = (m.current(), m.back_emf());
            m.step(armature_voltage(None, 48.0, i0, e0), 0.0);
            let i1 = after_tick(None, 48.0, i0, e0, m.current());
            m.set_current(i1);
            assert_eq!(i1, 0.0);
        }
        assert!((m.joint_speed() - 8.0).abs() < 1e-9);
    }
}
