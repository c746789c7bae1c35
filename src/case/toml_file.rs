//! TOML read into typed structs with unknown keys refused, and
//! `--set key=value` overrides applied before validation.
use std::path::Path;

use anyhow::{anyhow, bail, Context as _, Result};
use serde::de::DeserializeOwned;

/// Reads `path`, applies `sets` (each `dotted.key=value`, the value a TOML
/// literal or else a string), and deserialises.
pub fn load<T: DeserializeOwned>(path: &Path, sets: &[String]) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read case file {}", path.display()))?;
    parse(&text, sets).with_context(|| format!("case file {}", path.display()))
}

/// Parses `text` with `sets` applied. Errors name the line, column and key
/// of what the file says (a value a `--set` replaced is named as such).
pub fn parse<T: DeserializeOwned>(text: &str, sets: &[String]) -> Result<T> {
    let mut doc: toml::Table = text.parse().map_err(|e: toml::de::Error| anyhow!("{}", located(text, &e, None)))?;
    for set in sets {
        apply(&mut doc, set)?;
    }
    let merged = match serde_path_to_error::deserialize::<_, T>(doc) {
        Ok(value) => return Ok(value),
        Err(e) => e,
    };
    let key = merged.path().to_string();
    let from_set = sets.iter().find(|s| s.split_once('=').is_some_and(|(k, _)| key_matches(&key, k.trim())));
    if let Some(set) = from_set {
        bail!("`{key}` (from --set `{set}`): {}", nonempty(merged.inner().message()));
    }
    // The same failure in the file alone carries its position.
    if let Err(e) = serde_path_to_error::deserialize::<_, T>(toml::Deserializer::new(text)) {
        if e.path().to_string() == key {
            bail!("{}", located(text, e.inner(), Some(&key)));
        }
    }
    let at = if key == "." { String::new() } else { format!("`{key}`: ") };
    bail!("{at}{}", nonempty(merged.inner().message()))
}

/// Whether the serde path `key` (`fluid[0].lo`) is the `--set` key `set`
/// (`fluid.0.lo`) or lies under it.
fn key_matches(key: &str, set: &str) -> bool {
    let key = key.replace('[', ".").replace(']', "");
    key == set || key.starts_with(&format!("{set}."))
}

fn nonempty(message: &str) -> &str {
    if message.trim().is_empty() {
        "the file ends in the middle of a value or table header"
    } else {
        message
    }
}

/// `line L, column C` (and the key) of a parser error, with the line's text.
fn located(text: &str, e: &toml::de::Error, key: Option<&str>) -> String {
    let message = nonempty(e.message());
    let Some(span) = e.span() else {
        return key.map_or(message.to_string(), |k| format!("`{k}`: {message}"));
    };
    let start = span.start.min(text.len());
    let line = text[..start].matches('\n').count() + 1;
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let column = text[line_start..start].chars().count() + 1;
    let shown = text[line_start..].lines().next().unwrap_or("").trim_end();
    let key = key.map_or(String::new(), |k| format!(" (`{k}`)"));
    format!("line {line}, column {column}{key}: {message}\n    {line} | {shown}")
}

fn apply(doc: &mut toml::Table, set: &str) -> Result<()> {
    let (key, raw) =
        set.split_once('=').ok_or_else(|| anyhow!("--set `{set}`: expected key=value, e.g. --set dx=0.005"))?;
    let value = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = key.trim().split('.').collect();
    let (last, path) = parts.split_last().expect("split yields one part");
    // Walk tables by name and arrays (of tables) by index, creating tables.
    let mut node = doc;
    let mut walked = String::new();
    let mut parts = path.iter().peekable();
    while let Some(part) = parts.next() {
        walked = if walked.is_empty() { part.to_string() } else { format!("{walked}.{part}") };
        let entry = node.entry(part.to_string()).or_insert_with(|| toml::Value::Table(Default::default()));
        node = match entry {
            toml::Value::Table(t) => t,
            toml::Value::Array(items) => {
                let index = parts.next().and_then(|i| i.parse::<usize>().ok()).ok_or_else(|| {
                    anyhow!("--set `{set}`: `{walked}` is a list; name an element, e.g. {walked}.0.<key>")
                })?;
                let len = items.len();
                match items.get_mut(index) {
                    Some(toml::Value::Table(t)) => t,
                    Some(_) => bail!("--set `{set}`: `{walked}.{index}` is not a table"),
                    None => bail!("--set `{set}`: `{walked}` has {len} element(s), no index {index}"),
                }
            }
            _ => bail!("--set `{set}`: `{walked}` is not a table"),
        };
    }
    node.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Case {
        dx: f64,
        name: String,
        block: Block,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Block {
        hi: Vec<f64>,
    }

    const TEXT: &str = "dx = 0.01\nname = \"a\"\n[block]\nhi = [1.0, 2.0]\n";

    #[test]
    fn overrides_replace_values_at_any_depth() {
        let sets = ["dx=0.005".to_string(), "block.hi=[3.0, 4.0]".into(), "name=tank".into()];
        let c: Case = parse(TEXT, &sets).unwrap();
        assert_eq!(c.dx, 0.005);
        assert_eq!(c.block.hi, vec![3.0, 4.0]);
        assert_eq!(c.name, "tank");
    }

    #[test]
    fn overrides_reach_into_lists_of_tables() {
        let text = "[[fluid]]\nhi = [1.0]\n[[fluid]]\nhi = [2.0]\n";
        let t: toml::Table = parse(text, &["fluid.1.hi=[5.0]".into()]).unwrap();
        assert_eq!(t["fluid"][1]["hi"][0].as_float(), Some(5.0));
        let e = parse::<toml::Table>(text, &["fluid.hi=[5.0]".into()]).unwrap_err().to_string();
        assert!(e.contains("name an element"), "{e}");
        let e = parse::<toml::Table>(text, &["fluid.7.hi=[5.0]".into()]).unwrap_err().to_string();
        assert!(e.contains("no index 7"), "{e}");
    }

    #[test]
    fn unknown_and_missing_keys_are_named() {
        let e = parse::<Case>(TEXT, &["dxx=1".into()]).unwrap_err().to_string();
        assert!(e.contains("unknown field `dxx`"), "{e}");
        let e = parse::<Case>("dx = 1.0\nname = \"a\"\n", &[]).unwrap_err().to_string();
        assert!(e.contains("missing field `block`"), "{e}");
        let e = parse::<Case>(TEXT, &["dx".into()]).unwrap_err().to_string();
        assert!(e.contains("key=value"), "{e}");
    }

    #[test]
    fn errors_name_the_line_column_and_key() {
        let err = |text: &str, sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            parse::<Case>(text, &sets).unwrap_err().to_string()
        };
        let e = err("dx = 0.01\nname = \"a\"\n[block]\nhi = [1.0, \"x\"]\n", &[]);
        assert!(e.starts_with("line 4, column 12 (`block.hi[1]`): invalid type"), "{e}");
        assert!(e.contains("4 | hi = [1.0, \"x\"]"), "{e}");
        let e = err("dx = 0.01\nname = \"a\"\n[block]\nhj = [1.0]\n", &[]);
        assert!(e.starts_with("line 4, column 1 (`block.hj`): unknown field `hj`"), "{e}");
        let e = err("dx = 0.01\nname =", &[]);
        assert!(e.starts_with("line 2, column 7: the file ends in the middle of a value"), "{e}");
        let e = err(TEXT, &["block.hi=3"]);
        assert!(e.starts_with("`block.hi` (from --set `block.hi=3`): invalid type"), "{e}");
    }
}
