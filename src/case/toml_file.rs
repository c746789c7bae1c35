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

pub fn parse<T: DeserializeOwned>(text: &str, sets: &[String]) -> Result<T> {
    let mut doc: toml::Table = text.parse().map_err(|e: toml::de::Error| anyhow!("{}", e.message()))?;
    for set in sets {
        apply(&mut doc, set)?;
    }
    T::deserialize(doc).map_err(|e| anyhow!("{}", e.message()))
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
}
