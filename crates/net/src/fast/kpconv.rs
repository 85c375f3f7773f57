//! The KPConv aggregation (linear influences of the kernel points, 8 lanes at a time, AVX2
//! where the CPU has it), its adjoint for training, max pooling, and the backbone's 3D blocks.

use rayon::prelude::*;

use super::dense::{Dense, host};
use crate::backbone::ConvBlock;
use crate::kernel_points::MAX_KERNEL_POINTS;

/// The kernel points of one KPConv by axis, in groups of 8 lanes (padding far away: no
/// influence), and the inverse of the influence extent.
#[derive(Clone, Debug)]
pub(crate) struct Lanes {
    pub(crate) kernel: Vec<[[f32; 8]; 3]>,
    /// Kernel points.
    pub(crate) k: usize,
    pub(crate) inv_extent: f32,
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
pub(crate) struct KpConvLayer {
    pub(crate) lanes: Lanes,
    pub(crate) cin: usize,
    pub(crate) dense: Dense,
}

impl KpConvLayer {
    pub(crate) fn new(block: &ConvBlock, slope: f64) -> Self {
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
    pub(crate) fn apply(
        &self,
        x: &[f32],
        q: &[[f32; 3]],
        support: &[[f32; 3]],
        rows: &[u32],
        slots: usize,
    ) -> Vec<f32> {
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
pub(crate) fn kp_accumulate_avx2(lanes: &Lanes, cin: usize, nb: &Neighbours<'_>, acc: &mut [f32]) {
    kp_accumulate(lanes, cin, nb, acc);
}

/// `acc[k·cin + c] = Σ_j h_k(p_j − q) · f_j[c]`, with the linear influences of all kernel
/// points computed 8 lanes at a time; each neighbour then adds its features to the 1 to 3
/// kernel points of 15 that it reaches, listed without branches (which ones is unpredictable),
/// with the loop over the features unrolled for the usual widths. The sums are those of
/// adding every kernel point (a zero influence adds zero), in the same order.
#[inline(always)]
pub(crate) fn kp_accumulate(lanes: &Lanes, cin: usize, nb: &Neighbours<'_>, acc: &mut [f32]) {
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
pub(crate) fn add_reached<const C: usize>(acc: &mut [f32], f: &[f32], h: &[f32], reached: &[u8]) {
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
pub(crate) fn scatter_avx2(lanes: &Lanes, cin: usize, p: [f32; 3], entries: &[u32], g: ScatterGeo<'_>, d: &mut [f32]) {
    scatter_body(lanes, cin, p, entries, g, d);
}

#[inline(always)]
pub(crate) fn scatter_body(lanes: &Lanes, cin: usize, p: [f32; 3], entries: &[u32], g: ScatterGeo<'_>, d: &mut [f32]) {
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
pub(crate) fn max_pool(x: &[f32], c: usize, n: usize, rows: &[u32], slots: usize, queries: usize) -> Vec<f32> {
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
pub(crate) struct Block3d {
    pub(crate) unary1: Option<Dense>,
    pub(crate) conv: KpConvLayer,
    pub(crate) unary2: Option<Dense>,
    pub(crate) shortcut: Option<Dense>,
    pub(crate) simple: bool,
    pub(crate) strided: bool,
    pub(crate) slope: f32,
}
