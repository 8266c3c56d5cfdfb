//! Physical ranges of the command-line numbers and the finiteness gate on outputs.
//!
//! Every number a user types is checked where it is read against a range wide enough for any
//! damper (a lab specimen to a bridge bearing) and narrow enough that the law's arithmetic stays
//! finite: the force F = Pi_SD p_ref R^2 (p / p_ref)^alpha Phi_u z stays far below f64's
//! 1.8e308 N for every value inside them. Outputs are checked again before they are written
//! (`finite_fields`), so an unforeseen overflow refuses instead of writing `inf` or `NaN`.

use dem::resolve::short;
use serde::Serialize;

/// Design pressure, MPa: 1 kPa to 1 GPa.
pub const PRESSURE_MPA: (f64, f64) = (1e-3, 1e3);
/// Sphere radius, mm: 0.1 mm to 10 m.
pub const RADIUS_MM: (f64, f64) = (0.1, 1e4);
/// Stroke amplitude, mm: 1 um to 10 m.
pub const AMPLITUDE_MM: (f64, f64) = (1e-3, 1e4);
/// Loading frequency, Hz: one cycle in three hours to 1 kHz.
pub const FREQ_HZ: (f64, f64) = (1e-4, 1e3);

/// A message with every overlong token cut: a 50 MB value in a file must not be echoed whole
/// to the terminal. A run of more than 120 non-blank characters keeps its first 60 and last 20,
/// with the count of those left out between them.
pub fn shorten(msg: &str) -> String {
    const LONG: usize = 120;
    let mut out = String::with_capacity(msg.len().min(4096));
    let mut token = String::new();
    let flush = |token: &mut String, out: &mut String| {
        let n = token.chars().count();
        if n > LONG {
            let head: String = token.chars().take(60).collect();
            let tail: String = token.chars().skip(n - 20).collect();
            out.push_str(&format!("{head}[... {} characters ...]{tail}", n - 80));
        } else {
            out.push_str(token);
        }
        token.clear();
    };
    for c in msg.chars() {
        if c.is_whitespace() {
            flush(&mut token, &mut out);
            out.push(c);
        } else {
            token.push(c);
        }
    }
    flush(&mut token, &mut out);
    out
}

/// `v` if it lies in `[lo, hi]`, else an error naming the flag, the range and the unit.
pub fn in_range(flag: &str, v: f64, (lo, hi): (f64, f64), unit: &str) -> Result<f64, String> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(format!(
            "{flag} {}: give a value in [{}, {}] {unit}",
            short(v),
            short(lo),
            short(hi)
        ))
    }
}

/// The fields of `value` that are not finite numbers (serde_json writes NaN and inf as null),
/// by their path, e.g. `[2].f_max_pos_kn`.
pub fn non_finite_fields(value: &(impl Serialize + ?Sized)) -> Vec<String> {
    fn walk(v: &serde_json::Value, path: String, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Null => out.push(path),
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(x, format!("{path}[{i}]"), out);
                }
            }
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    walk(x, format!("{path}.{k}"), out);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    match serde_json::to_value(value) {
        Ok(v) => walk(&v, String::new(), &mut out),
        Err(e) => out.push(format!("(not serializable: {e})")),
    }
    out
}

/// Refuse an output with a non-finite number: names the first fields and says what to change.
pub fn finite_fields(what: &str, value: &(impl Serialize + ?Sized)) -> Result<(), String> {
    let bad = non_finite_fields(value);
    if bad.is_empty() {
        return Ok(());
    }
    Err(format!(
        "{what}: not written: {} {} not finite ({}): the law's parameters or the design point \
         are outside any physical range; check law.json and --p-mpa, --radius-mm, \
         --amplitudes-mm",
        bad.len(),
        if bad.len() == 1 {
            "value is"
        } else {
            "values are"
        },
        bad.iter().take(3).cloned().collect::<Vec<_>>().join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_messages() {
        assert_eq!(in_range("--p-mpa", 2.0, PRESSURE_MPA, "MPa"), Ok(2.0));
        let e = in_range("--radius-mm", 1e300, RADIUS_MM, "mm").unwrap_err();
        assert!(e.contains("1e300") && e.contains("[0.1, 10000] mm"), "{e}");
        assert!(in_range("--freq-hz", f64::NAN, FREQ_HZ, "Hz").is_err());
        assert_eq!(short(1e308), "1e308");
        assert_eq!(short(0.5), "0.5");
    }

    #[test]
    fn long_values_are_cut_in_messages() {
        let m = format!("beta = \"{}\": not a number", "x".repeat(1_000_000));
        let s = shorten(&m);
        assert!(s.len() < 200, "{}", s.len());
        assert!(s.starts_with("beta = \"xxx") && s.contains("[... 999923 characters ...]"));
        assert!(s.ends_with(": not a number"));
        assert_eq!(shorten("a short message"), "a short message");
    }

    #[test]
    fn non_finite_fields_are_found_by_path() {
        #[derive(Serialize)]
        struct Row {
            a: f64,
            b: f64,
        }
        let rows = vec![
            Row { a: 1.0, b: 2.0 },
            Row {
                a: f64::INFINITY,
                b: f64::NAN,
            },
        ];
        assert_eq!(non_finite_fields(&rows), vec!["[1].a", "[1].b"]);
        assert!(finite_fields("export", &rows)
            .unwrap_err()
            .contains("2 values are"));
        assert!(finite_fields("export", &rows[..1]).is_ok());
    }
}
