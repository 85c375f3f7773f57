//! The SOGM network (paper §IV-C, Fig. 4; ref §3): 3D KP-FCNN → projection to the 2D grid →
//! U-Net → init/merged heads and 40 sequential propagation blocks with one head each.

use burn::nn::Linear;
use burn::prelude::*;

use crate::backbone::Backbone;
use crate::config::NetConfig;
use crate::error::Result;
use crate::projection::{SlotPools, project_to_grid};
use crate::pyramid::InputPyramid;
use crate::unet::{Gathers, Map, PropagationBlock, Unet, head};

/// Named stage times of a profiled pass, milliseconds, in order.
pub type Stages = Vec<(&'static str, f64)>;

/// The network. Build it with [`NetConfig::init`].
#[derive(Module, Debug)]
pub struct SogmNet {
    /// 3D backbone and point heads.
    pub backbone: Backbone,
    /// 2D U-Net on the projected features.
    pub unet: Unet,
    /// `init_softmax_2D`: the current occupancy (t = 0).
    pub init_head: Linear,
    /// `merge_softmax_2D`: the merged occupancy (dynamic channel = max over the horizon).
    pub merge_head: Linear,
    /// The propagation blocks, applied sequentially (not shared).
    pub propagation: Vec<PropagationBlock>,
    /// `head_softmax_2D[k]`: the SOGM at t = (k+1)·dt.
    pub future_heads: Vec<Linear>,
    /// The config the network was built from (checked against inputs and checkpoints).
    #[module(skip)]
    pub config: NetConfig,
}

/// The outputs of [`SogmNet::forward`], all logits (sigmoid/softmax applied at use).
#[derive(Clone, Debug)]
pub struct SogmOutput {
    /// 3D class logits `[N0, 4]` (after the original's LeakyReLU, ref §11.4).
    pub logits_3d: Tensor<2>,
    /// Current occupancy `[B, 3, H, W]`, channels [permanent, movable, dynamic].
    pub sogm_init: Tensor<4>,
    /// Merged occupancy `[B, 3, H, W]`.
    pub sogm_merged: Tensor<4>,
    /// The SOGM `[B, T=40, 3, H, W]`, step k at t = (k+1)·0.1 s.
    pub sogm_future: Tensor<5>,
}

impl NetConfig {
    /// Validates the config and builds the network on `device` (deterministic: the seed drives
    /// kernel points and KPConv weights on the host, and seeds `device` for the other weights).
    ///
    /// burn's device RNG is shared by the whole process and its parameters are initialized
    /// lazily, on first use. So the seeding and every draw happen here, under one process-wide
    /// lock, and models built at the same time on other threads get the same weights as alone.
    pub fn init(&self, device: &Device) -> Result<SogmNet> {
        static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
        self.validate()?;
        let _guard = INIT.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        device.seed(self.seed);
        RUNNING_IDS.with(|c| c.set(Some((self.seed, 0))));
        let net = self.build(device);
        RUNNING_IDS.with(|c| c.set(None));
        struct Materialize;
        impl burn::module::ModuleVisitor for Materialize {
            fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
                let _ = param.val();
            }
        }
        burn::module::Module::visit(&net, &mut Materialize);
        Ok(burn::module::Module::map(net, &mut SeededIds { seed: self.seed, next: 0 }))
    }

    fn build(&self, device: &Device) -> SogmNet {
        let f = self.backbone.first_features_dim;
        let c0 = self.unet.channels[0];
        let classes = self.propagation.num_classes;
        let p = &self.propagation;
        SogmNet {
            backbone: Backbone::new(self, device),
            unet: Unet::new(f, self, device),
            init_head: head(c0, classes, device),
            merge_head: head(c0, classes, device),
            propagation: (0..p.steps).map(|_| PropagationBlock::new(c0, p.resnets_per_step, self, device)).collect(),
            future_heads: (0..p.steps).map(|_| head(c0, classes, device)).collect(),
            config: self.clone(),
        }
    }
}

std::thread_local! {
    /// While [`NetConfig::init`] builds a network: its seed and the next running-state index.
    static RUNNING_IDS: std::cell::Cell<Option<(u64, u64)>> = const { std::cell::Cell::new(None) };
}

/// A batch norm whose running statistics get ids from the network's seed when built by
/// [`NetConfig::init`] (burn draws them from the operating system's randomness, and a mapper
/// cannot change them: see [`SeededIds`] for the parameters).
pub(crate) fn batch_norm(channels: usize, momentum: f64, device: &Device) -> burn::nn::BatchNorm {
    use burn::module::{ParamId, RunningState};
    let mut bn = burn::nn::BatchNormConfig::new(channels).with_momentum(momentum).init(device);
    RUNNING_IDS.with(|c| {
        if let Some((seed, next)) = c.get() {
            // another stream of ids than the parameters' (the same bijection, another seed)
            let id = |k: u64| ParamId::from(crate::train::mix(seed ^ 0x5851_F42D_4C95_7F2D, k));
            bn.running_mean = RunningState::with_id(id(next), bn.running_mean.value());
            bn.running_var = RunningState::with_id(id(next + 1), bn.running_var.value());
            c.set(Some((seed, next + 2)));
        }
    });
    bn
}

/// Gives the parameters ids drawn from the network's seed, in visiting order. burn draws them
/// from the operating system's randomness, and they are written into checkpoints and key the
/// optimiser's state: with seeded ids, the same seed gives the same checkpoint bytes.
struct SeededIds {
    seed: u64,
    next: u64,
}

impl burn::module::ModuleMapper for SeededIds {
    fn map_float<const D: usize>(
        &mut self,
        mut param: burn::module::Param<Tensor<D>>,
    ) -> burn::module::Param<Tensor<D>> {
        // a bijection of the index for a given seed: distinct indices give distinct ids
        param.id = burn::module::ParamId::from(crate::train::mix(self.seed, self.next + 1));
        self.next += 1;
        param
    }
}

impl SogmNet {
    /// The device the weights live on.
    pub fn device(&self) -> Device {
        self.init_head.weight.val().device()
    }

    /// Runs the network on one batch. The pyramid is validated first; a training step needs
    /// the model on an autodiff device (`Device::flex().autodiff()`), inference `model.valid()`.
    pub fn forward(&self, inputs: &InputPyramid) -> Result<SogmOutput> {
        self.forward_staged(inputs, &mut |_, _| {})
    }

    /// [`forward`](Self::forward) with the wall time of each stage (ms, in order: input,
    /// backbone, projection, 2D gathers, U-Net, init/merged heads, propagation): each stage's
    /// output is read back before the clock stops, so the times add up to the forward pass.
    pub fn forward_profiled(&self, inputs: &InputPyramid) -> Result<(SogmOutput, Stages)> {
        let mut stages = Vec::new();
        let mut t = std::time::Instant::now();
        let out = self.forward_staged(inputs, &mut |name, x| {
            let _ = x.clone().slice([0..1, 0..1]).into_data();
            stages.push((name, t.elapsed().as_secs_f64() * 1e3));
            t = std::time::Instant::now();
        })?;
        Ok((out, stages))
    }

    /// The forward pass, calling `mark(stage, output)` at the end of each stage.
    fn forward_staged(
        &self,
        inputs: &InputPyramid,
        mark: &mut dyn FnMut(&'static str, &Tensor<2>),
    ) -> Result<SogmOutput> {
        inputs.validate(&self.config)?;
        let device = self.device();
        let n0 = inputs.num_points();
        let x = Tensor::from_data(TensorData::new(inputs.features.clone(), [n0, inputs.in_features]), &device);
        mark("input", &x);
        let (features, logits_3d) = self.backbone.forward(inputs, x);
        mark("backbone", &features);
        let grid = project_to_grid(features, &SlotPools::new(inputs));
        mark("projection", &grid);
        // the 2D part works on rows [B·H·W, C] (see `unet`); the outputs are [B, C, H, W]
        let (b, g) = (inputs.batch, inputs.grid_size);
        let gathers = Gathers::for_unet(b, g, self.config.unet.channels.len(), &device);
        mark("2D gathers", &grid);
        let mut x = self.unet.forward(Map { x: grid, b, h: g, w: g }, &gathers);
        mark("U-Net", &x.x);
        let nchw = |t: Tensor<2>| {
            let c = t.dims()[1];
            t.reshape([b, g, g, c]).permute([0, 3, 1, 2])
        };
        let init = self.init_head.forward(x.x.clone());
        let merged = self.merge_head.forward(x.x.clone());
        mark("init/merged heads", &merged);
        let (sogm_init, sogm_merged) = (nchw(init), nchw(merged));
        let mut future = Vec::with_capacity(self.propagation.len());
        for (block, head) in self.propagation.iter().zip(&self.future_heads) {
            x = block.forward(x, &gathers);
            future.push(head.forward(x.x.clone()));
        }
        mark("propagation", &x.x);
        let classes = self.config.propagation.num_classes;
        let future = future.into_iter().map(|f| f.reshape([b, g, g, classes])).collect();
        let sogm_future = Tensor::stack::<5>(future, 1).permute([0, 1, 4, 2, 3]);
        Ok(SogmOutput { logits_3d, sogm_init, sogm_merged, sogm_future })
    }
}
