//! Online trajectory generation for the two joints: a target that may change at any tick,
//! followed with the time-optimal jerk-limited profile ([`scurve`](super::scurve)) from the
//! state the motion is in when it changes.
//!
//! Synchronised, both joints arrive together: each joint's time-optimal duration `T_j` is
//! planned, and both take `T = max T_j` ([`Profile::stretched`]: the faster joint
//! with a lower peak velocity and a longer cruise).
//!
//! ```
//! use firmware_core::trajectory::online::Online;
//! use firmware_core::trajectory::scurve::Limits;
//! let l = Limits::new(1.0f32, 4.0, 40.0).unwrap();
//! let mut g = Online::new([l, l], [0.0, 0.0], true, 1e-3).unwrap();
//! g.retarget([1.0, 0.25]).unwrap();
//! let mut ticks = 0;
//! while !g.done() && ticks < 10_000 {
//!     g.advance();
//!     ticks += 1;
//! }
//! // rest to rest over 1 rad at V 1, A 4, J 40: 2 (V/A + A/J) + (1 - V (V/A + A/J)) / V
//! // = 1.35 s, the tick at or after it
//! assert_eq!(ticks, 1350);
//! assert_eq!(g.reference().q.y, 0.25);
//! ```

use nalgebra::Vector2;

use super::scurve::{Limits, MotionState, PlanError, Profile};
use crate::arm::computed_torque::JointReference;
use crate::arm::{ArmScalar, lit, positive};
use crate::error::{ConfigError, ErrorKind};

/// Both joints' profiles from their states to rest at `targets`: each time-optimal, or, with
/// `synchronised`, both as long as the slower one.
pub fn plan_joints<T: ArmScalar>(
    starts: &[MotionState<T>; 2],
    targets: [T; 2],
    limits: &[Limits<T>; 2],
    synchronised: bool,
) -> Result<[Profile<T>; 2], PlanError> {
    let fastest = [
        Profile::plan(&starts[0], targets[0], &limits[0])?,
        Profile::plan(&starts[1], targets[1], &limits[1])?,
    ];
    if !synchronised {
        return Ok(fastest);
    }
    let t = fastest[0].duration().max(fastest[1].duration());
    Ok([
        fastest[0].stretched(&limits[0], t),
        fastest[1].stretched(&limits[1], t),
    ])
}

/// The joint reference of two axis states.
pub(crate) fn joint_reference<T: ArmScalar>(s: &[MotionState<T>; 2]) -> JointReference<T> {
    JointReference {
        q: Vector2::new(s[0].position, s[1].position),
        qd: Vector2::new(s[0].velocity, s[1].velocity),
        qdd: Vector2::new(s[0].acceleration, s[1].acceleration),
    }
}

/// The generator: both joints' limits, the profiles they follow and the ticks into them.
///
/// Time is counted in ticks of the period `h` and taken as `t = k h` (as
/// [`TickReference`](super::TickReference) does), not summed: a sum of `h` in f32 drifts by
/// its rounding every tick (at 50 µs, 0.14 % to 6.8 % of the elapsed time after minutes).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Online<T> {
    limits: [Limits<T>; 2],
    synchronised: bool,
    profiles: [Profile<T>; 2],
    /// Tick period h, s.
    period: T,
    /// Ticks into the profiles; it stops growing at the end.
    ticks: u64,
}

impl<T: ArmScalar> Online<T> {
    /// At rest at `position` (rad), advanced by `period` s a tick. Errors: the limits'
    /// ([`Limits::new`], within `shoulder` or `elbow`), `NonFinite("position")`, `period`
    /// not finite and `> 0`.
    pub fn new(
        limits: [Limits<T>; 2],
        position: [T; 2],
        synchronised: bool,
        period: T,
    ) -> Result<Self, ConfigError> {
        let limits = [
            limits[0].validated().map_err(|e| e.within("shoulder"))?,
            limits[1].validated().map_err(|e| e.within("elbow"))?,
        ];
        if !(position[0].is_finite() && position[1].is_finite()) {
            return Err(ConfigError::new(ErrorKind::NonFinite, "position"));
        }
        Ok(Self {
            limits,
            synchronised,
            profiles: position.map(Profile::hold),
            period: positive(period, "period")?,
            ticks: 0,
        })
    }

    /// Time into the present move, s: `k h`.
    pub fn elapsed(&self) -> T {
        // the count is exact; as a time it is rounded to T: in f32 to 2^-23 of itself (at
        // 50 µs, 3e-5 s after 300 s), not drifting with k
        lit::<T>(self.ticks as f64) * self.period
    }

    /// Both joints' state now.
    pub fn state(&self) -> [MotionState<T>; 2] {
        let t = self.elapsed();
        self.profiles.map(|p| p.sample(t))
    }

    /// The reference now (position, velocity, acceleration).
    pub fn reference(&self) -> JointReference<T> {
        joint_reference(&self.state())
    }

    /// A new target (rad), followed at once from the present state. A refused target (not
    /// finite) leaves the motion as it was.
    pub fn retarget(&mut self, target: [T; 2]) -> Result<(), PlanError> {
        let now = self.state();
        self.profiles = plan_joints(&now, target, &self.limits, self.synchronised)?;
        self.ticks = 0;
        Ok(())
    }

    /// Advance by one tick and return the reference there.
    pub fn advance(&mut self) -> JointReference<T> {
        if !self.done() {
            self.ticks = self.ticks.saturating_add(1);
        }
        self.reference()
    }

    /// The present move's duration, s (the longer joint's).
    pub fn duration(&self) -> T {
        self.profiles[0].duration().max(self.profiles[1].duration())
    }

    /// Both joints at rest at their targets (the first tick at or after the duration).
    pub fn done(&self) -> bool {
        self.elapsed() >= self.duration()
    }

    /// The profiles being followed.
    pub fn profiles(&self) -> &[Profile<T>; 2] {
        &self.profiles
    }
}
