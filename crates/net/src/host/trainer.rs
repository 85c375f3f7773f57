//! A training run on the host engine: the weights, the batch-norm running statistics, the SGD
//! velocities and the weight average stay on the host from step to step, and are written into
//! burn's model, optimiser and average only where they are read (validation, checkpoints).
//!
//! Per step this saves the copy of the weights out of burn, the gradients' way back in, burn's
//! optimiser step and the average's update (about 25 ms of a 250 ms step on 2 cores). The
//! arithmetic is burn's: [`crate::optim::OptimConfig::sgd`] (clipping by value, then L2 weight
//! decay `w·λ + g`, then momentum `v = g + μ·v` without dampening, `w ← w − lr·v`) and
//! [`crate::average::WeightAverage`] over every float, running statistics included. The
//! checkpoint format is burn's too: the velocities go into a `ModuleOptimizer` through its
//! public API (a first momentum step stores its gradient as the velocity, so a step of rate 0
//! with the velocities as gradients stores them exactly), and come back out of one (a step of
//! rate 1 with momentum 1 and zero gradients moves a zero weight to `−v`, exactly).

use std::collections::HashMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::momentum::MomentumConfig;
use burn::optim::{GradientsParams, ModuleOptimizer, SgdConfig};
use burn::prelude::*;
use rand::Rng;

use super::{HostNet, LossValues, StepInput};
use crate::average::WeightAverage;
use crate::error::Result;
use crate::loss::LossConfig;
use crate::model::SogmNet;
use crate::optim::OptimConfig;

/// The host-resident state of a training run.
#[derive(Debug)]
pub struct HostTrainer {
    net: HostNet,
    /// Per trained tensor (in [`HostNet::params`] order), its velocity; empty before its first
    /// step.
    velocity: Vec<Vec<f32>>,
    optim: OptimConfig,
    /// The weight average's decay and, per tensor (all of them, in the same order), its values.
    average: Option<(f64, Vec<Vec<f32>>)>,
}

/// Every float of a module with its id, in visiting order.
fn floats<M: Module>(m: &M) -> Vec<(ParamId, Vec<f32>)> {
    struct All(Vec<(ParamId, Vec<f32>)>);
    impl ModuleVisitor for All {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0.push((p.id, p.val().into_data().iter::<f32>().collect()));
        }
    }
    let mut all = All(Vec::new());
    m.visit(&mut all);
    all.0
}

/// Replaces the floats whose ids are keys of the map (shapes kept).
struct SetById<'a>(&'a HashMap<ParamId, Vec<f32>>);

impl ModuleMapper for SetById<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(v) = self.0.get(&param.id) else { return param };
        let v = v.clone();
        param.map(|t| {
            let (shape, device, grad) = (t.shape(), t.device(), t.is_require_grad());
            let t: Tensor<D> = Tensor::from_data(TensorData::new(v, shape), &device);
            if grad { t.require_grad() } else { t }
        })
    }
}

/// `GradientsParams` of the given values on `device`.
fn gradients(values: &HashMap<ParamId, (Vec<usize>, Vec<f32>)>, device: &Device) -> GradientsParams {
    let mut grads = GradientsParams::new();
    for (id, (dims, v)) in values {
        match dims[..] {
            [n] => grads.register::<1>(*id, Tensor::from_data(TensorData::new(v.clone(), [n]), device)),
            [r, c] => grads.register::<2>(*id, Tensor::from_data(TensorData::new(v.clone(), [r, c]), device)),
            _ => unreachable!("the network's parameters are vectors and matrices"),
        }
    }
    grads
}

impl HostTrainer {
    /// Takes over a run from burn's objects: `model`'s weights and statistics, `optim`'s
    /// velocities, `average`'s values. `device` is the model's device without autodiff.
    pub fn new(
        model: &SogmNet,
        optim: &ModuleOptimizer,
        average: Option<&WeightAverage>,
        cfg: &OptimConfig,
        device: &Device,
    ) -> Self {
        let mut net = HostNet::new(model);
        let trained: Vec<(ParamId, Vec<usize>)> =
            net.params().iter().filter(|p| p.trainable).map(|p| (p.id, p.dims.clone())).collect();
        // the velocities: a step of rate 1, momentum 1, no decay, zero gradients, from zero
        // weights leaves −v in each weight
        let ids: HashMap<ParamId, Vec<f32>> =
            trained.iter().map(|(id, d)| (*id, vec![0.0; d.iter().product()])).collect();
        let zero = model.clone().map(&mut SetById(&ids));
        let zeros: HashMap<ParamId, (Vec<usize>, Vec<f32>)> =
            trained.iter().map(|(id, d)| (*id, (d.clone(), vec![0.0; d.iter().product()]))).collect();
        let mut reader = SgdConfig::new()
            .with_momentum(Some(MomentumConfig::new().with_momentum(1.0).with_dampening(0.0)))
            .init()
            .load_record(optim.to_record());
        let stepped = reader.step(1.0, zero, gradients(&zeros, device));
        // (a tensor without state gets a zero velocity, which steps exactly as no state does:
        // g + 0·μ = g)
        let moved: HashMap<ParamId, Vec<f32>> = floats(&stepped).into_iter().collect();
        let velocity = trained
            .iter()
            .map(|(id, _)| moved.get(id).map(|v| v.iter().map(|x| -x).collect()).unwrap_or_default())
            .collect();
        // the average, paired with the model by visiting order (a resumed average has ids of
        // its own)
        let average = average.map(|a| {
            let by_id: HashMap<ParamId, Vec<f32>> = floats(model)
                .into_iter()
                .map(|(id, _)| id)
                .zip(floats(a.model()).into_iter().map(|(_, v)| v))
                .collect();
            let values =
                net.params().iter().map(|p| by_id.get(&p.id).cloned().unwrap_or_else(|| p.w.clone())).collect();
            (a.decay(), values)
        });
        Self { net, velocity, optim: cfg.clone(), average }
    }

    /// One optimiser step at rate `lr`, the `n`-th (1-based, for the average's decay). A
    /// non-finite total loss changes nothing (the caller reports it).
    pub fn step(
        &mut self,
        input: &StepInput<'_>,
        loss: &LossConfig,
        lr: f64,
        rng: &mut impl Rng,
        n: u64,
    ) -> Result<LossValues> {
        self.net.zero_gradients();
        let values = self.net.step(input, loss, rng)?;
        if !values.total.is_finite() {
            return Ok(values);
        }
        let (clip, wd, mu, lr) =
            (self.optim.clip_value, self.optim.weight_decay, self.optim.momentum as f32, lr as f32);
        let mut k = 0;
        for p in self.net.params() {
            if !p.trainable {
                continue;
            }
            let v = &mut self.velocity[k];
            k += 1;
            let first = v.is_empty();
            if first {
                v.resize(p.w.len(), 0.0);
            }
            for ((w, &g), vel) in p.w.iter_mut().zip(&p.g).zip(v.iter_mut()) {
                let g = *w * wd + g.clamp(-clip, clip);
                *vel = if first { g } else { g + *vel * mu };
                *w -= *vel * lr;
            }
        }
        self.net.refresh();
        if let Some((decay, avg)) = &mut self.average {
            let d = decay.min((1.0 + n as f64) / (10.0 + n as f64));
            let (d, e) = (d as f32, (1.0 - d) as f32);
            for (a, p) in avg.iter_mut().zip(self.net.params()) {
                for (a, &w) in a.iter_mut().zip(&p.w) {
                    *a = *a * d + w * e;
                }
            }
        }
        Ok(values)
    }

    /// Writes the run's state into burn's objects: the weights and statistics into `model`
    /// (returned), the velocities into `optim`, the average into `average`.
    pub fn write(
        &mut self,
        model: SogmNet,
        optim: &mut ModuleOptimizer,
        average: Option<&mut WeightAverage>,
        device: &Device,
    ) -> SogmNet {
        let model = self.net.write(model, true);
        // a first momentum step stores its gradient as the velocity; at rate 0 the weights
        // stay as they are
        let trained: Vec<(ParamId, Vec<usize>)> =
            self.net.params().iter().filter(|p| p.trainable).map(|p| (p.id, p.dims.clone())).collect();
        let values: HashMap<ParamId, (Vec<usize>, Vec<f32>)> = trained
            .into_iter()
            .zip(&self.velocity)
            .filter(|(_, v)| !v.is_empty())
            .map(|((id, d), v)| (id, (d, v.clone())))
            .collect();
        let mut writer = SgdConfig::new()
            .with_momentum(Some(MomentumConfig::new().with_momentum(self.optim.momentum).with_dampening(0.0)))
            .init();
        let _ = writer.step(0.0, model.clone(), gradients(&values, device));
        *optim = self.optim.init().load_record(writer.to_record());
        if let (Some(avg), Some((decay, vals))) = (average, &self.average) {
            let by_id: HashMap<ParamId, Vec<f32>> =
                self.net.params().iter().map(|p| p.id).zip(vals.iter().cloned()).collect();
            *avg = WeightAverage::resume(*decay, model.valid().map(&mut SetById(&by_id)));
        }
        model
    }
}
