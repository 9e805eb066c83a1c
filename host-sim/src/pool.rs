//! The worker pool that runs independent simulations side by side: a sweep's cases, the
//! central differences of a tuning gradient, the experiments of an identification.
//!
//! A [`Pool`] is a rayon thread pool of a fixed size (`--jobs`). [`Pool::map`] returns the
//! results in the order of the inputs whatever the number of threads, and each task is a pure
//! function of its input (every simulation carries its own seed), so a result does not depend
//! on `--jobs`: bit for bit.
//!
//! [`Pool::map`] also measures how parallel it ran ([`Speedup`]): the process's CPU time over
//! the wall time, the cores it kept busy (from `/proc/self/stat` on Linux; elsewhere the sum of
//! the tasks' own durations over the wall time, which overstates it when the machine is
//! shared). It is not a speedup over one thread: tasks that slow each other down keep the
//! cores busy for longer. The speedup is the wall time of `--jobs 1` over that of `--jobs N`.
//!
//! ```
//! use host_sim::pool::Pool;
//! let pool = Pool::new(Some(2)).unwrap();
//! let (squares, speedup) = pool.map(&[1u64, 2, 3, 4], |i, x| (i, x * x));
//! assert_eq!(squares, [(0, 1), (1, 4), (2, 9), (3, 16)]);
//! assert_eq!(speedup.tasks, 4);
//! assert!(speedup.cores_busy() <= 2.0 + 0.5, "{speedup:?}");
//! ```

use rayon::prelude::*;
use std::time::Instant;

/// A fixed number of worker threads.
pub struct Pool {
    inner: rayon::ThreadPool,
    jobs: usize,
}

/// How parallel a [`Pool::map`] ran (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Speedup {
    /// Worker threads.
    pub jobs: usize,
    /// Tasks run.
    pub tasks: usize,
    /// Wall time of the whole map, s.
    pub wall_seconds: f64,
    /// Sum of each task's own wall duration, s.
    pub busy_seconds: f64,
    /// The process's CPU time (user and system, every thread) over the map, s, where the
    /// system tells it.
    pub cpu_seconds: Option<f64>,
}

/// The process's CPU time so far, s: `utime + stime` of `/proc/self/stat` (clock ticks of
/// 1/100 s, Linux's USER_HZ); `None` where there is no such file.
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // the fields after the command name, which is in parentheses and may hold anything
    let rest = &stat[stat.rfind(')')? + 1..];
    let mut f = rest.split_whitespace().skip(11);
    let utime: u64 = f.next()?.parse().ok()?;
    let stime: u64 = f.next()?.parse().ok()?;
    Some((utime + stime) as f64 / 100.0)
}

impl Speedup {
    /// No task run yet on `jobs` threads: the start of a sum of several maps' speedups.
    pub const fn none(jobs: usize) -> Self {
        Self {
            jobs,
            tasks: 0,
            wall_seconds: 0.0,
            busy_seconds: 0.0,
            cpu_seconds: Some(0.0),
        }
    }

    /// The cores kept busy: CPU time over wall time (the tasks' summed durations over it where
    /// the CPU time is not known); 0 for an empty map.
    pub fn cores_busy(&self) -> f64 {
        if self.wall_seconds > 0.0 {
            self.cpu_seconds.unwrap_or(self.busy_seconds) / self.wall_seconds
        } else {
            0.0
        }
    }

    /// `"N simulations on J threads in W s, C s of CPU (B cores busy)"`.
    pub fn describe(&self, what: &str) -> String {
        let cpu = self
            .cpu_seconds
            .map_or(String::new(), |c| format!(", {c:.2} s of CPU"));
        format!(
            "{} {what} on {} thread{} in {:.2} s{cpu} ({:.2} cores busy)",
            self.tasks,
            self.jobs,
            if self.jobs == 1 { "" } else { "s" },
            self.wall_seconds,
            self.cores_busy()
        )
    }

    /// As JSON: jobs, tasks, wall, busy and CPU seconds, the cores busy.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "jobs": self.jobs,
            "tasks": self.tasks,
            "wall_seconds": self.wall_seconds,
            "busy_seconds": self.busy_seconds,
            "cpu_seconds": self.cpu_seconds,
            "cores_busy": self.cores_busy(),
        })
    }
}

/// Several maps run one after another as one: their tasks, wall and busy times summed (the
/// larger thread count kept).
impl std::ops::Add for Speedup {
    type Output = Self;

    fn add(self, other: Self) -> Self {
        Self {
            jobs: self.jobs.max(other.jobs),
            tasks: self.tasks + other.tasks,
            wall_seconds: self.wall_seconds + other.wall_seconds,
            busy_seconds: self.busy_seconds + other.busy_seconds,
            cpu_seconds: self.cpu_seconds.zip(other.cpu_seconds).map(|(a, b)| a + b),
        }
    }
}

impl std::ops::AddAssign for Speedup {
    fn add_assign(&mut self, other: Self) {
        *self = *self + other;
    }
}

impl Pool {
    /// A pool of `jobs` threads; `None` for one per available core. Refuses 0 (`--jobs 0`).
    pub fn new(jobs: Option<usize>) -> Result<Self, String> {
        let jobs = match jobs {
            Some(0) => return Err("--jobs 0: must be at least 1".to_string()),
            Some(n) => n,
            None => std::thread::available_parallelism().map_or(1, usize::from),
        };
        let inner = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .thread_name(|i| format!("servo-sim-{i}"))
            .build()
            .map_err(|e| format!("--jobs {jobs}: cannot start the threads: {e}"))?;
        Ok(Self { inner, jobs })
    }

    /// Worker threads.
    pub const fn jobs(&self) -> usize {
        self.jobs
    }

    /// `f(index, item)` for every item on the pool's threads; the results in the items' order
    /// and the [`Speedup`] measured.
    pub fn map<T, R, F>(&self, items: &[T], f: F) -> (Vec<R>, Speedup)
    where
        T: Sync,
        R: Send,
        F: Fn(usize, &T) -> R + Sync,
    {
        let t0 = Instant::now();
        let cpu0 = process_cpu_seconds();
        let timed: Vec<(R, f64)> = self.inner.install(|| {
            // one item a job: the tasks are whole simulations of unequal lengths, so an idle
            // thread takes the next one rather than waiting on a chunk another thread holds
            items
                .par_iter()
                .with_max_len(1)
                .enumerate()
                .map(|(i, x)| {
                    let t = Instant::now();
                    let r = f(i, x);
                    (r, t.elapsed().as_secs_f64())
                })
                .collect()
        });
        let wall_seconds = t0.elapsed().as_secs_f64();
        let cpu_seconds = process_cpu_seconds()
            .zip(cpu0)
            .map(|(b, a)| (b - a).max(0.0));
        let busy_seconds = timed.iter().fold(0.0, |acc, (_, s)| acc + s);
        let speedup = Speedup {
            jobs: self.jobs,
            tasks: items.len(),
            wall_seconds,
            busy_seconds,
            cpu_seconds,
        };
        (timed.into_iter().map(|(r, _)| r).collect(), speedup)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The order of the results is the order of the items, on one thread or four.
    #[test]
    fn results_keep_the_items_order_whatever_the_threads() {
        let items: Vec<u64> = (0..200).collect();
        let work = |i: usize, x: &u64| (i as u64) * 1000 + x.wrapping_mul(2654435761) % 997;
        let (one, s1) = Pool::new(Some(1)).unwrap().map(&items, work);
        let (four, s4) = Pool::new(Some(4)).unwrap().map(&items, work);
        assert_eq!(one, four);
        assert_eq!(one[7], 7000 + (7u64 * 2654435761) % 997);
        assert_eq!((s1.jobs, s4.jobs, s4.tasks), (1, 4, 200));
    }

    /// Two maps in turn add up as one: tasks, wall and busy times summed, the factor theirs.
    #[test]
    fn speedups_of_maps_in_turn_add_up() {
        let pool = Pool::new(Some(2)).unwrap();
        let mut sum = Speedup::none(pool.jobs());
        assert_eq!((sum.tasks, sum.cores_busy()), (0, 0.0));
        let (_, a) = pool.map(&[1u64, 2, 3], |_, x| x + 1);
        let (_, b) = pool.map(&[4u64; 5], |_, x| x * 2);
        sum += a;
        sum += b;
        assert_eq!((sum.jobs, sum.tasks), (2, 8));
        assert_eq!(sum.wall_seconds, a.wall_seconds + b.wall_seconds);
        assert_eq!(sum.busy_seconds, a.busy_seconds + b.busy_seconds);
    }

    /// The process's CPU time is read where Linux keeps it and counts a busy thread: 0.3 s
    /// of spinning adds at least 0.05 s (the clock ticks are 0.01 s; a machine that gave this
    /// thread less than a sixth of a core would fail it).
    #[cfg(target_os = "linux")]
    #[test]
    fn the_cpu_time_counts_a_spinning_thread() {
        let before = process_cpu_seconds().unwrap();
        let t = Instant::now();
        let mut x = 1u64;
        while t.elapsed().as_secs_f64() < 0.3 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let after = process_cpu_seconds().unwrap();
        assert!(after - before >= 0.05, "{before} -> {after}");
    }

    #[test]
    fn zero_jobs_is_refused() {
        assert_eq!(
            Pool::new(Some(0)).err().as_deref(),
            Some("--jobs 0: must be at least 1")
        );
    }
}
