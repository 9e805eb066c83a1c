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

    /// Both joints' tables for encoders of `counts_per_rev` counts per motor revolution (whether
    /// the counter tells the angle within a revolution is the stack's to check:
    /// [`ArmServo::set_anticogging`](firmware_core::servo::ArmServo::set_anticogging)).
    pub fn tables(
        &self,
        counts_per_rev: [u32; 2],
    ) -> Result<[Option<CoggingTable<STACK_BINS>>; 2], String> {
        let [s, e] = counts_per_rev;
        Ok([
            self.table(Joint::Shoulder, s)?,
            self.table(Joint::Elbow, e)?,
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table of the wrong length or with a bad value is refused, naming the field, the index
    /// and the value.
    #[test]
    fn errors_name_the_field_and_the_value() {
        let short = Anticogging {
            elbow: Some(vec![0.0; 10]),
            ..Anticogging::default()
        };
        let e = short.tables([16384; 2]).unwrap_err();
        assert!(
            e.starts_with("anticogging.elbow: 10 values, must be 512"),
            "{e}"
        );
        let mut v = vec![0.0; STACK_BINS];
        v[3] = f64::NAN;
        let nan = Anticogging {
            shoulder: Some(v),
            ..Anticogging::default()
        };
        let e = nan.tables([16384; 2]).unwrap_err();
        assert!(e.starts_with("anticogging.shoulder[3] = NaN"), "{e}");
        let ok = Anticogging {
            shoulder: Some(vec![0.25; STACK_BINS]),
            ..Anticogging::default()
        };
        let e = ok.tables([100, 16384]).unwrap_err();
        assert!(e.contains("sensors.encoder_counts = 100"), "{e}");
        let [s, e] = ok.tables([16384; 2]).unwrap();
        assert_eq!((s.unwrap().current_at(77), e), (0.25, None));
    }
}
