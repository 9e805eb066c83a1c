//! The whole two-axis stack ([`ArmServo::tick`]) in motion, for counting every phase of the
//! loop schedule: the SPEC drive on the paper arm following the first seed's circle, with
//! LuGre compensation on the `stiff` friction of each joint, in either structure.
//!
//! Before each tick, [`StackBench::prepare`] advances a plain plant by one tick (not counted):
//! the arm with its rotors, `D(q) q̈ = N Kt i - C(q, q̇) q̇ - g(q)` (no friction), and each
//! armature, `L di/dt = u - R i - Ke N q̇`, both by one semi-implicit Euler step of the tick
//! with the drive's last voltages; then it sets the encoders (16-bit counters) and currents
//! from it. So the stack runs closed-loop as on a real arm (tracking, in motion, no fault) and
//! nothing but [`StackBench::tick`] is in the counted call. Both joints have anticogging
//! tables loaded, so every tick counts their lookups.

use firmware_core::arm::Arm;
use firmware_core::cogging::{CoggingTable, STACK_BINS};
use firmware_core::design::{ArmDesign, Compensation};
use firmware_core::filter::FilterConfig;
use firmware_core::friction::lugre::LugreParams;
use firmware_core::joint::Joint;
use firmware_core::motor::MotorParams;
use firmware_core::motor_id::commissioning::Commissioning;
use firmware_core::servo::{ArmServo, ServoInputs, Structure};
use firmware_core::trajectory::{CircleParams, ReferenceConfig, TickReference};
use nalgebra::Vector2;

/// Ticks run before the counted ones (0.5 s: on the reference's ramp-in, in motion), a whole
/// number of schedule periods, so that the first counted tick is phase 0 (the arm task's).
pub const WARM_UP_TICKS: u32 = 10_000;

/// The schedule's period, ticks: the design's `position_divider` (checked in
/// [`StackBench::new`]). The counter reads it from the harness.
pub const SCHEDULE_PERIOD: u32 = 20;

/// One stack, its plant and the inputs of its next tick.
pub struct StackBench {
    servo: ArmServo,
    arm: Arm<f32>,
    motors: [MotorParams; 2],
    /// Per joint, encoder counts per joint radian: `N counts / 2π`.
    counts_per_rad: [f32; 2],
    origin: [f32; 2],
    tick_period: f32,
    /// The plant: joint angles, rad, speeds, rad/s, currents, A.
    q: Vector2<f32>,
    qd: Vector2<f32>,
    /// Each armature voltage of the last tick, V.
    voltage: [f32; 2],
    inputs: ServoInputs,
    /// Ticks since the warm-up in which an axis was not operating (a fault latched, or not
    /// enabled).
    pub not_operating: u32,
    /// Accumulates every result so that no call is optimised away.
    pub sink: f32,
}

/// The design the stack is built from: [`ArmDesign::spec_default`] on the seed circle with
/// LuGre compensation on each joint's `stiff` friction, the encoders' zero at the circle's
/// start; `filtered`: also a notch (60 Hz), a low-pass (800 Hz) and a 10 Hz disturbance
/// observer on each joint (the filters on the velocity loop's output in the cascade, on the
/// current reference in computed torque), as [`StackBench::new`] counts it.
pub fn design(structure: Structure, filtered: bool) -> Result<ArmDesign, u32> {
    let mut d = ArmDesign::spec_default();
    d.structure = structure;
    d.reference = ReferenceConfig::Circle(CircleParams::SEED);
    let inertia = d.joint_inertia().map_err(|_| 20u32)?;
    // each structure with its filters and a 10 Hz disturbance observer on both joints (the
    // costliest configuration): the cascade's on the velocity loops' output, computed
    // torque's on the current reference
    let notch = Some(FilterConfig::Notch {
        frequency: 60.0,
        width: 35.0,
        depth: 20.0,
    });
    let low_pass = Some(FilterConfig::LowPass {
        frequency: 800.0,
        q: core::f32::consts::FRAC_1_SQRT_2,
    });
    for (j, i) in d.joints.iter_mut().zip(inertia) {
        j.friction = Some(LugreParams::stiff_joint(i));
        if !filtered {
            continue;
        }
        match structure {
            Structure::Cascade => j.filters = [notch, low_pass],
            _ => j.current_filters = [notch, low_pass],
        }
        j.disturbance_observer = Some(core::f32::consts::TAU * 10.0);
    }
    d.compensation = Compensation::Lugre {
        observer_gain: 10.0,
        adaptation: None,
    };
    let arm = d.arm_with_rotors().map_err(|_| 21u32)?;
    let start = TickReference::new(&d.reference, &arm, d.tick_period)
        .map_err(|_| 22u32)?
        .joint(0);
    d.origin = [start.q.x, start.q.y];
    Ok(d)
}

impl StackBench {
    /// Build the stack of `structure` with its filters and observers ([`design`]), its plant
    /// at the reference's start, and run it [`WARM_UP_TICKS`] ticks.
    pub fn new(structure: Structure) -> Result<Self, u32> {
        Self::of(&design(structure, true)?)
    }

    /// [`StackBench::new`] of the design `d`.
    pub fn of(d: &ArmDesign) -> Result<Self, u32> {
        if d.position_divider != SCHEDULE_PERIOD || !WARM_UP_TICKS.is_multiple_of(SCHEDULE_PERIOD) {
            return Err(24);
        }
        let mut servo = d.servo().map_err(|_| 23u32)?;
        // each tick looks up both joints' anticogging tables, as a drive with them does: a
        // small sawtooth (±25 mA, 12 periods a revolution) the loops take in their stride
        for (j, jd) in Joint::ALL.into_iter().zip(&d.joints) {
            let mut amps = [0.0f32; STACK_BINS];
            for (k, a) in amps.iter_mut().enumerate() {
                *a = 0.05 * ((k % 43) as f32 / 43.0 - 0.5);
            }
            let table = CoggingTable::new(amps, jd.encoder_counts).map_err(|_| 25u32)?;
            servo.set_anticogging(j, Some(table)).map_err(|_| 25u32)?;
        }
        let arm = d.arm_with_rotors().map_err(|_| 21u32)?;
        let counts_per_rad = d
            .joints
            .map(|j| j.motor.gear_ratio * j.encoder_counts as f32 / core::f32::consts::TAU);
        let mut b = Self {
            servo,
            arm,
            motors: d.joints.map(|j| j.motor),
            counts_per_rad,
            origin: d.origin,
            tick_period: d.tick_period,
            q: Vector2::new(d.origin[0], d.origin[1]),
            qd: Vector2::zeros(),
            voltage: [0.0; 2],
            inputs: ServoInputs {
                encoder: [0; 2],
                link_encoder: [0; 2],
                current: [0.0; 2],
                bus_voltage: 48.0,
            },
            not_operating: 0,
            sink: 0.0,
        };
        for _ in 0..WARM_UP_TICKS {
            b.prepare();
            b.tick();
        }
        b.not_operating = 0;
        Ok(b)
    }

    /// Advance the plant one tick with the last voltages; the next tick's inputs from it.
    #[inline(always)]
    pub fn prepare(&mut self) {
        let h = self.tick_period;
        let [m0, m1] = &self.motors;
        let i = self.inputs.current;
        let tau = Vector2::new(m0.torque_for_current(i[0]), m1.torque_for_current(i[1]));
        let rhs = tau - self.arm.coriolis(&self.q, &self.qd) * self.qd - self.arm.gravity(&self.q);
        let qdd = self
            .arm
            .inertia(&self.q)
            .try_inverse()
            .map_or(Vector2::zeros(), |d| d * rhs);
        self.qd += qdd * h;
        self.q += self.qd * h;
        let qd = [self.qd.x, self.qd.y];
        for (((i, u), m), w) in self
            .inputs
            .current
            .iter_mut()
            .zip(self.voltage)
            .zip(&self.motors)
            .zip(qd)
        {
            *i += h / m.inductance * (u - m.resistance * *i - m.back_emf(w));
        }
        for ((e, (q, o)), k) in self
            .inputs
            .encoder
            .iter_mut()
            .zip([self.q.x, self.q.y].into_iter().zip(self.origin))
            .zip(self.counts_per_rad)
        {
            // truncation toward zero: a fraction of a count, immaterial here
            *e = (((q - o) * k) as i32 as u32) & 0xFFFF;
        }
    }

    /// One tick of the stack.
    #[inline(always)]
    pub fn tick(&mut self) {
        let out = self.servo.tick(&self.inputs);
        self.voltage = out.commands.map(|c| c.duty * self.inputs.bus_voltage);
        if out
            .states
            .iter()
            .any(|s| *s != firmware_core::drive_state::DriveState::OperationEnabled)
            || out.commands.iter().any(|c| c.fault.is_some())
        {
            self.not_operating += 1;
        }
        self.sink += out.commands[0].duty + out.commands[1].duty;
    }
}

/// The cascade stack of [`StackBench::new`] with a motor identification running on it (apart
/// from [`StackBench`], so that the other stacks' layout and counts do not depend on it).
pub struct MotorIdStackBench {
    stack: StackBench,
    commissioning: Commissioning,
}

impl MotorIdStackBench {
    /// The stack after its warm-up, an identification of `joint` started where the warm-up
    /// left the arm (in motion on the circle; the plant's angles as the pose): its ticks are
    /// the Settle state's position hold first (the joint braked to a hold, the other held
    /// too).
    pub fn new(joint: Joint) -> Result<Self, u32> {
        let d = design(Structure::Cascade, false)?;
        let stack = StackBench::of(&d)?;
        let pose = [stack.q.x, stack.q.y];
        let commissioning = Commissioning::start(&d, joint, None, pose).map_err(|_| 26u32)?;
        Ok(Self {
            stack,
            commissioning,
        })
    }

    /// [`StackBench::prepare`].
    #[inline(always)]
    pub fn prepare(&mut self) {
        self.stack.prepare();
    }

    /// One tick of the stack with the identification's setpoints ([`Commissioning::tick`]:
    /// the stack's `tick_with`, the links' gravity at the measured pose and the state
    /// machine's step), accounted as [`StackBench::tick`] does.
    #[inline(always)]
    pub fn tick(&mut self) {
        let b = &mut self.stack;
        let out = self.commissioning.tick(&mut b.servo, &b.inputs);
        b.voltage = out.commands.map(|c| c.duty * b.inputs.bus_voltage);
        if out
            .states
            .iter()
            .any(|s| *s != firmware_core::drive_state::DriveState::OperationEnabled)
            || out.commands.iter().any(|c| c.fault.is_some())
        {
            b.not_operating += 1;
        }
        b.sink += out.commands[0].duty + out.commands[1].duty;
    }

    /// Ticks since the warm-up in which an axis was not operating.
    pub const fn not_operating(&self) -> u32 {
        self.stack.not_operating
    }

    /// The identification's phase.
    pub const fn phase(&self) -> firmware_core::motor_id::Phase {
        self.commissioning.phase()
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    /// Both stacks are enabled, fault-free and in motion after the warm-up, and stay so.
    #[test]
    fn the_stacks_run_in_motion_without_a_fault() {
        for s in [Structure::Cascade, Structure::ComputedTorque] {
            let mut b = StackBench::new(s).unwrap_or_else(|n| panic!("{s:?}: step {n}"));
            for _ in 0..2000 {
                b.prepare();
                b.tick();
            }
            assert_eq!(b.not_operating, 0, "{s:?}");
            assert!(b.qd.norm() > 0.05, "{s:?}: {:?}", b.qd);
        }
    }

    /// The identification started in motion holds the arm fault-free: after 0.1 s (half its
    /// Settle state) the joints are braked to under 0.05 rad/s, and the axes stay enabled.
    #[test]
    fn the_identification_stack_holds_without_a_fault() {
        let mut b = MotorIdStackBench::new(Joint::Shoulder).unwrap();
        assert!(b.stack.qd.norm() > 0.05);
        for _ in 0..2000 {
            b.prepare();
            b.tick();
        }
        assert_eq!(b.not_operating(), 0);
        assert_eq!(b.phase(), firmware_core::motor_id::Phase::Settle);
        assert!(b.stack.qd.norm() < 0.05, "{:?}", b.stack.qd);
    }
}
