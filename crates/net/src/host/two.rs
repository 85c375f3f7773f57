//! The 2D part of the host training engine: the projection to the grid, the convolutions with
//! their batch norms, the ResNet blocks, the U-Net with its bilinear upsampling, and the
//! propagation chain, forward with the caches of their backward passes.

use rayon::prelude::*;

use crate::fast::{ROWS, RowSource, bilinear_taps, concat, out_size, upsample_rows};
use crate::pyramid::InputPyramid;
use crate::unet::{ConvBn, PropagationBlock, Resnet2d, Unet};

use super::ops::{BackOpts, Bn, Dx, LinBn, Normed, P};

/// The 2D batch norms ([`crate::unet::batch_norm_rows`]) keep an unbiased running variance.
const ROW_RULE: bool = true;

/// A borrowed 2D map: rows `[b·h·w, c]`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct View<'a> {
    pub(crate) x: &'a [f32],
    pub(crate) b: usize,
    pub(crate) h: usize,
    pub(crate) w: usize,
    pub(crate) c: usize,
}

impl<'a> View<'a> {
    fn with(&self, x: &'a [f32], h: usize, w: usize, c: usize) -> View<'a> {
        View { x, b: self.b, h, w, c }
    }
}

/// A `k×k` convolution (k = 1 or 3, stride s) with its batch norm and an optional LeakyReLU:
/// a [`LinBn`] on the im2col rows of the map. A 3×3 convolution's input gradient is the
/// convolution of the gradient with the flipped, transposed kernel (stride 1) or the im2col
/// adjoint (stride 2).
#[derive(Clone, Debug)]
pub(crate) struct ConvBnH {
    lb: LinBn,
    kernel: usize,
    stride: usize,
    slope: Option<f32>,
    /// The flipped, transposed 3×3 kernel of a stride-1 convolution's input gradient.
    flip: Option<crate::fast::Dense>,
}

/// A [`ConvBnH`]'s output rows and caches, and the output size.
#[derive(Clone, Debug)]
pub(crate) struct CbOut {
    pub(crate) n: Normed,
    pub(crate) h: usize,
    pub(crate) w: usize,
}

impl ConvBnH {
    pub(crate) fn of(cb: &ConvBn, slope: Option<f64>) -> Self {
        let lin = super::ops::Lin::of(&cb.conv.linear);
        let (kernel, stride) = (cb.conv.kernel, cb.conv.stride);
        let flip = (kernel == 3 && stride == 1).then(|| flipped(&lin));
        let lb = LinBn { lin, bn: Some(Bn::of(&cb.bn, ROW_RULE)) };
        Self { lb, kernel, stride, slope: slope.map(|s| s as f32), flip }
    }

    /// Rebuilds the products from the weights after an update.
    pub(crate) fn refresh(&mut self) {
        self.lb.refresh();
        if let Some(f) = &mut self.flip {
            *f = flipped(&self.lb.lin);
        }
    }

    fn out_width(&self) -> usize {
        self.lb.width()
    }

    fn src<'a>(&self, v: View<'a>) -> (RowSource<'a>, usize, usize) {
        let s = self.stride;
        let (ho, wo) = (out_size(v.h, s), out_size(v.w, s));
        let src = if self.kernel == 1 && s == 1 {
            RowSource::Rows { x: v.x, c: v.c }
        } else {
            RowSource::Grid { x: v.x, c: v.c, h: v.h, w: v.w, s, ho, wo, k3: self.kernel == 3 }
        };
        (src, ho, wo)
    }

    pub(crate) fn forward(&self, v: View<'_>) -> CbOut {
        self.forward_res(v, None, self.slope)
    }

    /// `y = act(BN(conv(v)) + residual)`, `act` LeakyReLU of `slope` when given.
    fn forward_res(&self, v: View<'_>, residual: Option<&[f32]>, slope: Option<f32>) -> CbOut {
        let (src, ho, wo) = self.src(v);
        CbOut { n: self.lb.forward(src, v.b * ho * wo, residual, slope), h: ho, w: wo }
    }

    /// The gradient of the input map from that of the output (`None` unless asked).
    pub(crate) fn backward(&mut self, v: View<'_>, out: &CbOut, dy: Vec<f32>, need_dx: bool) -> Option<Vec<f32>> {
        let opts = Self::opts(self.slope, if need_dx { Dx::New } else { Dx::No }, false);
        self.backward_with(v, out, &out.n.y, dy, opts).0
    }

    /// [`ConvBnH::backward`] of [`ConvBnH::forward_res`], with the output `y` given (a block's
    /// output lives in the block) and every option of [`LinBn::backward_with`]; gives the
    /// input gradient (when asked into a new buffer) and the activation's.
    fn backward_with(
        &mut self,
        v: View<'_>,
        out: &CbOut,
        y: &[f32],
        dy: Vec<f32>,
        mut opts: BackOpts<'_>,
    ) -> (Option<Vec<f32>>, Option<Vec<f32>>) {
        let (src, ho, wo) = self.src(v);
        if self.kernel == 1 && self.stride == 1 {
            let b = self.lb.backward_with(src, &out.n, y, dy, opts);
            return (b.dx, b.du);
        }
        let want = std::mem::replace(&mut opts.dx, Dx::No);
        let b = self.lb.backward_with(src, &out.n, y, dy, opts);
        if matches!(want, Dx::No) {
            return (None, b.du);
        }
        let o = self.lb.width();
        let dx = match &self.flip {
            Some(flip) => flip.run(
                RowSource::Grid { x: &b.dz, c: o, h: v.h, w: v.w, s: 1, ho: v.h, wo: v.w, k3: true },
                v.b * ho * wo,
            ),
            None => col2im(&self.lb.lin.back_input(&b.dz), v, ho, wo, self.kernel == 3, self.stride),
        };
        match want {
            Dx::Add(buf) => {
                buf.par_chunks_mut(ROWS * 16).zip(dx.par_chunks(ROWS * 16)).for_each(|(a, b)| {
                    a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
                });
                (None, b.du)
            }
            _ => (Some(dx), b.du),
        }
    }

    /// Options without a head.
    fn opts(slope: Option<f32>, dx: Dx<'_>, keep_du: bool) -> BackOpts<'_> {
        BackOpts { slope, dx, keep_du, head: None }
    }

    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        self.lb.params(out);
    }
}

/// The kernel of a stride-1 3×3 convolution's input gradient: tap t of the gradient's
/// convolution is tap 8 − t of the convolution, transposed.
fn flipped(lin: &super::ops::Lin) -> crate::fast::Dense {
    let (ci, co) = (lin.i / 9, lin.o);
    let mut w = vec![0.0f32; 9 * co * ci];
    for tap in 0..9 {
        for oc in 0..co {
            for ic in 0..ci {
                w[(tap * co + oc) * ci + ic] = lin.w.w[((8 - tap) * ci + ic) * co + oc];
            }
        }
    }
    crate::fast::Dense::product(w, 9 * co, ci)
}

/// The adjoint of the im2col gather: each input cell sums the columns of the output cells whose
/// taps read it.
fn col2im(dcol: &[f32], v: View<'_>, ho: usize, wo: usize, k3: bool, s: usize) -> Vec<f32> {
    let (h, w, c) = (v.h, v.w, v.c);
    let width = if k3 { 9 * c } else { c };
    let mut dx = vec![0.0f32; v.b * h * w * c];
    dx.par_chunks_mut(ROWS * c).enumerate().for_each(|(blk, d)| {
        for (i, row) in d.chunks_exact_mut(c).enumerate() {
            let p = blk * ROWS + i;
            let (bi, r, cc) = (p / (h * w), (p / w) % h, p % w);
            let taps: &[(usize, usize)] = if k3 { &TAPS3 } else { &[(1, 1)] };
            for &(dy, dx_) in taps {
                // output (or, oc) reads input (or·s + dy − 1, oc·s + dx − 1) in a 3×3 kernel,
                // (or·s, oc·s) in a 1×1 one
                let (ty, tx) = if k3 { (r + 1, cc + 1) } else { (r + dy, cc + dx_) };
                let (Some(ty), Some(tx)) = (ty.checked_sub(dy), tx.checked_sub(dx_)) else { continue };
                if ty % s != 0 || tx % s != 0 || ty / s >= ho || tx / s >= wo {
                    continue;
                }
                let o = (bi * ho + ty / s) * wo + tx / s;
                let tap = if k3 { (dy * 3 + dx_) * c } else { 0 };
                let src = &dcol[o * width + tap..o * width + tap + c];
                row.iter_mut().zip(src).for_each(|(a, b)| *a += b);
            }
        }
    });
    dx
}

const TAPS3: [(usize, usize); 9] = [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2)];

/// A bottleneck ResNet block ([`Resnet2d`]).
#[derive(Clone, Debug)]
pub(crate) struct Res {
    reduce: ConvBnH,
    conv: ConvBnH,
    expand: ConvBnH,
    shortcut: Option<ConvBnH>,
    slope: f32,
}

/// A [`Res`] block's output and caches.
#[derive(Clone, Debug)]
pub(crate) struct ResOut {
    pub(crate) y: Vec<f32>,
    pub(crate) h: usize,
    pub(crate) w: usize,
    pub(crate) c: usize,
    r: CbOut,
    m: CbOut,
    e: CbOut,
    s: Option<CbOut>,
}

impl Res {
    pub(crate) fn of(r: &Resnet2d) -> Self {
        let s = Some(r.slope);
        Self {
            reduce: ConvBnH::of(&r.reduce, s),
            conv: ConvBnH::of(&r.conv, s),
            expand: ConvBnH::of(&r.expand, None),
            shortcut: r.shortcut.as_ref().map(|c| ConvBnH::of(c, None)),
            slope: r.slope as f32,
        }
    }

    pub(crate) fn refresh(&mut self) {
        for c in [Some(&mut self.reduce), Some(&mut self.conv), Some(&mut self.expand), self.shortcut.as_mut()]
            .into_iter()
            .flatten()
        {
            c.refresh();
        }
    }

    pub(crate) fn forward(&self, v: View<'_>) -> ResOut {
        let r = self.reduce.forward(v);
        let m = self.conv.forward(v.with(&r.n.y, r.h, r.w, self.reduce.out_width()));
        let mut s = self.shortcut.as_ref().map(|sc| sc.forward_res(v, None, None));
        let short = s.as_ref().map_or(v.x, |s| &s.n.y[..]);
        let mid = v.with(&m.n.y, m.h, m.w, self.conv.out_width());
        let mut e = self.expand.forward_res(mid, Some(short), Some(self.slope));
        let y = std::mem::take(&mut e.n.y);
        if let Some(s) = &mut s {
            s.n.y = Vec::new();
        }
        let (h, w, c) = (m.h, m.w, self.expand.out_width());
        ResOut { y, h, w, c, r, m, e, s }
    }

    /// The gradient of the block's input from that of its output.
    pub(crate) fn backward(&mut self, v: View<'_>, out: &ResOut, dy: Vec<f32>) -> Vec<f32> {
        self.backward_with_head(v, out, dy, None)
    }

    /// [`Res::backward`] where a head also reads the block's output: `head` with its output's
    /// gradient, whose input gradient joins `dy` in the expansion's first pass (and whose
    /// weight gradient is taken there). The input gradient accumulates into the residual's.
    pub(crate) fn backward_with_head(
        &mut self,
        v: View<'_>,
        out: &ResOut,
        dy: Vec<f32>,
        head: Option<(&mut super::ops::Lin, &[f32])>,
    ) -> Vec<f32> {
        let mid = v.with(&out.m.n.y, out.m.h, out.m.w, self.conv.out_width());
        // the expansion's activation is the block's: its output is the block's output
        let opts = BackOpts { slope: Some(self.slope), dx: Dx::New, keep_du: true, head };
        let (dm, du) = self.expand.backward_with(mid, &out.e, &out.y, dy, opts);
        let red = v.with(&out.r.n.y, out.r.h, out.r.w, self.reduce.out_width());
        let dr = self.conv.backward(red, &out.m, dm.unwrap_or_default(), true).unwrap_or_default();
        // the residual's gradient (through the shortcut's projection when there is one), then
        // the main branch's added to it
        let du = du.unwrap_or_default();
        let mut dx = match (&mut self.shortcut, &out.s) {
            (Some(sc), Some(so)) => {
                sc.backward_with(v, so, &[], du, ConvBnH::opts(None, Dx::New, false)).0.unwrap_or_default()
            }
            _ => du,
        };
        let slope = self.reduce.slope;
        self.reduce.backward_with(v, &out.r, &out.r.n.y, dr, ConvBnH::opts(slope, Dx::Add(&mut dx), false));
        dx
    }

    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        for c in [Some(&mut self.reduce), Some(&mut self.conv), Some(&mut self.expand), self.shortcut.as_mut()]
            .into_iter()
            .flatten()
        {
            c.params(out);
        }
    }
}

/// The adjoint of [`upsample_rows`]: the gradient of the `[b, h, w, c]` input from that of the
/// `[b, oh, ow, c]` output.
fn upsample_back(dy: &[f32], [b, h, w, c]: [usize; 4], oh: usize, ow: usize) -> Vec<f32> {
    let (ty, tx) = (bilinear_taps(oh, h), bilinear_taps(ow, w));
    // columns first: per output row, its w input columns
    let mut dtmp = vec![0.0f32; b * oh * w * c];
    dtmp.par_chunks_mut(w * c).enumerate().for_each(|(row, t)| {
        let src = &dy[row * ow * c..(row + 1) * ow * c];
        for (col, d) in src.chunks_exact(c).enumerate() {
            for &(j, f) in &tx[col] {
                t[j * c..(j + 1) * c].iter_mut().zip(d).for_each(|(a, v)| *a += f * v);
            }
        }
    });
    // then rows: input row j of map bi sums the output rows that read it
    let mut rows_of: Vec<Vec<(usize, f32)>> = vec![Vec::new(); h];
    for (r, taps) in ty.iter().enumerate() {
        for &(j, f) in taps {
            rows_of[j].push((r, f));
        }
    }
    let mut dx = vec![0.0f32; b * h * w * c];
    dx.par_chunks_mut(w * c).enumerate().for_each(|(row, d)| {
        let (bi, j) = (row / h, row % h);
        for &(r, f) in &rows_of[j] {
            let src = &dtmp[(bi * oh + r) * w * c..(bi * oh + r + 1) * w * c];
            d.iter_mut().zip(src).for_each(|(a, v)| *a += f * v);
        }
    });
    dx
}

/// The U-Net ([`Unet`]).
#[derive(Clone, Debug)]
pub(crate) struct Unet2 {
    levels: Vec<Vec<Res>>,
    decoder: Vec<ConvBnH>,
}

/// The U-Net's forward state.
#[derive(Debug)]
pub(crate) struct UnetOut {
    /// Block outputs by level.
    blocks: Vec<Vec<ResOut>>,
    /// Per decoder step: the concatenated input `[up | skip]`, its channels, and the output.
    dec: Vec<(Vec<f32>, [usize; 2], CbOut)>,
}

impl UnetOut {
    /// The output map's rows.
    pub(crate) fn y(&self) -> &[f32] {
        match self.dec.last() {
            Some(d) => &d.2.n.y,
            None => self.blocks.last().and_then(|l| l.last()).map_or(&[], |b| &b.y),
        }
    }
}

impl Unet2 {
    pub(crate) fn of(u: &Unet) -> Self {
        Self {
            levels: u.levels.iter().map(|l| l.iter().map(Res::of).collect()).collect(),
            decoder: u.decoder.iter().map(|c| ConvBnH::of(c, Some(u.slope))).collect(),
        }
    }

    pub(crate) fn refresh(&mut self) {
        self.levels.iter_mut().flatten().for_each(Res::refresh);
        self.decoder.iter_mut().for_each(ConvBnH::refresh);
    }

    pub(crate) fn forward(&self, grid: View<'_>) -> UnetOut {
        let mut blocks: Vec<Vec<ResOut>> = Vec::new();
        for level in &self.levels {
            let mut outs: Vec<ResOut> = Vec::new();
            for blk in level {
                let prev = outs.last().or_else(|| blocks.last().and_then(|l| l.last()));
                let v = prev.map_or(grid, |p| grid.with(&p.y, p.h, p.w, p.c));
                outs.push(blk.forward(v));
            }
            blocks.push(outs);
        }
        let mut dec: Vec<(Vec<f32>, [usize; 2], CbOut)> = Vec::new();
        let levels = blocks.len();
        for (d, l) in (0..levels.saturating_sub(1)).rev().enumerate() {
            let top = blocks[levels - 1].last().map(|b| (&b.y[..], b.h, b.w, b.c));
            let (x, h, w, c) = match dec.last() {
                Some((_, [_, _], o)) => (&o.n.y[..], o.h, o.w, self.decoder[d - 1].out_width()),
                None => top.unwrap_or((&[], 0, 0, 0)),
            };
            let skip = blocks[l].last().unwrap_or_else(|| unreachable!("every level has a block"));
            let up = upsample_rows(x, [grid.b, h, w, c], skip.h, skip.w);
            let cat = concat(&up, c, &skip.y, skip.c);
            let out = self.decoder[d].forward(grid.with(&cat, skip.h, skip.w, c + skip.c));
            dec.push((cat, [c, skip.c], out));
        }
        UnetOut { blocks, dec }
    }

    /// The gradient of the input grid from that of the output.
    pub(crate) fn backward(&mut self, grid: View<'_>, out: UnetOut, dy: Vec<f32>) -> Vec<f32> {
        let UnetOut { blocks, mut dec } = out;
        let levels = blocks.len();
        let mut dskips: Vec<Option<Vec<f32>>> = vec![None; levels];
        let mut dx = dy;
        for (d, l) in (0..levels.saturating_sub(1)).rev().enumerate().collect::<Vec<_>>().into_iter().rev() {
            let (cat, [c, cs], o) = dec.pop().unwrap_or_else(|| unreachable!("one output per decoder step"));
            let skip = blocks[l].last().unwrap_or_else(|| unreachable!("every level has a block"));
            let dcat =
                self.decoder[d].backward(grid.with(&cat, skip.h, skip.w, c + cs), &o, dx, true).unwrap_or_default();
            let n = skip.h * skip.w * grid.b;
            let mut dup = vec![0.0f32; n * c];
            let mut dskip = vec![0.0f32; n * cs];
            dup.par_chunks_mut(c).zip(dskip.par_chunks_mut(cs)).enumerate().for_each(|(r, (u, s))| {
                u.copy_from_slice(&dcat[r * (c + cs)..r * (c + cs) + c]);
                s.copy_from_slice(&dcat[r * (c + cs) + c..(r + 1) * (c + cs)]);
            });
            dskips[l] = Some(dskip);
            // the coarse map that was upsampled
            let (h, w) = match d {
                0 => blocks[levels - 1].last().map_or((0, 0), |b| (b.h, b.w)),
                _ => dec.last().map_or((0, 0), |p| (p.2.h, p.2.w)),
            };
            dx = upsample_back(&dup, [grid.b, h, w, c], skip.h, skip.w);
        }
        for l in (0..levels).rev() {
            if let Some(sk) = dskips[l].take() {
                dx.iter_mut().zip(&sk).for_each(|(a, b)| *a += b);
            }
            for i in (0..blocks[l].len()).rev() {
                let prev = if i > 0 {
                    Some(&blocks[l][i - 1])
                } else if l > 0 {
                    blocks[l - 1].last()
                } else {
                    None
                };
                let v = prev.map_or(grid, |p| grid.with(&p.y, p.h, p.w, p.c));
                dx = self.levels[l][i].backward(v, &blocks[l][i], dx);
            }
        }
        dx
    }

    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        self.levels.iter_mut().flatten().for_each(|r| r.params(out));
        self.decoder.iter_mut().for_each(|c| c.params(out));
    }
}

/// A propagation step ([`PropagationBlock`]).
#[derive(Clone, Debug)]
pub(crate) struct Step {
    pub(crate) resnets: Vec<Res>,
}

impl Step {
    pub(crate) fn of(p: &PropagationBlock) -> Self {
        Self { resnets: p.resnets.iter().map(Res::of).collect() }
    }
}

/// The projection of the level-0 features `[N0, c]` onto the grid: per cell the max over its
/// points and 0, and per value the winning point (`u32::MAX`: the 0).
pub(crate) fn project(features: &[f32], c: usize, pyr: &InputPyramid) -> (Vec<f32>, Vec<u32>) {
    let n0 = pyr.num_points();
    let k = pyr.grid_pools_k.max(1);
    let cells = pyr.batch * pyr.grid_size * pyr.grid_size;
    let mut grid = vec![0.0f32; cells * c];
    let mut arg = vec![u32::MAX; cells * c];
    grid.par_chunks_mut(c).zip(arg.par_chunks_mut(c)).enumerate().for_each(|(cell, (g, a))| {
        for &p in pyr.grid_pools.get(cell * k..(cell + 1) * k).unwrap_or(&[]) {
            if (p as usize) < n0 {
                for ch in 0..c {
                    let v = features[p as usize * c + ch];
                    if v > g[ch] {
                        g[ch] = v;
                        a[ch] = p;
                    }
                }
            }
        }
    });
    (grid, arg)
}

/// The adjoint of [`project`]: each winning point receives its cell's gradient.
pub(crate) fn project_back(dgrid: &[f32], arg: &[u32], c: usize, n0: usize) -> Vec<f32> {
    let mut d = vec![0.0f32; n0 * c];
    for (i, (&g, &p)) in dgrid.iter().zip(arg).enumerate() {
        if p != u32::MAX {
            d[p as usize * c + i % c] += g;
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize, seed: usize) -> Vec<f32> {
        (0..n).map(|i| (((i + seed) * 7919) % 1013) as f32 / 1013.0 - 0.5).collect()
    }

    fn dot(a: &[f32], b: &[f32]) -> f64 {
        a.iter().zip(b).map(|(x, y)| f64::from(*x) * f64::from(*y)).sum()
    }

    /// ⟨gather(x), y⟩ = ⟨x, col2im(y)⟩ for every stride and kernel size.
    #[test]
    fn col2im_is_the_adjoint_of_the_gather() {
        for (k3, s, h, w) in [(true, 1, 7, 6), (true, 2, 7, 6), (false, 2, 5, 8), (true, 2, 8, 9)] {
            let (b, c) = (2, 3);
            let (ho, wo) = (out_size(h, s), out_size(w, s));
            let x = values(b * h * w * c, 1);
            let v = View { x: &x, b, h, w, c };
            let width = if k3 { 9 * c } else { c };
            let src = RowSource::Grid { x: &x, c, h, w, s, ho, wo, k3 };
            let cols = src.gather(0, b * ho * wo, width);
            let y = values(cols.len(), 5);
            let back = col2im(&y, v, ho, wo, k3, s);
            let (l, r) = (dot(&cols, &y), dot(&x, &back));
            assert!((l - r).abs() < 1e-4 * (1.0 + l.abs()), "{l} vs {r} (k3 {k3}, s {s})");
        }
    }

    #[test]
    fn upsample_back_is_the_adjoint_of_upsampling() {
        for (h, w, oh, ow) in [(24, 24, 48, 48), (48, 48, 95, 95), (3, 5, 7, 4)] {
            let dims = [2, h, w, 3];
            let x = values(2 * h * w * 3, 2);
            let up = upsample_rows(&x, dims, oh, ow);
            let y = values(up.len(), 7);
            let back = upsample_back(&y, dims, oh, ow);
            let (l, r) = (dot(&up, &y), dot(&x, &back));
            assert!((l - r).abs() < 1e-4 * (1.0 + l.abs()), "{l} vs {r}");
        }
    }
}

#[cfg(test)]
mod timing {
    use super::*;
    use std::time::Instant;

    /// `cargo test --release -p foresee-net --lib block_timing -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn block_timing() {
        let device = burn::prelude::Device::flex().autodiff();
        let block = Resnet2d::new(32, 32, 1, 0.1, 0.1, &device);
        let (g, c) = (95, 32);
        let x: Vec<f32> = (0..g * g * c).map(|i| ((i * 7919) % 1013) as f32 / 1013.0 - 0.5).collect();
        let v = View { x: &x, b: 1, h: g, w: g, c };
        let mut h = Res::of(&block);
        let time = |name: &str, f: &mut dyn FnMut()| {
            f();
            let mut v: Vec<f64> = (0..25)
                .map(|_| {
                    let t = Instant::now();
                    f();
                    t.elapsed().as_secs_f64() * 1e3
                })
                .collect();
            v.sort_by(f64::total_cmp);
            eprintln!("{name:<34} {:7.3} ms", v[12]);
        };
        let hh = h.clone();
        time("block forward", &mut || {
            std::hint::black_box(hh.forward(v));
        });
        let out = h.forward(v);
        time("block backward", &mut || {
            std::hint::black_box(h.backward(v, &out, x.clone()));
        });
        let mv = v.with(&out.m.n.y, g, g, 8);
        let rv = v.with(&out.r.n.y, g, g, 8);
        let d8: Vec<f32> = out.m.n.y.clone();
        let mut e = hh.expand.clone();
        time("  expand backward", &mut || {
            std::hint::black_box(e.backward_with(
                mv,
                &out.e,
                &out.y,
                x.clone(),
                ConvBnH::opts(Some(0.1), Dx::New, true),
            ));
        });
        let mut c3 = hh.conv.clone();
        time("  3×3 backward", &mut || {
            std::hint::black_box(c3.backward(rv, &out.m, d8.clone(), true));
        });
        let mut r = hh.reduce.clone();
        time("  reduce backward", &mut || {
            std::hint::black_box(r.backward(v, &out.r, d8.clone(), true));
        });
        let (src3, _, _) = c3.src(rv);
        time("    3×3 LinBn backward (no dx)", &mut || {
            std::hint::black_box(c3.lb.backward(src3, &out.m.n, &out.m.n.y, d8.clone(), Some(0.1), false, false));
        });
        time("    3×3 flip product", &mut || {
            std::hint::black_box(
                c3.flip
                    .as_ref()
                    .unwrap()
                    .run(RowSource::Grid { x: &d8, c: 8, h: g, w: g, s: 1, ho: g, wo: g, k3: true }, g * g),
            );
        });
        let (src1, _, _) = e.src(mv);
        time("    expand LinBn backward (dx)", &mut || {
            std::hint::black_box(e.lb.backward(src1, &out.e.n, &out.y, x.clone(), Some(0.1), true, true));
        });
        time("    expand LinBn backward (no dx)", &mut || {
            std::hint::black_box(e.lb.backward(src1, &out.e.n, &out.y, x.clone(), Some(0.1), false, false));
        });
        time("    clone 32 ch", &mut || {
            std::hint::black_box(x.clone());
        });
        time("  reduce forward", &mut || {
            std::hint::black_box(hh.reduce.forward(v));
        });
        time("  3×3 forward", &mut || {
            std::hint::black_box(hh.conv.forward(rv));
        });
        time("  expand forward (residual)", &mut || {
            std::hint::black_box(hh.expand.forward_res(mv, Some(&x), Some(0.1)));
        });
    }
}
