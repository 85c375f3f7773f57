//! The host training engine: one training step of a [`SogmNet`] (forward in training mode,
//! the three losses, the gradient of every parameter) on plain `f32` rows, with hand-written
//! backward kernels.
//!
//! Why: burn's autodiff on its CPU backend records a graph of a few thousand small tensor
//! operations per step (each 2D convolution is a gather, a product, a five-operation batch
//! norm and an activation, 40 times over for the propagation chain), and its dispatch, its
//! temporaries and its generic backward kernels cost several times the arithmetic
//! (`examples/train_bench.rs` measures both engines on the same batches).
//!
//! One model definition, one checkpoint format: the engine copies the weights of the
//! [`SogmNet`] at every step ([`HostNet::new`]), returns the gradients keyed by the model's
//! parameter ids ([`HostNet::gradients`]) for burn's optimizer to apply, and updates the
//! batch-norm running statistics of the model as burn's training forward does. SGD, clipping,
//! weight decay, the optimizer state, checkpoints and the CUDA path stay burn's.
//!
//! What it computes is what [`SogmNet::forward`] and [`crate::loss::sogm_loss`] compute, to
//! float rounding: the tests compare every parameter's gradient with burn's autodiff.
//!
//! Layout and determinism: every tensor is a row-major matrix of rows `[n, c]` (2D maps as
//! `[B·H·W, C]`, as in [`crate::unet`]); work is split into fixed blocks of rows, sums over
//! rows are added block by block in order, and every scatter of a backward pass (KPConv, max
//! pool, nearest upsampling, im2col) is turned into a gather through a transposed index, so
//! the gradients are the same bits on any number of threads.

mod loss;
mod ops;
mod three;
mod trainer;
mod two;

#[cfg(test)]
mod tests;

use burn::module::ParamId;
use burn::optim::GradientsParams;
use burn::prelude::*;
use rand::Rng;

use crate::config::NetConfig;
use crate::error::Result;
use crate::fast::RowSource;
use crate::loss::LossConfig;
use crate::model::SogmNet;
use crate::pyramid::InputPyramid;

pub use loss::LossValues;
use ops::{Lin, P};
use three::{Backbone3, Transposes};
pub use trainer::HostTrainer;
use two::{Res, ResOut, Step, Unet2, View, project, project_back};

/// The inputs of one training step.
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// The network input.
    pub pyramid: &'a InputPyramid,
    /// Level-0 labels (0 = uncertain, ignored).
    pub labels_3d: &'a [u8],
    /// The label tensors `[B, times, 3, H, W]`.
    pub sogm: &'a [f32],
    /// Time slices in `sogm` (past frames, now, the future steps).
    pub times: usize,
    /// Index of t = 0 in the time slices.
    pub now: usize,
}

/// A copy of a [`SogmNet`]'s weights that runs training steps on the host.
#[derive(Clone, Debug)]
pub struct HostNet {
    config: NetConfig,
    backbone: Backbone3,
    unet: Unet2,
    init_head: Lin,
    merge_head: Lin,
    steps: Vec<Step>,
    heads: Vec<Lin>,
}

impl HostNet {
    /// Copies `model`'s weights (and handles to its batch-norm running statistics, which
    /// [`HostNet::step`] updates).
    pub fn new(model: &SogmNet) -> Self {
        Self {
            config: model.config.clone(),
            backbone: Backbone3::of(&model.backbone),
            unet: Unet2::of(&model.unet),
            init_head: Lin::of(&model.init_head),
            merge_head: Lin::of(&model.merge_head),
            steps: model.propagation.iter().map(Step::of).collect(),
            heads: model.future_heads.iter().map(Lin::of).collect(),
        }
    }

    /// Forward, losses and backward on one batch: the loss values, with the gradients kept for
    /// [`HostNet::gradients`] (added to those of earlier steps on the same copy). The random
    /// negatives of the propagation loss come from `rng`, as in [`crate::loss::sogm_loss`].
    pub fn step(&mut self, input: &StepInput<'_>, cfg: &LossConfig, rng: &mut impl Rng) -> Result<LossValues> {
        self.step_staged(input, cfg, rng, &mut |_| {})
    }

    /// [`HostNet::step`] with the wall time of each stage (ms, in order).
    pub fn step_profiled(
        &mut self,
        input: &StepInput<'_>,
        cfg: &LossConfig,
        rng: &mut impl Rng,
    ) -> Result<(LossValues, crate::model::Stages)> {
        let mut stages = Vec::new();
        let mut t = std::time::Instant::now();
        let v = self.step_staged(input, cfg, rng, &mut |name| {
            stages.push((name, t.elapsed().as_secs_f64() * 1e3));
            t = std::time::Instant::now();
        })?;
        Ok((v, stages))
    }

    fn step_staged(
        &mut self,
        input: &StepInput<'_>,
        cfg: &LossConfig,
        rng: &mut impl Rng,
        mark: &mut dyn FnMut(&'static str),
    ) -> Result<LossValues> {
        let pyr = input.pyramid;
        pyr.validate(&self.config)?;
        let t = Transposes::new(pyr);
        mark("transposes");
        let bb = self.backbone.forward(pyr, &t);
        mark("backbone forward");
        let n0 = pyr.num_points();
        let c = bb.features().len() / n0.max(1);
        let (grid, arg) = project(bb.features(), c, pyr);
        let (b, g) = (pyr.batch, pyr.grid_size);
        let gv = View { x: &grid, b, h: g, w: g, c };
        mark("projection");
        let un = self.unet.forward(gv);
        let c0 = self.init_head.i;
        let cells = b * g * g;
        let init = self.init_head.forward(RowSource::Rows { x: un.y(), c: c0 }, cells);
        let merged = self.merge_head.forward(RowSource::Rows { x: un.y(), c: c0 }, cells);
        mark("U-Net forward");
        // the propagation chain: every block's output kept for the backward pass
        let mut chain: Vec<Vec<ResOut>> = Vec::with_capacity(self.steps.len());
        let mut future = Vec::with_capacity(self.steps.len());
        for (step, head) in self.steps.iter().zip(&self.heads) {
            let mut outs: Vec<ResOut> = Vec::with_capacity(step.resnets.len());
            for res in &step.resnets {
                let x = outs.last().or_else(|| chain.last().and_then(|s| s.last())).map_or(un.y(), |o| &o.y[..]);
                outs.push(res.forward(View { x, b, h: g, w: g, c: c0 }));
            }
            let x = outs.last().map_or(un.y(), |o| &o.y[..]);
            future.push(head.forward(RowSource::Rows { x, c: c0 }, cells));
            chain.push(outs);
        }
        mark("propagation forward");
        let logits = loss::Logits {
            logits_3d: &bb.logits.y,
            init: &init,
            merged: &merged,
            future: future.iter().map(Vec::as_slice).collect(),
        };
        let targets = loss::Targets {
            labels_3d: input.labels_3d,
            sogm: input.sogm,
            batch: b,
            grid: g,
            times: input.times,
            now: input.now,
        };
        let (values, dl) = loss::losses(&logits, &targets, cfg, rng)?;
        drop(logits);
        mark("losses");

        // backward through the chain, last step first; each step's head joins its last
        // block's backward pass
        let mut next: Option<Vec<f32>> = None;
        for k in (0..self.steps.len()).rev() {
            let outs = &chain[k];
            let mut d = next.take().unwrap_or_else(|| vec![0.0f32; cells * c0]);
            let mut head = Some((&mut self.heads[k], &dl.future[k][..]));
            for (i, res) in self.steps[k].resnets.iter_mut().enumerate().rev() {
                let prev = if i > 0 { Some(&outs[i - 1]) } else { k.checked_sub(1).and_then(|p| chain[p].last()) };
                let x = prev.map_or(un.y(), |o| &o.y[..]);
                d = res.backward_with_head(View { x, b, h: g, w: g, c: c0 }, &outs[i], d, head.take());
            }
            next = Some(d);
        }
        drop(chain);
        mark("propagation backward");
        let mut d0 = next.unwrap_or_else(|| vec![0.0; cells * c0]);
        for (head, dh) in [(&mut self.init_head, &dl.init), (&mut self.merge_head, &dl.merged)] {
            head.back_weight(RowSource::Rows { x: un.y(), c: c0 }, dh, cells);
            d0.iter_mut().zip(head.back_input(dh)).for_each(|(a, b)| *a += b);
        }
        let dgrid = self.unet.backward(gv, un, d0);
        mark("U-Net backward");
        let dfeat = project_back(&dgrid, &arg, c, n0);
        self.backbone.backward(pyr, &t, bb, dl.logits_3d, dfeat);
        mark("backbone backward");
        Ok(values)
    }

    /// Every float tensor (trained ones and running statistics), in the model's order.
    pub(crate) fn params(&mut self) -> Vec<&mut P> {
        let mut out = Vec::new();
        self.backbone.params(&mut out);
        self.unet.params(&mut out);
        self.init_head.params(&mut out);
        self.merge_head.params(&mut out);
        for (s, h) in self.steps.iter_mut().zip(&mut self.heads) {
            s.resnets.iter_mut().for_each(|r: &mut Res| r.params(&mut out));
            h.params(&mut out);
        }
        out
    }

    /// The gradient of every trainable parameter, by id (for tests and tools).
    pub fn gradient_values(&mut self) -> Vec<(ParamId, Vec<usize>, &[f32])> {
        self.params().into_iter().filter(|p| p.trainable).map(|p| (p.id, p.dims.clone(), &p.g[..])).collect()
    }

    /// `model` with this copy's batch-norm running statistics (and, with `weights`, its
    /// weights) written into it, by parameter id.
    pub fn write(&mut self, model: SogmNet, weights: bool) -> SogmNet {
        let values: std::collections::HashMap<ParamId, &mut P> =
            self.params().into_iter().filter(|p| weights || !p.trainable).map(|p| (p.id, p)).collect();
        struct Write<'a>(std::collections::HashMap<ParamId, &'a mut P>);
        impl burn::module::ModuleMapper for Write<'_> {
            fn map_float<const D: usize>(
                &mut self,
                param: burn::module::Param<Tensor<D>>,
            ) -> burn::module::Param<Tensor<D>> {
                let Some(p) = self.0.get(&param.id) else { return param };
                let (v, dims) = (p.w.clone(), p.dims.clone());
                param.map(|t| {
                    let device = t.device();
                    let grad = t.is_require_grad();
                    let t: Tensor<D> = Tensor::from_data(TensorData::new(v, dims), &device);
                    if grad { t.require_grad() } else { t }
                })
            }
        }
        burn::module::Module::map(model, &mut Write(values))
    }

    /// Rebuilds every product from the weights (after an update of [`HostNet::params`]).
    pub(crate) fn refresh(&mut self) {
        self.backbone.refresh();
        self.unet.refresh();
        self.init_head.refresh();
        self.merge_head.refresh();
        self.steps.iter_mut().flat_map(|s| s.resnets.iter_mut()).for_each(Res::refresh);
        self.heads.iter_mut().for_each(Lin::refresh);
    }

    /// Sets every gradient to zero.
    pub fn zero_gradients(&mut self) {
        for p in self.params() {
            p.g.iter_mut().for_each(|g| *g = 0.0);
        }
    }

    /// The gradients as burn's optimizer takes them, on `device` (the model's device without
    /// autodiff).
    pub fn gradients(&mut self, device: &Device) -> GradientsParams {
        let mut grads = GradientsParams::new();
        for p in self.params().into_iter().filter(|p| p.trainable) {
            let g = p.g.clone();
            match p.dims[..] {
                [n] => grads.register::<1>(p.id, Tensor::from_data(TensorData::new(g, [n]), device)),
                [r, c] => grads.register::<2>(p.id, Tensor::from_data(TensorData::new(g, [r, c]), device)),
                _ => unreachable!("the network's parameters are vectors and matrices"),
            }
        }
        grads
    }
}
