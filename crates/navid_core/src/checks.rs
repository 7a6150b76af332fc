//! Field-by-field checks for configuration structs: each failure names the field, the value as
//! given and the rule, so a node can report the full parameter key (`tsdf.voxel_m`) instead of
//! a group name and a dump of the whole struct.

use std::fmt::Display;

/// One field that broke its rule.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {rule}")]
pub struct FieldError {
    /// The field's dotted path within the checked struct (`voxel_m`, `recovery.wait_s`).
    pub field: String,
    pub value: String,
    pub rule: String,
}

impl FieldError {
    pub fn new(field: impl Into<String>, value: impl Display, rule: impl Into<String>) -> Self {
        FieldError { field: field.into(), value: value.to_string(), rule: rule.into() }
    }

    /// The same error for the struct nested at `group` (`voxel_m` → `tsdf.voxel_m`).
    pub fn within(mut self, group: &str) -> Self {
        if !group.is_empty() {
            self.field = format!("{group}.{}", self.field);
        }
        self
    }
}

/// `Err` unless `ok`.
pub fn check(ok: bool, field: &str, value: impl Display, rule: impl Into<String>) -> Result<(), FieldError> {
    if ok {
        Ok(())
    } else {
        Err(FieldError::new(field, value, rule))
    }
}

/// `value` within `[low, high]`; NaN never is. `unit` (may be empty) follows the upper bound,
/// with any note on the bounds: `m (above z_min_m)`.
pub fn within(field: &str, value: f64, low: f64, high: f64, unit: &str) -> Result<(), FieldError> {
    let unit = if unit.is_empty() { String::new() } else { format!(" {unit}") };
    check((low..=high).contains(&value), field, value, format!("must be from {low} to {high}{unit}"))
}

/// An integer count within `[low, high]`.
pub fn count_within(field: &str, value: usize, low: usize, high: usize) -> Result<(), FieldError> {
    check((low..=high).contains(&value), field, value, format!("must be from {low} to {high}"))
}

/// What an array of `cells` elements of `bytes_each` would need, at most `limit_bytes`.
pub fn memory_within(
    field: &str,
    value: impl Display,
    cells: f64,
    bytes_each: f64,
    limit_bytes: f64,
) -> Result<(), FieldError> {
    let need = cells * bytes_each;
    check(
        need <= limit_bytes,
        field,
        value,
        format!(
            "would need {:.1} GiB for {cells:.3e} cells (the bound is {:.1} GiB)",
            need / 1_073_741_824.0,
            limit_bytes / 1_073_741_824.0
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_nested_field_value_and_rule() {
        let e = within("voxel_m", f64::NAN, 0.005, 1.0, "m").unwrap_err().within("tsdf");
        assert_eq!(e.to_string(), "tsdf.voxel_m = NaN: must be from 0.005 to 1 m");
        assert_eq!(within("gain", 7.0, 0.0, 1.0, "").unwrap_err().rule, "must be from 0 to 1");
        assert!(within("voxel_m", 0.05, 0.005, 1.0, "m").is_ok());
        let m = memory_within("half_extent_m", 1e3, 1e12, 8.0, 1_073_741_824.0).unwrap_err();
        assert!(m.rule.contains("7450.6 GiB"), "{m}");
        assert!(count_within("stride", 0, 1, 8).is_err());
    }
}
