//! `[[filters]]`: the drives' filters on the velocity loop's output (firmware-core's
//! [`crate::scenario`]'s `filters`, [`firmware_core::filter`]), each for one joint, at most
//! [`MAX_FILTERS`] per joint, run in the order given:
//!
//! ```toml
//! [[filters]]
//! joint = 0            # shoulder
//! kind = "notch"
//! frequency = 180.0    # Hz, centre
//! width = 120.0        # Hz, between the -3 dB points
//! depth = 20.0         # dB at the centre
//!
//! [[filters]]
//! joint = 1
//! kind = "low-pass"
//! frequency = 800.0    # Hz, corner
//! q = 0.707
//! ```

use firmware_core::filter::{Biquad, FilterConfig, MAX_FILTERS};
use firmware_core::joint::Joint;
use serde::{Deserialize, Serialize};

use super::joint_index;

/// One filter of one joint's drive.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "kebab-case")]
pub enum Filter {
    /// A notch.
    Notch {
        /// The joint, by index (0 shoulder, 1 elbow).
        #[serde(with = "joint_index")]
        joint: Joint,
        /// Centre frequency, Hz.
        frequency: f64,
        /// Distance between the -3 dB frequencies, Hz.
        width: f64,
        /// Attenuation at the centre, dB (more than 3.1).
        depth: f64,
    },
    /// A second-order low-pass.
    LowPass {
        /// The joint, by index.
        #[serde(with = "joint_index")]
        joint: Joint,
        /// Corner frequency, Hz.
        frequency: f64,
        /// Quality factor (0.707 Butterworth).
        q: f64,
    },
}

impl Filter {
    /// The joint it filters.
    pub const fn joint(&self) -> Joint {
        match *self {
            Filter::Notch { joint, .. } | Filter::LowPass { joint, .. } => joint,
        }
    }

    /// As firmware-core's configuration (f32).
    pub fn config(&self) -> FilterConfig {
        match *self {
            Filter::Notch {
                frequency,
                width,
                depth,
                ..
            } => FilterConfig::Notch {
                frequency: frequency as f32,
                width: width as f32,
                depth: depth as f32,
            },
            Filter::LowPass { frequency, q, .. } => FilterConfig::LowPass {
                frequency: frequency as f32,
                q: q as f32,
            },
        }
    }

    /// The value of `field` as written.
    fn value(&self, field: &str) -> String {
        let v = match (*self, field) {
            (Filter::Notch { width, .. }, "width") => width,
            (Filter::Notch { depth, .. }, "depth") => depth,
            (Filter::LowPass { q, .. }, "q") => q,
            (Filter::Notch { frequency, .. } | Filter::LowPass { frequency, .. }, _) => frequency,
        };
        v.to_string()
    }
}

/// Joint `j`'s filters in order, checked: at most [`MAX_FILTERS`], each designed by
/// firmware-core for the velocity loop's sample time `sample_time` (s); an error names
/// `filters[k].field`.
///
/// ```
/// use firmware_core::joint::Joint;
/// use host_sim::scenario::{Filter, joint_filters};
/// let f = [Filter::Notch { joint: Joint::Elbow, frequency: 3000.0, width: 100.0, depth: 20.0 }];
/// let e = joint_filters(&f, Joint::Elbow, 200e-6).unwrap_err();
/// assert!(e.starts_with("filters[0].frequency = 3000: is out of range"), "{e}");
/// assert_eq!(joint_filters(&f, Joint::Shoulder, 200e-6).unwrap(), [None, None]);
/// ```
pub fn joint_filters(
    filters: &[Filter],
    j: Joint,
    sample_time: f64,
) -> Result<[Option<FilterConfig>; MAX_FILTERS], String> {
    let mut out = [None; MAX_FILTERS];
    let mine = filters.iter().enumerate().filter(|(_, f)| f.joint() == j);
    for (n, (k, f)) in mine.enumerate() {
        if n == MAX_FILTERS {
            return Err(format!(
                "filters[{k}].joint = {}: the drive takes at most {MAX_FILTERS} filters per joint",
                j.index()
            ));
        }
        let cfg = f.config();
        Biquad::new(&cfg, sample_time as f32).map_err(|e| {
            format!(
                "filters[{k}].{} = {}: {} (the velocity loop samples at {:.1} Hz: frequencies \
                 below 0.4999 of it, the notch depth in [3.1, 120] dB, q in (0, 50])",
                e.field,
                f.value(e.field),
                e.kind.requirement(),
                1.0 / sample_time
            )
        })?;
        out[n] = Some(cfg);
    }
    Ok(out)
}
