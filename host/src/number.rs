//! Number parsing shared by the command line and the link's specs
//! (`--faults`), so that neither depends on the other.

/// A finite number. Rust's float parser accepts `nan` and `inf`; these are
/// refused.
pub fn parse_finite(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let value: f64 = t.parse().map_err(|_| format!("'{t}' is not a number"))?;
    if value.is_finite() {
        Ok(value)
    } else {
        Err(format!("'{t}' is not a finite number"))
    }
}
