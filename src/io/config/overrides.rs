//! `--set section.key=value` overrides, applied to the parsed document before it is typed;
//! array-of-table entries are addressed by index (`--set stimulus.0.value=0.8`).

use super::ConfigError;

/// Parses a `--set` value as TOML (number, bool, array, inline table), else as a string.
fn parse_override_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}

/// Applies `section.key=value` to a parsed document.
///
/// # Errors
/// A [`ConfigError`] naming the override when it is malformed or addresses a missing entry.
pub fn apply_override(doc: &mut toml::Table, assignment: &str) -> Result<(), ConfigError> {
    let set_err = |m: String| ConfigError {
        file: "--set".into(),
        line: None,
        key: None,
        message: m,
    };
    let (path, raw) = assignment.split_once('=').ok_or_else(|| {
        set_err(format!(
            "`{assignment}` is not of the form section.key=value"
        ))
    })?;
    let parts: Vec<&str> = path.trim().split('.').collect();
    if parts.len() < 2 || parts.iter().any(|p| p.is_empty()) {
        return Err(set_err(format!("`{path}` is not a section.key path")));
    }
    let value = parse_override_value(raw.trim());
    let mut table = doc;
    let mut i = 0;
    while i < parts.len() - 1 {
        let part = parts[i];
        let indexed = parts[i + 1].parse::<usize>().is_ok();
        if indexed && !matches!(table.get(part), Some(toml::Value::Array(_))) {
            let list = parts[..=i].join(".");
            return Err(set_err(format!(
                "`{path}`: the scenario has no `[[{list}]]` entries to change: add them to the file (--set changes the entries of a list, it cannot create them)"
            )));
        }
        let entry = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = match entry {
            toml::Value::Table(t) => t,
            toml::Value::Array(a) => {
                i += 1;
                let idx: usize = parts[i].parse().map_err(|_| {
                    set_err(format!(
                        "`{part}` is a list: address an entry as {part}.N.key"
                    ))
                })?;
                let len = a.len();
                match a.get_mut(idx) {
                    Some(toml::Value::Table(t)) => t,
                    _ => {
                        return Err(set_err(format!(
                            "`{part}` has {len} entries, no entry {idx}"
                        )))
                    }
                }
            }
            _ => {
                return Err(set_err(format!(
                    "`{part}` in `{path}` is a value, not a section"
                )))
            }
        };
        i += 1;
    }
    if i != parts.len() - 1 {
        return Err(set_err(format!("`{path}` names a list entry, not a key")));
    }
    table.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}
