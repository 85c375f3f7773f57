//! 2D convolutions on maps stored as rows `[B·H·W, C]` (batch norm folded in), the U-Net's
//! residual blocks, bilinear upsampling and channel concatenation.

use rayon::prelude::*;

use super::ROWS;
use super::dense::{Dense, RowSource, lrelu};
use crate::unet::{ConvBn, Resnet2d, interpolation_matrix};

/// A 2D convolution (k = 1 or 3, stride s) with its batch norm folded in.
#[derive(Clone, Debug)]
pub(crate) struct Conv2dLayer {
    pub(crate) kernel: usize,
    pub(crate) stride: usize,
    pub(crate) dense: Dense,
}

/// A 2D map as rows `[B·H·W, C]`.
#[derive(Clone, Debug)]
pub(crate) struct RowMap {
    pub(crate) x: Vec<f32>,
    pub(crate) b: usize,
    pub(crate) h: usize,
    pub(crate) w: usize,
    pub(crate) c: usize,
}

pub(crate) fn out_size(n: usize, s: usize) -> usize {
    (n - 1) / s + 1
}

impl Conv2dLayer {
    pub(crate) fn new(cb: &ConvBn, slope: Option<f64>) -> Self {
        Self {
            kernel: cb.conv.kernel,
            stride: cb.conv.stride,
            dense: Dense::linear(&cb.conv.linear, Some(&cb.bn), slope),
        }
    }

    pub(crate) fn apply(&self, m: &RowMap) -> RowMap {
        let s = self.stride;
        let (ho, wo) = (out_size(m.h, s), out_size(m.w, s));
        let x = if self.kernel == 1 && s == 1 {
            self.dense.apply(&m.x)
        } else {
            let (x, c, h, w, k3) = (m.x.as_slice(), m.c, m.h, m.w, self.kernel == 3);
            self.dense.run(RowSource::Grid { x, c, h, w, s, ho, wo, k3 }, m.b * ho * wo)
        };
        RowMap { x, b: m.b, h: ho, w: wo, c: self.dense.o }
    }
}

#[derive(Clone, Debug)]
pub(crate) struct ResBlock2d {
    pub(crate) reduce: Conv2dLayer,
    pub(crate) conv: Conv2dLayer,
    pub(crate) expand: Conv2dLayer,
    pub(crate) shortcut: Option<Conv2dLayer>,
    pub(crate) slope: f32,
}

impl ResBlock2d {
    pub(crate) fn new(r: &Resnet2d) -> Self {
        let s = Some(r.slope);
        Self {
            reduce: Conv2dLayer::new(&r.reduce, s),
            conv: Conv2dLayer::new(&r.conv, s),
            expand: Conv2dLayer::new(&r.expand, None),
            shortcut: r.shortcut.as_ref().map(|c| Conv2dLayer::new(c, None)),
            slope: r.slope as f32,
        }
    }

    /// Whether [`ResBlock2d::apply_into`] can run it: same width in and out, stride 1, 1×1
    /// reduction and expansion around a 3×3 convolution (every propagation block).
    pub(crate) fn fusable(&self) -> bool {
        self.shortcut.is_none()
            && [&self.reduce, &self.conv, &self.expand].iter().all(|c| c.stride == 1)
            && self.reduce.kernel == 1
            && self.conv.kernel == 3
            && self.expand.kernel == 1
    }

    /// [`ResBlock2d::apply`] in two passes over the map and no allocation of full maps: the
    /// reduction into `red`, then per block of rows the 3×3 convolution (into a block-sized
    /// buffer), the expansion, the residual and the activation into `out`, and, when `head`
    /// is given, that head's rows into `head_out`. Every row sees the same operations as in
    /// [`ResBlock2d::apply`] then [`Dense::apply`], so the result is bit-identical.
    pub(crate) fn apply_into(
        &self,
        x: &RowMap,
        red: &mut Vec<f32>,
        out: &mut Vec<f32>,
        head: Option<(&Dense, &mut Vec<f32>)>,
    ) {
        let n = x.b * x.h * x.w;
        let (c, rc, mc) = (x.c, self.reduce.dense.o, self.conv.dense.o);
        red.resize(n * rc, 0.0);
        red.par_chunks_mut(ROWS * rc)
            .enumerate()
            .for_each(|(blk, o)| self.reduce.dense.block(RowSource::Rows { x: &x.x, c }, blk * ROWS, o));
        out.resize(n * c, 0.0);
        let grid = RowSource::Grid { x: red, c: rc, h: x.h, w: x.w, s: 1, ho: x.h, wo: x.w, k3: true };
        let slope = self.slope;
        let body = |blk: usize, o: &mut [f32], ho: Option<(&Dense, &mut [f32])>| {
            let rows = o.len() / c;
            let mut mid = vec![0.0f32; rows * mc];
            self.conv.dense.block(grid, blk * ROWS, &mut mid);
            self.expand.dense.block(RowSource::Rows { x: &mid, c: mc }, 0, o);
            for (v, w) in o.iter_mut().zip(&x.x[blk * ROWS * c..]) {
                *v = lrelu(*v + w, slope);
            }
            if let Some((h, hout)) = ho {
                h.block(RowSource::Rows { x: o, c }, 0, hout);
            }
        };
        match head {
            Some((h, hout)) => {
                hout.resize(n * h.o, 0.0);
                out.par_chunks_mut(ROWS * c)
                    .zip(hout.par_chunks_mut(ROWS * h.o))
                    .enumerate()
                    .for_each(|(blk, (o, ho))| body(blk, o, Some((h, ho))));
            }
            None => out.par_chunks_mut(ROWS * c).enumerate().for_each(|(blk, o)| body(blk, o, None)),
        }
    }

    pub(crate) fn apply(&self, x: &RowMap) -> RowMap {
        let h = self.expand.apply(&self.conv.apply(&self.reduce.apply(x)));
        let mut y = h;
        let short = self.shortcut.as_ref().map(|s| s.apply(x));
        let s = short.as_ref().map_or(&x.x, |s| &s.x);
        let slope = self.slope;
        y.x.par_chunks_mut(ROWS * y.c).zip(s.par_chunks(ROWS * y.c)).for_each(|(a, b)| {
            for (v, w) in a.iter_mut().zip(b) {
                let t = *v + w;
                *v = lrelu(t, slope);
            }
        });
        y
    }
}

/// Bilinear upsampling with aligned corners (as [`crate::unet::upsample_bilinear`]).
pub(crate) fn upsample(m: &RowMap, oh: usize, ow: usize) -> RowMap {
    RowMap { x: upsample_rows(&m.x, [m.b, m.h, m.w, m.c], oh, ow), b: m.b, h: oh, w: ow, c: m.c }
}

/// The two interpolation taps `(input index, weight)` of each of `n_out` outputs (align
/// corners; a second weight of 0 when the output falls on an input).
pub(crate) fn bilinear_taps(n_out: usize, n_in: usize) -> Vec<[(usize, f32); 2]> {
    let mat = interpolation_matrix(n_out, n_in);
    (0..n_out)
        .map(|i| {
            let row = &mat[i * n_in..(i + 1) * n_in];
            let mut t = [(0usize, 0.0f32); 2];
            let mut k = 0;
            for (j, &v) in row.iter().enumerate() {
                if v != 0.0 && k < 2 {
                    t[k] = (j, v);
                    k += 1;
                }
            }
            t
        })
        .collect()
}

/// [`upsample`] of the rows `x` of `[b, h, w, c]` maps.
pub(crate) fn upsample_rows(x: &[f32], [b, h, w, c]: [usize; 4], oh: usize, ow: usize) -> Vec<f32> {
    let (ty, tx) = (bilinear_taps(oh, h), bilinear_taps(ow, w));
    let mut out = vec![0.0f32; b * oh * ow * c];
    out.par_chunks_mut(ow * c).enumerate().for_each(|(row, o)| {
        let (bi, r) = (row / oh, row % oh);
        // rows first (as the matrix product ah · x), then columns
        let mut tmp = vec![0.0f32; w * c];
        for &(j, f) in &ty[r] {
            let src = &x[(bi * h + j) * w * c..(bi * h + j + 1) * w * c];
            for (t, v) in tmp.iter_mut().zip(src) {
                *t += f * v;
            }
        }
        for (col, dst) in o.chunks_mut(c).enumerate() {
            for &(j, f) in &tx[col] {
                for (d, v) in dst.iter_mut().zip(&tmp[j * c..(j + 1) * c]) {
                    *d += f * v;
                }
            }
        }
    });
    out
}

/// Concatenates the channels of two equal-size row sets: `[a | b]`.
pub(crate) fn concat(a: &[f32], ca: usize, b: &[f32], cb: usize) -> Vec<f32> {
    let n = a.len() / ca.max(1);
    let mut out = vec![0.0f32; n * (ca + cb)];
    out.par_chunks_mut(ca + cb).enumerate().for_each(|(r, o)| {
        o[..ca].copy_from_slice(&a[r * ca..(r + 1) * ca]);
        o[ca..].copy_from_slice(&b[r * cb..(r + 1) * cb]);
    });
    out
}
