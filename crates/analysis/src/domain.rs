//! Value parsers for command-line options with a domain: clap rejects a value outside it before any work
//! starts, naming the option (`invalid value 'nan' for '--offset <OFFSET>': not a finite number`).

fn number(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("`{s}` is not a number"))
}

/// Any finite number.
pub fn finite(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err("not a finite number".into())
    }
}

/// A finite number above zero.
pub fn positive(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be above 0, got {v}"))
    }
}

/// A fraction strictly between 0 and 1.
pub fn open_fraction(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.0 && v < 1.0 {
        Ok(v)
    } else {
        Err(format!("must lie strictly between 0 and 1, got {v}"))
    }
}

/// A fraction above 0, at most 1.
pub fn fraction(s: &str) -> Result<f64, String> {
    let v = finite(s)?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("must lie in (0, 1], got {v}"))
    }
}

/// A number of blocks for a standard error: at least 2 (one block has no spread).
pub fn blocks(s: &str) -> Result<usize, String> {
    let v: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    if v >= 2 {
        Ok(v)
    } else {
        Err(format!(
            "must be at least 2 (a standard error needs two blocks), got {v}"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_outside_their_domain_are_named() {
        assert!(finite("nan").is_err() && finite("inf").is_err() && finite("-3.5") == Ok(-3.5));
        assert!(positive("0").is_err() && positive("1e-9") == Ok(1e-9));
        assert!(
            open_fraction("1").is_err()
                && open_fraction("-1").is_err()
                && open_fraction("0.05") == Ok(0.05)
        );
        assert!(fraction("1") == Ok(1.0) && fraction("0").is_err());
        assert!(
            blocks("0").is_err()
                && blocks("1").is_err()
                && blocks("-2").is_err()
                && blocks("10") == Ok(10)
        );
        assert!(finite("x").unwrap_err().contains("not a number"));
    }
}
