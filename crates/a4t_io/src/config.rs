//! TOML configuration files: one error type and one loader for the generator's, the
//! training runs' and the detector's configurations.
//!
//! A file may start from another with `base = "other.toml"` (a path relative to the
//! file), the way detectron2's `_BASE_` works: the base's table is loaded first (its own
//! `base` too, at most [`MAX_BASE_DEPTH`] deep, cycles refused) and the file's keys
//! override it key by key, tables merging recursively. An ablation is then the few keys
//! it changes.

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// What is wrong with a configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read or parsed (TOML syntax, unknown key, wrong type); the
    /// reason is the parser's, which names the key and line.
    #[error("{path}: {reason}")]
    File {
        /// The file (or the name of the text source).
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A value parses but cannot be used.
    #[error("{source_name}: `{key}` {reason}")]
    Value {
        /// Where the configuration came from (a file, a checkpoint, "command line",
        /// "built-in defaults").
        source_name: String,
        /// The dotted key, e.g. `optim.lr` or `camera.elevation_deg`.
        key: String,
        /// Why it is rejected.
        reason: String,
    },
}

impl ConfigError {
    /// A [`ConfigError::Value`] for `key` of `source_name`.
    pub fn value(source_name: &str, key: &str, reason: impl Into<String>) -> Self {
        Self::Value {
            source_name: source_name.into(),
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Bases deeper than this are refused (a real chain has one or two).
pub const MAX_BASE_DEPTH: usize = 8;

/// Reads `path` (with its `base` chain merged in) into `T`; errors name the file.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let table = load_table(path)?;
    toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::File {
            path: path.to_path_buf(),
            reason: parser_message(&e),
        })
}

/// Parses TOML text into `T`; `source_name` names it in errors. A `base` key needs a
/// file to be relative to: use [`load_toml`].
pub fn parse_toml<T: DeserializeOwned>(text: &str, source_name: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::File {
        path: source_name.into(),
        reason: parser_message(&e),
    })
}

/// The TOML table of `path` with its `base` chain merged in (the file's own keys win).
pub fn load_table(path: &Path) -> Result<toml::Table, ConfigError> {
    load_with_bases(path, &mut Vec::new())
}

fn parser_message(e: &toml::de::Error) -> String {
    e.to_string().trim_end().to_string()
}

fn load_with_bases(path: &Path, chain: &mut Vec<PathBuf>) -> Result<toml::Table, ConfigError> {
    let file_err = |reason: String| ConfigError::File {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| file_err(e.to_string()))?;
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| file_err(parser_message(&e)))?;
    let Some(base) = table.remove("base") else {
        return Ok(table);
    };
    let Some(base) = base.as_str() else {
        return Err(file_err(
            "`base` must be a file name, e.g. base = \"affordance.toml\"".into(),
        ));
    };
    let base_path = path.parent().unwrap_or(Path::new(".")).join(base);
    let key = std::fs::canonicalize(&base_path).unwrap_or(base_path.clone());
    chain.push(std::fs::canonicalize(path).unwrap_or(path.to_path_buf()));
    if chain.contains(&key) {
        return Err(file_err(format!(
            "`base = \"{base}\"` leads back to this file (a cycle)"
        )));
    }
    if chain.len() > MAX_BASE_DEPTH {
        return Err(file_err(format!("more than {MAX_BASE_DEPTH} bases deep")));
    }
    let mut merged = load_with_bases(&base_path, chain)?;
    merge_tables(&mut merged, table);
    Ok(merged)
}

/// Overrides `base` with `over`, key by key; tables (inline ones too) merge recursively.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Demo {
        name: String,
        inner: Inner,
    }

    #[derive(Debug, serde::Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        a: i64,
        b: i64,
    }

    #[test]
    fn test_base_chain_merges_key_by_key_and_cycles_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| std::fs::write(dir.path().join(name), text).unwrap();
        write("base.toml", "name = \"base\"\n[inner]\na = 1\nb = 2\n");
        write("mid.toml", "base = \"base.toml\"\n[inner]\nb = 3\n");
        write("top.toml", "base = \"mid.toml\"\nname = \"top\"\n");
        let top: Demo = load_toml(&dir.path().join("top.toml")).unwrap();
        assert_eq!(
            top,
            Demo {
                name: "top".into(),
                inner: Inner { a: 1, b: 3 }
            }
        );
        write("loop_a.toml", "base = \"loop_b.toml\"\n");
        write("loop_b.toml", "base = \"loop_a.toml\"\n");
        let e = load_toml::<Demo>(&dir.path().join("loop_a.toml")).unwrap_err();
        assert!(e.to_string().contains("a cycle"), "{e}");
        write("typo.toml", "base = \"base.toml\"\n[inner]\nc = 1\n");
        let e = load_toml::<Demo>(&dir.path().join("typo.toml")).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("typo.toml") && text.contains("`c`"), "{text}");
    }

    #[test]
    fn test_text_errors_name_the_source_and_values_the_key() {
        let e = parse_toml::<Demo>("name = 3", "command line").unwrap_err();
        assert!(e.to_string().starts_with("command line: "), "{e}");
        let v = ConfigError::value("synth.toml", "camera.elevation_deg", "must be in (0, 90)");
        assert_eq!(
            v.to_string(),
            "synth.toml: `camera.elevation_deg` must be in (0, 90)"
        );
    }
}
