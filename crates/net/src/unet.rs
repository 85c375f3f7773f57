//! The 2D part: bottleneck ResNet blocks, the U-Net "Initial2DBlock", the 40 propagation blocks
//! and their 1×1 heads (ref §3.4).
//!
//! Layout: every 2D feature map is a matrix of **rows**, `[B·H·W, C]` (row `(b·H + r)·W + c`),
//! with its size in a [`Map`], and every convolution is a matrix product: a 1×1 convolution
//! is a linear map of the rows, a 3×3 one the same after gathering each output cell's 9
//! neighbours ("im2col", column `(dy·3 + dx)·C + c`, zero outside) with precomputed indices
//! ([`Gathers`]); stride 2 gathers only the even output positions. It computes exactly what
//! `Conv2d` (cross-correlation, zero padding) computes, with the same parameter count and
//! initialisation (Kaiming-uniform over fan-in `k²·C_in`), but its backward pass is matrix
//! products and a scatter-add. Measured with `examples/op_cost.rs` on the CPU backend, one
//! 95 × 95 map at the `cpu` widths: burn's `Conv2d` forward+backward costs 89 ms for a 1×1
//! 32→8 convolution (5 ms as a matrix product), its `BatchNorm` 13 ms on rows (3 ms here),
//! and a rank-4 `Linear` 12 ms against 1.7 ms on rows — the 40 propagation blocks made that
//! the whole training step. Batch norm is computed here ([`batch_norm_rows`]) from burn's
//! `BatchNorm` parameters and running statistics, with burn's update rule. Bilinear
//! upsampling (align_corners) is two products with fixed interpolation matrices.

use burn::nn::{BatchNorm, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::leaky_relu;

use crate::backbone::bn_trainable;
use crate::config::NetConfig;

/// A 2D feature map as rows `[B·H·W, C]`, with its batch and size.
#[derive(Clone, Debug)]
pub struct Map {
    /// The rows.
    pub x: Tensor<2>,
    /// Batch size.
    pub b: usize,
    /// Height (rows of cells).
    pub h: usize,
    /// Width.
    pub w: usize,
}

impl Map {
    /// Same size, other values.
    pub fn with(&self, x: Tensor<2>) -> Map {
        Map { x, ..*self }
    }

    /// `[B, C, H, W]` (channels first).
    pub fn to_nchw(&self) -> Tensor<4> {
        let c = self.x.dims()[1];
        self.x.clone().reshape([self.b, self.h, self.w, c]).permute([0, 3, 1, 2])
    }
}

/// Output size of a "same"-padded convolution at `stride`.
fn out_size(n: usize, stride: usize) -> usize {
    (n - 1) / stride + 1
}

/// The gather indices of the convolutions at one input size and stride: for each output
/// cell, its 9 neighbours (3×3) or its centre (1×1) as input rows, `B·H·W` meaning zero.
#[derive(Clone, Debug)]
pub struct Gather {
    /// Input `(h, w)`.
    pub input: (usize, usize),
    /// Stride.
    pub stride: usize,
    /// `[B·Ho·Wo·9]` indices of the 3×3 neighbourhoods.
    pub k3: Tensor<1, Int>,
    /// `[B·Ho·Wo]` indices of the centres (strided 1×1), when `stride > 1`.
    pub k1: Option<Tensor<1, Int>>,
}

/// The gathers of one forward pass (every size and stride the network uses).
#[derive(Clone, Debug, Default)]
pub struct Gathers {
    /// The entries.
    pub list: Vec<Gather>,
}

impl Gathers {
    /// Indices for batch `b` at input sizes `(h, w)` and strides.
    pub fn new(b: usize, shapes: &[((usize, usize), usize)], device: &Device) -> Gathers {
        let list = shapes
            .iter()
            .map(|&((h, w), s)| {
                let (ho, wo) = (out_size(h, s), out_size(w, s));
                let shadow = (b * h * w) as i32;
                let mut k3 = Vec::with_capacity(b * ho * wo * 9);
                let mut k1 = Vec::with_capacity(b * ho * wo);
                for bi in 0..b {
                    for r in 0..ho {
                        for c in 0..wo {
                            let (cr, cc) = ((r * s) as i64, (c * s) as i64);
                            k1.push((bi * h * w + r * s * w + c * s) as i32);
                            for dy in -1..=1i64 {
                                for dx in -1..=1i64 {
                                    let (rr, c2) = (cr + dy, cc + dx);
                                    let inside = rr >= 0 && c2 >= 0 && rr < h as i64 && c2 < w as i64;
                                    k3.push(if inside {
                                        (bi * h * w) as i32 + (rr * w as i64 + c2) as i32
                                    } else {
                                        shadow
                                    });
                                }
                            }
                        }
                    }
                }
                let t = |v: Vec<i32>| {
                    let n = v.len();
                    Tensor::<1, Int>::from_data(TensorData::new(v, [n]), device)
                };
                Gather { input: (h, w), stride: s, k3: t(k3), k1: (s > 1).then(|| t(k1)) }
            })
            .collect();
        Gathers { list }
    }

    /// The gathers of the U-Net and propagation chain for `b` maps of `size × size` cells and
    /// `levels` U-Net levels.
    pub fn for_unet(b: usize, size: usize, levels: usize, device: &Device) -> Gathers {
        let mut shapes = Vec::new();
        let mut n = size;
        for l in 0..levels {
            if l > 0 {
                shapes.push(((n, n), 2));
                n = out_size(n, 2);
            }
            shapes.push(((n, n), 1));
        }
        Gathers::new(b, &shapes, device)
    }

    fn get(&self, h: usize, w: usize, stride: usize) -> &Gather {
        self.list
            .iter()
            .find(|g| g.input == (h, w) && g.stride == stride)
            .unwrap_or_else(|| panic!("no gather for a {h}×{w} map at stride {stride} (Gathers::for_unet builds them)"))
    }
}

/// A `k×k` convolution (k = 1 or 3, "same" zero padding, no bias) at `stride` on a [`Map`], as a
/// matrix product (see the module doc).
#[derive(Module, Debug)]
pub struct ConvCl {
    /// Weights `[k²·C_in, C_out]`.
    pub linear: Linear,
    /// Kernel size.
    #[module(skip)]
    pub kernel: usize,
    /// Stride.
    #[module(skip)]
    pub stride: usize,
}

impl ConvCl {
    /// `i → o` channels.
    pub fn new(i: usize, o: usize, kernel: usize, stride: usize, device: &Device) -> Self {
        assert!(kernel == 1 || kernel == 3, "kernel {kernel}: only 1×1 and 3×3 are implemented");
        Self { linear: LinearConfig::new(kernel * kernel * i, o).with_bias(false).init(device), kernel, stride }
    }

    /// `[B·H·W, i] → [B·Ho·Wo, o]`.
    pub fn forward(&self, m: &Map, g: &Gathers) -> Map {
        let (ho, wo) = (out_size(m.h, self.stride), out_size(m.w, self.stride));
        let x = match (self.kernel, self.stride) {
            (1, 1) => m.x.clone(),
            (1, s) => {
                let idx = g.get(m.h, m.w, s).k1.clone().unwrap_or_else(|| unreachable!("strided gather has k1"));
                m.x.clone().select(0, idx)
            }
            (_, s) => {
                let [n, c] = m.x.dims();
                let padded = Tensor::cat(vec![m.x.clone(), Tensor::zeros([1, c], &m.x.device())], 0);
                padded.select(0, g.get(m.h, m.w, s).k3.clone()).reshape([(n / (m.h * m.w)) * ho * wo, 9 * c])
            }
        };
        Map { x: self.linear.forward(x), b: m.b, h: ho, w: wo }
    }

    /// Trainable parameters.
    pub fn num_params(&self) -> usize {
        self.linear.num_params()
    }
}

/// Batch norm of rows `[N, C]` (statistics over N) with the parameters and running statistics
/// of `bn`: batch statistics and a running-average update (`(1 − m)·running + m·batch`, burn's
/// and PyTorch's convention; the running variance unbiased, as PyTorch's) when `bn` trains on
/// an autodiff device, the running statistics otherwise.
pub fn batch_norm_rows(bn: &BatchNorm, x: Tensor<2>) -> Tensor<2> {
    let [n, c] = x.dims();
    let device = x.device();
    let gamma = bn.gamma.val().reshape([1, c]);
    let beta = bn.beta.val().reshape([1, c]);
    if device.is_autodiff() && bn.training.is_enabled() {
        let mean = x.clone().mean_dim(0);
        let centred = x - mean.clone();
        let var = (centred.clone() * centred.clone()).mean_dim(0);
        let out = centred / (var.clone() + bn.epsilon).sqrt() * gamma + beta;
        let m = bn.momentum;
        let unbiased = if n > 1 { n as f64 / (n as f64 - 1.0) } else { 1.0 };
        let rm = bn.running_mean.value_sync().to_device(&device);
        let rv = bn.running_var.value_sync().to_device(&device);
        bn.running_mean.update((rm.mul_scalar(1.0 - m) + mean.detach().reshape([c]).mul_scalar(m)).detach());
        bn.running_var.update((rv.mul_scalar(1.0 - m) + var.detach().reshape([c]).mul_scalar(m * unbiased)).detach());
        out
    } else {
        let mean = bn.running_mean.value().to_device(&device).reshape([1, c]);
        let var = bn.running_var.value().to_device(&device).reshape([1, c]);
        (x - mean) / (var + bn.epsilon).sqrt() * gamma + beta
    }
}

/// Convolution (no bias) + BatchNorm2d.
#[derive(Module, Debug)]
pub struct ConvBn {
    /// The convolution.
    pub conv: ConvCl,
    /// Its batch norm.
    pub bn: BatchNorm,
}

impl ConvBn {
    fn new(i: usize, o: usize, k: usize, stride: usize, momentum: f64, device: &Device) -> Self {
        Self { conv: ConvCl::new(i, o, k, stride, device), bn: crate::model::batch_norm(o, momentum, device) }
    }

    fn forward(&self, x: &Map, g: &Gathers) -> Map {
        let y = self.conv.forward(x, g);
        let z = batch_norm_rows(&self.bn, y.x.clone());
        y.with(z)
    }

    fn trainable_params(&self) -> usize {
        self.conv.num_params() + bn_trainable(&self.bn)
    }
}

fn lrelu(m: Map, slope: f64) -> Map {
    let x = leaky_relu(m.x.clone(), slope);
    m.with(x)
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

    /// `[B·H·W, i] → [B·⌈H/s⌉·⌈W/s⌉, o]`.
    pub fn forward(&self, x: &Map, g: &Gathers) -> Map {
        let h = lrelu(self.reduce.forward(x, g), self.slope);
        let h = lrelu(self.conv.forward(&h, g), self.slope);
        let h = self.expand.forward(&h, g);
        let s = match &self.shortcut {
            Some(c) => c.forward(x, g).x,
            None => x.x.clone(),
        };
        let y = h.x.clone() + s;
        lrelu(h.with(y), self.slope)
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

    /// `[B·H·W, in] → [B·H·W, channels[0]]`.
    pub fn forward(&self, x: Map, g: &Gathers) -> Map {
        let mut skips = Vec::new();
        let mut x = x;
        for level in &self.levels {
            for b in level {
                x = b.forward(&x, g);
            }
            skips.push(x.clone());
        }
        skips.pop();
        for (d, skip) in skips.into_iter().rev().enumerate() {
            let up = upsample_bilinear(&x, skip.h, skip.w);
            let cat = skip.with(Tensor::cat(vec![up.x, skip.x.clone()], 1));
            x = lrelu(self.decoder[d].forward(&cat, g), self.slope);
        }
        x
    }

    /// Trainable parameters.
    pub fn trainable_params(&self) -> usize {
        self.levels.iter().flatten().map(Resnet2d::trainable_params).sum::<usize>()
            + self.decoder.iter().map(ConvBn::trainable_params).sum::<usize>()
    }
}

/// The `[n_out, n_in]` matrix of 1-D linear interpolation with aligned corners.
pub fn interpolation_matrix(n_out: usize, n_in: usize) -> Vec<f32> {
    let mut m = vec![0.0f32; n_out * n_in];
    for i in 0..n_out {
        let src = if n_out > 1 { i as f64 * (n_in as f64 - 1.0) / (n_out as f64 - 1.0) } else { 0.0 };
        let j0 = (src.floor() as usize).min(n_in - 1);
        let j1 = (j0 + 1).min(n_in - 1);
        let f = (src - j0 as f64) as f32;
        m[i * n_in + j0] += 1.0 - f;
        m[i * n_in + j1] += f;
    }
    m
}

/// Bilinear upsampling with aligned corners to `out_h × out_w` (PyTorch's
/// `interpolate(mode="bilinear", align_corners=True)`), as two matrix products.
pub fn upsample_bilinear(m: &Map, out_h: usize, out_w: usize) -> Map {
    let (b, h, w) = (m.b, m.h, m.w);
    let c = m.x.dims()[1];
    let x = m.x.clone();
    let device = x.device();
    let ah: Tensor<2> = Tensor::from_data(TensorData::new(interpolation_matrix(out_h, h), [out_h, h]), &device);
    let aw: Tensor<2> = Tensor::from_data(TensorData::new(interpolation_matrix(out_w, w), [out_w, w]), &device);
    let y = ah.unsqueeze::<3>().expand([b, out_h, h]).matmul(x.reshape([b, h, w * c]));
    let y = aw.unsqueeze::<3>().expand([b * out_h, out_w, w]).matmul(y.reshape([b * out_h, w, c]));
    Map { x: y.reshape([b * out_h * out_w, c]), b, h: out_h, w: out_w }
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
    pub fn forward(&self, x: Map, g: &Gathers) -> Map {
        self.resnets.iter().fold(x, |x, b| b.forward(&x, g))
    }

    /// Trainable parameters.
    pub fn trainable_params(&self) -> usize {
        self.resnets.iter().map(Resnet2d::trainable_params).sum()
    }
}

/// A 1×1 convolution head with bias: `[B·H·W, C] → [B·H·W, classes]` logits.
pub fn head(c: usize, classes: usize, device: &Device) -> Linear {
    LinearConfig::new(c, classes).init(device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;
    use burn::nn::PaddingConfig2d;
    use burn::nn::conv::Conv2dConfig;
    use burn::nn::interpolate::{Interpolate2dConfig, InterpolateMode};

    fn values(n: usize, seed: usize) -> Vec<f32> {
        (0..n).map(|i| (((i + seed) * 7919) % 1013) as f32 / 1013.0 - 0.5).collect()
    }

    fn close(a: Tensor<4>, b: Tensor<4>, tol: f32) {
        assert_eq!(a.dims(), b.dims());
        let (a, b): (Vec<f32>, Vec<f32>) = (a.into_data().iter().collect(), b.into_data().iter().collect());
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(worst <= tol, "max difference {worst}");
    }

    /// `ConvCl` on channels-last input equals burn's `Conv2d` (NCHW) with the same weights.
    #[test]
    fn matmul_convolution_equals_conv2d() {
        let device = Device::flex();
        for (k, stride, h, w) in [(3, 1, 7, 6), (3, 2, 7, 6), (1, 1, 5, 5), (1, 2, 5, 8), (3, 2, 8, 9)] {
            let (ci, co, b) = (3, 4, 2);
            let x = Tensor::<4>::from_data(TensorData::new(values(b * ci * h * w, k + stride), [b, ci, h, w]), &device);
            let mut conv = Conv2dConfig::new([ci, co], [k, k])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(k / 2, k / 2, k / 2, k / 2))
                .with_bias(false)
                .init(&device);
            let wv = values(co * ci * k * k, 11);
            conv.weight = Param::from_tensor(Tensor::from_data(TensorData::new(wv.clone(), [co, ci, k, k]), &device));
            // the same weights as [(dy·k + dx)·ci + c, o]
            let mut flat = vec![0.0f32; k * k * ci * co];
            for o in 0..co {
                for c in 0..ci {
                    for dy in 0..k {
                        for dx in 0..k {
                            flat[((dy * k + dx) * ci + c) * co + o] = wv[((o * ci + c) * k + dy) * k + dx];
                        }
                    }
                }
            }
            let mut ours = ConvCl::new(ci, co, k, stride, &device);
            ours.linear.weight =
                Param::from_tensor(Tensor::from_data(TensorData::new(flat, [k * k * ci, co]), &device));
            let expected = conv.forward(x.clone());
            let rows = x.permute([0, 2, 3, 1]).reshape([b * h * w, ci]);
            let g = Gathers::new(b, &[((h, w), stride)], &device);
            let got = ours.forward(&Map { x: rows, b, h, w }, &g).to_nchw();
            close(got, expected, 1e-5);
            assert_eq!(ours.num_params(), conv.num_params());
        }
    }

    /// `upsample_bilinear` equals burn's bilinear `Interpolate2d` with aligned corners.
    #[test]
    fn matrix_upsampling_equals_interpolate2d() {
        let device = Device::flex();
        for (h, w, oh, ow) in [(24, 24, 48, 48), (48, 48, 95, 95), (3, 5, 7, 4), (1, 2, 3, 3)] {
            let x = Tensor::<4>::from_data(TensorData::new(values(2 * 3 * h * w, h), [2, 3, h, w]), &device);
            let expected = Interpolate2dConfig::new()
                .with_output_size(Some([oh, ow]))
                .with_mode(InterpolateMode::Linear)
                .with_align_corners(true)
                .init()
                .forward(x.clone());
            let rows = x.permute([0, 2, 3, 1]).reshape([2 * h * w, 3]);
            let got = upsample_bilinear(&Map { x: rows, b: 2, h, w }, oh, ow).to_nchw();
            close(got, expected, 1e-5);
        }
    }

    /// The row batch norm equals burn's `BatchNorm` (training: output and running statistics;
    /// inference: output).
    #[test]
    fn row_batch_norm_equals_burn_batch_norm() {
        let device = Device::flex().autodiff();
        let (n, c) = (50, 4);
        let x = Tensor::<2>::from_data(TensorData::new(values(n * c, 3), [n, c]), &device);
        let ours = burn::nn::BatchNormConfig::new(c).with_momentum(0.3).init(&device);
        let theirs = ours.clone();
        let a = batch_norm_rows(&ours, x.clone());
        let b = theirs.forward(x.clone());
        close(a.reshape([n, c, 1, 1]), b.reshape([n, c, 1, 1]), 1e-5);
        let rm = |bn: &BatchNorm| bn.running_mean.value_sync().into_data().iter::<f32>().collect::<Vec<_>>();
        let rv = |bn: &BatchNorm| bn.running_var.value_sync().into_data().iter::<f32>().collect::<Vec<_>>();
        for (p, q) in rm(&ours).iter().zip(rm(&theirs)).chain(rv(&ours).iter().zip(rv(&theirs))) {
            assert!((p - q).abs() < 1e-4, "{p} vs {q}");
        }
        let (vo, vt) = (ours.valid(), theirs.valid());
        let xv = x.inner();
        close(batch_norm_rows(&vo, xv.clone()).reshape([n, c, 1, 1]), vt.forward(xv).reshape([n, c, 1, 1]), 1e-5);
    }

    #[test]
    fn interpolation_rows_sum_to_one_and_hit_the_corners() {
        let m = interpolation_matrix(95, 48);
        for i in 0..95 {
            let s: f32 = m[i * 48..(i + 1) * 48].iter().sum();
            assert!((s - 1.0).abs() < 1e-6);
        }
        assert_eq!(m[0], 1.0);
        assert_eq!(m[94 * 48 + 47], 1.0);
    }
}
