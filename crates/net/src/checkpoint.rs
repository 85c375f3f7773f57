//! Checkpoints: the weights as burnpack (`<stem>.bpk`) and, beside them, the model config as
//! JSON (`<stem>.json`) — weights and config are separate files (ARCHITECTURE.md §4).
//!
//! Kernel points are not in the weights: they are a deterministic function of the config (seed
//! included), so the config file is enough to rebuild them.

use std::path::{Path, PathBuf};

use burn::module::Module;
use serde::{Deserialize, Serialize};

use crate::config::NetConfig;
use crate::error::{NetError, Result};
use crate::model::SogmNet;

/// Version of the checkpoint layout this crate writes and reads.
pub const CHECKPOINT_VERSION: u32 = 2;

/// The JSON file next to the weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// [`CHECKPOINT_VERSION`] at save time.
    pub format_version: u32,
    /// `foresee-net` crate version at save time.
    pub crate_version: String,
    /// The full model config.
    pub config: NetConfig,
    /// SHA-256 of the weights file, checked on load (absent in checkpoints written before
    /// digests were kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_sha256: Option<String>,
}

fn paths(stem: &Path) -> (PathBuf, PathBuf) {
    (stem.with_extension("bpk"), stem.with_extension("json"))
}

/// Saves `model` as `<stem>.bpk` + `<stem>.json` (any extension of `stem` is replaced): the
/// weights first, then the config with the weights' digest.
pub fn save_checkpoint(model: &SogmNet, stem: &Path) -> Result<()> {
    let (bpk, json) = paths(stem);
    model.clone().save_file(&bpk).map_err(|e| NetError::Record { path: bpk.clone(), message: e.to_string() })?;
    let digest = foresee_io::digest::sha256_file(&bpk).map_err(|source| NetError::Io { path: bpk.clone(), source })?;
    let meta = CheckpointMeta {
        format_version: CHECKPOINT_VERSION,
        crate_version: env!("CARGO_PKG_VERSION").into(),
        config: model.config.clone(),
        weights_sha256: Some(digest),
    };
    let text =
        serde_json::to_string_pretty(&meta).map_err(|source| NetError::Metadata { path: json.clone(), source })?;
    std::fs::write(&json, text).map_err(|source| NetError::Io { path: json.clone(), source })
}

/// Reads the metadata of a checkpoint.
pub fn read_meta(stem: &Path) -> Result<CheckpointMeta> {
    let (_, json) = paths(stem);
    let text = std::fs::read_to_string(&json).map_err(|source| NetError::Io { path: json.clone(), source })?;
    serde_json::from_str(&text).map_err(|source| NetError::Metadata { path: json, source })
}

/// Loads a checkpoint into `model`, refusing one written for another preset, config or format
/// version ([`NetError::CheckpointMismatch`] names both).
pub fn load_checkpoint(model: SogmNet, stem: &Path) -> Result<SogmNet> {
    let (bpk, json) = paths(stem);
    let meta = read_meta(stem)?;
    let expected = &model.config;
    let mismatch = |detail: String| NetError::CheckpointMismatch {
        path: json.clone(),
        found_preset: meta.config.preset.clone(),
        found_version: meta.format_version,
        expected_preset: expected.preset.clone(),
        expected_version: CHECKPOINT_VERSION,
        detail,
    };
    if meta.format_version != CHECKPOINT_VERSION || meta.config.preset != expected.preset {
        return Err(mismatch(String::new()));
    }
    if &meta.config != expected {
        return Err(mismatch(": same preset name, different config".into()));
    }
    if let Some(expected) = &meta.weights_sha256 {
        let found =
            foresee_io::digest::sha256_file(&bpk).map_err(|source| NetError::Io { path: bpk.clone(), source })?;
        if &found != expected {
            return Err(NetError::Corrupt { path: bpk, expected: expected.clone(), found });
        }
    }
    model.try_load_file(&bpk).map_err(|e| NetError::Record { path: bpk, message: e.to_string() })
}
