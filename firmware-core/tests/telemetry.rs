//! Telemetry ring: decimation, overrun accounting, and a consumer draining on another thread.

use firmware_core::cascade::{Cascade, CascadeConfig, Measurement, Mode, Setpoint};
use firmware_core::telemetry::{Recorder, TelemetryQueue};

const M: Measurement = Measurement {
    position: 0.1,
    velocity: Some(0.0),
    current: 0.5,
    bus_voltage: 48.0,
};

#[test]
fn decimation_keeps_every_nth_tick_and_counts_overruns() {
    let mut q: TelemetryQueue<8> = TelemetryQueue::new(); // capacity 7
    let (p, mut c) = q.split();
    let mut rec = Recorder::new(p, 5);
    let mut axis = Cascade::new(&CascadeConfig::spec_default()).unwrap();
    axis.set_mode(Mode::Current).unwrap();
    let sp = Setpoint {
        current: 1.0,
        ..Setpoint::default()
    };
    let stored = (0..50)
        .filter(|_| rec.record(&M, &axis.tick(&M, &sp)))
        .count();
    // 50 ticks / 5 = 10 offered, 7 fit
    assert_eq!((stored, rec.dropped()), (7, 3));
    let ticks: Vec<u32> = core::iter::from_fn(|| c.dequeue())
        .map(|s| s.tick)
        .collect();
    assert_eq!(ticks, [0, 5, 10, 15, 20, 25, 30]);
}

#[test]
fn a_lower_priority_consumer_drains_in_order() {
    use std::sync::atomic::{AtomicBool, Ordering};
    let mut q: TelemetryQueue<64> = TelemetryQueue::new();
    let (p, mut c) = q.split();
    let n = 20_000u32;
    let done = AtomicBool::new(false);
    let (got, dropped) = std::thread::scope(|s| {
        let producer = s.spawn(|| {
            let mut rec = Recorder::new(p, 1);
            let mut axis = Cascade::new(&CascadeConfig::spec_default()).unwrap();
            axis.set_mode(Mode::Current).unwrap();
            let sp = Setpoint {
                current: 1.0,
                ..Setpoint::default()
            };
            for _ in 0..n {
                rec.record(&M, &axis.tick(&M, &sp));
            }
            done.store(true, Ordering::Release);
            rec.dropped()
        });
        let mut last: Option<u32> = None;
        let mut got = 0u32;
        loop {
            let finished = done.load(Ordering::Acquire);
            match c.dequeue() {
                Some(snap) => {
                    assert!(last.is_none_or(|prev| snap.tick > prev), "out of order");
                    assert_eq!(snap.current, 0.5);
                    last = Some(snap.tick);
                    got += 1;
                }
                None if finished => break,
                None => std::thread::yield_now(),
            }
        }
        (got, producer.join().unwrap())
    });
    // every tick is either delivered, in order, or counted as dropped
    assert_eq!(got + dropped, n);
}
