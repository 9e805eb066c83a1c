//! A scenario value given once for both joints or once per joint: `gear_ratio = 100.0` or
//! `gear_ratio = [100.0, 160.0]` (shoulder, elbow), and joints named by index.

use firmware_core::joint::Joint;
use serde::{Deserialize, Serialize};

/// A value for both joints, or one per joint (`[shoulder, elbow]`).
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
/// let e = toml::from_str::<T>("n = [1, 2, 3]").err().unwrap().to_string();
/// assert!(e.contains("one value for both joints or [shoulder, elbow]"), "{e}");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged, expecting = "one value for both joints or [shoulder, elbow]")]
pub enum PerJoint<T = f64> {
    /// Shoulder, elbow.
    Each([T; 2]),
    /// The same value on both joints.
    Both(T),
}

impl<T: Copy> PerJoint<T> {
    /// Joint `j`'s value.
    pub const fn get(&self, j: Joint) -> T {
        match self {
            PerJoint::Both(x) => *x,
            PerJoint::Each(v) => *j.of(v),
        }
    }

    /// Both values, shoulder first.
    pub const fn values(&self) -> [T; 2] {
        match self {
            PerJoint::Both(x) => [*x, *x],
            PerJoint::Each(v) => *v,
        }
    }
}

impl PerJoint<f64> {
    /// The larger of the two values.
    pub fn max(&self) -> f64 {
        let [a, b] = self.values();
        a.max(b)
    }
}

impl<T> From<T> for PerJoint<T> {
    fn from(x: T) -> Self {
        PerJoint::Both(x)
    }
}

impl<T: core::fmt::Display> core::fmt::Display for PerJoint<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PerJoint::Both(x) => write!(f, "{x}"),
            PerJoint::Each([a, b]) => write!(f, "[{a}, {b}]"),
        }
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
