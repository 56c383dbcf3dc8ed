//! Number formatting shared by the console log, the Markdown tables and the CSV.

use crate::support::Metrics;

/// A time per step: µs below a millisecond, else ms; "—" when there is none.
pub fn fmt_time(seconds: f64) -> String {
    if !seconds.is_finite() {
        "—".into()
    } else if seconds < 1e-3 {
        format!("{:.1} µs", seconds * 1e6)
    } else {
        format!("{:.2} ms", seconds * 1e3)
    }
}

/// An error in three significant digits; NaN and zero spelled out.
pub fn fmt_err(v: f32) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.2e}")
    }
}

/// A ratio of two times, e.g. `2.31`; "—" when either is missing.
pub fn fmt_ratio(r: f64) -> String {
    if r.is_finite() {
        format!("{r:.2}")
    } else {
        "—".into()
    }
}

/// ` **NaN,exploded**` after an error, or nothing when the run has no failure flag.
pub fn flag_suffix(m: &Metrics) -> String {
    let f = m.flags();
    if f.is_empty() {
        String::new()
    } else {
        format!(" **{f}**")
    }
}

/// An optional metric in the CSV: empty when absent.
pub fn opt(v: Option<f32>) -> String {
    v.map_or(String::new(), |x| format!("{x:.6e}"))
}
