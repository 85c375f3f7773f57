//! The 2D part: bottleneck ResNet blocks, the U-Net "Initial2DBlock", the 40 propagation blocks
//! and their 1×1 heads (ref §3.4).

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::interpolate::{Interpolate2d, Interpolate2dConfig, InterpolateMode};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::leaky_relu;

use crate::backbone::bn_trainable;
use crate::config::NetConfig;

/// Convolution (no bias) + BatchNorm2d.
#[derive(Module, Debug)]
pub struct ConvBn {
    /// The convolution.
    pub conv: Conv2d,
    /// Its batch norm.
    pub bn: BatchNorm,
}

impl ConvBn {
    fn new(i: usize, o: usize, k: usize, stride: usize, momentum: f64, device: &Device) -> Self {
        let p = k / 2;
        let conv = Conv2dConfig::new([i, o], [k, k])
            .with_stride([stride, stride])
            .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
            .with_bias(false)
            .init(device);
        Self { conv, bn: BatchNormConfig::new(o).with_momentum(momentum).init(device) }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.bn.forward(self.conv.forward(x))
    }

    fn trainable_params(&self) -> usize {
        self.conv.num_params() + bn_trainable(&self.bn)
    }
}

/// `Resnet2DBlock(in, out, stride)`: 1×1 in→out/4, 3×3 out/4→out/4 (stride s), 1×1 out/4→out,
/// each with BN, LeakyReLU after the first two; shortcut identity or 1×1 (stride s) + BN;
/// LeakyReLU after the sum (ref §3.4).
#[derive(Module, Debug)]
pub struct Resnet2d {
    /// 1×1 reduction.
    pub reduce: ConvBn,
    /// 3×3 (strided) convolution.
    pub conv: ConvBn,
    /// 1×1 expansion (no activation).
    pub expand: ConvBn,
    /// Projection shortcut when in ≠ out or stride ≠ 1.
    pub shortcut: Option<ConvBn>,
    /// LeakyReLU slope.
    #[module(skip)]
    pub slope: f64,
}

impl Resnet2d {
    /// A block `i → o` at `stride`.
    pub fn new(i: usize, o: usize, stride: usize, momentum: f64, slope: f64, device: &Device) -> Self {
        let m = o / 4;
        Self {
            reduce: ConvBn::new(i, m, 1, 1, momentum, device),
            conv: ConvBn::new(m, m, 3, stride, momentum, device),
            expand: ConvBn::new(m, o, 1, 1, momentum, device),
            shortcut: (i != o || stride != 1).then(|| ConvBn::new(i, o, 1, stride, momentum, device)),
            slope,
        }
    }

    /// `[B, i, H, W] → [B, o, ⌈H/s⌉, ⌈W/s⌉]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let h = leaky_relu(self.reduce.forward(x.clone()), self.slope);
        let h = leaky_relu(self.conv.forward(h), self.slope);
        let h = self.expand.forward(h);
        let s = match &self.shortcut {
            Some(c) => c.forward(x),
            None => x,
        };
        leaky_relu(h + s, self.slope)
    }

    /// Trainable parameters.
    pub fn trainable_params(&self) -> usize {
        self.reduce.trainable_params()
            + self.conv.trainable_params()
            + self.expand.trainable_params()
            + self.shortcut.as_ref().map_or(0, ConvBn::trainable_params)
    }
}

/// The U-Net: per level `resnets_per_level` blocks (the first of levels ≥ 1 at stride 2), then
/// bilinear (align_corners) upsampling, concatenation with the skip and a 1×1 conv + BN +
/// LeakyReLU (`Unary2D`), coarsest first (ref §3.4 "Initial2DBlock").
#[derive(Module, Debug)]
pub struct Unet {
    /// Encoder levels, finest first.
    pub levels: Vec<Vec<Resnet2d>>,
    /// Decoder unaries for levels L−2 … 0.
    pub decoder: Vec<ConvBn>,
    /// LeakyReLU slope.
    #[module(skip)]
    pub slope: f64,
}

impl Unet {
    /// The U-Net taking `in_channels` projected features.
    pub fn new(in_channels: usize, config: &NetConfig, device: &Device) -> Self {
        let u = &config.unet;
        let slope = config.backbone.leaky_relu_slope;
        let mut levels = Vec::new();
        let mut width = in_channels;
        for (l, &c) in u.channels.iter().enumerate() {
            let blocks = (0..u.resnets_per_level)
                .map(|r| {
                    let stride = if l > 0 && r == 0 { 2 } else { 1 };
                    let b = Resnet2d::new(width, c, stride, u.batch_norm_momentum, slope, device);
                    width = c;
                    b
                })
                .collect();
            levels.push(blocks);
        }
        let decoder = (0..u.channels.len() - 1)
            .rev()
            .map(|l| ConvBn::new(u.channels[l + 1] + u.channels[l], u.channels[l], 1, 1, u.batch_norm_momentum, device))
            .collect();
        Self { levels, decoder, slope }
    }

    /// `[B, in, H, W] → [B, channels[0], H, W]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let mut skips = Vec::new();
        let mut x = x;
        for level in &self.levels {
            for b in level {
                x = b.forward(x);
            }
            skips.push(x.clone());
        }
        skips.pop();
        for (d, skip) in skips.into_iter().rev().enumerate() {
            let [_, _, h, w] = skip.dims();
            let up = upsampler(h, w).forward(x);
            x = leaky_relu(self.decoder[d].forward(Tensor::cat(vec![up, skip], 1)), self.slope);
        }
        x
    }

    /// Trainable parameters.
    pub fn trainable_params(&self) -> usize {
        self.levels.iter().flatten().map(Resnet2d::trainable_params).sum::<usize>()
            + self.decoder.iter().map(ConvBn::trainable_params).sum::<usize>()
    }
}

fn upsampler(h: usize, w: usize) -> Interpolate2d {
    Interpolate2dConfig::new()
        .with_output_size(Some([h, w]))
        .with_mode(InterpolateMode::Linear)
        .with_align_corners(true)
        .init()
}

/// One propagation step: `resnets_per_step` blocks C→C, not shared between steps (ref §3.4).
#[derive(Module, Debug)]
pub struct PropagationBlock {
    /// The blocks.
    pub resnets: Vec<Resnet2d>,
}

impl PropagationBlock {
    /// A step of `n` blocks of width `c`.
    pub fn new(c: usize, n: usize, config: &NetConfig, device: &Device) -> Self {
        let (m, s) = (config.unet.batch_norm_momentum, config.backbone.leaky_relu_slope);
        Self { resnets: (0..n).map(|_| Resnet2d::new(c, c, 1, m, s, device)).collect() }
    }

    /// x_{k+1} = prop_k(x_k).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.resnets.iter().fold(x, |x, b| b.forward(x))
    }

    /// Trainable parameters.
    pub fn trainable_params(&self) -> usize {
        self.resnets.iter().map(Resnet2d::trainable_params).sum()
    }
}

/// A 1×1 convolution head with bias: `[B, C, H, W] → [B, classes, H, W]` logits.
pub fn head(c: usize, classes: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([c, classes], [1, 1]).init(device)
}
