//! The H-bridge state an axis commands each tick (SPEC section 6), and dynamic braking with
//! current chopping.
//!
//! | state | switches | armature voltage |
//! |---|---|---|
//! | [`Bridge::Switching`] | PWM at the commanded duty `d` | `d V_bus` |
//! | [`Bridge::Brake`] | both low sides on | `0`: `L di/dt = -R i - Ke N w` |
//! | [`Bridge::Off`] | all off | the body diodes: `-sgn(i) V_bus` while current flows, none once it is 0 |
//!
//! Braking settles at `i = -Ke N w / R`: a braking torque `N^2 Ke Kt w / R` (52 N m s/rad with
//! the SPEC motor), but a full short of the SPEC motor at 7.6 rad/s would draw 71 A. A
//! [`Chopper`] keeps the current within a limit by opening the bridge (the current then decays
//! into the bus at `V_bus / L`, 1.7 A per 50 µs tick at 48 V) whenever `|i|` exceeds the limit,
//! and braking again below it. It decides on the larger of the measured current and an
//! armature model driven by the encoder speed, so that a current sensor that reads low (an
//! offset, a dead channel) does not let the brake current run away. A sensor that reads high
//! would keep the bridge open (the joint would coast): after a tick off above the limit the
//! true current must fall (it freewheels into the bus), so a measurement that does not fall by
//! at least 1 % of the limit is not trusted again in this braking, and the model alone decides.

use crate::math::abs;

/// The bridge state of one axis. The code goes on the wire ([`Bridge::code`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum Bridge {
    /// Every switch off; the motor current freewheels through the body diodes into the bus.
    #[default]
    Off = 0,
    /// PWM at the command's duty.
    Switching = 1,
    /// Both low sides on: the armature shorted (dynamic braking).
    Brake = 2,
}

impl Bridge {
    /// A stable one-byte code: 0 off, 1 switching, 2 brake.
    ///
    /// ```
    /// use firmware_core::bridge::Bridge;
    /// assert_eq!(Bridge::from_code(Bridge::Brake.code()), Some(Bridge::Brake));
    /// assert_eq!(Bridge::from_code(3), None);
    /// ```
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The state with `code`, `None` for an unknown code.
    pub const fn from_code(code: u8) -> Option<Bridge> {
        match code {
            0 => Some(Bridge::Off),
            1 => Some(Bridge::Switching),
            2 => Some(Bridge::Brake),
            _ => None,
        }
    }

    /// A short stable name for logs and traces.
    pub const fn name(self) -> &'static str {
        match self {
            Bridge::Off => "off",
            Bridge::Switching => "switching",
            Bridge::Brake => "brake",
        }
    }
}

/// Dynamic braking with current chopping: per tick, brake while the current is within the
/// limit, open the bridge while it is above.
///
/// The armature model advances with the state applied over the last tick (explicit Euler,
/// `h` well below `L/R`):
///
/// ```text
/// brake:  i += h/L (-R i - Ke N w)
/// off:    i += h/L (-sgn(i) V_bus - R i - Ke N w), stopped at 0 (the diodes block)
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Chopper {
    /// `h / L`, A/(V s)·s.
    h_over_l: f32,
    /// R, ohm.
    resistance: f32,
    /// `Ke N`, V s/rad (joint side).
    back_emf: f32,
    /// Current limit, A.
    limit: f32,
    /// Modelled armature current, A.
    model: f32,
    /// The state applied over the last tick.
    last: Bridge,
    /// The last finite measured |current|, A.
    measured: f32,
    /// The measurement failed the off-tick check: the model alone decides.
    distrust: bool,
}

impl Chopper {
    /// A chopper for an armature `R` (ohm), `L` (H), `Ke N` (V s/rad), tick `h` (s) and current
    /// limit (A); all validated by the caller (the cascade's configuration).
    pub const fn new(resistance: f32, inductance: f32, back_emf: f32, h: f32, limit: f32) -> Self {
        Self {
            h_over_l: h / inductance,
            resistance,
            back_emf,
            limit,
            model: 0.0,
            last: Bridge::Off,
            measured: 0.0,
            distrust: false,
        }
    }

    /// Start braking from a measured current `i` (A; 0 is used when it is not finite).
    pub fn start(&mut self, i: f32) {
        self.model = if i.is_finite() { i } else { 0.0 };
        self.last = Bridge::Off;
        self.measured = 0.0;
        self.distrust = false;
    }

    /// The bridge state for the next tick from the measured current `i` (A, may be non-finite),
    /// the joint speed `w` (rad/s, may be non-finite) and the bus voltage (V). O(1).
    ///
    /// ```
    /// use firmware_core::bridge::{Bridge, Chopper};
    /// // SPEC motor: R 0.6 ohm, L 1.4 mH, Ke N 5.6 V s/rad, 50 µs, 20 A
    /// let mut c = Chopper::new(0.6, 1.4e-3, 5.6, 50e-6, 20.0);
    /// c.start(0.0);
    /// assert_eq!(c.next(5.0, 1.0, 48.0), Bridge::Brake);
    /// assert_eq!(c.next(-25.0, 7.6, 48.0), Bridge::Off); // above the limit: open
    /// ```
    pub fn next(&mut self, i: f32, w: f32, v_bus: f32) -> Bridge {
        let w = if w.is_finite() { w } else { 0.0 };
        let v_bus = if v_bus.is_finite() { abs(v_bus) } else { 0.0 };
        let e = self.back_emf * w;
        let i0 = self.model;
        let u = match self.last {
            Bridge::Brake | Bridge::Switching => 0.0,
            Bridge::Off if i0 == 0.0 => e,
            Bridge::Off => -i0.signum() * v_bus,
        };
        let mut i1 = i0 + self.h_over_l * (u - self.resistance * i0 - e);
        if self.last == Bridge::Off && (i0 == 0.0 || i1.signum() != i0.signum()) {
            i1 = 0.0;
        }
        self.model = if i1.is_finite() { i1 } else { 0.0 };
        let measured = if i.is_finite() { abs(i) } else { 0.0 };
        if self.last == Bridge::Off
            && self.measured > self.limit
            && measured > self.measured - 0.01 * self.limit
        {
            // open above the limit, yet the measured current did not fall
            self.distrust = true;
        }
        self.measured = measured;
        let measured = if self.distrust { 0.0 } else { measured };
        let seen = if measured > abs(self.model) {
            measured
        } else {
            abs(self.model)
        };
        self.last = if seen > self.limit {
            Bridge::Off
        } else {
            Bridge::Brake
        };
        self.last
    }

    /// The modelled armature current, A.
    pub const fn model_current(&self) -> f32 {
        self.model
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Braking from 7.6 rad/s against the exact armature (no mechanical change over the
    /// test's 20 ms): the unchopped short settles at `-Ke N w / R = -70.9 A`; chopped at 20 A,
    /// the true current never exceeds 20 A plus one tick's rise `(Ke N w) h / L = 1.52 A`.
    #[test]
    fn chopping_keeps_the_brake_current_within_one_tick_of_the_limit() {
        let (r, l, ke_n, h, w) = (0.6f64, 1.4e-3f64, 5.6f64, 50e-6f64, 7.6f64);
        let mut c = Chopper::new(r as f32, l as f32, ke_n as f32, h as f32, 20.0);
        c.start(0.0);
        let mut i = 0.0f64;
        let mut state = Bridge::Brake;
        let mut peak = 0.0f64;
        let mut brake_ticks = 0;
        for _ in 0..400 {
            // exact solution of L di/dt = u - R i - e over one tick
            let u = match state {
                Bridge::Off if i == 0.0 => ke_n * w,
                Bridge::Off => -i.signum() * 48.0,
                _ => 0.0,
            };
            let tau = l / r;
            let inf = (u - ke_n * w) / r;
            let next = inf + (i - inf) * (-h / tau).exp();
            i = if state == Bridge::Off && next.signum() != i.signum() {
                0.0
            } else {
                next
            };
            peak = peak.max(i.abs());
            state = c.next(i as f32, w as f32, 48.0);
            brake_ticks += usize::from(state == Bridge::Brake);
        }
        assert!(peak < 20.0 + 1.6, "peak {peak}");
        assert!(peak > 19.0, "peak {peak}");
        // at the limit (i = -20 A, e = 42.56 V) braking raises |i| at (e - R|i|)/L = 21.8 A/ms
        // and off lowers it at (V_bus + R|i| - e)/L = 12.5 A/ms: brakes 12.5/34.3 = 36 % of
        // the ticks (145 of 400); the current keeps braking the motor in both states
        assert!((130..=165).contains(&brake_ticks), "{brake_ticks}");
    }

    /// The exact armature over one tick under `state` from current `i` at joint speed `w`
    /// (SPEC motor, 48 V bus, the diodes blocking at zero when off).
    fn armature(state: Bridge, i: f64, w: f64) -> f64 {
        let (r, l, ke_n, h) = (0.6f64, 1.4e-3f64, 5.6f64, 50e-6f64);
        let u = match state {
            Bridge::Off if i == 0.0 => ke_n * w,
            Bridge::Off => -i.signum() * 48.0,
            _ => 0.0,
        };
        let inf = (u - ke_n * w) / r;
        let next = inf + (i - inf) * (-h * r / l).exp();
        if state == Bridge::Off && next.signum() != i.signum() {
            0.0
        } else {
            next
        }
    }

    /// A current sensor that reads 0 A (a dead channel) or 35 A high (an offset), braking from
    /// 7.6 rad/s: the true current, simulated exactly, stays within one tick's rise (1.52 A)
    /// of the 20 A limit plus the explicit-Euler model's lag (measured 21.86 A peak), and the bridge still brakes most of the time rather than staying
    /// open (which would let the joint coast).
    #[test]
    fn a_sensor_that_reads_wrong_does_not_let_the_brake_run_away_or_coast() {
        for offset in [None, Some(35.0)] {
            let mut c = Chopper::new(0.6, 1.4e-3, 5.6, 50e-6, 20.0);
            c.start(0.0);
            let (mut i, mut state, mut peak, mut brake_ticks) = (0.0f64, Bridge::Brake, 0.0f64, 0);
            for _ in 0..400 {
                i = armature(state, i, 7.6);
                peak = peak.max(i.abs());
                let read = offset.map_or(0.0, |o| (i + o) as f32);
                state = c.next(read, 7.6, 48.0);
                brake_ticks += usize::from(state == Bridge::Brake);
            }
            assert!(peak < 22.0 && peak > 19.0, "{offset:?}: {peak}");
            assert!(brake_ticks > 100, "{offset:?}: {brake_ticks}");
        }
    }

    /// Non-finite inputs never make the state or the model non-finite.
    #[test]
    fn non_finite_inputs_are_absorbed() {
        let mut c = Chopper::new(0.6, 1.4e-3, 5.6, 50e-6, 20.0);
        c.start(f32::NAN);
        for x in [f32::NAN, f32::INFINITY, -f32::INFINITY, 1e30] {
            let _ = c.next(x, x, x);
            assert!(c.model_current().is_finite());
        }
    }
}
