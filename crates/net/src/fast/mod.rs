//! A host inference engine for a trained [`SogmNet`]: the same forward pass as
//! [`SogmNet::forward`] in inference mode, computed on plain `f32` vectors.
//!
//! Why: on the CPU, a burn forward pass of the `cpu` preset is a few hundred small tensor
//! operations (each 2D convolution is a gather, a matrix product, a five-operation batch norm
//! and an activation, 40 times over for the propagation blocks), and their dispatch and
//! temporaries cost more than the arithmetic. Here, once per model,
//! - every batch norm is folded into the weights and bias of the linear map before it
//!   (inference uses the running statistics: `y = x·(W·s) + (β − μ·s)`, `s = γ/√(σ² + ε)`);
//! - a KPConv computes its linear influences on the fly and skips the zero ones (most of
//!   them: a neighbour is within σ of only a few kernel points), accumulating
//!   `Σ_j h_kj · f_j` per kernel point before one matrix product with the weights;
//! - a 3×3 convolution gathers its 9 neighbours row block by row block (im2col) before one
//!   matrix product, so the gathered matrix never exists whole;
//! - activations are applied in place.
//!
//! Work is split into fixed blocks of rows ([`ROWS`]) run in parallel with rayon; every output
//! row is computed by the same sequence of operations whatever the number of threads, so the
//! result is bit-identical from 1 to N threads. It equals burn's forward to float rounding
//! (tests below compare them on the `tiny` and `cpu` presets with trained batch-norm statistics).

mod conv2d;
mod dense;
mod kpconv;

use rayon::prelude::*;

use crate::error::Result;
use crate::infer::Prediction;
use crate::model::SogmNet;
use crate::pyramid::InputPyramid;
use crate::subsample::Cloud;

pub use crate::model::Stages;

use conv2d::{Conv2dLayer, ResBlock2d};
pub(crate) use conv2d::{RowMap, bilinear_taps, concat, out_size, upsample, upsample_rows};
pub(crate) use dense::{Dense, RowSource, grad_weights, lrelu};
use kpconv::{Block3d, KpConvLayer, max_pool};
pub(crate) use kpconv::{Lanes, Neighbours, ScatterGeo, aggregate, scatter_row};

/// Rows per parallel task.
pub const ROWS: usize = 512;

/// A trained network ready for host inference. Build it once with [`FastNet::new`] (it copies
/// the weights: rebuild it after training further).
#[derive(Clone, Debug)]
pub struct FastNet {
    config: crate::NetConfig,
    encoder: Vec<Block3d>,
    decoder: Vec<Dense>,
    head_mlp: Dense,
    head_softmax: Dense,
    unet_levels: Vec<Vec<ResBlock2d>>,
    unet_decoder: Vec<Conv2dLayer>,
    init_head: Dense,
    propagation: Vec<Vec<ResBlock2d>>,
    future_heads: Vec<Dense>,
}

impl FastNet {
    /// Copies `model`'s weights, folding batch norms (inference statistics).
    pub fn new(model: &SogmNet) -> Self {
        let slope = model.config.backbone.leaky_relu_slope;
        let bb = &model.backbone;
        let encoder = bb
            .encoder
            .iter()
            .map(|b| Block3d {
                unary1: b.unary1.as_ref().map(Dense::unary),
                conv: KpConvLayer::new(b, b.slope),
                unary2: b.unary2.as_ref().map(Dense::unary),
                shortcut: b.shortcut.as_ref().map(Dense::unary),
                simple: b.simple,
                strided: b.strided,
                slope: b.slope as f32,
            })
            .collect();
        Self {
            config: model.config.clone(),
            encoder,
            decoder: bb.decoder.iter().map(Dense::unary).collect(),
            head_mlp: Dense::unary(&bb.head_mlp),
            head_softmax: Dense::unary(&bb.head_softmax),
            unet_levels: model.unet.levels.iter().map(|l| l.iter().map(ResBlock2d::new).collect()).collect(),
            unet_decoder: model.unet.decoder.iter().map(|c| Conv2dLayer::new(c, Some(slope))).collect(),
            init_head: Dense::linear(&model.init_head, None, None),
            propagation: model.propagation.iter().map(|p| p.resnets.iter().map(ResBlock2d::new).collect()).collect(),
            future_heads: model.future_heads.iter().map(|h| Dense::linear(h, None, None)).collect(),
        }
    }

    /// The config of the network.
    pub fn config(&self) -> &crate::NetConfig {
        &self.config
    }

    /// Builds the pyramid of `clouds` and predicts them as one batch (as
    /// [`crate::infer::predict_clouds`]).
    pub fn predict_clouds(&self, clouds: &[Cloud]) -> Result<Vec<Prediction>> {
        let pyr = InputPyramid::build(clouds, &self.config)?;
        self.predict_pyramid(&pyr)
    }

    /// Level-0 decoder features `[N0, ffd]` and 3D logits `[N0, classes]`.
    fn backbone(&self, pyr: &InputPyramid) -> (Vec<f32>, Vec<f32>) {
        let nl = pyr.levels.len();
        let lv0 = &pyr.levels[0];
        let b0 = &self.encoder[0];
        let mut x = b0.conv.apply(&pyr.features, &lv0.points, &lv0.points, &lv0.neighbors, lv0.neighbors_k);
        let mut skips = Vec::with_capacity(nl - 1);
        for l in 1..nl {
            let below = &pyr.levels[l - 1];
            let here = &pyr.levels[l];
            let strided = &self.encoder[2 * l - 1];
            let prev = std::mem::take(&mut x);
            x = self.block3d(strided, &prev, &here.points, &below.points, &below.pools, below.pools_k);
            skips.push(prev);
            let rb = &self.encoder[2 * l];
            x = self.block3d(rb, &x, &here.points, &here.points, &here.neighbors, here.neighbors_k);
        }
        for (d, l) in (0..nl - 1).rev().enumerate() {
            let lv = &pyr.levels[l];
            let coarse_n = pyr.levels[l + 1].points.len();
            let c = x.len() / coarse_n.max(1);
            let skip = &skips[l];
            let cs = skip.len() / lv.points.len().max(1);
            let dense = &self.decoder[d];
            x = dense.apply_gathered(lv.points.len(), |r, row| {
                let j = lv.upsamples[r] as usize;
                if j < coarse_n {
                    row[..c].copy_from_slice(&x[j * c..(j + 1) * c]);
                } else {
                    row[..c].fill(0.0);
                }
                row[c..].copy_from_slice(&skip[r * cs..(r + 1) * cs]);
            });
        }
        let logits = self.head_softmax.apply(&self.head_mlp.apply(&x));
        (x, logits)
    }

    fn block3d(&self, b: &Block3d, x: &[f32], q: &[[f32; 3]], s: &[[f32; 3]], rows: &[u32], slots: usize) -> Vec<f32> {
        let h_in;
        let h_src = match &b.unary1 {
            Some(u) => {
                h_in = u.apply(x);
                &h_in
            }
            None => x,
        };
        let mut h = b.conv.apply(h_src, q, s, rows, slots);
        if b.simple {
            return h;
        }
        if let Some(u) = &b.unary2 {
            h = u.apply(&h);
        }
        let cin = x.len() / s.len().max(1);
        let pooled;
        let short: &[f32] = if b.strided {
            pooled = max_pool(x, cin, s.len(), rows, slots, q.len());
            &pooled
        } else {
            x
        };
        let projected;
        let short = match &b.shortcut {
            Some(u) => {
                projected = u.apply(short);
                &projected
            }
            None => short,
        };
        let slope = b.slope;
        for (v, w) in h.iter_mut().zip(short) {
            let t = *v + w;
            *v = lrelu(t, slope);
        }
        h
    }

    /// Predicts a built pyramid (as [`crate::infer::predict_pyramid`]).
    pub fn predict_pyramid(&self, pyr: &InputPyramid) -> Result<Vec<Prediction>> {
        self.predict_staged(pyr, &mut |_| {})
    }

    /// [`predict_pyramid`](Self::predict_pyramid) with the wall time of each stage (ms, in
    /// order: backbone, projection, U-Net, propagation, outputs).
    pub fn predict_profiled(&self, pyr: &InputPyramid) -> Result<(Vec<Prediction>, Stages)> {
        let mut stages = Vec::new();
        let mut t = std::time::Instant::now();
        let out = self.predict_staged(pyr, &mut |name| {
            stages.push((name, t.elapsed().as_secs_f64() * 1e3));
            t = std::time::Instant::now();
        })?;
        Ok((out, stages))
    }

    fn predict_staged(&self, pyr: &InputPyramid, mark: &mut dyn FnMut(&'static str)) -> Result<Vec<Prediction>> {
        pyr.validate(&self.config)?;
        let (features, logits) = self.backbone(pyr);
        mark("backbone");
        let n0 = pyr.num_points();
        let c = features.len() / n0.max(1);
        // projection: per cell the max over its points and 0
        let (b, g) = (pyr.batch, pyr.grid_size);
        let k = pyr.grid_pools_k.max(1);
        let mut grid = vec![0.0f32; b * g * g * c];
        grid.par_chunks_mut(c).enumerate().for_each(|(cell, o)| {
            for &p in pyr.grid_pools.get(cell * k..(cell + 1) * k).unwrap_or(&[]) {
                let p = p as usize;
                if p < n0 {
                    for (v, f) in o.iter_mut().zip(&features[p * c..(p + 1) * c]) {
                        *v = v.max(*f);
                    }
                }
            }
        });
        mark("projection");
        let mut x = RowMap { x: grid, b, h: g, w: g, c };
        // buffers reused by the fused blocks: the reduced map, the next map, the head's rows
        let (mut red, mut next, mut rows) = (Vec::new(), Vec::new(), Vec::new());
        let mut skips = Vec::new();
        for level in &self.unet_levels {
            for blk in level {
                if blk.fusable() {
                    blk.apply_into(&x, &mut red, &mut next, None);
                    std::mem::swap(&mut x.x, &mut next);
                } else {
                    x = blk.apply(&x);
                }
            }
            skips.push(x.clone());
        }
        skips.pop();
        for (d, skip) in skips.into_iter().rev().enumerate() {
            let up = upsample(&x, skip.h, skip.w);
            let cat = RowMap { x: concat(&up.x, up.c, &skip.x, skip.c), c: up.c + skip.c, ..skip };
            x = self.unet_decoder[d].apply(&cat);
        }
        mark("U-Net");
        let classes = self.init_head.o;
        let hw = g * g;
        let now_rows = self.init_head.apply(&x.x);
        let steps = self.propagation.len();
        let mut future = vec![0.0f32; b * steps * classes * hw];
        for (t, (blocks, head)) in self.propagation.iter().zip(&self.future_heads).enumerate() {
            let last = blocks.len().saturating_sub(1);
            let mut head_done = false;
            for (i, blk) in blocks.iter().enumerate() {
                if blk.fusable() {
                    let fused_head = (i == last).then_some((head, &mut rows));
                    head_done = fused_head.is_some();
                    blk.apply_into(&x, &mut red, &mut next, fused_head);
                    std::mem::swap(&mut x.x, &mut next);
                } else {
                    x = blk.apply(&x);
                }
            }
            if !head_done {
                rows = head.apply(&x.x);
            }
            for bi in 0..b {
                for cl in 0..classes {
                    let dst = &mut future[((bi * steps + t) * classes + cl) * hw..][..hw];
                    for (cell, d) in dst.iter_mut().enumerate() {
                        *d = sigmoid(rows[(bi * hw + cell) * classes + cl]);
                    }
                }
            }
        }
        mark("propagation");
        let ncls = logits.len() / n0.max(1);
        let labels: Vec<u8> = logits
            .chunks(ncls.max(1))
            .map(|row| {
                let mut best = 0;
                for (i, &v) in row.iter().enumerate() {
                    if v > row[best] {
                        best = i;
                    }
                }
                (best + 1).clamp(1, 4) as u8
            })
            .collect();
        let mut off = 0;
        let out = (0..b)
            .map(|bi| {
                let mut now = vec![0.0f32; classes * hw];
                for cl in 0..classes {
                    for cell in 0..hw {
                        now[cl * hw + cell] = sigmoid(now_rows[(bi * hw + cell) * classes + cl]);
                    }
                }
                let n = pyr.levels[0].lengths[bi];
                let p = Prediction {
                    now,
                    future: future[bi * steps * classes * hw..(bi + 1) * steps * classes * hw].to_vec(),
                    labels_3d: labels[off..off + n].to_vec(),
                };
                off += n;
                p
            })
            .collect::<Vec<_>>();
        mark("outputs");
        Ok(out)
    }
}

pub(crate) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::NetConfig;
    use crate::infer::predict_pyramid;
    use crate::optim::OptimConfig;
    use crate::synthetic::Scene;
    use burn::optim::GradientsParams;
    use burn::prelude::*;
    use burn::tensor::activation::sigmoid as tsig;

    /// A network whose batch norms have non-trivial running statistics and affine parameters
    /// (two SGD steps from the init), in inference mode.
    fn trained(config: &NetConfig, clouds: &[Cloud]) -> SogmNet {
        let device = Device::flex().autodiff();
        let mut model = config.init(&device).unwrap();
        let mut optim = OptimConfig::default().init();
        let pyr = InputPyramid::build(clouds, config).unwrap();
        for _ in 0..2 {
            let out = model.forward(&pyr).unwrap();
            let loss = tsig(out.sogm_future).mean() + tsig(out.sogm_init).mean() + out.logits_3d.mean();
            let grads = GradientsParams::from_grads(loss.backward(), &model);
            model = optim.step(0.05, model, grads);
        }
        model.valid()
    }

    fn worst(a: &[f32], b: &[f32]) -> f32 {
        assert_eq!(a.len(), b.len());
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
    }

    fn compare(config: &NetConfig, batch: usize) {
        let clouds: Vec<Cloud> =
            (0..batch).map(|b| Scene::random(b as u64 + 3, 5.0).cloud(30_000, b as u64, config)).collect();
        let model = trained(config, &clouds);
        let pyr = InputPyramid::build(&clouds, config).unwrap();
        let reference = predict_pyramid(&model, &pyr).unwrap();
        let fast = FastNet::new(&model).predict_pyramid(&pyr).unwrap();
        assert_eq!(reference.len(), fast.len());
        for (r, f) in reference.iter().zip(&fast) {
            assert!(worst(&r.now, &f.now) < 2e-4, "now: {}", worst(&r.now, &f.now));
            assert!(worst(&r.future, &f.future) < 2e-4, "future: {}", worst(&r.future, &f.future));
            let same = r.labels_3d.iter().zip(&f.labels_3d).filter(|(a, b)| a == b).count();
            assert!(same as f64 >= 0.995 * r.labels_3d.len() as f64, "labels {same}/{}", r.labels_3d.len());
            // the outputs are not trivially constant
            let spread =
                f.future.iter().fold(0.0f32, |m, v| m.max(*v)) - f.future.iter().fold(1.0f32, |m, v| m.min(*v));
            assert!(spread > 1e-3, "spread {spread}");
        }
    }

    #[test]
    fn equals_burn_forward_tiny_batch_of_two() {
        compare(&NetConfig::preset("tiny").unwrap(), 2);
    }

    #[test]
    fn equals_burn_forward_cpu_preset() {
        compare(&NetConfig::cpu(), 1);
    }

    /// Widths that take the packed-GEMM paths everywhere (3×3 convolutions with 64 and 128
    /// channels, 5 and 7 output widths that have no narrow kernel).
    #[test]
    fn equals_burn_forward_wide_and_odd_widths() {
        let mut config = NetConfig::preset("tiny").unwrap();
        config.unet.channels = vec![256, 512];
        config.propagation.num_classes = 5;
        config.backbone.num_classes = 7;
        compare(&config, 1);
    }

    #[test]
    fn same_bits_on_one_and_two_threads() {
        let config = NetConfig::preset("tiny").unwrap();
        let clouds = vec![Scene::random(9, 5.0).cloud(20_000, 1, &config)];
        let fast = FastNet::new(&trained(&config, &clouds));
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let a = one.install(|| fast.predict_clouds(&clouds).unwrap());
        let b = two.install(|| fast.predict_clouds(&clouds).unwrap());
        assert_eq!(a, b);
    }
}
