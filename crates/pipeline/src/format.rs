//! Number formatting of the report's tables and the JSON they are read from, in one place.

use std::path::Path;

/// `v` to `digits` decimals, a dash where it is not finite.
pub fn f(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "—".into()
    }
}

/// As [`f`], a dash where there is no value.
pub fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| f(v, digits))
}

/// `v ± e`, or `v` alone where the error is not finite.
pub fn pm(v: f64, e: f64, digits: usize) -> String {
    if e.is_finite() {
        format!("{} ± {}", f(v, digits), f(e, digits))
    } else {
        f(v, digits)
    }
}

/// A JSON file, if it exists and parses.
pub fn json(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_that_are_not_finite_are_dashes() {
        assert_eq!(f(1.23456, 2), "1.23");
        assert_eq!(f(f64::NAN, 2), "—");
        assert_eq!(opt(None, 1), "—");
        assert_eq!(pm(5.0, 0.25, 2), "5.00 ± 0.25");
        assert_eq!(pm(5.0, f64::NAN, 1), "5.0");
    }
}
