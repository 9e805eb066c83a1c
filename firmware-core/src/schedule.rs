//! The loop schedule: in which tick of its period each outer loop runs.
//!
//! Every tick runs each axis' current loop. An axis' velocity loop runs every `nv` ticks and
//! its position loop every `np` (the dividers); the stack's arm task runs every `np` too. Tick
//! `n` of the stack (0 for its first) runs
//!
//! ```text
//! the arm task                 when n ≡ 0   (mod np)
//! axis j's velocity loop       when n ≡ v_j (mod nv)
//! axis j's position loop       when n ≡ p_j (mod np)
//! ```
//!
//! with the phases `(v_j, p_j)` of [`LoopPhases`]. [`staggered`] chooses them so that no tick
//! runs two of these tasks whenever the dividers leave room (`nv >= 4` and `np` a multiple of
//! `nv` of at least `2 nv`, as the SPEC's 4 and 20): the worst tick is then both current loops
//! plus one outer task, not every loop at once. Each position
//! loop runs in the tick before its axis' velocity loop, so its new velocity reference is used
//! one tick later (at 20 kHz, 50 µs against the position loop's 1 ms period).
//!
//! ```
//! use firmware_core::schedule::{LoopPhases, staggered};
//! // the SPEC dividers 4 and 20: arm task at 0, axis 0 velocity at 1, 5, 9, ..., position at 4;
//! // axis 1 velocity at 3, 7, 11, ..., position at 2
//! assert_eq!(
//!     staggered(4, 20),
//!     [LoopPhases { velocity: 1, position: 4 }, LoopPhases { velocity: 3, position: 2 }]
//! );
//! ```

/// The ticks within their periods at which one axis' outer loops run (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LoopPhases {
    /// The velocity loop runs in ticks `n ≡ velocity (mod velocity_divider)`;
    /// `< velocity_divider`.
    pub velocity: u32,
    /// The position loop runs in ticks `n ≡ position (mod position_divider)`;
    /// `< position_divider`.
    pub position: u32,
}

impl LoopPhases {
    /// Every outer loop in the first tick of its period (no stagger).
    pub const ALIGNED: Self = Self {
        velocity: 0,
        position: 0,
    };
}

/// Ticks until a periodic task is next due: it is due in the tick the count is 0, then
/// `period - 1` ticks later, and so on. Starting at a phase `p` makes it due in ticks
/// `n ≡ p (mod period)`.
///
/// ```
/// use firmware_core::schedule::Countdown;
/// let mut c = Countdown::at(2);
/// let due: Vec<bool> = (0..8).map(|_| c.tick(4)).collect();
/// assert_eq!(due, [false, false, true, false, false, false, true, false]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Countdown(u32);

impl Countdown {
    /// Due first in tick `phase` (0: this tick).
    pub const fn at(phase: u32) -> Self {
        Self(phase)
    }

    /// Whether the task is due in this tick, then on to the next (`period` ticks apart; 0 is
    /// taken as 1).
    #[inline]
    pub fn tick(&mut self, period: u32) -> bool {
        let due = self.0 == 0;
        self.0 = if due { period } else { self.0 }.saturating_sub(1);
        due
    }
}

/// The staggered phases of both axes for dividers `nv` (velocity) and `np` (position and arm
/// task), both `>= 1` (0 is taken as 1):
///
/// - velocity: `v_0 = 1 mod nv`, `v_1 = (1 + nv/2) mod nv` (half a period apart);
/// - position: `p_j` the first tick `n` in `1..np` that is no velocity tick and no arm-task tick
///   and is followed by axis j's velocity tick, `p_1` searched first (its velocity tick comes
///   first in the period), `p_0` distinct from it; where none is (small dividers), the first
///   tick after the arm task's that the other axis does not take, or 0.
///
/// O(nv), at construction only.
pub const fn staggered(nv: u32, np: u32) -> [LoopPhases; 2] {
    let nv = if nv == 0 { 1 } else { nv };
    let np = if np == 0 { 1 } else { np };
    let v0 = 1 % nv;
    let v1 = (1 + nv / 2) % nv;
    let p1 = position_before(v1, v0, v1, nv, np, u32::MAX);
    let p0 = position_before(v0, v0, v1, nv, np, p1);
    [
        LoopPhases {
            velocity: v0,
            position: p0,
        },
        LoopPhases {
            velocity: v1,
            position: p1,
        },
    ]
}

/// Most ticks [`position_before`] searches.
const SEARCH_LIMIT: u32 = 1 << 16;

/// The first tick `n` in `1..np`, `n != taken`, with `(n + 1) mod nv == next` and `n mod nv`
/// neither `v0` nor `v1` (searched within `min(2 nv + 1, 65 535)` ticks); else the first `n` in `1..np`
/// other than `taken` (within 3 ticks); else 0.
const fn position_before(next: u32, v0: u32, v1: u32, nv: u32, np: u32, taken: u32) -> u32 {
    // saturating, and bounded: a divider near u32::MAX must neither overflow nor make a
    // search of billions of ticks (any u32 is an input here)
    let span = nv.saturating_mul(2).saturating_add(2);
    let span = if span < SEARCH_LIMIT {
        span
    } else {
        SEARCH_LIMIT
    };
    let limit = if np < span { np } else { span };
    let mut n = 1;
    while n < limit {
        let r = n % nv;
        if n != taken && (n + 1) % nv == next && r != v0 && r != v1 {
            return n;
        }
        n += 1;
    }
    let mut n = 1;
    while n < np && n < 4 {
        if n != taken {
            return n;
        }
        n += 1;
    }
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Which tasks tick `n` runs for the phases (arm task, then per axis velocity, position).
    fn tasks(n: u32, nv: u32, np: u32, p: &[LoopPhases; 2]) -> u32 {
        let mut k = u32::from(n.is_multiple_of(np));
        for a in p {
            k += u32::from(n % nv == a.velocity) + u32::from(n % np == a.position);
        }
        k
    }

    /// Wherever the dividers leave room, no tick runs two outer tasks, and each position loop
    /// is followed at once by its axis' velocity loop.
    #[test]
    fn at_most_one_outer_task_a_tick() {
        for nv in 4..=16 {
            for np in [2 * nv, 3 * nv, 5 * nv, 25 * nv] {
                let p = staggered(nv, np);
                for a in &p {
                    assert!(a.velocity < nv && a.position < np, "{nv} {np} {p:?}");
                }
                // over a whole period (np is a multiple of nv)
                for n in 0..np {
                    assert!(tasks(n, nv, np, &p) <= 1, "nv {nv} np {np} tick {n}: {p:?}");
                }
                for a in &p {
                    assert_ne!(a.position, 0, "nv {nv} np {np}: {p:?}");
                    assert_eq!((a.position + 1) % nv, a.velocity, "nv {nv} np {np}: {p:?}");
                }
            }
        }
    }

    /// Dividers without room still give valid phases (some tasks share a tick).
    #[test]
    fn small_dividers_give_valid_phases() {
        let huge = u32::MAX;
        for (nv, np) in [
            (1, 1),
            (1, 20),
            (2, 20),
            (3, 3),
            (4, 4),
            (0, 0),
            (20, 4),
            (huge, 20),
            (huge, huge),
            (4, huge),
        ] {
            for a in staggered(nv, np) {
                assert!(
                    a.velocity < nv.max(1) && a.position < np.max(1),
                    "{nv} {np}"
                );
            }
        }
        // two velocity loops every tick: they must share, the positions still apart
        let p = staggered(1, 20);
        assert_eq!(p.map(|a| a.velocity), [0, 0]);
        assert_ne!(p[0].position, p[1].position);
    }
}
