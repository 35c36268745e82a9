//! The range checks every section's `validate` uses; their errors name the key (the file and
//! line are added by [`super::Scenario::parse`]).

use super::ConfigError;

/// An invalid value of `key`.
pub(super) fn invalid(key: &str, message: String) -> ConfigError {
    ConfigError {
        file: String::new(),
        line: None,
        key: Some(key.to_string()),
        message,
    }
}

/// `v` must be finite and > 0 (`unit` says what it measures).
pub(super) fn positive(key: &str, v: f64, unit: &str) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("{key} = {v} is invalid: must be > 0 ({unit})"),
        ))
    }
}

/// `v` must be finite.
pub(super) fn finite(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(key, format!("{key} = {v} is not a finite number")))
    }
}

/// `v` must be finite and ≥ 0.
pub(super) fn non_negative(key: &str, v: f64) -> Result<(), ConfigError> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("{key} = {v} is invalid: must be >= 0"),
        ))
    }
}

/// `v` must lie in the open interval (0, 1).
pub(super) fn in_unit_interval(key: &str, v: f64) -> Result<(), ConfigError> {
    if v > 0.0 && v < 1.0 {
        Ok(())
    } else {
        Err(invalid(key, format!("{key} = {v} must lie in (0, 1)")))
    }
}

/// Whether the interval `x` is a whole number of steps `dt` (to 1e-6 relative).
pub(super) fn whole_steps(x: f64, dt: f64) -> bool {
    ((x / dt) - (x / dt).round()).abs() <= 1e-6 * (x / dt).max(1.0)
}
