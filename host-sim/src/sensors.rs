//! Drive sensors: a quadrature encoder on each motor shaft (16-bit counter), optionally an
//! absolute encoder on the link side of a joint's gearbox (its 32-bit position word), a
//! current ADC with resolution, offset and seeded Gaussian noise, and the bus-voltage
//! measurement. Fault
//! injection acts here (frozen encoder, current-sensor offset) and on the bus.
//!
//! Deterministic: one ChaCha8 stream per run, seeded from the scenario.

use firmware_core::joint::Joint;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::scenario::PerJoint;

/// Sensor parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Encoder counts per motor revolution (quadrature edges), per joint.
    #[serde(default = "counts")]
    pub encoder_counts: PerJoint<u32>,
    /// Current measurement range per joint, A: a reading saturates at `±current_range` (the
    /// ADC's full scale). The drive refuses a range that does not exceed its instant
    /// over-current trip (1.5 `motor.current_limit`).
    #[serde(default = "range")]
    pub current_range: PerJoint<f64>,
    /// Current ADC resolution, A per LSB (0: ideal).
    #[serde(default = "lsb")]
    pub adc_resolution: f64,
    /// Current ADC offset, A.
    #[serde(default)]
    pub adc_offset: f64,
    /// Current ADC noise, A rms.
    #[serde(default = "noise")]
    pub adc_noise: f64,
    /// Bus-voltage measurement noise, V rms.
    #[serde(default)]
    pub bus_noise: f64,
    /// Counts per link revolution of each joint's link-side encoder, e.g.
    /// `link_encoder_counts = { elbow = 1048576 }`; a joint not named has none. Quantised as
    /// the motor encoder (`floor(q_link cpr / 2 pi)`), read as firmware-core's `LinkEncoder`.
    #[serde(default)]
    pub link_encoder_counts: LinkEncoderCounts,
}

/// `sensors.link_encoder_counts`: per joint, the link-side encoder's counts per link
/// revolution, if the joint has one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct LinkEncoderCounts {
    /// The shoulder's.
    pub shoulder: Option<u32>,
    /// The elbow's.
    pub elbow: Option<u32>,
}

impl LinkEncoderCounts {
    /// Joint `j`'s.
    pub const fn get(&self, j: Joint) -> Option<u32> {
        match j {
            Joint::Shoulder => self.shoulder,
            Joint::Elbow => self.elbow,
        }
    }
}

fn counts() -> PerJoint<u32> {
    PerJoint::Both(16384)
}
fn range() -> PerJoint<f64> {
    PerJoint::Both(40.0)
}
fn lsb() -> f64 {
    // 13 bits over ±40 A (a 12-bit ADC oversampled 4x)
    40.0 / 4096.0
}
fn noise() -> f64 {
    0.02
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            encoder_counts: counts(),
            current_range: range(),
            adc_resolution: lsb(),
            adc_offset: 0.0,
            adc_noise: noise(),
            bus_noise: 0.0,
            link_encoder_counts: LinkEncoderCounts::default(),
        }
    }
}

/// Sensor state for two joints.
#[derive(Debug, Clone)]
pub struct Sensors {
    cfg: SensorConfig,
    rng: ChaCha8Rng,
    adc: Normal<f64>,
    bus: Normal<f64>,
    frozen: [Option<u32>; 2],
    extra_offset: [f64; 2],
}

impl Sensors {
    /// Validate and seed.
    pub fn new(cfg: &SensorConfig, seed: u64) -> Result<Self, String> {
        if cfg.encoder_counts.values().contains(&0) {
            return Err(format!(
                "sensors.encoder_counts = {}: must be >= 1",
                cfg.encoder_counts
            ));
        }
        for j in Joint::ALL {
            if cfg.link_encoder_counts.get(j) == Some(0) {
                return Err(format!("sensors.link_encoder_counts.{j} = 0: must be >= 1"));
            }
        }
        if let Some(r) = cfg
            .current_range
            .values()
            .into_iter()
            .find(|r| !(r.is_finite() && *r > 0.0))
        {
            return Err(format!(
                "sensors.current_range = {r}: must be finite and > 0"
            ));
        }
        for (v, name) in [
            (cfg.adc_resolution, "adc_resolution"),
            (cfg.adc_noise, "adc_noise"),
            (cfg.bus_noise, "bus_noise"),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("sensors.{name} = {v}: must be finite and >= 0"));
            }
        }
        if !cfg.adc_offset.is_finite() {
            return Err(format!(
                "sensors.adc_offset = {}: must be finite",
                cfg.adc_offset
            ));
        }
        Ok(Self {
            cfg: *cfg,
            rng: ChaCha8Rng::seed_from_u64(seed),
            adc: Normal::new(0.0, cfg.adc_noise).map_err(|e| e.to_string())?,
            bus: Normal::new(0.0, cfg.bus_noise).map_err(|e| e.to_string())?,
            frozen: [None; 2],
            extra_offset: [0.0; 2],
        })
    }

    /// Counts per motor revolution of joint `j`'s encoder.
    pub const fn counts_per_rev(&self, j: Joint) -> u32 {
        self.cfg.encoder_counts.get(j)
    }

    /// Raw 16-bit counter value for a motor angle (rad).
    pub fn encoder(&mut self, j: Joint, motor_angle: f64) -> u32 {
        let counts =
            (motor_angle / std::f64::consts::TAU * f64::from(self.counts_per_rev(j))).floor();
        let raw = (counts as i64 as u32) & 0xffff;
        match *j.of(&self.frozen) {
            Some(held) => held,
            None => raw,
        }
    }

    /// Joint `j`'s link-side encoder's position word for link angle `q` (rad): the count
    /// `floor(q cpr / 2 pi)` in 32-bit two's complement; 0 without a link encoder.
    pub fn link_encoder(&self, j: Joint, q: f64) -> u32 {
        self.cfg.link_encoder_counts.get(j).map_or(0, |cpr| {
            (q / std::f64::consts::TAU * f64::from(cpr)).floor() as i64 as u32
        })
    }

    /// ADC reading of a current (A): offset, noise, saturation at `±current_range`,
    /// quantisation.
    pub fn current(&mut self, j: Joint, i: f64) -> f32 {
        let range = self.cfg.current_range.get(j);
        let noisy =
            (i + self.cfg.adc_offset + j.of(&self.extra_offset) + self.adc.sample(&mut self.rng))
                .clamp(-range, range);
        let q = self.cfg.adc_resolution;
        (if q > 0.0 {
            (noisy / q).round() * q
        } else {
            noisy
        }) as f32
    }

    /// Bus-voltage reading (V).
    pub fn bus(&mut self, v: f64) -> f32 {
        // a noise-free measurement draws nothing from the stream
        let noise = if self.cfg.bus_noise > 0.0 {
            self.bus.sample(&mut self.rng)
        } else {
            0.0
        };
        (v + noise) as f32
    }

    /// Freeze joint `j`'s encoder at its present reading.
    pub fn freeze_encoder(&mut self, j: Joint, motor_angle: f64) {
        let held = self.encoder(j, motor_angle);
        *j.of_mut(&mut self.frozen) = Some(held);
    }

    /// Add an offset (A) to joint `j`'s current reading.
    pub fn add_current_offset(&mut self, j: Joint, offset: f64) {
        *j.of_mut(&mut self.extra_offset) += offset;
    }
}
