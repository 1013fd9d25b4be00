//! `--set key.path=value` overrides, applied to the TOML document before it is parsed.

use std::path::Path;

use crate::SimError;

/// Applies `key.path=value` assignments to the TOML document. Path segments name tables or, as numbers, entries
/// of arrays (`pairs.0.a=20`); the value is read as a TOML value (`0.02`, `[12, 50, 12]`, `"fluid"`), and as a
/// bare string when it is not one (`integrator.kind=groot-warren`). Missing tables are created, so that a whole
/// section can be given from the command line; unknown keys are then rejected like any other.
pub fn apply_overrides(text: &str, path: &Path, overrides: &[String]) -> Result<String, SimError> {
    if overrides.is_empty() {
        return Ok(text.to_string());
    }
    let mut doc: toml_edit::DocumentMut =
        text.parse()
            .map_err(|e: toml_edit::TomlError| SimError::Parse {
                file: path.to_path_buf(),
                message: e.to_string(),
            })?;
    for assignment in overrides {
        let fail = |message: String| SimError::Override {
            assignment: assignment.clone(),
            message,
        };
        let (key, raw) = assignment
            .split_once('=')
            .ok_or_else(|| fail("expected key.path=value".into()))?;
        let segments: Vec<&str> = key.trim().split('.').collect();
        if segments.iter().any(|s| s.trim().is_empty()) {
            return Err(fail("empty segment in the key path".into()));
        }
        assign(doc.as_item_mut(), &segments, parse_value(raw.trim()), "").map_err(fail)?;
    }
    Ok(doc.to_string())
}

/// Sets `segments` below `item` (reached by the path `here`) to `value`.
fn assign(
    item: &mut toml_edit::Item,
    segments: &[&str],
    value: toml_edit::Value,
    here: &str,
) -> Result<(), String> {
    let Some((&seg, rest)) = segments.split_first() else {
        return Ok(());
    };
    let path = if here.is_empty() {
        seg.to_string()
    } else {
        format!("{here}.{seg}")
    };
    let Ok(idx) = seg.parse::<usize>() else {
        let table = item
            .as_table_like_mut()
            .ok_or_else(|| format!("{here} is not a table"))?;
        return assign_key(table, seg, rest, value, &path);
    };
    let missing = |len: usize| format!("{here} has {len} entries, no entry {idx}");
    if let Some(tables) = item.as_array_of_tables_mut() {
        let len = tables.len();
        let table = tables.get_mut(idx).ok_or_else(|| missing(len))?;
        let Some((&next, rest)) = rest.split_first() else {
            return Err(format!("{path} is a table; set one of its keys"));
        };
        return assign_key(table, next, rest, value, &format!("{path}.{next}"));
    }
    let array = item
        .as_array_mut()
        .ok_or_else(|| format!("{here} is not an array"))?;
    if !rest.is_empty() {
        return Err(format!("{path} is a plain value, it has no keys"));
    }
    if idx >= array.len() {
        return Err(missing(array.len()));
    }
    array.replace(idx, value);
    Ok(())
}

fn assign_key(
    table: &mut dyn toml_edit::TableLike,
    key: &str,
    rest: &[&str],
    value: toml_edit::Value,
    path: &str,
) -> Result<(), String> {
    if rest.is_empty() {
        table.insert(key, toml_edit::Item::Value(value));
        return Ok(());
    }
    assign(
        table.entry(key).or_insert(toml_edit::table()),
        rest,
        value,
        path,
    )
}

fn parse_value(raw: &str) -> toml_edit::Value {
    raw.parse::<toml_edit::Value>()
        .unwrap_or_else(|_| toml_edit::Value::from(raw))
}
