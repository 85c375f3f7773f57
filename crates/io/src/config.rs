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
