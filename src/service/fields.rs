//! What a text or integer field of a request may hold, checked before anything is stored, so
//! that both backends answer the same: PostgreSQL's `text` cannot hold a NUL character and
//! its `bigint` ends at `i64::MAX`, where SQLite would store the first and wrap the second.
//! A field outside these rules is a 422 `invalid_field` naming the field, on either backend.
//!
//! Two kinds of text (decision): a **line** (names, labels, a bridge's reason) is one line of
//! printable characters; **free text** (notes, a bridge's detail) may also hold line breaks
//! and tabs. Neither may hold any other control character (`char::is_control`: C0, DEL, C1),
//! NUL among them. Lengths are counted in characters.

use crate::service::error::{ServiceError, ServiceResult};

/// The code of every problem raised here.
pub const INVALID_FIELD: &str = "invalid_field";

/// The largest count a report may carry: counts are stored as signed 64-bit integers
/// (`bigint` on PostgreSQL, `INTEGER` on SQLite). `openapi.yaml` states the same maximum.
pub const MAX_COUNT: u64 = i64::MAX as u64;

fn invalid(detail: String) -> ServiceError {
    ServiceError::invalid(INVALID_FIELD, detail)
}

fn is_line_char(c: char) -> bool {
    !c.is_control()
}

fn is_text_char(c: char) -> bool {
    matches!(c, '\n' | '\r' | '\t') || !c.is_control()
}

/// A name or label: trimmed, 1 to `max` printable characters on one line.
pub fn label(value: &str, field: &str, max: usize) -> ServiceResult<String> {
    let v = value.trim();
    if v.is_empty() || v.chars().count() > max || !v.chars().all(is_line_char) {
        return Err(invalid(format!(
            "{field} must be 1 to {max} printable characters."
        )));
    }
    Ok(v.to_string())
}

/// One line as given (not trimmed): at most `max` printable characters, none a control
/// character.
pub fn line(value: &str, field: &str, max: usize) -> ServiceResult<()> {
    if value.chars().count() > max || !value.chars().all(is_line_char) {
        return Err(invalid(format!(
            "{field} must be one line of at most {max} printable characters (no control characters such as NUL)."
        )));
    }
    Ok(())
}

/// Free text as given: at most `max` characters, line breaks and tabs allowed, no other
/// control character.
pub fn text(value: &str, field: &str, max: usize) -> ServiceResult<()> {
    if value.chars().count() > max || !value.chars().all(is_text_char) {
        return Err(invalid(format!(
            "{field} must be at most {max} characters of text; line breaks and tabs are allowed, other control characters (such as NUL) are not."
        )));
    }
    Ok(())
}

/// [`line`] or [`text`] of an optional field.
pub fn optional(
    value: Option<&str>,
    check: fn(&str, &str, usize) -> ServiceResult<()>,
    field: &str,
    max: usize,
) -> ServiceResult<()> {
    value.map_or(Ok(()), |v| check(v, field, max))
}

/// A count of a report: at most [`MAX_COUNT`].
pub fn count(value: Option<u64>, field: &str) -> ServiceResult<()> {
    match value {
        Some(v) if v > MAX_COUNT => Err(invalid(format!(
            "{field} must be an integer from 0 to {MAX_COUNT}."
        ))),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_text_refuse_control_characters() {
        assert_eq!(label("  Clinic A ", "name", 100).unwrap(), "Clinic A");
        assert!(label("   ", "name", 100).is_err());
        assert!(label("a\u{0}b", "name", 100).is_err());
        assert!(label(&"x".repeat(101), "name", 100).is_err());
        assert!(line("start_mismatch", "reason", 200).is_ok());
        assert!(line("", "reason", 200).is_ok());
        assert!(line("a\nb", "reason", 200).is_err());
        assert!(line("a\u{7f}", "reason", 200).is_err());
        assert!(text("two\nlines\tand a tab\r\n", "notes", 2000).is_ok());
        for bad in ["nul \u{0}", "bell \u{7}", "escape \u{1b}[0m", "c1 \u{85}"] {
            assert!(text(bad, "notes", 2000).is_err(), "{bad:?}");
        }
        assert!(text(&"é".repeat(2000), "notes", 2000).is_ok());
        assert!(text(&"é".repeat(2001), "notes", 2000).is_err());
    }

    #[test]
    fn counts_end_where_a_signed_64_bit_integer_does() {
        assert!(count(Some(i64::MAX as u64), "missed_cycles").is_ok());
        assert!(count(Some(i64::MAX as u64 + 1), "missed_cycles").is_err());
        assert!(count(Some(u64::MAX), "krc_missed_answers").is_err());
        assert!(count(None, "missed_cycles").is_ok());
    }
}
