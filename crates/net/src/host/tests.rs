//! The host engine against burn's autodiff: loss values, the gradient of every parameter
//! tensor and the batch-norm running statistics, on random small inputs.

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::GradientsParams;
use burn::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{HostNet, StepInput};
use crate::config::NetConfig;
use crate::grid2d::Grid2d;
use crate::loss::{LossConfig, SogmTargets, sogm_loss};
use crate::model::SogmNet;
use crate::pyramid::InputPyramid;
use crate::synthetic::Scene;

/// Adds deterministic noise to every float of the model (weights, batch-norm affine
/// parameters and running statistics), so that no gradient is trivially symmetric.
struct Noise(u64, f32);

impl ModuleMapper for Noise {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        self.0 += 1;
        let seed = self.0;
        param.map(|t| {
            let shape = t.shape();
            let device = t.device();
            let v: Vec<f32> = t
                .into_data()
                .iter::<f32>()
                .enumerate()
                .map(|(i, x)| {
                    let u = ((((i as u64 + 1) * 7919 + seed * 104_729) % 1009) as f32) / 1009.0 - 0.5;
                    x + self.1 * u
                })
                .collect();
            let t: Tensor<D> = Tensor::from_data(TensorData::new(v, shape), &device);
            t.require_grad()
        })
    }
}

fn model(config: &NetConfig) -> SogmNet {
    config.init(&Device::flex().autodiff()).unwrap().map(&mut Noise(0, 0.2))
}

/// Every float tensor's id and values, in visiting order.
fn floats(m: &SogmNet) -> Vec<(ParamId, Vec<f32>)> {
    struct All(Vec<(ParamId, Vec<f32>)>);
    impl ModuleVisitor for All {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0.push((p.id, p.val().into_data().iter::<f32>().collect()));
        }
    }
    let mut all = All(Vec::new());
    m.valid().visit(&mut all);
    all.0
}

struct Batch {
    pyr: InputPyramid,
    labels: Vec<u8>,
    sogm: Vec<f32>,
    times: usize,
    now: usize,
}

/// A batch of synthetic scenes with soft targets (values 0, 0.6 and 1) over the past frames,
/// now and the future steps.
/// `half_m`: the room's half-size (7 m fills the `cpu` preset's 11.4 m grid).
fn batch(config: &NetConfig, b: usize, points: usize, half_m: f32) -> Batch {
    let scenes: Vec<Scene> = (0..b).map(|i| Scene::random(i as u64 + 3, half_m)).collect();
    let clouds: Vec<_> = scenes.iter().enumerate().map(|(i, s)| s.cloud(points, i as u64 + 10, config)).collect();
    let labels: Vec<u8> = clouds
        .iter()
        .flat_map(|c| c.labels.iter().copied())
        .enumerate()
        .map(|(i, l)| if i % 7 == 0 { 0 } else { l })
        .collect();
    let pyr = InputPyramid::build(&clouds, config).unwrap();
    let grid = Grid2d::from_config(&config.grid);
    let (now, steps, dt) = (2, config.propagation.steps, config.propagation.dt_s);
    let times = now + 1 + steps;
    let mut sogm = Vec::new();
    for s in &scenes {
        for t in 0..times {
            let v = s.target(&grid, (t as f32 - now as f32) * dt);
            sogm.extend(v.iter().enumerate().map(|(i, &x)| if i % 5 == 0 { 0.6 * x } else { x }));
        }
    }
    Batch { pyr, labels, sogm, times, now }
}

fn norm(v: &[f32]) -> f64 {
    v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt()
}

/// Loss values and every trainable tensor's gradient, in the model's visiting order.
struct Step {
    losses: [f32; 4],
    grads: Vec<Option<Vec<f32>>>,
}

/// The ids and ranks of every float tensor, in visiting order.
fn ranks(m: &SogmNet) -> Vec<(ParamId, usize)> {
    struct Ranks(Vec<(ParamId, usize)>);
    impl ModuleVisitor for Ranks {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0.push((p.id, D));
        }
    }
    let mut r = Ranks(Vec::new());
    m.visit(&mut r);
    r.0
}

fn burn_step(m: &SogmNet, data: &Batch, config: &NetConfig) -> Step {
    let device = m.device();
    let (b, g, steps) = (data.pyr.batch, config.grid.size_cells, config.propagation.steps);
    let all = Tensor::<5>::from_data(TensorData::new(data.sogm.clone(), [b, data.times, 3, g, g]), &device);
    let targets = SogmTargets {
        labels_3d: data.labels.clone(),
        now: all.clone().narrow(1, data.now, 1).reshape([b, 3, g, g]),
        future: all.narrow(1, data.now + 1, steps),
    };
    let out = m.forward(&data.pyr).unwrap();
    let parts = sogm_loss(&out, &targets, &LossConfig::default(), &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let scalar = |t: &Tensor<1>| t.clone().into_scalar::<f32>();
    let losses = [scalar(&parts.total), scalar(&parts.ce_3d), scalar(&parts.init), scalar(&parts.prop)];
    let grads = GradientsParams::from_grads(parts.total.backward(), m);
    let values = |t: Option<Vec<f32>>| t;
    let grads = ranks(m)
        .into_iter()
        .map(|(id, d)| match d {
            1 => values(grads.get::<1>(id).map(|t| t.into_data().iter::<f32>().collect())),
            _ => values(grads.get::<2>(id).map(|t| t.into_data().iter::<f32>().collect())),
        })
        .collect();
    Step { losses, grads }
}

/// The host engine's step from `m`, and `m` with the step's running statistics.
fn host_step(m: SogmNet, data: &Batch) -> (Step, SogmNet) {
    let mut host = HostNet::new(&m);
    let input =
        StepInput { pyramid: &data.pyr, labels_3d: &data.labels, sogm: &data.sogm, times: data.times, now: data.now };
    let v = host.step(&input, &LossConfig::default(), &mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let order: std::collections::HashMap<ParamId, usize> =
        ranks(&m).iter().enumerate().map(|(i, (id, _))| (*id, i)).collect();
    let mut grads = vec![None; order.len()];
    for (id, _, g) in host.gradient_values() {
        grads[order[&id]] = Some(g.to_vec());
    }
    (Step { losses: [v.total, v.ce_3d, v.init, v.prop], grads }, host.write(m, false))
}

/// The largest relative difference `‖a − b‖ / ‖b‖` over the tensors, and where.
fn worst(a: &Step, b: &Step) -> (f64, String) {
    assert_eq!(a.grads.iter().flatten().count(), b.grads.iter().flatten().count(), "the same tensors have gradients");
    let mut w = (0.0f64, String::new());
    for (k, (x, y)) in a.grads.iter().zip(&b.grads).enumerate() {
        let (Some(x), Some(y)) = (x, y) else {
            assert!(x.is_none() && y.is_none(), "tensor {k} has a gradient in one engine only");
            continue;
        };
        let d: Vec<f32> = x.iter().zip(y).map(|(p, q)| p - q).collect();
        let rel = norm(&d) / norm(y).max(1e-12);
        assert!(norm(y) > 0.0, "tensor {k}: a zero gradient");
        if rel > w.0 {
            w = (rel, format!("tensor {k} of {} values, |a| {:.3e}, |b| {:.3e}", y.len(), norm(x), norm(y)));
        }
    }
    w
}

/// Runs both engines from the same weights: the worst relative gradient error (after checking
/// the loss values, and that the running statistics moved the same way).
fn compare(config: &NetConfig, b: usize, points: usize, half_m: f32) -> f64 {
    let data = batch(config, b, points, half_m);
    let reference = model(config);
    let want = burn_step(&reference, &data, config);
    // an identical copy built apart: its own ids, its own running statistics
    let (got, twin) = host_step(model(config), &data);
    eprintln!("{}: losses host {:?} burn {:?}", config.preset, got.losses, want.losses);
    for (name, (a, w)) in ["total", "ce_3d", "init", "prop"].iter().zip(got.losses.iter().zip(want.losses)) {
        assert!((a - w).abs() <= 1e-4 * (1.0 + w.abs()), "{name}: host {a} vs burn {w}");
    }
    assert!(got.grads.iter().flatten().count() > 10);
    let (err, at) = worst(&got, &want);
    eprintln!("{}: worst relative gradient error {err:.2e} ({at})", config.preset);
    let (fr, ft) = (floats(&reference), floats(&twin));
    for ((_, r), (_, t)) in fr.iter().zip(&ft) {
        for (a, b) in r.iter().zip(t) {
            assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()), "running statistics: {a} vs {b}");
        }
    }
    assert_ne!(floats(&model(config)), ft, "the running statistics moved");
    err
}

#[test]
fn gradients_equal_burn_autodiff_tiny() {
    let err = compare(&NetConfig::tiny(), 2, 3000, 1.6);
    assert!(err <= 1e-3, "worst relative error {err:.3e}");
}

/// A 40 × 40 grid and a batch of two: every 2D layer over several row blocks of the engine
/// (the block sums, the parallel gathers and scatters), on a room that fills the grid.
#[test]
fn gradients_equal_burn_autodiff_over_row_blocks() {
    let mut config = NetConfig::tiny();
    config.grid.size_cells = 40;
    let err = compare(&config, 2, 12_000, 2.6);
    assert!(err <= 1e-3, "worst relative error {err:.3e}");
}

/// Two resnets per step, two U-Net resnets per level, other widths and class counts: every
/// layer kind at widths without a narrow kernel.
#[test]
fn gradients_equal_burn_autodiff_odd_widths() {
    let mut config = NetConfig::tiny();
    config.unet.channels = vec![20, 40];
    config.unet.resnets_per_level = 2;
    config.propagation.resnets_per_step = 2;
    config.propagation.steps = 3;
    config.backbone.num_classes = 5;
    let err = compare(&config, 1, 3000, 1.6);
    assert!(err <= 1e-3, "worst relative error {err:.3e}");
}

/// The `cpu` preset, whole (95 × 95 grid, 40 propagation steps), on a room that fills the grid.
///
/// At this depth the gradient is ill-conditioned in float32: moving every weight by a
/// relative ±1e-6 changes burn's own gradients by a few percent (the kinks of LeakyReLU and
/// of the max pools, switched by rounding, feed 40 batch-normed blocks). So the bound is that
/// sensitivity, measured here: the host engine must be no farther from burn than burn is from
/// itself under that perturbation. The tiny configurations above hold the strict 1e-3.
#[test]
fn gradients_equal_burn_autodiff_cpu_preset() {
    let config = NetConfig::cpu();
    let err = compare(&config, 1, 80_000, 7.0);
    let data = batch(&config, 1, 80_000, 7.0);
    let base = burn_step(&model(&config), &data, &config);
    let nudged = config.init(&Device::flex().autodiff()).unwrap().map(&mut Noise(0, 0.2)).map(&mut Nudge(0));
    let (sensitivity, _) = worst(&burn_step(&nudged, &data, &config), &base);
    eprintln!("cpu: burn against itself with the weights × (1 ± 1e-6): {sensitivity:.2e}");
    assert!(err <= 1e-3f64.max(sensitivity), "host error {err:.3e} > burn's own sensitivity {sensitivity:.3e}");
}

/// Multiplies every float by 1 ± 1e-6 (deterministic signs).
struct Nudge(u64);

impl ModuleMapper for Nudge {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        self.0 += 1;
        let seed = self.0;
        param.map(|t| {
            let shape = t.shape();
            let device = t.device();
            let v: Vec<f32> = t
                .into_data()
                .iter::<f32>()
                .enumerate()
                .map(|(i, x)| x * (1.0 + if (i as u64 + seed).is_multiple_of(2) { 1e-6 } else { -1e-6 }))
                .collect();
            let t: Tensor<D> = Tensor::from_data(TensorData::new(v, shape), &device);
            t.require_grad()
        })
    }
}

#[test]
fn same_gradients_on_one_and_two_threads() {
    let config = NetConfig::tiny();
    let data = batch(&config, 2, 3000, 1.6);
    let m = model(&config);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let (s, _) = host_step(m.clone(), &data);
            (s.losses, s.grads)
        })
    };
    assert_eq!(run(1), run(2));
}

/// The `ranks`-ordered gradients of a module's tensors under `grads`.
fn burn_grads<M: Module>(m: &M, grads: &GradientsParams) -> Vec<Option<Vec<f32>>> {
    struct Ranks(Vec<(ParamId, usize)>);
    impl ModuleVisitor for Ranks {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0.push((p.id, D));
        }
    }
    let mut r = Ranks(Vec::new());
    m.visit(&mut r);
    r.0.into_iter()
        .map(|(id, d)| match d {
            1 => grads.get::<1>(id).map(|t| t.into_data().iter::<f32>().collect()),
            _ => grads.get::<2>(id).map(|t| t.into_data().iter::<f32>().collect()),
        })
        .collect()
}

/// The host's gradients placed at their tensors' positions in `m`'s visiting order.
fn placed<M: Module>(m: &M, ps: &[&mut super::ops::P]) -> Vec<Option<Vec<f32>>> {
    struct Ids(Vec<ParamId>);
    impl ModuleVisitor for Ids {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0.push(p.id);
        }
    }
    let mut ids = Ids(Vec::new());
    m.visit(&mut ids);
    ids.0.iter().map(|id| ps.iter().find(|p| p.id == *id && p.trainable).map(|p| p.g.clone())).collect()
}

/// Sets every float to a deterministic pseudo-random value: matrices U(±√(3/rows)) (unit
/// output variance), vectors (batch-norm parameters and statistics) 1 + U(±0.2).
struct Fill(u64);

impl ModuleMapper for Fill {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        self.0 += 1;
        let mut rng = ChaCha8Rng::seed_from_u64(self.0);
        param.map(|t| {
            let shape = t.shape();
            let device = t.device();
            let n = shape.num_elements();
            let (scale, offset) = if D == 2 { ((3.0 / shape[0] as f32).sqrt(), 0.0) } else { (0.2, 1.0) };
            let v: Vec<f32> = (0..n).map(|_| offset + scale * (2.0 * rng.random::<f32>() - 1.0)).collect();
            let t: Tensor<D> = Tensor::from_data(TensorData::new(v, shape), &device);
            t.require_grad()
        })
    }
}

/// One ResNet block at the `cpu` preset's sizes (95 × 95), strided and not, with several
/// weight draws: input and parameter gradients, to a percent.
///
/// Not tighter: burn's float32 batch-norm sums over 9 025 rows and the engine's float64 ones
/// differ by about 1e-6, which moves one value in a few hundred thousand across a LeakyReLU
/// kink, and that one value changes a batch-norm parameter's gradient (a sum over the rows)
/// by up to a few 1e-3. An indexing error changes it by far more. The strict 1e-3 holds on
/// the smaller maps above.
#[test]
fn resnet_block_gradients_at_full_size() {
    use crate::unet::{Gathers, Map, Resnet2d};
    let device = Device::flex().autodiff();
    for (stride, draw) in [(1, 0), (1, 1), (1, 2), (2, 0), (2, 1)] {
        let g = 95;
        let (ci, co) = (32, if stride == 1 { 32 } else { 64 });
        let block = Resnet2d::new(ci, co, stride, 0.1, 0.1, &device).map(&mut Fill(100 * draw));
        let n = g * g;
        let mut rng = ChaCha8Rng::seed_from_u64(draw);
        let xv: Vec<f32> = (0..n * ci).map(|_| 2.0 * rng.random::<f32>() - 1.0).collect();
        let x = Tensor::<2>::from_data(TensorData::new(xv.clone(), [n, ci]), &device).require_grad();
        let gathers = Gathers::for_unet(1, g, 2, &device);
        let y = block.forward(&Map { x: x.clone(), b: 1, h: g, w: g }, &gathers);
        let m = y.x.dims()[0];
        let wts: Vec<f32> = (0..m * co).map(|_| rng.random::<f32>() - 0.5).collect();
        let loss = (y.x * Tensor::<2>::from_data(TensorData::new(wts.clone(), [m, co]), &device)).sum();
        let grads = loss.backward();
        let dx_burn: Vec<f32> = x.grad(&grads).unwrap().into_data().iter::<f32>().collect();
        let grads = GradientsParams::from_grads(grads, &block);
        let mut host = super::two::Res::of(&block);
        let v = super::two::View { x: &xv, b: 1, h: g, w: g, c: ci };
        let out = host.forward(v);
        let dx_host = host.backward(v, &out, wts);
        let mut ps = Vec::new();
        host.params(&mut ps);
        let a = Step { losses: [0.0; 4], grads: placed(&block, &ps) };
        let b = Step { losses: [0.0; 4], grads: burn_grads(&block, &grads) };
        let (err, at) = worst(&a, &b);
        let d: Vec<f32> = dx_host.iter().zip(&dx_burn).map(|(p, q)| p - q).collect();
        let dx_err = norm(&d) / norm(&dx_burn);
        assert!(
            err <= 1e-2 && dx_err <= 1e-2,
            "stride {stride}, draw {draw}: weights {err:.2e} ({at}), input {dx_err:.2e}"
        );
    }
}

/// The 3D backbone of the `cpu` preset on a frame of 80 000 raw points (every level several
/// row blocks): its cross-entropy plus a fixed linear function of its features, to a percent
/// (the kinks, as above).
#[test]
fn backbone_gradients_at_full_size() {
    backbone_gradients(&NetConfig::cpu(), 1, 80_000, 7.0, 1e-2);
}

/// The `tiny` backbone on a batch of two clouds, strictly. (Float32 batch-norm moments
/// failed this one: a KPConv output's mean is far larger than its spread.)
#[test]
fn backbone_gradients_batch_of_two() {
    backbone_gradients(&NetConfig::tiny(), 2, 3000, 1.6, 1e-3);
}

fn backbone_gradients(config: &NetConfig, b: usize, points: usize, half_m: f32, tol: f64) {
    let data = batch(config, b, points, half_m);
    let m = model(config);
    let device = m.device();
    let n0 = data.pyr.num_points();
    assert!(n0 > 2 * crate::fast::ROWS, "{n0} points");
    let x = Tensor::from_data(TensorData::new(data.pyr.features.clone(), [n0, 3]), &device);
    let (features, logits) = m.backbone.forward(&data.pyr, x);
    let c = features.dims()[1];
    let wts: Vec<f32> = (0..n0 * c).map(|i| ((i * 104_729) % 997) as f32 / 997.0 - 0.5).collect();
    let w = Tensor::<2>::from_data(TensorData::new(wts.clone(), [n0, c]), &device);
    let ce = crate::loss::cross_entropy_3d(logits.clone(), &data.labels).unwrap();
    let grads = GradientsParams::from_grads((ce + (features * w).sum().reshape([1])).backward(), &m.backbone);
    let mut host = super::three::Backbone3::of(&m.backbone);
    let t = super::three::Transposes::new(&data.pyr);
    let out = host.forward(&data.pyr, &t);
    // the cross-entropy's gradient: (softmax − one-hot) / labelled points
    let nc = out.logits.y.len() / n0;
    let valid = data.labels.iter().filter(|&&l| l > 0).count() as f32;
    let mut dl = vec![0.0f32; n0 * nc];
    for ((row, d), &l) in out.logits.y.chunks(nc).zip(dl.chunks_mut(nc)).zip(&data.labels) {
        if l == 0 {
            continue;
        }
        let max = row.iter().fold(f32::MIN, |a, &b| a.max(b));
        let s: f32 = row.iter().map(|v| (v - max).exp()).sum();
        for (j, (d, v)) in d.iter_mut().zip(row).enumerate() {
            *d = ((v - max).exp() / s - if j + 1 == usize::from(l) { 1.0 } else { 0.0 }) / valid;
        }
    }
    host.backward(&data.pyr, &t, out, dl, wts);
    let mut ps = Vec::new();
    host.params(&mut ps);
    let a = Step { losses: [0.0; 4], grads: placed(&m.backbone, &ps) };
    let b = Step { losses: [0.0; 4], grads: burn_grads(&m.backbone, &grads) };
    let (err, at) = worst(&a, &b);
    assert!(err <= tol, "backbone: {err:.2e} ({at})");
}

/// One ResNet block on a batch of two maps, strided and not, strictly.
#[test]
fn resnet_block_gradients_batch_of_two() {
    use crate::unet::{Gathers, Map, Resnet2d};
    let device = Device::flex().autodiff();
    for (stride, b) in [(1, 1), (1, 2), (2, 2)] {
        let g = 16;
        let (ci, co) = (16, if stride == 1 { 16 } else { 32 });
        let block = Resnet2d::new(ci, co, stride, 0.1, 0.1, &device).map(&mut Fill(7));
        let n = b * g * g;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let xv: Vec<f32> = (0..n * ci).map(|_| 2.0 * rng.random::<f32>() - 1.0).collect();
        let x = Tensor::<2>::from_data(TensorData::new(xv.clone(), [n, ci]), &device).require_grad();
        let gathers = Gathers::for_unet(b, g, 2, &device);
        let y = block.forward(&Map { x: x.clone(), b, h: g, w: g }, &gathers);
        let m = y.x.dims()[0];
        let wts: Vec<f32> = (0..m * co).map(|_| rng.random::<f32>() - 0.5).collect();
        let loss = (y.x * Tensor::<2>::from_data(TensorData::new(wts.clone(), [m, co]), &device)).sum();
        let grads = loss.backward();
        let dx_burn: Vec<f32> = x.grad(&grads).unwrap().into_data().iter::<f32>().collect();
        let mut host = super::two::Res::of(&block);
        let v = super::two::View { x: &xv, b, h: g, w: g, c: ci };
        let out = host.forward(v);
        let dx_host = host.backward(v, &out, wts);
        let d: Vec<f32> = dx_host.iter().zip(&dx_burn).map(|(p, q)| p - q).collect();
        let err = norm(&d) / norm(&dx_burn);
        assert!(err <= 1e-4, "stride {stride}, batch {b}: input gradient {err:.2e}");
    }
}
