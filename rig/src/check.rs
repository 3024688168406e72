//! Checks of the numbers that bound or time something: every one is
//! refused when it is not finite or outside its range, with the field's
//! name and the allowed range in the message. A NaN compares false with
//! everything, so a check written as `v < 0.0 => error` lets it through and
//! turns the bound off; these checks are written the other way round.
//! Each refusal is an [`Error::Config`] whose field is `field`.

use crate::error::{Error, Result};

/// `v` within `[lo, hi]` (`unit` for the message), or an error naming `field`.
pub fn within(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<f64> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(Error::config(field, format!("must be a finite number in [{lo}, {hi}]{}, got {v}", unit_suffix(unit))))
    }
}

/// `v` within `(lo, hi]`, or an error naming `field`.
pub fn above(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<f64> {
    if v.is_finite() && v > lo && v <= hi {
        Ok(v)
    } else {
        Err(Error::config(field, format!("must be a finite number in ({lo}, {hi}]{}, got {v}", unit_suffix(unit))))
    }
}

/// An optional time (s since some start): finite and in `[0, hi]` when given.
pub fn time_opt(field: &str, v: Option<f64>, hi: f64) -> Result<()> {
    match v {
        Some(t) => within(field, t, 0.0, hi, "s").map(|_| ()),
        None => Ok(()),
    }
}

/// An integer count within `[lo, hi]`.
pub fn count(field: &str, v: u64, lo: u64, hi: u64) -> Result<u64> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(Error::config(field, format!("must be in [{lo}, {hi}], got {v}")))
    }
}

/// A signed integer within `[lo, hi]` (`unit` for the message).
pub fn int_within(field: &str, v: i64, lo: i64, hi: i64, unit: &str) -> Result<i64> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(Error::config(field, format!("must be in [{lo}, {hi}]{}, got {v}", unit_suffix(unit))))
    }
}

/// Most deadline misses in a row a run may allow (as `RigEnv`'s
/// `max_misses`): beyond it the stop is off in all but name.
pub const MAX_MISSES: u64 = 100_000;

fn unit_suffix(unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    }
}

/// Longest run or wait any option may ask for, s (a week): beyond it a
/// number is a typo, not a plan.
pub const MAX_SECONDS: f64 = 7.0 * 24.0 * 3600.0;
