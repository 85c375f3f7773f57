//! The 3D backbone of the host training engine: unary blocks, KPConv, the max-pool shortcut
//! and nearest upsampling, forward with the caches of their backward passes.

use rayon::prelude::*;

use crate::backbone::{Backbone, ConvBlock, UnaryBlock};
use crate::fast::{Lanes, Neighbours, ROWS, RowSource, ScatterGeo, aggregate, lrelu, scatter_row};
use crate::pyramid::InputPyramid;

use super::ops::{Bn, Lin, LinBn, Normed, P, Transpose};

/// burn's `BatchNorm` keeps a biased running variance.
const BURN_RULE: bool = false;

/// Linear (+ batch norm) (+ LeakyReLU): [`UnaryBlock`].
#[derive(Clone, Debug)]
pub(crate) struct Unary {
    lb: LinBn,
    slope: Option<f32>,
}

impl Unary {
    pub(crate) fn of(u: &UnaryBlock) -> Self {
        let lb = LinBn { lin: Lin::of(&u.linear), bn: u.bn.as_ref().map(|b| Bn::of(b, BURN_RULE)) };
        Self { lb, slope: u.slope.map(|s| s as f32) }
    }

    fn refresh(&mut self) {
        self.lb.refresh();
    }

    pub(crate) fn forward(&self, x: &[f32]) -> Normed {
        self.lb.forward(RowSource::Rows { x, c: self.lb.lin.i }, x.len() / self.lb.lin.i, None, self.slope)
    }

    /// The gradient of the input `x` from that of the output (`None`: only the weights').
    pub(crate) fn backward(&mut self, x: &[f32], out: &Normed, dy: Vec<f32>, need_dx: bool) -> Option<Vec<f32>> {
        let src = RowSource::Rows { x, c: self.lb.lin.i };
        self.lb.backward(src, out, &out.y, dy, self.slope, need_dx, false).dx
    }

    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        self.lb.params(out);
    }
}

/// One KPConv application's geometry: queries, support, neighbour rows and their transpose.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geo<'a> {
    pub(crate) q: &'a [[f32; 3]],
    pub(crate) s: &'a [[f32; 3]],
    pub(crate) rows: &'a [u32],
    pub(crate) slots: usize,
    pub(crate) t: &'a Transpose,
}

/// A KPConv's aggregation (its weights are a [`LinBn`] of the block).
#[derive(Clone, Debug)]
struct KpConvLayer {
    lanes: Lanes,
    cin: usize,
}

impl KpConvLayer {
    /// `acc [M, K·Cin]`: per query and kernel point, the influence-weighted sum of its
    /// neighbours' features `x`.
    fn aggregate(&self, x: &[f32], geo: Geo<'_>) -> Vec<f32> {
        let (k, cin, m) = (self.lanes.k, self.cin, geo.q.len());
        let mut acc = vec![0.0f32; m * k * cin];
        acc.par_chunks_mut(ROWS * k * cin).enumerate().for_each(|(blk, a)| {
            for (r, row) in a.chunks_exact_mut(k * cin).enumerate() {
                let q = blk * ROWS + r;
                let nb =
                    Neighbours { x, q: geo.q[q], support: geo.s, rows: &geo.rows[q * geo.slots..(q + 1) * geo.slots] };
                aggregate(&self.lanes, cin, &nb, row);
            }
        });
        acc
    }

    /// The adjoint of [`KpConvLayer::aggregate`]: the gradient of the support features from that of
    /// `acc`, each support row summing over the queries that read it (the transpose).
    fn scatter(&self, dacc: &[f32], geo: Geo<'_>) -> Vec<f32> {
        let cin = self.cin;
        let mut dx = vec![0.0f32; geo.s.len() * cin];
        let g = ScatterGeo { queries: geo.q, slots: geo.slots, dacc };
        dx.par_chunks_mut(ROWS * cin).enumerate().for_each(|(blk, d)| {
            for (r, drow) in d.chunks_exact_mut(cin).enumerate() {
                let j = blk * ROWS + r;
                scatter_row(&self.lanes, cin, geo.s[j], geo.t.of(j), g, drow);
            }
        });
        dx
    }
}

/// A [`ConvBlock`]: `simple` or `resnetb[_strided]`.
#[derive(Clone, Debug)]
pub(crate) struct Block {
    unary1: Option<Unary>,
    kp: KpConvLayer,
    /// The KPConv's weights with the block's batch norm after them.
    conv: LinBn,
    /// `resnetb`'s output projection (batch norm, no activation of its own: the residual's
    /// LeakyReLU comes after the sum).
    unary2: Option<LinBn>,
    shortcut: Option<Unary>,
    simple: bool,
    strided: bool,
    slope: f32,
}

/// A block's output and its caches.
#[derive(Clone, Debug)]
pub(crate) struct BlockOut {
    pub(crate) y: Vec<f32>,
    u1: Option<Normed>,
    acc: Vec<f32>,
    /// The KPConv branch after its batch norm and activation (its `y` moved to the block's
    /// output when simple).
    h: Normed,
    u2: Option<Normed>,
    /// The max-pooled shortcut input and, per value, the winning slot (`u16::MAX`: the zero
    /// shadow).
    pool: Option<(Vec<f32>, Vec<u16>)>,
    sc: Option<Normed>,
}

impl Block {
    pub(crate) fn of(b: &ConvBlock) -> Self {
        let conv = &b.conv;
        Self {
            unary1: b.unary1.as_ref().map(Unary::of),
            kp: KpConvLayer { lanes: Lanes::new(&conv.kernel_points, conv.extent_m), cin: conv.in_channels },
            conv: LinBn { lin: Lin::new(P::of(&conv.weight), None), bn: Some(Bn::of(&b.bn, BURN_RULE)) },
            unary2: b
                .unary2
                .as_ref()
                .map(|u| LinBn { lin: Lin::of(&u.linear), bn: u.bn.as_ref().map(|b| Bn::of(b, BURN_RULE)) }),
            shortcut: b.shortcut.as_ref().map(Unary::of),
            simple: b.simple,
            strided: b.strided,
            slope: b.slope as f32,
        }
    }

    fn refresh(&mut self) {
        for u in self.unary1.iter_mut().chain(self.shortcut.iter_mut()) {
            u.refresh();
        }
        self.conv.refresh();
        if let Some(u) = &mut self.unary2 {
            u.refresh();
        }
    }

    pub(crate) fn forward(&self, x: &[f32], geo: Geo<'_>) -> BlockOut {
        let u1 = self.unary1.as_ref().map(|u| u.forward(x));
        let hin = u1.as_ref().map_or(x, |u| &u.y);
        let acc = self.kp.aggregate(hin, geo);
        let kc = self.conv.lin.i;
        let mut h = self.conv.forward(RowSource::Rows { x: &acc, c: kc }, geo.q.len(), None, Some(self.slope));
        if self.simple {
            let y = std::mem::take(&mut h.y);
            return BlockOut { y, u1, acc, h, u2: None, pool: None, sc: None };
        }
        let cin = x.len() / geo.s.len().max(1);
        let pool = self.strided.then(|| max_pool(x, cin, geo));
        let sin = pool.as_ref().map_or(x, |p| &p.0);
        let sc = self.shortcut.as_ref().map(|u| u.forward(sin));
        let short = sc.as_ref().map_or(sin, |s| &s.y);
        // the output projection, the residual and the activation in one pass
        let (mut u2, y) = match &self.unary2 {
            Some(u) => {
                let mut o =
                    u.forward(RowSource::Rows { x: &h.y, c: u.lin.i }, geo.q.len(), Some(short), Some(self.slope));
                let y = std::mem::take(&mut o.y);
                (Some(o), y)
            }
            None => {
                let y = h.y.iter().zip(short).map(|(a, b)| lrelu(a + b, self.slope)).collect();
                (None, y)
            }
        };
        if let Some(u) = &mut u2 {
            u.y = Vec::new();
        }
        BlockOut { y, u1, acc, h, u2, pool, sc }
    }

    /// The gradient of the block's input `x` from that of its output (`None` unless asked).
    pub(crate) fn backward(
        &mut self,
        x: &[f32],
        geo: Geo<'_>,
        out: BlockOut,
        dy: Vec<f32>,
        need_dx: bool,
    ) -> Option<Vec<f32>> {
        let slope = Some(self.slope);
        // the output projection and the residual (or, when simple, nothing: the output is the
        // KPConv branch's activation)
        let (dh, dshort) = if self.simple {
            (dy, None)
        } else {
            match (&mut self.unary2, &out.u2) {
                (Some(u), Some(o)) => {
                    let src = RowSource::Rows { x: &out.h.y, c: u.lin.i };
                    let b = u.backward(src, o, &out.y, dy, slope, true, true);
                    (b.dx.unwrap_or_default(), b.du)
                }
                _ => {
                    let mut d = dy;
                    d.iter_mut().zip(&out.y).for_each(|(d, &y)| *d *= if y < 0.0 { self.slope } else { 1.0 });
                    (d.clone(), Some(d))
                }
            }
        };
        // the KPConv branch: activation, batch norm, the product with the weights, the
        // aggregation, unary1
        let kc = self.conv.lin.i;
        let hy = if self.simple { &out.y } else { &out.h.y };
        let need_hin = need_dx || self.unary1.is_some();
        let b = self.conv.backward(RowSource::Rows { x: &out.acc, c: kc }, &out.h, hy, dh, slope, need_hin, false);
        let dhin = b.dx.map(|dacc| self.kp.scatter(&dacc, geo));
        let mut dx = match (&mut self.unary1, &out.u1) {
            (Some(u), Some(o)) => u.backward(x, o, dhin.unwrap_or_default(), need_dx),
            _ => dhin,
        };
        let Some(dshort) = dshort else { return dx };
        // the shortcut: projection, then the max pool of strided blocks
        let sin = out.pool.as_ref().map_or(x, |p| &p.0);
        let dsin = match (&mut self.shortcut, &out.sc) {
            (Some(u), Some(o)) => u.backward(sin, o, dshort, need_dx),
            _ => Some(dshort),
        };
        if let (Some(d), Some(dxv)) = (dsin, dx.as_mut()) {
            match &out.pool {
                Some((_, arg)) => pool_back(&d, arg, geo, dxv),
                None => dxv.iter_mut().zip(&d).for_each(|(a, b)| *a += b),
            }
        }
        dx
    }

    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        if let Some(u) = &mut self.unary1 {
            u.params(out);
        }
        self.conv.params(out);
        if let Some(u) = &mut self.unary2 {
            u.params(out);
        }
        if let Some(u) = &mut self.shortcut {
            u.params(out);
        }
    }
}

/// Max over each query's neighbour rows (a shadow row counts as 0), and the winning slot of
/// each value.
fn max_pool(x: &[f32], c: usize, geo: Geo<'_>) -> (Vec<f32>, Vec<u16>) {
    let m = geo.q.len();
    let n = geo.s.len();
    let mut out = vec![0.0f32; m * c];
    let mut arg = vec![u16::MAX; m * c];
    out.par_chunks_mut(c).zip(arg.par_chunks_mut(c)).enumerate().for_each(|(q, (o, a))| {
        let mut first = true;
        for (slot, &j) in geo.rows[q * geo.slots..(q + 1) * geo.slots].iter().enumerate() {
            let j = j as usize;
            for ch in 0..c {
                let (val, who) = if j < n { (x[j * c + ch], slot as u16) } else { (0.0, u16::MAX) };
                if first || val > o[ch] {
                    o[ch] = val;
                    a[ch] = who;
                }
            }
            first = false;
        }
    });
    (out, arg)
}

/// `dx[j] += d[q]` for every value of `j` that won its query's max pool.
fn pool_back(d: &[f32], arg: &[u16], geo: Geo<'_>, dx: &mut [f32]) {
    let c = d.len() / geo.q.len().max(1);
    dx.par_chunks_mut(c).enumerate().for_each(|(j, row)| {
        for &e in geo.t.of(j) {
            let (q, slot) = (e as usize / geo.slots, (e as usize % geo.slots) as u16);
            for ch in 0..c {
                if arg[q * c + ch] == slot {
                    row[ch] += d[q * c + ch];
                }
            }
        }
    });
}

/// The transposes of every neighbour, pooling and upsampling matrix of a pyramid.
#[derive(Clone, Debug)]
pub(crate) struct Transposes {
    neighbors: Vec<Transpose>,
    pools: Vec<Transpose>,
    upsamples: Vec<Transpose>,
}

impl Transposes {
    pub(crate) fn new(pyr: &InputPyramid) -> Self {
        let nl = pyr.levels.len();
        let mut t = Self { neighbors: Vec::new(), pools: Vec::new(), upsamples: Vec::new() };
        let jobs: Vec<(usize, usize)> = (0..nl).flat_map(|l| [(0, l), (1, l), (2, l)]).collect();
        let built: Vec<Transpose> = jobs
            .par_iter()
            .map(|&(kind, l)| {
                let lv = &pyr.levels[l];
                match kind {
                    0 => Transpose::new(&lv.neighbors, lv.points.len()),
                    1 if l + 1 < nl => Transpose::new(&lv.pools, lv.points.len()),
                    2 if l + 1 < nl => Transpose::new(&lv.upsamples, pyr.levels[l + 1].points.len()),
                    _ => Transpose::default(),
                }
            })
            .collect();
        for (b, &(kind, _)) in built.into_iter().zip(&jobs) {
            [&mut t.neighbors, &mut t.pools, &mut t.upsamples][kind].push(b);
        }
        t
    }
}

/// The backbone: encoder blocks, decoder unaries and the two point heads.
#[derive(Clone, Debug)]
pub(crate) struct Backbone3 {
    encoder: Vec<Block>,
    decoder: Vec<Unary>,
    head_mlp: Unary,
    head_softmax: Unary,
}

/// The backbone's forward state.
#[derive(Debug)]
pub(crate) struct BackboneOut {
    enc: Vec<BlockOut>,
    /// Per decoder step: its input (upsampled ⊕ skip) and its output.
    dec: Vec<(Vec<f32>, Normed)>,
    mlp: Normed,
    /// The 3D logits.
    pub(crate) logits: Normed,
}

impl BackboneOut {
    /// The level-0 decoder features (projected to 2D).
    pub(crate) fn features(&self) -> &[f32] {
        self.dec.last().map_or_else(|| &self.enc[0].y[..], |d| &d.1.y[..])
    }
}

impl Backbone3 {
    pub(crate) fn of(b: &Backbone) -> Self {
        Self {
            encoder: b.encoder.iter().map(Block::of).collect(),
            decoder: b.decoder.iter().map(Unary::of).collect(),
            head_mlp: Unary::of(&b.head_mlp),
            head_softmax: Unary::of(&b.head_softmax),
        }
    }

    /// Rebuilds every product from the weights after an update.
    pub(crate) fn refresh(&mut self) {
        self.encoder.iter_mut().for_each(Block::refresh);
        self.decoder.iter_mut().chain([&mut self.head_mlp, &mut self.head_softmax]).for_each(Unary::refresh);
    }

    fn geo<'a>(pyr: &'a InputPyramid, t: &'a Transposes, l: usize, strided: bool) -> Geo<'a> {
        if strided {
            let below = &pyr.levels[l - 1];
            Geo {
                q: &pyr.levels[l].points,
                s: &below.points,
                rows: &below.pools,
                slots: below.pools_k,
                t: &t.pools[l - 1],
            }
        } else {
            let lv = &pyr.levels[l];
            Geo { q: &lv.points, s: &lv.points, rows: &lv.neighbors, slots: lv.neighbors_k, t: &t.neighbors[l] }
        }
    }

    pub(crate) fn forward(&self, pyr: &InputPyramid, t: &Transposes) -> BackboneOut {
        let nl = pyr.levels.len();
        let mut enc = vec![self.encoder[0].forward(&pyr.features, Self::geo(pyr, t, 0, false))];
        for l in 1..nl {
            let x = &enc[enc.len() - 1].y;
            let s = self.encoder[2 * l - 1].forward(x, Self::geo(pyr, t, l, true));
            let r = self.encoder[2 * l].forward(&s.y, Self::geo(pyr, t, l, false));
            enc.push(s);
            enc.push(r);
        }
        let mut dec: Vec<(Vec<f32>, Normed)> = Vec::new();
        for (d, l) in (0..nl - 1).rev().enumerate() {
            let coarse = dec.last().map_or_else(|| &enc[enc.len() - 1].y[..], |p| &p.1.y[..]);
            let skip = &enc[if l == 0 { 0 } else { 2 * l }].y;
            let lv = &pyr.levels[l];
            let (n, nc) = (lv.points.len(), pyr.levels[l + 1].points.len());
            let (c, cs) = (coarse.len() / nc.max(1), skip.len() / n.max(1));
            let mut cat = vec![0.0f32; n * (c + cs)];
            cat.par_chunks_mut(c + cs).enumerate().for_each(|(r, row)| {
                let j = lv.upsamples[r] as usize;
                if j < nc {
                    row[..c].copy_from_slice(&coarse[j * c..(j + 1) * c]);
                }
                row[c..].copy_from_slice(&skip[r * cs..(r + 1) * cs]);
            });
            let out = self.decoder[d].forward(&cat);
            dec.push((cat, out));
        }
        let feats = dec.last().map_or_else(|| &enc[0].y[..], |d| &d.1.y[..]);
        let mlp = self.head_mlp.forward(feats);
        let logits = self.head_softmax.forward(&mlp.y);
        BackboneOut { enc, dec, mlp, logits }
    }

    /// Backward from the gradients of the 3D logits and of the features (from the 2D part).
    pub(crate) fn backward(
        &mut self,
        pyr: &InputPyramid,
        t: &Transposes,
        out: BackboneOut,
        dlogits: Vec<f32>,
        dfeatures: Vec<f32>,
    ) {
        let BackboneOut { mut enc, mut dec, mlp, logits } = out;
        let nl = pyr.levels.len();
        let dmlp = self.head_softmax.backward(&mlp.y, &logits, dlogits, true).unwrap_or_default();
        let mut dx = {
            let feats = dec.last().map_or_else(|| &enc[0].y[..], |d| &d.1.y[..]);
            let mut d = self.head_mlp.backward(feats, &mlp, dmlp, true).unwrap_or_default();
            d.iter_mut().zip(&dfeatures).for_each(|(a, b)| *a += b);
            d
        };
        // decoder, finest step first; the skip gradients wait for their encoder blocks
        let mut dskips: Vec<Option<Vec<f32>>> = vec![None; nl];
        for (d, l) in (0..nl - 1).rev().enumerate().collect::<Vec<_>>().into_iter().rev() {
            let (cat, o) = dec.pop().unwrap_or_else(|| unreachable!("one decoder output per step"));
            let dcat = self.decoder[d].backward(&cat, &o, dx, true).unwrap_or_default();
            let lv = &pyr.levels[l];
            let (n, nc) = (lv.points.len(), pyr.levels[l + 1].points.len());
            let width = dcat.len() / n.max(1);
            let cs = enc[if l == 0 { 0 } else { 2 * l }].y.len() / n.max(1);
            let c = width - cs;
            let mut dskip = vec![0.0f32; n * cs];
            dskip.par_chunks_mut(cs.max(1)).enumerate().for_each(|(r, row)| {
                row.copy_from_slice(&dcat[r * width + c..(r + 1) * width]);
            });
            let tu = &t.upsamples[l];
            let mut dcoarse = vec![0.0f32; nc * c];
            dcoarse.par_chunks_mut(c.max(1)).enumerate().for_each(|(j, row)| {
                for &r in tu.of(j) {
                    let src = &dcat[r as usize * width..r as usize * width + c];
                    row.iter_mut().zip(src).for_each(|(a, b)| *a += b);
                }
            });
            dskips[l] = Some(dskip);
            dx = dcoarse;
        }
        // encoder, coarsest level first
        for l in (1..nl).rev() {
            let r = enc.pop().unwrap_or_else(|| unreachable!("two blocks per level"));
            let s = enc.pop().unwrap_or_else(|| unreachable!("two blocks per level"));
            let ds = self.encoder[2 * l].backward(&s.y, Self::geo(pyr, t, l, false), r, dx, true).unwrap_or_default();
            let below = &enc[enc.len() - 1].y;
            let mut d =
                self.encoder[2 * l - 1].backward(below, Self::geo(pyr, t, l, true), s, ds, true).unwrap_or_default();
            if let Some(sk) = dskips[l - 1].take() {
                d.iter_mut().zip(&sk).for_each(|(a, b)| *a += b);
            }
            dx = d;
        }
        let first = enc.pop().unwrap_or_else(|| unreachable!("the first block"));
        let _ = self.encoder[0].backward(&pyr.features, Self::geo(pyr, t, 0, false), first, dx, false);
    }

    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        self.encoder.iter_mut().for_each(|b| b.params(out));
        self.decoder.iter_mut().for_each(|u| u.params(out));
        self.head_mlp.params(out);
        self.head_softmax.params(out);
    }
}
