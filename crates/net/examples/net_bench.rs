//! Forward and forward+backward times of the `cpu` and `paper` presets on synthetic frames of
//! realistic size, and KPConv layer throughput against naive baselines, all in one process.
//!
//! `cargo run --release -p foresee-net --example net_bench [-- --quick]`

use std::time::Instant;

use burn::module::Module;
use burn::prelude::*;
use burn::tensor::activation::relu;
use foresee_net::layers::CellGrid;
use foresee_net::layers::{KpConv, Neighborhoods, kpconv_direct};
use foresee_net::layers::{layer_kernel_points, optimized_disposition};
use foresee_net::synthetic::Scene;
use foresee_net::{InputPyramid, NetConfig};

fn time<T>(reps: usize, f: impl FnMut() -> T) -> f64 {
    foresee_core::bench::median_ms(reps, f)
}

fn bench_model(name: &str, batch: usize, reps: usize) {
    let Ok(config) = NetConfig::preset(name) else { return };
    let clouds: Vec<_> = (0..batch).map(|b| Scene::random(b as u64, 7.0).cloud(150_000, b as u64, &config)).collect();
    let t = Instant::now();
    let Ok(pyr) = InputPyramid::build(&clouds, &config) else { return };
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let sizes: Vec<usize> = pyr.levels.iter().map(|l| l.points.len()).collect();
    let Ok(model) = config.init(&Device::flex()) else { return };
    let valid = model.valid();
    let fwd = time(reps, || valid.forward(&pyr).map(|o| o.sogm_future.sum().into_scalar::<f32>()));
    let Ok(train) = config.init(&Device::flex().autodiff()) else { return };
    let fb = time(reps, || {
        train.forward(&pyr).map(|o| {
            let loss = o.sogm_future.sum() + o.sogm_init.sum() + o.logits_3d.sum();
            loss.backward()
        })
    });
    println!(
        "{name:>6} B={batch} points/level {sizes:?} grid_k {} | pyramid {build_ms:7.1} ms | forward {fwd:8.1} ms | fwd+bwd {fb:8.1} ms",
        pyr.grid_pools_k
    );
}

/// The pyramid's radius and nearest-point queries, all five levels of one `cpu` frame: the cell
/// grid against kiddo's k-d tree (`nearest_n(limit).within(r²)`, one Vec per query: the engine
/// before the cell grid), both parallel over the queries.
fn bench_neighbors(reps: usize) {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    use rayon::prelude::*;
    use std::num::NonZeroUsize;
    let Ok(config) = NetConfig::preset("cpu") else { return };
    let cloud = Scene::random(11, 7.0).cloud(150_000, 11, &config);
    let Ok(pyr) = InputPyramid::build(&[cloud], &config) else { return };
    let levels: Vec<&Vec<[f32; 3]>> = pyr.levels.iter().map(|l| &l.points).collect();
    let limits = &config.backbone.neighbor_limits;
    let grid = time(reps, || {
        let grids: Vec<CellGrid> =
            levels.iter().enumerate().map(|(l, p)| CellGrid::new(p, config.level_radius_m(l))).collect();
        let mut n = 0;
        for l in 0..levels.len() {
            let r = config.level_radius_m(l);
            n += grids[l].radius(levels[l], r, limits[l]).idx.len();
            if l + 1 < levels.len() {
                n += grids[l].radius(levels[l + 1], r, limits[l]).idx.len();
                n += grids[l + 1].nearest(levels[l]).len();
            }
        }
        n
    });
    let tree = time(reps, || {
        let trees: Vec<ImmutableKdTree<f32, 3>> =
            levels.iter().filter_map(|p| ImmutableKdTree::new_from_slice(p).ok()).collect();
        let radius = |t: &ImmutableKdTree<f32, 3>, q: &[[f32; 3]], r: f32, k: usize| -> Vec<Vec<u32>> {
            let k = NonZeroUsize::new(k).unwrap_or(NonZeroUsize::MIN);
            q.par_iter()
                .map(|q| {
                    let found = t.query(q).nearest_n::<SquaredEuclidean<f32>>(k).within(r * r).execute();
                    found.iter().map(|x| x.item).collect()
                })
                .collect()
        };
        let mut n = 0;
        for l in 0..levels.len().min(trees.len()) {
            let r = config.level_radius_m(l);
            n += radius(&trees[l], levels[l], r, limits[l]).len();
            if l + 1 < trees.len() {
                n += radius(&trees[l], levels[l + 1], r, limits[l]).len();
                let up: Vec<u32> = levels[l]
                    .par_iter()
                    .map(|q| trees[l + 1].query(q).nearest_one::<SquaredEuclidean<f32>>().execute().item)
                    .collect();
                n += up.len();
            }
        }
        n
    });
    let sizes: Vec<usize> = levels.iter().map(|p| p.len()).collect();
    println!(
        "pyramid neighbours (cpu, points/level {sizes:?}): cell grid {grid:.2} ms | kiddo k-d tree {tree:.2} ms (×{:.2})",
        tree / grid
    );
}

/// KPConv at N = 20k, 30 neighbours, 64 → 64 channels.
fn bench_kpconv(reps: usize) {
    let device = Device::flex();
    let config = NetConfig::paper();
    let cloud = Scene::random(3, 7.0).cloud(150_000, 3, &config);
    let mut lim = config.clone();
    lim.backbone.neighbor_limits = vec![30; 5];
    let Ok(pyr) = InputPyramid::build(&[cloud], &lim) else { return };
    let lv = &pyr.levels[0];
    let (n, k, c) = (lv.points.len(), lv.neighbors_k, 64);
    let nb = Neighborhoods { queries: &lv.points, support: &lv.points, neighbors: &lv.neighbors, slots: k };
    let kp = layer_kernel_points(&optimized_disposition(15, 0.66, 1), config.level_radius_m(0), 0.01, 1);
    let sigma = config.level_extent_m(0);
    let conv = KpConv::new(c, c, kp.clone(), sigma, 1, &device);
    let xv: Vec<f32> = (0..n * c).map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5).collect();
    let x = Tensor::<2>::from_data(TensorData::new(xv.clone(), [n, c]), &device);

    let ours = time(reps, || conv.forward(x.clone(), &conv.geometry(&nb, &device)).sum().into_scalar::<f32>());
    // naive dense: influences as broadcast tensor ops [N, 15, K, 3] on the device
    let naive = time(reps, || {
        let mut pos: Vec<f32> = lv.points.iter().flatten().copied().collect();
        pos.extend([1e6, 1e6, 1e6]);
        let pos = Tensor::<2>::from_data(TensorData::new(pos, [n + 1, 3]), &device);
        let idx = foresee_net_index(&lv.neighbors, &device);
        let q = pos.clone().narrow(0, 0, n).reshape([n, 1, 1, 3]);
        let rel = pos.select(0, idx.clone()).reshape([n, 1, k, 3]) - q;
        let kpt: Vec<f32> = kp.iter().flatten().copied().collect();
        let kpt = Tensor::<4>::from_data(TensorData::new(kpt, [1, 15, 1, 3]), &device);
        let d = (rel - kpt).powi_scalar(2).sum_dim(3).sqrt().reshape([n, 15, k]);
        let w = relu(d.div_scalar(sigma).neg().add_scalar(1.0));
        let padded = Tensor::cat(vec![x.clone(), Tensor::zeros([1, c], &device)], 0);
        let g = padded.select(0, idx).reshape([n, k, c]);
        w.matmul(g).reshape([n, 15 * c]).matmul(conv.weight.val()).sum().into_scalar::<f32>()
    });
    let weight: Vec<f32> = conv.weight.val().into_data().iter::<f32>().collect();
    let direct = time(reps.min(2), || kpconv_direct(&nb, &kp, sigma, &xv, &weight, c, c).len());
    println!(
        "KPConv N={n} K={k} {c}→{c}: ours {ours:.1} ms ({:.0} kpts/s) | naive tensor influences {naive:.1} ms (×{:.2}) | direct Rust loop {direct:.1} ms (×{:.2})",
        n as f64 / ours,
        naive / ours,
        direct / ours
    );
}

fn foresee_net_index(idx: &[u32], device: &Device) -> Tensor<1, Int> {
    let v: Vec<i32> = idx.iter().map(|&i| i as i32).collect();
    Tensor::from_data(TensorData::new(v, [idx.len()]), device)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let reps = if quick { 1 } else { 3 };
    bench_neighbors(if quick { 1 } else { 5 });
    bench_kpconv(reps);
    bench_model("cpu", 1, reps);
    bench_model("cpu", 2, reps);
    bench_model("paper", 1, 1);
}
