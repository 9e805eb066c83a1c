//! Telemetry: per-tick snapshots handed from the control interrupt to a lower-priority task.
//!
//! The store is a [`heapless::spsc::Queue`] (lock-free, fixed capacity `N - 1`, O(1) enqueue and
//! dequeue). Split it once; the control tick owns the [`Recorder`] and the logging task the
//! [`heapless::spsc::Consumer`]. When the consumer falls behind, new snapshots are dropped and
//! counted, never blocking the tick.
//!
//! ```
//! use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
//! use firmware_core::telemetry::{Recorder, TelemetryQueue};
//! let mut queue: TelemetryQueue<4> = TelemetryQueue::new(); // holds 3
//! let (producer, mut consumer) = queue.split();
//! let mut rec = Recorder::new(producer, 1);
//! let mut axis = Cascade::new(&CascadeConfig::spec_default()).unwrap();
//! axis.set_mode(Mode::Current).unwrap();
//! let m = Measurement { position: 0.0, velocity: Some(0.0), current: 0.0, bus_voltage: 48.0 };
//! for _ in 0..5 {
//!     let cmd = axis.tick(&m, &Setpoint { current: 1.0, ..Setpoint::default() });
//!     rec.record(&m, &cmd);
//! }
//! assert_eq!(rec.dropped(), 2);
//! assert_eq!(consumer.dequeue().unwrap().tick, 0);
//! assert_eq!(consumer.len(), 2);
//! ```

use crate::cascade::{Command, Measurement};
use heapless::spsc::{Producer, Queue};

/// One tick as recorded: the measurement that went in and the command that came out.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Snapshot {
    /// Tick number since the recorder started (wraps at `u32::MAX`).
    pub tick: u32,
    /// Measured joint angle, rad.
    pub position: f32,
    /// Measured armature current, A.
    pub current: f32,
    /// Measured bus voltage, V.
    pub bus_voltage: f32,
    /// The tick's command and internal references.
    pub command: Command,
}

/// A telemetry store holding `N - 1` snapshots.
pub type TelemetryQueue<const N: usize> = Queue<Snapshot, N>;

/// Producer side, owned by the control tick: records every `decimation`-th tick.
pub struct Recorder<'a> {
    producer: Producer<'a, Snapshot>,
    decimation: u32,
    countdown: u32,
    tick: u32,
    dropped: u32,
}

impl<'a> Recorder<'a> {
    /// Record every `decimation`-th tick (0 is taken as 1).
    pub const fn new(producer: Producer<'a, Snapshot>, decimation: u32) -> Self {
        Self {
            producer,
            decimation: if decimation == 0 { 1 } else { decimation },
            countdown: 0,
            tick: 0,
            dropped: 0,
        }
    }

    /// Offer one tick; returns `true` if a snapshot was stored. O(1), never blocks.
    pub fn record(&mut self, m: &Measurement, command: &Command) -> bool {
        let tick = self.tick;
        self.tick = self.tick.wrapping_add(1);
        if self.countdown > 0 {
            self.countdown -= 1;
            return false;
        }
        self.countdown = self.decimation - 1;
        let snap = Snapshot {
            tick,
            position: m.position,
            current: m.current,
            bus_voltage: m.bus_voltage,
            command: *command,
        };
        match self.producer.enqueue(snap) {
            Ok(()) => true,
            Err(_) => {
                self.dropped = self.dropped.saturating_add(1);
                false
            }
        }
    }

    /// Snapshots lost because the queue was full.
    pub const fn dropped(&self) -> u32 {
        self.dropped
    }
}
