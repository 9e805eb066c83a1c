//! The `[anticogging]` section: each drive's anticogging table ([`firmware_core::cogging`]),
//! as `servo-sim calibrate-cogging` writes it: [`STACK_BINS`] currents (A) per motor
//! revolution, bin `k` at encoder count `k cpr / STACK_BINS` of the counter register. The
//! stack adds the interpolated current at the rotor's count to the joint's current reference.
//!
//! ```
//! use host_sim::scenario::{Scenario, DEFAULT_TOML};
//! use firmware_core::cogging::STACK_BINS;
//! use firmware_core::joint::Joint;
//! let bins: Vec<String> = (0..STACK_BINS).map(|k| if k == 1 { "0.5".into() } else { "0.0".into() }).collect();
//! let text = format!("{DEFAULT_TOML}\n[anticogging]\nelbow = [{}]\n", bins.join(", "));
//! let sc = Scenario::from_toml(&text).unwrap();
//! let t = sc.anticogging.table(Joint::Elbow, 16384).unwrap().unwrap();
//! // bin 1 sits at count 16384 / 512 = 32; halfway to it, half its current
//! assert_eq!((t.current_at(32), t.current_at(16)), (0.5, 0.25));
//! assert!(sc.anticogging.table(Joint::Shoulder, 16384).unwrap().is_none());
//! ```

use firmware_core::cogging::{CoggingTable, MAX_CURRENT, STACK_BINS};
use firmware_core::joint::Joint;
use serde::{Deserialize, Serialize};

/// The anticogging tables (a joint without one runs without).
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Anticogging {
    /// The shoulder's table, A per bin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shoulder: Option<Vec<f64>>,
    /// The elbow's table, A per bin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elbow: Option<Vec<f64>>,
}

impl Anticogging {
    /// Whether no joint has a table.
    pub fn is_empty(&self) -> bool {
        self.shoulder.is_none() && self.elbow.is_none()
    }

    /// Joint `j`'s table for an encoder of `counts_per_rev` counts per motor revolution, if
    /// the section has one; `Err` names the field and the value.
    pub fn table(
        &self,
        j: Joint,
        counts_per_rev: u32,
    ) -> Result<Option<CoggingTable<STACK_BINS>>, String> {
        let name = j;
        let values = match j {
            Joint::Shoulder => &self.shoulder,
            Joint::Elbow => &self.elbow,
        };
        let Some(values) = values else {
            return Ok(None);
        };
        if values.len() != STACK_BINS {
            return Err(format!(
                "anticogging.{name}: {} values, must be {STACK_BINS} (bins per motor revolution)",
                values.len()
            ));
        }
        let mut amps = [0.0f32; STACK_BINS];
        for (k, (a, v)) in amps.iter_mut().zip(values).enumerate() {
            if !(v.is_finite() && v.abs() <= f64::from(MAX_CURRENT)) {
                return Err(format!(
                    "anticogging.{name}[{k}] = {v}: must be finite and within ±{MAX_CURRENT} A"
                ));
            }
            *a = *v as f32;
        }
        CoggingTable::new(amps, counts_per_rev)
            .map(Some)
            .map_err(|e| {
                format!(
                    "anticogging.{name}: {e} (sensors.encoder_counts = {counts_per_rev} must \
                     be at least {STACK_BINS})"
                )
            })
    }

    /// Both joints' tables, checked against the encoders (`counts_per_rev` per joint, on a
    /// 16-bit counter that must wrap at whole revolutions).
    pub fn tables(
        &self,
        counts_per_rev: [u32; 2],
    ) -> Result<[Option<CoggingTable<STACK_BINS>>; 2], String> {
        let mut out = [None; 2];
        for (j, (o, cpr)) in Joint::ALL
            .into_iter()
            .zip(out.iter_mut().zip(counts_per_rev))
        {
            *o = self.table(j, cpr)?;
            if o.is_some() && !(1u32 << 16).is_multiple_of(cpr) {
                return Err(format!(
                    "anticogging.{}: sensors.encoder_counts = {cpr} must divide 65536 (the \
                     16-bit counter must wrap at whole revolutions for the table to know the \
                     rotor's angle)",
                    j
                ));
            }
        }
        Ok(out)
    }
}
