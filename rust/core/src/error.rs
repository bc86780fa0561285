//! The one error type of commaware-core.
//!
//! User or configuration input never panics: every check returns a [`CoreError`]. The
//! Python binding maps each variant to a subclass of `commaware.CommawareError(ValueError)`.

use thiserror::Error;

/// Every failure the core reports.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum CoreError {
    /// An argument or configuration field is out of range, not finite, or of the wrong shape.
    #[error("invalid {name}: {reason}")]
    InvalidParameter {
        /// Name of the offending argument, as the user spells it (e.g. `"beta"`, `"X"`).
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A matrix that must be symmetric positive definite is not.
    #[error("{name} is not symmetric positive definite: {reason}")]
    NotPositiveDefinite {
        /// Name of the matrix (e.g. `"P0"`, `"meas_cov"`).
        name: String,
        /// What failed (asymmetry, a non-positive pivot, ...).
        reason: String,
    },
    /// A position lies outside the workspace or inside an obstacle.
    #[error("{name} = ({x}, {y}) is outside the free space: {reason}")]
    OutsideWorkspace {
        /// Name of the position argument.
        name: String,
        /// x coordinate [m].
        x: f64,
        /// y coordinate [m].
        y: f64,
        /// Why it is not admissible.
        reason: String,
    },
    /// A numerical operation is not possible in the current state (e.g. too few measurements).
    #[error("{0}")]
    InvalidState(String),
}

impl CoreError {
    /// Shorthand for [`CoreError::InvalidParameter`].
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidParameter { name: name.into(), reason: reason.into() }
    }

    /// Shorthand for [`CoreError::NotPositiveDefinite`].
    pub fn not_pd(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::NotPositiveDefinite { name: name.into(), reason: reason.into() }
    }
}

/// `Result` with [`CoreError`].
pub type Result<T> = std::result::Result<T, CoreError>;

/// Checks that `value` is finite.
pub fn check_finite(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() { Ok(value) } else { Err(CoreError::invalid(name, format!("must be finite, got {value}"))) }
}

/// Checks that `value` is finite and strictly positive.
pub fn check_positive(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CoreError::invalid(name, format!("must be finite and > 0, got {value}")))
    }
}

/// Checks that `value` is finite and >= 0.
pub fn check_non_negative(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CoreError::invalid(name, format!("must be finite and >= 0, got {value}")))
    }
}

/// Checks that every entry of `values` is finite; the message names the first bad index.
pub fn check_all_finite(name: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(CoreError::invalid(name, format!("must be finite, entry {i} is {}", values[i]))),
    }
}
