//! `[[filters]]`: the drives' filters ([`firmware_core::filter`]), each for one joint and at
//! one place, at most [`MAX_FILTERS`] per joint and place, run in the order given:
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
//! placement = "current-reference"
//! ```
//!
//! `placement` is where the filter sits:
//!
//! * `"velocity-output"` (the default): on the velocity loop's output, run and designed at
//!   the velocity-loop rate (`CascadeConfig::filters`); the cascade structure only, since
//!   computed torque runs no velocity loop (refused there, naming `filters[k].placement`);
//! * `"current-reference"`: on the current reference the current loop receives, run every
//!   tick and designed at the tick rate (`CascadeConfig::current_filters`), in every mode:
//!   it filters a computed-torque command as well as the cascade's.
//!
//! Each filter is designed and checked by firmware-core (its `f32` poles inside the stability
//! triangle with a margin, the quality factor in `[0.1, 50]`, the notch depth in
//! `[3.1, 120]` dB); an error names `filters[k].field`.

use firmware_core::filter::{
    Biquad, FilterConfig, MAX_FILTERS, MAX_NOTCH_DEPTH_DB, MAX_Q, MIN_NOTCH_DEPTH_DB, MIN_Q,
    STABILITY_MARGIN,
};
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

/// Where a filter sits in the drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    /// On the velocity loop's output, at the velocity-loop rate.
    #[default]
    VelocityOutput,
    /// On the current reference, every tick.
    CurrentReference,
}

impl Placement {
    /// As written in a scenario.
    pub const fn name(self) -> &'static str {
        match self {
            Placement::VelocityOutput => "velocity-output",
            Placement::CurrentReference => "current-reference",
        }
    }
}

/// One `[[filters]]` entry: a filter and where it sits.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
pub struct PlacedFilter {
    /// The filter (its `kind` and values).
    #[serde(flatten)]
    pub filter: Filter,
    /// Where it sits.
    #[serde(default, skip_serializing_if = "is_default")]
    pub placement: Placement,
}

fn is_default(p: &Placement) -> bool {
    *p == Placement::default()
}

/// A scenario's `[[filters]]`, in order.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(transparent)]
pub struct Filters(pub Vec<PlacedFilter>);

impl Filters {
    /// Add `f` on the velocity loop's output (the default placement).
    pub fn push(&mut self, f: Filter) {
        self.place(f, Placement::VelocityOutput);
    }

    /// Add `f` at `placement`.
    pub fn place(&mut self, filter: Filter, placement: Placement) {
        self.0.push(PlacedFilter { filter, placement });
    }

    /// No filter.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The entries in order, with their index `k` in `[[filters]]`.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &PlacedFilter)> {
        self.0.iter().enumerate()
    }

    /// Joint `j`'s filters at `placement` in order, checked: at most [`MAX_FILTERS`], each
    /// designed by firmware-core for that place's sample time `sample_time` (s: the
    /// velocity loop's or the tick); an error names `filters[k].field`.
    ///
    /// ```
    /// use firmware_core::joint::Joint;
    /// use host_sim::scenario::{Filter, Filters, Placement};
    /// let mut f = Filters::default();
    /// f.push(Filter::Notch { joint: Joint::Elbow, frequency: 3000.0, width: 100.0, depth: 20.0 });
    /// let e = f.joint(Joint::Elbow, Placement::VelocityOutput, 200e-6).unwrap_err();
    /// assert!(e.starts_with("filters[0].frequency = 3000: is out of range"), "{e}");
    /// // at the 20 kHz tick, on the current reference, 3 kHz is fine
    /// f.0[0].placement = Placement::CurrentReference;
    /// assert!(f.joint(Joint::Elbow, Placement::CurrentReference, 50e-6).unwrap()[0].is_some());
    /// assert_eq!(f.joint(Joint::Elbow, Placement::VelocityOutput, 200e-6).unwrap(), [None, None]);
    /// assert_eq!(f.joint(Joint::Shoulder, Placement::CurrentReference, 50e-6).unwrap(), [None, None]);
    /// ```
    pub fn joint(
        &self,
        j: Joint,
        placement: Placement,
        sample_time: f64,
    ) -> Result<[Option<FilterConfig>; MAX_FILTERS], String> {
        let mut out = [None; MAX_FILTERS];
        let mine = self
            .iter()
            .filter(|(_, f)| f.filter.joint() == j && f.placement == placement);
        for (n, (k, f)) in mine.enumerate() {
            if n == MAX_FILTERS {
                return Err(format!(
                    "filters[{k}].joint = {}: the drive takes at most {MAX_FILTERS} filters per \
                     joint at placement = \"{}\"",
                    j.index(),
                    placement.name()
                ));
            }
            let cfg = f.filter.config();
            Biquad::new(&cfg, sample_time as f32).map_err(|e| {
                format!(
                    "filters[{k}].{} = {}: {} (placement = \"{}\" samples at {:.1} Hz: the \
                     f32 poles inside the stability triangle by {:e}, i.e. the frequency between \
                     a few 1e-4 of the rate and 0.498 of it and a notch not too narrow; the notch \
                     depth in [{MIN_NOTCH_DEPTH_DB}, {MAX_NOTCH_DEPTH_DB}] dB, q in \
                     [{MIN_Q}, {MAX_Q}])",
                    e.field,
                    f.filter.value(e.field),
                    e.kind.requirement(),
                    placement.name(),
                    1.0 / sample_time,
                    STABILITY_MARGIN,
                )
            })?;
            out[n] = Some(cfg);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `[[filters]]` as TOML: the placement defaults to the velocity loop's output, parses
    /// `"current-reference"`, and an unknown placement or key is refused (the filter's own
    /// keys are still checked through the entry's flattening).
    #[test]
    fn entries_parse_with_their_placement_and_refuse_unknown_keys() {
        #[derive(Deserialize)]
        struct Doc {
            filters: Filters,
        }
        let parse = |extra: &str| {
            toml::from_str::<Doc>(&format!(
                "[[filters]]\njoint = 1\nkind = \"notch\"\nfrequency = 60\nwidth = 30.0\n\
                 depth = 20.0\n{extra}"
            ))
            .map(|d| d.filters)
        };
        let f = parse("").unwrap();
        assert_eq!(f.0[0].placement, Placement::VelocityOutput);
        assert_eq!(f.0[0].filter.joint(), Joint::Elbow);
        assert_eq!(
            f.0[0].filter.config(),
            FilterConfig::Notch {
                frequency: 60.0,
                width: 30.0,
                depth: 20.0
            }
        );
        let c = parse("placement = \"current-reference\"").unwrap();
        assert_eq!(c.0[0].placement, Placement::CurrentReference);
        assert!(parse("placement = \"somewhere\"").is_err());
        assert!(parse("q = 0.7").is_err(), "a low-pass key on a notch");
        // written back, the default placement is left out and the rest round-trips
        #[derive(Serialize)]
        struct Out<'a> {
            filters: &'a Filters,
        }
        let text = toml::to_string(&Out { filters: &c }).unwrap();
        assert!(text.contains("placement = \"current-reference\""), "{text}");
        assert_eq!(toml::from_str::<Doc>(&text).unwrap().filters, c);
        let plain = toml::to_string(&Out { filters: &f }).unwrap();
        assert!(!plain.contains("placement"), "{plain}");
    }
}
