//! Where a key is in a scenario file, and messages that help: the line of a dotted key from the
//! TOML parser's spans (tables, arrays of tables, dotted keys and inline tables alike), and
//! serde's "unknown field" turned into a "did you mean" suggestion (Levenshtein distance,
//! `strsim`).

use toml::de::{DeTable, DeValue};

/// 1-based line of byte `offset` in `text`.
pub(super) fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The line of dotted key `key` in `text` (`time.dt`, `probe.2.position`,
/// `stimulus.0.region.radius`), or of the deepest part of it that the file has (a section
/// without the key: its header). `None` if the file has none of it or does not parse.
pub(super) fn key_line(text: &str, key: &str) -> Option<usize> {
    let doc = DeTable::parse(text).ok()?;
    let mut table: &DeTable = doc.get_ref();
    let mut best: Option<usize> = None;
    let mut parts = key.split('.').peekable();
    while let Some(part) = parts.next() {
        let Some((k, v)) = table.get_key_value(part) else {
            break;
        };
        best = Some(k.span().start);
        let mut value: &DeValue = v.get_ref();
        if let DeValue::Array(entries) = value {
            let Some(index) = parts.peek().and_then(|i| i.parse::<usize>().ok()) else {
                break;
            };
            parts.next();
            let Some(entry) = entries.get(index) else {
                break;
            };
            best = Some(entry.span().start);
            value = entry.get_ref();
        }
        match value {
            DeValue::Table(t) => table = t,
            _ => break,
        }
    }
    best.map(|offset| line_of_offset(text, offset))
}

/// Turns serde's "unknown field `x`, expected one of `a`, `b`" into a message with a
/// suggestion (the closest valid key within a third of its length, at least 2 edits).
pub(super) fn improve_message(message: &str) -> String {
    let first = message.lines().next().unwrap_or(message).trim();
    if let Some(rest) = first.strip_prefix("unknown field `") {
        if let Some((field, tail)) = rest.split_once('`') {
            let expected: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
            let best = expected
                .iter()
                .map(|e| (strsim::levenshtein(field, e), *e))
                .min()
                .filter(|(d, _)| *d <= 2.max(field.len() / 3));
            return match best {
                Some((_, e)) => format!(
                    "unknown key `{field}`; did you mean `{e}`? (valid keys: {})",
                    expected.join(", ")
                ),
                None => format!(
                    "unknown key `{field}` (valid keys: {})",
                    expected.join(", ")
                ),
            };
        }
    }
    if let Some(rest) = first.strip_prefix("unknown variant `") {
        return format!("unknown value `{rest}");
    }
    first.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Goal: the line of a key wherever TOML lets it be written: a table, an array-of-tables
    /// entry, an inline table, a dotted key; the section header for a key the file leaves at
    /// its default.
    #[test]
    fn keys_are_found_in_every_toml_form() {
        let text = "[time]\ndt = 0.1\n\n[[probe]]\nname = \"a\"\n[[probe]]\nname = \"b\"\nposition = [1.0, 2.0]\n\n[[stimulus]]\nregion = { shape = \"disc\", radius = 2.0 }\n\n[mesh]\nsize.x = 1\n";
        assert_eq!(key_line(text, "time.dt"), Some(2));
        assert_eq!(key_line(text, "time.t_end"), Some(1));
        assert_eq!(key_line(text, "probe.1"), Some(6));
        assert_eq!(key_line(text, "probe.1.position"), Some(8));
        assert_eq!(key_line(text, "stimulus.0.region.radius"), Some(11));
        assert_eq!(key_line(text, "mesh.size"), Some(14));
        assert_eq!(key_line(text, "tips.every"), None);
        assert_eq!(key_line("not [toml", "a"), None);
    }
}
