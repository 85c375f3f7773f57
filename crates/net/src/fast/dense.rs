//! Linear maps on rows: the register-blocked GEMM kernels (AVX2 and FMA where the CPU has
//! them), the weight-gradient kernel, and [`Dense`], a linear map with its batch norm folded in.

use burn::nn::{BatchNorm, Linear};
use burn::prelude::*;
use rayon::prelude::*;

use super::ROWS;
use crate::backbone::UnaryBlock;

/// `c[m×n] += a[m×k] · b[k×n]`, all row-major and contiguous.
pub(crate) fn gemm_acc(m: usize, k: usize, n: usize, a: &[f32], b: &[f32], c: &mut [f32]) {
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

pub(crate) fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().iter::<f32>().collect()
}

/// LeakyReLU for a slope in [0, 1]: `max(x, s·x)`, branch-free (signs are random here, so a
/// branch mispredicts half the time).
#[inline(always)]
pub(crate) fn lrelu(x: f32, slope: f32) -> f32 {
    x.max(x * slope)
}

pub(crate) fn lrelu_in_place(x: &mut [f32], slope: f32) {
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
    pub(crate) fn fold(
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

    pub(crate) fn linear(l: &Linear, bn: Option<&BatchNorm>, slope: Option<f64>) -> Self {
        let [i, o] = l.weight.val().dims();
        Self::fold(host(l.weight.val()), i, o, l.bias.as_ref().map(|b| host(b.val())), bn, slope)
    }

    pub(crate) fn unary(u: &UnaryBlock) -> Self {
        Self::linear(&u.linear, u.bn.as_ref(), u.slope)
    }

    /// Output rows `r0..` of this map on `src` into `out` (`[rows, o]`): bias, product,
    /// activation.
    pub(crate) fn block(&self, src: RowSource<'_>, r0: usize, out: &mut [f32]) {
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
    pub(crate) fn run(&self, src: RowSource<'_>, n: usize) -> Vec<f32> {
        let mut out = vec![0.0f32; n * self.o];
        out.par_chunks_mut(ROWS * self.o).enumerate().for_each(|(blk, o)| self.block(src, blk * ROWS, o));
        out
    }

    /// `[n, i] → [n, o]`.
    pub(crate) fn apply(&self, x: &[f32]) -> Vec<f32> {
        self.run(RowSource::Rows { x, c: self.i }, x.len() / self.i)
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
            self.block(RowSource::Rows { x: &a, c: self.i }, 0, o);
        });
        out
    }
}

/// Where the input rows of a linear map come from.
#[derive(Clone, Copy, Debug)]
pub(crate) enum RowSource<'a> {
    /// Row r is `x[r·c .. (r+1)·c]`.
    Rows { x: &'a [f32], c: usize },
    /// A `k×k` (1 or 3) convolution at stride `s` on a `[b·h·w, c]` map: output row r is the
    /// concatenation of its taps (zero outside), giving `ho × wo` outputs per map.
    Grid { x: &'a [f32], c: usize, h: usize, w: usize, s: usize, ho: usize, wo: usize, k3: bool },
}

impl<'a> RowSource<'a> {
    /// The source values and the length of one segment.
    pub(crate) fn data(&self) -> (&'a [f32], usize) {
        match *self {
            RowSource::Rows { x, c } | RowSource::Grid { x, c, .. } => (x, c),
        }
    }

    /// Input rows `r0 .. r0 + rows` (`width` values each) as one contiguous matrix: borrowed
    /// for rows, gathered (im2col, zero outside) for a grid.
    pub(crate) fn gather(&self, r0: usize, rows: usize, width: usize) -> std::borrow::Cow<'a, [f32]> {
        match *self {
            RowSource::Rows { x, c } => std::borrow::Cow::Borrowed(&x[r0 * c..(r0 + rows) * c]),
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
            RowSource::Rows { c, .. } => {
                out[0] = (r * c, 0);
                1
            }
            RowSource::Grid { c, h, w, s, ho, wo, k3, .. } => {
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
pub(crate) fn narrow<const N: usize, const R: usize>(src: RowSource<'_>, r0: usize, out: &mut [f32], d: &Dense) {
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
pub(crate) fn narrow_fma<const N: usize, const R: usize>(src: RowSource<'_>, r0: usize, out: &mut [f32], d: &Dense) {
    narrow_kernel::<N, R, true>(src, r0, out, d);
}

/// `c + a·b`, fused when `FMA` (where the CPU has it: a software fused multiply-add is slow).
#[inline(always)]
pub(crate) fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { c + a * b }
}

#[inline(always)]
pub(crate) fn narrow_kernel<const N: usize, const R: usize, const FMA: bool>(
    src: RowSource<'_>,
    r0: usize,
    out: &mut [f32],
    d: &Dense,
) {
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

pub(crate) fn at_b<const O: usize, const IB: usize>(a: &[f32], i: usize, d: &[f32], part: &mut [f32]) {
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
pub(crate) fn at_b_fma<const O: usize, const IB: usize>(a: &[f32], i: usize, d: &[f32], part: &mut [f32]) {
    at_b_kernel::<O, IB, true>(a, i, d, part);
}

#[inline(always)]
pub(crate) fn at_b_kernel<const O: usize, const IB: usize, const FMA: bool>(
    a: &[f32],
    i: usize,
    d: &[f32],
    part: &mut [f32],
) {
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
