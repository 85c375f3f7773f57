//! The reference optimiser: SGD with momentum, weight decay, per-epoch exponential learning-rate
//! decay and gradient clipping by value (ref §4.2, §11.5).

use burn::optim::decay::WeightDecayConfig;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::momentum::MomentumConfig;
use burn::optim::{ModuleOptimizer, SgdConfig};
use serde::{Deserialize, Serialize};

/// Optimiser settings. `Default` = reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimConfig {
    /// Initial learning rate (ref §4.2). Default 0.01.
    pub learning_rate: f64,
    /// Momentum, PyTorch semantics `v = μ·v + g` (dampening 0). Default 0.98.
    pub momentum: f64,
    /// L2 weight decay on all parameters (ref §4.2 "applied to all parameters"). Default 1e-3.
    pub weight_decay: f32,
    /// Learning-rate factor applied at the end of every epoch e ≥ 1 (ref §4.2: 0.1^(1/60), ×0.1
    /// every 60 epochs). Default 0.962.
    pub lr_decay_per_epoch: f64,
    /// Gradient clipping by value, per element (`clip_grad_value_(params, 100)`, ref §4.2).
    /// Default 100.
    pub clip_value: f32,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            learning_rate: 0.01,
            momentum: 0.98,
            weight_decay: 1e-3,
            lr_decay_per_epoch: 0.1f64.powf(1.0 / 60.0),
            clip_value: 100.0,
        }
    }
}

impl OptimConfig {
    /// burn's SGD config for these settings. burn's momentum defaults to a dampening of 0.1;
    /// PyTorch's (the reference's) is 0, so it is set explicitly.
    pub fn sgd(&self) -> SgdConfig {
        SgdConfig::new()
            .with_momentum(Some(MomentumConfig::new().with_momentum(self.momentum).with_dampening(0.0)))
            .with_weight_decay(Some(WeightDecayConfig::new(self.weight_decay)))
            .with_gradient_clipping(Some(GradientClippingConfig::Value(self.clip_value)))
    }

    /// The optimiser (clipping included: only `SgdConfig::init` attaches it).
    pub fn init(&self) -> ModuleOptimizer {
        self.sgd().init()
    }

    /// Learning rate during epoch `epoch` (0-based). The reference multiplies the rate at the end
    /// of epoch e when e is a key of `lr_decays = {1, …, 249}`, so epochs 0 and 1 run at the base
    /// rate and epoch e ≥ 1 at base·γ^(e−1).
    pub fn lr_at_epoch(&self, epoch: usize) -> f64 {
        self.learning_rate * self.lr_decay_per_epoch.powi(epoch.saturating_sub(1) as i32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule() {
        let o = OptimConfig::default();
        assert_eq!(o.lr_at_epoch(0), 0.01);
        assert_eq!(o.lr_at_epoch(1), 0.01);
        assert!((o.lr_at_epoch(61) - 0.001).abs() < 1e-12);
        assert!((o.lr_at_epoch(249) / 0.01 - 0.1f64.powf(248.0 / 60.0)).abs() < 1e-12);
    }
}
