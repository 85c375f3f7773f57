//! The building blocks of the host training engine on rows `[n, c]`: trainable tensors, linear
//! maps and batch norm with their backward passes, LeakyReLU's derivative, and the ordered
//! block reductions that keep every sum independent of the number of threads.

use burn::module::{Param, ParamId, RunningState};
use burn::nn::{BatchNorm, Linear};
use burn::prelude::*;
use rayon::prelude::*;

use crate::fast::{Dense, ROWS, RowSource};

/// A float tensor of the model copied to the host: its id, its shape, its values, and its
/// gradient when it is trained (a batch norm's running statistics are not).
#[derive(Clone, Debug)]
pub(crate) struct P {
    pub(crate) id: ParamId,
    pub(crate) dims: Vec<usize>,
    pub(crate) w: Vec<f32>,
    pub(crate) g: Vec<f32>,
    pub(crate) trainable: bool,
}

impl P {
    pub(crate) fn of<const D: usize>(p: &Param<Tensor<D>>) -> Self {
        let t = p.val();
        let dims = t.dims().to_vec();
        let w = host(t);
        let g = vec![0.0; w.len()];
        Self { id: p.id, dims, w, g, trainable: true }
    }

    /// A running statistic (merged with any pending update first).
    fn running(state: &RunningState<Tensor<1>>) -> Self {
        struct Id(Option<ParamId>);
        impl burn::module::ModuleVisitor for Id {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                self.0 = Some(p.id);
            }
        }
        let mut id = Id(None);
        burn::module::Module::visit(state, &mut id);
        let w = host(state.value_sync());
        let id = id.0.unwrap_or_else(|| unreachable!("a running state visits its tensor"));
        Self { id, dims: vec![w.len()], w, g: Vec::new(), trainable: false }
    }
}

/// The values of a tensor, row-major.
pub(crate) fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().iter::<f32>().collect()
}

/// Number of fixed row blocks of `n` rows.
pub(crate) fn blocks(n: usize) -> usize {
    n.div_ceil(ROWS)
}

/// Adds equal-length vectors in order.
pub(crate) fn add_in_order(parts: Vec<Vec<f64>>, len: usize) -> Vec<f64> {
    let mut acc = vec![0.0f64; len];
    for p in parts {
        for (a, v) in acc.iter_mut().zip(p) {
            *a += v;
        }
    }
    acc
}

/// `Σ_blocks f(r0, r1)` over the fixed blocks of `n` rows, each giving `len` values, added in
/// block order: the same bits on any number of threads.
pub(crate) fn reduce_blocks(n: usize, len: usize, f: impl Fn(usize, usize) -> Vec<f64> + Sync) -> Vec<f64> {
    let parts: Vec<Vec<f64>> = (0..blocks(n)).into_par_iter().map(|b| f(b * ROWS, ((b + 1) * ROWS).min(n))).collect();
    add_in_order(parts, len)
}

/// A linear map of rows, `[n, i] → [n, o]` with weights `[i, o]` and an optional bias.
#[derive(Clone, Debug)]
pub(crate) struct Lin {
    pub(crate) w: P,
    pub(crate) b: Option<P>,
    pub(crate) i: usize,
    pub(crate) o: usize,
    fwd: Dense,
    bwd: Dense,
}

impl Lin {
    pub(crate) fn new(w: P, b: Option<P>) -> Self {
        let (i, o) = (w.dims[0], w.dims[1]);
        let mut fwd = Dense::product(w.w.clone(), i, o);
        if let Some(b) = &b {
            fwd.b.copy_from_slice(&b.w);
        }
        let bwd = Dense::transposed(&w.w, i, o);
        Self { w, b, i, o, fwd, bwd }
    }

    pub(crate) fn of(l: &Linear) -> Self {
        Self::new(P::of(&l.weight), l.bias.as_ref().map(P::of))
    }

    /// Rebuilds the products from the weights after an update.
    pub(crate) fn refresh(&mut self) {
        self.fwd.w.copy_from_slice(&self.w.w);
        if let Some(b) = &self.b {
            self.fwd.b.copy_from_slice(&b.w);
        }
        self.bwd = Dense::transposed(&self.w.w, self.i, self.o);
    }

    /// `src·W (+ b)` on `n` rows (gathered from a grid when `src` is one).
    pub(crate) fn forward(&self, src: RowSource<'_>, n: usize) -> Vec<f32> {
        self.fwd.run(src, n)
    }

    /// [`Lin::forward`] and, per output column, the mean and the sum of squared deviations of
    /// the output (the batch-norm statistics), taken block by block while each block of rows
    /// is still in cache (two passes over the block: no cancellation) and combined in f64.
    pub(crate) fn forward_stats(&self, src: RowSource<'_>, n: usize) -> (Vec<f32>, Moments) {
        let o = self.o;
        let mut z = vec![0.0f32; n * o];
        let parts: Vec<Moments> = z
            .par_chunks_mut(ROWS * o)
            .enumerate()
            .map(|(blk, out)| {
                self.fwd.block(src, blk * ROWS, out);
                Moments::of(out, o)
            })
            .collect();
        (z, Moments::combine(parts))
    }

    /// `dW += srcᵀ·dy` over rows `r0 .. r0 + rows` (`dy` those rows), into `part` `[i, o]`.
    pub(crate) fn weight_part(&self, src: RowSource<'_>, r0: usize, dy: &[f32], part: &mut [f32]) {
        let rows = dy.len() / self.o;
        let a = src.gather(r0, rows, self.i);
        crate::fast::grad_weights(&a, self.i, dy, self.o, part);
    }

    /// `dy·Wᵀ` for one block of rows, into `out` `[rows, i]`.
    pub(crate) fn input_part(&self, dy: &[f32], out: &mut [f32]) {
        self.bwd.block(RowSource::Rows { x: dy, c: self.o }, 0, out);
    }

    /// Adds per-block weight (and bias) gradient parts, in block order.
    pub(crate) fn add_parts(&mut self, parts: Vec<GradPart>) {
        for (w, b) in parts {
            for (g, v) in self.w.g.iter_mut().zip(w) {
                *g += v;
            }
            if let Some(bias) = &mut self.b {
                for (g, v) in bias.g.iter_mut().zip(b) {
                    *g += v as f32;
                }
            }
        }
    }

    /// `dy·Wᵀ`, `[n, o] → [n, i]`.
    pub(crate) fn back_input(&self, dy: &[f32]) -> Vec<f32> {
        self.bwd.apply(dy)
    }

    /// `dW += srcᵀ·dy` and `db += Σ_rows dy` over `n` rows.
    pub(crate) fn back_weight(&mut self, src: RowSource<'_>, dy: &[f32], n: usize) {
        let (i, o) = (self.i, self.o);
        let parts: Vec<Vec<f32>> = (0..blocks(n))
            .into_par_iter()
            .map(|b| {
                let (r0, r1) = (b * ROWS, ((b + 1) * ROWS).min(n));
                let rows = r1 - r0;
                let a = src.gather(r0, rows, i);
                let mut part = vec![0.0f32; i * o];
                crate::fast::grad_weights(&a, i, &dy[r0 * o..r1 * o], o, &mut part);
                part
            })
            .collect();
        for p in parts {
            for (g, v) in self.w.g.iter_mut().zip(p) {
                *g += v;
            }
        }
        if let Some(b) = &mut self.b {
            let sums = column_sums(dy, o);
            for (g, s) in b.g.iter_mut().zip(sums) {
                *g += s as f32;
            }
        }
    }

    /// The trainable tensors.
    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        out.push(&mut self.w);
        out.extend(self.b.as_mut());
    }
}

/// Per-column sums of rows `[n, c]` (f64, ordered blocks).
pub(crate) fn column_sums(x: &[f32], c: usize) -> Vec<f64> {
    let n = x.len() / c.max(1);
    reduce_blocks(n, c, |r0, r1| {
        let mut s = vec![0.0f64; c];
        for row in x[r0 * c..r1 * c].chunks_exact(c) {
            for (s, &v) in s.iter_mut().zip(row) {
                *s += f64::from(v);
            }
        }
        s
    })
}

/// A batch norm over the rows (statistics per column) in training mode, with its running
/// statistics: burn's `BatchNorm` rule (running variance biased) or the 2D part's
/// [`crate::unet::batch_norm_rows`] rule (running variance unbiased).
#[derive(Clone, Debug)]
pub(crate) struct Bn {
    pub(crate) gamma: P,
    pub(crate) beta: P,
    /// The running mean and variance, updated at each backward pass (every batch norm of the
    /// network takes part in the loss).
    running: [P; 2],
    momentum: f64,
    eps: f64,
    unbiased: bool,
}

/// Per-column count, mean and sum of squared deviations of a set of rows.
#[derive(Clone, Debug, Default)]
pub(crate) struct Moments {
    n: usize,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl Moments {
    /// Of the rows `x` (`c` columns), in two passes, summed in f64: a column's mean may be far
    /// larger than its spread (a KPConv's output has no bias to centre it), and a float32 mean
    /// over a block would then move the normalized values by a visible fraction.
    fn of(x: &[f32], c: usize) -> Self {
        let n = x.len() / c;
        let mut sum = vec![0.0f64; c];
        for row in x.chunks_exact(c) {
            for (s, v) in sum.iter_mut().zip(row) {
                *s += f64::from(*v);
            }
        }
        let mean: Vec<f64> = sum.iter().map(|s| s / n.max(1) as f64).collect();
        let mut m2 = vec![0.0f64; c];
        for row in x.chunks_exact(c) {
            for ((s, v), m) in m2.iter_mut().zip(row).zip(&mean) {
                let d = f64::from(*v) - m;
                *s += d * d;
            }
        }
        Self { n, mean, m2 }
    }

    /// The moments of the union (Chan, Golub and LeVeque's pairwise update), in order.
    fn combine(parts: Vec<Moments>) -> Self {
        let mut acc = Moments::default();
        for p in parts {
            if acc.n == 0 {
                acc = p;
                continue;
            }
            let n = acc.n + p.n;
            for j in 0..acc.mean.len() {
                let delta = p.mean[j] - acc.mean[j];
                acc.m2[j] += p.m2[j] + delta * delta * (acc.n * p.n) as f64 / n as f64;
                acc.mean[j] += delta * p.n as f64 / n as f64;
            }
            acc.n = n;
        }
        acc
    }
}

/// Per-column sums of `d` and of `d·(z − μ)·inv` over a block of rows: the two sums of a
/// batch norm's backward pass.
pub(crate) fn back_sums(d: &[f32], z: &[f32], st: &BnStats) -> Vec<f64> {
    let c = st.mean.len();
    let (mut s1, mut s2) = (vec![0.0f32; c], vec![0.0f32; c]);
    let (mean, inv) = (&st.mean[..c], &st.inv[..c]);
    let (t1, t2) = (&mut s1[..c], &mut s2[..c]);
    for (dr, zr) in d.chunks_exact(c).zip(z.chunks_exact(c)) {
        let (dr, zr) = (&dr[..c], &zr[..c]);
        for j in 0..c {
            let xh = (zr[j] - mean[j]) * inv[j];
            t1[j] += dr[j];
            t2[j] += dr[j] * xh;
        }
    }
    s1.into_iter().chain(s2).map(f64::from).collect()
}

/// A batch's statistics and the normalization `a·z + b` they give (`a = γ/σ`, `b = β − μ·a`).
#[derive(Clone, Debug, Default)]
pub(crate) struct BnStats {
    pub(crate) mean: Vec<f32>,
    pub(crate) inv: Vec<f32>,
    pub(crate) a: Vec<f32>,
    pub(crate) b: Vec<f32>,
    /// The batch mean and (biased) variance and its row count, for the running statistics.
    batch: (Vec<f64>, Vec<f64>, usize),
}

impl Bn {
    pub(crate) fn of(bn: &BatchNorm, unbiased: bool) -> Self {
        Self {
            gamma: P::of(&bn.gamma),
            beta: P::of(&bn.beta),
            running: [P::running(&bn.running_mean), P::running(&bn.running_var)],
            momentum: bn.momentum,
            eps: bn.epsilon,
            unbiased,
        }
    }

    /// The batch statistics from the moments of `z`: the per-column affine map `a·z + b` of
    /// the normalization.
    pub(crate) fn stats(&self, m: &Moments) -> BnStats {
        let c = self.gamma.w.len();
        let n = m.n;
        let var: Vec<f64> = m.m2.iter().map(|s| s / n.max(1) as f64).collect();
        let inv: Vec<f64> = var.iter().map(|v| 1.0 / (v + self.eps).sqrt()).collect();
        let a: Vec<f32> = (0..c).map(|j| (f64::from(self.gamma.w[j]) * inv[j]) as f32).collect();
        let b: Vec<f32> = (0..c)
            .map(|j| (f64::from(self.beta.w[j]) - m.mean[j] * f64::from(self.gamma.w[j]) * inv[j]) as f32)
            .collect();
        BnStats {
            mean: m.mean.iter().map(|&v| v as f32).collect(),
            inv: inv.iter().map(|&v| v as f32).collect(),
            a,
            b,
            batch: (m.mean.clone(), var, n),
        }
    }

    /// From `[Σ du, Σ du·x̂]` over `n` rows: accumulates dβ and dγ, updates the running
    /// statistics with the batch's, and gives the per-column coefficients of
    /// `dz = k·(du − md − x̂·mx)` as `(k, md, mx)`.
    pub(crate) fn back_coefficients(&mut self, sums: &[f64], n: usize, st: &BnStats) -> [Vec<f32>; 3] {
        let c = self.gamma.w.len();
        self.update_running(st);
        for j in 0..c {
            self.beta.g[j] += sums[j] as f32;
            self.gamma.g[j] += sums[c + j] as f32;
        }
        let k = self.gamma.w.iter().zip(&st.inv).map(|(g, i)| g * i).collect();
        let md = sums[..c].iter().map(|s| (s / n as f64) as f32).collect();
        let mx = sums[c..].iter().map(|s| (s / n as f64) as f32).collect();
        [k, md, mx]
    }

    /// `(1 − m)·running + m·batch` (the variance times n/(n − 1) under the unbiased rule), as
    /// burn's training forward does.
    fn update_running(&mut self, st: &BnStats) {
        let m = self.momentum;
        let (mean, var, n) = &st.batch;
        let factor = if self.unbiased && *n > 1 { *n as f64 / (*n as f64 - 1.0) } else { 1.0 };
        let [rm, rv] = &mut self.running;
        for (state, batch, f) in [(rm, mean, 1.0), (rv, var, factor)] {
            for (o, &b) in state.w.iter_mut().zip(batch) {
                *o = ((1.0 - m) * f64::from(*o) + m * b * f) as f32;
            }
        }
    }

    /// γ, β, the running mean and variance: the batch norm's tensors in the model's order.
    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        let [rm, rv] = &mut self.running;
        out.extend([&mut self.gamma, &mut self.beta, rm, rv]);
    }
}

/// A linear map of rows with an optional batch norm after it: the layer of every unary block,
/// KPConv and 2D convolution of the network (their activations and residuals are arguments).
///
/// Forward in two passes over the rows: the product (with the batch-norm moments taken block
/// by block while each block is in cache), then `act(a·z + b (+ residual))`. Backward in two:
/// the activation's derivative with the batch-norm sums, then per block the normalization's
/// gradient, the weight gradient and, when asked, the input gradient `dz·Wᵀ`.
#[derive(Clone, Debug)]
pub(crate) struct LinBn {
    pub(crate) lin: Lin,
    pub(crate) bn: Option<Bn>,
}

/// A [`LinBn`]'s output `y` (left empty when nothing reads it), its pre-normalization rows `z`
/// and the batch statistics (empty without a batch norm).
#[derive(Clone, Debug, Default)]
pub(crate) struct Normed {
    pub(crate) y: Vec<f32>,
    z: Vec<f32>,
    st: Option<BnStats>,
}

/// Where [`LinBn::backward_with`] puts the input gradient `dz·Wᵀ`.
#[derive(Debug)]
pub(crate) enum Dx<'a> {
    /// Not wanted.
    No,
    /// Into a new buffer ([`Back::dx`]).
    New,
    /// Added to these rows (a residual's gradient, say).
    Add(&'a mut [f32]),
}

/// The options of [`LinBn::backward_with`].
#[derive(Debug)]
pub(crate) struct BackOpts<'a> {
    /// The LeakyReLU after the layer.
    pub(crate) slope: Option<f32>,
    /// The input gradient.
    pub(crate) dx: Dx<'a>,
    /// Keep the gradient at the activation's input (the residual's) in [`Back::du`].
    pub(crate) keep_du: bool,
    /// A head that reads the output, with its output's gradient: its input gradient joins
    /// `dy` before the activation, and its weight gradient is taken on the way.
    pub(crate) head: Option<(&'a mut Lin, &'a [f32])>,
}

/// One block of rows' weight gradient and bias gradient.
type GradPart = (Vec<f32>, Vec<f64>);

/// Per-column sums of one block of rows (f64).
fn column_sums_block(d: &[f32], c: usize) -> Vec<f64> {
    let mut s = vec![0.0f64; c];
    for row in d.chunks_exact(c) {
        s.iter_mut().zip(row).for_each(|(a, &v)| *a += f64::from(v));
    }
    s
}

/// What [`LinBn::backward`] gives: the gradient of the pre-normalization rows (`dz`), the
/// input gradient when asked (`dz·Wᵀ`), and the gradient at the activation's input (the
/// residual's) when asked.
#[derive(Debug)]
pub(crate) struct Back {
    pub(crate) dz: Vec<f32>,
    pub(crate) dx: Option<Vec<f32>>,
    pub(crate) du: Option<Vec<f32>>,
}

impl LinBn {
    pub(crate) fn width(&self) -> usize {
        self.lin.o
    }

    pub(crate) fn refresh(&mut self) {
        self.lin.refresh();
    }

    /// `y = act(BN(src·W (+ bias)) + residual)` on `n` rows, `act` the LeakyReLU of `slope`.
    pub(crate) fn forward(&self, src: RowSource<'_>, n: usize, residual: Option<&[f32]>, slope: Option<f32>) -> Normed {
        let o = self.lin.o;
        let (z, st) = match &self.bn {
            Some(bn) => {
                let (z, moments) = self.lin.forward_stats(src, n);
                (z, Some(bn.stats(&moments)))
            }
            None => (self.lin.forward(src, n), None),
        };
        let mut y = vec![0.0f32; z.len()];
        y.par_chunks_mut(ROWS * o).zip(z.par_chunks(ROWS * o)).enumerate().for_each(|(blk, (y, z))| {
            let res = residual.map(|r| &r[blk * ROWS * o..blk * ROWS * o + y.len()]);
            match &st {
                Some(st) => {
                    // every slice cut to `o`: no bounds checks, and the loop vectorizes
                    let (a, b) = (&st.a[..o], &st.b[..o]);
                    for (yr, zr) in y.chunks_exact_mut(o).zip(z.chunks_exact(o)) {
                        let (yr, zr) = (&mut yr[..o], &zr[..o]);
                        for j in 0..o {
                            yr[j] = a[j] * zr[j] + b[j];
                        }
                    }
                }
                None => y.copy_from_slice(z),
            }
            if let Some(res) = res {
                y.iter_mut().zip(res).for_each(|(v, q)| *v += q);
            }
            if let Some(s) = slope {
                y.iter_mut().for_each(|v| *v = crate::fast::lrelu(*v, s));
            }
        });
        let z = if st.is_some() { z } else { Vec::new() };
        Normed { y, z, st }
    }

    /// The backward pass of [`LinBn::forward`] on `n` rows, the output `y` given (a block's
    /// output may live elsewhere); `dx` asks for `dz·Wᵀ`, `keep_du` for the gradient at the
    /// activation's input.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn backward(
        &mut self,
        src: RowSource<'_>,
        out: &Normed,
        y: &[f32],
        dy: Vec<f32>,
        slope: Option<f32>,
        dx: bool,
        keep_du: bool,
    ) -> Back {
        let opts = BackOpts { slope, dx: if dx { Dx::New } else { Dx::No }, keep_du, head: None };
        self.backward_with(src, out, y, dy, opts)
    }

    /// [`LinBn::backward`] with every option (see [`BackOpts`]).
    pub(crate) fn backward_with(
        &mut self,
        src: RowSource<'_>,
        out: &Normed,
        y: &[f32],
        mut dy: Vec<f32>,
        opts: BackOpts<'_>,
    ) -> Back {
        let (o, i) = (self.lin.o, self.lin.i);
        let n = dy.len() / o;
        let BackOpts { slope, dx, keep_du, head } = opts;
        // pass 1: a head's input gradient added, the activation's derivative, the batch-norm
        // sums [Σ du, Σ du·x̂] (and the head's weight gradient on the way)
        let head_ref = head.as_ref().map(|(h, df)| (&**h, *df));
        let parts: Vec<(Vec<f64>, GradPart)> = dy
            .par_chunks_mut(ROWS * o)
            .enumerate()
            .map(|(blk, d)| {
                let at = blk * ROWS * o;
                let rows = d.len() / o;
                let mut head_part = (Vec::new(), Vec::new());
                if let Some((h, df)) = head_ref {
                    let dfb = &df[blk * ROWS * h.o..(blk * ROWS + rows) * h.o];
                    let mut tmp = vec![0.0f32; d.len()];
                    h.input_part(dfb, &mut tmp);
                    d.iter_mut().zip(&tmp).for_each(|(a, b)| *a += b);
                    let mut w = vec![0.0f32; h.i * h.o];
                    h.weight_part(RowSource::Rows { x: y, c: o }, blk * ROWS, dfb, &mut w);
                    head_part = (w, column_sums_block(dfb, h.o));
                }
                if let Some(sl) = slope {
                    for (dv, &yv) in d.iter_mut().zip(&y[at..]) {
                        *dv *= if yv < 0.0 { sl } else { 1.0 };
                    }
                }
                let sums = match &out.st {
                    Some(st) => back_sums(d, &out.z[at..at + d.len()], st),
                    None => Vec::new(),
                };
                (sums, head_part)
            })
            .collect();
        let (sums, head_parts): (Vec<Vec<f64>>, Vec<GradPart>) = parts.into_iter().unzip();
        if let Some((h, _)) = head {
            h.add_parts(head_parts);
        }
        let coeffs = match (&mut self.bn, &out.st) {
            (Some(bn), Some(st)) => Some(bn.back_coefficients(&add_in_order(sums, 2 * o), n, st)),
            _ => None,
        };
        // pass 2, block by block: the normalization's gradient (in place, or into a new buffer
        // when the activation's gradient is kept), the weight (and bias) gradient, the input
        // gradient (into a new buffer or added to the given one)
        let (du, mut dz) = if keep_du {
            let dz = vec![0.0f32; dy.len()];
            (Some(dy), dz)
        } else {
            (None, dy)
        };
        let lin = &self.lin;
        let body = |blk: usize, d: &mut [f32], du: Option<&[f32]>, dxb: Option<(&mut [f32], bool)>| {
            let at = blk * ROWS * o;
            let src_d: &[f32] = du.map_or(&[], |u| &u[at..at + d.len()]);
            match (&coeffs, &out.st) {
                (Some([k, md, mx]), Some(st)) => {
                    let (k, md, mx, mean, inv) = (&k[..o], &md[..o], &mx[..o], &st.mean[..o], &st.inv[..o]);
                    let rows = d.chunks_exact_mut(o).zip(out.z[at..].chunks_exact(o));
                    if src_d.is_empty() {
                        for (dr, zr) in rows {
                            let (dr, zr) = (&mut dr[..o], &zr[..o]);
                            for j in 0..o {
                                let xh = (zr[j] - mean[j]) * inv[j];
                                dr[j] = k[j] * (dr[j] - md[j] - xh * mx[j]);
                            }
                        }
                    } else {
                        for ((dr, zr), gr) in rows.zip(src_d.chunks_exact(o)) {
                            let (dr, zr, gr) = (&mut dr[..o], &zr[..o], &gr[..o]);
                            for j in 0..o {
                                let xh = (zr[j] - mean[j]) * inv[j];
                                dr[j] = k[j] * (gr[j] - md[j] - xh * mx[j]);
                            }
                        }
                    }
                }
                _ if !src_d.is_empty() => d.copy_from_slice(src_d),
                _ => {}
            }
            let mut part = vec![0.0f32; i * o];
            lin.weight_part(src, blk * ROWS, d, &mut part);
            let bias = if lin.b.is_some() { column_sums_block(d, o) } else { Vec::new() };
            if let Some((dxb, add)) = dxb {
                if add {
                    let mut tmp = vec![0.0f32; dxb.len()];
                    lin.input_part(d, &mut tmp);
                    dxb.iter_mut().zip(&tmp).for_each(|(a, b)| *a += b);
                } else {
                    lin.input_part(d, dxb);
                }
            }
            (part, bias)
        };
        let du_ref = du.as_deref();
        let mut new_dx = matches!(dx, Dx::New).then(|| vec![0.0f32; n * i]);
        let target: Option<(&mut [f32], bool)> = match dx {
            Dx::No => None,
            Dx::New => new_dx.as_deref_mut().map(|b| (b, false)),
            Dx::Add(b) => Some((b, true)),
        };
        let parts: Vec<GradPart> = match target {
            Some((buf, add)) => dz
                .par_chunks_mut(ROWS * o)
                .zip(buf.par_chunks_mut(ROWS * i))
                .enumerate()
                .map(|(blk, (d, dxb))| body(blk, d, du_ref, Some((dxb, add))))
                .collect(),
            None => dz.par_chunks_mut(ROWS * o).enumerate().map(|(blk, d)| body(blk, d, du_ref, None)).collect(),
        };
        self.lin.add_parts(parts);
        Back { dz, dx: new_dx, du }
    }

    pub(crate) fn params<'a>(&'a mut self, out: &mut Vec<&'a mut P>) {
        self.lin.params(out);
        if let Some(bn) = &mut self.bn {
            bn.params(out);
        }
    }
}

/// For each row of a support set, the entries of an `[m, slots]` index matrix that name it
/// (`query · slots + slot`), in increasing order: the transpose used to turn a gather's
/// backward scatter into a gather, so that each gradient row is summed by one task in a fixed
/// order.
#[derive(Clone, Debug, Default)]
pub(crate) struct Transpose {
    start: Vec<u32>,
    entries: Vec<u32>,
}

impl Transpose {
    /// Of `rows` (`m × slots`, entries ≥ `support` are the shadow and are left out).
    pub(crate) fn new(rows: &[u32], support: usize) -> Self {
        let mut start = vec![0u32; support + 1];
        for &j in rows {
            if (j as usize) < support {
                start[j as usize + 1] += 1;
            }
        }
        for i in 0..support {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut entries = vec![0u32; start[support] as usize];
        for (e, &j) in rows.iter().enumerate() {
            if (j as usize) < support {
                let at = &mut fill[j as usize];
                entries[*at as usize] = e as u32;
                *at += 1;
            }
        }
        Self { start, entries }
    }

    /// The entries naming support row `j`.
    pub(crate) fn of(&self, j: usize) -> &[u32] {
        &self.entries[self.start[j] as usize..self.start[j + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose_lists_every_entry_once_in_order() {
        let rows = [2u32, 0, 5, 2, 1, 2];
        let t = Transpose::new(&rows, 3);
        assert_eq!(t.of(0), &[1]);
        assert_eq!(t.of(1), &[4]);
        assert_eq!(t.of(2), &[0, 3, 5]);
    }

    #[test]
    fn block_sums_do_not_depend_on_the_threads() {
        let x: Vec<f32> = (0..7 * 3000).map(|i| ((i * 7919) % 1013) as f32 / 1013.0 - 0.5).collect();
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let a = one.install(|| column_sums(&x, 7));
        let b = two.install(|| column_sums(&x, 7));
        assert_eq!(a, b);
        let direct: f64 = x.chunks(7).map(|r| f64::from(r[3])).sum();
        assert!((a[3] - direct).abs() < 1e-9);
    }
}
