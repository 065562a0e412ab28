//! A tiny JSON value and pretty printer, for the frame plan ([`crate::plan::FramePlan::to_json`])
//! and the files the examples write (`plan.json`, `metrics.json`, the benchmark's results).
//! The crate has no serde dependency, and these files need nothing more than this; it uses
//! only `std`, so it is part of the feature-free core.

use std::fmt::Write as _;

/// A JSON value. Objects keep their insertion order, so the files read in a stable order.
#[derive(Clone, Debug, PartialEq)]
pub enum Json {
    Null,
    Bool(bool),
    /// Written with Rust's shortest round-trip formatting; NaN and infinities become `null`
    /// (JSON has no representation for them).
    Num(f64),
    /// Exact for every integer (an f64 would round above 2^53).
    Int(i128),
    Str(String),
    Array(Vec<Json>),
    Object(Vec<(String, Json)>),
}

impl Json {
    /// An object from `(key, value)` pairs.
    pub fn object<K: Into<String>>(fields: impl IntoIterator<Item = (K, Json)>) -> Json {
        Json::Object(fields.into_iter().map(|(k, v)| (k.into(), v)).collect())
    }

    pub fn str(s: impl Into<String>) -> Json {
        Json::Str(s.into())
    }

    pub fn uint(v: impl Into<u64>) -> Json {
        Json::Int(i128::from(v.into()))
    }

    /// An f32 by its shortest decimal form (1e-4, not 9.999999747378752e-5 as the widened f64
    /// would print).
    pub fn f32(v: f32) -> Json {
        Json::Num(format!("{v}").parse::<f64>().unwrap_or(f64::NAN))
    }

    /// Pretty-printed with two-space indentation and a final newline.
    pub fn to_pretty(&self) -> String {
        let mut out = String::new();
        self.write(&mut out, 0);
        out.push('\n');
        out
    }

    fn write(&self, out: &mut String, indent: usize) {
        match self {
            Json::Null => out.push_str("null"),
            Json::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
            Json::Num(v) if v.is_finite() => {
                // `{:?}` is the shortest representation that parses back to the same f64 and
                // always has a digit after a `.` or an exponent, both valid JSON; `1e-7` style
                // exponents are valid too.
                let _ = write!(out, "{v:?}");
            }
            Json::Num(_) => out.push_str("null"),
            Json::Int(v) => {
                let _ = write!(out, "{v}");
            }
            Json::Str(s) => write_string(out, s),
            Json::Array(items) if items.is_empty() => out.push_str("[]"),
            Json::Array(items) => {
                // Arrays of plain numbers stay on one line: per-layer lists read better so.
                if items
                    .iter()
                    .all(|i| matches!(i, Json::Num(_) | Json::Int(_) | Json::Null))
                {
                    out.push('[');
                    for (k, item) in items.iter().enumerate() {
                        if k > 0 {
                            out.push_str(", ");
                        }
                        item.write(out, indent);
                    }
                    out.push(']');
                    return;
                }
                out.push_str("[\n");
                for (k, item) in items.iter().enumerate() {
                    push_indent(out, indent + 1);
                    item.write(out, indent + 1);
                    out.push_str(if k + 1 < items.len() { ",\n" } else { "\n" });
                }
                push_indent(out, indent);
                out.push(']');
            }
            Json::Object(fields) if fields.is_empty() => out.push_str("{}"),
            Json::Object(fields) => {
                out.push_str("{\n");
                for (k, (key, value)) in fields.iter().enumerate() {
                    push_indent(out, indent + 1);
                    write_string(out, key);
                    out.push_str(": ");
                    value.write(out, indent + 1);
                    out.push_str(if k + 1 < fields.len() { ",\n" } else { "\n" });
                }
                push_indent(out, indent);
                out.push('}');
            }
        }
    }
}

fn push_indent(out: &mut String, level: usize) {
    for _ in 0..level {
        out.push_str("  ");
    }
}

/// A JSON string literal: `"` and `\` escaped, control characters as `\n`-style or `\u00XX`
/// escapes; everything else (valid UTF-8 already) verbatim.
fn write_string(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_and_non_finite_numbers() {
        let v = Json::object([
            ("s", Json::str("a\"b\\c\nd\u{1}é")),
            ("nan", Json::Num(f64::NAN)),
            ("inf", Json::Num(f64::INFINITY)),
            ("x", Json::Num(0.1)),
            ("big", Json::Int(u64::MAX as i128)),
            ("list", Json::Array(vec![Json::Int(1), Json::Null])),
            ("empty", Json::Array(vec![])),
        ]);
        let text = v.to_pretty();
        assert!(text.contains(r#""s": "a\"b\\c\nd\u0001é""#), "{text}");
        assert!(
            text.contains("\"nan\": null") && text.contains("\"inf\": null"),
            "{text}"
        );
        assert!(text.contains("\"x\": 0.1"), "{text}");
        assert!(text.contains("\"big\": 18446744073709551615"), "{text}");
        assert!(
            text.contains("\"list\": [1, null]") && text.contains("\"empty\": []"),
            "{text}"
        );
    }
}
