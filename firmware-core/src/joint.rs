//! The arm's two joints, named: the type every per-joint API takes instead of an index.

/// One joint of the two-link arm. The discriminant is the joint's index in every per-joint
/// array (`[T; 2]`) and its code on the wire.
///
/// ```
/// use firmware_core::joint::Joint;
/// assert_eq!(Joint::Elbow.index(), 1);
/// assert_eq!(Joint::from_index(0), Some(Joint::Shoulder));
/// assert_eq!(Joint::from_index(2), None);
/// assert_eq!(Joint::Shoulder.of(&[10, 20]), &10);
/// assert_eq!(Joint::Elbow.other(), Joint::Shoulder);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(u8)]
pub enum Joint {
    /// Joint 1, between the base and the first link (`q1`).
    Shoulder = 0,
    /// Joint 2, between the two links (`q2`).
    Elbow = 1,
}

impl Joint {
    /// Both joints, in index order.
    pub const ALL: [Joint; 2] = [Joint::Shoulder, Joint::Elbow];

    /// The joint's index in a per-joint array, 0 or 1.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The joint with index `i`, `None` for any index other than 0 and 1.
    pub const fn from_index(i: usize) -> Option<Joint> {
        match i {
            0 => Some(Joint::Shoulder),
            1 => Some(Joint::Elbow),
            _ => None,
        }
    }

    /// The other joint.
    pub const fn other(self) -> Joint {
        match self {
            Joint::Shoulder => Joint::Elbow,
            Joint::Elbow => Joint::Shoulder,
        }
    }

    /// This joint's entry of a per-joint array (cannot go out of bounds).
    pub const fn of<T>(self, per_joint: &[T; 2]) -> &T {
        match self {
            Joint::Shoulder => &per_joint[0],
            Joint::Elbow => &per_joint[1],
        }
    }

    /// This joint's entry of a per-joint array, mutably.
    pub const fn of_mut<T>(self, per_joint: &mut [T; 2]) -> &mut T {
        match self {
            Joint::Shoulder => &mut per_joint[0],
            Joint::Elbow => &mut per_joint[1],
        }
    }
}

impl core::fmt::Display for Joint {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Joint::Shoulder => "shoulder",
            Joint::Elbow => "elbow",
        })
    }
}
