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
    let digest = foresee_io::digest::sha256_file(&bpk).map_err(|cause| NetError::Io { path: bpk.clone(), cause })?;
    let meta = CheckpointMeta {
        format_version: CHECKPOINT_VERSION,
        crate_version: env!("CARGO_PKG_VERSION").into(),
        config: model.config.clone(),
        weights_sha256: Some(digest),
    };
    let text = serde_json::to_string_pretty(&meta).map_err(|cause| NetError::Metadata { path: json.clone(), cause })?;
    std::fs::write(&json, text).map_err(|cause| NetError::Io { path: json.clone(), cause })
}

/// Reads the metadata of a checkpoint.
pub fn read_meta(stem: &Path) -> Result<CheckpointMeta> {
    let (_, json) = paths(stem);
    let text = std::fs::read_to_string(&json).map_err(|cause| NetError::Io { path: json.clone(), cause })?;
    serde_json::from_str(&text).map_err(|cause| NetError::Metadata { path: json, cause })
}

/// The detail of a same-preset mismatch: the first differing field (a dotted path) with its
/// value on both sides, each cut to 80 characters (a whole config is kilobytes of TOML).
fn config_difference(found: &NetConfig, expected: &NetConfig) -> String {
    let cut =
        |s: String| if s.chars().count() > 80 { format!("{}…", s.chars().take(80).collect::<String>()) } else { s };
    match (toml::Value::try_from(found), toml::Value::try_from(expected)) {
        (Ok(a), Ok(b)) => match foresee_io::config::first_difference(&a, &b) {
            Some((field, f, e)) => {
                format!(": same preset name, but `{field}` is {} in the checkpoint and {} here", cut(f), cut(e))
            }
            None => ": same preset name, different config".into(),
        },
        _ => ": same preset name, different config".into(),
    }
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
        return Err(mismatch(config_difference(&meta.config, expected)));
    }
    if let Some(expected) = &meta.weights_sha256 {
        let found = foresee_io::digest::sha256_file(&bpk).map_err(|cause| NetError::Io { path: bpk.clone(), cause })?;
        if &found != expected {
            return Err(NetError::Corrupt { path: bpk, expected: expected.clone(), found });
        }
    }
    model.try_load_file(&bpk).map_err(|e| NetError::Record { path: bpk, message: e.to_string() })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::device::ComputeDevice;

    fn ids(model: &SogmNet) -> Vec<u64> {
        struct Ids(Vec<u64>);
        impl burn::module::ModuleVisitor for Ids {
            fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<burn::prelude::Tensor<D>>) {
                self.0.push(p.id.val());
            }
        }
        let mut v = Ids(Vec::new());
        model.visit(&mut v);
        v.0
    }

    #[test]
    fn the_same_seed_gives_the_same_checkpoint_bytes_and_distinct_ids() {
        let cfg = NetConfig::tiny();
        let device = ComputeDevice::Cpu.burn().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (cfg.init(&device).unwrap(), cfg.init(&device).unwrap());
        save_checkpoint(&a, &dir.path().join("a")).unwrap();
        save_checkpoint(&b, &dir.path().join("b")).unwrap();
        let read = |n: &str| std::fs::read(dir.path().join(n)).unwrap();
        assert!(read("a.bpk") == read("b.bpk"), "parameter and running-statistics ids are seeded");
        // every parameter and running statistic has its own id, and a loaded model keeps them
        let mut all = ids(&a);
        let n = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), n);
        let loaded = load_checkpoint(cfg.init(&device).unwrap(), &dir.path().join("a")).unwrap();
        assert_eq!(ids(&loaded), ids(&a));
        // another seed, other ids
        let other = NetConfig { seed: cfg.seed + 1, ..cfg.clone() }.init(&device).unwrap();
        assert!(ids(&other).iter().zip(ids(&a)).all(|(x, y)| *x != y));
    }

    #[test]
    fn flipped_weight_bytes_are_refused_naming_the_file() {
        let cfg = NetConfig::tiny();
        let device = ComputeDevice::Cpu.burn().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("m");
        save_checkpoint(&cfg.init(&device).unwrap(), &stem).unwrap();
        let mut w = std::fs::read(stem.with_extension("bpk")).unwrap();
        let k = w.len() - 100;
        w[k] ^= 1;
        std::fs::write(stem.with_extension("bpk"), &w).unwrap();
        let err = load_checkpoint(cfg.init(&device).unwrap(), &stem).unwrap_err();
        assert!(matches!(err, NetError::Corrupt { .. }), "{err}");
        assert!(err.to_string().contains("m.bpk"), "{err}");
    }

    #[test]
    fn a_same_preset_mismatch_names_the_first_differing_field_in_one_short_line() {
        let cfg = NetConfig::tiny();
        let device = ComputeDevice::Cpu.burn().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let stem = dir.path().join("m");
        save_checkpoint(&cfg.init(&device).unwrap(), &stem).unwrap();
        let mut other = cfg.clone();
        other.backbone.leaky_relu_slope = 0.2;
        let err = load_checkpoint(other.init(&device).unwrap(), &stem).unwrap_err().to_string();
        assert!(err.contains("`backbone.leaky_relu_slope` is 0.1 in the checkpoint and 0.2 here"), "{err}");
        assert!(err.len() < 400 && !err.contains('\n'), "{} bytes: {err}", err.len());
    }
}
