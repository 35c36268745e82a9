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

/// `v` must be finite with |v| ≤ `limit` (`what` says what the limit stands for).
pub(super) fn bounded(key: &str, v: f64, limit: f64, what: &str) -> Result<(), ConfigError> {
    if v.is_finite() && v.abs() <= limit {
        Ok(())
    } else {
        Err(invalid(
            key,
            format!("{key} = {v:?} is outside |{key}| <= {limit:e} ({what})"),
        ))
    }
}

/// An interval `v` ≥ 0 in time units: 0 means `zero_means`; otherwise at least one step of
/// `dt` (a shorter one would silently become every step) and a whole number of them.
pub(super) fn interval(key: &str, v: f64, dt: f64, zero_means: &str) -> Result<(), ConfigError> {
    if !(v >= 0.0 && v.is_finite()) {
        return Err(invalid(
            key,
            format!("{key} = {v} must be >= 0 (time units; 0 = {zero_means})"),
        ));
    }
    if v > 0.0 && (v / dt).round() < 1.0 {
        return Err(invalid(
            key,
            format!(
                "{key} = {v:?} is shorter than one step of time.dt = {dt:?} (0 = {zero_means})"
            ),
        ));
    }
    if v > 0.0 && !whole_steps(v, dt) {
        return Err(invalid(
            key,
            format!("{key} = {v} is not a whole number of steps of time.dt = {dt}"),
        ));
    }
    Ok(())
}
