//! Frequency response of a joint's velocity loop from a chirp, through the drive's own
//! measurements.
//!
//! Both drives hold the scenario's starting pose in position mode (firmware-core's cascades on
//! the plant, the gravity torque as feedforward, each tick's duty applied over the next tick
//! as the runner does), the plant without friction (the linear part
//! a drive identifies at speed). A logarithmic chirp `d(t) = A sin φ(t)`,
//! `φ = 2π f0 T / ln(f1/f0) (e^{t ln(f1/f0)/T} - 1)`, is added to one joint's current
//! reference after its velocity loop and its filters (the cascade's current feedforward
//! input, which enters before any current-reference filters `F_c`), and every tick records
//! `d`, the signal `u = c + d` where it enters (`c` the loop's own output,
//! [`Cascade::loop_current`]; the current loop then receives `F_c(u)`) and the speed `w` the
//! drive uses (its PLL estimate from the quantised encoder; a
//! joint whose position loop closes on a link-side encoder is given the link angle and the
//! motor encoder's speed, the drive's dual loop). With
//! the spectra `X(f) = Σ x_n e^{-j 2π f n h}` over the record, each response is the H1
//! estimate over the `2 M + 1` frequencies `f (1 + m/(50 M))`, `m = -M..M`:
//!
//! ```text
//! H_yx(f) = Σ Y X* / Σ |X|²
//! open loop   L(f) = -C/U   (c = -L u at the injection point: |L| = 1 at the crossover)
//! plant       G(f) =  W/U   (injected current to measured speed, rad/s per A: F_c included)
//! ```
//!
//! Nothing here is part of the firmware: it is the bench a drive's commissioning tool runs.

use std::f64::consts::{PI, TAU};

use firmware_core::bridge::Bridge;
use firmware_core::cascade::{Cascade, Measurement, Mode, Setpoint};
use firmware_core::estimate::{Encoder, LinkEncoder};
use firmware_core::joint::Joint;
use nalgebra::Vector2;

use crate::plant::arm_plant::ArmPlant;
use crate::runner::setup::Setup;
use crate::scenario::{FrictionSet, Scenario};
use crate::sensors::Sensors;

/// The chirp and the analysis grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chirp {
    /// The joint excited.
    pub joint: Joint,
    /// Start and end frequency of the sweep, Hz.
    pub from: f64,
    /// End frequency, Hz.
    pub to: f64,
    /// Sweep time `T`, s.
    pub duration: f64,
    /// Amplitude `A`, A.
    pub amplitude: f64,
    /// Hold before the sweep (the loops settle on the pose), s.
    pub settle: f64,
    /// Analysis frequencies, log-spaced over `[1.2 from, to / 1.2]`.
    pub points: usize,
}

impl Chirp {
    /// The elbow, 5 Hz to 1 kHz in 8 s at 2 A after 0.5 s, 120 points.
    pub const fn elbow() -> Self {
        Self {
            joint: Joint::Elbow,
            from: 5.0,
            to: 1000.0,
            duration: 8.0,
            amplitude: 2.0,
            settle: 0.5,
            points: 120,
        }
    }

    /// The analysis frequencies, Hz: `points` (at least 2) log-spaced over
    /// `[1.2 from, to / 1.2]`.
    pub fn frequencies(&self) -> Vec<f64> {
        let (lo, hi) = ((1.2 * self.from).ln(), (self.to / 1.2).ln());
        let np = self.points.max(2);
        (0..np)
            .map(|p| (lo + (hi - lo) * p as f64 / (np - 1) as f64).exp())
            .collect()
    }

    /// The ratio of neighbouring analysis frequencies, `(to / (1.44 from))^(1/(points - 1))`:
    /// a peak read off the grid is within `sqrt` of it (half a step in `log f`) of the
    /// response's own peak (4.2 % a step for [`Chirp::elbow`]).
    pub fn grid_step(&self) -> f64 {
        (self.to / (1.44 * self.from)).powf(1.0 / (self.points.max(2) - 1) as f64)
    }

    /// `d(t)`, A.
    pub fn signal(&self, t: f64) -> f64 {
        if !(0.0..=self.duration).contains(&t) {
            return 0.0;
        }
        let r = (self.to / self.from).ln();
        let phase = TAU * self.from * self.duration / r * ((t * r / self.duration).exp() - 1.0);
        self.amplitude * phase.sin()
    }
}

/// A measured response: per analysis frequency, `L` and `G` as `(re, im)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// Frequencies, Hz.
    pub frequency: Vec<f64>,
    /// Open loop at the injection point, `L = -C/U`.
    pub open_loop: Vec<(f64, f64)>,
    /// Plant as the drive sees it, `G = W/U`, rad/s per A.
    pub plant: Vec<(f64, f64)>,
}

/// `20 log10 |z|`.
pub fn db(z: (f64, f64)) -> f64 {
    10.0 * (z.0 * z.0 + z.1 * z.1).log10()
}

impl Response {
    /// The last frequency in `(lo, hi)` (Hz) where `|L|` falls through 1 (0 dB), interpolated
    /// in `log f`, Hz: the velocity loop's crossover, its bandwidth, when `(lo, hi)` ends below
    /// a resonance.
    pub fn crossover(&self, lo: f64, hi: f64) -> Option<f64> {
        let m: Vec<f64> = self.open_loop.iter().map(|&z| db(z)).collect();
        let f = &self.frequency;
        (1..m.len())
            .rev()
            .find(|&k| f[k - 1] > lo && f[k] < hi && m[k - 1] >= 0.0 && m[k] < 0.0)
            .map(|k| {
                let (a, b) = (f[k - 1].ln(), f[k].ln());
                (a + (b - a) * m[k - 1] / (m[k - 1] - m[k])).exp()
            })
    }

    /// The largest `|L|` (dB) above `from` (Hz), and its frequency.
    pub fn peak_above(&self, from: f64) -> (f64, f64) {
        self.frequency
            .iter()
            .zip(&self.open_loop)
            .filter(|(f, _)| **f > from)
            .map(|(f, z)| (db(*z), *f))
            .fold(
                (f64::NEG_INFINITY, 0.0),
                |a, b| if b.0 > a.0 { b } else { a },
            )
    }

    /// The frequency of the plant's largest `|G|` above `from` (Hz): the resonance.
    pub fn resonance_above(&self, from: f64) -> f64 {
        self.frequency
            .iter()
            .zip(&self.plant)
            .filter(|(f, _)| **f > from)
            .map(|(f, z)| (db(*z), *f))
            .fold(
                (f64::NEG_INFINITY, 0.0),
                |a, b| if b.0 > a.0 { b } else { a },
            )
            .1
    }
}

/// The two-mass resonance of joint `j` at `sc`'s starting pose `q0` (SPEC section 8), Hz;
/// `None` for a rigid joint:
///
/// ```text
/// f = sqrt(k (1/(N² Jm) + 1/J_e)) / 2π,   J_e = D_jj - D_jo² / (D_oo + N_o² Jm_o)
/// ```
///
/// with `D(q0)` the links' inertia (firmware-core's, without the rotors) and `J_e` the link
/// inertia the spring sees with the other joint `o` free; the other rotor `N_o² Jm_o` counts
/// where that joint is rigid (behind a compliant gearbox of its own it is left out).
pub fn two_mass_frequency(sc: &Scenario, j: Joint) -> Result<Option<f64>, String> {
    let Some(c) = sc.compliance.get(j) else {
        return Ok(None);
    };
    let setup = Setup::new(sc)?;
    let q = setup.reference.joint(0.0).q;
    let d = setup.arm.inertia(&Vector2::new(q.x, q.y));
    let rotor = |j: Joint| f64::from(sc.motor.params(j).reflected_inertia());
    let (a, o) = (j.index(), 1 - j.index());
    let other = Joint::ALL[o];
    let other_rotor = if sc.compliance.get(other).is_none() {
        rotor(other)
    } else {
        0.0
    };
    let je = d[(a, a)] - d[(a, o)] * d[(a, o)] / (d[(o, o)] + other_rotor);
    Ok(Some(
        (c.stiffness * (1.0 / rotor(j) + 1.0 / je)).sqrt() / TAU,
    ))
}

/// Measure `chirp` on `sc`'s arm (its plant without friction) through its drives.
pub fn measure(sc: &Scenario, chirp: &Chirp) -> Result<Response, String> {
    let mut sc = sc.clone();
    sc.friction.plant = FrictionSet::None;
    let setup = Setup::new(&sc)?;
    let h = sc.simulation.tick;
    let mut plant = ArmPlant::new(&setup.arm, &setup.joints, h, sc.simulation.substeps)?
        .with_tolerance(sc.simulation.tolerance);
    let r0 = setup.reference.joint(0.0).q;
    let q0 = [r0.x, r0.y];
    plant.set_state(q0, [0.0; 2]);
    let gravity = setup.arm.gravity(&Vector2::new(q0[0], q0[1]));
    let mut drives = Vec::new();
    for j in Joint::ALL {
        // the bench measures the loops; the residual supervision is not what it looks at
        let mut cfg = setup.config.drives[j.index()];
        cfg.faults.armature_residual = None;
        cfg.faults.current_tracking = None;
        let mut c = Cascade::new(&cfg).map_err(|e| e.to_string())?;
        c.set_mode(Mode::Position).map_err(|f| format!("{f:?}"))?;
        drives.push(c);
    }
    // a joint whose position loop closes on its link-side encoder gets the link angle and the
    // motor encoder's speed, decoded as the drive does (the dual loop)
    let sensors = Sensors::new(&sc.sensors, sc.simulation.seed)?;
    let mut dual = [None, None];
    for ((d, link), motor) in dual
        .iter_mut()
        .zip(setup.config.link_encoders)
        .zip(setup.config.encoders)
    {
        if let Some(l) = link.filter(|l| l.closes_position_loop) {
            let e = |e: firmware_core::ConfigError| e.to_string();
            *d = Some((
                LinkEncoder::new(l.counts_per_rev).map_err(e)?,
                Encoder::new(&motor).map_err(e)?,
            ));
        }
    }
    let bus = sc.motor.bus_voltage;
    let counts = Joint::ALL.map(|j| f64::from(sc.sensors.encoder_counts.get(j)));
    let gear = Joint::ALL.map(|j| sc.motor.gear_ratio.get(j));
    let settle = (chirp.settle / h).round() as usize;
    let ticks = settle + ((chirp.duration + 0.2) / h).round() as usize;
    let (mut d, mut u, mut w) = (Vec::new(), Vec::new(), Vec::new());
    let k = chirp.joint.index();
    // the duty computed in one tick is applied over the next (the runner's computation delay)
    let mut volts = [Some(0.0); 2];
    for n in 0..ticks {
        let applied = volts;
        let t = (n as f64 - settle as f64) * h;
        let inject = if n >= settle { chirp.signal(t) } else { 0.0 };
        for j in Joint::ALL {
            let i = j.index();
            // the encoder on the motor shaft, the drive's joint angle from its count (or the
            // link encoder's angle)
            let count = (plant.motor_angle(j) / TAU * counts[i]).floor();
            let (position, velocity) = match &mut dual[i] {
                Some((link, motor)) => (
                    link.angle(sensors.link_encoder(j, plant.link_angle(j))),
                    Some(motor.update(count as i64 as u32).velocity),
                ),
                None => ((count * TAU / (counts[i] * gear[i])) as f32, None),
            };
            let m = Measurement {
                position,
                velocity,
                current: plant.current(j) as f32,
                bus_voltage: bus as f32,
            };
            let sp = Setpoint {
                position: q0[i] as f32,
                torque: gravity[i] as f32,
                current_feedforward: if i == k { inject as f32 } else { 0.0 },
                ..Setpoint::default()
            };
            let cmd = drives[i].tick(&m, &sp);
            if let Some(f) = cmd.fault {
                return Err(format!("{j} faulted at {t:.4} s: {f:?}"));
            }
            volts[i] = (cmd.bridge == Bridge::Switching).then_some(f64::from(cmd.duty) * bus);
            if i == k && n >= settle {
                // the loop's own output c and the injected d, before the current-reference
                // chain: the loop is broken where d enters
                d.push(inject);
                u.push(f64::from(drives[i].loop_current()) + inject);
                w.push(f64::from(cmd.velocity));
            }
        }
        plant.step(applied, bus);
    }
    let c: Vec<f64> = u.iter().zip(&d).map(|(u, d)| u - d).collect();
    let frequency = chirp.frequencies();
    let (mut open_loop, mut plant_frf) = (Vec::new(), Vec::new());
    const M: i32 = 8;
    for &f in &frequency {
        let (mut cu, mut wu, mut uu) = ((0.0, 0.0), (0.0, 0.0), 0.0);
        for m in -M..=M {
            let fm = f * (1.0 + f64::from(m) / (50.0 * f64::from(M)));
            let x = dft(&u, fm, h);
            let y = dft(&c, fm, h);
            let v = dft(&w, fm, h);
            // Y X*
            cu.0 += y.0 * x.0 + y.1 * x.1;
            cu.1 += y.1 * x.0 - y.0 * x.1;
            wu.0 += v.0 * x.0 + v.1 * x.1;
            wu.1 += v.1 * x.0 - v.0 * x.1;
            uu += x.0 * x.0 + x.1 * x.1;
        }
        open_loop.push((-cu.0 / uu, -cu.1 / uu));
        plant_frf.push((wu.0 / uu, wu.1 / uu));
    }
    Ok(Response {
        frequency,
        open_loop,
        plant: plant_frf,
    })
}

/// `Σ x_n e^{-j 2π f n h}` by a rotating phasor (renormalised every 1024 samples).
fn dft(x: &[f64], f: f64, h: f64) -> (f64, f64) {
    let (s, c) = (2.0 * PI * f * h).sin_cos();
    let (mut pr, mut pi) = (1.0, 0.0);
    let (mut re, mut im) = (0.0, 0.0);
    for (n, &v) in x.iter().enumerate() {
        re += v * pr;
        im += v * pi;
        // p <- p e^{-jθ}
        let r = pr * c + pi * s;
        pi = pi * c - pr * s;
        pr = r;
        if n % 1024 == 1023 {
            let norm = (pr * pr + pi * pi).sqrt();
            pr /= norm;
            pi /= norm;
        }
    }
    (re, im)
}

/// `|L|` and `|G|` in dB against `log10 f`, each response named, into `path` (PNG).
pub fn plot(path: &std::path::Path, responses: &[(&str, &Response)]) -> Result<(), String> {
    use plotters::style::{BLUE, GREEN, MAGENTA, RED};
    let colours = [BLUE, RED, GREEN, MAGENTA];
    let series = |g: &dyn Fn(&Response) -> &Vec<(f64, f64)>| {
        responses
            .iter()
            .zip(colours.iter().cycle())
            .map(|((name, r), c)| {
                let pts = r
                    .frequency
                    .iter()
                    .zip(g(r))
                    .map(|(f, z)| (f.log10(), db(*z)))
                    .collect();
                (*name, *c, pts)
            })
            .collect::<Vec<_>>()
    };
    crate::report::figure(
        path,
        (1000, 900),
        &[
            (
                "Velocity loop, open loop |L| at the current reference (0 dB: crossover)",
                "log10 f [Hz]",
                "|L| [dB]",
                series(&|r| &r.open_loop),
                false,
            ),
            (
                "Plant as the drive measures it, |G| = |w/u|",
                "log10 f [Hz]",
                "|G| [dB rad/s per A]",
                series(&|r| &r.plant),
                false,
            ),
        ],
    )
}
