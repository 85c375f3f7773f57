//! The reference optimiser: SGD with momentum, weight decay, per-epoch exponential learning-rate
//! decay and gradient clipping by value (ref §4.2, §11.5).

use burn::optim::decay::WeightDecayConfig;
use burn::optim::grad_clipping::GradientClippingConfig;
use burn::optim::momentum::MomentumConfig;
use burn::optim::{ModuleOptimizer, SgdConfig};
use serde::{Deserialize, Serialize};

/// Optimiser settings. `Default` = reference.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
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
    /// Linear learning-rate warm-up: step s (0-based) runs at (s + 1) / warmup_steps of the
    /// scheduled rate until it reaches it. Default 0 (none, as the reference).
    pub warmup_steps: u64,
    /// Decay of an exponential moving average of the weights (see
    /// [`crate::average::WeightAverage`]), validated and saved as the model; the trained
    /// weights are kept for resumption as `model_train`. In (0, 1), e.g. 0.995. Default none
    /// (the reference: the model is the last weights).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ema_decay: Option<f64>,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            learning_rate: 0.01,
            momentum: 0.98,
            weight_decay: 1e-3,
            lr_decay_per_epoch: 0.1f64.powf(1.0 / 60.0),
            clip_value: 100.0,
            warmup_steps: 0,
            ema_decay: None,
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

    /// Learning rate of global step `step` (0-based) in epoch `epoch`: the epoch's rate, times
    /// the warm-up factor while it lasts.
    pub fn lr_at(&self, epoch: usize, step: u64) -> f64 {
        let base = self.lr_at_epoch(epoch);
        if self.warmup_steps == 0 {
            return base;
        }
        base * ((step + 1) as f64 / self.warmup_steps as f64).min(1.0)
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
        assert_eq!(o.lr_at(3, 7), o.lr_at_epoch(3));
    }

    #[test]
    fn warm_up_is_linear_then_the_schedule() {
        let o = OptimConfig { warmup_steps: 4, ..OptimConfig::default() };
        let lrs: Vec<f64> = (0..6).map(|s| o.lr_at(0, s)).collect();
        assert_eq!(lrs, [0.0025, 0.005, 0.0075, 0.01, 0.01, 0.01]);
        // a warm-up longer than an epoch scales the next epoch's decayed rate
        let long = OptimConfig { warmup_steps: 10, ..OptimConfig::default() };
        assert!((long.lr_at(2, 4) - 0.5 * long.lr_at_epoch(2)).abs() < 1e-15);
    }
}
