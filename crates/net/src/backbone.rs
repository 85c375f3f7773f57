//! The 3D KP-FCNN: simple / resnetb_strided / resnetb encoder, nearest-upsample + unary decoder
//! and the two point heads (ref §3.2).

use burn::nn::{BatchNorm, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::leaky_relu;

use crate::config::NetConfig;
use crate::kernel_points::{layer_kernel_points, optimized_disposition};
use crate::kpconv::{KpConv, KpGeometry, Neighborhoods};
use crate::pyramid::InputPyramid;

/// Linear layer + batch norm (or a bias when `bn` is absent) + optional LeakyReLU: the
/// reference's `UnaryBlock` (ref §3.2).
#[derive(Module, Debug)]
pub struct UnaryBlock {
    /// The linear map (bias only when there is no batch norm).
    pub linear: Linear,
    /// Batch norm, absent in the heads.
    pub bn: Option<BatchNorm>,
    /// LeakyReLU slope, `None` for `no_relu` blocks.
    #[module(skip)]
    pub slope: Option<f64>,
}

impl UnaryBlock {
    /// `in → out` with batch norm (`bn_momentum`) and an optional activation.
    pub fn new(i: usize, o: usize, bn_momentum: Option<f64>, slope: Option<f64>, device: &Device) -> Self {
        let linear = LinearConfig::new(i, o).with_bias(bn_momentum.is_none()).init(device);
        let bn = bn_momentum.map(|m| crate::model::batch_norm(o, m, device));
        Self { linear, bn, slope }
    }

    /// `[N, in] → [N, out]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let mut y = self.linear.forward(x);
        if let Some(bn) = &self.bn {
            y = bn.forward(y);
        }
        match self.slope {
            Some(s) => leaky_relu(y, s),
            None => y,
        }
    }

    /// Trainable parameters (batch-norm running statistics excluded).
    pub fn trainable_params(&self) -> usize {
        self.linear.num_params() + self.bn.as_ref().map_or(0, bn_trainable)
    }
}

/// γ and β of a batch norm (its running mean and variance are not trained).
pub(crate) fn bn_trainable(bn: &BatchNorm) -> usize {
    2 * bn.gamma.shape().num_elements()
}

/// `simple` (KPConv → BN → LeakyReLU) or `resnetb[_strided]` (unary → KPConv → BN → LReLU →
/// unary, plus shortcut, then LReLU), ref §3.2.
#[derive(Module, Debug)]
pub struct ConvBlock {
    /// `resnetb` input projection to out/4 (absent when the input already has out/4 channels,
    /// and in `simple` blocks).
    pub unary1: Option<UnaryBlock>,
    /// The point convolution.
    pub conv: KpConv,
    /// Batch norm after the convolution.
    pub bn: BatchNorm,
    /// `resnetb` output projection out/4 → out, no activation (absent in `simple` blocks).
    pub unary2: Option<UnaryBlock>,
    /// Shortcut projection when in ≠ out (no activation).
    pub shortcut: Option<UnaryBlock>,
    /// True for `simple`.
    #[module(skip)]
    pub simple: bool,
    /// True for the strided blocks (queries on the next level; max-pool shortcut).
    #[module(skip)]
    pub strided: bool,
    /// LeakyReLU slope.
    #[module(skip)]
    pub slope: f64,
}

impl ConvBlock {
    /// `x` `[N_l, in]` → `[M, out]`; `geo` holds this block's influences on its queries (level l,
    /// or l+1 when strided), `pool` the max-pool rows (strided only).
    pub fn forward(&self, x: Tensor<2>, geo: &KpGeometry, pool: Option<&KpGeometry>) -> Tensor<2> {
        if self.simple {
            return leaky_relu(self.bn.forward(self.conv.forward(x, geo)), self.slope);
        }
        let h = match &self.unary1 {
            Some(u) => u.forward(x.clone()),
            None => x.clone(),
        };
        let h = leaky_relu(self.bn.forward(self.conv.forward(h, geo)), self.slope);
        let h = match &self.unary2 {
            Some(u) => u.forward(h),
            None => h,
        };
        let short = match pool.filter(|_| self.strided) {
            Some(p) => max_pool(x, p),
            None => x,
        };
        let short = match &self.shortcut {
            Some(u) => u.forward(short),
            None => short,
        };
        leaky_relu(h + short, self.slope)
    }

    /// Trainable parameters.
    pub fn trainable_params(&self) -> usize {
        let u = |b: &Option<UnaryBlock>| b.as_ref().map_or(0, UnaryBlock::trainable_params);
        u(&self.unary1) + self.conv.trainable_params() + bn_trainable(&self.bn) + u(&self.unary2) + u(&self.shortcut)
    }
}

/// Max over each query's neighbour rows, the shadow row being 0 (ref §3.2 strided shortcut).
pub fn max_pool(x: Tensor<2>, rows: &KpGeometry) -> Tensor<2> {
    let [_, c] = x.dims();
    let device = x.device();
    let padded = Tensor::cat(vec![x, Tensor::zeros([1, c], &device)], 0);
    padded
        .select(0, rows.neighbors.clone())
        .reshape([rows.queries, rows.slots, c])
        .max_dim(1)
        .reshape([rows.queries, c])
}

/// Encoder, decoder and heads.
#[derive(Module, Debug)]
pub struct Backbone {
    /// Encoder blocks: `simple`, then per level l ≥ 1 `resnetb_strided` (l−1 → l) and `resnetb`.
    pub encoder: Vec<ConvBlock>,
    /// Decoder unaries, coarsest first (level L−2 … 0).
    pub decoder: Vec<UnaryBlock>,
    /// `head_mlp`: Linear ffd→ffd with bias + LeakyReLU.
    pub head_mlp: UnaryBlock,
    /// `head_softmax`: Linear ffd→classes with bias (+ LeakyReLU, ref §11.4).
    pub head_softmax: UnaryBlock,
}

/// Channel plan of the encoder: `(in, out)` of block `b` (ref §3.2 table).
pub fn encoder_channels(config: &NetConfig) -> Vec<(usize, usize)> {
    let f = config.backbone.first_features_dim;
    let mut plan = vec![(config.backbone.in_features, f / 2)];
    for l in 1..config.backbone.num_levels {
        let w = f << (l - 1);
        plan.push((if l == 1 { f / 2 } else { w }, w)); // strided into level l
        plan.push((w, 2 * w)); // resnetb at level l
    }
    plan
}

impl Backbone {
    /// Builds the backbone; every KPConv gets its own rotated, noisy copy of one disposition.
    pub fn new(config: &NetConfig, device: &Device) -> Self {
        let bb = &config.backbone;
        let slope = Some(bb.leaky_relu_slope);
        let m = Some(bb.batch_norm_momentum);
        let unit = optimized_disposition(bb.num_kernel_points, bb.kernel_radius_ratio, config.seed);
        let mut encoder = Vec::new();
        for (b, &(i, o)) in encoder_channels(config).iter().enumerate() {
            let simple = b == 0;
            let strided = b % 2 == 1;
            // the block's convolution runs at the level of its queries; its radius is that of the
            // support level (the strided block convolves level l−1 points with radius r_{l−1})
            let level = b.div_ceil(2) - usize::from(strided);
            let kp = layer_kernel_points(
                &unit,
                config.level_radius_m(level),
                bb.kernel_noise_std,
                config.seed ^ (0x9E37 + b as u64),
            );
            let mid = if simple { o } else { o / 4 };
            let conv = KpConv::new(
                if simple { i } else { mid },
                mid,
                kp,
                config.level_extent_m(level),
                config.seed + 1000 + b as u64,
                device,
            );
            encoder.push(ConvBlock {
                unary1: (!simple && i != mid).then(|| UnaryBlock::new(i, mid, m, slope, device)),
                conv,
                bn: crate::model::batch_norm(mid, bb.batch_norm_momentum, device),
                unary2: (!simple).then(|| UnaryBlock::new(mid, o, m, None, device)),
                shortcut: (!simple && i != o).then(|| UnaryBlock::new(i, o, m, None, device)),
                simple,
                strided,
                slope: bb.leaky_relu_slope,
            });
        }
        let f = bb.first_features_dim;
        let top = f << (bb.num_levels - 1);
        let mut decoder = Vec::new();
        let mut width = top;
        for l in (0..bb.num_levels - 1).rev() {
            let skip = if l == 0 { f / 2 } else { f << l };
            let out = f << l;
            decoder.push(UnaryBlock::new(width + skip, out, m, slope, device));
            width = out;
        }
        let logits_slope = if bb.leaky_relu_on_logits { slope } else { None };
        Self {
            encoder,
            decoder,
            head_mlp: UnaryBlock::new(f, f, None, slope, device),
            head_softmax: UnaryBlock::new(f, bb.num_classes, None, logits_slope, device),
        }
    }

    /// Features of the last decoder layer `[N0, ffd]` (projected to 2D) and the 3D logits
    /// `[N0, classes]`.
    pub fn forward(&self, pyr: &InputPyramid, x: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let device = x.device();
        let nl = pyr.levels.len();
        let geo = |block: &ConvBlock, q: usize, s: usize, rows: &[u32], slots: usize| {
            let nb = Neighborhoods {
                queries: &pyr.levels[q].points,
                support: &pyr.levels[s].points,
                neighbors: rows,
                slots,
            };
            block.conv.geometry(&nb, &device)
        };
        let lv0 = &pyr.levels[0];
        let mut x = self.encoder[0].forward(x, &geo(&self.encoder[0], 0, 0, &lv0.neighbors, lv0.neighbors_k), None);
        let mut skips = Vec::with_capacity(nl - 1);
        for l in 1..nl {
            skips.push(x.clone());
            let (sb, rb) = (&self.encoder[2 * l - 1], &self.encoder[2 * l]);
            let below = &pyr.levels[l - 1];
            let g = geo(sb, l, l - 1, &below.pools, below.pools_k);
            x = sb.forward(x, &g, Some(&g));
            let here = &pyr.levels[l];
            x = rb.forward(x, &geo(rb, l, l, &here.neighbors, here.neighbors_k), None);
        }
        for (d, l) in (0..nl - 1).rev().enumerate() {
            let up = crate::kpconv::index_tensor(&pyr.levels[l].upsamples, &device);
            let [_, c] = x.dims();
            let padded = Tensor::cat(vec![x, Tensor::zeros([1, c], &device)], 0);
            let upsampled = padded.select(0, up);
            x = self.decoder[d].forward(Tensor::cat(vec![upsampled, skips[l].clone()], 1));
        }
        let logits = self.head_softmax.forward(self.head_mlp.forward(x.clone()));
        (x, logits)
    }
}
