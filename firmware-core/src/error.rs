//! Configuration errors: returned once, at construction, naming the offending field.

/// What is wrong with a rejected configuration value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[repr(u8)]
pub enum ErrorKind {
    /// The value is NaN or infinite.
    NonFinite = 0,
    /// The value must be strictly positive.
    NonPositive = 1,
    /// The value must be zero or positive.
    Negative = 2,
    /// The value lies outside the range the field allows (see the field's docs).
    OutOfRange = 3,
    /// A `(min, max)` pair has `min > max`.
    InvertedRange = 4,
}

impl ErrorKind {
    /// What the value must satisfy, as written after the field's name (`must be > 0`).
    ///
    /// ```
    /// use firmware_core::ErrorKind;
    /// assert_eq!(ErrorKind::Negative.requirement(), "must be finite and >= 0");
    /// ```
    pub const fn requirement(self) -> &'static str {
        match self {
            ErrorKind::NonFinite => "must be finite",
            ErrorKind::NonPositive => "must be finite and > 0",
            ErrorKind::Negative => "must be finite and >= 0",
            ErrorKind::OutOfRange => "is out of range",
            ErrorKind::InvertedRange => "has min > max",
        }
    }
}

/// A configuration value was rejected at construction.
///
/// `field` is the field's name as written in its configuration struct; `scope` is the
/// sub-configuration it sits in inside a larger one (`"velocity"` for the velocity loop's PID of
/// a cascade), `None` at the top level. [`Display`](core::fmt::Display) writes `scope.field`.
///
/// ```
/// use firmware_core::pid::{Gains, PidConfig, PidCoefficients};
/// use firmware_core::error::ErrorKind;
/// let mut cfg = PidConfig::new(Gains::Parallel { kp: 1.0, ki: 0.0, kd: 0.0 }, (-1.0, 1.0));
/// cfg.setpoint_weight = 2.0;
/// let err = PidCoefficients::new(&cfg, 1e-3).unwrap_err();
/// assert_eq!(err.kind, ErrorKind::OutOfRange);
/// assert_eq!(err.field, "setpoint_weight");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ConfigError {
    /// What is wrong.
    pub kind: ErrorKind,
    /// Enclosing sub-configuration, `None` at the top level.
    pub scope: Option<&'static str>,
    /// The field's name.
    pub field: &'static str,
}

impl ConfigError {
    /// An error on a top-level field.
    pub const fn new(kind: ErrorKind, field: &'static str) -> Self {
        Self {
            kind,
            scope: None,
            field,
        }
    }

    /// The same error, reported inside the sub-configuration `scope` (kept if already set).
    pub const fn within(self, scope: &'static str) -> Self {
        if self.scope.is_none() {
            Self {
                scope: Some(scope),
                ..self
            }
        } else {
            self
        }
    }
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if let Some(scope) = self.scope {
            write!(f, "{scope}.")?;
        }
        write!(f, "{} {}", self.field, self.kind.requirement())
    }
}

impl core::error::Error for ConfigError {}

/// Validation helpers shared by every configuration constructor.
pub(crate) mod check {
    use super::{ConfigError, ErrorKind};

    const fn err(kind: ErrorKind, name: &'static str) -> ConfigError {
        ConfigError::new(kind, name)
    }

    /// `x` is finite.
    pub(crate) fn finite(x: f32, name: &'static str) -> Result<f32, ConfigError> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(err(ErrorKind::NonFinite, name))
        }
    }

    /// `x` is finite and `> 0`.
    pub(crate) fn positive(x: f32, name: &'static str) -> Result<f32, ConfigError> {
        if finite(x, name)? > 0.0 {
            Ok(x)
        } else {
            Err(err(ErrorKind::NonPositive, name))
        }
    }

    /// `x` is finite and `>= 0`.
    pub(crate) fn non_negative(x: f32, name: &'static str) -> Result<f32, ConfigError> {
        if finite(x, name)? >= 0.0 {
            Ok(x)
        } else {
            Err(err(ErrorKind::Negative, name))
        }
    }

    /// `x` is finite and inside `[lo, hi]`.
    pub(crate) fn within(x: f32, lo: f32, hi: f32, name: &'static str) -> Result<f32, ConfigError> {
        if finite(x, name)? >= lo && x <= hi {
            Ok(x)
        } else {
            Err(err(ErrorKind::OutOfRange, name))
        }
    }

    /// `(min, max)` both finite with `min <= max`.
    pub(crate) fn range(r: (f32, f32), name: &'static str) -> Result<(f32, f32), ConfigError> {
        finite(r.0, name)?;
        finite(r.1, name)?;
        if r.0 <= r.1 {
            Ok(r)
        } else {
            Err(err(ErrorKind::InvertedRange, name))
        }
    }

    /// A count that must be at least 1.
    pub(crate) fn nonzero(n: u32, name: &'static str) -> Result<u32, ConfigError> {
        if n >= 1 {
            Ok(n)
        } else {
            Err(err(ErrorKind::NonPositive, name))
        }
    }

    /// `cond` holds, else `OutOfRange(name)`.
    pub(crate) fn require(cond: bool, name: &'static str) -> Result<(), ConfigError> {
        if cond {
            Ok(())
        } else {
            Err(err(ErrorKind::OutOfRange, name))
        }
    }
}
