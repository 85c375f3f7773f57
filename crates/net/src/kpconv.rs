//! Rigid KPConv with linear influence and sum aggregation (ref §3.2 "KPConv details").
//!
//! `out[q] = Σ_{j ∈ N(q)} Σ_k h(‖(p_j − q) − x̃_k‖) · f_j · W_k`, with the linear influence
//! `h(d) = max(0, 1 − d/σ)` and σ = 1.2·dl_l. The influences depend only on geometry and need no
//! gradient, so they are computed on the host in plain Rust (rayon over query points) and
//! uploaded as a constant `[M, K, n]` tensor; the device then does one gather, one batched
//! matmul and one matmul. (rust-ecosystem §1.4 measured that split 2× faster than computing the
//! influences with broadcast tensor ops on flex.)

use burn::module::Param;
use burn::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::kernel_points::KernelPoints;

/// One KPConv layer: weights `[K·Cin, Cout]` (no bias) and its fixed kernel points.
#[derive(Module, Debug)]
pub struct KpConv {
    /// Kernel weights, the reference's `[K, Cin, Cout]` flattened to `[K·Cin, Cout]`.
    pub weight: Param<Tensor<2>>,
    /// Kernel points of this layer, metres, relative to the query point (not trainable; derived
    /// from the config seed, so a checkpoint does not need to store them).
    #[module(skip)]
    pub kernel_points: KernelPoints,
    /// Influence extent σ, metres.
    #[module(skip)]
    pub extent_m: f32,
    /// Input channels.
    #[module(skip)]
    pub in_channels: usize,
    /// Output channels.
    #[module(skip)]
    pub out_channels: usize,
}

/// Geometry of one KPConv application, ready on the device.
#[derive(Clone, Debug)]
pub struct KpGeometry {
    /// Influence weights `[M, K, n]` (kernel point × neighbour slot).
    pub influence: Tensor<3>,
    /// Neighbour indices `[M·n]` into the support features, shadow = N (a zero row).
    pub neighbors: Tensor<1, Int>,
    /// Query count M.
    pub queries: usize,
    /// Neighbour slots n.
    pub slots: usize,
}

impl KpConv {
    /// A layer with `kernel_points` and weights drawn like PyTorch's `kaiming_uniform_(a=√5)` on
    /// a `[K, Cin, Cout]` tensor, i.e. U(±1/√(Cin·Cout)) (PyTorch takes fan_in = size(1)·Π size(2:)
    /// = Cin·Cout for a 3D tensor; ref §3.2 "kaiming_uniform_(a=√5)").
    pub fn new(
        in_channels: usize,
        out_channels: usize,
        kernel_points: KernelPoints,
        extent_m: f32,
        seed: u64,
        device: &Device,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let bound = 1.0 / ((in_channels * out_channels) as f32).sqrt();
        let k = kernel_points.len();
        let w: Vec<f32> =
            (0..k * in_channels * out_channels).map(|_| (rng.random::<f32>() * 2.0 - 1.0) * bound).collect();
        let weight = Tensor::from_data(TensorData::new(w, [k * in_channels, out_channels]), device);
        Self { weight: Param::from_tensor(weight), kernel_points, extent_m, in_channels, out_channels }
    }

    /// Trainable parameters (K·Cin·Cout).
    pub fn trainable_params(&self) -> usize {
        self.kernel_points.len() * self.in_channels * self.out_channels
    }

    /// Host-side geometry of the neighbourhoods `nb`, uploaded to `device`.
    pub fn geometry(&self, nb: &Neighborhoods<'_>, device: &Device) -> KpGeometry {
        let w = influence_weights(nb, &self.kernel_points, self.extent_m);
        let k = self.kernel_points.len();
        KpGeometry {
            influence: Tensor::from_data(TensorData::new(w, [nb.queries.len(), k, nb.slots]), device),
            neighbors: index_tensor(nb.neighbors, device),
            queries: nb.queries.len(),
            slots: nb.slots,
        }
    }

    /// Applies the convolution to support features `x` `[N, Cin]`, giving `[M, Cout]`.
    pub fn forward(&self, x: Tensor<2>, geo: &KpGeometry) -> Tensor<2> {
        let [_, cin] = x.dims();
        let device = x.device();
        let padded = Tensor::cat(vec![x, Tensor::zeros([1, cin], &device)], 0);
        let gathered = padded.select(0, geo.neighbors.clone()).reshape([geo.queries, geo.slots, cin]);
        let weighted = geo.influence.clone().matmul(gathered); // [M, K, Cin]
        let k = self.kernel_points.len();
        weighted.reshape([geo.queries, k * cin]).matmul(self.weight.val())
    }
}

/// Query points with their neighbour rows in a support cloud.
#[derive(Clone, Copy, Debug)]
pub struct Neighborhoods<'a> {
    /// Query positions (M).
    pub queries: &'a [[f32; 3]],
    /// Support positions (N).
    pub support: &'a [[f32; 3]],
    /// `M × slots` indices into `support`, shadow = N.
    pub neighbors: &'a [u32],
    /// Neighbour slots per query.
    pub slots: usize,
}

/// Linear influence of every kernel point on every neighbour slot, `[M, K, n]` row-major:
/// `max(0, 1 − ‖(p_j − q) − x̃_k‖/σ)`, 0 for shadow slots (index ≥ `support.len()`).
pub fn influence_weights(nb: &Neighborhoods<'_>, kernel_points: &[[f32; 3]], extent_m: f32) -> Vec<f32> {
    let Neighborhoods { queries, support, neighbors, slots } = *nb;
    let k = kernel_points.len();
    let mut out = vec![0.0f32; queries.len() * k * slots];
    let inv = 1.0 / extent_m;
    out.par_chunks_mut((k * slots).max(1)).zip(queries.par_iter()).enumerate().for_each(|(m, (block, q))| {
        for (s, &j) in neighbors[m * slots..(m + 1) * slots].iter().enumerate() {
            let Some(p) = support.get(j as usize) else { continue };
            let rel = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
            for (kk, x) in kernel_points.iter().enumerate() {
                let d = ((rel[0] - x[0]).powi(2) + (rel[1] - x[1]).powi(2) + (rel[2] - x[2]).powi(2)).sqrt();
                block[kk * slots + s] = (1.0 - d * inv).max(0.0);
            }
        }
    });
    out
}

/// The same convolution as a direct loop over points, neighbours and kernel points, for tests
/// and the benchmark: `x` is `[N, Cin]`, `weight` `[K·Cin, Cout]`, result `[M, Cout]`.
pub fn kpconv_direct(
    nb: &Neighborhoods<'_>,
    kernel_points: &[[f32; 3]],
    extent_m: f32,
    x: &[f32],
    weight: &[f32],
    cin: usize,
    cout: usize,
) -> Vec<f32> {
    let Neighborhoods { queries, support, neighbors, slots } = *nb;
    let mut out = vec![0.0f32; queries.len() * cout];
    out.par_chunks_mut(cout).enumerate().for_each(|(m, row)| {
        let q = queries[m];
        for &j in &neighbors[m * slots..(m + 1) * slots] {
            let Some(p) = support.get(j as usize) else { continue };
            for (kk, kp) in kernel_points.iter().enumerate() {
                let d = ((p[0] - q[0] - kp[0]).powi(2) + (p[1] - q[1] - kp[1]).powi(2) + (p[2] - q[2] - kp[2]).powi(2))
                    .sqrt();
                let h = (1.0 - d / extent_m).max(0.0);
                if h == 0.0 {
                    continue;
                }
                for c in 0..cin {
                    let f = h * x[j as usize * cin + c];
                    let wrow = &weight[(kk * cin + c) * cout..(kk * cin + c + 1) * cout];
                    for (o, w) in row.iter_mut().zip(wrow) {
                        *o += f * w;
                    }
                }
            }
        }
    });
    out
}

/// Uploads `u32` indices as a 1D Int tensor.
pub(crate) fn index_tensor(idx: &[u32], device: &Device) -> Tensor<1, Int> {
    let v: Vec<i32> = idx.iter().map(|&i| i as i32).collect();
    Tensor::from_data(TensorData::new(v, [idx.len()]), device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel_points::{layer_kernel_points, optimized_disposition};

    fn to_vec(t: Tensor<2>) -> Vec<f32> {
        t.into_data().iter::<f32>().collect()
    }

    #[test]
    fn influence_and_aggregation_by_hand() {
        // one query at the origin; neighbour 0 at (0.1, 0, 0), slot 2 is the shadow
        let support = [[0.1, 0.0, 0.0], [0.0, 0.3, 0.0]];
        let nb = Neighborhoods { queries: &[[0.0, 0.0, 0.0]], support: &support, neighbors: &[0, 1, 2], slots: 3 };
        let kp = vec![[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]];
        // σ = 0.2: kernel 0 → d = 0.1 → 0.5, kernel 1 → d = 0 → 1; neighbour 1 at 0.3 m and
        // √(0.01+0.09) = 0.316 m is out of both kernels' reach
        let w = influence_weights(&nb, &kp, 0.2);
        let want = [0.5, 0.0, 0.0, 1.0, 0.0, 0.0];
        for (a, b) in w.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{w:?}");
        }
        let device = Device::flex();
        let mut conv = KpConv::new(1, 1, kp, 0.2, 0, &device);
        conv.weight = Param::from_tensor(Tensor::from_data(TensorData::new(vec![3.0f32, 5.0], [2, 1]), &device));
        let x = Tensor::from_data(TensorData::new(vec![2.0f32, 7.0], [2, 1]), &device);
        let out = to_vec(conv.forward(x, &conv.geometry(&nb, &device)));
        // Σ_k h_k · f · W_k = 0.5·2·3 + 1·2·5 = 13
        assert!((out[0] - 13.0).abs() < 1e-5, "{out:?}");
    }

    #[test]
    fn matches_direct_loop_on_small_cloud() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let pts: Vec<[f32; 3]> =
            (0..80).map(|_| [rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>() * 0.3]).collect();
        let (r, slots) = (0.3f32, 12usize);
        let mut neighbors = Vec::new();
        for q in &pts {
            let mut d: Vec<(f32, u32)> = pts
                .iter()
                .enumerate()
                .map(|(j, p)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2), j as u32))
                .filter(|(d, _)| *d < r * r)
                .collect();
            d.sort_by(|a, b| a.0.total_cmp(&b.0));
            let row: Vec<u32> = d.iter().take(slots).map(|x| x.1).collect();
            neighbors.extend(row.iter().copied().chain(std::iter::repeat_n(pts.len() as u32, slots - row.len())));
        }
        let nb = Neighborhoods { queries: &pts, support: &pts, neighbors: &neighbors, slots };
        let kp = layer_kernel_points(&optimized_disposition(15, 0.66, 1), r, 0.01, 2);
        let (cin, cout) = (5, 7);
        let device = Device::flex();
        let conv = KpConv::new(cin, cout, kp.clone(), 0.144, 3, &device);
        let x: Vec<f32> = (0..pts.len() * cin).map(|_| rng.random::<f32>() - 0.5).collect();
        let weight = to_vec(conv.weight.val());
        let want = kpconv_direct(&nb, &kp, 0.144, &x, &weight, cin, cout);
        let xt = Tensor::from_data(TensorData::new(x, [pts.len(), cin]), &device);
        let got = to_vec(conv.forward(xt, &conv.geometry(&nb, &device)));
        assert!(want.iter().any(|v| v.abs() > 1e-3));
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }
}
