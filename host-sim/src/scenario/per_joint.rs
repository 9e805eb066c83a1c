//! A scenario value given once for both joints or once per joint: `gear_ratio = 100.0` or
//! `gear_ratio = [100.0, 160.0]` (shoulder, elbow).

use firmware_core::joint::Joint;
use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A number for both joints, or one per joint.
///
/// ```
/// use firmware_core::joint::Joint;
/// use host_sim::scenario::PerJoint;
/// #[derive(serde::Deserialize)]
/// struct T { n: PerJoint }
/// let both: T = toml::from_str("n = 100").unwrap();
/// let each: T = toml::from_str("n = [100, 160.5]").unwrap();
/// assert_eq!(both.n.get(Joint::Elbow), 100.0);
/// assert_eq!(each.n.get(Joint::Elbow), 160.5);
/// assert!(toml::from_str::<T>("n = [1, 2, 3]").is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PerJoint {
    /// The same value on both joints.
    Both(f64),
    /// Shoulder, elbow.
    Each([f64; 2]),
}

impl PerJoint {
    /// Joint `j`'s value.
    pub const fn get(&self, j: Joint) -> f64 {
        match self {
            PerJoint::Both(x) => *x,
            PerJoint::Each(v) => *j.of(v),
        }
    }

    /// Both values, shoulder first.
    pub const fn values(&self) -> [f64; 2] {
        match self {
            PerJoint::Both(x) => [*x, *x],
            PerJoint::Each(v) => *v,
        }
    }

    /// The larger of the two values.
    pub fn max(&self) -> f64 {
        let [a, b] = self.values();
        a.max(b)
    }
}

impl From<f64> for PerJoint {
    fn from(x: f64) -> Self {
        PerJoint::Both(x)
    }
}

impl core::fmt::Display for PerJoint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PerJoint::Both(x) => write!(f, "{x}"),
            PerJoint::Each([a, b]) => write!(f, "[{a}, {b}]"),
        }
    }
}

impl Serialize for PerJoint {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            PerJoint::Both(x) => x.serialize(s),
            PerJoint::Each(v) => v.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = PerJoint;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str("a number (both joints) or an array of two numbers (shoulder, elbow)")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<PerJoint, E> {
                Ok(PerJoint::Both(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<PerJoint, E> {
                Ok(PerJoint::Both(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<PerJoint, E> {
                Ok(PerJoint::Both(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<PerJoint, A::Error> {
                let shoulder = a
                    .next_element::<f64>()?
                    .ok_or_else(|| de::Error::invalid_length(0, &self))?;
                let elbow = a
                    .next_element::<f64>()?
                    .ok_or_else(|| de::Error::invalid_length(1, &self))?;
                if a.next_element::<f64>()?.is_some() {
                    return Err(de::Error::invalid_length(3, &self));
                }
                Ok(PerJoint::Each([shoulder, elbow]))
            }
        }
        d.deserialize_any(V)
    }
}

/// A joint in a scenario file, by its index: `joint = 0` (shoulder) or `joint = 1` (elbow);
/// any other value is refused as the file is read. For `#[serde(with = "joint_index")]`.
pub mod joint_index {
    use firmware_core::joint::Joint;
    use serde::{Deserialize, Deserializer, Serializer, de};

    /// Write `j` as its index.
    pub fn serialize<S: Serializer>(j: &Joint, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u64(j.index() as u64)
    }

    /// Read an index, 0 or 1.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Joint, D::Error> {
        let i = i64::deserialize(d)?;
        usize::try_from(i)
            .ok()
            .and_then(Joint::from_index)
            .ok_or_else(|| {
                de::Error::invalid_value(
                    de::Unexpected::Signed(i),
                    &"a joint index: 0 (shoulder) or 1 (elbow)",
                )
            })
    }
}
