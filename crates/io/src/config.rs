//! Configuration files: TOML whose sections mirror the crates. Unknown fields are errors
//! (each config struct uses `deny_unknown_fields`), and every error names the file, the
//! line and the field.

use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// Why a configuration cannot be loaded or written.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error (in the message, not a `source()`, so that a printed error chain
        /// names it once).
        cause: std::io::Error,
    },
    /// The TOML is invalid or does not match the configuration (unknown field, wrong type…).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// toml's message, which names the line, column and key.
        message: String,
    },
    /// The configuration cannot be written as TOML.
    #[error("cannot serialize configuration: {0}")]
    Serialize(String),
}

/// The first key (a dotted path, keys in sorted order) where two TOML values differ, with
/// both values as TOML text (`(absent)` for a missing key): what an error names when a
/// stored configuration is not the one asked for.
pub fn first_difference(a: &toml::Value, b: &toml::Value) -> Option<(String, String, String)> {
    difference_at("", a, b)
}

fn difference_at(at: &str, a: &toml::Value, b: &toml::Value) -> Option<(String, String, String)> {
    let show = |v: Option<&toml::Value>| v.map_or_else(|| "(absent)".to_string(), |v| v.to_string());
    match (a, b) {
        (toml::Value::Table(x), toml::Value::Table(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| {
                let path = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => difference_at(&path, u, v),
                    (u, v) => Some((path, show(u), show(v))),
                }
            })
        }
        _ if a == b => None,
        _ => Some((at.to_string(), a.to_string(), b.to_string())),
    }
}

/// Parses a configuration from TOML text; `path` names the source in errors.
pub fn parse_toml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse { path: path.to_path_buf(), message: e.to_string() })
}

/// Loads a configuration file.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Io { path: path.to_path_buf(), cause })?;
    parse_toml(&text, path)
}

/// Formats a configuration as TOML.
pub fn to_toml_string<T: Serialize>(config: &T) -> Result<String, ConfigError> {
    toml::to_string_pretty(config).map_err(|e| ConfigError::Serialize(e.to_string()))
}

/// Writes a configuration next to a run's outputs (atomically).
pub fn save_toml<T: Serialize>(path: &Path, config: &T) -> Result<(), ConfigError> {
    let text = to_toml_string(config)?;
    crate::atomic::write_bytes_atomic(path, text.as_bytes())
        .map_err(|cause| ConfigError::Io { path: path.to_path_buf(), cause })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[test]
    fn first_difference_names_the_dotted_key_and_both_values() {
        let a: toml::Value = toml::from_str("x = 1\n[b]\nc = 2.5\nd = \"z\"\n").unwrap();
        assert_eq!(first_difference(&a, &a), None);
        let b: toml::Value = toml::from_str("x = 1\n[b]\nc = 3.5\nd = \"y\"\n").unwrap();
        assert_eq!(first_difference(&a, &b), Some(("b.c".into(), "2.5".into(), "3.5".into())));
        let c: toml::Value = toml::from_str("x = 1\n[b]\nc = 2.5\n").unwrap();
        assert_eq!(first_difference(&a, &c), Some(("b.d".into(), "\"z\"".into(), "(absent)".into())));
    }

    #[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        range_m: f64,
        beams: u32,
    }

    #[derive(Debug, Default, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Outer {
        lidar: Inner,
    }

    #[test]
    fn unknown_fields_and_types_are_named() {
        let err = parse_toml::<Outer>("[lidar]\nrange_m = 3.0\nbeems = 4\n", Path::new("c.toml")).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("c.toml:"), "{msg}");
        assert!(msg.contains("beems"), "{msg}");
        let err = parse_toml::<Outer>("[lidar]\nbeams = \"many\"\n", Path::new("c.toml")).unwrap_err();
        assert!(err.to_string().contains("line 2"), "{err}");
    }

    #[test]
    fn round_trip_and_defaults() {
        let c: Outer = parse_toml("[lidar]\nbeams = 32\n", Path::new("c.toml")).unwrap();
        assert_eq!(c, Outer { lidar: Inner { range_m: 0.0, beams: 32 } });
        let text = to_toml_string(&c).unwrap();
        assert_eq!(parse_toml::<Outer>(&text, Path::new("x")).unwrap(), c);
    }
}
