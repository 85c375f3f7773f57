//! The training configuration (written beside the checkpoints as `train_config.toml`) and the
//! training state saved with every checkpoint (`train_state.json`).

use serde::{Deserialize, Serialize};

use crate::config::NetConfig;
use crate::data::{DataConfig, DataError, DataResult};
use crate::loss::LossConfig;
use crate::optim::OptimConfig;
use crate::sampler::{SamplerConfig, SamplerState};

/// Everything a training run needs besides the data paths. `Default` = the reference
/// schedule (ref §4.2) on the `cpu` network; a partial TOML file fills the rest from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Seed of the sampler, the augmentation and the loss's random negatives (the network
    /// has its own, `net.seed`). Default 1.
    pub seed: u64,
    /// Epochs (ref §4.2 `max_epoch`). Default 250.
    pub epochs: usize,
    /// Optimiser steps per epoch (ref §4.2 `epoch_steps`). Default 500.
    pub steps_per_epoch: usize,
    /// Most level-0 points per batch: frames are packed until the next would exceed it (ref
    /// §4.2 `batch_limit`, calibrated there to 6 frames on average). Default 100 000.
    pub batch_points: usize,
    /// Most frames per batch. Default 12.
    pub max_batch_frames: usize,
    /// Save a checkpoint every this many epochs, and after the last (ref §4.2
    /// `checkpoint_gap`). Default 40.
    pub checkpoint_every: usize,
    /// Validation frames evaluated at the end of every epoch, evenly spread over the
    /// validation sessions (ref §4.2 `validation_size`). Default 15.
    pub val_frames: usize,
    /// Batches the producer thread may prepare ahead. Default 2.
    pub prefetch: usize,
    /// The network.
    pub net: NetConfig,
    /// The optimiser.
    pub optim: OptimConfig,
    /// The losses.
    pub loss: LossConfig,
    /// Example making.
    pub data: DataConfig,
    /// Frame sampling.
    pub sampler: SamplerConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            epochs: 250,
            steps_per_epoch: 500,
            batch_points: 100_000,
            max_batch_frames: 12,
            checkpoint_every: 40,
            val_frames: 15,
            prefetch: 2,
            net: NetConfig::cpu(),
            optim: OptimConfig::default(),
            loss: LossConfig::default(),
            data: DataConfig::default(),
            sampler: SamplerConfig::default(),
        }
    }
}

impl TrainConfig {
    /// Checks every option and the network.
    pub fn validate(&self) -> DataResult<()> {
        self.net.validate()?;
        self.data.validate(&self.net)?;
        let positive = [
            ("epochs", self.epochs),
            ("steps_per_epoch", self.steps_per_epoch),
            ("batch_points", self.batch_points),
            ("max_batch_frames", self.max_batch_frames),
            ("checkpoint_every", self.checkpoint_every),
        ];
        for (field, v) in positive {
            if v == 0 {
                return Err(DataError::Option { field, reason: "must be ≥ 1".into() });
            }
        }
        if let Some(d) = self.optim.ema_decay
            && !(d > 0.0 && d < 1.0)
        {
            return Err(DataError::Option { field: "optim.ema_decay", reason: format!("{d} is not in (0, 1)") });
        }
        if self.sampler.session_frames == Some(0) {
            return Err(DataError::Option { field: "sampler.session_frames", reason: "must be ≥ 1".into() });
        }
        Ok(())
    }

    /// Parses a TOML file's text (partial: missing fields keep their defaults).
    pub fn from_toml(text: &str, path: &std::path::Path) -> DataResult<Self> {
        toml::from_str(text).map_err(|e| DataError::BadFile { path: path.into(), reason: e.to_string() })
    }

    /// The TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}

/// Where a run stands; saved with each checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainState {
    /// The epoch in progress (or the next one when `step_in_epoch` is 0).
    pub epoch: usize,
    /// Steps done in that epoch.
    pub step_in_epoch: usize,
    /// Steps done in total.
    pub global_step: u64,
    /// The sampler state for the next batch.
    pub sampler: SamplerState,
    /// SHA-256 of every other file of the checkpoint, by file name: a resumed run checks that
    /// the weights and optimiser it loads are the ones this state was saved with.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub files: std::collections::BTreeMap<String, String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn session_frames_round_trips_and_zero_is_refused() {
        let path = std::path::Path::new("train_config.toml");
        let plain = TrainConfig::default().to_toml();
        assert!(!plain.contains("session_frames"), "unset stays out of the file: {plain}");
        let mut cfg = TrainConfig::default();
        cfg.sampler.session_frames = Some(150);
        let back = TrainConfig::from_toml(&cfg.to_toml(), path).unwrap();
        assert_eq!(back.sampler.session_frames, Some(150));
        assert_eq!(TrainConfig::from_toml(&plain, path).unwrap().sampler.session_frames, None);
        assert!(back.validate().is_ok());
        cfg.sampler.session_frames = Some(0);
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("session_frames"), "{e}");
    }
}
