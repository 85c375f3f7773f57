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

use burn::nn::{BatchNorm, Linear};
use burn::prelude::*;
use rayon::prelude::*;

use crate::backbone::{ConvBlock, UnaryBlock};
use crate::error::Result;
use crate::infer::Prediction;
use crate::model::SogmNet;
use crate::pyramid::InputPyramid;
use crate::subsample::Cloud;
use crate::unet::{ConvBn, Resnet2d, interpolation_matrix};

pub use crate::kernel_points::MAX_KERNEL_POINTS;
pub use crate::model::Stages;

/// Rows per parallel task.
pub const ROWS: usize = 512;

/// `c[m×n] += a[m×k] · b[k×n]`, all row-major and contiguous.
fn gemm_acc(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], c: &mut [f32]) {
    gemm_strided(m, k, n, a, [k, 1], b, [n, 1], c);
}

/// `c[m×n] += a[m×k] · b[k×n]` with the row and column strides of `a` and `b` given (a
/// transposed operand is a swap of its strides); `c` row-major and contiguous.
#[allow(unsafe_code, clippy::too_many_arguments)]
pub(crate) fn gemm_strided(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    [rsa, csa]: [usize; 2],
    b: &[f32],
    [rsb, csb]: [usize; 2],
    c: &mut [f32],
) {
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    let last = |rows: usize, cols: usize, rs: usize, cs: usize| (rows - 1) * rs + (cols - 1) * cs;
    assert!(
        last(m, k, rsa, csa) < a.len() && last(k, n, rsb, csb) < b.len() && m * n <= c.len(),
        "gemm_strided: operand too short"
    );
    // SAFETY: the assert bounds every element sgemm touches: the last element of A (m×k with
    // strides rsa, csa), of B (k×n with strides rsb, csb) and of C (m×n, row stride n) are in
    // their slices; the three slices do not alias (two shared borrows and one exclusive one).
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            1.0,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().iter::<f32>().collect()
}

/// LeakyReLU for a slope in [0, 1]: `max(x, s·x)`, branch-free (signs are random here, so a
/// branch mispredicts half the time).
#[inline(always)]
pub(crate) fn lrelu(x: f32, slope: f32) -> f32 {
    x.max(x * slope)
}

fn lrelu_in_place(x: &mut [f32], slope: f32) {
    for v in x {
        *v = lrelu(*v, slope);
    }
}

/// A linear map `[i] → [o]` with bias (batch norm folded in, for inference), and an optional
/// LeakyReLU after it.
#[derive(Clone, Debug)]
pub(crate) struct Dense {
    /// `[i, o]` row-major.
    pub(crate) w: Vec<f32>,
    pub(crate) b: Vec<f32>,
    pub(crate) i: usize,
    pub(crate) o: usize,
    /// LeakyReLU slope applied after, if any.
    pub(crate) slope: Option<f32>,
}

impl Dense {
    /// `x·w` (`w` `[i, o]` row-major), no bias, no activation.
    pub(crate) fn product(w: Vec<f32>, i: usize, o: usize) -> Self {
        debug_assert_eq!(w.len(), i * o);
        Self { w, b: vec![0.0; o], i, o, slope: None }
    }

    /// `x·wᵀ` for `w` `[i, o]`: the map `[o] → [i]` of a backward pass.
    pub(crate) fn transposed(w: &[f32], i: usize, o: usize) -> Self {
        let mut t = vec![0.0f32; i * o];
        for r in 0..i {
            for c in 0..o {
                t[c * i + r] = w[r * o + c];
            }
        }
        Self::product(t, o, i)
    }

    /// `w` `[i, o]` (+ `bias`), then `bn`, then the activation.
    fn fold(
        w: Vec<f32>,
        i: usize,
        o: usize,
        bias: Option<Vec<f32>>,
        bn: Option<&BatchNorm>,
        slope: Option<f64>,
    ) -> Self {
        let mut w = w;
        let mut b = bias.unwrap_or_else(|| vec![0.0; o]);
        if let Some(bn) = bn {
            let gamma = host(bn.gamma.val());
            let beta = host(bn.beta.val());
            let mean = host(bn.running_mean.value());
            let var = host(bn.running_var.value());
            for c in 0..o {
                let s = gamma[c] / (var[c] + bn.epsilon as f32).sqrt();
                for r in 0..i {
                    w[r * o + c] *= s;
                }
                b[c] = (b[c] - mean[c]) * s + beta[c];
            }
        }
        Self { w, b, i, o, slope: slope.map(|s| s as f32) }
    }

    fn linear(l: &Linear, bn: Option<&BatchNorm>, slope: Option<f64>) -> Self {
        let [i, o] = l.weight.val().dims();
        Self::fold(host(l.weight.val()), i, o, l.bias.as_ref().map(|b| host(b.val())), bn, slope)
    }

    fn unary(u: &UnaryBlock) -> Self {
        Self::linear(&u.linear, u.bn.as_ref(), u.slope)
    }

    /// Output rows `r0..` of this map on `src` into `out` (`[rows, o]`): bias, product,
    /// activation.
    pub(crate) fn block(&self, src: Src<'_>, r0: usize, out: &mut [f32]) {
        match self.o {
            3 => return narrow::<3, 4>(src, r0, out, self),
            4 => return narrow::<4, 4>(src, r0, out, self),
            8 => return narrow::<8, 4>(src, r0, out, self),
            16 => return narrow::<16, 4>(src, r0, out, self),
            32 => return narrow::<32, 2>(src, r0, out, self),
            _ => {}
        }
        // wide maps: a packed GEMM on the (gathered) input rows
        let rows = out.len() / self.o;
        let a = src.gather(r0, rows, self.i);
        let a: &[f32] = &a;
        for r in out.chunks_exact_mut(self.o) {
            r.copy_from_slice(&self.b);
        }
        gemm_acc(rows, self.i, self.o, a, &self.w, out);
        if let Some(s) = self.slope {
            lrelu_in_place(out, s);
        }
    }

    /// The map on `n` rows of `src`.
    pub(crate) fn run(&self, src: Src<'_>, n: usize) -> Vec<f32> {
        let mut out = vec![0.0f32; n * self.o];
        out.par_chunks_mut(ROWS * self.o).enumerate().for_each(|(blk, o)| self.block(src, blk * ROWS, o));
        out
    }

    /// `[n, i] → [n, o]`.
    pub(crate) fn apply(&self, x: &[f32]) -> Vec<f32> {
        self.run(Src::Rows { x, c: self.i }, x.len() / self.i)
    }

    /// `[n, i] → [n, o]`, each output row from `fill(row, buffer)` filling the `i` inputs.
    pub(crate) fn apply_gathered(&self, n: usize, fill: impl Fn(usize, &mut [f32]) + Sync) -> Vec<f32> {
        let mut out = vec![0.0f32; n * self.o];
        out.par_chunks_mut(ROWS * self.o).enumerate().for_each(|(blk, o)| {
            let rows = o.len() / self.o;
            let mut a = vec![0.0f32; rows * self.i];
            for (r, row) in a.chunks_mut(self.i).enumerate() {
                fill(blk * ROWS + r, row);
            }
            self.block(Src::Rows { x: &a, c: self.i }, 0, o);
        });
        out
    }
}

/// Where the input rows of a linear map come from.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Src<'a> {
    /// Row r is `x[r·c .. (r+1)·c]`.
    Rows { x: &'a [f32], c: usize },
    /// A `k×k` (1 or 3) convolution at stride `s` on a `[b·h·w, c]` map: output row r is the
    /// concatenation of its taps (zero outside), giving `ho × wo` outputs per map.
    Grid { x: &'a [f32], c: usize, h: usize, w: usize, s: usize, ho: usize, wo: usize, k3: bool },
}

impl<'a> Src<'a> {
    /// The source values and the length of one segment.
    pub(crate) fn data(&self) -> (&'a [f32], usize) {
        match *self {
            Src::Rows { x, c } | Src::Grid { x, c, .. } => (x, c),
        }
    }

    /// Input rows `r0 .. r0 + rows` (`width` values each) as one contiguous matrix: borrowed
    /// for rows, gathered (im2col, zero outside) for a grid.
    pub(crate) fn gather(&self, r0: usize, rows: usize, width: usize) -> std::borrow::Cow<'a, [f32]> {
        match *self {
            Src::Rows { x, c } => std::borrow::Cow::Borrowed(&x[r0 * c..(r0 + rows) * c]),
            grid => {
                let (x, c) = grid.data();
                let mut buf = vec![0.0f32; rows * width];
                let mut segs = [(0usize, 0usize); 9];
                for (ri, row) in buf.chunks_exact_mut(width).enumerate() {
                    let n = grid.segments(r0 + ri, &mut segs);
                    for &(start, at) in &segs[..n] {
                        row[at..at + c].copy_from_slice(&x[start..start + c]);
                    }
                }
                std::borrow::Cow::Owned(buf)
            }
        }
    }

    /// The non-zero parts of input row `r`: `(first value in x, first input index)` of each
    /// segment (one segment of `c` values for rows and 1×1 maps, up to 9 for 3×3 ones).
    #[inline(always)]
    pub(crate) fn segments(&self, r: usize, out: &mut [(usize, usize); 9]) -> usize {
        match *self {
            Src::Rows { c, .. } => {
                out[0] = (r * c, 0);
                1
            }
            Src::Grid { c, h, w, s, ho, wo, k3, .. } => {
                let (bi, rr, cc) = (r / (ho * wo), (r / wo) % ho, r % wo);
                if !k3 {
                    out[0] = (((bi * h + rr * s) * w + cc * s) * c, 0);
                    return 1;
                }
                let mut n = 0;
                for dy in 0..3 {
                    let y = (rr * s + dy).wrapping_sub(1);
                    if y >= h {
                        continue;
                    }
                    for dx in 0..3 {
                        let xx = (cc * s + dx).wrapping_sub(1);
                        if xx < w {
                            out[n] = (((bi * h + y) * w + xx) * c, (dy * 3 + dx) * c);
                            n += 1;
                        }
                    }
                }
                n
            }
        }
    }
}

/// A linear map to N outputs, R rows at a time with their R·N accumulators in registers (a
/// packed GEMM spends more time packing than multiplying at these widths, and R independent
/// rows keep the multiply-add units busy where one row's chain of additions would wait on
/// itself). With AVX2 and FMA when the CPU has them.
fn narrow<const N: usize, const R: usize>(src: Src<'_>, r0: usize, out: &mut [f32], d: &Dense) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2 and FMA (checked just above), the features the function
        // enables.
        unsafe {
            narrow_fma::<N, R>(src, r0, out, d)
        };
        return;
    }
    narrow_kernel::<N, R, false>(src, r0, out, d);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn narrow_fma<const N: usize, const R: usize>(src: Src<'_>, r0: usize, out: &mut [f32], d: &Dense) {
    narrow_kernel::<N, R, true>(src, r0, out, d);
}

/// `c + a·b`, fused when `FMA` (where the CPU has it: a software fused multiply-add is slow).
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { c + a * b }
}

#[inline(always)]
fn narrow_kernel<const N: usize, const R: usize, const FMA: bool>(src: Src<'_>, r0: usize, out: &mut [f32], d: &Dense) {
    let bias: [f32; N] = d.b.as_slice().try_into().unwrap_or([0.0; N]);
    let (x, c) = src.data();
    let rows = out.len() / N;
    let finish = |mut acc: [f32; N], orow: &mut [f32]| {
        if let Some(s) = d.slope {
            for v in &mut acc {
                *v = lrelu(*v, s);
            }
        }
        orow.copy_from_slice(&acc);
    };
    let mut segs = [[(0usize, 0usize); 9]; R];
    let mut counts = [0usize; R];
    let mut r = 0;
    while r < rows {
        let q = R.min(rows - r);
        for k in 0..q {
            counts[k] = src.segments(r0 + r + k, &mut segs[k]);
        }
        // rows whose taps line up (all but a grid's border cells) go R at a time
        let uniform =
            q == R && (1..R).all(|k| counts[k] == counts[0] && (0..counts[0]).all(|t| segs[k][t].1 == segs[0][t].1));
        if uniform {
            let mut acc = [bias; R];
            for t in 0..counts[0] {
                let at = segs[0][t].1;
                let xs: [&[f32]; R] = std::array::from_fn(|k| &x[segs[k][t].0..segs[k][t].0 + c]);
                for (i, wk) in d.w[at * N..(at + c) * N].chunks_exact(N).enumerate() {
                    let wk: &[f32; N] = wk.try_into().unwrap_or(&[0.0; N]);
                    for k in 0..R {
                        let xv = xs[k][i];
                        for j in 0..N {
                            acc[k][j] = madd::<FMA>(xv, wk[j], acc[k][j]);
                        }
                    }
                }
            }
            for (k, a) in acc.into_iter().enumerate() {
                finish(a, &mut out[(r + k) * N..(r + k + 1) * N]);
            }
        } else {
            for k in 0..q {
                let mut acc = bias;
                for &(start, at) in &segs[k][..counts[k]] {
                    let seg = &x[start..start + c];
                    for (xv, wk) in seg.iter().zip(d.w[at * N..(at + c) * N].chunks_exact(N)) {
                        for j in 0..N {
                            acc[j] = madd::<FMA>(*xv, wk[j], acc[j]);
                        }
                    }
                }
                finish(acc, &mut out[(r + k) * N..(r + k + 1) * N]);
            }
        }
        r += q;
    }
}

/// `part[i×o] += aᵀ·d` for `a` `[rows, i]` and `d` `[rows, o]`, both row-major: a weight
/// gradient over a block of rows. For 8, 16 and 32 outputs of at most 32 inputs, the `IB × o`
/// block of the result stays in registers while the rows stream past (a packed GEMM would
/// pack both operands for a single use: 30–50 % slower at these sizes); wider inputs use the
/// packed GEMM, faster there (`grad_weights_timing` below).
pub(crate) fn grad_weights(a: &[f32], i: usize, d: &[f32], o: usize, part: &mut [f32]) {
    match o {
        8 if i <= 32 => at_b::<8, 8>(a, i, d, part),
        16 if i <= 32 => at_b::<16, 4>(a, i, d, part),
        32 if i <= 32 => at_b::<32, 2>(a, i, d, part),
        _ => {
            let rows = d.len() / o.max(1);
            gemm_strided(i, rows, o, a, [1, i], d, [o, 1], part);
        }
    }
}

fn at_b<const O: usize, const IB: usize>(a: &[f32], i: usize, d: &[f32], part: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2 and FMA (checked just above), the features the function
        // enables.
        unsafe {
            at_b_fma::<O, IB>(a, i, d, part)
        };
        return;
    }
    at_b_kernel::<O, IB, false>(a, i, d, part);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn at_b_fma<const O: usize, const IB: usize>(a: &[f32], i: usize, d: &[f32], part: &mut [f32]) {
    at_b_kernel::<O, IB, true>(a, i, d, part);
}

#[inline(always)]
fn at_b_kernel<const O: usize, const IB: usize, const FMA: bool>(a: &[f32], i: usize, d: &[f32], part: &mut [f32]) {
    let rows = d.len() / O;
    assert!(a.len() >= rows * i && part.len() >= i * O, "grad_weights: operand too short");
    let mut i0 = 0;
    while i0 < i {
        let ib = IB.min(i - i0);
        let mut acc = [[0.0f32; O]; IB];
        if ib == IB {
            for (arow, drow) in a.chunks_exact(i).zip(d.chunks_exact(O)).take(rows) {
                let dv: &[f32; O] = drow.try_into().unwrap_or(&[0.0; O]);
                let av: &[f32; IB] = arow[i0..i0 + IB].try_into().unwrap_or(&[0.0; IB]);
                for k in 0..IB {
                    for j in 0..O {
                        acc[k][j] = madd::<FMA>(av[k], dv[j], acc[k][j]);
                    }
                }
            }
        } else {
            for (arow, drow) in a.chunks_exact(i).zip(d.chunks_exact(O)).take(rows) {
                for k in 0..ib {
                    for j in 0..O {
                        acc[k][j] = madd::<FMA>(arow[i0 + k], drow[j], acc[k][j]);
                    }
                }
            }
        }
        for (k, row) in acc.iter().take(ib).enumerate() {
            for (p, v) in part[(i0 + k) * O..(i0 + k + 1) * O].iter_mut().zip(row) {
                *p += v;
            }
        }
        i0 += ib;
    }
}

/// The kernel points of one KPConv by axis, in groups of 8 lanes (padding far away: no
/// influence), and the inverse of the influence extent.
#[derive(Clone, Debug)]
pub(crate) struct Lanes {
    kernel: Vec<[[f32; 8]; 3]>,
    /// Kernel points.
    pub(crate) k: usize,
    inv_extent: f32,
}

impl Lanes {
    pub(crate) fn new(kernel_points: &[[f32; 3]], extent_m: f32) -> Self {
        let k = kernel_points.len();
        let mut kernel = vec![[[1e9f32; 8]; 3]; k.div_ceil(8)];
        for (i, p) in kernel_points.iter().enumerate() {
            for (axis, &v) in p.iter().enumerate() {
                kernel[i / 8][axis][i % 8] = v;
            }
        }
        Self { kernel, k, inv_extent: 1.0 / extent_m }
    }

    /// Lists in `out` the kernel points of positive influence in `h` (branch-free), giving
    /// their count.
    #[inline(always)]
    pub(crate) fn reached(&self, h: &[f32; MAX_KERNEL_POINTS], out: &mut [u8; MAX_KERNEL_POINTS]) -> usize {
        let mut n = 0;
        for (k, &hv) in h[..self.k].iter().enumerate() {
            out[n] = k as u8;
            n += usize::from(hv > 0.0);
        }
        n
    }

    /// The linear influences `h[k] = max(0, 1 − ‖rel − x̃_k‖/σ)` of every kernel point on a
    /// neighbour at `rel` from its query, 8 lanes at a time (entries from `k` on are 0).
    #[inline(always)]
    pub(crate) fn influences(&self, rel: [f32; 3], h: &mut [f32; MAX_KERNEL_POINTS]) {
        for ([kx, ky, kz], hg) in self.kernel.iter().zip(h.chunks_exact_mut(8)) {
            let mut d2 = [0.0f32; 8];
            for i in 0..8 {
                let d = rel[0] - kx[i];
                d2[i] = d * d;
            }
            for i in 0..8 {
                let d = rel[1] - ky[i];
                d2[i] += d * d;
            }
            for i in 0..8 {
                let d = rel[2] - kz[i];
                d2[i] += d * d;
            }
            for i in 0..8 {
                hg[i] = (1.0 - d2[i].sqrt() * self.inv_extent).max(0.0);
            }
        }
    }
}

/// One KPConv with its batch norm folded in, and the activation.
#[derive(Clone, Debug)]
struct Kp {
    lanes: Lanes,
    cin: usize,
    dense: Dense,
}

impl Kp {
    fn new(block: &ConvBlock, slope: f64) -> Self {
        let conv = &block.conv;
        let k = conv.kernel_points.len();
        let (cin, cout) = (conv.in_channels, conv.out_channels);
        Self {
            lanes: Lanes::new(&conv.kernel_points, conv.extent_m),
            cin,
            dense: Dense::fold(host(conv.weight.val()), k * cin, cout, None, Some(&block.bn), Some(slope)),
        }
    }

    /// Queries `q` with `slots` neighbour rows each into `support` (shadow ≥ support.len()),
    /// support features `x` `[N, cin]` → `[M, cout]`.
    fn apply(&self, x: &[f32], q: &[[f32; 3]], support: &[[f32; 3]], rows: &[u32], slots: usize) -> Vec<f32> {
        let (lanes, cin) = (&self.lanes, self.cin);
        self.dense.apply_gathered(q.len(), |m, acc| {
            let nb = Neighbours { x, q: q[m], support, rows: &rows[m * slots..(m + 1) * slots] };
            aggregate(lanes, cin, &nb, acc);
        })
    }
}

/// One query of a KPConv: its position, its neighbour rows and the support features.
pub(crate) struct Neighbours<'a> {
    pub(crate) x: &'a [f32],
    pub(crate) q: [f32; 3],
    pub(crate) support: &'a [[f32; 3]],
    pub(crate) rows: &'a [u32],
}

/// `acc[k·cin + c] = Σ_j h_k(p_j − q) · f_j[c]` for one query (with AVX2 when the CPU has it).
pub(crate) fn aggregate(lanes: &Lanes, cin: usize, nb: &Neighbours<'_>, acc: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2 (checked just above), the only feature enabled.
        unsafe {
            kp_accumulate_avx2(lanes, cin, nb, acc)
        };
        return;
    }
    kp_accumulate(lanes, cin, nb, acc);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kp_accumulate_avx2(lanes: &Lanes, cin: usize, nb: &Neighbours<'_>, acc: &mut [f32]) {
    kp_accumulate(lanes, cin, nb, acc);
}

/// `acc[k·cin + c] = Σ_j h_k(p_j − q) · f_j[c]`, with the linear influences of all kernel
/// points computed 8 lanes at a time; each neighbour then adds its features to the 1 to 3
/// kernel points of 15 that it reaches, listed without branches (which ones is unpredictable),
/// with the loop over the features unrolled for the usual widths. The sums are those of
/// adding every kernel point (a zero influence adds zero), in the same order.
#[inline(always)]
fn kp_accumulate(lanes: &Lanes, cin: usize, nb: &Neighbours<'_>, acc: &mut [f32]) {
    acc.fill(0.0);
    let q = nb.q;
    let mut h = [0.0f32; MAX_KERNEL_POINTS];
    let mut reached = [0u8; MAX_KERNEL_POINTS];
    for &j in nb.rows {
        let Some(p) = nb.support.get(j as usize) else { continue };
        lanes.influences([p[0] - q[0], p[1] - q[1], p[2] - q[2]], &mut h);
        let n = lanes.reached(&h, &mut reached);
        let f = &nb.x[j as usize * cin..(j as usize + 1) * cin];
        match cin {
            3 => add_reached::<3>(acc, f, &h, &reached[..n]),
            8 => add_reached::<8>(acc, f, &h, &reached[..n]),
            16 => add_reached::<16>(acc, f, &h, &reached[..n]),
            32 => add_reached::<32>(acc, f, &h, &reached[..n]),
            64 => add_reached::<64>(acc, f, &h, &reached[..n]),
            _ => {
                for &k in &reached[..n] {
                    let hv = h[usize::from(k)];
                    let a = &mut acc[usize::from(k) * cin..(usize::from(k) + 1) * cin];
                    for (a, v) in a.iter_mut().zip(f) {
                        *a += hv * v;
                    }
                }
            }
        }
    }
}

/// `acc[k·C ..] += h_k · f` for each reached kernel point `k`.
#[inline(always)]
fn add_reached<const C: usize>(acc: &mut [f32], f: &[f32], h: &[f32], reached: &[u8]) {
    let f: &[f32; C] = f.try_into().unwrap_or(&[0.0; C]);
    for &k in reached {
        let k = usize::from(k);
        let hv = h[k];
        let a: &mut [f32; C] = (&mut acc[k * C..(k + 1) * C]).try_into().unwrap_or_else(|_| unreachable!("C values"));
        for c in 0..C {
            a[c] += hv * f[c];
        }
    }
}

/// The adjoint of [`aggregate`] for one support point `p`: `d += Σ_e Σ_k h_k(p − q_e) ·
/// dacc[q_e, k]` over the entries `e` (query · slots + slot) that read it.
pub(crate) fn scatter_row(lanes: &Lanes, cin: usize, p: [f32; 3], entries: &[u32], g: ScatterGeo<'_>, d: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX2 (checked just above), the only feature enabled.
        unsafe {
            scatter_avx2(lanes, cin, p, entries, g, d)
        };
        return;
    }
    scatter_body(lanes, cin, p, entries, g, d);
}

/// The queries, slots per query and `acc` gradient rows of a [`scatter_row`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct ScatterGeo<'a> {
    pub(crate) queries: &'a [[f32; 3]],
    pub(crate) slots: usize,
    pub(crate) dacc: &'a [f32],
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn scatter_avx2(lanes: &Lanes, cin: usize, p: [f32; 3], entries: &[u32], g: ScatterGeo<'_>, d: &mut [f32]) {
    scatter_body(lanes, cin, p, entries, g, d);
}

#[inline(always)]
fn scatter_body(lanes: &Lanes, cin: usize, p: [f32; 3], entries: &[u32], g: ScatterGeo<'_>, d: &mut [f32]) {
    let k = lanes.k;
    let mut h = [0.0f32; MAX_KERNEL_POINTS];
    let mut reached = [0u8; MAX_KERNEL_POINTS];
    for &e in entries {
        let m = e as usize / g.slots;
        let q = g.queries[m];
        lanes.influences([p[0] - q[0], p[1] - q[1], p[2] - q[2]], &mut h);
        let n = lanes.reached(&h, &mut reached);
        let rows = &g.dacc[m * k * cin..(m + 1) * k * cin];
        for &kk in &reached[..n] {
            let hv = h[usize::from(kk)];
            let src = &rows[usize::from(kk) * cin..(usize::from(kk) + 1) * cin];
            for (o, v) in d.iter_mut().zip(src) {
                *o += hv * v;
            }
        }
    }
}

/// Max over each query's neighbour rows, a shadow row counting as 0.
fn max_pool(x: &[f32], c: usize, n: usize, rows: &[u32], slots: usize, queries: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; queries * c];
    out.par_chunks_mut(c).enumerate().for_each(|(m, o)| {
        let mut first = true;
        for &j in &rows[m * slots..(m + 1) * slots] {
            let j = j as usize;
            let f: &[f32] = if j < n { &x[j * c..(j + 1) * c] } else { &[] };
            for (ch, v) in o.iter_mut().enumerate() {
                let val = f.get(ch).copied().unwrap_or(0.0);
                if first || val > *v {
                    *v = val;
                }
            }
            first = false;
        }
    });
    out
}

#[derive(Clone, Debug)]
struct Block3d {
    unary1: Option<Dense>,
    conv: Kp,
    unary2: Option<Dense>,
    shortcut: Option<Dense>,
    simple: bool,
    strided: bool,
    slope: f32,
}

/// A 2D convolution (k = 1 or 3, stride s) with its batch norm folded in.
#[derive(Clone, Debug)]
struct Conv2 {
    kernel: usize,
    stride: usize,
    dense: Dense,
}

/// A 2D map as rows `[B·H·W, C]`.
#[derive(Clone, Debug)]
pub(crate) struct Rows {
    pub(crate) x: Vec<f32>,
    pub(crate) b: usize,
    pub(crate) h: usize,
    pub(crate) w: usize,
    pub(crate) c: usize,
}

pub(crate) fn out_size(n: usize, s: usize) -> usize {
    (n - 1) / s + 1
}

impl Conv2 {
    fn new(cb: &ConvBn, slope: Option<f64>) -> Self {
        Self {
            kernel: cb.conv.kernel,
            stride: cb.conv.stride,
            dense: Dense::linear(&cb.conv.linear, Some(&cb.bn), slope),
        }
    }

    fn apply(&self, m: &Rows) -> Rows {
        let s = self.stride;
        let (ho, wo) = (out_size(m.h, s), out_size(m.w, s));
        let x = if self.kernel == 1 && s == 1 {
            self.dense.apply(&m.x)
        } else {
            let (x, c, h, w, k3) = (m.x.as_slice(), m.c, m.h, m.w, self.kernel == 3);
            self.dense.run(Src::Grid { x, c, h, w, s, ho, wo, k3 }, m.b * ho * wo)
        };
        Rows { x, b: m.b, h: ho, w: wo, c: self.dense.o }
    }
}

#[derive(Clone, Debug)]
struct Res2 {
    reduce: Conv2,
    conv: Conv2,
    expand: Conv2,
    shortcut: Option<Conv2>,
    slope: f32,
}

impl Res2 {
    fn new(r: &Resnet2d) -> Self {
        let s = Some(r.slope);
        Self {
            reduce: Conv2::new(&r.reduce, s),
            conv: Conv2::new(&r.conv, s),
            expand: Conv2::new(&r.expand, None),
            shortcut: r.shortcut.as_ref().map(|c| Conv2::new(c, None)),
            slope: r.slope as f32,
        }
    }

    /// Whether [`Res2::apply_into`] can run it: same width in and out, stride 1, 1×1
    /// reduction and expansion around a 3×3 convolution (every propagation block).
    fn fusable(&self) -> bool {
        self.shortcut.is_none()
            && [&self.reduce, &self.conv, &self.expand].iter().all(|c| c.stride == 1)
            && self.reduce.kernel == 1
            && self.conv.kernel == 3
            && self.expand.kernel == 1
    }

    /// [`Res2::apply`] in two passes over the map and no allocation of full maps: the
    /// reduction into `red`, then per block of rows the 3×3 convolution (into a block-sized
    /// buffer), the expansion, the residual and the activation into `out`, and, when `head`
    /// is given, that head's rows into `head_out`. Every row sees the same operations as in
    /// [`Res2::apply`] then [`Dense::apply`], so the result is bit-identical.
    fn apply_into(&self, x: &Rows, red: &mut Vec<f32>, out: &mut Vec<f32>, head: Option<(&Dense, &mut Vec<f32>)>) {
        let n = x.b * x.h * x.w;
        let (c, rc, mc) = (x.c, self.reduce.dense.o, self.conv.dense.o);
        red.resize(n * rc, 0.0);
        red.par_chunks_mut(ROWS * rc)
            .enumerate()
            .for_each(|(blk, o)| self.reduce.dense.block(Src::Rows { x: &x.x, c }, blk * ROWS, o));
        out.resize(n * c, 0.0);
        let grid = Src::Grid { x: red, c: rc, h: x.h, w: x.w, s: 1, ho: x.h, wo: x.w, k3: true };
        let slope = self.slope;
        let body = |blk: usize, o: &mut [f32], ho: Option<(&Dense, &mut [f32])>| {
            let rows = o.len() / c;
            let mut mid = vec![0.0f32; rows * mc];
            self.conv.dense.block(grid, blk * ROWS, &mut mid);
            self.expand.dense.block(Src::Rows { x: &mid, c: mc }, 0, o);
            for (v, w) in o.iter_mut().zip(&x.x[blk * ROWS * c..]) {
                *v = lrelu(*v + w, slope);
            }
            if let Some((h, hout)) = ho {
                h.block(Src::Rows { x: o, c }, 0, hout);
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

    fn apply(&self, x: &Rows) -> Rows {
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
pub(crate) fn upsample(m: &Rows, oh: usize, ow: usize) -> Rows {
    Rows { x: upsample_rows(&m.x, [m.b, m.h, m.w, m.c], oh, ow), b: m.b, h: oh, w: ow, c: m.c }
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

/// A trained network ready for host inference. Build it once with [`FastNet::new`] (it copies
/// the weights: rebuild it after training further).
#[derive(Clone, Debug)]
pub struct FastNet {
    config: crate::NetConfig,
    encoder: Vec<Block3d>,
    decoder: Vec<Dense>,
    head_mlp: Dense,
    head_softmax: Dense,
    unet_levels: Vec<Vec<Res2>>,
    unet_decoder: Vec<Conv2>,
    init_head: Dense,
    propagation: Vec<Vec<Res2>>,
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
                conv: Kp::new(b, b.slope),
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
            unet_levels: model.unet.levels.iter().map(|l| l.iter().map(Res2::new).collect()).collect(),
            unet_decoder: model.unet.decoder.iter().map(|c| Conv2::new(c, Some(slope))).collect(),
            init_head: Dense::linear(&model.init_head, None, None),
            propagation: model.propagation.iter().map(|p| p.resnets.iter().map(Res2::new).collect()).collect(),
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
        let mut x = Rows { x: grid, b, h: g, w: g, c };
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
            let cat = Rows { x: concat(&up.x, up.c, &skip.x, skip.c), c: up.c + skip.c, ..skip };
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
    use crate::infer::predict_pyramid;
    use crate::synthetic::Scene;
    use crate::{NetConfig, OptimConfig};
    use burn::optim::GradientsParams;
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

#[cfg(test)]
mod timing {
    use super::*;

    /// `cargo test --release -p foresee-net --lib grad_weights_timing -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn grad_weights_timing() {
        for (i, o) in [(72usize, 8usize), (32, 8), (8, 32), (144, 16), (64, 32)] {
            let rows = 512;
            let a: Vec<f32> = (0..rows * i).map(|k| ((k * 7919) % 1013) as f32 / 1013.0).collect();
            let d: Vec<f32> = (0..rows * o).map(|k| ((k * 104_729) % 997) as f32 / 997.0).collect();
            let mut p1 = vec![0.0f32; i * o];
            let mut p2 = vec![0.0f32; i * o];
            let t = std::time::Instant::now();
            for _ in 0..200 {
                grad_weights(&a, i, &d, o, &mut p1);
            }
            let t1 = t.elapsed().as_secs_f64() / 200.0 * 1e6;
            let t = std::time::Instant::now();
            for _ in 0..200 {
                gemm_strided(i, rows, o, &a, [1, i], &d, [o, 1], &mut p2);
            }
            let t2 = t.elapsed().as_secs_f64() / 200.0 * 1e6;
            let diff = p1.iter().zip(&p2).map(|(x, y)| (x - y).abs() / (1.0 + y.abs())).fold(0.0f32, f32::max);
            eprintln!("{i}×{o}: register kernel {t1:.1} µs, packed gemm {t2:.1} µs (max rel diff {diff:.1e})");
        }
    }
}
